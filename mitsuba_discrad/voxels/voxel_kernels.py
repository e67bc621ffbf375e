"""Compiled kernels of the voxelisation (:mod:`.voxelize`): the scan conversion of the facets, the
edge samples, the dedup of the samples' element keys and the elements' sample boxes.

Each is a loop over facets or samples, compiled with numba (see :mod:`..transport.line_kernels`
for why numba).  The numpy code they replace built several temporaries per sample (and per
candidate lattice point), ran ``np.unique`` / ``np.setdiff1d`` over all samples and
``np.minimum.at`` six times; a 1.1M-face mesh gives ~3.4M samples, on which that took ~18 s
(``benchmarks/bigscene.py``; measured on 2 shared cores).

Floating point follows the numpy code operation by operation (numba does not contract
``a * b + c`` without ``fastmath``), so that samples, keys and boxes are bit-identical to it
(``tests/test_voxelize.py`` compares both on small scenes).  Compiled on first use and cached on
disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(nogil=True, cache=True)
def _dominant_axis(N, f):
    """The axis of facet ``f``'s largest normal component (the first of equal ones)."""
    k = 0
    for c in range(1, 3):
        if abs(N[f, c]) > abs(N[f, k]):
            k = c
    return k


@njit(nogil=True, cache=True, error_model="numpy")  # x / 0: inf or nan, as numpy
def face_samples(T, N, origin, delta, o, batch):
    """Scan conversion of triangles ``T`` (m, 3, 3) with unit normals ``N`` in their dominant
    plane (axis ``k`` of the largest ``|n_k|``, the first on ties): the lattice points
    ``(i + o, j + o) delta`` of the plane's other two axes inside each projected triangle.

    Returns ``tri`` (s,) and barycentrics ``bary`` (s, 3), in triangle order then lattice
    order (``i`` slow, ``j`` fast), as :func:`.voxelize.sample_faces` enumerates them.
    """
    m = T.shape[0]
    cap = max(1024, batch)
    tri = np.empty(cap, np.int64)
    bary = np.empty((cap, 3), np.float64)
    s = 0
    eps = -1e-9
    for f in range(m):
        k = _dominant_axis(N, f)
        a, b = (k + 1) % 3, (k + 2) % 3
        u0 = (T[f, 0, a] - origin[a]) / delta
        u1 = (T[f, 1, a] - origin[a]) / delta
        u2 = (T[f, 2, a] - origin[a]) / delta
        w0 = (T[f, 0, b] - origin[b]) / delta
        w1 = (T[f, 1, b] - origin[b]) / delta
        w2 = (T[f, 2, b] - origin[b]) / delta
        i0 = np.int64(math.ceil(min(u0, u1, u2) - o))
        i1 = np.int64(math.floor(max(u0, u1, u2) - o))
        j0 = np.int64(math.ceil(min(w0, w1, w2) - o))
        j1 = np.int64(math.floor(max(w0, w1, w2) - o))
        if i1 < i0 or j1 < j0:
            continue
        det = (u1 - u0) * (w2 - w0) - (u2 - u0) * (w1 - w0)
        for i in range(i0, i1 + 1):
            uu = np.float64(i) + o
            for j in range(j0, j1 + 1):
                vv = np.float64(j) + o
                l1 = ((uu - u0) * (w2 - w0) - (u2 - u0) * (vv - w0)) / det
                l2 = ((u1 - u0) * (vv - w0) - (uu - u0) * (w1 - w0)) / det
                l0 = 1.0 - l1 - l2
                if l0 >= eps and l1 >= eps and l2 >= eps:
                    if s == cap:
                        cap *= 2
                        tri2 = np.empty(cap, np.int64)
                        bary2 = np.empty((cap, 3), np.float64)
                        tri2[:s] = tri[:s]
                        bary2[:s] = bary[:s]
                        tri, bary = tri2, bary2
                    tri[s] = f
                    bary[s, 0] = l0
                    bary[s, 1] = l1
                    bary[s, 2] = l2
                    s += 1
    return tri[:s], bary[:s]


@njit(nogil=True, cache=True)
def edge_counts(T, delta):
    """Samples on each edge ``e`` of each triangle, ``max(ceil(|B - A| / delta), 1)``, (m, 3)."""
    m = T.shape[0]
    n = np.empty((m, 3), np.int64)
    for f in range(m):
        for e in range(3):
            e1 = (e + 1) % 3
            d0 = T[f, e1, 0] - T[f, e, 0]
            d1 = T[f, e1, 1] - T[f, e, 1]
            d2 = T[f, e1, 2] - T[f, e, 2]
            L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            n[f, e] = max(np.int64(math.ceil(L / delta)), 1)
    return n


@njit(nogil=True, cache=True)
def _crossing(T, f, k, z, P, bary):
    """The segment where triangle ``f`` crosses the plane ``x_k = z``: its two end points and
    their barycentrics into ``P[0:2]``, ``bary[0:2]``; False unless exactly two edges cross."""
    m = 0
    for e in range(3):
        e1 = (e + 1) % 3
        za, zb = T[f, e, k], T[f, e1, k]
        if (za - z) * (zb - z) < 0 and m < 2:
            t = (z - za) / (zb - za)
            for c in range(3):
                P[m, c] = T[f, e, c] + t * (T[f, e1, c] - T[f, e, c])
                bary[m, c] = 0.0
            bary[m, e] = 1 - t
            bary[m, e1] = t
            m += 1
    return m == 2


@njit(nogil=True, cache=True)
def _cuts(seg, k, origin, h):
    """The parameters ``0 = t_0 < ... < t_n = 1`` where segment ``seg[0] -> seg[1]`` crosses the
    voxel faces of the two axes other than ``k`` (sorted, with both ends)."""
    ts = [0.0, 1.0]
    for c in range(3):
        if c == k:
            continue
        a, b = seg[0, c], seg[1, c]
        if a == b:
            continue
        lo, hi = min(a, b), max(a, b)
        for j in range(np.int64(math.ceil((lo - origin[c]) / h)),
                       np.int64(math.floor((hi - origin[c]) / h)) + 1):
            t = (origin[c] + j * h - a) / (b - a)
            if 0.0 < t < 1.0:
                ts.append(t)
    out = np.array(ts)
    out.sort()
    return out


@njit(nogil=True, cache=True)
def crossing_samples(T, N, origin, h, delta, nudge):
    """Points on each side of every voxel face a facet crosses along its dominant axis ``k``.

    Where a slanted facet crosses the plane ``x_k = origin_k + j h`` it can leave a sliver in
    the next voxel of a lattice column thinner than the scan conversion's cell, with no face
    sample: no element there, a hole in the surface that lines pass through.  Each such
    crossing segment is cut where it crosses the voxel faces of the other two axes (every voxel
    it passes gets a point, however short its piece there); along each piece, points at
    spacing ``<= delta`` (``t = (i + 1/2) / n`` of the piece), each taken twice, moved within
    the facet's plane by ``nudge`` along ``k`` to either side of the voxel face.
    Returns ``tri, P, bary`` (token samples, weighted like the edge samples)."""
    m = T.shape[0]
    seg = np.empty((2, 3))
    sb = np.empty((2, 3))
    total = 0
    for f in range(m):  # pass 1: count
        k = _dominant_axis(N, f)
        zlo = min(T[f, 0, k], T[f, 1, k], T[f, 2, k])
        zhi = max(T[f, 0, k], T[f, 1, k], T[f, 2, k])
        for j in range(np.int64(math.ceil((zlo - origin[k]) / h)),
                       np.int64(math.floor((zhi - origin[k]) / h)) + 1):
            if _crossing(T, f, k, origin[k] + j * h, seg, sb):
                L = math.sqrt((seg[1, 0] - seg[0, 0]) ** 2 + (seg[1, 1] - seg[0, 1]) ** 2
                              + (seg[1, 2] - seg[0, 2]) ** 2)
                ts = _cuts(seg, k, origin, h)
                for q in range(len(ts) - 1):
                    total += 2 * max(np.int64(math.ceil((ts[q + 1] - ts[q]) * L / delta)), 1)
    tri = np.empty(total, np.int64)
    P = np.empty((total, 3), np.float64)
    bary = np.empty((total, 3), np.float64)
    s = 0
    for f in range(m):  # pass 2: fill
        k = _dominant_axis(N, f)
        # the facet plane's direction of steepest rise along k, scaled to rise 1 along k
        g0, g1, g2 = -N[f, k] * N[f, 0], -N[f, k] * N[f, 1], -N[f, k] * N[f, 2]
        if k == 0:
            g0 += 1.0
        elif k == 1:
            g1 += 1.0
        else:
            g2 += 1.0
        gk = 1.0 - N[f, k] * N[f, k]
        if gk <= 1e-12:
            continue
        zlo = min(T[f, 0, k], T[f, 1, k], T[f, 2, k])
        zhi = max(T[f, 0, k], T[f, 1, k], T[f, 2, k])
        for j in range(np.int64(math.ceil((zlo - origin[k]) / h)),
                       np.int64(math.floor((zhi - origin[k]) / h)) + 1):
            if not _crossing(T, f, k, origin[k] + j * h, seg, sb):
                continue
            L = math.sqrt((seg[1, 0] - seg[0, 0]) ** 2 + (seg[1, 1] - seg[0, 1]) ** 2
                          + (seg[1, 2] - seg[0, 2]) ** 2)
            ts = _cuts(seg, k, origin, h)
            for q in range(len(ts) - 1):
                n = max(np.int64(math.ceil((ts[q + 1] - ts[q]) * L / delta)), 1)
                for i in range(n):
                    t = ts[q] + (i + 0.5) / n * (ts[q + 1] - ts[q])
                    for sign in (-1.0, 1.0):
                        a = sign * nudge / gk
                        for c in range(3):
                            P[s, c] = seg[0, c] + t * (seg[1, c] - seg[0, c])
                            bary[s, c] = sb[0, c] + t * (sb[1, c] - sb[0, c])
                        P[s, 0] += a * g0
                        P[s, 1] += a * g1
                        P[s, 2] += a * g2
                        tri[s] = f
                        s += 1
    return tri[:s], P[:s], bary[:s]


@njit(nogil=True, cache=True)
def edge_samples(T, n):
    """Points at ``t = (i + 1/2) / n`` along every edge, edge 0 of every triangle first, then
    edge 1, then edge 2 (the order of :func:`.voxelize.sample_edges`): ``tri, P, bary``."""
    m = T.shape[0]
    total = 0
    for f in range(m):
        total += n[f, 0] + n[f, 1] + n[f, 2]
    tri = np.empty(total, np.int64)
    P = np.empty((total, 3), np.float64)
    bary = np.zeros((total, 3), np.float64)
    s = 0
    for e in range(3):
        e1 = (e + 1) % 3
        for f in range(m):
            k = n[f, e]
            for i in range(k):
                t = (i + 0.5) / k
                tri[s] = f
                bary[s, e] = 1 - t
                bary[s, e1] = t
                for c in range(3):
                    P[s, c] = T[f, e, c] + t * (T[f, e1, c] - T[f, e, c])
                s += 1
    return tri, P, bary


@njit(nogil=True, cache=True)
def dedup(keys):
    """Distinct values of ``keys`` (int64, >= 0) by hashing, in first-seen order, and each
    key's index into them: ``first (u,)``, ``idx (n,)``.  O(n) for few distinct keys."""
    n = len(keys)
    size = 1 << 12
    table = np.full(size, -1, np.int64)  # slot -> index into first
    first = np.empty(max(16, n // 8), np.int64)
    idx = np.empty(n, np.int64)
    u = 0
    last_key, last_id = np.int64(-1), np.int64(-1)
    for s in range(n):
        k = keys[s]
        if k == last_key:
            idx[s] = last_id
            continue
        h = (k * np.int64(-7046029254386353131)) >> np.int64(17)
        slot = h & (size - 1)
        while True:
            j = table[slot]
            if j < 0:
                if u == len(first):
                    first2 = np.empty(2 * u, np.int64)
                    first2[:u] = first[:u]
                    first = first2
                first[u] = k
                table[slot] = u
                j = u
                u += 1
                break
            if first[j] == k:
                break
            slot = (slot + 1) & (size - 1)
        idx[s] = j
        last_key, last_id = k, j
        if 2 * u > size:  # grow and rehash
            size *= 4
            table = np.full(size, -1, np.int64)
            for q in range(u):
                h = (first[q] * np.int64(-7046029254386353131)) >> np.int64(17)
                slot = h & (size - 1)
                while table[slot] >= 0:
                    slot = (slot + 1) & (size - 1)
                table[slot] = q
    return first[:u].copy(), idx


@njit(nogil=True, cache=True)
def sample_boxes(T, tri, P, inv, ne):
    """Per element, the box of its samples and the box of its samples' facets: ``bmin, bmax,
    cmin, cmax`` (ne, 3) (``np.minimum.at`` / ``np.maximum.at`` over the samples)."""
    bmin = np.full((ne, 3), np.inf)
    bmax = np.full((ne, 3), -np.inf)
    cmin = np.full((ne, 3), np.inf)
    cmax = np.full((ne, 3), -np.inf)
    for s in range(len(tri)):
        e = inv[s]
        f = tri[s]
        for c in range(3):
            p = P[s, c]
            if p < bmin[e, c]:
                bmin[e, c] = p
            if p > bmax[e, c]:
                bmax[e, c] = p
            lo = min(T[f, 0, c], T[f, 1, c], T[f, 2, c])
            hi = max(T[f, 0, c], T[f, 1, c], T[f, 2, c])
            if lo < cmin[e, c]:
                cmin[e, c] = lo
            if hi > cmax[e, c]:
                cmax[e, c] = hi
    return bmin, bmax, cmin, cmax


@njit(nogil=True, cache=True)
def sample_keys(T, tri, P, origin, h, dims, shape, obin, S, nb):
    """Element key of every sample, ``(voxel key * S + shape) * nb + orientation bin``.

    The sample's voxel is that of ``P`` nudged by ``1e-6 h`` towards its facet's centroid
    (a sample on a voxel face goes to its own facet's side), clipped to the grid, as
    :func:`.voxelize._element_keys` computes it.
    """
    n = len(tri)
    ekey = np.empty(n, np.int64)
    step = 1e-6 * h
    q = np.empty(3, np.int64)
    d = np.empty(3, np.float64)
    for s in range(n):
        f = tri[s]
        for c in range(3):
            centroid = (T[f, 0, c] + T[f, 1, c] + T[f, 2, c]) / 3.0
            d[c] = centroid - P[s, c]
        norm = max(math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), 1e-300)
        for c in range(3):
            x = P[s, c] + step * (d[c] / norm)
            v = np.int64(math.floor((x - origin[c]) / h))
            q[c] = min(max(v, 0), dims[c] - 1)
        vkey = (q[0] * dims[1] + q[1]) * dims[2] + q[2]
        ekey[s] = (vkey * S + shape[f]) * nb + obin[f]
    return ekey


@njit(nogil=True, cache=True)
def element_sums(inv, tri, w, P, N, rho_s, E_s, ne):
    """Per element, the sums over its samples of ``w``, ``w P``, ``w N[tri]``, ``w rho_s`` and
    ``w E_s``, in sample order (``np.bincount(inv, weights=...)`` of each column)."""
    area = np.zeros(ne)
    pw = np.zeros((ne, 3))
    nw = np.zeros((ne, 3))
    rw = np.zeros((ne, 3))
    Ew = np.zeros((ne, 3))
    for s in range(len(inv)):
        e, f, ws = inv[s], tri[s], w[s]
        area[e] += ws
        for c in range(3):
            pw[e, c] += ws * P[s, c]
            nw[e, c] += ws * N[f, c]
            rw[e, c] += ws * rho_s[s, c]
            Ew[e, c] += ws * E_s[s, c]
    return area, pw, nw, rw, Ew
