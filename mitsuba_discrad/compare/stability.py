"""The stability suite: where each method fails, one figure and a short verdict per item.

Each item has a compute step (``compute_<item>(out_dir, cfg) -> dict``, saved as
``data.json`` with its stills) and a plot step (``plot_<item>(data, out_dir) -> [png]``) plus a
verdict (``verdict_<item>(data) -> str``) written from the measured numbers only.
:func:`compute` and :func:`plot` dispatch on the item name; :func:`plot` also writes the item's
``README.md``.

Items (:data:`ITEMS`): ``thin-wall`` (leaks as the wall thins below a voxel), ``sub-voxel``
(features smaller than a voxel: the room's lamp inside its shade, the table legs),
``reflectance`` (furnace up to rho = 0.99: sweeps and error), ``ray-effect`` (error versus
direction count, direct light gathered or shot), ``corners`` (dark corner lines, with and
without simple-point removal), ``caustics`` (what the hybrid misses under the glass sphere,
in a mask), ``tiny-light`` (a small bright light at constant power: path tracer noise versus
discrad).
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from . import charts
from . import metrics as M

#: per-preset settings of each item
CONFIG = {
    "quick": {
        "res": (128, 128), "ref_spp": 1024,
        "thin-wall": {"voxel_size": 1 / 16, "thickness_voxels": [4, 2, 1, 0.5, 0.25, 0.04],
                      "res": (64, 64), "spp": 16, "sphere_radius": 4.0},
        "sub-voxel": {"resolutions": [16, 24, 32, 48, 64], "ref_spp": 2048, "spp": 32,
                      "sphere_radius": 4.0},
        "reflectance": {"rhos": [0.5, 0.8, 0.9, 0.95, 0.99], "resolution": 12,
                        "sphere_radius": 3.0, "solvers": ["jacobi", "gauss-seidel"]},
        "ray-effect": {"radii": [1.5, 2.0, 3.0, 4.0, 6.0], "resolution": 32, "spp": 32},
        "corners": {"resolution": 32, "sphere_radius": 4.0, "spp": 64},
        "caustics": {"resolution": 48, "sphere_radius": 6.0, "spp": 64},
        "tiny-light": {"scales": [1.0, 0.25, 0.05], "path_spp": [16, 64, 256],
                       "resolution": 32, "sphere_radius": 4.0, "spp": 32},
        "image-resolution": {"sizes": [128, 256, 512],
                             "ref_spp": {"128": 1024, "256": 1024, "512": 512},
                             "path_spp": [4, 16, 64, 256], "repeats": 2,
                             "discrad": [{"resolution": 24, "sphere_radius": 3.0, "spp": 64},
                                         {"resolution": 48, "sphere_radius": 6.0, "spp": 64,
                                          "mesh": "uniform"}]},
    },
    "full": {
        "res": (256, 256), "ref_spp": 4096,
        "thin-wall": {"voxel_size": 1 / 32, "thickness_voxels": [4, 2, 1, 0.5, 0.25, 0.1, 0.04],
                      "res": (128, 128), "spp": 32, "sphere_radius": 6.0},
        "sub-voxel": {"resolutions": [16, 24, 32, 48, 64, 96, 128], "ref_spp": 8192, "spp": 64,
                      "sphere_radius": 6.0},
        "reflectance": {"rhos": [0.5, 0.8, 0.9, 0.95, 0.98, 0.99], "resolution": 16,
                        "sphere_radius": 4.0, "solvers": ["jacobi", "gauss-seidel"]},
        "ray-effect": {"radii": [1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0], "resolution": 48,
                       "spp": 64},
        "corners": {"resolution": 48, "sphere_radius": 6.0, "spp": 128},
        "caustics": {"resolution": 64, "sphere_radius": 6.0, "spp": 128},
        "tiny-light": {"scales": [1.0, 0.25, 0.1, 0.03], "path_spp": [16, 64, 256, 1024],
                       "resolution": 48, "sphere_radius": 6.0, "spp": 64},
        "image-resolution": {"sizes": [128, 256, 512, 1024],
                             "ref_spp": {"128": 4096, "256": 4096, "512": 2048, "1024": 1024},
                             "path_spp": [4, 16, 64, 256, 1024], "repeats": 3,
                             "discrad": [{"resolution": 24, "sphere_radius": 3.0, "spp": 32},
                                         {"resolution": 48, "sphere_radius": 6.0, "spp": 32,
                                          "mesh": "uniform"},
                                         {"resolution": 64, "sphere_radius": 6.0, "spp": 32,
                                          "mesh": "uniform"}]},
    },
}

TITLES = {
    "thin-wall": "Thin-wall leak: light in the dark room as the wall thins below a voxel",
    "sub-voxel": "Features smaller than a voxel: the room's lamp, lampshade and table legs",
    "reflectance": "Reflectance up to 0.99: sweeps and error in the furnace",
    "ray-effect": "Few directions: the ray effect (error versus direction count)",
    "corners": "Dark corner lines, with and without simple-point removal",
    "caustics": "Caustics under the glass sphere: what the hybrid misses",
    "tiny-light": "A tiny bright light: path-tracer noise versus discrad",
}


# --------------------------------------------------------------------------------------------
# helpers


def _solve(model, **params):
    from ..solve.pipeline import Params, solve_scene

    return solve_scene(model, Params(**params))


def _hybrid(model, result, res, spp, mesh_params=None, seed=7):
    """Display meshes + a temporary solution + the hybrid render; (image, seconds)."""
    from ..display import meshes as display
    from ..render.images import render_solution
    from ..solution import format as solution

    mp = mesh_params or display.MeshParams()
    t0 = time.perf_counter()
    meshes = display.display_meshes(result, mp)
    tmp = Path(tempfile.mkdtemp(prefix="discrad-stab-"))
    try:
        solution.write(result, tmp, meshes, mp)
        r = render_solution(model, tmp, "discrad", spp, tuple(res), seed=seed)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return r["image"], time.perf_counter() - t0


def _path(model, res, spp, seed=11, integrator=None):
    from ..render import images as R

    sensor = R.make_sensor(model.mi_scene, tuple(res), spp, seed)
    return R.render_image(model.mi_scene, integrator or R.integrator_dict("path"), sensor, spp,
                          seed)


def _reference(model, res, spp):
    from .references import reference_image

    return reference_image(model, spp, tuple(res))


def _png(img, path: Path, exposure: float = 1.0) -> str:
    from PIL import Image

    from ..render.images import tonemap

    Image.fromarray(tonemap(img, exposure)).save(path)
    return path.name


def _aov(model, res, aov: str, spp: int = 4):
    """An AOV image (``geo_normal``, ``position``, ...) of the scene's first sensor."""
    img, _ = _path(model, res, spp, 3, {"type": "aov", "aovs": f"a:{aov}"})
    return np.asarray(img)[..., :3]


def _mean_rgb(x) -> float:
    return float(np.mean(np.asarray(x)))


# --------------------------------------------------------------------------------------------
# thin wall


def compute_thin_wall(out: Path, cfg: dict, base: dict) -> dict:
    from .. import load_scene

    h = cfg["voxel_size"]
    rows = []
    for f in cfg["thickness_voxels"]:
        t = f * h
        model = load_scene("thin-wall", wall_thickness=f"{t:.9g}")
        res = _solve(model, voxel_size=h, sphere_radius=cfg["sphere_radius"])
        els, L = res.elements, res.L
        ids = els.shape_ids
        dark_shapes = [ids.index(s) for s in ("dark-room", "dark-floor")]
        dark_x = np.sign(np.mean(model.shape("dark-room").V[:, 0]))
        wall = ids.index("wall")
        dark_face = (els.shape == wall) & (els.n[:, 0] * dark_x > 0.5)
        dark = np.isin(els.shape, dark_shapes) | dark_face
        lit = els.shape == ids.index("lit-room")
        img, _ = _hybrid(model, res, cfg["res"], cfg["spp"])
        rows.append({
            "thickness": t, "thickness_voxels": f, "elements": len(els),
            "dark_elements": int(dark.sum()),
            "dark_max_radiance": float(L[dark].max()) if dark.any() else 0.0,
            "dark_mean_radiance": float(np.average(L[dark].mean(1), weights=els.area[dark])),
            "lit_mean_radiance": float(np.average(L[lit].mean(1), weights=els.area[lit])),
            "dark_view_mean": _mean_rgb(img), "dark_view_max": float(np.max(img))})
        _png(img, out / f"dark-view-{f:g}.png", 4.0)
    # the path tracer on the thinnest wall, for comparison
    model = load_scene("thin-wall", wall_thickness=f"{cfg['thickness_voxels'][-1] * h:.9g}")
    pimg, secs = _path(model, cfg["res"], 64)
    return {"rows": rows, "voxel_size": h,
            "path_thinnest": {"spp": 64, "mean": _mean_rgb(pimg), "max": float(np.max(pimg))}}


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


# --------------------------------------------------------------------------------------------
# features smaller than a voxel (room)


def shape_id_image(model, res) -> np.ndarray:
    """Per pixel, the id of the shape seen (``""`` where nothing is hit), ``(h, w)``."""
    import mitsuba as mi

    raw, _ = _path(model, res, 1, 3, {"type": "aov", "aovs": "s:shape_index"})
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
    from .. import load_scene

    model = load_scene("room")
    res_img = base["res"]
    ref = _reference(model, res_img, cfg["ref_spp"])
    ids = shape_id_image(model, res_img)
    size = float(np.max(model.bbox[1] - model.bbox[0]))
    lamp = model.shape("lamp")
    lamp_r = float(np.max(np.linalg.norm(lamp.V - lamp.V.mean(0), axis=1)))
    shapes = [s for s in SUB_VOXEL_SHAPES if (ids == s).sum() >= 4]
    rows = []
    for r in cfg["resolutions"]:
        res = _solve(model, resolution=r, sphere_radius=cfg["sphere_radius"])
        img, _ = _hybrid(model, res, res_img, cfg["spp"])
        per = {s: M.masked_metrics(img, ref["image"], ids == s, ref["variance"]) for s in shapes}
        rows.append({"resolution": r, "voxel_size": size / r, "seconds": res.seconds["total"],
                     "shapes": per, "image": M.all_metrics(img, ref["image"], ref["variance"]),
                     "solver_shape_means": {x["id"]: x["mean_radiance"]
                                            for x in res.shape_means()}})
        if r in (cfg["resolutions"][0], cfg["resolutions"][-1]):
            _png(img, out / f"room-discrad-r{r}.png")
    _png(ref["image"], out / "room-reference.png")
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


# --------------------------------------------------------------------------------------------
# reflectance up to 0.99 (furnace)


def compute_reflectance(out: Path, cfg: dict, base: dict) -> dict:
    from .. import load_scene

    rows = []
    for rho in cfg["rhos"]:
        model = load_scene("furnace", rho=f"{rho:.9g}")
        exact = 1.0 / (1.0 - rho)
        for solver in cfg["solvers"]:
            res = _solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"],
                         solver=solver)
            L = res.L.mean(1)
            rel = np.abs(L - exact) / exact
            rows.append({"rho": rho, "solver": solver, "iterations": res.solve.iterations,
                         "converged": bool(res.solve.converged), "exact": exact,
                         "mean": float(np.average(L, weights=res.elements.area)),
                         "max_rel_error": float(rel.max()),
                         "mean_rel_error": float(np.average(rel, weights=res.elements.area)),
                         "solve_seconds": res.seconds["solve"], "tol": res.params.tol,
                         "max_iterations": res.params.max_iterations})
    return {"rows": rows}


def plot_reflectance(d: dict, out: Path) -> list[str]:
    series = []
    for solver in sorted({r["solver"] for r in d["rows"]}):
        rs = [r for r in d["rows"] if r["solver"] == solver]
        x = [1 / (1 - r["rho"]) for r in rs]
        series.append({"x": x, "y": [r["iterations"] for r in rs],
                       "label": f"{solver}: sweeps"})
        series.append({"x": x, "y": [max(r["max_rel_error"], 1e-9) for r in rs],
                       "label": f"{solver}: max relative error", "style": "--s"})
    return [charts.xy_chart(series, out / "reflectance.png", "1 / (1 - rho)",
                            "sweeps; max relative error", TITLES["reflectance"], logx=True,
                            logy=True, note="exact: Le / (1 - rho); stopping at the default "
                            f"tol {d['rows'][0]['tol']:g}")]


def verdict_reflectance(d: dict) -> str:
    parts = []
    for solver in sorted({r["solver"] for r in d["rows"]}):
        rs = sorted((r for r in d["rows"] if r["solver"] == solver), key=lambda r: r["rho"])
        a, b = rs[0], rs[-1]
        ea = abs(a["mean"] - a["exact"]) / a["exact"]
        eb = abs(b["mean"] - b["exact"]) / b["exact"]
        trend = "grows" if eb > 1.5 * ea else ("shrinks" if eb < ea / 1.5 else "stays")
        parts.append(f"{solver} needs {a['iterations']} sweeps at rho {a['rho']:g} and "
                     f"{b['iterations']} at {b['rho']:g}"
                     + ("" if b["converged"] else " (not converged)")
                     + f"; the mean radiance's error {trend} from {ea:.1e} to {eb:.1e}")
    worst = max(d["rows"], key=lambda r: r["max_rel_error"])
    rhos = [r["rho"] for r in d["rows"]]
    grow = (1 - min(rhos)) / (1 - max(rhos))
    return ("; ".join(parts) + f" (1 / (1 - rho) grows {grow:.0f}x). Single elements are off "
            f"by up to {worst['max_rel_error']:.1e} (rho {worst['rho']:g}, {worst['solver']}); "
            f"stopping at a relative change of {d['rows'][0]['tol']:g} between sweeps leaves "
            f"an error of order tol x rho / (1 - rho).")


# --------------------------------------------------------------------------------------------
# few directions (the ray effect)


def compute_ray_effect(out: Path, cfg: dict, base: dict) -> dict:
    from .. import load_scene

    model = load_scene("cornell-box")
    ref = _reference(model, base["res"], base["ref_spp"])
    rows = []
    for mode in ("shoot", "discrete"):
        for R in cfg["radii"]:
            res = _solve(model, resolution=cfg["resolution"], sphere_radius=R, direct=mode)
            img, _ = _hybrid(model, res, base["res"], cfg["spp"])
            m = M.all_metrics(img, ref["image"], ref["variance"])
            rows.append({"direct": mode, "sphere_radius": R,
                         "directions": res.transport.directions,
                         "solve_seconds": res.seconds["total"], **m})
            if R == cfg["radii"][0] or R == cfg["radii"][-1]:
                _png(img, out / f"{mode}-R{R:g}.png")
    _png(ref["image"], out / "reference.png")
    return {"rows": rows, "radii": cfg["radii"], "resolution": cfg["resolution"]}


def plot_ray_effect(d: dict, out: Path) -> list[str]:
    series = []
    for mode in ("shoot", "discrete"):
        rs = [r for r in d["rows"] if r["direct"] == mode]
        series.append({"x": [r["directions"] for r in rs],
                       "y": [max(r["relmse_vs_truth"], 1e-9) for r in rs],
                       "label": f"direct {mode}: relMSE"})
    files = [charts.xy_chart(series, out / "ray_effect.png", "directions (half sphere: "
                             "lines transport)", "relMSE (reference noise removed)",
                             TITLES["ray-effect"], logx=True, logy=True)]
    lo, hi = d["radii"][0], d["radii"][-1]
    panels = [(str(out / f"{m}-R{R:g}.png"), f"direct {m}, R {R:g}")
              for m in ("discrete", "shoot") for R in (lo, hi)]
    files.append(charts.image_grid(panels + [(str(out / "reference.png"), "reference")],
                                   out / "ray_effect_stills.png", ncols=5))
    return files


def verdict_ray_effect(d: dict) -> str:
    def at(mode, k):
        rs = sorted((r for r in d["rows"] if r["direct"] == mode), key=lambda r: r["directions"])
        return rs[k]

    d0, d1, s0, s1 = at("discrete", 0), at("discrete", -1), at("shoot", 0), at("shoot", -1)
    e = "relmse_vs_truth"
    gain = d0[e] / max(s0[e], 1e-12)
    return (f"Gathering the direct light along the directions (--direct discrete): relMSE "
            f"{d0[e]:.2e} with {d0['directions']} directions, {d1[e]:.2e} with "
            f"{d1['directions']} ({d0[e] / max(d1[e], 1e-12):.0f}x less with "
            f"{d1['directions'] / d0['directions']:.0f}x the directions). Shooting it (the "
            f"default): {s0[e]:.2e} with {s0['directions']} directions, {s1[e]:.2e} with "
            f"{s1['directions']}, " + (f"{gain:.0f}x below gathering at the fewest directions."
                                      if gain > 1 else "no better than gathering."))


# --------------------------------------------------------------------------------------------
# dark corner lines


def _shift(a: np.ndarray, dy: int, dx: int, fill) -> np.ndarray:
    """``out[y, x] = a[y + dy, x + dx]`` (``fill`` outside)."""
    out = np.full_like(a, fill)
    H, W = a.shape[:2]
    out[max(-dy, 0):H - max(dy, 0), max(-dx, 0):W - max(dx, 0)] = \
        a[max(dy, 0):H - max(-dy, 0), max(dx, 0):W - max(-dx, 0)]
    return out


def crease_mask(normals: np.ndarray, cos_limit: float = 0.85, grow: int = 1) -> np.ndarray:
    """Pixels near a crease: a neighbour (8-connected, then grown by ``grow`` pixels) whose
    geometric normal differs by more than ``acos(cos_limit)``, both being surface hits.

    ``normals`` is the box-filtered geometric-normal AOV: a pixel straddling a crease averages
    its normals to a shorter vector, which marks it too.
    """
    n = np.asarray(normals, np.float64)
    length = np.linalg.norm(n, axis=2)
    valid = length > 0.5
    u = n / np.maximum(length, 1e-12)[..., None]
    m = valid & (length < cos_limit)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                v = _shift(valid, dy, dx, False)
                w = _shift(u, dy, dx, 0.0)
                m |= valid & v & ((u * w).sum(2) < cos_limit)
    for _ in range(grow):
        g = m.copy()
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            g |= _shift(m, dy, dx, False)
        m = g
    return m & valid


CORNER_VARIANTS = (("plain", "keep"), ("plain", "remove-hidden"), ("restricted", "keep"),
                   ("restricted", "remove-hidden"))


def compute_corners(out: Path, cfg: dict, base: dict) -> dict:
    from PIL import Image

    from .. import load_scene
    from ..display.meshes import MeshParams

    model = load_scene("cornell-box")
    ref = _reference(model, base["res"], base["ref_spp"])
    mask = crease_mask(_aov(model, base["res"], "geo_normal"))
    Image.fromarray((mask * 255).astype(np.uint8)).save(out / "crease-mask.png")
    res = _solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"])
    rows = []
    for transfer, simple in CORNER_VARIANTS:
        img, secs = _hybrid(model, res, base["res"], cfg["spp"],
                            MeshParams(transfer=transfer, simple_points=simple))
        name = f"{transfer}-{simple}"
        _png(img, out / f"{name}.png")
        rows.append({"transfer": transfer, "simple_points": simple, "name": name,
                     "mask": M.masked_metrics(img, ref["image"], mask, ref["variance"]),
                     "outside": M.masked_metrics(img, ref["image"], ~mask, ref["variance"]),
                     "image": M.all_metrics(img, ref["image"], ref["variance"]),
                     "seconds": secs})
    _png(ref["image"], out / "reference.png")
    return {"rows": rows, "mask_pixels": int(mask.sum()), "resolution": cfg["resolution"]}


def plot_corners(d: dict, out: Path) -> list[str]:
    plt = charts._plt()
    rows = d["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), dpi=110)
    names = [r["name"] for r in rows]
    y = np.arange(len(rows))
    axes[0].barh(y, [r["mask"]["brightness_ratio"] for r in rows], color="C0")
    axes[0].axvline(1.0, color="k", lw=0.8)
    axes[0].set_yticks(y, names, fontsize=7)
    axes[0].set_xlabel("mean brightness / reference, near creases")
    axes[1].barh(y - 0.2, [r["mask"]["relmse_vs_truth"] for r in rows], 0.4, color="C3",
                 label="near creases")
    axes[1].barh(y + 0.2, [r["outside"]["relmse_vs_truth"] for r in rows], 0.4, color="C7",
                 label="elsewhere")
    axes[1].set_yticks(y, [""] * len(rows))
    axes[1].set_xlabel("relMSE")
    axes[1].legend(fontsize=7)
    fig.suptitle(TITLES["corners"] + f" ({d['mask_pixels']} crease pixels)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "corners.png")
    plt.close(fig)
    panels = [(str(out / f"{r['name']}.png"), r["name"]) for r in rows]
    panels += [(str(out / "reference.png"), "reference"), (str(out / "crease-mask.png"), "mask")]
    return [str(out / "corners.png"),
            charts.image_grid(panels, out / "corners_stills.png", ncols=3)]


def verdict_corners(d: dict) -> str:
    by = {r["name"]: r for r in d["rows"]}
    seed, seed_rm = by["plain-keep"], by["plain-remove-hidden"]
    ours, ours_rm = by["restricted-keep"], by["restricted-remove-hidden"]

    def b(r):
        return r["mask"]["brightness_ratio"]

    return (f"Near creases the seed's plain vertex average is {b(seed):.3f}x the reference "
            f"({b(seed_rm):.3f}x after removing hidden simple points; relMSE "
            f"{seed['mask']['relmse_vs_truth']:.2e} -> {seed_rm['mask']['relmse_vs_truth']:.2e}); "
            f"the restricted transfer gives {b(ours):.3f}x ({b(ours_rm):.3f}x with removal, "
            f"relMSE {ours['mask']['relmse_vs_truth']:.2e}).")


# --------------------------------------------------------------------------------------------
# caustics under the glass sphere


def compute_caustics(out: Path, cfg: dict, base: dict) -> dict:
    from PIL import Image

    from .. import load_scene

    model = load_scene("cornell-box-specular")
    ref = _reference(model, base["res"], base["ref_spp"])
    res = _solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"])
    img, secs = _hybrid(model, res, base["res"], cfg["spp"])
    glass = model.shape("glass-sphere")
    c = glass.V.mean(0)
    radius = float(np.max(np.linalg.norm(glass.V - c, axis=1)))
    floor = model.shape("floor")
    y0 = float(floor.V[:, 1].mean())
    pos = _aov(model, base["res"], "position", 1)
    nrm = _aov(model, base["res"], "geo_normal", 1)
    on_floor = (np.abs(pos[..., 1] - y0) < 1e-3 * radius + 1e-4) & (nrm[..., 1] > 0.9)
    dist = np.hypot(pos[..., 0] - c[0], pos[..., 2] - c[2])
    mask = on_floor & (dist < 1.5 * radius)
    Image.fromarray((mask * 255).astype(np.uint8)).save(out / "caustic-mask.png")
    _png(img, out / "discrad.png")
    _png(ref["image"], out / "reference.png")
    Image.fromarray(M.signed_error_map_rgb(img, ref["image"], 0.5)).save(out / "signed-error.png")
    mm = M.masked_metrics(img, ref["image"], mask, ref["variance"])
    rest = M.masked_metrics(img, ref["image"], ~mask, ref["variance"])
    refm = ref["image"][mask].mean() if mask.any() else 0.0
    # the caustic: where the reference is brighter than the hybrid in the mask
    missing = float(np.clip(ref["image"][mask] - img[mask], 0, None).sum()
                    / max(ref["image"][mask].sum(), 1e-12)) if mask.any() else 0.0
    return {"mask": mm, "outside": rest, "image": M.all_metrics(img, ref["image"],
                                                                ref["variance"]),
            "missing_fraction_in_mask": missing, "reference_mean_in_mask": float(refm),
            "sphere_radius": radius, "seconds": secs, "solve_seconds": res.seconds["total"]}


def plot_caustics(d: dict, out: Path) -> list[str]:
    panels = [(str(out / f), t) for f, t in (("reference.png", "reference (path)"),
                                             ("discrad.png", "discrad hybrid"),
                                             ("signed-error.png", "signed error (red: too "
                                              "bright, blue: too dark)"),
                                             ("caustic-mask.png", "mask: floor under the "
                                              "glass sphere"))]
    return [charts.image_grid(panels, out / "caustics.png", ncols=4, title=TITLES["caustics"])]


def verdict_caustics(d: dict) -> str:
    m = d["mask"]
    return (f"Under the glass sphere ({m['pixels']} floor pixels) the hybrid is "
            f"{m['brightness_ratio']:.2f}x the path tracer's brightness and misses "
            f"{100 * d['missing_fraction_in_mask']:.0f}% of the light there (relMSE "
            f"{m['relmse_vs_truth']:.2e} in the mask, {d['outside']['relmse_vs_truth']:.2e} "
            f"elsewhere)" + (": the caustic is missing (radiosity treats the glass as black, and "
                             "the hybrid traces specular paths only from the camera)."
                             if d["missing_fraction_in_mask"] > 0.1 else "."))


# --------------------------------------------------------------------------------------------
# a tiny bright light


def tiny_light_scene(out: Path, scale: float) -> Path:
    """The Cornell box with its light scaled by ``scale`` about its centre, the radiance
    multiplied by ``1 / scale^2`` (the same power); written as ``out/cbox-light-<scale>.xml``."""
    import xml.etree.ElementTree as ET

    from ..scene.model import resolve_scene

    src = resolve_scene("cornell-box")
    tree = ET.parse(src)
    root = tree.getroot()
    for s in root.iter("string"):
        if s.get("name") == "filename":
            s.set("value", str((src.parent / s.get("value")).resolve()))
    light = next(s for s in root.iter("shape") if s.get("id") == "light")
    V = np.array([[float(x) for x in line.split()[1:4]]
                  for line in open(next(s.get("value") for s in light.iter("string")
                                        if s.get("name") == "filename"))
                  if line.startswith("v ")])
    c = V.mean(0)
    tr = ET.SubElement(light, "transform", name="to_world")
    ET.SubElement(tr, "translate", value=f"{-c[0]:.9g}, {-c[1]:.9g}, {-c[2]:.9g}")
    ET.SubElement(tr, "scale", value=f"{scale:.9g}, 1, {scale:.9g}")
    ET.SubElement(tr, "translate", value=f"{c[0]:.9g}, {c[1]:.9g}, {c[2]:.9g}")
    rgb = next(e for e in light.iter("rgb") if e.get("name") == "radiance")
    rgb.set("value", ", ".join(f"{float(v) / scale**2:.9g}" for v in rgb.get("value").split(",")))
    path = out / f"cbox-light-{scale:g}.xml"
    tree.write(path)
    return path


def compute_tiny_light(out: Path, cfg: dict, base: dict) -> dict:
    from .. import load_scene
    from .sweep import interp_loglog

    rows = []
    for s in cfg["scales"]:
        xml = tiny_light_scene(out, s)
        model = load_scene(str(xml))
        ref = _reference(model, base["res"], base["ref_spp"])
        _path(model, base["res"], 1)  # warm-up
        path = []
        for spp in cfg["path_spp"]:
            img, secs = _path(model, base["res"], spp, seed=500 + spp)
            path.append({"spp": spp, "time": secs,
                         **M.all_metrics(img, ref["image"], ref["variance"])})
        row = {"scale": s, "path": path, "reference_noise": M.reference_noise(ref["image"],
                                                                             ref["variance"])}
        for mode in ("shoot", "discrete"):
            t0 = time.perf_counter()
            res = _solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"],
                         direct=mode)
            img, secs = _hybrid(model, res, base["res"], cfg["spp"])
            t = time.perf_counter() - t0
            m = M.all_metrics(img, ref["image"], ref["variance"])
            pe, extra = interp_loglog([p["time"] for p in path],
                                      [p["relmse_vs_truth"] for p in path], t)
            row[mode] = {"time": t, **m, "path_error_at_equal_time": pe,
                         "equal_time_error_ratio": pe / max(m["relmse_vs_truth"], 1e-12),
                         "extrapolated": extra}
            _png(img, out / f"discrad-{mode}-{s:g}.png")
        _png(ref["image"], out / f"reference-{s:g}.png")
        pimg, _ = _path(model, base["res"], cfg["path_spp"][0], seed=3)
        _png(pimg, out / f"path-{cfg['path_spp'][0]}-{s:g}.png")
        rows.append(row)
        xml.unlink()
    return {"rows": rows, "path_spp": cfg["path_spp"]}


def plot_tiny_light(d: dict, out: Path) -> list[str]:
    plt = charts._plt()
    fig, ax = plt.subplots(figsize=(7, 4.6), dpi=110)
    for i, row in enumerate(d["rows"]):
        c = f"C{i}"
        ax.plot([p["time"] for p in row["path"]], [p["relmse_vs_truth"] for p in row["path"]],
                "-o", color=c, ms=4, label=f"path, light x{row['scale']:g}")
        ax.plot(row["shoot"]["time"], max(row["shoot"]["relmse_vs_truth"], 1e-9), "*", color=c,
                ms=11, label=f"discrad, light x{row['scale']:g}")
        ax.plot(row["discrete"]["time"], max(row["discrete"]["relmse_vs_truth"], 1e-9), "x",
                color=c, ms=8, label=f"discrad direct discrete, x{row['scale']:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time, s")
    ax.set_ylabel("relMSE (reference noise removed)")
    ax.set_title(TITLES["tiny-light"] + " (same power)", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "tiny_light.png")
    plt.close(fig)
    s = d["rows"][-1]["scale"]
    panels = [(str(out / f"reference-{s:g}.png"), f"reference, light x{s:g}"),
              (str(out / f"path-{d['path_spp'][0]}-{s:g}.png"),
               f"path {d['path_spp'][0]} spp"),
              (str(out / f"discrad-shoot-{s:g}.png"), "discrad"),
              (str(out / f"discrad-discrete-{s:g}.png"), "discrad, direct discrete")]
    return [str(out / "tiny_light.png"),
            charts.image_grid(panels, out / "tiny_light_stills.png", ncols=4)]


def verdict_tiny_light(d: dict) -> str:
    big, small = d["rows"][0], d["rows"][-1]
    pb, ps_ = big["path"][-1]["relmse_vs_truth"], small["path"][-1]["relmse_vs_truth"]
    change = abs(ps_ / pb - 1)
    note = (f"Mitsuba's path tracer samples the light directly (next-event estimation), so its "
            f"error at {big['path'][-1]['spp']} spp changes by only {100 * change:.1f}% "
            f"({pb:.2e} -> {ps_:.2e}). " if change < 0.25 else
            f"Path's error at {big['path'][-1]['spp']} spp goes from {pb:.2e} to {ps_:.2e}. ")
    return note + (f"At the same power, shrinking the light from x{big['scale']:g} to "
            f"x{small['scale']:g} moves path's error at discrad's time from "
            f"{big['shoot']['path_error_at_equal_time']:.2e} to "
            f"{small['shoot']['path_error_at_equal_time']:.2e} and discrad's from "
            f"{big['shoot']['relmse_vs_truth']:.2e} to {small['shoot']['relmse_vs_truth']:.2e} "
            f"(equal-time ratio path / discrad {big['shoot']['equal_time_error_ratio']:.2f} -> "
            f"{small['shoot']['equal_time_error_ratio']:.2f}); gathering the direct light "
            f"instead (direct discrete) reaches {small['discrete']['relmse_vs_truth']:.2e} "
            f"with the small light.")


# --------------------------------------------------------------------------------------------
# image resolution (not a failure mode: where the equal-time comparison depends on)


def compute_image_resolution(out: Path, cfg: dict, base: dict) -> dict:
    from .. import load_scene
    from .methods import solve_discrad, warm_up

    model = load_scene("cornell-box")
    sizes = cfg["sizes"]
    for W in sizes:
        warm_up(model, "path", (W, W), ("image-resolution", "path", W))
    warm_up(model, "discrad", (sizes[0], sizes[0]), ("image-resolution", "discrad"))
    # the solve does not depend on the image: once per configuration (fastest of the
    # repeats), then one render per image size
    tmp = Path(tempfile.mkdtemp(prefix="discrad-res-"))
    sols = []
    try:
        for k, spec in enumerate(cfg["discrad"]):
            best = None
            for i in range(cfg["repeats"]):
                d = tmp / f"{k}-{i}"
                r = solve_discrad(model, dict(spec, method="discrad"), d)
                total = r["seconds"]["solve"] + r["seconds"]["meshes"] + r["seconds"]["write"]
                if best is None or total < best[0]:
                    best = (total, d, r["seconds"])
            sols.append({"dir": best[1], "seconds": best[2]})
        return _image_resolution_rows(model, cfg, sizes, sols)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _image_resolution_rows(model, cfg, sizes, sols) -> dict:
    from .methods import render_discrad
    from .sweep import interp_loglog, time_for_error

    rows = []
    for W in sizes:
        ref = _reference(model, (W, W), cfg["ref_spp"][str(W)])
        path = []
        for spp in cfg["path_spp"]:
            times = []
            for _ in range(cfg["repeats"]):
                img, secs = _path(model, (W, W), spp, seed=700 + spp)
                times.append(secs)
            path.append({"spp": spp, "time": min(times), "times": times,
                         **M.all_metrics(img, ref["image"], ref["variance"])})
        row = {"size": W, "path": path, "discrad": [],
               "reference_noise": M.reference_noise(ref["image"], ref["variance"])}
        pt = [p["time"] for p in path]
        pe = [p["relmse_vs_truth"] for p in path]
        for k, spec in enumerate(cfg["discrad"]):
            img, render_s = render_discrad(model, sols[k]["dir"], spec, (W, W), seed=5)
            m = M.all_metrics(img, ref["image"], ref["variance"])
            common = sols[k]["seconds"]
            t = common["solve"] + common["meshes"] + common["write"] + render_s
            e = max(m["relmse_vs_truth"], 1e-12)
            p_at_t, x1 = interp_loglog(pt, pe, t)
            t_at_e, x2 = time_for_error(pt, pe, e)
            row["discrad"].append({
                "spec": spec, "time": t, "seconds": {**{x: common[x] for x in
                                                        ("solve", "meshes", "write")},
                                                     "render": render_s},
                **m, "path_error_at_equal_time": p_at_t, "equal_time_error_ratio": p_at_t / e,
                "path_time_at_equal_error": t_at_e, "equal_error_time_ratio": t_at_e / t,
                "extrapolated": bool(x1 or x2)})
        rows.append(row)
    return {"rows": rows}


def _cfg_label(spec):
    return (f"r{spec['resolution']} R{spec['sphere_radius']:g}"
            + (" uniform" if spec.get("mesh") == "uniform" else ""))


def plot_image_resolution(d: dict, out: Path) -> list[str]:
    sizes = [r["size"] for r in d["rows"]]
    series = []
    for k, spec in enumerate(d["rows"][0]["discrad"]):
        lab = _cfg_label(spec["spec"])
        series.append({"x": sizes, "y": [r["discrad"][k]["equal_time_error_ratio"]
                                         for r in d["rows"]],
                       "label": f"{lab}: equal-time error ratio", "color": f"C{k}"})
        series.append({"x": sizes, "y": [r["discrad"][k]["equal_error_time_ratio"]
                                         for r in d["rows"]],
                       "label": f"{lab}: equal-error time ratio", "color": f"C{k}",
                       "style": "--s"})
    return [charts.xy_chart(series, out / "image_resolution.png", "image width = height "
                            "(pixels)", "path / discrad (> 1: discrad better)",
                            "Cornell box: discrad versus path as the image grows",
                            logx=True, logy=True, hlines=[(1.0, "parity")],
                            note="discrad's solve is per scene; path's cost is per pixel")]


def verdict_image_resolution(d: dict) -> str:
    parts = []
    for k, spec in enumerate(d["rows"][0]["discrad"]):
        r = [(row["size"], row["discrad"][k]) for row in d["rows"]]
        parts.append(f"{_cfg_label(spec['spec'])}: "
                     + ", ".join(f"{W}x{W} {x['equal_time_error_ratio']:.1f}x" for W, x in r))
    return ("Equal-time error ratio of path over discrad by image size ("
            + "; ".join(parts) + "): discrad's solve does not depend on the image, so its "
            "advantage grows with the pixel count.")


# --------------------------------------------------------------------------------------------
# dispatch

ITEMS = {
    "thin-wall": (compute_thin_wall, plot_thin_wall, verdict_thin_wall),
    "sub-voxel": (compute_sub_voxel, plot_sub_voxel, verdict_sub_voxel),
    "reflectance": (compute_reflectance, plot_reflectance, verdict_reflectance),
    "ray-effect": (compute_ray_effect, plot_ray_effect, verdict_ray_effect),
    "corners": (compute_corners, plot_corners, verdict_corners),
    "caustics": (compute_caustics, plot_caustics, verdict_caustics),
    "tiny-light": (compute_tiny_light, plot_tiny_light, verdict_tiny_light),
}


FIGURES = {
    "image-resolution": (compute_image_resolution, plot_image_resolution,
                         verdict_image_resolution),
}
TITLES["image-resolution"] = "Image resolution: discrad versus path at 128 to 512 pixels wide"


def folder(item: str) -> str:
    """The report folder of a stability item or a figure."""
    return f"figure-{item}" if item in FIGURES else f"stability-{item}"


def _entry(item: str):
    return ITEMS[item] if item in ITEMS else FIGURES[item]


def compute(item: str, out_dir, preset: str = "quick") -> dict:
    """The compute step of one item: writes ``data.json`` (and stills) into ``out_dir``."""
    from .report import _dump

    out = Path(out_dir)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    base = CONFIG[preset]
    cfg = base[item]
    t0 = time.perf_counter()
    data = _entry(item)[0](out, cfg, base)
    data.update({"item": item, "title": TITLES[item], "preset": preset, "config": cfg,
                 "res": list(base["res"]), "ref_spp": base["ref_spp"],
                 "seconds": time.perf_counter() - t0,
                 "created": time.strftime("%Y-%m-%d %H:%M:%S")})
    _dump(data, out / "data.json")
    return data


def plot(item: str, out_dir) -> dict:
    """The plot step: charts + verdict + the item's README.md; returns ``{verdict, charts}``."""
    out = Path(out_dir)
    data = json.loads((out / "data.json").read_text())
    _, plot_fn, verdict_fn = _entry(item)
    files = plot_fn(data, out)
    verdict = verdict_fn(data)
    lines = [f"# {TITLES[item]}", "", verdict, ""]
    lines += [f"![{Path(f).stem}]({Path(f).name})" for f in files]
    lines += ["", f"Computed {data['created']} ({data['preset']} preset, "
              f"{data['seconds']:.0f} s); numbers in [data.json](data.json).", ""]
    (out / "README.md").write_text("\n".join(lines))
    info = {"verdict": verdict, "charts": [Path(f).name for f in files]}
    (out / "plot.json").write_text(json.dumps(info, indent=1))
    return info
