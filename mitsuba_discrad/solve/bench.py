"""``discrad bench``: solver throughput and how solve time grows with elements x directions.

For each (resolution, sphere radius) of a ladder, the scene is solved with the chosen method and
the timings are recorded: every stage of the solve (voxelisation, transport set-up, direct light,
the sweeps) with its ratio to the sweeps' time, the median sweep, and updates per second
(element-direction pairs per sweep per second, see :attr:`Transport.pairs`).  The growth exponent
is the slope of ``log(time)`` against ``log(elements x directions)`` (least squares), for each
stage and for the whole solve.  The solves use the default direct light (shot by emitter
sampling), as ``discrad solve`` does.

The direct light is also timed against casting its rays alone (:func:`direct_vs_rays`): the
same shadow and cosine rays, prepared in advance, cast by ``ray_test`` and
``ray_intersect_preliminary`` (traversal only), both in the same process.

Issue 14's ratios (:func:`command_vs_path`): the default ``discrad solve`` command's work
(:func:`.pipeline.solve_scene` with the default :class:`.pipeline.Params`, the display meshes,
the solution written to a temporary folder) against a Mitsuba ``path`` image of the same scene
(:data:`PATH_SPP` spp at :data:`PATH_RES`, warm), cold (the process's first solve) and warm;
and the line set-up's time over the sweeps'.  Targets: :data:`TARGETS`.
"""

from __future__ import annotations

import numpy as np

from ..scene.model import load_scene
from . import direct as _direct
from . import direct_kernel as _kernel
from .pipeline import Params, solve_scene

STAGES = ("voxelise", "transport", "direct", "solve")  # "solve": the sweeps
DEFAULT_LADDER = ((48, 4.0), (64, 4.0), (96, 4.0), (128, 4.0), (64, 6.0), (96, 6.0))
#: the ``path`` image the default solve is compared with (:func:`command_vs_path`)
PATH_SPP = 256
PATH_RES = (256, 256)
#: issue 14: command / path image, and line set-up / sweeps, at most
TARGETS = {"command_to_path": 0.25, "setup_to_sweeps": 2.0}


def command_vs_path(scene, after_solve, path_seconds, params: Params | None = None) -> dict:
    """The default solve command's seconds against a ``path`` image's, cold and warm.

    Parameters
    ----------
    scene : str or SceneModel
        As ``discrad solve`` takes it (a name is loaded inside the timed solve, as there).
    after_solve : callable(Result) -> dict
        The command's work after the solve, seconds per stage (the display meshes, the
        solution written to a temporary folder; those stages sit above this one).
    path_seconds : callable(SceneModel) -> float
        Seconds of a ``path`` image of :data:`PATH_SPP` spp at :data:`PATH_RES`, warm (its
        kernels compiled by an untimed render first), kernel work finished (``dr.eval``,
        ``dr.sync_thread``).
    params : Params, optional
        The solve's parameters; default the command's (``Params()``).

    Returns
    -------
    dict
        ``cold`` and ``warm``: the solve's stages, the stages of ``after_solve`` and
        ``command`` (their sum) in seconds, ``setup_to_sweeps`` (the transport set-up over the
        sweeps); ``path_seconds``; ``command_to_path`` (cold and warm); ``targets``.  Cold is
        the first call in the process only when nothing solved before it.
    """
    import time

    def command():
        t = time.perf_counter()
        r = solve_scene(scene, params or Params())
        stages = {k: float(v) for k, v in r.seconds.items() if k != "total"}
        stages.update({k: float(v) for k, v in after_solve(r).items()})
        stages["command"] = time.perf_counter() - t
        stages["setup_to_sweeps"] = stages["transport"] / max(stages["solve"], 1e-12)
        return r, stages

    r, cold = command()
    del r  # as a new command would, the warm one starts without the cold one's arrays alive
    r, warm = command()
    path = float(path_seconds(r.scene))
    return {"scene": str(scene), "elements": len(r.elements),
            "directions": r.transport.directions, "cold": cold, "warm": warm,
            "path_spp": PATH_SPP, "path_resolution": list(PATH_RES), "path_seconds": path,
            "command_to_path": {k: v["command"] / max(path, 1e-12)
                                for k, v in (("cold", cold), ("warm", warm))},
            "setup_to_sweeps": {"cold": cold["setup_to_sweeps"],
                                "warm": warm["setup_to_sweeps"]},
            "targets": dict(TARGETS)}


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
               "updates_per_second": r.transport.pairs / sweep,
               "direct_rays": direct_vs_rays(model, r.elements, r.params.direct_samples,
                                             seed=r.params.seed, repeats=2)}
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


def direct_vs_rays(model, els, samples: int = _direct.DEFAULT_DIRECT_SAMPLES, *, seed: int = 0,
                   first: int | None = None, repeats: int = 3,
                   max_rays: int = 1 << 26) -> dict:
    """The direct light of ``els`` (:func:`.direct.direct_incident`) against casting its rays
    alone: the shadow and cosine rays of every pass it runs, prepared in advance and cast by
    ``ray_test`` and ``ray_intersect`` (``cast``), or ``ray_test`` and
    ``ray_intersect_preliminary`` (``traversal``: no surface interaction); best of
    ``repeats``, alternating.  Wall-clock ratios, and the same in CPU time (``cpu_``: all
    threads' time, which other programs on a shared machine disturb less).  ``first``: the
    first pass's samples; more than ``max_rays`` rays (kept in memory: 28 bytes each) are not
    cast (ratios None).

    Returns
    -------
    dict
        ``rays`` (count), ``direct_seconds``, ``cast_seconds``, ``traversal_seconds``,
        ``ratio`` (direct / cast), ``traversal_ratio``, ``cpu_ratio``,
        ``cpu_traversal_ratio``, ``refined`` (share of the elements given all samples).
    """
    import time

    import drjit as dr
    import mitsuba as mi

    sc = model.mi_scene
    args = _direct.incident_args(sc, els, [s.mi_shape for s in model.shapes])
    passes = []

    def direct():
        passes.clear()
        return _direct.direct_irradiance(sc, els.p, els.n, samples, seed=seed, first=first,
                                         passes=passes, **args)

    direct()  # compiles, if this process has not yet
    n_rays = sum(2 * len(e) * mp for e, _, mp in passes)
    if not sc.emitters() or not len(els) or n_rays > max_rays:
        return {"rays": n_rays if sc.emitters() else 0, "direct_seconds": 0.0, "cast_seconds": 0.0,
                "traversal_seconds": 0.0, "ratio": None, "traversal_ratio": None,
                "cpu_ratio": None, "cpu_traversal_ratio": None, "refined": 0.0}
    side = int(np.ceil(np.sqrt(samples)))
    rays = _pass_rays(sc, els, side * side, seed, args, passes)

    def cast(full):
        fresh = [_upload(r) for r in rays]
        dr.sync_thread()
        t = time.perf_counter(), time.process_time()
        hits = [(sc.ray_test(s, coherent=False),
                 sc.ray_intersect(c, ray_flags=mi.RayFlags.All, coherent=False) if full
                 else sc.ray_intersect_preliminary(c, coherent=False)) for s, c in fresh]
        dr.eval(hits)
        dr.sync_thread()
        return time.perf_counter() - t[0], time.process_time() - t[1]

    def timed():
        t = time.perf_counter(), time.process_time()
        direct()
        return time.perf_counter() - t[0], time.process_time() - t[1]

    t = {"direct": [], "cast": [], "traversal": []}
    for _ in range(repeats):
        t["direct"].append(timed())
        t["cast"].append(cast(True))
        t["traversal"].append(cast(False))
    wall = {k: min(w for w, _ in v) for k, v in t.items()}
    cpu = {k: min(c for _, c in v) for k, v in t.items()}
    return {"rays": sum(2 * len(r[0][2]) for r in rays),
            **{f"{k}_seconds": v for k, v in wall.items()},
            "ratio": wall["direct"] / max(wall["cast"], 1e-12),
            "traversal_ratio": wall["direct"] / max(wall["traversal"], 1e-12),
            "cpu_ratio": cpu["direct"] / max(cpu["cast"], 1e-12),
            "cpu_traversal_ratio": cpu["direct"] / max(cpu["traversal"], 1e-12),
            "refined": float(len(passes[1][0]) / len(els)) if len(passes) > 1 else 0.0}


def _pass_rays(sc, els, m, seed, args, passes) -> list:
    """Each pass's shadow and cosine rays as numpy arrays ((o, d, maxt), (o, d, maxt))."""
    import drjit as dr
    import mitsuba as mi

    ctx = _kernel.setup(sc, els.p, els.n, _direct.sample_pattern(m, seed), args["box"],
                         args["own"], args["offset"])
    out = []
    for elems, j0, mp in passes:
        i = dr.arange(mi.UInt32, len(elems) * mp)
        row = i % mp + j0
        e = dr.gather(mi.UInt32, mi.UInt32(np.asarray(elems, np.uint32)), i // mp)
        U = [dr.gather(mi.Float, u, row) for u in ctx["U32"]]
        it = _kernel._interactions(ctx, e, dr.gather(mi.Vector3d, ctx["U64"], row))
        ds, _ = sc.sample_emitter_direction(it, mi.Point2f(U[0], U[1]), False)
        shadow = it.spawn_ray_to(ds.p)
        wo = mi.Frame3f(it.n).to_world(mi.warp.square_to_cosine_hemisphere(
            mi.Point2f(U[2], U[3])))
        cosine = it.spawn_ray(wo)
        out.append(tuple((np.array(r.o), np.array(r.d), np.array(r.maxt))
                         for r in (shadow, cosine)))
    return out


def _upload(pair):
    """Fresh Dr.Jit rays from :func:`_pass_rays`' arrays (evaluated)."""
    import drjit as dr
    import mitsuba as mi

    rays = []
    for o, d, maxt in pair:
        r = mi.Ray3f(mi.Point3f(o), mi.Vector3f(d))
        r.maxt = mi.Float(maxt)
        rays.append(r)
    dr.eval(rays)
    return rays
