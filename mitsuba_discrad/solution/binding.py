"""Binding a solution to a Mitsuba scene: per-vertex radiance attributes on the right meshes.

A solution directory holds, for each shape, a display mesh ``shapes/<id>.ply`` (Mitsuba's own PLY
writer) with two float vertex attributes:

* ``vertex_Lin``: the cosine-weighted mean *incident* radiance (irradiance / pi), which a diffuse
  lobe of albedo ``rho`` turns into reflected radiance ``rho * Lin``; the integrators use it, so
  that textured reflectance keeps its detail and plastic's diffuse base gets Mitsuba's own weight;
* ``vertex_LinBack``: the same on the back side (two-sided shapes; zero for one-sided ones);
* ``vertex_color``: the outgoing radiance ``L`` (emission included), for viewers and exports.

Two ways to bind: :func:`substitute` builds a new scene where every solved shape is replaced by its
display mesh (what ``discrad render`` does: it works with subdivided meshes and analytic shapes);
:func:`attach` adds the attributes to the meshes of an existing scene (what the integrators do when
given ``solution=...`` in XML), which needs the scene's meshes to be the solution's meshes: the
vertex positions must match, else a :class:`SolutionError` says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SolutionError

ATTR_LIN = "vertex_Lin"
ATTR_LIN_BACK = "vertex_LinBack"
ATTR_L = "vertex_color"
NEEDS_RADIANCE = ("diffuse", "plastic", "glossy", "other")


def shape_files(sol_dir) -> dict[str, Path]:
    """``{shape_id: ply path}`` of a checked solution."""
    from .format import read_manifest

    manifest = read_manifest(sol_dir)
    d = Path(sol_dir)
    out = {}
    for entry in manifest.get("meshes", []):
        out[entry["id"]] = d / entry["file"]
    if not out:
        raise SolutionError(f"the solution in {d} has no display meshes (solve again with this "
                            f"version of mitsuba-discrad)")
    return out


def _mesh_arrays(path: Path):
    import mitsuba as mi

    m = mi.load_dict({"type": "ply", "filename": str(path)})
    V = np.array(m.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
    return m, V


def attach(mi_scene, sol_dir) -> list[str]:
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

    from ..scene.model import classify_bsdf

    files = shape_files(sol_dir)
    bound = []
    todo = []
    for index, sh in enumerate(mi_scene.shapes()):
        sid = sh.id() or f"shape-{index}"
        if sh.is_mesh() and sh.has_attribute(ATTR_LIN):
            bound.append(sid)
            continue
        material = classify_bsdf(sh.bsdf())[0]
        if sid not in files:
            if material in NEEDS_RADIANCE:
                hint = ("; load the scene with optimize=False: Mitsuba otherwise merges meshes "
                        "and drops their ids" if not sh.id() or sid.startswith("shape-") else "")
                raise SolutionError(f"shape {sid!r} ({material}) has no radiance in the "
                                    f"solution {sol_dir}; solutions cover: {sorted(files)}{hint}")
            continue
        if material not in NEEDS_RADIANCE and sh.emitter() is None:
            continue  # mirrors, glass: the integrators never read their radiance
        if not sh.is_mesh():
            raise SolutionError(f"shape {sid!r} is a {sh.class_name()}, not a mesh: render with "
                                f"`discrad render`, which substitutes the solution's mesh")
        m, V = _mesh_arrays(files[sid])
        Vs = np.array(sh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        if Vs.shape != V.shape or np.abs(Vs - V).max() > 1e-5 * (1 + np.abs(V).max()):
            raise SolutionError(
                f"shape {sid!r}: the solution's mesh ({len(V)} vertices) is not the scene's "
                f"({len(Vs)} vertices): the scene changed since the solve, or the solution was "
                f"subdivided; render with `discrad render`, or solve again")
        todo.append((sh, m))
        bound.append(sid)
    if todo:
        _check_hash(mi_scene, sol_dir)
    for sh, m in todo:
        for name in (ATTR_LIN, ATTR_LIN_BACK, ATTR_L):
            sh.add_attribute(name, 3, mi.Float(np.array(m.attribute_buffer(name))))
    return bound


def _check_hash(mi_scene, sol_dir) -> None:
    """Refuse a scene whose geometry matches but whose materials or emitters differ."""
    from ..errors import SceneError
    from ..scene.model import load_scene
    from .format import read_manifest

    try:
        model = load_scene(mi_scene)
    except SceneError:
        return  # not importable as a whole (nothing to compare with): the meshes matched
    manifest = read_manifest(sol_dir, check_files=False)
    if manifest.get("scene_hash") != model.hash():
        raise SolutionError(f"the solution in {sol_dir} was computed for another version of "
                            f"this scene ({manifest.get('scene')}): the meshes match but the "
                            f"materials or emitters differ; solve this scene again")


def substitute(scene_model, sol_dir) -> object:
    """A new Mitsuba scene: each solved shape replaced by its display mesh (BSDF and area
    emitter kept), sensors, integrator-independent emitters and everything else kept.

    Shapes whose radiance is never read (purely specular ones: mirrors, glass; no emitter) keep
    their own geometry, so that an analytic sphere stays a sphere for the traced reflection and
    refraction rays instead of becoming a flat-shaded polyhedron.
    """
    import mitsuba as mi

    from .format import read_manifest

    read_manifest(sol_dir, scene=scene_model)
    files = shape_files(sol_dir)
    src = scene_model.mi_scene
    d = {"type": "scene"}
    for i, sensor in enumerate(src.sensors()):
        d[f"sensor-{i}"] = sensor
    for i, e in enumerate(src.emitters()):
        if e.class_name() != "AreaLight":
            d[f"emitter-{i}"] = e
    models = {id(m._mi_shape): m for m in scene_model.shapes}  # shapes the import kept
    for index, sh in enumerate(src.shapes()):
        model = models.get(id(sh))
        if model is None:  # a shape the solver left out (not tessellable): keep it as it is
            d[sh.id() or f"shape-{index}"] = sh
            continue
        sid = model.id
        needs = model.material in NEEDS_RADIANCE or sh.emitter() is not None
        if sid in files and needs:
            entry = {"type": "ply", "filename": str(files[sid]), "face_normals": True}
            if sh.bsdf() is not None:
                entry["bsdf"] = sh.bsdf()
            if sh.emitter() is not None:
                Le = model.mean_Le()
                entry["emitter"] = {"type": "area", "radiance": {"type": "rgb",
                                                                 "value": Le.tolist()}}
            d[sid] = entry
        else:
            d[sid if sid else f"shape-{index}"] = sh
    try:
        return mi.load_dict(d, optimize=False)
    except Exception as ex:  # noqa: BLE001
        raise SolutionError(f"could not build the scene with the solution's meshes: {ex}") \
            from None
