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
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import DiscradError

#: Mitsuba's ``aov`` integrator with the two feature images OIDN takes
AOV_INTEGRATOR = {"type": "aov", "aovs": "albedo:albedo,nn:sh_normal"}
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


def denoise_still(mi_scene, sensor, color, spp: int, seed: int = 0, **kw) -> dict:
    """Denoise a still rendered from ``mi_scene`` by ``sensor`` at ``spp`` and ``seed``: its
    AOVs (:func:`aov_images`), then :func:`denoise` (``kw``: its options).

    Returns ``{"image", "seconds": {"aovs", "denoise"}}``.
    """
    albedo, normal, t_aov = aov_images(mi_scene, sensor, spp, seed)
    t0 = time.perf_counter()
    img = denoise(color, albedo, normal, **kw)
    return {"image": img, "seconds": {"aovs": t_aov, "denoise": time.perf_counter() - t0}}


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
