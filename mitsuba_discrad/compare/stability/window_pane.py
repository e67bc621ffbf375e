"""A room lit by the sun through a window pane: the light only a specular path brings in.

A closed room of diffuse walls (4 x 3 x 4 m, reflectance 0.6) whose only opening, a window in
one wall, holds a ``thindielectric`` pane (ior 1.5); a ``directional`` sun shines in through it.
Every bit of light in the room has passed the pane, so with ``specular="off"`` the radiosity
has none; with photons (:mod:`...solve.caustics`) it has the sun patch and its interreflection.

The reference is Mitsuba's ``ptracer`` (light tracing), not ``path``: a delta light behind a
delta surface is out of a path tracer's reach (its shadow rays stop at the pane, and its BSDF
samples never meet a directional light), so ``path`` renders this room black; the item records
``path``'s brightness too, to show it.
"""

from __future__ import annotations

from pathlib import Path

from .. import charts
from .. import metrics as M
from .common import hybrid, mean_rgb, path_image, png, solve
from .config import TITLES

SIZE = (4.0, 3.0, 4.0)
WINDOW = ((1.0, 2.2), (1.4, 2.6))  # (y range, z range) of the opening in the wall x = 0
SUN = (1.0, -0.8, 0.35)


def _rect(mi, centre, rot, half):
    """A ``rectangle`` at ``centre``, rotated by ``rot`` (axis, degrees), half sizes ``half``."""
    T = mi.ScalarTransform4f
    t = T().translate(list(centre))
    if rot is not None:
        t = t @ T().rotate(rot[0], rot[1])
    return t @ T().scale([half[0], half[1], 1.0])


def room_scene(res=(128, 128), spp=64) -> dict:
    """The room as a Mitsuba scene dict (a camera in the corner facing the window wall)."""
    import mitsuba as mi

    X, Y, Z = SIZE
    (y0, y1), (z0, z1) = WINDOW
    wall = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}}

    def shape(centre, rot, half):
        return {"type": "rectangle", "to_world": _rect(mi, centre, rot, half), "bsdf": wall}

    # inward normals: the rectangle's +z turned towards the room's inside
    d = {"type": "scene",
         "floor": shape((X / 2, 0, Z / 2), ([1, 0, 0], -90), (X / 2, Z / 2)),
         "ceiling": shape((X / 2, Y, Z / 2), ([1, 0, 0], 90), (X / 2, Z / 2)),
         "back": shape((X, Y / 2, Z / 2), ([0, 1, 0], -90), (Z / 2, Y / 2)),
         "near": shape((X / 2, Y / 2, 0), None, (X / 2, Y / 2)),
         "far": shape((X / 2, Y / 2, Z), ([0, 1, 0], 180), (X / 2, Y / 2)),
         # the window wall x = 0, in four pieces around the opening
         "sill": shape((0, y0 / 2, Z / 2), ([0, 1, 0], 90), (Z / 2, y0 / 2)),
         "lintel": shape((0, (y1 + Y) / 2, Z / 2), ([0, 1, 0], 90), (Z / 2, (Y - y1) / 2)),
         "jamb-a": shape((0, (y0 + y1) / 2, z0 / 2), ([0, 1, 0], 90), (z0 / 2, (y1 - y0) / 2)),
         "jamb-b": shape((0, (y0 + y1) / 2, (z1 + Z) / 2), ([0, 1, 0], 90),
                         ((Z - z1) / 2, (y1 - y0) / 2)),
         "pane": {"type": "rectangle",
                  "to_world": _rect(mi, (0, (y0 + y1) / 2, (z0 + z1) / 2), ([0, 1, 0], 90),
                                    ((z1 - z0) / 2, (y1 - y0) / 2)),
                  "bsdf": {"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1.0}},
         "sun": {"type": "directional", "direction": list(SUN),
                 "irradiance": {"type": "rgb", "value": [6.0, 5.6, 5.0]}},
         "sensor": {"type": "perspective", "fov": 75,
                    "to_world": mi.ScalarTransform4f().look_at(
                        origin=[X - 0.2, Y - 0.4, 0.25], target=[0.8, 0.4, Z / 2],
                        up=[0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": res[0], "height": res[1],
                             "rfilter": {"type": "box"}},
                    "sampler": {"type": "independent", "sample_count": spp}}}
    return d


def compute_window_pane(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene

    res = base["res"]
    model = load_scene(room_scene(res))
    ref, ref_secs = path_image(model, res, cfg["ref_spp"], 11,
                               {"type": "ptracer", "max_depth": -1})
    path, path_secs = path_image(model, res, 64)
    png(ref, out / "reference.png")
    rows = {}
    for spec in ("off", "on"):
        r = solve(model, resolution=cfg["resolution"], sphere_radius=cfg["sphere_radius"],
                  specular=spec)
        img, secs = hybrid(model, r, res, cfg["spp"])
        png(img, out / f"discrad-{spec}.png")
        rows[spec] = {"image": M.all_metrics(img, ref), "mean": mean_rgb(img),
                      "brightness_ratio": mean_rgb(img) / max(mean_rgb(ref), 1e-12),
                      "solve_seconds": r.seconds["total"],
                      "caustics_seconds": r.seconds.get("caustics", 0.0),
                      "caustics": r.caustic_stats, "render_seconds": secs}
    return {"specular": rows, "reference": {"integrator": "ptracer", "spp": cfg["ref_spp"],
                                            "mean": mean_rgb(ref), "seconds": ref_secs},
            "path": {"spp": 64, "mean": mean_rgb(path), "seconds": path_secs,
                     "brightness_ratio": mean_rgb(path) / max(mean_rgb(ref), 1e-12)}}


def plot_window_pane(d: dict, out: Path) -> list[str]:
    panels = [(str(out / f), t) for f, t in (
        ("reference.png", "reference (ptracer)"), ("discrad-on.png", "discrad, specular on"),
        ("discrad-off.png", "discrad, specular off"))]
    return [charts.image_grid(panels, out / "window_pane.png", ncols=3,
                              title=TITLES["window-pane"])]


def verdict_window_pane(d: dict) -> str:
    on, off = d["specular"]["on"], d["specular"]["off"]
    ok = abs(on["brightness_ratio"] - 1) <= 0.03
    return (f"Sun through the pane: the hybrid's brightness is {on['brightness_ratio']:.3f}x "
            f"the light tracer's with photons ({on['caustics']['photons']} photons, "
            f"{on['caustics_seconds']:.1f} s of a {on['solve_seconds']:.1f} s solve), "
            f"{off['brightness_ratio']:.3f}x without; Mitsuba's path tracer gets "
            f"{d['path']['brightness_ratio']:.3f}x (a delta light behind a delta surface)"
            + (": within 3%." if ok else ": not within 3%."))
