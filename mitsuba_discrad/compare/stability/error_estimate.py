"""The solve's error estimate against its true error versus path, on the bundled scenes.

For each (scene, quality level) of the config: :func:`..solve.quality.choose_params`, the solve
with its estimate (:func:`..solve.quality.solve_with_estimate`: a second solve at half the
resolution with rotated directions), and the true relative error of every shape's mean radiance
per channel against :func:`..references.shape_radiance` (``ref_samples`` path-traced samples per
shape, cached in ``<cache>/shapes/``).  Shapes black to the radiosity (a conductor, glass: no
diffuse part, their light is the hybrid's to trace) and shapes that are not diffuse (plastic,
glossy: path's outgoing radiance holds their highlights) are not compared; channels whose reference
standard error exceeds
``max_ref_stderr`` of its mean, or that are dark (:data:`..solve.quality.DARK`), are left out of
both.  The figure: the estimate's largest value against the true largest value (the issue asks
for a factor 2), and the same per shape.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .. import charts
from .config import TITLES


def cached_shape_radiance(model, samples: int, seed: int = 0) -> dict:
    """:func:`..references.shape_radiance` of ``model``, cached by the scene hash, samples,
    seed, variant and Mitsuba version: ``{shape: {"mean": [3], "stderr": [3]}}``."""
    import mitsuba as mi

    from ...files import write_json
    from ..references import cache_dir, shape_radiance

    key = hashlib.sha256(f"{model.hash()}|{samples}|{seed}|{mi.variant()}|"
                         f"{mi.__version__}".encode()).hexdigest()[:24]
    path = cache_dir() / "shapes" / f"{key}.json"
    if path.exists():
        return json.loads(path.read_text())
    ref = shape_radiance(model.mi_scene, samples, seed=seed)
    out = {k: {"mean": np.asarray(v["mean"]).tolist(), "stderr": np.asarray(v["stderr"]).tolist()}
           for k, v in ref.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, path)
    return out


def true_errors(result, ref: dict, max_ref_stderr: float) -> dict:
    """``|discrad / path - 1|`` per shape and channel (None where left out, see the module
    docstring)."""
    from ...solve import quality as Q

    want = {k: np.asarray(v["mean"], float) for k, v in ref.items()}
    emitting = {s.id for s in result.scene.shapes if s.emitting}
    per = Q.relative_differences(Q.shape_means(result), want, emitting)
    els = result.elements
    # path's outgoing radiance of a plastic or glossy shape holds its highlights, which the
    # radiosity's diffuse mean has not (the hybrid traces them): only diffuse shapes compare
    not_diffuse = {s.id for s in result.scene.shapes if s.material != "diffuse"}
    for sid, row in per.items():
        se = np.asarray(ref[sid]["stderr"]) / np.maximum(want[sid], 1e-30)
        i = els.shape_ids.index(sid) if sid in els.shape_ids else -1
        black = sid not in emitting and not np.any(els.rho[els.shape == i] > 0)
        skip = black or (sid not in emitting and sid in not_diffuse)
        per[sid] = [None if v is None or skip or se[c] > max_ref_stderr else v
                    for c, v in enumerate(row)]
    return per


def compute_error_estimate(out: Path, cfg: dict, base: dict) -> dict:
    from ... import load_scene
    from ...solve import quality as Q

    rows = []
    for scene, level in cfg["runs"]:
        model = load_scene(scene)
        ref = cached_shape_radiance(model, cfg["ref_samples"])
        r = Q.solve_with_estimate(model, Q.choose_params(model, level))
        e = r.error_estimate
        true = true_errors(r, ref, cfg["max_ref_stderr"])
        est = {sid: [None if t is None else v for t, v in zip(true[sid], row, strict=True)]
               for sid, row in e["per_shape"].items()}
        tm, em = Q.largest(true), Q.largest(est)
        rows.append({"scene": scene, "level": level, "resolution": r.elements.grid.resolution,
                     "sphere_radius": r.params.sphere_radius,
                     "direct_samples": r.params.direct_samples, "elements": len(r.elements),
                     "solve_seconds": r.seconds["total"], "estimate_seconds": e["seconds"],
                     "estimate_cost": e["cost"], "true": tm, "estimate": em,
                     "ratio": em["value"] / tm["value"] if tm["value"] else None,
                     "per_shape_true": true, "per_shape_estimate": est})
    return {"rows": rows}


def _shape_points(rows):
    xs, ys = [], []
    for row in rows:
        for sid, t in row["per_shape_true"].items():
            pairs = [(a, b) for a, b in zip(t, row["per_shape_estimate"][sid], strict=True)
                     if a is not None and b is not None]
            if pairs:
                xs.append(max(a for a, _ in pairs))
                ys.append(max(b for _, b in pairs))
    return xs, ys


def plot_error_estimate(d: dict, out: Path) -> list[str]:
    plt = charts.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), dpi=110)
    rows = d["rows"]
    marks = dict(zip(sorted({r["scene"] for r in rows}), "osD^vP*X", strict=False))
    colours = {"draft": "tab:orange", "default": "tab:blue", "high": "tab:green"}
    for ax, per_shape in zip(axes, (False, True), strict=True):
        if per_shape:
            xs, ys = _shape_points(rows)
            ax.plot(xs, ys, ".", color="0.3", ms=4, label="one shape (largest channel)")
            vals = xs + ys
        else:
            for r in rows:
                ax.plot(100 * r["true"]["value"], 100 * r["estimate"]["value"],
                        marks[r["scene"]], color=colours.get(r["level"], "k"), ms=7,
                        label=f"{r['scene']} {r['level']}")
            vals = [r["true"]["value"] for r in rows] + [r["estimate"]["value"] for r in rows]
        scale = 1 if per_shape else 100
        lo = max(min(v for v in vals if v > 0) * scale / 3, 1e-3 * scale)
        hi = max(vals) * scale * 3
        g = np.geomspace(lo, hi, 20)
        ax.plot(g, g, "k-", lw=0.8, label="estimate = true")
        ax.fill_between(g, g / 2, 2 * g, color="0.85", label="within a factor 2")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        unit = "" if per_shape else " (%)"
        ax.set_xlabel(f"true relative error vs path{unit}")
        ax.set_ylabel(f"error estimate{unit}")
        ax.set_title("per shape, all runs" if per_shape else
                     "largest over shapes and channels, per run", fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=6)
    fig.suptitle(TITLES["error-estimate"], fontsize=10)
    fig.tight_layout()
    png = out / "error_estimate.png"
    fig.savefig(png)
    plt.close(fig)
    return [str(png)]


def verdict_error_estimate(d: dict) -> str:
    rows = d["rows"]
    ok = [r for r in rows if r["ratio"] is not None and 0.5 <= r["ratio"] <= 2]
    parts = "; ".join(
        f"{r['scene']} {r['level']} (resolution {r['resolution']}, R {r['sphere_radius']:g}): "
        f"true {100 * r['true']['value']:.2f}% ({r['true']['shape']} {r['true']['channel']}), "
        f"estimate {100 * r['estimate']['value']:.2f}%, x{r['ratio']:.2f}, solve "
        f"{r['solve_seconds']:.1f} s + estimate {r['estimate_seconds']:.1f} s"
        for r in rows)
    costs = [r["estimate_cost"] for r in rows]
    return (f"The estimate (a solve at half the resolution with rotated directions, "
            f"{min(costs):.2f}-{max(costs):.2f}x of the solve) is within a factor 2 of the true "
            f"largest per-shape error versus path in {len(ok)} of {len(rows)} runs: {parts}.")
