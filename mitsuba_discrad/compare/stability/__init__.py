"""The stability suite: where each method fails, one figure and a short verdict per item.

Each item has a compute step (``compute_<item>(out_dir, cfg, base) -> dict``, saved as
``data.json`` with its stills) and a plot step (``plot_<item>(data, out_dir) -> [png]``) plus a
verdict (``verdict_<item>(data) -> str``) written from the measured numbers only, in one module
per item (shared helpers in :mod:`.common`, settings and titles in :mod:`.config`).
:func:`compute` and :func:`plot` dispatch on the item name; :func:`plot` also writes the item's
``README.md``.

Items (:data:`ITEMS`): ``thin-wall`` (leaks as the wall thins below a voxel), ``sub-voxel``
(features smaller than a voxel: the room's lamp inside its shade, the table legs),
``reflectance`` (furnace up to rho = 0.99: sweeps and error), ``ray-effect`` (error versus
direction count, direct light gathered or shot), ``corners`` (dark corner lines, with and
without simple-point removal), ``caustics`` (what the hybrid misses under the glass sphere,
in a mask), ``spot-shadow`` (a sphere's shadow under a spot light, solve resolutions
16-64), ``tiny-light`` (a small bright light at constant power: path tracer noise versus
discrad), ``window-pane`` (a room lit by the sun through a thindielectric pane, specular on
and off, against a light tracer), ``blotches`` (the blurred relMSE on the room, per
render mode, against path and path + OIDN).  Other figures (:data:`FIGURES`):
``image-resolution`` (discrad versus path as the image grows), ``walkthrough`` (one solve
and N views against N path / path + OIDN frames), ``error-estimate`` (the solve's error
estimate against its true error versus path, per quality level, on the bundled scenes).
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from ...files import write_json
from .blotches import compute_blotches, plot_blotches, verdict_blotches
from .caustics import compute_caustics, plot_caustics, verdict_caustics
from .config import CONFIG, TITLES
from .corners import compute_corners, plot_corners, verdict_corners
from .error_estimate import compute_error_estimate, plot_error_estimate, verdict_error_estimate
from .image_resolution import (
    compute_image_resolution,
    plot_image_resolution,
    verdict_image_resolution,
)
from .ray_effect import compute_ray_effect, plot_ray_effect, verdict_ray_effect
from .reflectance import compute_reflectance, plot_reflectance, verdict_reflectance
from .spot_shadow import compute_spot_shadow, plot_spot_shadow, verdict_spot_shadow
from .sub_voxel import compute_sub_voxel, plot_sub_voxel, verdict_sub_voxel
from .thin_wall import compute_thin_wall, plot_thin_wall, verdict_thin_wall
from .tiny_light import compute_tiny_light, plot_tiny_light, verdict_tiny_light
from .walkthrough import compute_walkthrough, plot_walkthrough, verdict_walkthrough
from .window_pane import compute_window_pane, plot_window_pane, verdict_window_pane

__all__ = ["CONFIG", "FIGURES", "ITEMS", "TITLES", "compute", "entry", "folder", "plot"]

ITEMS = {
    "thin-wall": (compute_thin_wall, plot_thin_wall, verdict_thin_wall),
    "sub-voxel": (compute_sub_voxel, plot_sub_voxel, verdict_sub_voxel),
    "reflectance": (compute_reflectance, plot_reflectance, verdict_reflectance),
    "ray-effect": (compute_ray_effect, plot_ray_effect, verdict_ray_effect),
    "corners": (compute_corners, plot_corners, verdict_corners),
    "caustics": (compute_caustics, plot_caustics, verdict_caustics),
    "tiny-light": (compute_tiny_light, plot_tiny_light, verdict_tiny_light),
    "spot-shadow": (compute_spot_shadow, plot_spot_shadow, verdict_spot_shadow),
    "window-pane": (compute_window_pane, plot_window_pane, verdict_window_pane),
    "blotches": (compute_blotches, plot_blotches, verdict_blotches),
}

FIGURES = {
    "image-resolution": (compute_image_resolution, plot_image_resolution,
                         verdict_image_resolution),
    "walkthrough": (compute_walkthrough, plot_walkthrough, verdict_walkthrough),
    "error-estimate": (compute_error_estimate, plot_error_estimate, verdict_error_estimate),
}


def folder(item: str) -> str:
    """The report folder of a stability item or a figure."""
    return f"figure-{item}" if item in FIGURES else f"stability-{item}"


def entry(item: str) -> tuple:
    """``(compute, plot, verdict)`` of a stability item or a figure."""
    return ITEMS[item] if item in ITEMS else FIGURES[item]


def compute(item: str, out_dir, preset: str = "quick") -> dict:
    """The compute step of one item: writes ``data.json`` (and stills) into ``out_dir``."""
    out = Path(out_dir)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    base = CONFIG[preset]
    cfg = base[item]
    t0 = time.perf_counter()
    data = entry(item)[0](out, cfg, base)
    data.update({"item": item, "title": TITLES[item], "preset": preset, "config": cfg,
                 "res": list(base["res"]), "ref_spp": base["ref_spp"],
                 "seconds": time.perf_counter() - t0,
                 "created": time.strftime("%Y-%m-%d %H:%M:%S")})
    write_json(data, out / "data.json")
    return data


def plot(item: str, out_dir) -> dict:
    """The plot step: charts + verdict + the item's README.md; returns ``{verdict, charts}``."""
    out = Path(out_dir)
    data = json.loads((out / "data.json").read_text())
    _, plot_fn, verdict_fn = entry(item)
    files = plot_fn(data, out)
    verdict = verdict_fn(data)
    lines = [f"# {TITLES[item]}", "", verdict, ""]
    lines += [f"![{Path(f).stem}]({Path(f).name})" for f in files]
    lines += ["", f"Computed {data['created']} ({data['preset']} preset, "
              f"{data['seconds']:.0f} s); numbers in [data.json](data.json).", ""]
    (out / "README.md").write_text("\n".join(lines))
    info = {"verdict": verdict, "charts": [Path(f).name for f in files]}
    write_json(info, out / "plot.json")
    return info
