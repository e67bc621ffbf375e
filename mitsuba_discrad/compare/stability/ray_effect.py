"""Few directions: the ray effect, error versus direction count.

The Cornell box at sphere radii 1.5 to 6 (10 in the full preset), direct light shot from the
emitters (the default) or gathered along the directions (``direct="discrete"``): the hybrid's
relMSE against the path-traced reference.
"""

from __future__ import annotations

from pathlib import Path

from .. import charts
from .. import metrics as M
from .common import hybrid, png, reference, solve
from .config import TITLES


def compute_ray_effect(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene

    model = load_scene("cornell-box")
    ref = reference(model, base["res"], base["ref_spp"])
    rows = []
    for mode in ("shoot", "discrete"):
        for R in cfg["radii"]:
            res = solve(model, resolution=cfg["resolution"], sphere_radius=R, direct=mode)
            img, _ = hybrid(model, res, base["res"], cfg["spp"])
            m = M.all_metrics(img, ref["image"], ref["variance"])
            rows.append({"direct": mode, "sphere_radius": R,
                         "directions": res.transport.directions,
                         "solve_seconds": res.seconds["total"], **m})
            if R == cfg["radii"][0] or R == cfg["radii"][-1]:
                png(img, out / f"{mode}-R{R:g}.png")
    png(ref["image"], out / "reference.png")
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
