"""Element radiance -> radiance at surface points and at facet vertices (the display's transfer).

The seed's display rule (method section 6): "a facet vertex takes the average of the voxels around
it", then Gouraud interpolation across the facet.  That average at arbitrary surface points (the
kernel, its radius, the element selection ``mode``, the fallbacks and the element index) is
:mod:`.point_radiance`; this module evaluates it at the vertices and corners of facet meshes.

Facet vertices (:func:`vertex_radiance`, :func:`corner_radiance`): a vertex normal is the
area-weighted mean of the incident face normals.  A vertex shared by faces of very different
orientation (a cube corner in one mesh) must not average across the edge, so restricted values are
computed per *face corner*: the corner of face ``f`` at vertex ``v`` is evaluated at ``v`` with the
smoothed normal of the faces incident to ``v`` whose normal is within ``crease_angle`` (30 degrees)
of ``f``'s normal.  :func:`corner_radiance` returns those per-corner values (what a Gouraud renderer
of a creased mesh should use); :func:`vertex_radiance` returns one value per vertex: on a smooth
vertex this is the same value, on a crease vertex it is the value of the incident crease class with
the largest total corner angle (one surface's value, never a blend of the surfaces meeting there).
"""

from __future__ import annotations

import numpy as np

from .mesh_kernels import corner_normals
from .point_radiance import DEFAULT_MIN_COS, DEFAULT_RADIUS, ElementIndex, element_index

DEFAULT_CREASE_ANGLE = 30.0


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-300)


def _as_index(index) -> ElementIndex:
    if isinstance(index, ElementIndex):
        return index
    if hasattr(index, "grid") and hasattr(index, "p"):  # an Elements set
        return element_index(index.p, index.n, index.area, index.shape, index.side, index.grid.h)
    raise TypeError("index must be an ElementIndex or an Elements set")


def face_geometry(V, F):
    """Unit normals (m, 3), areas (m,) and corner angles (m, 3) of triangles ``V[F]``."""
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    T = V[F]
    c = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    a2 = np.linalg.norm(c, axis=1)
    N = c / np.maximum(a2, 1e-300)[:, None]
    ang = np.empty((len(F), 3))
    for j in range(3):
        u = _unit(T[:, (j + 1) % 3] - T[:, j])
        v = _unit(T[:, (j + 2) % 3] - T[:, j])
        ang[:, j] = np.arccos(np.clip(np.einsum("ij,ij->i", u, v), -1.0, 1.0))
    return N, 0.5 * a2, ang


def vertex_normals(V, F, N=None, face_area=None) -> np.ndarray:
    """Per-vertex normals: area-weighted mean of the incident face normals, (n, 3) unit.

    Vertices with no incident face (or whose incident normals cancel) get a zero vector.
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    if N is None or face_area is None:
        N0, A0, _ = face_geometry(V, F)
        N = N0 if N is None else N
        face_area = A0 if face_area is None else face_area
    wN = np.asarray(N, np.float64) * np.asarray(face_area, np.float64)[:, None]
    v = F.ravel()
    wc = np.repeat(wN, 3, axis=0)
    acc = np.column_stack([np.bincount(v, wc[:, c], minlength=len(V)) for c in range(3)])
    nrm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.where(nrm > 1e-300, acc / np.maximum(nrm, 1e-300), 0.0)


def _corner_normals(V, F, N, A, crease_angle):
    """Per face corner, the smoothed normal of the incident faces within ``crease_angle``.

    Returns ``CN`` (3 m, 3) unit normals (corner ``3 f + j``) and ``smooth`` (3 m,) bool: every
    face incident to the corner's vertex is within the angle (then ``CN`` is the vertex normal).
    One compiled loop over corners (:func:`.mesh_kernels.corner_normals`), O(sum of corner
    valences).  A mesh whose normals all lie within ``crease_angle / 2`` of their mean (a
    planar wall) is smooth everywhere and skips the loop.
    """
    m = len(F)
    v = F.ravel()  # corner c = 3 f + j
    cos_max = np.cos(np.radians(crease_angle))
    vn = vertex_normals(V, F, N, A)
    nbar = _unit((N * A[:, None]).sum(0))
    if m == 0 or (N @ nbar >= np.cos(np.radians(crease_angle) / 2)).all():
        return vn[v], np.ones(3 * m, bool)
    N = np.ascontiguousarray(N, np.float64)
    CN, smooth = corner_normals(np.ascontiguousarray(v, np.int64), N, N * A[:, None], vn,
                                cos_max - 1e-12)
    return CN, smooth


def corner_radiance(V, F, shape_index, index, L, side: int = 0, mode: str = "restricted",
                    radius: float = DEFAULT_RADIUS, crease_angle: float = DEFAULT_CREASE_ANGLE,
                    N=None, min_cos: float = DEFAULT_MIN_COS) -> np.ndarray:
    """Radiance at every face corner of a triangle mesh (for Gouraud shading of creased meshes).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int
    shape_index : int
        Index of the mesh's shape (into the elements' ``shape_ids``).
    index : ElementIndex or Elements
    L : (n_el, c) float64
        Per-element outgoing radiance.
    side : int
        0 front (normals as wound), 1 back (normals flipped).
    mode : {"restricted", "plain"}
    radius : float
        Ball radius in voxel sizes.
    crease_angle : float
        Degrees; faces at a vertex whose normals differ by more are not smoothed together.
    N : (m, 3) float64, optional
        Front face normals (computed from the winding when omitted).

    Returns
    -------
    (m, 3, c) float64: value of corner ``j`` of face ``f`` at ``C[f, j]``.
    """
    index = _as_index(index)
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    N0, A, _ = face_geometry(V, F)
    N = N0 if N is None else np.asarray(N, np.float64)
    _, _, vals, inv = corner_classes(index, V, F, N, A, shape_index, L, side, mode, radius,
                                     crease_angle, min_cos)
    return vals[inv].reshape(len(F), 3, -1)


def crease_classes(V, F, N=None, A=None, crease_angle: float = DEFAULT_CREASE_ANGLE):
    """Split a mesh's vertices at its creases: one class per (vertex, smoothed corner normal).

    The corner of face ``f`` at vertex ``v`` takes the smoothed normal of the faces incident to
    ``v`` within ``crease_angle`` of ``f``'s normal (the vertex normal when every incident face
    is); corners of a vertex with the same smoothed normal share a class, i.e. one copy of the
    vertex.  Smooth vertices come first (one class each, by vertex), then the crease classes
    (by vertex and normal).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int
    N, A : (m, 3) unit normals and (m,) areas of the faces, optional
        Computed from the winding when omitted (back sides: pass ``-N``).
    crease_angle : float
        Degrees.

    Returns
    -------
    vertex (u,) int, normal (u, 3) float64 of each class, and ``inv`` (3 m,): the class of each
    corner (corner ``3 f + j``).
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    if N is None or A is None:
        N0, A0, _ = face_geometry(V, F)
        N = N0 if N is None else np.asarray(N, np.float64)
        A = A0 if A is None else A
    CN, smooth = _corner_normals(V, F, N, A, crease_angle)
    v = F.ravel()
    inv = np.empty(len(v), np.int64)
    # smooth corners: one class per vertex (normal = vertex normal)
    sv, sinv = np.unique(v[smooth], return_inverse=True)
    inv[smooth] = sinv
    rep = np.zeros(len(sv), np.int64)
    rep[sinv] = np.flatnonzero(smooth)
    cls_v, cls_n = [sv], [CN[rep]]
    # crease corners: one class per (vertex, smoothed normal)
    cr = np.flatnonzero(~smooth)
    if len(cr):
        key = np.column_stack([v[cr], np.round(CN[cr] * 1e6).astype(np.int64)])
        _, cfirst, cinv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inv[cr] = len(sv) + cinv.ravel()
        cls_v.append(v[cr[cfirst]])
        cls_n.append(CN[cr[cfirst]])
    return np.concatenate(cls_v), np.concatenate(cls_n), inv


def corner_classes(index, V, F, N, A, shape_index, L, side, mode, radius, crease_angle,
                   min_cos):
    """The crease classes of a mesh's corners (:func:`crease_classes`, on ``side``) and the
    radiance of each.

    Returns ``vertex`` (u,), ``normal`` (u, 3), ``value`` (u, c) of each class and ``inv`` (3 m,)
    the class of each corner (corner ``3 f + j``).
    """
    cls_v, cls_n, inv = crease_classes(V, F, -N if side else N, A, crease_angle)
    vals = index.radiance_at(V[cls_v], cls_n, shape_index, side, L, mode, radius, min_cos)
    vals = np.asarray(vals).reshape(len(cls_v), -1)
    return cls_v, cls_n, vals, inv


def vertex_radiance(shape, shape_index: int, index, L, side: int = 0, mode: str = "restricted",
                    radius: float = DEFAULT_RADIUS, crease_angle: float = DEFAULT_CREASE_ANGLE,
                    min_cos: float = DEFAULT_MIN_COS, V=None, F=None) -> np.ndarray:
    """Radiance at the vertices of a shape's mesh (the seed's vertex colour, for Gouraud shading).

    Parameters
    ----------
    shape : ShapeModel
        Its ``V``, ``F`` and ``N`` are used (unless ``V``/``F`` are given, e.g. a subdivided copy
        of the shape's mesh; normals are then taken from the winding).
    shape_index : int
        Index of the shape (into the elements' ``shape_ids``; same as in ``scene.shapes``).
    index : ElementIndex or Elements
    L : (n_el, c) float64
        Per-element outgoing radiance.
    side : int
        0 front, 1 back.
    mode : {"restricted", "plain"}
    radius : float
        Ball radius in voxel sizes.
    crease_angle : float
        Degrees (restricted mode, see the module docstring).

    Returns
    -------
    (n_vertices, c) float64.  ``"plain"``: the plain average around each vertex.
    ``"restricted"``: per-corner values (:func:`corner_radiance`); a vertex whose corners fall in
    several crease classes takes the class with the largest total corner angle.  Vertices used by
    no face get the value at the vertex with the vertex normal (zero normal -> nearest element of
    the shape).
    """
    index = _as_index(index)
    if V is None:
        V, F, N = shape.V, shape.F, shape.N
    else:
        F = shape.F if F is None else F
        N = None
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    N0, A, ang = face_geometry(V, F)
    N = N0 if N is None else np.asarray(N, np.float64)
    sgn = -1.0 if side else 1.0
    vn = vertex_normals(V, F, N, A) * sgn
    if mode == "plain" or len(F) == 0:
        return index.radiance_at(V, vn, shape_index, side, L, mode, radius, min_cos)
    cls_v, _, cval, inv = corner_classes(index, V, F, N, A, shape_index, L, side, mode,
                                         radius, crease_angle, min_cos)
    c = cval.shape[1]
    # per vertex: the crease class with the largest total corner angle
    wsum = np.bincount(inv, ang.ravel(), minlength=len(cls_v))
    order = np.lexsort((-wsum, cls_v))
    first = np.ones(len(order), bool)
    first[1:] = cls_v[order][1:] != cls_v[order][:-1]
    best = np.full(len(V), -1, np.int64)
    best[cls_v[order][first]] = order[first]
    out = np.empty((len(V), c))
    used = best >= 0
    out[used] = cval[best[used]]
    if (~used).any():
        out[~used] = index.radiance_at(V[~used], vn[~used], shape_index, side, L, mode, radius,
                                       min_cos).reshape(-1, c)
    return out[:, 0] if np.ndim(L) == 1 else out


def face_radiance_fn(shape_index: int, face_normals, index, L, side: int = 0,
                     mode: str = "restricted", radius: float = DEFAULT_RADIUS,
                     min_cos: float = DEFAULT_MIN_COS):
    """A ``radiance_fn(points, face_ids)`` for :func:`.subdivide.adaptive_subdivide`.

    ``face_ids`` index ``face_normals`` (m, 3) (front normals of the faces the points lie on; use
    ``ids="original"`` in the subdivision so that they index the input mesh's faces).
    """
    index = _as_index(index)
    Nf = np.asarray(face_normals, np.float64) * (-1.0 if side else 1.0)

    def fn(points, face_ids):
        return index.radiance_at(points, Nf[np.asarray(face_ids)], shape_index, side, L, mode,
                                 radius, min_cos)

    return fn
