"""``discrad bench``: solver throughput and how solve time grows with elements x directions.

For each (resolution, sphere radius) of a ladder, the scene is solved with the chosen method and
the timings are recorded: every stage of the solve (voxelisation, transport set-up, direct light,
the sweeps) with its ratio to the sweeps' time, the median sweep, and updates per second
(element-direction pairs per sweep per second, see :attr:`Transport.pairs`).  The growth exponent
is the slope of ``log(time)`` against ``log(elements x directions)`` (least squares), for each
stage and for the whole solve.  The solves use the default direct light (shot by emitter
sampling), as ``discrad solve`` does.
"""

from __future__ import annotations

import numpy as np

from ..scene.model import load_scene
from .pipeline import Params, solve_scene

STAGES = ("voxelise", "transport", "direct", "solve")  # "solve": the sweeps
DEFAULT_LADDER = ((48, 4.0), (64, 4.0), (96, 4.0), (128, 4.0), (64, 6.0), (96, 6.0))


def run(scene="cornell-box", ladder=DEFAULT_LADDER, method="lines", log=None) -> dict:
    """Solve ``scene`` at every ``(resolution, sphere_radius)`` of ``ladder``; timings."""
    model = load_scene(scene)
    # an untimed solve first: the first one in a process pays the kernels' compilation
    solve_scene(model, Params(method=method, resolution=ladder[0][0], sphere_radius=ladder[0][1]))
    rows = []
    for res, R in ladder:
        r = solve_scene(model, Params(method=method, resolution=res, sphere_radius=R, tol=1e-4))
        sweep = float(np.median(r.solve.sweep_seconds))
        stages = {k: float(r.seconds.get(k, 0.0)) for k in STAGES}
        row = {"resolution": res, "sphere_radius": R, "elements": len(r.elements),
               "stages": stages,
               "ratio_to_sweeps": {k: v / max(stages["solve"], 1e-12)
                                   for k, v in stages.items()},
               "directions": r.transport.directions, "pairs": r.transport.pairs,
               "nnz": r.transport.stats["nnz"], "iterations": r.solve.iterations,
               "transport_seconds": r.seconds["transport"], "sweep_seconds": sweep,
               "solve_seconds": r.seconds["solve"], "total_seconds": r.seconds["total"],
               "updates_per_second": r.transport.pairs / sweep}
        rows.append(row)
        if log:
            log(row)
    x = np.log([r["elements"] * r["directions"] for r in rows])

    def slope(key):
        return float(np.polyfit(x, np.log([r[key] for r in rows]), 1)[0]) if len(rows) > 1 \
            else None

    def stage_slope(k):
        y = [r["stages"][k] for r in rows]
        return (float(np.polyfit(x, np.log(np.maximum(y, 1e-9)), 1)[0])
                if len(rows) > 1 and min(y) > 0 else None)

    big = [r for r in rows if r["elements"] >= 100_000 and r["directions"] >= 256]
    return {
        "scene": str(scene), "method": method, "runs": rows,
        "growth_exponent": {"sweep": slope("sweep_seconds"),
                            "transport": slope("transport_seconds"),
                            "total": slope("total_seconds"),
                            **{f"stage_{k}": stage_slope(k) for k in STAGES}},
        "updates_per_second_at_100k_256": (min(r["updates_per_second"] for r in big)
                                           if big else None),
    }
