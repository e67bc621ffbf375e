"""Mitsuba shapes -> world-space triangles: meshes as loaded, analytic shapes tessellated.

* Meshes keep Mitsuba's vertices and triangles, except the polygons of an OBJ file: Mitsuba
  splits them into fans, which are wrong for non-convex polygons; those are re-triangulated by
  the seed's algorithm (:func:`retriangulate_fans`, :mod:`.polygon`).
* Analytic shapes (``sphere``, ``disk``, ``cylinder``) are tessellated in their object space
  (:func:`tessellate`) and moved by their ``to_world``.
* ``flip_normals`` and mirroring transforms reverse the winding, so that the face normal
  ``(v1 - v0) x (v2 - v0)`` is always the shape's front side.
* An ``instance`` of a ``shapegroup`` becomes its group's shapes moved by the instance's
  ``to_world`` (:func:`instance_children`, :func:`transform_triangles`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import SceneError

ANALYTIC_SHAPES = ("Sphere", "Disk", "Cylinder")
DEFAULT_TESSELLATION = 3  # icosphere subdivisions; disks/cylinders get 16 * 2**t segments


def can_tessellate(sh) -> bool:
    """Whether a Mitsuba shape becomes triangles here (a mesh or an analytic shape)."""
    return bool(sh.is_mesh()) or sh.class_name() in ANALYTIC_SHAPES


def shape_triangles(sh, tessellation: int = DEFAULT_TESSELLATION, obj_path: Path | None = None):
    """World-space triangles of a Mitsuba mesh or analytic shape (see :func:`can_tessellate`).

    Parameters
    ----------
    sh : mitsuba.Shape
    tessellation : int
        Resolution of analytic shapes, see :func:`tessellate`.
    obj_path : Path, optional
        The OBJ file the mesh was loaded from (its polygons are re-triangulated).

    Returns
    -------
    V : (n, 3) float64, F : (m, 3) int64 (front side by the winding), uv : (n, 2) float64 or None
    """
    import mitsuba as mi

    if sh.is_mesh():
        V = np.array(sh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        F = np.array(sh.faces_buffer(), dtype=np.int64).reshape(-1, 3)
        if obj_path is not None:
            F = retriangulate_fans(V, F, obj_path)
        uv = (np.array(sh.vertex_texcoords_buffer(), dtype=np.float64).reshape(-1, 2)
              if sh.has_vertex_texcoords() else None)
        if sh.has_flipped_normals():  # Mitsuba's flip_normals: the front side is the other one
            F = F[:, ::-1].copy()
        return V, F, uv
    T = np.array(mi.traverse(sh)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
    V, F, uv = tessellate(sh.class_name(), tessellation)
    V = V @ T[:3, :3].T + T[:3, 3]
    # a mirroring to_world reverses the winding; flip_normals makes the inside the front
    if (np.linalg.det(T[:3, :3]) < 0) != bool(sh.has_flipped_normals()):
        F = F[:, ::-1].copy()
    return V, F, uv


def shape_vertex_normals(sh, tessellation: int = DEFAULT_TESSELLATION):
    """Unit vertex normals of a shape, on its front side, (n, 3) float64 (the vertices of
    :func:`shape_triangles`), or None for a mesh without vertex normals.

    Meshes: Mitsuba's (world-space) vertex normals, negated by ``flip_normals`` (as Mitsuba
    does at a hit).  Analytic shapes: their exact normals at the tessellation's vertices (the
    sphere and cylinder are smooth), moved by the inverse transpose of ``to_world``.
    """
    import mitsuba as mi

    flip = -1.0 if sh.has_flipped_normals() else 1.0
    if sh.is_mesh():
        if not sh.has_vertex_normals():
            return None
        return flip * np.array(sh.vertex_normals_buffer(), dtype=np.float64).reshape(-1, 3)
    V, _, _ = tessellate(sh.class_name(), tessellation)
    n = {"Sphere": V, "Cylinder": V * [1, 1, 0], "Disk": np.tile([0.0, 0, 1], (len(V), 1))}[
        sh.class_name()]
    T = np.array(mi.traverse(sh)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
    n = n @ np.linalg.inv(T[:3, :3])  # rows: (M^-T n)^T
    return flip * n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


# --------------------------------------------------------------------------------------------
# OBJ polygons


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
        return _seam_vertices(V, F, uv, pole=np.abs(V[:, 2]) > 1 - 1e-12)
    seg = 16 * 2 ** level
    phi = np.linspace(0, 2 * np.pi, seg + 1)  # the seam's column twice: u = 0 and u = 1
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros(seg + 1)], axis=1)
    i = np.arange(seg)
    if kind == "Disk":
        # Mitsuba's disk: uv = (r, phi / 2 pi); one centre vertex per triangle, at its mid phi
        V = np.vstack([np.zeros((seg, 3)), ring])
        F = np.stack([i, seg + i, seg + i + 1], axis=1)
        uv = np.concatenate([np.stack([np.zeros(seg), (i + 0.5) / seg], 1),
                             np.stack([np.ones(seg + 1), phi / (2 * np.pi)], 1)])
        return V, F.astype(np.int64), uv
    if kind == "Cylinder":
        # Mitsuba's cylinder: uv = (phi / 2 pi, z)
        n = seg + 1
        V = np.vstack([ring, ring + [0, 0, 1]])
        F = np.concatenate([np.stack([i, i + 1, n + i + 1], 1), np.stack([i, n + i + 1, n + i], 1)])
        uv = np.stack([np.r_[phi, phi] / (2 * np.pi), np.r_[np.zeros(n), np.ones(n)]], 1)
        return V, F.astype(np.int64), uv
    raise SceneError(f"cannot tessellate shape type {kind!r}; allowed: {ANALYTIC_SHAPES}")


def _seam_vertices(V, F, uv, pole):
    """Duplicate vertices so that no triangle's ``u`` wraps around (Mitsuba's ``u = phi / 2 pi``).

    A triangle across the seam (``u`` spanning more than 1/2) gets copies of its small-``u``
    corners at ``u + 1``; a pole corner (``u`` undefined) gets a copy at the mean ``u`` of the
    triangle's other corners.  Positions are unchanged (the copies coincide).
    """
    Vs, UVs = [V], [uv]
    F = F.copy()
    nv = len(V)
    U = uv[F, 0]
    Up = np.where(pole[F], np.nan, U)
    wrap = (np.nanmax(Up, 1) - np.nanmin(Up, 1)) > 0.5
    for t, k in zip(*np.nonzero(wrap[:, None] & (Up < 0.5)), strict=True):
        Vs.append(V[F[t, k]][None])
        UVs.append([[uv[F[t, k], 0] + 1.0, uv[F[t, k], 1]]])
        F[t, k] = nv
        nv += 1
    U = np.concatenate(UVs)[F, 0]
    for t, k in zip(*np.nonzero(pole[np.minimum(F, len(V) - 1)] & (F < len(V))), strict=True):
        others = [U[t, j] for j in range(3) if j != k]
        Vs.append(V[F[t, k]][None])
        UVs.append([[float(np.mean(others)), uv[F[t, k], 1]]])
        F[t, k] = nv
        nv += 1
    return np.vstack(Vs), F, np.vstack([np.asarray(x, np.float64) for x in UVs])


# --------------------------------------------------------------------------------------------
# shapegroups and instances


def _children(obj) -> list:
    """The Mitsuba objects that ``obj`` traverses (a scene's shapegroups, a group's shapes)."""
    import mitsuba as mi

    class Children(mi.TraversalCallback):
        def __init__(self):
            mi.TraversalCallback.__init__(self)
            self.objects = []

        def put(self, name, value, flags, cpptype=None):
            if isinstance(value, mi.Object):
                self.objects.append(value)

    cb = Children()
    obj.traverse(cb)
    return cb.objects


def is_instance(sh) -> bool:
    """Whether a Mitsuba shape is an ``instance`` of a ``shapegroup``."""
    return sh.class_name() == "Instance"


def _xml_instance_groups(xml_path: str | None) -> dict[str, str]:
    """``{instance id: shapegroup id}`` of an XML scene's ``instance`` shapes."""
    import xml.etree.ElementTree as ET

    if not xml_path or not str(xml_path).endswith(".xml"):
        return {}
    try:
        root = ET.parse(xml_path).getroot()
    except (ET.ParseError, OSError):
        return {}
    out = {}
    for shape in root.iter("shape"):
        ref = shape.find("ref")
        if shape.get("type") == "instance" and shape.get("id") and ref is not None:
            out[shape.get("id")] = ref.get("id")
    return out


def instance_children(mi_scene, source: str | None = None) -> dict[int, tuple]:
    """The shapes each instance of ``mi_scene`` places, and where.

    Mitsuba keeps the link from an instance to its shapegroup only in the instance's
    description (``str(inst)``: ``shapegroup = ShapeGroup[ name = "grp"``); when that fails the
    XML ``source`` says it, and a scene with one shapegroup needs neither.

    Returns
    -------
    dict ``{id(instance): (T (4, 4) float64, [child shapes])}``

    Raises
    ------
    SceneError
        An instance whose shapegroup cannot be found.
    """
    import re

    import mitsuba as mi

    groups = {g.id(): g for g in _children(mi_scene) if g.class_name() == "ShapeGroupPlugin"}
    from_xml = _xml_instance_groups(source)
    out = {}
    for sh in mi_scene.shapes():
        if not is_instance(sh):
            continue
        m = re.search(r'shapegroup = ShapeGroup\[\s*name = "([^"]*)"', str(sh))
        gid = m.group(1) if m and m.group(1) in groups else from_xml.get(sh.id())
        if gid not in groups and len(groups) == 1:
            gid = next(iter(groups))
        if gid not in groups:
            raise SceneError(f"instance {sh.id()!r}: its shapegroup was not found "
                             f"(shapegroups: {sorted(groups)})")
        T = np.array(mi.traverse(sh)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
        out[id(sh)] = (T, [c for c in _children(groups[gid]) if isinstance(c, mi.Shape)])
    return out


def transform_triangles(V: np.ndarray, F: np.ndarray, T: np.ndarray):
    """Triangles ``(V, F)`` moved by the 4x4 ``T``; a mirroring ``T`` (det < 0) reverses the
    winding, so that the front side stays the front side."""
    V = V @ T[:3, :3].T + T[:3, 3]
    if np.linalg.det(T[:3, :3]) < 0:
        F = F[:, ::-1].copy()
    return V, F
