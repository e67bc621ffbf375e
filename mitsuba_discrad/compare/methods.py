"""One timed run of one method on one scene, camera and resolution.

A *task* is a plain dict (so that it travels to a Dask worker)::

    {"name": "discrad-r48-R4", "scene": "cornell-box", "defines": {}, "res": [256, 256],
     "spec": {"method": "discrad", "resolution": 48, "sphere_radius": 4.0, "spp": 64},
     "reference": {"exr": ".../ref.exr", "var": ".../ref.var.exr"}, "out_dir": "...",
     "seed": 1000, "exposure": 1.0}

Methods (``spec["method"]``):

* ``discrad``: :func:`~mitsuba_discrad.pipeline.solve_scene` with the spec's solve parameters,
  the display meshes, the solution directory (a temporary one), then the hybrid ``discrad``
  integrator at ``spp``; ``seconds`` has ``solve`` (the pipeline's total), ``meshes``, ``write``,
  ``render`` (scene substitution included) and ``total`` (their sum: everything from the loaded
  scene to the image);
* ``path``: Mitsuba's ``path`` (unbounded depth) at ``spp``;
* ``bake``: a Monte Carlo vertex bake ("bake to vertex colours"): every shape that needs
  radiance is welded and uniformly subdivided to edges of at most ``bbox / mesh_resolution``;
  vertices are split at creases (corners whose face normals differ by more than 30 degrees);
  at each vertex Mitsuba's ``path`` integrator estimates the incident radiance ``Lin``
  (irradiance / pi) from ``samples`` cosine-distributed rays; the result is rendered by the same
  hybrid integrator as discrad's solution (Gouraud-interpolated ``Lin`` x the diffuse lobe);
  ``seconds``: ``bake``, ``build``, ``render``, ``total``;
* ``ptracer``: Mitsuba's light tracer (``ptracer``, unbounded depth) at ``spp``.

Before the first timed run of a (method, scene, resolution) in a process, an untimed warm-up
run compiles the kernels (Dr.Jit caches them), so that every method is timed warm.

:func:`run_task` writes ``<out_dir>/<name>.exr`` (linear), ``.png`` (tone-mapped) and ``.json``
(the record: task, seconds, metrics against the reference, statistics) and returns the record.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..solution.format import jsonable

METHODS = ("discrad", "path", "bake", "ptracer")
SOLVE_KEYS = ("method", "solver", "resolution", "voxel_size", "sphere_radius", "nodes", "tol",
              "max_iterations", "direct", "direct_samples")
MESH_KEYS = ("mesh", "transfer", "transfer_radius", "simple_points", "min_size", "size_limit",
             "sensitivity", "criterion", "control_density", "max_edge")
CREASE_COS = np.cos(np.radians(30.0))

_WARM: set = set()
_SCENES: dict = {}


def load(scene, defines: dict | None = None):
    """A SceneModel, cached per process by (scene, defines)."""
    from .. import load_scene

    key = (str(scene), tuple(sorted((defines or {}).items())))
    if key not in _SCENES:
        _SCENES[key] = load_scene(scene, **(defines or {}))
    return _SCENES[key]


# --------------------------------------------------------------------------------------------
# the methods


def solve_discrad(model, spec: dict, sol_dir) -> dict:
    """The discrad part that does not depend on the image: solve, display meshes, solution
    directory ``sol_dir``; returns ``{"seconds": {solve, meshes, write, solve_stages},
    "stats", "result"}``."""
    from ..display import meshes as display
    from ..solution import format as solution
    from ..solve import pipeline

    solve_kw = {k: spec[k] for k in SOLVE_KEYS if k in spec and k != "method"}
    solve_kw["method"] = spec.get("transport", "lines")
    params = pipeline.Params(**solve_kw)
    mesh_params = display.MeshParams(**{k: spec[k] for k in MESH_KEYS if k in spec})
    t0 = time.perf_counter()
    result = pipeline.solve_scene(model, params)
    t1 = time.perf_counter()
    meshes = display.display_meshes(result, mesh_params)
    t2 = time.perf_counter()
    solution.write(result, sol_dir, meshes, mesh_params)
    t3 = time.perf_counter()
    s = result.summary()
    stats = {k: s[k] for k in ("elements", "directions", "iterations", "converged", "residual",
                               "voxel_size", "resolution", "memory_bytes")}
    stats["faces"] = int(sum(len(m.F) for m in meshes))
    stats["shapes"] = s["shapes"]
    return {"seconds": {"solve": t1 - t0, "meshes": t2 - t1, "write": t3 - t2,
                        "solve_stages": result.seconds}, "stats": stats, "result": result}


def render_discrad(model, sol_dir, spec: dict, res, seed: int = 0) -> tuple:
    """The hybrid render of a solution directory: ``(image, seconds)`` (scene substitution
    included)."""
    from ..render.images import render_solution

    r = render_solution(model, sol_dir, "discrad", int(spec.get("spp", 64)), tuple(res),
                        seed=seed, max_depth=spec.get("max_depth"))
    return r["image"], r["seconds"]["load"] + r["seconds"]["render"]


def run_discrad(model, spec: dict, res, seed: int = 0) -> dict:
    """Solve + display meshes + solution + hybrid render; returns image, seconds, stats."""
    tmp = Path(tempfile.mkdtemp(prefix="discrad-sol-"))
    try:
        out = solve_discrad(model, spec, tmp)
        img, secs = render_discrad(model, tmp, spec, res, seed)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    seconds = dict(out["seconds"], render=secs)
    seconds["total"] = seconds["solve"] + seconds["meshes"] + seconds["write"] + secs
    return {"image": img, "seconds": seconds, "stats": out["stats"], "result": out["result"]}


def run_path(model, spec: dict, res, seed: int = 0, kind: str = "path") -> dict:
    """Mitsuba's ``path`` (or ``ptracer``) at ``spec["spp"]``."""
    from ..render import images as R

    spp = int(spec.get("spp", 64))
    integ = (R.integrator_dict("path") if kind == "path"
             else {"type": "ptracer", "max_depth": -1})
    sensor = R.make_sensor(model.mi_scene, tuple(res), spp, seed)
    img, secs = R.render_image(model.mi_scene, integ, sensor, spp, seed)
    return {"image": img, "seconds": {"render": secs, "total": secs},
            "stats": {"samples": spp * int(res[0]) * int(res[1])}}


def crease_vertices(V, F, N, cos_limit: float = CREASE_COS):
    """Split vertices where face normals differ: one copy per cluster of similar corners.

    Returns ``V2 (n2, 3)``, ``F2 (m, 3)`` and unit normals ``N2 (n2, 3)`` (mean of the
    cluster's face normals).
    """
    F = np.asarray(F, np.int64)
    N = np.asarray(N, np.float64)
    corner_v = F.ravel()
    corner_n = np.repeat(N, 3, axis=0)
    order = np.argsort(corner_v, kind="stable")
    cv, cn = corner_v[order], corner_n[order]
    first = np.r_[True, cv[1:] != cv[:-1]]
    group = np.cumsum(first) - 1
    starts = np.flatnonzero(first)
    # a vertex whose corners all lie within the limit of its first corner keeps one copy
    dots = np.einsum("ij,ij->i", cn, cn[starts][group])
    bad = np.zeros(len(starts), bool)
    np.logical_or.at(bad, group, dots < cos_limit)
    cluster = np.zeros(len(cv), np.int64)  # cluster number within the vertex
    ends = np.r_[starts[1:], len(cv)]
    for g in np.flatnonzero(bad):
        reps: list[np.ndarray] = []
        for k in range(starts[g], ends[g]):
            for j, rep in enumerate(reps):
                if cn[k] @ rep >= cos_limit:
                    cluster[k] = j
                    break
            else:
                reps.append(cn[k])
                cluster[k] = len(reps) - 1
    keys, new_index = np.unique(np.stack([cv, cluster], 1), axis=0, return_inverse=True)
    new_index = new_index.ravel()
    nsum = np.zeros((len(keys), 3))
    np.add.at(nsum, new_index, cn)
    normals = nsum / np.maximum(np.linalg.norm(nsum, axis=1, keepdims=True), 1e-300)
    out = np.empty(len(cv), np.int64)
    out[order] = new_index
    return np.asarray(V)[keys[:, 0]], out.reshape(-1, 3), normals


def bake_incident(mi_scene, P, Nrm, samples: int, seed: int = 0, batch: int = 1 << 20):
    """Monte Carlo incident radiance ``Lin`` (irradiance / pi) at points ``P`` with normals
    ``Nrm``, ``samples`` samples each.

    Each sample is one emitter sample with a shadow ray (direct light, next-event estimation)
    plus one cosine-distributed ray whose radiance Mitsuba's ``path`` integrator estimates, less
    the emission of the surface that ray hits first (that light is the direct part).  Rays go
    in fixed-size batches (padded), so the kernels are compiled once.
    """
    import drjit as dr
    import mitsuba as mi

    integrator = mi.load_dict({"type": "path", "max_depth": -1})
    n = len(P)
    out = np.zeros((n, 3))
    # batches of a power-of-two size (at most ``batch``): few distinct kernels to compile
    batch = min(batch, 1 << int(np.ceil(np.log2(max(2, n * samples)))))
    per = max(1, batch // samples)
    m = per * samples
    for a in range(0, n, per):
        b = min(n, a + per)
        idx = np.minimum(np.repeat(np.arange(a, a + per), samples), n - 1)
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(int(seed * 7919 + a) % (1 << 32), m)
        si = dr.zeros(mi.SurfaceInteraction3f, m)
        nn = mi.Normal3f(*(Nrm[idx, c].astype(np.float32) for c in range(3)))
        si.p = mi.Point3f(*(P[idx, c].astype(np.float32) for c in range(3)))
        si.n = nn
        si.sh_frame = mi.Frame3f(nn)
        si.wi = mi.Vector3f(0, 0, 1)
        # direct light: emitter sampling with a visibility test
        ds, em = mi_scene.sample_emitter_direction(si, sampler.next_2d(), True)
        direct = em * dr.maximum(dr.dot(ds.d, nn), 0.0) / dr.pi
        # indirect light: a cosine-distributed ray, without the emission it hits first
        ray = si.spawn_ray(si.sh_frame.to_world(
            mi.warp.square_to_cosine_hemisphere(sampler.next_2d())))
        first = mi_scene.ray_intersect(ray)
        L, _, _ = integrator.sample(mi_scene, sampler, ray)
        L = direct + L - first.emitter(mi_scene).eval(first)
        arr = np.stack([np.array(L[c]) for c in range(3)], 1).astype(np.float64)
        out[a:b] = arr.reshape(per, samples, 3).mean(1)[: b - a]
    return out


def run_bake(model, spec: dict, res, seed: int = 0) -> dict:
    """The Monte Carlo vertex bake (see the module docstring)."""
    import mitsuba as mi

    from ..display import subdivide
    from ..display.meshes import DisplayMesh, write_ply
    from ..render.images import make_sensor, render_image
    from ..solution.binding import NEEDS_RADIANCE

    samples = int(spec.get("samples", 64))
    edge = float(np.max(model.bbox[1] - model.bbox[0])) / float(spec.get("mesh_resolution", 48))
    t0 = time.perf_counter()
    parts = []
    for index, shape in enumerate(model.shapes):
        if shape.material not in NEEDS_RADIANCE:
            continue
        Vw, Fw, _ = subdivide.weld_vertices(shape.V, shape.F)
        V, F = subdivide.uniform_subdivide(Vw, Fw, edge)[:2]
        N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
        parts.append((index, shape, *crease_vertices(V, F, N)))
    # one bake over every vertex (both sides of two-sided shapes)
    P = [p[2] for p in parts] + [p[2] for p in parts if p[1].two_sided]
    Nn = [p[4] for p in parts] + [-p[4] for p in parts if p[1].two_sided]
    Lin_all = bake_incident(model.mi_scene, np.concatenate(P), np.concatenate(Nn), samples,
                            seed)
    baked, offset = {}, 0
    for index, shape, V2, F2, _ in parts:
        Lin = Lin_all[offset:offset + len(V2)]
        offset += len(V2)
        L = shape.mean_Le()[None, :] + shape.mean_rho()[None, :] * Lin
        baked[index] = DisplayMesh(shape.id, V2, F2, L, Lin, {}, None)
    for index, shape, V2, _, _ in parts:
        if shape.two_sided:
            baked[index].Lin_back = Lin_all[offset:offset + len(V2)]
            offset += len(V2)
    vertices = int(sum(len(p[2]) for p in parts))
    t1 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="discrad-bake-"))
    try:
        d = {"type": "scene"}
        src = model.mi_scene
        for i, sensor in enumerate(src.sensors()):
            d[f"sensor-{i}"] = sensor
        for i, e in enumerate(src.emitters()):
            if e.class_name() != "AreaLight":
                d[f"emitter-{i}"] = e
        for index, (sh, sm) in enumerate(zip(src.shapes(), model.shapes, strict=True)):
            if index in baked:
                f = tmp / f"{index:03d}.ply"
                write_ply(baked[index], f)
                entry = {"type": "ply", "filename": str(f), "face_normals": True}
                if sh.bsdf() is not None:
                    entry["bsdf"] = sh.bsdf()
                if sh.emitter() is not None:
                    entry["emitter"] = {"type": "area",
                                        "radiance": {"type": "rgb",
                                                     "value": sm.mean_Le().tolist()}}
                d[sm.id] = entry
            else:
                d[sm.id or f"shape-{index}"] = sh
        scene = mi.load_dict(d, optimize=False)
        spp = int(spec.get("spp", 64))
        sensor = make_sensor(src, tuple(res), spp, seed)
        t2 = time.perf_counter()
        img, secs = render_image(scene, {"type": "discrad"}, sensor, spp, seed)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    seconds = {"bake": t1 - t0, "build": t2 - t1, "render": secs}
    seconds["total"] = seconds["bake"] + seconds["build"] + seconds["render"]
    return {"image": img, "seconds": seconds,
            "stats": {"vertices": vertices, "rays": 2 * vertices * samples, "edge": edge}}


def run_spec(model, spec: dict, res, seed: int = 0) -> dict:
    """Dispatch on ``spec["method"]``."""
    m = spec["method"]
    if m == "discrad":
        return run_discrad(model, spec, res, seed)
    if m in ("path", "ptracer"):
        return run_path(model, spec, res, seed, kind=m)
    if m == "bake":
        return run_bake(model, spec, res, seed)
    from ..errors import DiscradError

    raise DiscradError(f"unknown method {m!r}; known: {', '.join(METHODS)}")


def warm_up(model, method: str, res, key) -> None:
    """An untimed, tiny run of ``method`` so that the timed one finds its kernels compiled."""
    if key in _WARM:
        return
    tiny = {"discrad": {"method": "discrad", "resolution": 12, "sphere_radius": 2.0, "spp": 1,
                        "mesh": "uniform", "max_edge": 4.0},
            "path": {"method": "path", "spp": 1},
            "ptracer": {"method": "ptracer", "spp": 1},
            "bake": {"method": "bake", "samples": 1, "mesh_resolution": 4, "spp": 1}}[method]
    run_spec(model, tiny, res, seed=987654)
    _WARM.add(key)


# --------------------------------------------------------------------------------------------
# a task


def spec_time(rec: dict) -> float:
    """The wall time a record is compared at (``seconds.total``)."""
    return float(rec["seconds"]["total"])


def run_task(task: dict) -> dict:
    """Run one task, compare it with the reference, write EXR/PNG/JSON; returns the record."""
    from ..render import images as R
    from . import metrics as M

    model = load(task["scene"], task.get("defines"))
    spec = dict(task["spec"])
    res = tuple(int(x) for x in task["res"])
    if task.get("warm_up", True):
        warm_up(model, spec["method"], res, (task["scene"], str(task.get("defines")),
                                             spec["method"], res))
    out = run_spec(model, spec, res, int(task.get("seed", 0)))
    img = out["image"]
    rec = {"name": task["name"], "scene": task["scene"], "defines": task.get("defines") or {},
           "res": list(res), "spec": spec, "seed": int(task.get("seed", 0)),
           "seconds": out["seconds"], "time": out["seconds"]["total"], "stats": out["stats"],
           "mean": img.reshape(-1, 3).mean(0).tolist(), "host": os.uname().nodename,
           "pid": os.getpid()}
    ref = task.get("reference")
    if ref:
        r = R.read_exr(ref["exr"])
        v = R.read_exr(ref["var"]) if ref.get("var") else None
        rec["metrics"] = M.all_metrics(img, r, v, exposure=float(task.get("exposure", 1.0)))
    out_dir = task.get("out_dir")
    if out_dir:
        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        rec["files"] = R.write_images(img, d / f"{task['name']}.exr",
                                      exposure=float(task.get("exposure", 1.0)))
        tmp = d / f".{task['name']}.json.tmp-{os.getpid()}"
        tmp.write_text(json.dumps(rec, indent=1, default=jsonable))
        os.replace(tmp, d / f"{task['name']}.json")
    return rec


