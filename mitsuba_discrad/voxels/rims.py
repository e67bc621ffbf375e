r"""Rim clipping: the facets that cut an element's box where its surface ends inside its voxel.

An element's box (:func:`.voxelize._element_boxes`) is the box of its samples grown by half a
sample cell, clipped to its voxel and to its facets' bounding boxes.  Where a surface's edge
crosses the voxel obliquely (the top of a box turned about the vertical axis), the box reaches
past the edge: a line passing just beside the surface meets the element's plane inside the box
and takes the element as its neighbour.  On Mitsuba's own Cornell box (``mi.cornell_box()``,
resolution 64, 147 Fibonacci half directions) 0.50% of the ceiling's line weight met a block
element outside the block's facets (the bright, directly lit top, where the dimmer floor beyond
should be seen), 0.7% of the luminaire's, 0.1-0.2% of the walls', and 0.24% of the floor's lines
were blocked by the back of a block's rim.

Such an element gets its **rim facets**: its facets, each as three in-plane edge functions in
the element's plane.  The centre ray's hit ``x`` on the element's plane is inside facet ``f``'s
projection along the element's normal ``n`` when

.. math::  m_{f,k} \cdot x \ge o_{f,k} - \tau, \quad k = 0, 1, 2,
           \qquad m_{f,k} = \pm\frac{n \times (q_k - p_k)}{|n \times (q_k - p_k)|},
           \quad o_{f,k} = m_{f,k} \cdot p_k

(edge ``p_k q_k``, the sign pointing to the third corner, ``tau`` a tolerance of
:data:`RIM_TOL` voxel); the line test (:func:`..transport.line_kernels.entries`) then accepts a
hit in the box only if it is inside one of the element's facets: the union of its facets, so a
concave rim (the corner of a hole, an L-shaped floor) is cut as exactly as a convex one, and
coplanar facets that meet at a T-junction leave no gap.

Which elements: those whose box meets a **rim edge** of one of their facets: an edge of its
shape's mesh (vertices welded by position, :data:`WELD` voxel) that one facet only has (a
boundary), or more than two, or two whose normals differ by more than :data:`RIM_CREASE_DEG`
(a crease such as a box's edge, where the two sides are different elements; the planes of flat
facets meet on the crease, so the two cut elements leave no gap).  A gentle crease of a curved
mesh is left alone: its elements' planes are averages, offset from the facets, and cutting both
at the crease could open a gap between them.  Elements with more than :data:`RIM_MAX_FACETS`
facets (a dense mesh's boundary) keep their box, and so do elements with a facet tilted by more
than :data:`RIM_FLAT_DEG` against their plane (a curved shell's: its facets project onto the
element's averaged plane squashed, and the union of those projections could leave gaps between
neighbouring elements).  Nor are rims cut where another shape lies in the element's voxel
or a neighbouring one (:func:`near_other_shapes`): a gap narrower than a voxel stays closed,
as the voxels close it.  The bundled room's lamp, a 16-gon of radius 9 cm 1 cm inside the top
of its shade, cut to its facets, opened that 1 cm ring to the lines: the ceiling then gathered
through it the voxel-averaged inside of the shade, much brighter than its rim just there, and
came out +4.4 / +5.8 / +6.9% against path (+1.1 / +1.6 / +2.1% with no rims at all, +0.0 /
+0.4 / +0.8% with the lamp's rims left out; the room's image at 128 spp relMSE 3.7e-4, 2.6e-4,
2.1e-4; with this rule +1.1 / +1.6 / +2.1% and 2.7e-4).  Every other element has no rim
facets and the line test is the box test alone, as before.

Measured: those false hits 0 (all shapes); rho (A_new - A_old)(L - E) on the ceiling -1.5 /
-1.8 / -2.2% of its radiance (RGB; -1.4 / -1.6 / -2.0 of it from the tall block); the solve's
ceiling against path (Fibonacci directions, 2^20-sample path shape references) +0.93 / +1.48
/ +1.74% ->
-1.09 / -0.63 / -0.77% at resolution 64, +0.65 / +1.14 / +1.25 -> -0.32 / +0.13 / +0.06 at 128;
the floor's view factor to a plate turned about its normal +9.1% -> +1.4% of Lambert's
(``tests/test_rims.py``).
"""

from __future__ import annotations

import math

import numpy as np

#: Creases sharper than this (degrees between the two facets' normals) are rims.
RIM_CREASE_DEG = 30.0
#: Elements with a facet tilted more than this (degrees) against their plane keep their box.
RIM_FLAT_DEG = 1.0
#: Elements with more facets than this keep their box (no rim test).
RIM_MAX_FACETS = 16
#: Tolerance of the in-facet test, in voxels (facets of one element overlap by this much).
RIM_TOL = 1e-6
#: Vertices closer than this (in voxels, per coordinate) are welded when finding rim edges.
WELD = 1e-6


def rim_edges(V: np.ndarray, F: np.ndarray, N: np.ndarray, fshape: np.ndarray,
              h: float) -> np.ndarray:
    """Which facet edges are rims: ``(m, 3)`` bool, edge ``k`` from corner ``k`` to ``k + 1``.

    Parameters
    ----------
    V : (v, 3) float64
        Vertex positions.
    F : (m, 3) int64
        Triangles (indices into ``V``).
    N : (m, 3) float64
        Unit facet normals.
    fshape : (m,) int
        Shape of each facet (edges of different shapes never match).
    h : float
        Voxel size (vertices are welded on a lattice of step ``WELD * h``).
    """
    m = len(F)
    if m == 0:
        return np.zeros((0, 3), bool)
    # weld the vertices (of one shape) by position: sort their lattice points, number them
    vshape = np.zeros(len(V), np.int64)
    vshape[F.ravel()] = np.repeat(fshape.astype(np.int64), 3)
    q = np.floor(V / (WELD * h) + 0.5).astype(np.int64)
    order = np.lexsort((q[:, 2], q[:, 1], q[:, 0], vshape))
    qs = q[order]
    new = np.ones(len(V), bool)
    new[1:] = (np.diff(qs, axis=0) != 0).any(1) | (np.diff(vshape[order]) != 0)
    wid = np.empty(len(V), np.int64)
    wid[order] = np.cumsum(new) - 1
    W = wid[F]
    a, b = W.ravel(), W[:, [1, 2, 0]].ravel()
    key = np.minimum(a, b) * len(V) + np.maximum(a, b)
    # group the facet edges by welded edge (one sort): a group of one is a boundary, of more
    # than two non-manifold, of two a crease when its facets' normals differ enough
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.ones(len(ks), bool)
    first[1:] = ks[1:] != ks[:-1]
    gstart = np.flatnonzero(first)
    gcount = np.diff(np.append(gstart, len(ks)))
    rim = np.empty(len(ks), bool)
    rim[order] = np.repeat(gcount != 2, gcount)
    g2 = gstart[gcount == 2]
    e0, e1 = order[g2], order[g2 + 1]
    sharp = np.einsum("ij,ij->i", N[e0 // 3], N[e1 // 3]) < np.cos(np.radians(RIM_CREASE_DEG))
    rim[e0] = sharp
    rim[e1] = sharp
    return rim.reshape(m, 3)


def _segments_meet_boxes(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """(k,) bool: segment ``a b`` meets box ``[lo, hi]`` (slab test, closed)."""
    d = b - a
    t0, t1 = np.zeros(len(a)), np.ones(len(a))
    with np.errstate(divide="ignore", invalid="ignore"):
        for c in range(3):
            flat = np.abs(d[:, c]) < 1e-300
            inside = (a[:, c] >= lo[:, c]) & (a[:, c] <= hi[:, c])
            ta = (lo[:, c] - a[:, c]) / d[:, c]
            tb = (hi[:, c] - a[:, c]) / d[:, c]
            t0 = np.where(flat, np.where(inside, t0, 2.0), np.maximum(t0, np.minimum(ta, tb)))
            t1 = np.where(flat, np.where(inside, t1, -1.0), np.minimum(t1, np.maximum(ta, tb)))
    return t0 <= t1


def rim_facets(V: np.ndarray, F: np.ndarray, N: np.ndarray, fshape: np.ndarray,
               tri: np.ndarray, inv: np.ndarray, n: np.ndarray, bmin: np.ndarray,
               bmax: np.ndarray, h: float, vox: np.ndarray | None = None,
               eshape: np.ndarray | None = None):
    """The rim facets of every element, as in-plane edge functions (module docstring).

    Parameters
    ----------
    V, F, N, fshape : the facets (vertices, triangles, unit normals, shape).
    tri, inv : (s,) int64
        Facet and element of every sample.
    n : (ne, 3) float64
        Element normals.
    bmin, bmax : (ne, 3) float64
        Element boxes.
    h : float
        Voxel size.
    vox, eshape : (ne, 3) int64 and (ne,) int, optional
        Voxel and shape of every element: an element with another shape's element in its
        voxel or a neighbouring one keeps its box (:func:`near_other_shapes`).

    Returns
    -------
    start : (ne + 1,) int64
        Element ``i``'s rim facets are ``rows[start[i]:start[i + 1]]`` (none for most).
    rows : (r, 3, 4) float64
        Per rim facet, its three edge functions ``(m_x, m_y, m_z, o - tau)``.
    """
    ne = len(n)
    start = np.zeros(ne + 1, np.int64)
    empty = np.zeros((0, 3, 4))
    rim = rim_edges(V, F, N, fshape, h)
    if not rim.any():
        return start, empty
    T = V[F]
    nt = len(T)
    # (element, facet) pairs of the facets with a rim edge, each once: which elements' boxes
    # meet a rim edge
    sel = rim.any(1)[tri]
    pair = np.unique(inv[sel].astype(np.int64) * nt + tri[sel])
    pe, pf = pair // nt, pair % nt
    grow = 1e-6 * h
    flag = np.zeros(ne, bool)
    for k in range(3):
        s = np.flatnonzero(rim[pf, k])
        a, b = T[pf[s], k], T[pf[s], (k + 1) % 3]
        meet = _segments_meet_boxes(a, b, bmin[pe[s]] - grow, bmax[pe[s]] + grow)
        flag[pe[s[meet]]] = True
    if vox is not None and flag.any():
        flag[flag] = ~near_other_shapes(vox, eshape, np.flatnonzero(flag))
    # all the facets of those elements (their union is what the line test keeps)
    sel = flag[inv]
    pair = np.unique(inv[sel].astype(np.int64) * nt + tri[sel])
    pe, pf = pair // nt, pair % nt
    # flat elements only: a facet tilted against the element's plane (a curved shell's) projects
    # onto it squashed, and the union of such projections leaves gaps between elements
    curved = np.zeros(ne, bool)
    curved[pe[np.abs(np.einsum("ij,ij->i", N[pf], n[pe])) < math.cos(math.radians(
        RIM_FLAT_DEG))]] = True
    keep = (np.bincount(pe, minlength=ne) <= RIM_MAX_FACETS)[pe] & ~curved[pe]
    pe, pf = pe[keep], pf[keep]
    rows, ok = _edge_functions(T[pf], n[pe], RIM_TOL * h)
    pe, rows = pe[ok], rows[ok]
    np.cumsum(np.bincount(pe, minlength=ne), out=start[1:])
    return start, rows


def near_other_shapes(vox: np.ndarray, eshape: np.ndarray, which: np.ndarray) -> np.ndarray:
    """Whether an element of another shape lies in the voxel of each element ``which`` or in
    one of its 26 neighbours, (len(which),) bool.

    ``vox`` (ne, 3) int: every element's voxel; ``eshape`` (ne,): its shape.
    """
    v = np.asarray(vox, np.int64) - vox.min(0) + 1  # one voxel of margin for the neighbours
    dims = v.max(0) + 2

    def key(ijk):
        return (ijk[..., 0] * dims[1] + ijk[..., 1]) * dims[2] + ijk[..., 2]

    pairs = np.unique(key(v) * (int(eshape.max()) + 1) + eshape)  # (voxel, shape), each once
    pk = pairs // (int(eshape.max()) + 1)
    uk, first, count = np.unique(pk, return_index=True, return_counts=True)
    smin = pairs[first] % (int(eshape.max()) + 1)  # the voxel's one shape when count == 1
    near = np.zeros(len(which), bool)
    for o in np.stack(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij"), -1).reshape(-1, 3):
        nk = key(v[which] + o)
        i = np.minimum(np.searchsorted(uk, nk), len(uk) - 1)
        hit = uk[i] == nk
        near |= hit & ((count[i] > 1) | (smin[i] != eshape[which]))
    return near


def _edge_functions(Tf: np.ndarray, ne_: np.ndarray, tol: float):
    """The three edge functions of each facet ``Tf`` (k, 3, 3) in the plane of normal ``ne_``
    (k, 3): rows (k, 3, 4) and whether the facet's projection is not degenerate (k,)."""
    rows = np.zeros((len(Tf), 3, 4))
    ok = np.ones(len(Tf), bool)
    for k in range(3):
        p, q, r = Tf[:, k], Tf[:, (k + 1) % 3], Tf[:, (k + 2) % 3]
        m = np.cross(ne_, q - p)
        norm = np.linalg.norm(m, axis=1)
        m = m / np.maximum(norm, 1e-300)[:, None]
        side = np.einsum("ij,ij->i", m, r - p)
        ok &= (norm > 1e-12 * np.linalg.norm(q - p, axis=1)) & (np.abs(side) > tol)
        m = np.where(side[:, None] < 0, -m, m)
        rows[:, k, :3] = m
        rows[:, k, 3] = np.einsum("ij,ij->i", m, p) - tol
    return rows, ok
