"""Rendering a solved scene (hybrid or preview) or a path-traced image, and writing pictures.

Images are linear radiance (``(h, w, 3) float32``); :func:`write_images` writes the linear EXR and
a tone-mapped sRGB PNG (and the seed's BMP on request).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import DiscradError, ParameterError
from ..files import read_exr, write_exr  # noqa: F401  (read_exr: part of this module's API)

INTEGRATORS = {"discrad": "discrad", "preview": "discrad_preview", "path": "path"}


def parse_res(res: str | None):
    """``"WxH"`` -> (W, H); None -> None."""
    if res is None:
        return None
    try:
        w, h = (int(x) for x in res.lower().split("x"))
    except ValueError:
        raise ParameterError("res", res, f"expects WxH (e.g. 256x256), got {res!r}") from None
    if w < 1 or h < 1 or w * h > 1 << 26:
        raise ParameterError("res", res, f"{res!r} is out of range")
    return w, h


def make_sensor(mi_scene, res=None, spp: int = 16, seed: int = 0):
    """A copy of the scene's first (perspective) sensor at resolution ``res`` with ``spp``."""
    import mitsuba as mi

    sensors = mi_scene.sensors()
    if not sensors:
        raise DiscradError("the scene has no sensor (camera) to render from")
    s = sensors[0]
    params = mi.traverse(s)
    if "x_fov" not in params:
        raise DiscradError(f"only perspective sensors can be re-framed; this scene's sensor is "
                           f"{s.class_name()}")
    size = s.film().crop_size()
    w, h = res if res is not None else (int(size[0]), int(size[1]))
    return mi.load_dict({
        "type": "perspective", "fov": float(params["x_fov"][0]), "fov_axis": "x",
        "to_world": mi.ScalarTransform4f(
            np.array(s.world_transform().matrix, dtype=np.float64).reshape(4, 4).tolist()),
        "near_clip": float(params["near_clip"]) if "near_clip" in params else 1e-2,
        "far_clip": float(params["far_clip"]) if "far_clip" in params else 1e4,
        "film": {"type": "hdrfilm", "width": int(w), "height": int(h),
                 "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
    })


def integrator_dict(kind: str, facets: bool = False, max_depth: int | None = None) -> dict:
    if kind not in INTEGRATORS:
        raise ParameterError("kind", kind, f"{kind!r} is not allowed; allowed: "
                             f"{', '.join(INTEGRATORS)}")
    d = {"type": INTEGRATORS[kind]}
    if kind == "path":
        d["max_depth"] = -1 if max_depth is None else max_depth
    elif facets:
        d["facets"] = True
    if kind == "discrad" and max_depth is not None:
        d["max_depth"] = max_depth
    return d


def render_image(mi_scene, integrator: dict, sensor, spp: int, seed: int = 0) -> tuple:
    """Render; returns (image (h, w, 3) float32, seconds) with the kernel's work finished."""
    import drjit as dr
    import mitsuba as mi

    integ = mi.load_dict(integrator)
    t0 = time.perf_counter()
    img = mi.render(mi_scene, sensor=sensor, integrator=integ, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    seconds = time.perf_counter() - t0
    return np.array(img, dtype=np.float32), seconds


def render_solution(scene_model, solution, kind: str = "discrad", spp: int = 16, res=None,
                    facets: bool = False, seed: int = 0, max_depth: int | None = None) -> dict:
    """Render a solved scene: substitute the solution's meshes, then render.

    ``solution`` is a :class:`~mitsuba_discrad.solution.format.Solution` (in memory: nothing is
    read or written) or a solution directory.

    Returns ``{"image", "seconds": {"load", "render"}, "spp", "resolution"}``.
    """
    from ..solution.binding import substitute

    t0 = time.perf_counter()
    scene = substitute(scene_model, solution)
    sensor = make_sensor(scene_model.mi_scene, res, spp, seed)
    load = time.perf_counter() - t0
    img, secs = render_image(scene, integrator_dict(kind, facets, max_depth), sensor, spp, seed)
    return {"image": img, "seconds": {"load": load, "render": secs}, "spp": spp,
            "resolution": [img.shape[1], img.shape[0]]}


def tonemap(img: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance -> 8-bit sRGB (clamped), (h, w, 3) uint8."""
    x = np.clip(np.nan_to_num(img * exposure), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (srgb * 255 + 0.5).astype(np.uint8)


def write_images(img: np.ndarray, out_exr, bmp: bool = False, exposure: float = 1.0) -> dict:
    """Write ``OUT.exr`` (linear), ``OUT.png`` (tone-mapped sRGB), optionally ``OUT.bmp``."""
    from PIL import Image

    out = Path(out_exr)
    if out.suffix.lower() != ".exr":
        raise ParameterError("out_exr", out_exr, f"must name an .exr file, got {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_exr(img, out)
    files = {"exr": str(out), "png": str(out.with_suffix(".png"))}
    ldr = Image.fromarray(tonemap(img, exposure))
    ldr.save(files["png"])
    if bmp:
        files["bmp"] = str(out.with_suffix(".bmp"))
        ldr.save(files["bmp"])
    return files


