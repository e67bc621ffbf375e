"""Mitsuba scene -> :class:`SceneModel`: plain world-space arrays, one entry per Mitsuba shape.

Everything downstream (voxelisation, solver, transfer) reads only this model.  Radiometric
quantities are *radiance*: ``Le`` is the emitted radiance of the shape's front side (what
Mitsuba's ``area`` emitter returns), ``rho`` the diffuse reflectance (albedo), so that the solver
solves ``L = Le + rho * (1/pi) * integral L_in cos(theta) d omega``.

Triangles come from :mod:`.tessellate` (meshes, OBJ polygons, analytic shapes), material classes
and reflectance from :mod:`.materials` (one rule per Mitsuba BSDF); non-area emitters (point,
spot, directional, projector, constant, envmap, sunsky) are kept as plain parameter dicts
(:class:`EmitterModel`): small values as they are, large arrays (an envmap's texture) by digest.
Participating media and ``sdfgrid`` shapes are refused (:class:`~..errors.SceneError`); where a
BSDF is approximated, one warning per shape (:func:`.materials.approximations`).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .materials import (
    approximations,
    check_bsdf,
    classify_bsdf,
    eval_field,
    face_reflectance,
    mean_reflectance,
)
from .tessellate import (
    DEFAULT_TESSELLATION,
    can_tessellate,
    instance_children,
    is_instance,
    obj_filenames,
    shape_triangles,
    shape_vertex_normals,
    transform_triangles,
)

#: Bundled scenes, by name (``cornell-box`` -> ``scenes/cornell-box.xml``).
SCENES_PACKAGE = "mitsuba_discrad.scenes"


@dataclass
class ShapeModel:
    """One Mitsuba shape as arrays (world space).

    Attributes
    ----------
    id : str
        The shape's Mitsuba id (or a generated ``shape-<index>`` when it has none).
    kind : str
        Mitsuba class of the shape (``Mesh``, ``Sphere``, ...).
    V : (n, 3) float64
        Vertex positions.
    F : (m, 3) int64
        Triangles (indices into ``V``), zero-area ones removed.
    N : (m, 3) float64
        Unit face normals (front side, from the winding: ``(v1 - v0) x (v2 - v0)``).
    face_area : (m,) float64
        Triangle areas.
    uv : (n, 2) float64 or None
        Texture coordinates (used to evaluate textured reflectance).
    material : str
        Material class, see :mod:`.materials`.
    bsdf : str
        Mitsuba BSDF class name (``SmoothDiffuse``, ``TwoSidedBRDF``, ...).
    rho : (m, 3) float64
        Diffuse reflectance evaluated at each face's centroid (per-element values come from
        :func:`.materials.eval_reflectance`, the area mean from :meth:`mean_rho`).
    Le : (m, 3) float64
        Emitted radiance of each face's front side (zero when the shape emits nothing).
    two_sided : bool
        Whether the BSDF reflects on the back side too.
    textured : bool
        Whether the reflectance varies over the surface (then evaluate per element).
    mi_shape : mitsuba.Shape
        The Mitsuba shape (for a shape placed by an instance: the shapegroup's shape, shared
        by every instance of the group).
    instance : mitsuba.Shape or None
        The Mitsuba ``instance`` that placed this shape (its id is ``<instance id>/<shape>``).
    vertex_normals : (n, 3) float64 or None
        Unit shading normals at the vertices, front side (a mesh's own, an analytic shape's
        exact ones), carried to the display meshes so that the hybrid shades as Mitsuba does.
    render_bsdf : mitsuba.BSDF or None
        The BSDF the hybrid renders the shape with instead of its own, where Mitsuba cannot
        sample the own one's lobes apart (:func:`.materials.render_bsdf`); None: its own.
    """

    id: str
    kind: str
    V: np.ndarray
    F: np.ndarray
    N: np.ndarray
    face_area: np.ndarray
    uv: np.ndarray | None
    material: str
    bsdf: str
    rho: np.ndarray
    Le: np.ndarray
    two_sided: bool
    textured: bool = False
    mi_shape: object = field(default=None, repr=False, compare=False)
    instance: object = field(default=None, repr=False, compare=False)
    vertex_normals: np.ndarray | None = None
    render_bsdf: object = field(default=None, repr=False, compare=False)

    @property
    def area(self) -> float:
        return float(self.face_area.sum())

    @property
    def emitting(self) -> bool:
        return bool(np.any(self.Le > 0))

    def mean_rho(self) -> np.ndarray:
        """Area-weighted mean reflectance, (3,) float (a textured shape's: the texture's mean
        over the surface, :func:`.materials.mean_reflectance`)."""
        return mean_reflectance(self)

    def mean_Le(self) -> np.ndarray:
        """Area-weighted mean emitted radiance, (3,) float."""
        return (self.Le * self.face_area[:, None]).sum(0) / max(self.area, 1e-300)


#: Mitsuba shapes refused (no surface the radiosity can carry), with what to do instead
UNSUPPORTED_SHAPES = {"SDFGrid": "convert the signed distance field to a mesh (marching cubes)"}
#: Parameters with more values than this are kept by digest, not by value (an envmap's texture).
MAX_PARAM_VALUES = 64


@dataclass
class EmitterModel:
    """A non-area emitter (point, spot, directional, projector, environment, ...).

    Attributes
    ----------
    type : str
        Mitsuba class name: ``PointLight``, ``SpotLight``, ``DirectionalEmitter``,
        ``Projector``, ``ConstantBackgroundEmitter``, ``EnvironmentMapEmitter``,
        ``SunskyEmitter``, ...
    params : dict
        Plain small values: position, intensity, radiance, to_world (4x4), a texture's to_uv
        (3x3), cutoff_angle, ...
    digests : dict
        Large parameters (more than :data:`MAX_PARAM_VALUES` values): ``{"shape", "sha256"}``.
    delta : bool
        A delta position or direction (point, spot, projector, directional): no surface or
        direction can gather it, only shooting it (``direct="shoot"``) lights the scene.
    infinite : bool
        Reached by rays that leave the scene (environment, directional).
    """

    type: str
    params: dict
    digests: dict = field(default_factory=dict)
    delta: bool = False
    infinite: bool = False


@dataclass
class SceneModel:
    """The whole scene: shapes, non-area emitters, bounding box, source."""

    shapes: list[ShapeModel]
    emitters: list[EmitterModel]
    bbox: np.ndarray  # (2, 3) float64: min, max
    source: str  # file path, bundled name or "<dict>"
    mi_scene: object = field(default=None, repr=False, compare=False)

    def shape(self, shape_id: str) -> ShapeModel:
        for s in self.shapes:
            if s.id == shape_id:
                return s
        raise KeyError(f"no shape with id {shape_id!r}; ids: {[s.id for s in self.shapes]}")

    def hash(self) -> str:
        """SHA-256 of the geometry and materials: a solution is bound to this."""
        h = hashlib.sha256()
        for s in self.shapes:
            h.update(s.id.encode())
            for a in (s.V, s.F, s.rho, s.Le):
                h.update(np.ascontiguousarray(np.round(a, 9) if a.dtype.kind == "f" else a))
            h.update(b"2" if s.two_sided else b"1")
        for e in self.emitters:
            h.update(repr((e.type, sorted((k, np.round(np.asarray(v, float), 9).tolist())
                                          for k, v in e.params.items()))).encode())
            for k in sorted(e.digests):
                h.update(f"{k}:{e.digests[k]['sha256']}".encode())
        return h.hexdigest()

    def summary(self) -> dict:
        """The ``scene-info --json`` object."""
        emitters = [{"type": "area", "shape": s.id, "radiance": s.mean_Le().tolist()}
                    for s in self.shapes if s.emitting]
        emitters += [{"type": e.type, **{k: np.asarray(v).tolist() for k, v in e.params.items()},
                      **{k: dict(d) for k, d in e.digests.items()}}
                     for e in self.emitters]
        return {
            "source": self.source,
            "shapes": [{
                "id": s.id, "triangles": int(len(s.F)), "area": s.area, "material": s.material,
                "bsdf": s.bsdf, "reflectance": s.mean_rho().tolist(),
                "emission": s.mean_Le().tolist(), "two_sided": s.two_sided,
            } for s in self.shapes],
            "emitters": emitters,
            "bbox": self.bbox.tolist(),
        }


# --------------------------------------------------------------------------------------------
# locating scenes


def bundled_scenes() -> dict[str, Path]:
    """Names and paths of the bundled scenes."""
    root = resources.files(SCENES_PACKAGE)
    return {p.name[:-4]: Path(str(p)) for p in root.iterdir() if p.name.endswith(".xml")}


def resolve_scene(scene: str | os.PathLike) -> Path:
    """A path to an XML file, or the name of a bundled scene -> an existing path."""
    p = Path(scene)
    if p.suffix.lower() == ".xml" or p.exists() or os.sep in str(scene):
        if not p.exists():
            raise SceneError(f"scene file not found: {p}")
        if p.is_dir():
            raise SceneError(f"scene path is a directory, not an XML file: {p}")
        return p
    names = bundled_scenes()
    if str(scene) in names:
        return names[str(scene)]
    raise SceneError(f"unknown scene {str(scene)!r}: not a file, and not a bundled scene "
                     f"(bundled: {', '.join(sorted(names))})")


# --------------------------------------------------------------------------------------------
# loading


def load_mitsuba_scene(scene, **params):
    """Load with Mitsuba, shapes kept apart (``optimize=False``); errors become SceneError."""
    from .. import runtime

    runtime.init_backend()
    import mitsuba as mi

    try:
        if isinstance(scene, dict):
            return mi.load_dict(scene, optimize=False), "<dict>"
        if isinstance(scene, mi.Scene):
            return scene, "<mitsuba.Scene>"
        path = resolve_scene(scene)
        return mi.load_file(str(path), optimize=False, **params), str(path)
    except SceneError:
        raise
    except Exception as ex:  # Mitsuba raises RuntimeError/ValueError with a long message
        msg = " ".join(str(ex).split())
        raise SceneError(f"Mitsuba could not load the scene: {msg}") from None


def load_scene(scene, *, tessellation: int = DEFAULT_TESSELLATION, **params) -> SceneModel:
    """Import a Mitsuba scene as a :class:`SceneModel` (:func:`_load_scene`).

    A refused scene's error is raised afresh, from this frame: the traceback of the first one
    holds the frames that hold the Mitsuba scene, and while anything keeps that traceback (a
    test's ``pytest.raises``, a caller that stores the error) its plugins stay registered, and
    Mitsuba's virtual calls over every BSDF then reach a refused one: a bump map whose texture
    cannot be differentiated made every later render of the process fail with
    ``Texture::eval_1_grad(): not implemented``.
    """
    err = None
    try:
        return _load_scene(scene, tessellation=tessellation, **params)
    except SceneError as e:
        err = SceneError(str(e))
    raise err


def _load_scene(scene, *, tessellation: int = DEFAULT_TESSELLATION, **params) -> SceneModel:
    """Import a Mitsuba scene as a :class:`SceneModel`.

    Parameters
    ----------
    scene : str, path, dict or mitsuba.Scene
        An XML file, the name of a bundled scene (``"cornell-box"``), a scene dict or a scene.
    tessellation : int
        Resolution of the tessellation of analytic shapes (sphere: icosphere subdivisions;
        disk and cylinder: ``16 * 2**tessellation`` segments).
    **params
        XML ``$name`` parameters (``spp``, ``res``, ``wall_thickness``, ...).

    Raises
    ------
    SceneError
        Missing/malformed file, Mitsuba load error, NaN/inf vertices, empty scene, no emitter.
    """
    mi_scene, source = load_mitsuba_scene(scene, **params)
    _check_media(mi_scene)
    obj_files = obj_filenames(source) if source.endswith(".xml") else {}
    shapes = []
    used: set[str] = set()
    placed = instance_children(mi_scene, source)
    for index, sh in enumerate(mi_scene.shapes()):
        if is_instance(sh):
            models = _instance_models(sh, index, tessellation, placed[id(sh)])
        else:
            models = [_shape_model(sh, index, tessellation, obj_files.get(sh.id()))]
        for model in models:
            if model is None:
                continue
            sid = model.id
            while sid in used:
                sid = f"{sid}-{index}"
            model.id = sid
            used.add(sid)
            shapes.append(model)
    if not shapes:
        raise SceneError(f"the scene has no shapes: {source}")
    emitters = [_emitter_model(e) for e in mi_scene.emitters() if not _is_area(e)]
    if not any(s.emitting for s in shapes) and not emitters:
        raise SceneError(f"the scene has no emitter (no area, point, spot, directional or "
                         f"projector light, no environment): nothing would be lit: {source}")
    V = np.concatenate([s.V for s in shapes])
    bbox = np.stack([V.min(0), V.max(0)])
    return SceneModel(shapes, emitters, bbox, source, mi_scene)


def _check_media(mi_scene) -> None:
    """Refuse participating media (a shape's interior/exterior medium, a sensor's medium).

    Raises
    ------
    SceneError
        One line naming the medium and where it is: the radiosity moves light between surfaces
        only.
    """
    found = [(sh.interior_medium(), f"inside shape {sh.id()!r}") for sh in mi_scene.shapes()]
    found += [(sh.exterior_medium(), f"outside shape {sh.id()!r}") for sh in mi_scene.shapes()]
    found += [(s.get_medium(), "around the sensor") for s in mi_scene.sensors()]
    found = [(m, where) for m, where in found if m is not None]
    if found:
        m, where = found[0]
        raise SceneError(f"participating media are not supported (surfaces only): "
                         f"{m.class_name()} {where}")


def _is_area(emitter) -> bool:
    return emitter.class_name() == "AreaLight"


def _shape_id(sh, index: int) -> str:
    sid = sh.id()
    # Mitsuba gives id-less shapes an empty id or an internal address-like name
    if not sid or sid.startswith("_unnamed") or "0x" in sid:
        return f"shape-{index}"
    return sid


def _instance_models(inst, index: int, tessellation: int, placed) -> list:
    """The shapes an ``instance`` places, one :class:`ShapeModel` each, in world space, with
    ids ``<instance id>/<shape id>`` (``shape-<k>`` for a shape without an id)."""
    T, children = placed
    prefix = _shape_id(inst, index)
    return [_shape_model(child, index, tessellation, None,
                         (T, inst, f"{prefix}/{_shape_id(child, k)}"))
            for k, child in enumerate(children)]


def _shape_model(sh, index: int, tessellation: int, obj_path: Path | None = None,
                 instance: tuple | None = None) -> ShapeModel | None:
    """One Mitsuba shape as a :class:`ShapeModel`, or None (with a warning) when it has no
    triangles to give (not a mesh, not an analytic shape).  ``instance``: ``(T, instance,
    id)`` for a shapegroup's shape placed by an instance's 4x4 ``T``."""
    kind = sh.class_name()
    sid = _shape_id(sh, index) if instance is None else instance[2]
    if kind in UNSUPPORTED_SHAPES:
        raise SceneError(f"shape {sid!r}: {kind} shapes are not supported (no surface to "
                         f"tessellate); {UNSUPPORTED_SHAPES[kind]}")
    if not can_tessellate(sh):
        warnings.warn(f"shape {sid!r} of type {kind} is not a mesh and cannot be tessellated: "
                      f"it is left out of the radiosity solution", stacklevel=3)
        return None
    V, F, uv = shape_triangles(sh, tessellation, obj_path)
    if instance is not None:
        V, F = transform_triangles(V, F, instance[0])
    F, N, face_area = _checked_faces(sid, V, F)

    bsdf = sh.bsdf()
    check_bsdf(bsdf, sid)
    material, bsdf_name, two_sided = classify_bsdf(bsdf)
    centroid = V[F].mean(1)
    cuv = uv[F].mean(1) if uv is not None else np.zeros((len(F), 2))
    rho, textured = face_reflectance(bsdf, centroid, N, cuv, material)
    Le = np.zeros((len(F), 3))
    if sh.emitter() is not None:
        Le = eval_field(lambda si: sh.emitter().eval(si), centroid, N, cuv)
    proxy = approximations(sid, bsdf, material, two_sided, rho, bool(np.any(Le > 0)))
    normals = shape_vertex_normals(sh, tessellation)
    if instance is not None and normals is not None:  # normals move by the inverse transpose
        normals = normals @ np.linalg.inv(np.asarray(instance[0], np.float64)[:3, :3])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return ShapeModel(sid, kind, V, F, N, face_area, uv, material, bsdf_name, rho, Le,
                      two_sided, textured, sh, None if instance is None else instance[1],
                      vertex_normals=normals, render_bsdf=proxy)


def _checked_faces(sid: str, V: np.ndarray, F: np.ndarray):
    """Check a shape's vertices and drop its zero-area faces: ``F``, unit normals, areas.

    Raises
    ------
    SceneError
        NaN/inf vertices, no triangle, or only zero-area ones.
    """
    if not np.all(np.isfinite(V)):
        bad = int((~np.isfinite(V)).any(1).sum())
        raise SceneError(f"shape {sid!r} has {bad} vertices with NaN or infinite coordinates")
    if len(F) == 0:
        raise SceneError(f"shape {sid!r} has no triangles")
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    norm = np.linalg.norm(cross, axis=1)
    extent = max(float(np.ptp(V, axis=0).max()), 1e-30)
    ok = norm > 1e-12 * extent * extent
    if not ok.all():
        # stacklevel: this, _shape_model, load_scene, load_scene's caller
        warnings.warn(f"shape {sid!r}: dropped {int((~ok).sum())} zero-area faces", stacklevel=4)
        F, cross, norm = F[ok], cross[ok], norm[ok]
        if len(F) == 0:
            raise SceneError(f"shape {sid!r} has only zero-area faces")
    return F, cross / norm[:, None], 0.5 * norm


def _emitter_model(e) -> EmitterModel:
    """A non-area Mitsuba emitter as an :class:`EmitterModel` (its traversed parameters)."""
    import mitsuba as mi

    params, digests = {}, {}
    for key, value in mi.traverse(e).items():
        if key == "sampling_weight":
            continue
        if hasattr(value, "matrix") and hasattr(value, "inverse_transpose"):  # a transform
            # (Dr.Jit points/vectors have a .matrix attribute too); 4x4 (to_world) or 3x3 (a
            # texture's to_uv), vectorised ones shaped (n, n, 1)
            M = np.array(value.matrix, dtype=np.float64)
            n = int(round(np.sqrt(M.size)))
            params[key] = M.reshape(n, n)
            continue
        try:
            a = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            continue
        if a.size > MAX_PARAM_VALUES:
            digests[key] = {"shape": list(a.shape), "sha256": hashlib.sha256(
                np.ascontiguousarray(np.round(a, 9))).hexdigest()}
        else:
            params[key] = a.ravel()
    flags = e.flags()
    F = mi.EmitterFlags
    delta = mi.has_flag(flags, F.DeltaPosition) or mi.has_flag(flags, F.DeltaDirection)
    return EmitterModel(e.class_name(), params, digests, bool(delta),
                        bool(mi.has_flag(flags, F.Infinite)))
