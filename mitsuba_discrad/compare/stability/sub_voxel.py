"""Features smaller than a voxel: the room's lamp inside its shade, the table legs.

The room solved at voxel resolutions 16 to 64 (128 in the full preset): per shape, the mean
brightness of the hybrid's pixels of that shape (image-space masks from the ``shape_index`` AOV)
against the path tracer's, as the voxel grows past the lamp's radius.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import charts
from .. import metrics as M
from .common import hybrid, path_image, png, reference, solve
from .config import TITLES


def shape_id_image(model, res) -> np.ndarray:
    """Per pixel, the id of the shape seen (``""`` where nothing is hit), ``(h, w)``."""
    import mitsuba as mi

    raw, _ = path_image(model, res, 1, 3, {"type": "aov", "aovs": "s:shape_index"})
    index = np.rint(np.asarray(raw)[..., 0]).astype(np.int64)
    shapes = model.mi_scene.shapes()
    registry = np.array(mi.ShapePtr(shapes), dtype=np.int64)
    names = {int(r): (sh.id() or f"shape-{i}")
             for i, (r, sh) in enumerate(zip(registry, shapes, strict=True))}
    out = np.full(index.shape, "", dtype=object)
    for r, name in names.items():
        out[index == r] = name
    return out


def compute_sub_voxel(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene

    model = load_scene("room")
    res_img = base["res"]
    ref = reference(model, res_img, cfg["ref_spp"])
    ids = shape_id_image(model, res_img)
    size = float(np.max(model.bbox[1] - model.bbox[0]))
    lamp = model.shape("lamp")
    lamp_r = float(np.max(np.linalg.norm(lamp.V - lamp.V.mean(0), axis=1)))
    shapes = [s for s in SUB_VOXEL_SHAPES if (ids == s).sum() >= 4]
    rows = []
    for r in cfg["resolutions"]:
        res = solve(model, resolution=r, sphere_radius=cfg["sphere_radius"])
        img, _ = hybrid(model, res, res_img, cfg["spp"])
        per = {s: M.masked_metrics(img, ref["image"], ids == s, ref["variance"]) for s in shapes}
        rows.append({"resolution": r, "voxel_size": size / r, "seconds": res.seconds["total"],
                     "shapes": per, "image": M.all_metrics(img, ref["image"], ref["variance"]),
                     "solver_shape_means": {x["id"]: x["mean_radiance"]
                                            for x in res.shape_means()}})
        if r in (cfg["resolutions"][0], cfg["resolutions"][-1]):
            png(img, out / f"room-discrad-r{r}.png")
    png(ref["image"], out / "room-reference.png")
    return {"rows": rows, "shapes": shapes, "lamp_radius": lamp_r, "scene_size": size,
            "pixels": {s: int((ids == s).sum()) for s in shapes},
            "stills": [f"room-discrad-r{cfg['resolutions'][0]}.png",
                       f"room-discrad-r{cfg['resolutions'][-1]}.png", "room-reference.png"]}


SUB_VOXEL_SHAPES = ("lampshade", "table-top", "table-leg-0", "table-leg-1", "table-leg-2",
                    "table-leg-3", "ceiling", "floor", "wall-0", "wall-1", "wall-2", "wall-3")


def _sv_ratio(row, sid):
    return row["shapes"][sid]["brightness_ratio"]


def plot_sub_voxel(d: dict, out: Path) -> list[str]:
    x = [row["voxel_size"] / d["lamp_radius"] for row in d["rows"]]
    series = [{"x": x, "y": [_sv_ratio(row, s) for row in d["rows"]], "label": s,
               "style": "-o" if s in ("lampshade", "table-top") or s.startswith("table-leg")
               else ":."} for s in d["shapes"]]
    files = [charts.xy_chart(series, out / "sub_voxel.png",
                             "voxel size / lamp radius",
                             "discrad / path, mean brightness of the shape's pixels",
                             TITLES["sub-voxel"], logx=True, logy=True, hlines=[(1.0, "exact")],
                             note="room, image-space per-shape masks (shape_index AOV)")]
    files.append(charts.image_grid([(str(out / s), s) for s in d["stills"]],
                                   out / "sub_voxel_stills.png", ncols=3))
    return files


def verdict_sub_voxel(d: dict) -> str:
    coarse, fine = d["rows"][0], d["rows"][-1]
    legs = [s for s in d["shapes"] if s.startswith("table-leg")]
    big = [s for s in d["shapes"] if s in ("floor", "ceiling") or s.startswith("wall")]

    def rng(row, ss):
        v = [_sv_ratio(row, s) for s in ss]
        return f"{min(v):.2f}-{max(v):.2f}x" if v else "n/a"

    text = ""
    if "lampshade" in d["shapes"]:
        text += (f"The lampshade (lit from inside by a lamp of radius "
                 f"{100 * d['lamp_radius']:.0f} cm) shows {_sv_ratio(coarse, 'lampshade'):.2f}x "
                 f"the path tracer's brightness with {100 * coarse['voxel_size']:.0f} cm voxels "
                 f"and {_sv_ratio(fine, 'lampshade'):.2f}x with "
                 f"{100 * fine['voxel_size']:.1f} cm. ")
    text += (f"The table legs go from {rng(coarse, legs)} to {rng(fine, legs)}; the walls, "
             f"floor and ceiling from {rng(coarse, big)} to {rng(fine, big)} "
             f"(whole-image relMSE {coarse['image']['relmse_vs_truth']:.2e} -> "
             f"{fine['image']['relmse_vs_truth']:.2e}).")
    return text
