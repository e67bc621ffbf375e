"""Binding a solution to a Mitsuba scene: per-vertex radiance attributes on the right meshes.

Each display mesh becomes a Mitsuba mesh with three float vertex attributes (names in
:mod:`.format`):

* ``vertex_Lin``: the cosine-weighted mean *incident* radiance (irradiance / pi), which a diffuse
  lobe of albedo ``rho`` turns into reflected radiance ``rho * Lin``; the integrators use it, so
  that textured reflectance keeps its detail and plastic's diffuse base gets Mitsuba's own weight;
* ``vertex_LinBack``: the same on the back side (two-sided shapes; zero for one-sided ones);
* ``vertex_color``: the outgoing radiance ``L`` (emission included), for viewers and exports;
* ``vertex_LinInd``, ``vertex_LinIndBack``: the indirect part of ``vertex_Lin`` (and of its back),
  which the hybrid's ``direct=render`` uses (absent from solutions written before it).

Two ways to bind, both in memory (a :class:`~.format.Solution`, or a solution directory, which is
read and checked first): :func:`substitute` builds a new scene where every solved shape is
replaced by its display mesh (what ``discrad render`` does: it works with subdivided meshes and
analytic shapes); :func:`attach` adds the attributes to the meshes of an existing scene (what the
integrators do when given ``solution=...`` in XML), which needs the scene's meshes to be the
solution's meshes: the vertex positions must match, else a :class:`SolutionError` says so.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError, SolutionError
from ..scene.materials import children, classify_bsdf, has_texture
from .format import ATTR_LIN, as_solution, mesh_shape, radiance_attributes

NEEDS_RADIANCE = ("diffuse", "plastic", "glossy", "other")


def attach(mi_scene, solution) -> list[str]:
    """Add the solution's vertex attributes to the scene's meshes (matched by id + positions).

    Shapes that already carry ``vertex_Lin`` are left as they are.  Returns the ids bound.
    Once the meshes match, the scene hash is checked too (as :func:`substitute` does), so that
    a scene whose materials or emitters changed since the solve is refused.

    Raises
    ------
    SolutionError
        A shape that needs radiance has no entry in the solution, or its mesh differs, or the
        scene's materials/emitters are not the solved scene's.
    """
    import mitsuba as mi

    sol = as_solution(solution)
    meshes = sol.mesh_by_id()
    where = sol.path if sol.path is not None else "(in memory)"
    bound = []
    todo = []
    for index, sh in enumerate(mi_scene.shapes()):
        sid = sh.id() or f"shape-{index}"
        if sh.is_mesh() and sh.has_attribute(ATTR_LIN):
            bound.append(sid)
            continue
        material = classify_bsdf(sh.bsdf())[0]
        if sid not in meshes:
            if material in NEEDS_RADIANCE:
                hint = ("; load the scene with optimize=False: Mitsuba otherwise merges meshes "
                        "and drops their ids" if not sh.id() or sid.startswith("shape-") else "")
                raise SolutionError(f"shape {sid!r} ({material}) has no radiance in the "
                                    f"solution {where}; solutions cover: {sorted(meshes)}{hint}")
            continue
        if material not in NEEDS_RADIANCE and sh.emitter() is None:
            continue  # mirrors, glass: the integrators never read their radiance
        if not sh.is_mesh():
            raise SolutionError(f"shape {sid!r} is a {sh.class_name()}, not a mesh: render with "
                                f"`discrad render`, which substitutes the solution's mesh")
        m = meshes[sid]
        V = np.asarray(m.V, np.float32).astype(np.float64)
        Vs = np.array(sh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        if Vs.shape != V.shape or np.abs(Vs - V).max() > 1e-5 * (1 + np.abs(V).max()):
            raise SolutionError(
                f"shape {sid!r}: the solution's mesh ({len(V)} vertices) is not the scene's "
                f"({len(Vs)} vertices): the scene changed since the solve, or the solution was "
                f"subdivided; render with `discrad render`, or solve again")
        todo.append((sh, m))
        bound.append(sid)
    if todo:
        _check_hash(mi_scene, sol)
    for sh, m in todo:
        for name, values in radiance_attributes(m):
            sh.add_attribute(name, 3, mi.Float(np.asarray(values, np.float32).ravel()))
    return bound


def _check_hash(mi_scene, sol) -> None:
    """Refuse a scene whose geometry matches but whose materials or emitters differ."""
    from ..scene.model import load_scene

    try:
        model = load_scene(mi_scene)
    except SceneError:
        return  # not importable as a whole (nothing to compare with): the meshes matched
    if sol.manifest.get("scene_hash") != model.hash():
        where = f"in {sol.path} " if sol.path is not None else ""
        raise SolutionError(f"the solution {where}was computed for another version of "
                            f"this scene ({sol.manifest.get('scene')}): the meshes match but the "
                            f"materials or emitters differ; solve this scene again")


def scene_dict(scene_model, replace: dict) -> dict:
    """A ``load_dict`` dictionary of the scene with some shapes replaced.

    Sensors and emitters that are not area lights are kept; every shape is kept as it is
    unless the import kept it and ``replace`` maps its model's id to a replacement (a dict or a
    Mitsuba object).  An ``instance`` becomes one world-space mesh per shape it places (its
    replacement, else :func:`world_mesh`) and the shapegroups are left out, so that each
    instance has meshes of its own.  Shape keys are unique even when ids are missing or
    repeated.

    Parameters
    ----------
    scene_model : SceneModel
    replace : dict of str -> dict or Mitsuba object
    """
    src = scene_model.mi_scene
    d = {"type": "scene"}
    for i, sensor in enumerate(src.sensors()):
        d[f"sensor-{i}"] = sensor
    for i, e in enumerate(src.emitters()):
        if e.class_name() != "AreaLight":
            d[f"emitter-{i}"] = e
    models = {id(m.mi_shape): m for m in scene_model.shapes  # shapes the import kept
              if m.instance is None}
    placed: dict[int, list] = {}
    for m in scene_model.shapes:
        if m.instance is not None:
            placed.setdefault(id(m.instance), []).append(m)
    for index, sh in enumerate(src.shapes()):
        if id(sh) in placed:
            for m in placed[id(sh)]:
                d[_unique(d, m.id, index)] = replace[m.id] if m.id in replace else world_mesh(m)
            continue
        model = models.get(id(sh))
        key = _unique(d, (model.id if model is not None else sh.id()) or f"shape-{index}",
                      index)
        d[key] = replace.get(model.id, sh) if model is not None else sh
    return d


def _unique(d: dict, key: str, index: int) -> str:
    return f"{key}-{index}" if key in d else key


def world_mesh(model):
    """A plain Mitsuba mesh of a shape model's world-space triangles, with its BSDF and area
    emitter (a shape an instance placed, where no display mesh replaces it)."""
    import mitsuba as mi

    props = mi.Properties()
    sh = model.mi_shape
    if sh.bsdf() is not None:
        props["bsdf"] = sh.bsdf()
    if sh.emitter() is not None:
        props["emitter"] = mi.load_dict({"type": "area", "radiance": {
            "type": "rgb", "value": model.mean_Le().tolist()}})
    m = mi.Mesh(model.id, len(model.V), len(model.F), props, has_vertex_normals=False,
                has_vertex_texcoords=False)
    p = mi.traverse(m)
    p["vertex_positions"] = mi.Float(np.asarray(model.V, np.float32).ravel())
    p["faces"] = mi.UInt32(np.asarray(model.F, np.uint32).ravel())
    p.update()
    return m


def load_scene_dict(d: dict):
    """``mi.load_dict(d, optimize=False)``; a failure is a :class:`SolutionError`."""
    import mitsuba as mi

    try:
        return mi.load_dict(d, optimize=False)
    except Exception as ex:  # noqa: BLE001
        raise SolutionError(f"could not build the scene with the solution's meshes: {ex}") \
            from None


def area_emitter(model, mesh):
    """The area emitter of a display mesh: the shape's own ``radiance`` texture when it is
    textured and the mesh has texture coordinates (the texture is then reproduced exactly), else
    its mean radiance."""
    import mitsuba as mi

    emitter = model.mi_shape.emitter()
    if has_texture(emitter) and getattr(mesh, "uv", None) is not None:
        return mi.load_dict({"type": "area", "radiance": children(emitter)["radiance"]})
    return mi.load_dict({"type": "area", "radiance": {"type": "rgb",
                                                      "value": model.mean_Le().tolist()}})


#: analytic emitting shapes kept as they are rather than replaced by their display mesh:
#: Mitsuba samples a sphere light by the solid angle of the cap it shows the receiver, a mesh
#: only by area (on the glossy plates of ``benchmarks/glossy_plates.py`` the tessellated lights
#: made the hybrid's direct light 4x noisier than path's, and its render slower)
KEEP_ANALYTIC = ("Sphere",)


def keeps_analytic(model) -> bool:
    """Whether :func:`substitute` keeps ``model``'s own analytic emitting shape."""
    sh = model.mi_shape
    return (sh.emitter() is not None and sh.class_name() in KEEP_ANALYTIC
            and model.instance is None and model.render_bsdf in (None, sh.bsdf()))


def analytic_emitter(model, mesh):
    """``model``'s own (analytic) emitting shape carrying the display mesh's radiance
    attributes (:func:`.format.radiance_attributes`) as constant textures: their area means
    (vertex weights: a third of the adjacent triangles' areas).  The light a lamp's surface
    reflects is small beside what it emits; its spatial variation is given up.

    The attributes are set on the scene model's own shape object (the substituted scene shares
    it): path renders of the model ignore them, and a later substitution replaces them."""
    import mitsuba as mi

    from ..display.conserve import vertex_weights

    sh = model.mi_shape
    w = vertex_weights(mesh.V, mesh.F)
    for name, values in radiance_attributes(mesh):
        mean = (w[:, None] * np.asarray(values, float)).sum(0) / max(w.sum(), 1e-300)
        if sh.has_attribute(name):
            sh.remove_attribute(name)
        texel = mi.Bitmap(np.asarray(mean, np.float32).reshape(1, 1, 3))
        sh.add_texture_attribute(name, mi.load_dict({"type": "bitmap", "bitmap": texel,
                                                     "raw": True, "filter_type": "nearest"}))
    return sh


def substitute(scene_model, solution) -> object:
    """A new Mitsuba scene: each solved shape replaced by its display mesh (BSDF and area
    emitter kept, a textured one with its texture), sensors, integrator-independent emitters
    and everything else kept.

    ``solution`` is a :class:`~.format.Solution` or a solution directory; either way it must be
    the solution of ``scene_model`` (scene hash).  Shapes whose radiance is never read (purely
    specular ones: mirrors, glass; no emitter) keep their own geometry, so that an analytic
    sphere stays a sphere for the traced reflection and refraction rays instead of becoming a
    flat-shaded polyhedron; an emitting analytic sphere stays a sphere too (:func:`keeps_analytic`,
    :func:`analytic_emitter`), so that its light is sampled by solid angle as path samples it.
    """

    sol = as_solution(solution, scene=scene_model)
    meshes = sol.mesh_by_id()
    replace = {}
    for model in scene_model.shapes:
        sh = model.mi_shape
        if model.id not in meshes or not (model.material in NEEDS_RADIANCE
                                          or sh.emitter() is not None):
            continue
        if keeps_analytic(model):
            replace[model.id] = analytic_emitter(model, meshes[model.id])
            continue
        emitter = area_emitter(model, meshes[model.id]) if sh.emitter() is not None else None
        replace[model.id] = mesh_shape(meshes[model.id], model.render_bsdf or sh.bsdf(), emitter)
    return load_scene_dict(scene_dict(scene_model, replace))
