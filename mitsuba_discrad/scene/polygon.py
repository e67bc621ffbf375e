"""Triangulation of planar, possibly non-convex 3D polygons (the seed's method).

Mitsuba's OBJ loader fans every polygon from its first vertex, which is only
correct for convex faces.  This module re-implements the seed's triangulation:

1. **Projection plane, without square roots.**  With edges
   ``e_i = v_{i+1} - v_i``, two edges ``u, v`` are accepted as "far from
   collinear" when ``|u x v|^2 >= SIN2_THETA_MIN * |u|^2 |v|^2``.  Consecutive
   edge pairs are tried first and the first accepted pair is used; if none is
   accepted, the pair (over all edge pairs) with the largest
   ``|u x v|^2 / (|u|^2 |v|^2)`` is used.  The polygon is projected along the
   coordinate axis of the largest component of ``u x v`` (by dropping it).
2. **Orientation once.**  The sign of the signed (shoelace) area of the
   projected polygon is computed once and kept for every sub-polygon.
3. **Recursive diagonal splitting** (with an explicit stack).  In each
   sub-polygon a diagonal ``[A, B]`` is searched: it must leave ``A`` (and
   ``B``) strictly inside the interior angle ``(v_{i-1}, v_i, v_{i+1})`` --
   tested with cross products only -- and must not meet any edge that is not
   incident to ``A`` or ``B``.  The candidate comes from the classical
   construction around a strictly convex vertex ``V`` (the one turning most
   sharply, by ``sin^2``): either its two neighbours form a diagonal, or
   ``V`` and the vertex of triangle ``(prev, V, next)`` farthest from the
   line ``prev-next`` do; should that candidate fail the test numerically,
   every vertex pair is tried.  The polygon is split along the diagonal and
   both halves are pushed.  Orientation tests treat two directions whose
   ``sin^2`` is below ``1e-20`` as collinear, so straight-angle vertices
   (exactly collinear before rotation/projection rounding) never yield
   zero-area triangles.

Output triangles keep the winding of the input polygon.  Degenerate input
(fewer than 3 vertices, repeated consecutive vertices, zero area,
non-planarity beyond a relative tolerance, self-intersection) raises
``ValueError``.  A small OBJ reader, :func:`read_obj_polygons`, returns the
polygons of a file untriangulated so that :func:`triangulate_faces` can be
applied to them.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "SIN2_THETA_MIN",
    "PLANARITY_RTOL",
    "projection_axis",
    "triangulate_polygon",
    "triangulate_faces",
    "read_obj_polygons",
]

#: ``sin^2`` of the smallest angle between two edges accepted for the normal.
SIN2_THETA_MIN = 0.01
#: Largest vertex distance to the best-fit plane, relative to the bbox diagonal.
PLANARITY_RTOL = 1e-6
#: Relative threshold (to the squared bbox diagonal) of a zero projected area.
_AREA_RTOL = 1e-13
#: ``sin^2`` below which two 2D directions are treated as collinear.
_COLLINEAR_SIN2 = 1e-20
_CHUNK = 512


def _cr(a, b):
    """z-component of the 2D cross product, broadcast over leading axes."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _edges(v):
    return np.roll(v, -1, axis=0) - v


def _best_pair_all(e):
    """Largest ``|u x v|^2 / (|u|^2 |v|^2)`` over all edge pairs, as (ratio, cross)."""
    n2 = np.einsum("ij,ij->i", e, e)
    best, best_c = -1.0, np.zeros(3)
    for s in range(0, len(e), _CHUNK):
        c = np.cross(e[s:s + _CHUNK, None, :], e[None, :, :])
        r = np.einsum("ijk,ijk->ij", c, c) / (n2[s:s + _CHUNK, None] * n2[None, :])
        k = np.unravel_index(np.argmax(r), r.shape)
        if r[k] > best:
            best, best_c = float(r[k]), c[k]
    return best, best_c


def projection_axis(vertices):
    """Coordinate axis along which the polygon is projected.

    Parameters
    ----------
    vertices : (n, 3) array_like of float
        Polygon vertices, ``n >= 3``, no repeated consecutive vertex.

    Returns
    -------
    axis : int
        0, 1 or 2: the largest component of the cross product of the chosen
        edge pair (see module docstring).

    Raises
    ------
    ValueError
        If all edges are collinear.
    """
    v = np.asarray(vertices, dtype=np.float64)
    e = _edges(v)
    u, w = e, np.roll(e, -1, axis=0)
    c = np.cross(u, w)
    c2 = np.einsum("ij,ij->i", c, c)
    lim = SIN2_THETA_MIN * np.einsum("ij,ij->i", u, u) * np.einsum("ij,ij->i", w, w)
    ok = np.flatnonzero(c2 >= lim)
    if ok.size:
        best_c = c[ok[0]]
    else:
        ratio, best_c = _best_pair_all(e)
        if not ratio > 0.0:
            raise ValueError("degenerate polygon: all edges are collinear (zero area)")
    return int(np.argmax(np.abs(best_c)))


def _validate(v, planar_rtol):
    """Checks and 2D projection; returns (P (n,2), orientation +-1)."""
    n = v.shape[0]
    e = _edges(v)
    if np.any(np.all(e == 0.0, axis=1)):
        raise ValueError("degenerate polygon: repeated consecutive vertex (zero-length edge)")
    ext = v.max(axis=0) - v.min(axis=0)
    diag2 = float(ext @ ext)
    axis = projection_axis(v)
    p = v[:, [(axis + 1) % 3, (axis + 2) % 3]]
    # Planarity: squared distances to the Newell plane, no square roots.
    nn = np.sum(np.cross(v, np.roll(v, -1, axis=0)), axis=0)
    d = (v - v.mean(axis=0)) @ nn
    if np.max(d * d) > (planar_rtol * planar_rtol) * diag2 * float(nn @ nn):
        raise ValueError(
            f"non-planar polygon: a vertex lies farther than {planar_rtol:g} x the "
            "bounding-box diagonal from the polygon's plane")
    _check_simple(p)
    area2 = float(np.sum(_cr(p, np.roll(p, -1, axis=0))))
    if abs(area2) <= _AREA_RTOL * diag2 * n:
        raise ValueError("degenerate polygon: zero area")
    return p, (1.0 if area2 > 0 else -1.0)


def _sgn(a, b):
    """Sign of ``cross(a, b)``, 0 when ``sin^2(a, b) <= _COLLINEAR_SIN2``."""
    c = _cr(a, b)
    small = c * c <= _COLLINEAR_SIN2 * np.sum(a * a, axis=-1) * np.sum(b * b, axis=-1)
    return np.where(small, 0.0, np.sign(c))


def _segments_meet(p1, p2, q1, q2):
    """Closed-segment intersection (collinearity up to the tolerance), broadcast."""
    d1 = _sgn(q2 - q1, p1 - q1)
    d2 = _sgn(q2 - q1, p2 - q1)
    d3 = _sgn(p2 - p1, q1 - p1)
    d4 = _sgn(p2 - p1, q2 - p1)
    hit = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on(a, b, c):  # c within [a, b] along the (near-)common line
        return (np.sum((c - a) * (b - a), axis=-1) >= 0) & (np.sum((c - b) * (a - b), axis=-1) >= 0)

    hit |= (d1 == 0) & on(q1, q2, p1)
    hit |= (d2 == 0) & on(q1, q2, p2)
    hit |= (d3 == 0) & on(p1, p2, q1)
    hit |= (d4 == 0) & on(p1, p2, q2)
    return hit


def _check_simple(p):
    """Raise if the closed 2D polyline ``p`` (n, 2) self-intersects."""
    n = p.shape[0]
    e = _edges(p)
    nxt = np.roll(e, -1, axis=0)
    spike = (_sgn(e, nxt) == 0) & (np.einsum("ij,ij->i", e, nxt) < 0)
    if np.any(spike):
        i = int(np.argmax(spike))
        raise ValueError(f"self-intersecting polygon: edges {i} and {(i + 1) % n} overlap")
    q = np.roll(p, -1, axis=0)
    idx = np.arange(n)
    for s in range(0, n, _CHUNK):
        i = idx[s:s + _CHUNK, None]
        gap = (idx[None, :] - i) % n
        test = (gap >= 2) & (gap <= n - 2) & (idx[None, :] > i)
        hit = _segments_meet(p[i], q[i], p[None, :], q[None, :]) & test
        if hit.any():
            a, b = np.argwhere(hit)[0]
            raise ValueError(
                f"self-intersecting polygon: edges {int(a) + s} and {int(b)} intersect")


def _in_cone(pts, i, d, orient):
    """Whether direction ``d`` leaves vertex ``i`` strictly inside its angle."""
    m = pts.shape[0]
    a = pts[i]
    to_prev = pts[(i - 1) % m] - a
    to_next = pts[(i + 1) % m] - a
    if orient * _sgn(-to_prev, to_next) > 0:  # strictly convex vertex
        return bool(orient * _sgn(to_next, d) > 0 and orient * _sgn(d, to_prev) > 0)
    return not (orient * _sgn(to_prev, d) >= 0 and orient * _sgn(d, to_next) >= 0)


def _is_diagonal(pts, i, j, orient):
    """Whether ``[pts[i], pts[j]]`` is an interior diagonal of polygon ``pts``."""
    m = pts.shape[0]
    if i == j or (i - j) % m in (1, m - 1):
        return False
    d = pts[j] - pts[i]
    if not (_in_cone(pts, i, d, orient) and _in_cone(pts, j, -d, orient)):
        return False
    k = np.arange(m)
    k1 = (k + 1) % m
    free = (k != i) & (k != j) & (k1 != i) & (k1 != j)
    hit = _segments_meet(pts[i], pts[j], pts[k[free]], pts[k1[free]])
    return not bool(hit.any())


def _find_diagonal(pts, orient):
    """Positions (i, j) of a diagonal of the sub-polygon ``pts`` (m > 3, 2).

    Uses the most strictly convex vertex ``k`` (largest ``sin^2`` of its
    turn): either its neighbours ``a, b`` span a diagonal (no other vertex in
    the closed triangle ``a k b``), or ``k`` and the vertex of that triangle
    farthest from line ``ab`` do.
    """
    m = pts.shape[0]
    e = _edges(pts)
    ein = np.roll(e, 1, axis=0)
    c = _cr(ein, e)
    sin2 = c * c / (np.sum(ein * ein, axis=1) * np.sum(e * e, axis=1))
    convex = (orient * _sgn(ein, e) > 0)
    cands = []
    if convex.any():
        k = int(np.argmax(np.where(convex, sin2, -1.0)))
        a, b = (k - 1) % m, (k + 1) % m
        pa, pk, pb = pts[a], pts[k], pts[b]
        rel = np.ones(m, dtype=bool)
        rel[[a, k, b]] = False
        q = pts[rel]
        inside = ((orient * _sgn(pk - pa, q - pa) >= 0)
                  & (orient * _sgn(pb - pk, q - pk) >= 0)
                  & (orient * _sgn(pa - pb, q - pb) >= 0))
        if not inside.any():
            cands.append((a, b))
        else:
            dist = np.abs(_cr(pb - pa, q[inside] - pa))
            cands.append((k, int(np.flatnonzero(rel)[np.flatnonzero(inside)[np.argmax(dist)]])))
    for cand in cands:
        if _is_diagonal(pts, *cand, orient):
            return cand
    for i in range(m):  # numerical fallback: exhaustive search
        for j in range(i + 2, m):
            if _is_diagonal(pts, i, j, orient):
                return i, j
    raise ValueError("could not find a diagonal: polygon is degenerate or self-intersecting")


def triangulate_polygon(vertices, planar_rtol=PLANARITY_RTOL):
    """Triangulate one planar, possibly non-convex, simple 3D polygon.

    Parameters
    ----------
    vertices : (n, 3) array_like of float
        Polygon vertices in boundary order (either winding), ``n >= 3``.
    planar_rtol : float, optional
        Allowed distance of a vertex to the polygon's plane, relative to the
        bounding-box diagonal.

    Returns
    -------
    triangles : (n - 2, 3) int64 array
        Indices into ``vertices``; each triangle has the polygon's winding.

    Raises
    ------
    ValueError
        Fewer than 3 vertices, non-finite coordinates, repeated consecutive
        vertices, zero area, non-planar or self-intersecting polygon.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {v.shape}")
    n = v.shape[0]
    if n < 3:
        raise ValueError(f"degenerate polygon: needs at least 3 vertices, got {n}")
    if not np.all(np.isfinite(v)):
        raise ValueError("polygon vertices must be finite")
    p, orient = _validate(v, planar_rtol)
    if n == 3:
        return np.array([[0, 1, 2]], dtype=np.int64)
    out = []
    stack = [np.arange(n)]
    while stack:
        poly = stack.pop()
        if poly.size == 3:
            out.append(poly)
            continue
        i, j = sorted(_find_diagonal(p[poly], orient))
        stack.append(poly[i:j + 1])
        stack.append(np.concatenate([poly[j:], poly[:i + 1]]))
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def triangulate_faces(vertices, faces, skip_degenerate=False):
    """Triangulate a list of polygonal faces (e.g. an OBJ's ``f`` lines).

    Parameters
    ----------
    vertices : (n, 3) array_like of float
        Shared vertex positions.
    faces : sequence of sequence of int
        Each face lists vertex indices (0-based) in boundary order.
    skip_degenerate : bool, optional
        Drop faces that raise ``ValueError`` instead of propagating it.

    Returns
    -------
    triangles : (m, 3) int64 array
        Indices into ``vertices``, faces in input order.
    """
    v = np.asarray(vertices, dtype=np.float64)
    out = []
    for fi, face in enumerate(faces):
        f = np.asarray(face, dtype=np.int64).reshape(-1)
        try:
            if f.size and (f.min() < 0 or f.max() >= len(v)):
                raise ValueError(f"vertex index out of range [0, {len(v)})")
            out.append(f[triangulate_polygon(v[f])])
        except ValueError as err:
            if not skip_degenerate:
                raise ValueError(f"face {fi}: {err}") from err
    if not out:
        return np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(out, axis=0)


def read_obj_polygons(path):
    """Read vertex positions and polygonal faces of a Wavefront OBJ file.

    Only ``v`` and ``f`` statements are used (``vt``, ``vn``, groups,
    materials, ... are ignored).  Face tokens may be ``v``, ``v/vt``,
    ``v//vn`` or ``v/vt/vn``; negative indices are relative to the vertices
    read so far; a trailing backslash continues a line.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    vertices : (n, 3) float64 array
    faces : list of list of int
        0-based vertex indices of each face, untriangulated.
    """
    verts, faces = [], []
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = iter(enumerate(fh, start=1))
        for lineno, line in lines:
            while line.rstrip().endswith("\\"):
                line = line.rstrip()[:-1] + " " + next(lines, (lineno, ""))[1]
            tok = line.split("#", 1)[0].split()
            if not tok:
                continue
            if tok[0] == "v":
                try:
                    verts.append([float(t) for t in tok[1:4]])
                except ValueError as err:
                    raise ValueError(f"{path}:{lineno}: bad vertex line") from err
                if len(verts[-1]) != 3:
                    raise ValueError(f"{path}:{lineno}: vertex needs 3 coordinates")
            elif tok[0] == "f":
                face = []
                for t in tok[1:]:
                    try:
                        k = int(t.split("/", 1)[0])
                    except ValueError as err:
                        raise ValueError(f"{path}:{lineno}: bad face token {t!r}") from err
                    if k == 0:
                        raise ValueError(f"{path}:{lineno}: OBJ indices start at 1")
                    k = k - 1 if k > 0 else len(verts) + k
                    if k < 0:
                        raise ValueError(f"{path}:{lineno}: negative index out of range")
                    face.append(k)
                faces.append(face)
    v = np.array(verts, dtype=np.float64).reshape(-1, 3)
    for fi, face in enumerate(faces):
        if face and max(face) >= len(v):
            raise ValueError(f"{path}: face {fi} references vertex {max(face) + 1} "
                             f"but the file has {len(v)} vertices")
    return v, faces
