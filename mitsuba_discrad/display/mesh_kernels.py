"""Kernels of the display meshes: the crease-restricted corner normals of
:func:`.transfer._corner_normals`, the longest edges of :func:`.subdivide._longest`, face normals
and areas (compiled), and the distinct rows of :func:`unique_rows` (numpy).

For every face corner, the sum of the area-weighted normals of the faces incident to its vertex
whose normal is within the crease angle of the corner's face, and how many there are.  The
numpy code this replaces made one vectorised pass per rank of incident face (sorting the
corners by vertex first); on a 1.1M-face mesh that took ~8 s (``benchmarks/bigscene.py``, 2
shared cores), this loop well under a second.  Floating point follows the numpy code operation
by operation (``einsum("ij,ij->i")`` sums three products as ``(x0 y0 + x2 y2) + x1 y1`` on this
build, ``np.linalg.norm`` in order), so that the results are bit-identical
(``tests/test_voxel_kernels.py``).  Compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(nogil=True, cache=True)
def corner_normals(v, N, wN, vn, cos_min):
    """Per corner ``c`` (of face ``c // 3``, at vertex ``v[c]``): the normalised sum ``CN``
    (3 m, 3) of ``wN[g]`` over the faces ``g`` incident to ``v[c]`` with
    ``N[g] . N[c // 3] >= cos_min`` (in corner order; the face's own normal where the sum
    vanishes) and ``smooth`` (3 m,) bool: every incident face is within, ``CN`` is then the
    vertex normal ``vn[v[c]]``."""
    nc = len(v)
    n_vertices = len(vn)
    val = np.zeros(n_vertices, np.int64)
    for c in range(nc):
        val[v[c]] += 1
    first = np.empty(n_vertices + 1, np.int64)
    first[0] = 0
    for i in range(n_vertices):
        first[i + 1] = first[i] + val[i]
    fill = first[:-1].copy()
    order = np.empty(nc, np.int64)  # corners sorted by vertex (stable)
    for c in range(nc):
        order[fill[v[c]]] = c
        fill[v[c]] += 1
    acc = np.zeros((nc, 3))
    nclose = np.zeros(nc, np.int64)
    count = np.empty(nc, np.int64)
    for c in range(nc):
        f = c // 3
        u = v[c]
        count[c] = val[u]
        for t in range(first[u], first[u + 1]):
            g = order[t] // 3
            dot = (N[g, 0] * N[f, 0] + N[g, 2] * N[f, 2]) + N[g, 1] * N[f, 1]
            if dot >= cos_min:
                acc[c, 0] += wN[g, 0]
                acc[c, 1] += wN[g, 1]
                acc[c, 2] += wN[g, 2]
                nclose[c] += 1
    CN = np.empty((nc, 3))
    smooth = nclose == count
    for c in range(nc):
        if smooth[c]:
            CN[c] = vn[v[c]]
            continue
        a0, a1, a2 = acc[c, 0], acc[c, 1], acc[c, 2]
        nrm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if nrm > 1e-300:
            d = max(nrm, 1e-300)
            CN[c, 0], CN[c, 1], CN[c, 2] = a0 / d, a1 / d, a2 / d
        else:
            CN[c] = N[c // 3]
    return CN, smooth


def unique_rows(q):
    """``np.unique(q, axis=0, return_index=True, return_inverse=True)[1:]`` of an (n, 3) array,
    by a stable lexsort (the same order and first indices, rows compared by value; ~2x faster
    than numpy's sort of a structured view): ``first (u,)`` and ``inv (n,)`` int64."""
    order = np.lexsort((q[:, 2], q[:, 1], q[:, 0]))
    S = q[order]
    new = np.ones(len(q), bool)
    new[1:] = (S[1:] != S[:-1]).any(axis=1)
    inv = np.empty(len(q), np.int64)
    inv[order] = np.cumsum(new) - 1
    return order[new], inv


@njit(nogil=True, cache=True)
def longest_edges(V, F):
    """Longest edge length of each triangle ``V[F]``, (m,) (edges ``v1 - v0, v2 - v1,
    v0 - v2``; the squared lengths summed as numpy's ``einsum("mc,mc->m")`` sums them)."""
    m = F.shape[0]
    out = np.empty(m)
    for f in range(m):
        best = 0.0
        for e in range(3):
            i, j = F[f, e], F[f, (e + 1) % 3]
            d0, d1, d2 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
            l2 = (d0 * d0 + d2 * d2) + d1 * d1  # einsum's order on this build
            if e == 0 or l2 > best:
                best = l2
        out[f] = math.sqrt(best)
    return out


@njit(nogil=True, cache=True)
def normals_areas(V, F):
    """Unit normals (m, 3) and areas (m,) of triangles ``V[F]``, as ``np.cross`` of
    ``(v1 - v0, v2 - v0)`` and ``np.linalg.norm`` compute them."""
    m = F.shape[0]
    N = np.empty((m, 3))
    A = np.empty(m)
    for f in range(m):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        a0, a1, a2 = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]
        b0, b1, b2 = V[i2, 0] - V[i0, 0], V[i2, 1] - V[i0, 1], V[i2, 2] - V[i0, 2]
        c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        n = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        d = max(n, 1e-300)
        N[f, 0], N[f, 1], N[f, 2] = c0 / d, c1 / d, c2 / d
        A[f] = 0.5 * n
    return N, A


@njit(nogil=True, cache=True)
def _mix(x):
    """The splitmix64 finaliser (every input bit reaches every output bit)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(nogil=True, cache=True)
def distinct_points(P, N, G):
    """The distinct rows of ``(P (k, 3), N (k, 3), G (k,))``, compared bit for bit (a hash
    table): ``first (u,)`` the first row of each in order of first occurrence, ``inv (k,)`` the
    distinct row of every row.  A query that is a pure function of the rows needs evaluating at
    ``first`` only (the control points of neighbouring triangles coincide)."""
    k = P.shape[0]
    size = 1
    while size < 2 * k:
        size *= 2
    table = np.full(size, -1, np.int64)
    Pb, Nb = P.view(np.int64), N.view(np.int64)
    first = np.empty(k, np.int64)
    inv = np.empty(k, np.int64)
    u = 0
    for i in range(k):
        h = _mix(np.uint64(G[i]))
        for c in range(3):
            h = _mix(h ^ np.uint64(Pb[i, c]))
            h = _mix(h ^ np.uint64(Nb[i, c]))
        s = np.int64(h & np.uint64(size - 1))
        while True:
            j = table[s]
            if j < 0:
                table[s] = u
                first[u] = i
                inv[i] = u
                u += 1
                break
            r = first[j]
            if (G[r] == G[i] and Pb[r, 0] == Pb[i, 0] and Pb[r, 1] == Pb[i, 1]
                    and Pb[r, 2] == Pb[i, 2] and Nb[r, 0] == Nb[i, 0] and Nb[r, 1] == Nb[i, 1]
                    and Nb[r, 2] == Nb[i, 2]):
                inv[i] = j
                break
            s = (s + 1) & (size - 1)
    return first[:u].copy(), inv


@njit(nogil=True, cache=True)
def lattice_points(V, F, B):
    """Control points ``(m, P, 3)`` of triangles ``V[F]`` at barycentrics ``B (P, 3)``, summed
    as numpy's ``einsum("pk,mkc->mpc", B, V[F])`` sums them (from 0, k = 0, 1, 2)."""
    m, P = F.shape[0], B.shape[0]
    out = np.empty((m, P, 3))
    for f in range(m):
        for p in range(P):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += B[p, k] * V[F[f, k], c]
                out[f, p, c] = acc
    return out


@njit(nogil=True, cache=True)
def interpolation_distance(colors, B, corners):
    """Per triangle, the largest colour distance between the colours at its control points
    ``colors (m, P, 3)`` and their linear interpolation from the corners (control points
    ``corners``, barycentrics ``B``): :func:`.subdivide.split_decision`'s ``"interpolation"``
    ``d``, operation by operation as its numpy code (``einsum``, ``mean``, ``norm``, ``max``)."""
    m, P = colors.shape[0], colors.shape[1]
    d = np.empty(m)
    D = np.empty(3)
    for f in range(m):
        best = 0.0
        for p in range(P):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += B[p, k] * colors[f, corners[k], c]
                D[c] = colors[f, p, c] - acc
            mu = ((D[0] + D[1]) + D[2]) / 3.0
            x0, x1, x2 = D[0] - mu, D[1] - mu, D[2] - mu
            v = abs(mu) + math.sqrt((x0 * x0 + x1 * x1) + x2 * x2)
            if p == 0 or v > best or v != v:
                best = v
            if best != best:
                break
        d[f] = best
    return d
