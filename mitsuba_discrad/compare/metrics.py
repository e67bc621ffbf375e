"""Image metrics against a reference, and error maps.

All functions take linear radiance images ``(h, w, 3)`` (float) unless stated.

* ``rmse``: root mean squared error over pixels and channels (linear radiance);
* ``relmse``: ``mean((x - ref)^2 / (ref^2 + eps))``, ``eps = 0.01`` (linear radiance);
* ``relmse_vs_truth``: ``relmse`` minus the reference's own noise, ``mean(var_ref / (ref^2 +
  eps))`` (``var_ref`` is the per-pixel variance of the reference mean, from its passes): for
  independent noise, ``E[(x - ref)^2] = E[(x - truth)^2] + var_ref``, so this estimates the error
  against the noise-free image (the charts and the equal-time figures use it);
* ``ssim``: scikit-image's SSIM on the tone-mapped sRGB images (in [0, 1], ``channel_axis=2``,
  ``data_range=1``);
* ``flip``: NVIDIA's FLIP (``flip_evaluator``), LDR-FLIP on the same tone-mapped sRGB images
  (what the PNG stills show), mean over pixels, 0 = identical;
* ``brightness_ratio``: ``mean(x) / mean(ref)`` over pixels and channels.

Tone mapping: :func:`mitsuba_discrad.render.tonemap` (clamp to [0, 1] after ``exposure``, sRGB
curve), the same as the PNGs.
"""

from __future__ import annotations

import numpy as np

EPS = 0.01


def _f64(img) -> np.ndarray:
    return np.nan_to_num(np.asarray(img, np.float64)[..., :3])


def rmse(img, ref) -> float:
    """Root mean squared error (linear)."""
    return float(np.sqrt(np.mean((_f64(img) - _f64(ref)) ** 2)))


def relmse(img, ref, eps: float = EPS) -> float:
    """Relative mean squared error ``mean((x - ref)^2 / (ref^2 + eps))``."""
    x, r = _f64(img), _f64(ref)
    return float(np.mean((x - r) ** 2 / (r * r + eps)))


def reference_noise(ref, var, eps: float = EPS) -> float:
    """The reference's own contribution to :func:`relmse`: ``mean(var / (ref^2 + eps))``."""
    r = _f64(ref)
    return float(np.mean(_f64(var) / (r * r + eps)))


def srgb01(img, exposure: float = 1.0) -> np.ndarray:
    """Tone-mapped sRGB in [0, 1] (float64), as the PNGs."""
    from ..render.images import tonemap

    return tonemap(np.asarray(img, np.float32), exposure).astype(np.float64) / 255.0


def ssim(img, ref, exposure: float = 1.0) -> float:
    """SSIM of the tone-mapped images (1 = identical)."""
    from skimage.metrics import structural_similarity

    a, b = srgb01(img, exposure), srgb01(ref, exposure)
    win = min(7, *(d if d % 2 else d - 1 for d in a.shape[:2]))
    if win < 3:
        return float(np.mean(a == b))
    return float(structural_similarity(b, a, channel_axis=2, data_range=1.0, win_size=win))


def flip(img, ref, exposure: float = 1.0, error_map: bool = False):
    """Mean LDR-FLIP of the tone-mapped images (0 = identical); with ``error_map`` also the
    magma-coloured FLIP map ``(h, w, 3)`` in [0, 1]."""
    import flip_evaluator

    a = srgb01(img, exposure).astype(np.float32)
    b = srgb01(ref, exposure).astype(np.float32)
    fmap, mean, _ = flip_evaluator.evaluate(b, a, "LDR", inputsRGB=True, applyMagma=error_map,
                                            computeMeanError=True)
    mean = float(mean)
    return (mean, np.asarray(fmap)) if error_map else mean


def brightness_ratio(img, ref) -> float:
    """``mean(img) / mean(ref)`` (1 = same mean brightness)."""
    m = float(np.mean(_f64(ref)))
    return float(np.mean(_f64(img)) / m) if m > 0 else float("nan")


def all_metrics(img, ref, var=None, eps: float = EPS, exposure: float = 1.0) -> dict:
    """Every metric of ``img`` against ``ref`` (``var``: the reference's per-pixel variance of
    the mean, for ``relmse_vs_truth`` and ``reference_noise``)."""
    rel = relmse(img, ref, eps)
    noise = reference_noise(ref, var, eps) if var is not None else 0.0
    return {"rmse": rmse(img, ref), "relmse": rel, "relmse_vs_truth": rel - noise,
            "reference_noise": noise, "ssim": ssim(img, ref, exposure),
            "flip": flip(img, ref, exposure), "brightness_ratio": brightness_ratio(img, ref)}


def masked_metrics(img, ref, mask, var=None, eps: float = EPS) -> dict:
    """relMSE (raw and against the truth), brightness ratio and pixel count inside ``mask``
    ``(h, w)`` bool."""
    m = np.asarray(mask, bool)
    if not m.any():
        return {"pixels": 0, "relmse": None, "relmse_vs_truth": None, "brightness_ratio": None}
    x, r = _f64(img)[m], _f64(ref)[m]
    rel = float(np.mean((x - r) ** 2 / (r * r + eps)))
    noise = float(np.mean(_f64(var)[m] / (r * r + eps))) if var is not None else 0.0
    return {"pixels": int(m.sum()), "relmse": rel, "relmse_vs_truth": rel - noise,
            "brightness_ratio": float(x.mean() / r.mean()) if r.mean() > 0 else None,
            "mean": float(x.mean()), "reference_mean": float(r.mean())}


def relative_error_map(img, ref, eps: float = EPS) -> np.ndarray:
    """Per-pixel ``|x - ref| / (|ref| + sqrt(eps))``, averaged over channels, ``(h, w)``."""
    x, r = _f64(img), _f64(ref)
    return (np.abs(x - r) / (np.abs(r) + np.sqrt(eps))).mean(axis=2)


def error_map_rgb(err: np.ndarray, vmax: float = 0.5, cmap: str = "inferno") -> np.ndarray:
    """An error map ``(h, w)`` -> ``(h, w, 3)`` uint8 through a matplotlib colour map, clipped at
    ``vmax``."""
    from matplotlib import colormaps

    x = np.clip(np.nan_to_num(err) / vmax, 0.0, 1.0)
    return (colormaps[cmap](x)[..., :3] * 255 + 0.5).astype(np.uint8)


def signed_error_map_rgb(img, ref, vmax: float = 0.5, eps: float = EPS) -> np.ndarray:
    """Signed relative error (mean over channels), blue = too dark, red = too bright, uint8."""
    from matplotlib import colormaps

    x, r = _f64(img).mean(2), _f64(ref).mean(2)
    e = (x - r) / (np.abs(r) + np.sqrt(eps))
    y = np.clip(0.5 + 0.5 * e / vmax, 0.0, 1.0)
    return (colormaps["RdBu_r"](y)[..., :3] * 255 + 0.5).astype(np.uint8)
