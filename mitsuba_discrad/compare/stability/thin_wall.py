"""Thin-wall leak: light in the dark room as the wall between two rooms thins below a voxel.

``scenes/thin-wall.xml`` at wall thicknesses from 4 to 0.04 voxels: the brightest and mean
radiance of the dark room's elements against the lit room's mean (0 is exact: the rooms are
sealed), the hybrid's view of the dark room, and the path tracer on the thinnest wall.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import charts
from .common import hybrid, mean_rgb, path_image, png, solve
from .config import TITLES


def compute_thin_wall(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene

    h = cfg["voxel_size"]
    rows = []
    for f in cfg["thickness_voxels"]:
        t = f * h
        model = load_scene("thin-wall", wall_thickness=f"{t:.9g}")
        res = solve(model, voxel_size=h, sphere_radius=cfg["sphere_radius"])
        els, L = res.elements, res.L
        ids = els.shape_ids
        dark_shapes = [ids.index(s) for s in ("dark-room", "dark-floor")]
        dark_x = np.sign(np.mean(model.shape("dark-room").V[:, 0]))
        wall = ids.index("wall")
        dark_face = (els.shape == wall) & (els.n[:, 0] * dark_x > 0.5)
        dark = np.isin(els.shape, dark_shapes) | dark_face
        lit = els.shape == ids.index("lit-room")
        img, _ = hybrid(model, res, cfg["res"], cfg["spp"])
        rows.append({
            "thickness": t, "thickness_voxels": f, "elements": len(els),
            "dark_elements": int(dark.sum()),
            "dark_max_radiance": float(L[dark].max()) if dark.any() else 0.0,
            "dark_mean_radiance": float(np.average(L[dark].mean(1), weights=els.area[dark])),
            "lit_mean_radiance": float(np.average(L[lit].mean(1), weights=els.area[lit])),
            "dark_view_mean": mean_rgb(img), "dark_view_max": float(np.max(img))})
        png(img, out / f"dark-view-{f:g}.png", 4.0)
    # the path tracer on the thinnest wall, for comparison
    model = load_scene("thin-wall", wall_thickness=f"{cfg['thickness_voxels'][-1] * h:.9g}")
    pimg, secs = path_image(model, cfg["res"], 64)
    return {"rows": rows, "voxel_size": h,
            "path_thinnest": {"spp": 64, "mean": mean_rgb(pimg), "max": float(np.max(pimg))}}


def plot_thin_wall(d: dict, out: Path) -> list[str]:
    r = d["rows"]
    x = [row["thickness_voxels"] for row in r]
    leak = [row["dark_max_radiance"] / row["lit_mean_radiance"] for row in r]
    view = [row["dark_view_mean"] / row["lit_mean_radiance"] for row in r]
    return [charts.xy_chart(
        [{"x": x, "y": leak, "label": "brightest dark-room element / lit-room mean"},
         {"x": x, "y": view, "label": "dark-view image mean (hybrid) / lit-room mean",
          "style": "--s"}],
        out / "thin_wall.png", "wall thickness (voxels)", "leaked radiance (relative)",
        TITLES["thin-wall"], logx=True,
        note=f"voxel {d['voxel_size']:.4g} m; 0 is exact (the rooms are sealed)")]


def verdict_thin_wall(d: dict) -> str:
    r = d["rows"]
    worst = max(r, key=lambda row: row["dark_max_radiance"] / row["lit_mean_radiance"])
    rel = worst["dark_max_radiance"] / worst["lit_mean_radiance"]
    thin = min(row["thickness_voxels"] for row in r)
    view = max(row["dark_view_max"] for row in r)
    if rel == 0 and view == 0:
        return (f"No leak: from {max(row['thickness_voxels'] for row in r):g} voxels down to "
                f"{thin:g} voxel, every dark-room element and every pixel of the dark view is "
                f"exactly 0, as in the path tracer (mean {d['path_thinnest']['mean']:.3g}); "
                f"elements of different shapes or orientations are never merged in a voxel.")
    return (f"Leak: the brightest dark-room element reaches {rel:.3g} of the lit room's mean "
            f"radiance at {worst['thickness_voxels']:g} voxel; the dark view's brightest pixel "
            f"is {view:.3g} (path tracer: {d['path_thinnest']['max']:.3g}).")
