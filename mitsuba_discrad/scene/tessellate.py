"""Mitsuba shapes -> world-space triangles: meshes as loaded, analytic shapes tessellated.

* Meshes keep Mitsuba's vertices and triangles, except the polygons of an OBJ file: Mitsuba
  splits them into fans, which are wrong for non-convex polygons; those are re-triangulated by
  the seed's algorithm (:func:`retriangulate_fans`, :mod:`.polygon`).
* Analytic shapes (``sphere``, ``disk``, ``cylinder``) are tessellated in their object space
  (:func:`tessellate`) and moved by their ``to_world``.
* ``flip_normals`` and mirroring transforms reverse the winding, so that the face normal
  ``(v1 - v0) x (v2 - v0)`` is always the shape's front side.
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
