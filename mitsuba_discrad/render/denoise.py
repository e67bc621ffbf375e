"""Denoising a rendered still with Intel Open Image Denoise (OIDN, the ``pyoidn`` binding, on the
CPU), guided by albedo and normal images that Mitsuba renders.

The feature images come from a separate render with Mitsuba's ``aov`` integrator alone
(:data:`AOV_INTEGRATOR`: ``albedo`` and the shading normal ``sh_normal``, world space, at the
first hit) at the still's resolution, spp and seed, so that their antialiased edges match the
colour's.  That separate render costs 4-11% of a ``path`` render of the same spp (Cornell box
256x256, 4-256 spp: 0.008-0.29 s against path's 0.07-6.6 s); wrapping ``path`` in the ``aov``
integrator instead gives the identical colour image but took twice path's time.  OIDN itself
takes 0.06-0.13 s at 256x256 on 2 cores.

:func:`denoise` runs OIDN's ``RT`` filter (``hdr=True``: linear radiance, any range;
``quality="high"``) on colour + albedo + normal.  The feature images are passed as noisy
(``cleanAux`` off), so that OIDN prefilters them: their only noise is the edge antialiasing of
few samples (``cleanAux`` on measured worse, see :func:`denoise`).  OIDN's CPU device
uses every core (its own thread pool; the default ``numThreads``).

:func:`denoised_path` is the peer a user would pick for a fast still: Mitsuba's ``path`` at low
spp, the AOVs, OIDN; every part timed.  :func:`denoise_still` denoises a still that has been
rendered already (the hybrid's, by ``discrad render --denoise``) with the AOVs of the scene it
was rendered from.

A denoiser can be worse than the noise it removes (OIDN blurs the edges and highlights of an
image whose noise is already low).  Given the still as two independent halves ``A`` and ``B``
(``n_A + n_B = spp`` samples, other seeds: ``render_solution(..., halves=True)`` in
:mod:`.images`; the noisy image ``N = (n_A A + n_B B) / spp``),
:func:`blend` keeps per pixel the better mix ``w D + (1 - w) N`` of the denoised ``D`` and ``N``.
With ``N = I + n`` (truth ``I``, noise of variance ``sigma^2``) and the denoiser's weight on a
pixel's own noise small, the mean squared error of the mix is least at
``w = E[(N - I)(N - D)] / E[(N - D)^2] = sigma^2 / E[(N - D)^2]``; ``sigma^2`` is estimated
from the halves, ``(A - B)^2 n_A n_B / spp^2`` (unbiased), and both expectations by means over
a window of ``(2 r + 1)^2`` pixels, ``w`` clipped to [0, 1] and smoothed over the same window.
Where OIDN only removes noise, ``(N - D)^2`` is about ``sigma^2`` and ``w`` about 1; where it
blurs, ``(N - D)^2`` holds the blur too and ``w`` drops.  The estimate is itself noisy (a
window holds few samples of heavy-tailed noise), so it is made at two scales,
:data:`BLEND_RADIUS` and :data:`BLEND_WIDE_RADIUS`, and the larger weight kept: the denoised
image is given up only where both the local and the wide window find it worse than the noise.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import DiscradError

#: Mitsuba's ``aov`` integrator with the two feature images OIDN takes
AOV_INTEGRATOR = {"type": "aov", "aovs": "albedo:albedo,nn:sh_normal"}
#: Half-width ``r`` of the window of :func:`blend` (pixels; the window is ``2 r + 1`` wide), by
#: measurement (the hybrid with discrad render's defaults, two 32-spp halves, 2 seed pairs,
#: relMSE against the bundled scenes' references; denoised only -> blended, r = 5): plates
#: 5.3e-4, 5.5e-4 -> 2.9e-4, 3.2e-4 (noisy 3.6e-4, 4.2e-4); plates-perpendicular 4.1e-4 ->
#: 2.3e-4, 2.8e-4; cornell-box 3.8e-4, 4.3e-4 -> 3.4e-4, 3.8e-4; textured-room 4.2e-4, 4.5e-4
#: -> 3.8e-4, 3.9e-4; room 3.5e-3, 3.4e-3 -> 3.7e-3, 3.9e-3 (noisy 4.5e-2).  r = 3: room 4.1e-3,
#: 4.3e-3; r = 2 without smoothing w: room 5.3e-3.
BLEND_RADIUS = 5
#: the wide window's half-width (pixels): the weight is the larger of the two windows'.
#: Measured (the hybrid with discrad render's defaults, 2 seed pairs, relMSE against 2^27-sample
#: path references; OIDN alone / r = 5 alone / r = 20 alone / the larger weight of 5 and 20):
#: room 256x256 3.6e-4 / 6.8-8.4e-4 / 3.9-4.1e-4 / 3.8-4.0e-4; cornell-box 256x256 1.57e-4 /
#: 1.58-1.63e-4 / 1.87-2.33e-4 / 1.56e-4; plates 256x256 (OIDN blurs its edges; noisy
#: 2.3-2.4e-4) 2.7-2.8e-4 / 1.54-1.56e-4 / 1.52-1.56e-4 / 1.52-1.56e-4; room 128x128 7.3-9.2e-4
#: / 0.90-1.05e-3 / 7.4-9.3e-4 / 7.4-9.3e-4; cornell-box 128x128 3.4-3.6e-4 / 3.1e-4 /
#: 3.4-3.5e-4 / 3.3-3.5e-4; plates 128x128 (noisy 3.5-4.1e-4) 5.2-5.5e-4 / 2.9-3.1e-4 /
#: 2.9-3.2e-4 / 2.9-3.1e-4.
BLEND_WIDE_RADIUS = 20
#: what to install when ``pyoidn`` is missing
INSTALL_HINT = "pip install pyoidn (or the project's extra: pip install 'mitsuba-discrad[denoise]')"


def denoiser_available() -> bool:
    """Whether ``pyoidn`` can be imported (``discrad render`` then denoises by default)."""
    import importlib.util

    return importlib.util.find_spec("pyoidn") is not None


def _pyoidn():
    """The ``pyoidn`` module, or a :class:`DiscradError` that says how to install it."""
    try:
        import pyoidn
    except ImportError as ex:
        raise DiscradError(f"denoising needs the pyoidn package (Intel Open Image Denoise), "
                           f"which is not installed ({ex}); {INSTALL_HINT}") from None
    return pyoidn


def aov_images(mi_scene, sensor, spp: int, seed: int = 0) -> tuple:
    """Albedo and shading-normal images of ``mi_scene`` seen by ``sensor``.

    Parameters
    ----------
    mi_scene : mitsuba.Scene
    sensor : mitsuba.Sensor
        The sensor of the still (same film size).
    spp, seed : int
        Samples per pixel and seed of the AOV render (the still's own: the same antialiasing).

    Returns
    -------
    albedo, normal : (h, w, 3) float32
        Albedo in [0, 1] and the world-space shading normal in [-1, 1] at the first hit (zero
        where the ray leaves the scene).
    seconds : float
        The AOV render's wall time (kernel work finished).
    """
    import drjit as dr
    import mitsuba as mi

    integ = mi.load_dict(AOV_INTEGRATOR)
    t0 = time.perf_counter()
    img = mi.render(mi_scene, sensor=sensor, integrator=integ, spp=int(spp), seed=int(seed))
    dr.eval(img)
    dr.sync_thread()
    seconds = time.perf_counter() - t0
    arr = np.array(img, dtype=np.float32)
    # the AOV channels are the last six (the film may put its own channels before them)
    aov = arr[..., arr.shape[2] - len(integ.aov_names()):]
    return np.ascontiguousarray(aov[..., :3]), np.ascontiguousarray(aov[..., 3:6]), seconds


def denoise(color, albedo=None, normal=None, *, clean_aux: bool = False,
            quality: str = "high") -> np.ndarray:
    """OIDN's ``RT`` filter (HDR) on a linear-radiance image, guided by albedo and normal.

    Parameters
    ----------
    color : (h, w, 3) array
        Linear radiance (non-negative; NaN and inf are set to 0 first).
    albedo, normal : (h, w, 3) arrays, optional
        The feature images (:func:`aov_images`); normal needs albedo.
    clean_aux : bool
        Tell OIDN the feature images are noise-free (it then does not prefilter them).  Off by
        default: on the Cornell box 256x256 (path at 4, 16, 64, 256 spp, 2048-spp reference)
        ``clean_aux=True`` gave 1.8, 1.6, 1.4 and 1.2 times the relMSE of the default.
    quality : str
        OIDN's ``high``, ``balanced`` or ``fast``.

    Returns
    -------
    (h, w, 3) float32
        The denoised image.

    Raises
    ------
    DiscradError
        ``pyoidn`` is not installed, or OIDN refused the images (one line: OIDN's message).
    """
    oidn = _pyoidn()

    def prepared(img):
        if img is None:
            return None
        img = np.nan_to_num(np.asarray(img, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        return np.ascontiguousarray(img)

    c, a, n = prepared(color), prepared(albedo), prepared(normal)
    if n is not None and a is None:
        raise DiscradError("denoising with a normal image needs the albedo image too")
    try:
        out = oidn.denoise(np.maximum(c, 0.0), a, n, hdr=True, clean_aux=bool(clean_aux),
                           quality=quality)
    except (RuntimeError, ValueError, TypeError) as ex:
        raise DiscradError("OIDN denoising failed: " + " ".join(str(ex).split())) from None
    return np.asarray(out, dtype=np.float32)


def _window_mean(x: np.ndarray, r: int) -> np.ndarray:
    """The mean of ``x`` (h, w) over a ``(2 r + 1)^2`` window (clamped at the borders)."""
    from scipy.ndimage import uniform_filter

    return uniform_filter(x, size=2 * int(r) + 1, mode="nearest")


def blend(halves, D: np.ndarray, r: int = BLEND_RADIUS, r_wide: int | None = BLEND_WIDE_RADIUS
          ) -> tuple:
    """Per pixel the mix ``w D + (1 - w) N`` of the denoised ``D`` and the noisy ``N`` that
    minimises the estimated squared error (the module's docstring).

    Parameters
    ----------
    halves : ((A, n_A), (B, n_B))
        The still's two independent halves, (h, w, 3) images of ``n_A`` and ``n_B`` samples.
    D : (h, w, 3) array
        The denoised ``N = (n_A A + n_B B) / (n_A + n_B)``.
    r, r_wide : int
        The two windows' half-widths (pixels); the weight is the larger of the two (``r_wide``
        None, or not above ``r`` once bounded by a sixth of the image's smaller side: ``r``'s
        alone).

    Returns
    -------
    image : (h, w, 3) float32
        The mix.
    w : (h, w) float32
        The weight of ``D`` per pixel, in [0, 1].
    """
    (A, nA), (B, nB) = halves
    A, B = (np.nan_to_num(np.asarray(x, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
            for x in (A, B))
    n = float(nA + nB)
    N = (nA * A + nB * B) / n
    sigma2 = ((A - B) ** 2).mean(axis=2) * (nA * nB / n**2)  # E: the variance of N
    d2 = ((np.asarray(D, np.float64) - N) ** 2).mean(axis=2)

    def weight(r):
        den = _window_mean(d2, r)
        w = np.where(den > 0, _window_mean(sigma2, r) / np.where(den > 0, den, 1.0), 1.0)
        return np.clip(_window_mean(np.clip(w, 0.0, 1.0), r), 0.0, 1.0)

    # the wide window at most a sixth of the image's side (on a thumbnail it would be the
    # whole image: one global weight)
    wide = None if r_wide is None else min(int(r_wide), min(d2.shape) // 6)
    w = weight(r) if wide is None or wide <= r else np.maximum(weight(r), weight(wide))
    img = w[..., None] * D + (1.0 - w[..., None]) * N
    return np.nan_to_num(img).astype(np.float32), w.astype(np.float32)


def denoise_still(mi_scene, sensor, color, spp: int, seed: int = 0, halves=None, **kw) -> dict:
    """Denoise a still rendered from ``mi_scene`` by ``sensor`` at ``spp`` and ``seed``: its
    AOVs (:func:`aov_images`), then :func:`denoise` (``kw``: its options).

    ``halves`` (``((A, n_A), (B, n_B))``, the still rendered as two independent halves, of
    which ``color`` is the mean): the denoised image is :func:`blend`-ed with the noisy one,
    and ``seconds["denoise"]`` includes the blend.

    Returns ``{"image", "seconds": {"aovs", "denoise"}}``, with halves also ``"weight"``: the
    mean weight of the denoised image in the blend.
    """
    albedo, normal, t_aov = aov_images(mi_scene, sensor, spp, seed)
    t0 = time.perf_counter()
    img = denoise(color, albedo, normal, **kw)
    out = {}
    if halves is not None:
        img, w = blend(halves, img)
        out["weight"] = float(w.mean())
    out.update(image=img, seconds={"aovs": t_aov, "denoise": time.perf_counter() - t0})
    return out


def denoised_path(mi_scene, res, spp: int, seed: int = 0, max_depth: int = -1, **kw) -> dict:
    """Mitsuba's ``path`` (depth ``max_depth``, -1: unbounded) at ``spp``, denoised.

    Returns ``{"image", "noisy", "seconds": {"render", "aovs", "denoise", "total"}}`` (the
    noisy image is path's, bit-identical to a plain ``path`` render of the same seed).
    """
    from . import images as R

    sensor = R.make_sensor(mi_scene, res, spp, seed)
    noisy, t_render = R.render_image(mi_scene, {"type": "path", "max_depth": int(max_depth)},
                                     sensor, spp, seed)
    d = denoise_still(mi_scene, sensor, noisy, spp, seed, **kw)
    seconds = {"render": t_render, **d["seconds"]}
    seconds["total"] = sum(seconds.values())
    return {"image": d["image"], "noisy": noisy, "seconds": seconds}
