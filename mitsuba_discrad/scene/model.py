"""Mitsuba scene -> :class:`SceneModel`: plain world-space arrays, one entry per Mitsuba shape.

Everything downstream (voxelisation, solver, transfer) reads only this model.  Radiometric
quantities are *radiance*: ``Le`` is the emitted radiance of the shape's front side (what
Mitsuba's ``area`` emitter returns), ``rho`` the diffuse reflectance (albedo), so that the solver
solves ``L = Le + rho * (1/pi) * integral L_in cos(theta) d omega``.

Material classes (from the BSDF's lobe flags, so wrappers such as ``twosided`` are seen through):

====================  =============================================================
``diffuse``           only a diffuse reflection lobe
``plastic``           diffuse base + smooth (delta) specular coat
``delta``             only delta lobes (conductor, dielectric, thindielectric)
``glossy``            any glossy lobe (rough* plugins)
``none``              no lobe at all (``null``: invisible to light)
``other``             anything else
====================  =============================================================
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

#: Bundled scenes, by name (``cornell-box`` -> ``scenes/cornell-box.xml``).
SCENES_PACKAGE = "mitsuba_discrad.scenes"
ANALYTIC_SHAPES = ("Sphere", "Disk", "Cylinder")
DEFAULT_TESSELLATION = 3  # icosphere subdivisions; disks/cylinders get 16 * 2**t segments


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
        Material class, see the module docstring.
    bsdf : str
        Mitsuba BSDF class name (``SmoothDiffuse``, ``TwoSidedBRDF``, ...).
    rho : (m, 3) float64
        Diffuse reflectance evaluated at each face's centroid (per-element values come from
        :func:`eval_reflectance`).
    Le : (m, 3) float64
        Emitted radiance of each face's front side (zero when the shape emits nothing).
    two_sided : bool
        Whether the BSDF reflects on the back side too.
    textured : bool
        Whether the reflectance varies over the surface (then evaluate per element).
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
    _mi_shape: object = field(default=None, repr=False, compare=False)

    @property
    def area(self) -> float:
        return float(self.face_area.sum())

    @property
    def emitting(self) -> bool:
        return bool(np.any(self.Le > 0))

    def mean_rho(self) -> np.ndarray:
        """Area-weighted mean reflectance, (3,) float."""
        return (self.rho * self.face_area[:, None]).sum(0) / max(self.area, 1e-300)

    def mean_Le(self) -> np.ndarray:
        """Area-weighted mean emitted radiance, (3,) float."""
        return (self.Le * self.face_area[:, None]).sum(0) / max(self.area, 1e-300)


@dataclass
class EmitterModel:
    """A non-area emitter (point, spot, constant environment, ...)."""

    type: str  # Mitsuba class name: PointLight, SpotLight, ConstantBackgroundEmitter, ...
    params: dict  # plain values: position, intensity, radiance, to_world, cutoff_angle, ...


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
        return h.hexdigest()

    def summary(self) -> dict:
        """The ``scene-info --json`` object."""
        emitters = [{"type": "area", "shape": s.id, "radiance": s.mean_Le().tolist()}
                    for s in self.shapes if s.emitting]
        emitters += [{"type": e.type, **{k: np.asarray(v).tolist() for k, v in e.params.items()}}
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
    obj_files = obj_filenames(source) if source.endswith(".xml") else {}
    shapes = []
    used: set[str] = set()
    for index, sh in enumerate(mi_scene.shapes()):
        model = _shape_model(sh, index, tessellation, obj_files.get(sh.id()))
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
        raise SceneError(f"the scene has no emitter (no area light, point/spot light or "
                         f"environment): nothing would be lit: {source}")
    V = np.concatenate([s.V for s in shapes])
    bbox = np.stack([V.min(0), V.max(0)])
    return SceneModel(shapes, emitters, bbox, source, mi_scene)


def _is_area(emitter) -> bool:
    return emitter.class_name() == "AreaLight"


def _shape_id(sh, index: int) -> str:
    sid = sh.id()
    # Mitsuba gives id-less shapes an empty id or an internal address-like name
    if not sid or sid.startswith("_unnamed") or "0x" in sid:
        return f"shape-{index}"
    return sid


def obj_filenames(xml_path: str) -> dict[str, Path]:
    """``{shape id: OBJ file}`` of the ``obj`` shapes of an XML scene (for polygon faces)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(xml_path).getroot()
    except (ET.ParseError, OSError):
        return {}
    out = {}
    base = Path(xml_path).parent
    for shape in root.iter("shape"):
        if shape.get("type") != "obj" or not shape.get("id"):
            continue
        for child in shape.findall("string"):
            value = child.get("value", "")
            if child.get("name") == "filename" and "$" not in value:
                out[shape.get("id")] = base / value
    return out


def retriangulate_fans(V: np.ndarray, F: np.ndarray, obj_path: Path) -> np.ndarray:
    """Replace Mitsuba's fan triangulation of an OBJ's polygons by the seed's (non-convex safe).

    Mitsuba's OBJ loader splits a polygon ``(v0 .. vn-1)`` into the fan ``(v0, vi, vi+1)``, the
    triangles of one polygon being consecutive; the polygon's loop is recovered from them (in the
    loaded, world-space vertices) and, when it is not convex (where a fan is wrong),
    triangulated by :func:`.polygon.triangulate_polygon`; convex polygons keep Mitsuba's fan, so
    that the model's triangles are the scene's.
    Returns ``F`` unchanged when the file has no polygon or does not match the mesh.
    """
    from .polygon import read_obj_polygons, triangulate_polygon

    try:
        _, faces = read_obj_polygons(obj_path)
    except (OSError, ValueError):
        return F
    counts = np.array([len(f) for f in faces])
    if len(counts) == 0 or counts.max() <= 3 or int((counts - 2).sum()) != len(F):
        return F
    out = []
    t = kept_fans = 0
    for c in counts:
        fan = F[t:t + c - 2]
        t += c - 2
        if c == 3:
            out.append(fan)
            continue
        loop = np.concatenate([fan[0], fan[1:, 2]])
        if _convex(V[loop]):
            out.append(fan)  # a fan is right for a convex polygon: keep Mitsuba's triangles
            continue
        try:
            out.append(loop[triangulate_polygon(V[loop])])
        except ValueError:
            # not a simple planar polygon: keep the fan (right for a slightly warped convex
            # quad such as the Cornell box's red wall; worth a warning beyond that)
            kept_fans += c > 4
            out.append(fan)
    if kept_fans:
        warnings.warn(f"{obj_path}: {kept_fans} polygon(s) are not planar simple polygons; "
                      f"kept Mitsuba's fan triangulation for them", stacklevel=3)
    return np.concatenate(out).astype(np.int64)


def _convex(P: np.ndarray) -> bool:
    """Whether a (roughly planar) polygon (n, 3) turns the same way at every vertex."""
    normal = np.cross(P, np.roll(P, -1, axis=0)).sum(0)  # Newell's normal
    turn = np.cross(np.roll(P, -1, axis=0) - P, np.roll(P, -2, axis=0) - np.roll(P, -1, axis=0))
    return bool(np.all(turn @ normal > 0))


def _shape_model(sh, index: int, tessellation: int, obj_path: Path | None = None
                 ) -> ShapeModel | None:
    import mitsuba as mi

    kind = sh.class_name()
    sid = _shape_id(sh, index)
    if sh.is_mesh():
        V = np.array(sh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        F = np.array(sh.faces_buffer(), dtype=np.int64).reshape(-1, 3)
        if obj_path is not None:
            F = retriangulate_fans(V, F, obj_path)
        uv = (np.array(sh.vertex_texcoords_buffer(), dtype=np.float64).reshape(-1, 2)
              if sh.has_vertex_texcoords() else None)
        if sh.has_flipped_normals():  # Mitsuba's flip_normals: the front side is the other one
            F = F[:, ::-1].copy()
    elif kind in ANALYTIC_SHAPES:
        T = np.array(mi.traverse(sh)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
        V, F, uv = tessellate(kind, tessellation)
        V = V @ T[:3, :3].T + T[:3, 3]
        # a mirroring to_world reverses the winding; flip_normals makes the inside the front
        if (np.linalg.det(T[:3, :3]) < 0) != bool(sh.has_flipped_normals()):
            F = F[:, ::-1].copy()
    else:
        warnings.warn(f"shape {sid!r} of type {kind} is not a mesh and cannot be tessellated: "
                      f"it is left out of the radiosity solution", stacklevel=3)
        return None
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
        warnings.warn(f"shape {sid!r}: dropped {int((~ok).sum())} zero-area faces", stacklevel=3)
        F, cross, norm = F[ok], cross[ok], norm[ok]
        if len(F) == 0:
            raise SceneError(f"shape {sid!r} has only zero-area faces")
    N = cross / norm[:, None]
    face_area = 0.5 * norm

    bsdf = sh.bsdf()
    material, bsdf_name, two_sided = classify_bsdf(bsdf)
    centroid = V[F].mean(1)
    cuv = uv[F].mean(1) if uv is not None else np.zeros((len(F), 2))
    rho, textured = _eval_reflectance(bsdf, centroid, N, cuv, material)
    Le = np.zeros((len(F), 3))
    if sh.emitter() is not None:
        Le = _eval_field(lambda si: sh.emitter().eval(si), centroid, N, cuv)
    return ShapeModel(sid, kind, V, F, N, face_area, uv, material, bsdf_name, rho, Le,
                      two_sided, textured, sh)


def classify_bsdf(bsdf) -> tuple[str, str, bool]:
    """Material class, BSDF class name and two-sidedness of a Mitsuba BSDF (or None)."""
    import mitsuba as mi

    if bsdf is None:
        return "none", "None", False
    flags = bsdf.flags()
    F = mi.BSDFFlags

    def has(f):
        return mi.has_flag(flags, f)

    two_sided = has(F.BackSide)
    diffuse = has(F.DiffuseReflection)
    delta = has(F.DeltaReflection) or has(F.DeltaTransmission)
    glossy = has(F.GlossyReflection) or has(F.GlossyTransmission)
    if glossy:
        material = "glossy"
    elif diffuse and delta:
        material = "plastic"
    elif diffuse and not has(F.DiffuseTransmission):
        material = "diffuse"
    elif delta and not diffuse:
        material = "delta" if not (has(F.Null) and not has(F.DeltaReflection)) else "none"
    elif has(F.Null) or int(flags) == 0:
        material = "none"
    else:
        material = "other"
    return material, bsdf.class_name(), two_sided


def _make_si(points, normals, uv):
    import drjit as dr
    import mitsuba as mi

    n = len(points)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.p = mi.Point3f(*[points[:, k].astype(np.float32) for k in range(3)])
    si.n = mi.Normal3f(*[normals[:, k].astype(np.float32) for k in range(3)])
    si.sh_frame = mi.Frame3f(si.n)
    si.uv = mi.Point2f(uv[:, 0].astype(np.float32), uv[:, 1].astype(np.float32))
    si.wi = mi.Vector3f(0, 0, 1)
    si.time = 0
    return si


def _eval_field(fn, points, normals, uv) -> np.ndarray:
    """Evaluate a Mitsuba spectrum-valued function of a SurfaceInteraction at points, (k, 3)."""
    if len(points) == 0:
        return np.zeros((0, 3))
    si = _make_si(points, normals, uv)
    value = np.array(fn(si), dtype=np.float64)
    value = value.reshape(3, -1).T if value.shape[0] == 3 and value.ndim == 2 else value
    return np.broadcast_to(value.reshape(-1, 3) if value.size != 3 else value.reshape(1, 3),
                           (len(points), 3)).copy()


def _eval_reflectance(bsdf, points, normals, uv, material) -> tuple[np.ndarray, bool]:
    if bsdf is None or material in ("none", "delta"):
        return np.zeros((len(points), 3)), False
    rho = _eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), points, normals, uv)
    textured = bool(np.ptp(rho, axis=0).max() > 0) if len(rho) else False
    if material in ("plastic", "glossy") and len(rho):
        # the base's reflectance is not what a coated surface reflects (Fresnel in and out,
        # internal reflections, the coat itself): the radiosity, which can only move light
        # diffusely, takes the BSDF's whole albedo, so that no energy is lost or created
        a = albedo(bsdf)
        base = _eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), points[:1],
                           normals[:1], uv[:1])[0]
        rho = rho * np.where(base > 0, a / np.maximum(base, 1e-12), 0.0)
    return rho, textured


def albedo(bsdf, lobes: str = "all", samples: int = 1 << 16, seed: int = 0) -> np.ndarray:
    """Hemispherical albedo of a BSDF (``lobes="all"``) or of its diffuse lobe (``"diffuse"``),
    cosine-weighted over viewing directions, by Monte Carlo with Mitsuba's own sampling,
    (3,) float.  For a Lambertian BSDF both are rho.
    """
    import drjit as dr
    import mitsuba as mi

    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, samples)
    si = dr.zeros(mi.SurfaceInteraction3f, samples)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = mi.warp.square_to_cosine_hemisphere(sampler.next_2d())
    ctx = mi.BSDFContext()
    if lobes == "diffuse":
        ctx.type_mask = int(mi.BSDFFlags.DiffuseReflection)
    elif lobes != "all":
        raise ValueError(f"lobes must be 'all' or 'diffuse', got {lobes!r}")
    _, w = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    return np.array([float(np.mean(np.array(w[c]))) for c in range(3)])


def eval_reflectance(shape: ShapeModel, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Diffuse reflectance at points given by face index and barycentric coordinates.

    Parameters
    ----------
    face : (k,) int
    bary : (k, 3) float
        Barycentric weights of the three corners of ``F[face]``.

    Returns
    -------
    (k, 3) float64
    """
    if not shape.textured or shape._mi_shape is None:
        return shape.rho[face]
    tri = shape.F[face]
    p = np.einsum("kj,kjd->kd", bary, shape.V[tri])
    uv = np.einsum("kj,kjd->kd", bary, shape.uv[tri]) if shape.uv is not None else \
        np.zeros((len(face), 2))
    bsdf = shape._mi_shape.bsdf()
    return _eval_field(lambda si: bsdf.eval_diffuse_reflectance(si), p, shape.N[face], uv)


def _emitter_model(e) -> EmitterModel:
    import mitsuba as mi

    params = {}
    for key, value in mi.traverse(e).items():
        if key == "sampling_weight":
            continue
        if hasattr(value, "matrix") and hasattr(value, "inverse_transpose"):  # a transform
            # (Dr.Jit points/vectors have a .matrix attribute too)
            params[key] = np.array(value.matrix, dtype=np.float64).reshape(4, 4)
        else:
            try:
                params[key] = np.array(value, dtype=np.float64).ravel()
            except (TypeError, ValueError):
                continue
    return EmitterModel(e.class_name(), params)


# --------------------------------------------------------------------------------------------
# tessellation of analytic shapes (in their object space)


def tessellate(kind: str, level: int = DEFAULT_TESSELLATION):
    """Triangles of Mitsuba's canonical ``sphere``, ``disk`` or ``cylinder`` (object space).

    Returns
    -------
    V : (n, 3) float64, F : (m, 3) int64, uv : (n, 2) float64
    """
    import trimesh

    level = int(level)
    if level < 0:
        raise SceneError(f"tessellation must be >= 0, got {level}")
    if kind == "Sphere":
        mesh = trimesh.creation.icosphere(subdivisions=level, radius=1.0)
        V = np.asarray(mesh.vertices, dtype=np.float64)
        F = np.asarray(mesh.faces, dtype=np.int64)
        uv = np.stack([np.arctan2(V[:, 1], V[:, 0]) / (2 * np.pi) % 1.0,
                       np.arccos(np.clip(V[:, 2], -1, 1)) / np.pi], axis=1)
        return V, F, uv
    seg = 16 * 2 ** level
    phi = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros(seg)], axis=1)
    if kind == "Disk":
        V = np.vstack([[0.0, 0.0, 0.0], ring])
        i = np.arange(seg)
        F = np.stack([np.zeros(seg, np.int64), 1 + i, 1 + (i + 1) % seg], axis=1)
        return V, F, 0.5 * (V[:, :2] + 1)
    if kind == "Cylinder":
        V = np.vstack([ring, ring + [0, 0, 1]])
        i = np.arange(seg)
        j = (i + 1) % seg
        F = np.concatenate([np.stack([i, j, seg + j], 1), np.stack([i, seg + j, seg + i], 1)])
        uv = np.stack([np.r_[phi, phi] / (2 * np.pi), np.r_[np.zeros(seg), np.ones(seg)]], 1)
        return V, F.astype(np.int64), uv
    raise SceneError(f"cannot tessellate shape type {kind!r}; allowed: {ANALYTIC_SHAPES}")
