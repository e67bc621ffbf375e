r"""Compiled kernels of the receiver footprint (:mod:`.footprint`): the pairs of elements within
a disc of each other and their weights, written straight into a CSR matrix.

:func:`weights` finds, for each surface (elements of one shape and side), the pairs closer than
the surface's disc radius ``R_s`` with a uniform grid of cells of side ``R_s`` (the points sorted
by cell, each point's candidates in the 3 x 3 x 3 cells around its own, found by a table of
the cells' first points, or by binary search in the sorted cell keys where a surface of large
extent has few elements), keeps the pairs that pass :func:`.footprint.footprint_matrix`'s
plane guards (each pair tested once), then counts each row's entries and fills them.
:func:`normalise` divides each row by its sum.

Floating point follows the scipy code this replaces (``cKDTree.query_pairs``, the numpy guards
and weights, ``diag(1 / s) @ W``): the pair test is ``cKDTree``'s, ``(dx^2 + dy^2) + dz^2 <=
R_s^2``; the dot products of the guards follow numpy's ``einsum`` order for three terms on this
build, ``(x0 y0 + x2 y2) + x1 y1``; the squared distance of the weight follows ``np.sum`` over
three columns, ``(dx^2 + dy^2) + dz^2``; pairs whose weight is exactly zero (at the disc's rim)
are kept until the row sums, which the caller takes with numpy's ``add.reduceat`` over the
sorted columns (the order of scipy's ``sum(axis=1)``), and dropped after the division, as
scipy's sparse product drops them; each row's columns come out in decreasing order, as that
product wrote them.  ``F`` is bit-identical to the scipy code's (values, columns and their
order) on the 12 bundled scenes at resolutions 16, 48 and 96 and radii 1, 2 and 3.5, and in
``tests/test_footprint.py`` (the Cornell box, and synthetic planes that take the sparse grid's
binary search).  On the Cornell box (resolution 64, 27.5k elements, 283k non-zeros)
``footprint_matrix`` took 0.070 s with ``cKDTree`` and scipy's matrices, 0.022 s with these
kernels (best of 7, alternating, one process, 2 loaded cores).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(nogil=True, cache=True)
def _dot(a, i, b, j):
    """``a[i] . b[j]`` in numpy ``einsum``'s order for three terms."""
    return (a[i, 0] * b[j, 0] + a[i, 2] * b[j, 2]) + a[i, 1] * b[j, 1]


@njit(nogil=True, cache=True)
def _first(a, x):
    """The first index of the sorted ``a`` whose value is ``>= x`` (``len(a)`` if none)."""
    lo, hi = 0, len(a)
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(nogil=True, cache=True)
def _grid(P, ids, c):
    """Cell coordinates (m, 3) of the points ``P[ids]`` in cells of side ``c``, the grid's
    dimensions, the points' order by cell key, the sorted keys and, unless the grid has many
    more cells than points, the first sorted point of each cell (``(cells + 1,)``)."""
    m = len(ids)
    lo = np.empty(3)
    dims = np.empty(3, np.int64)
    ext = 0.0
    for a in range(3):
        lo[a] = P[ids[0], a]
        hi = P[ids[0], a]
        for q in range(m):
            lo[a] = min(lo[a], P[ids[q], a])
            hi = max(hi, P[ids[q], a])
        ext = max(ext, hi - lo[a])
    c = max(c, ext / 2.0**20, 1e-300)  # at most 2^20 + 1 cells a side: keys fit in int64
    cell = np.empty((m, 3), np.int64)
    for a in range(3):
        dims[a] = 1
        for q in range(m):
            cell[q, a] = np.int64((P[ids[q], a] - lo[a]) / c)
            dims[a] = max(dims[a], cell[q, a] + 1)
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="mergesort")
    skey = key[order]
    ncell = dims[0] * dims[1] * dims[2]
    if ncell > 8 * m + 4096:  # a sparse grid: its cells are found by binary search
        return cell, dims, order, skey, np.empty(0, np.int64)
    first = np.zeros(ncell + 1, np.int64)  # first point of each cell in the sorted order
    for q in range(m):
        first[skey[q] + 1] += 1
    for k in range(ncell):
        first[k + 1] += first[k]
    return cell, dims, order, skey, first


@njit(nogil=True, cache=True)
def _pairs(P, Nn, ids, c, r2, ptol, min_cos, pairs, m):
    """Append the pairs ``(i, j)`` of the elements ``ids`` within ``sqrt(r2)`` of each other
    that pass the plane guards to ``pairs[m:]`` (each pair once), cells of side ``c``.  Returns
    ``pairs`` (grown when full) and the new count."""
    cell, dims, order, skey, first = _grid(P, ids, c)
    for t in range(len(ids)):  # each point with those after it in cell order
        q = order[t]
        i = ids[q]
        cx, cy, cz = cell[q, 0], cell[q, 1], cell[q, 2]
        for ax in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for ay in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                base = (ax * dims[1] + ay) * dims[2]
                k0, k1 = base + max(cz - 1, 0), base + min(cz + 1, dims[2] - 1) + 1
                if len(first):
                    lo, hi = max(first[k0], t + 1), first[k1]
                else:
                    lo, hi = max(_first(skey, k0), t + 1), _first(skey, k1)
                for u in range(lo, hi):
                    j = ids[order[u]]
                    dx = P[i, 0] - P[j, 0]
                    dy = P[i, 1] - P[j, 1]
                    dz = P[i, 2] - P[j, 2]
                    if not (dx * dx + dy * dy) + dz * dz <= r2:
                        continue
                    # |(p_j - p_i) . n_i|, |(p_i - p_j) . n_j|: symmetric in i, j
                    off_i = abs((-dx * Nn[i, 0] + -dz * Nn[i, 2]) + -dy * Nn[i, 1])
                    off_j = abs((dx * Nn[j, 0] + dz * Nn[j, 2]) + dy * Nn[j, 1])
                    if _dot(Nn, i, Nn, j) > min_cos and max(off_i, off_j) <= ptol:
                        if m == len(pairs):
                            grown = np.empty((2 * m, 2), np.int64)
                            grown[:m] = pairs
                            pairs = grown
                        pairs[m, 0], pairs[m, 1] = i, j
                        m += 1
    return pairs, m


@njit(nogil=True, cache=True)
def weights(P, Nn, area, order, gstart, Rs, R, ptol, min_cos):
    """The footprint's weights ``W`` in CSR form, columns sorted per row, zeros kept.

    ``order`` lists the elements by surface (surface ``g``: ``order[gstart[g]:gstart[g + 1]]``,
    ascending), ``Rs[g]`` its disc radius (used where the surface has two elements or more),
    ``R`` the radius of the diagonal's weight, ``ptol`` the tangent-plane tolerance.
    ``W_ik = A_k (1 - clip(|p_i - p_k|^2 / R_ik^2, 0, 1))^2``.  Returns ``indptr`` (n + 1,)
    int64, ``indices`` (nnz,) int32, ``w`` (nnz,).
    """
    n = len(area)
    rad = np.full(n, R)
    pairs = np.empty((4 * n + 16, 2), np.int64)
    m = 0
    for g in range(len(gstart) - 1):
        ids = order[gstart[g]:gstart[g + 1]]
        if len(ids) >= 2:
            pairs, m = _pairs(P, Nn, ids, Rs[g] * (1.0 + 1e-9), Rs[g] * Rs[g], ptol, min_cos,
                              pairs, m)
            for i in ids:
                rad[i] = Rs[g]
    indptr = np.zeros(n + 1, np.int64)
    for k in range(m):
        indptr[pairs[k, 0] + 1] += 1
        indptr[pairs[k, 1] + 1] += 1
    for i in range(n):
        indptr[i + 1] += indptr[i] + 1  # and the diagonal
    indices = np.empty(indptr[n], np.int32)
    w = np.empty(indptr[n])
    pos = indptr[:n].copy()
    for i in range(n):
        indices[pos[i]] = i
        pos[i] += 1
    for k in range(m):
        i, j = pairs[k, 0], pairs[k, 1]
        indices[pos[i]] = j
        pos[i] += 1
        indices[pos[j]] = i
        pos[j] += 1
    for i in range(n):  # insertion sort of each row (a dozen columns)
        for a in range(indptr[i] + 1, indptr[i + 1]):
            x = indices[a]
            b = a - 1
            while b >= indptr[i] and indices[b] > x:
                indices[b + 1] = indices[b]
                b -= 1
            indices[b + 1] = x
    RR = R * R
    for i in range(n):
        rr = rad[i] * rad[i]
        for jj in range(indptr[i], indptr[i + 1]):
            j = indices[jj]
            if j == i:  # the diagonal, of radius R
                d2 = 0.0 / RR
            else:
                dx = P[i, 0] - P[j, 0]
                dy = P[i, 1] - P[j, 1]
                dz = P[i, 2] - P[j, 2]
                d2 = ((dx * dx + dy * dy) + dz * dz) / rr
            x = min(max(1.0 - d2, 0.0), 1.0)
            w[jj] = area[j] * (x * x)
    return indptr, indices, w


@njit(nogil=True, cache=True)
def normalise(indptr, indices, w, inv):
    """``diag(inv) W`` without its zeros, each row's columns in decreasing order.  Returns
    ``indptr``, ``indices`` (int32) and ``data``."""
    n = len(indptr) - 1
    ptr = np.zeros(n + 1, np.int32)
    idx = np.empty(len(w), np.int32)
    val = np.empty(len(w))
    m = 0
    for i in range(n):
        for jj in range(indptr[i + 1] - 1, indptr[i] - 1, -1):
            v = inv[i] * w[jj]
            if v != 0.0:
                idx[m] = indices[jj]
                val[m] = v
                m += 1
        ptr[i + 1] = m
    return ptr, idx[:m], val[:m]
