"""One timed run of one method on one scene, camera and resolution.

A *task* is a plain dict (so that it travels to a Dask worker)::

    {"name": "discrad-r48-R4", "scene": "cornell-box", "defines": {}, "res": [256, 256],
     "spec": {"method": "discrad", "resolution": 48, "sphere_radius": 4.0, "spp": 64},
     "reference": {"exr": ".../ref.exr", "var": ".../ref.var.exr"}, "out_dir": "...",
     "seed": 1000, "exposure": 1.0}

Methods (``spec["method"]``):

* ``discrad``: :func:`~mitsuba_discrad.solve.pipeline.solve_scene` with the spec's solve
  parameters (any field of :class:`~mitsuba_discrad.solve.pipeline.Params`, :data:`SOLVE_KEYS`,
  but ``method``: the transport is ``spec["transport"]``) and the display meshes (any field of
  :class:`~mitsuba_discrad.display.meshes.MeshParams`, :data:`MESH_KEYS`), bound in memory (a
  :class:`~mitsuba_discrad.solution.format.Solution`: no file is written), then the hybrid
  ``discrad`` integrator at ``spp`` (the render keys, :data:`RENDER_KEYS`: ``spp``,
  ``max_depth``, ``render_direct``: the integrator's ``direct``, radiosity or render, as the
  spec's ``direct`` is the solve's; ``gather``); ``seconds`` has ``solve`` (the pipeline's total),
  ``meshes`` (display meshes and the in-memory solution), ``render`` (scene substitution
  included) and ``total`` (their sum: everything from the loaded scene to the image);
* ``path``: Mitsuba's ``path`` (unbounded depth) at ``spp``;
* ``bake``: a Monte Carlo vertex bake ("bake to vertex colours"): every shape that needs
  radiance is welded and uniformly subdivided to edges of at most ``bbox / mesh_resolution``;
  vertices are split at creases as the display meshes are (faces more than 30 degrees apart
  get their own copy of a vertex: :func:`bake_vertices`); at each vertex Mitsuba's ``path``
  integrator estimates the incident radiance ``Lin`` (irradiance / pi) from ``samples``
  cosine-distributed rays; the result is rendered by the same hybrid integrator as discrad's
  solution (Gouraud-interpolated ``Lin`` x the diffuse lobe), its meshes bound in memory as a
  solution's are (:func:`~mitsuba_discrad.solution.binding.scene_dict`, no file written);
  ``seconds``: ``bake``, ``build``, ``render``, ``total``;
* ``ptracer``: Mitsuba's light tracer (``ptracer``, unbounded depth) at ``spp``;
* ``path-oidn``: the peer a user would pick for a fast still: Mitsuba's ``path`` at ``spp`` (the
  same image as ``path`` of that seed), albedo and normal AOVs rendered by Mitsuba's ``aov``
  integrator at the same spp, and Intel Open Image Denoise (``pyoidn``, CPU) on the three
  (:func:`~mitsuba_discrad.render.denoise.denoised_path`); ``seconds``: ``render``, ``aovs``,
  ``denoise``, ``total``.

Before the first timed run of a (method, scene, resolution) in a process, an untimed warm-up
run compiles the kernels (Dr.Jit caches them), so that every method is timed warm.

:func:`run_task` writes ``<out_dir>/<name>.exr`` (linear), ``.png`` (tone-mapped) and ``.json``
(the record: task, seconds, metrics against the reference, statistics) and returns the record.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from ..display.meshes import MeshParams
from ..files import write_json
from ..solve.pipeline import Params

METHODS = ("discrad", "path", "bake", "ptracer", "path-oidn")
#: the solve parameters a discrad spec may set (every field of Params; ``method`` is the
#: comparison's method there, the transport is ``spec["transport"]``)
SOLVE_KEYS = tuple(f.name for f in dataclasses.fields(Params))
#: the display-mesh parameters a discrad spec may set (every field of MeshParams)
MESH_KEYS = tuple(f.name for f in dataclasses.fields(MeshParams))
#: the hybrid render's keys of a discrad spec (``render_direct``: the integrator's ``direct``)
RENDER_KEYS = ("spp", "max_depth", "render_direct", "gather")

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


def solve_discrad(model, spec: dict) -> dict:
    """The discrad part that does not depend on the image: solve, display meshes, and the
    in-memory solution; returns ``{"seconds": {solve, meshes, solve_stages}, "stats",
    "result", "solution"}`` (``meshes``: display meshes and the solution)."""
    from ..display import meshes as display
    from ..solution.format import Solution
    from ..solve import pipeline

    solve_kw = {k: spec[k] for k in SOLVE_KEYS if k in spec and k != "method"}
    solve_kw["method"] = spec.get("transport", "lines")
    params = pipeline.Params(**solve_kw)
    mesh_params = display.MeshParams(**{k: spec[k] for k in MESH_KEYS if k in spec})
    t0 = time.perf_counter()
    result = pipeline.solve_scene(model, params)
    t1 = time.perf_counter()
    meshes = display.display_meshes(result, mesh_params)
    sol = Solution.from_result(result, meshes, mesh_params)
    t2 = time.perf_counter()
    s = result.summary()
    stats = {k: s[k] for k in ("elements", "directions", "iterations", "converged", "residual",
                               "voxel_size", "resolution", "memory_bytes")}
    stats["faces"] = int(sum(len(m.F) for m in meshes))
    stats["shapes"] = s["shapes"]
    return {"seconds": {"solve": t1 - t0, "meshes": t2 - t1, "solve_stages": result.seconds},
            "stats": stats, "result": result, "solution": sol}


def render_discrad(model, solution, spec: dict, res, seed: int = 0) -> tuple:
    """The hybrid render of a solution (a Solution, bound in memory, or a directory):
    ``(image, seconds)`` (scene substitution included)."""
    from ..render.images import render_solution

    r = render_solution(model, solution, "discrad", int(spec.get("spp", 64)), tuple(res),
                        seed=seed, max_depth=spec.get("max_depth"),
                        direct=spec.get("render_direct"), gather=spec.get("gather"))
    return r["image"], r["seconds"]["load"] + r["seconds"]["render"]


def run_discrad(model, spec: dict, res, seed: int = 0) -> dict:
    """Solve + display meshes + in-memory solution + hybrid render; returns image, seconds,
    stats."""
    out = solve_discrad(model, spec)
    img, secs = render_discrad(model, out["solution"], spec, res, seed)
    seconds = dict(out["seconds"], render=secs)
    seconds["total"] = seconds["solve"] + seconds["meshes"] + secs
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


def run_path_oidn(model, spec: dict, res, seed: int = 0) -> dict:
    """Mitsuba's ``path`` at ``spec["spp"]``, denoised by OIDN with albedo and normal AOVs."""
    from ..render.denoise import denoised_path

    spp = int(spec.get("spp", 64))
    r = denoised_path(model.mi_scene, tuple(res), spp, seed)
    return {"image": r["image"], "seconds": r["seconds"],
            "stats": {"samples": spp * int(res[0]) * int(res[1])}}


def bake_vertices(V, F):
    """The bake's vertices: ``V`` split at creases as the display meshes are
    (:func:`~mitsuba_discrad.display.transfer.crease_classes`), ordered by vertex and then by
    each copy's first corner (the order the bake's samples are drawn in).

    Each copy's normal is the plain mean of its faces' normals (the display's crease classes
    carry area-weighted normals; the bake keeps its own, which on the slightly warped walls of
    the Cornell box differ by up to 1e-3).

    Returns ``V2 (n2, 3)``, ``F2 (m, 3)`` and unit normals ``N2 (n2, 3)``.
    """
    from ..display.transfer import crease_classes, face_geometry

    N, A, _ = face_geometry(V, F)
    cls_v, _, inv = crease_classes(V, F, N, A)
    first = np.full(len(cls_v), len(inv), np.int64)
    np.minimum.at(first, inv, np.arange(len(inv)))
    order = np.lexsort((first, cls_v))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    new_index = rank[inv]
    nsum = np.zeros((len(cls_v), 3))
    np.add.at(nsum, new_index, np.repeat(N, 3, axis=0))
    normals = nsum / np.maximum(np.linalg.norm(nsum, axis=1, keepdims=True), 1e-300)
    return np.asarray(V)[cls_v[order]], new_index.reshape(-1, 3), normals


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


def bake_meshes(model, samples: int, edge: float, seed: int = 0) -> tuple[dict, int]:
    """The baked display meshes of the shapes that need radiance: ``({shape index:
    DisplayMesh}, vertices)`` (see the module docstring)."""
    from ..display import subdivide
    from ..display.meshes import DisplayMesh
    from ..solution.binding import NEEDS_RADIANCE

    parts = []
    for index, shape in enumerate(model.shapes):
        if shape.material not in NEEDS_RADIANCE:
            continue
        Vw, Fw, _ = subdivide.weld_vertices(shape.V, shape.F)
        V, F, stats = subdivide.uniform_subdivide(Vw, Fw, edge)
        parts.append((index, shape, *bake_vertices(V, F), stats["origin"]))
    # one bake over every vertex (both sides of two-sided shapes)
    P = [p[2] for p in parts] + [p[2] for p in parts if p[1].two_sided]
    Nn = [p[4] for p in parts] + [-p[4] for p in parts if p[1].two_sided]
    Lin_all = bake_incident(model.mi_scene, np.concatenate(P), np.concatenate(Nn), samples,
                            seed)
    baked, offset = {}, 0
    for index, shape, V2, F2, _, _ in parts:
        Lin = Lin_all[offset:offset + len(V2)]
        offset += len(V2)
        L = shape.mean_Le()[None, :] + shape.mean_rho()[None, :] * Lin
        baked[index] = DisplayMesh(shape.id, V2, F2, L, Lin, {}, None)
    for index, shape, V2, _, _, _ in parts:
        if shape.two_sided:
            baked[index].Lin_back = Lin_all[offset:offset + len(V2)]
            offset += len(V2)
    for index, shape, _, _, _, origin in parts:
        baked[index] = with_emitter_uv(shape, baked[index], origin)
    return baked, int(sum(len(p[2]) for p in parts))


def with_emitter_uv(shape, mesh, origin):
    """A baked mesh of a shape with a textured area emitter gets texture coordinates (the
    shape's, interpolated at its corners, vertices split at seams), so that the baked scene's
    emitter keeps its texture as a solution's does
    (:func:`~mitsuba_discrad.solution.binding.substitute`); other meshes are returned as they
    are.  ``origin``: the shape's face each baked face lies in."""
    from ..display import attributes
    from ..scene.materials import has_texture

    sh = shape.mi_shape
    if shape.uv is None or sh.emitter() is None or not has_texture(sh.emitter()):
        return mesh
    B = attributes.corner_barycentrics(shape.V, shape.F, mesh.V, mesh.F, origin)
    corners = attributes.corner_values(shape.uv, shape.F, origin, B)
    vid, F, uv = attributes.split_by_corner_values(mesh.F, corners)
    back = mesh.Lin_back[vid] if mesh.Lin_back is not None else None
    return dataclasses.replace(mesh, V=mesh.V[vid], F=F, L=mesh.L[vid], Lin=mesh.Lin[vid],
                               Lin_back=back, uv=uv)


def baked_scene(model, baked: dict):
    """The scene with each baked shape replaced by its baked mesh (BSDF and area emitter
    kept, a textured emitter with its texture), bound in memory as a solution's meshes are."""
    from ..solution.binding import area_emitter, load_scene_dict, mesh_shape, scene_dict

    replace = {}
    for index, mesh in baked.items():
        shape = model.shapes[index]
        sh = shape.mi_shape
        emitter = area_emitter(shape, mesh) if sh.emitter() is not None else None
        replace[shape.id] = mesh_shape(mesh, shape.render_bsdf or sh.bsdf(), emitter)
    return load_scene_dict(scene_dict(model, replace))


def run_bake(model, spec: dict, res, seed: int = 0) -> dict:
    """The Monte Carlo vertex bake (see the module docstring)."""
    from ..render.images import make_sensor, render_image

    samples = int(spec.get("samples", 64))
    edge = float(np.max(model.bbox[1] - model.bbox[0])) / float(spec.get("mesh_resolution", 48))
    t0 = time.perf_counter()
    baked, vertices = bake_meshes(model, samples, edge, seed)
    t1 = time.perf_counter()
    scene = baked_scene(model, baked)
    spp = int(spec.get("spp", 64))
    sensor = make_sensor(model.mi_scene, tuple(res), spp, seed)
    t2 = time.perf_counter()
    img, secs = render_image(scene, {"type": "discrad"}, sensor, spp, seed)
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
    if m == "path-oidn":
        return run_path_oidn(model, spec, res, seed)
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
            "path-oidn": {"method": "path-oidn", "spp": 1},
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
    from ..files import read_exr
    from ..render.images import write_images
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
        r = read_exr(ref["exr"])
        v = read_exr(ref["var"]) if ref.get("var") else None
        rec["metrics"] = M.all_metrics(img, r, v, exposure=float(task.get("exposure", 1.0)))
    out_dir = task.get("out_dir")
    if out_dir:
        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        rec["files"] = write_images(img, d / f"{task['name']}.exr",
                                    exposure=float(task.get("exposure", 1.0)))
        write_json(rec, d / f"{task['name']}.json")
    return rec
