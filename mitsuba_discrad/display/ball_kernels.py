"""Compiled ball queries of the display: the transfer's kernel average over the elements in a ball
(:mod:`.point_radiance`) and the caustic map's ``K``-th nearest photon and kernel sum
(:mod:`.caustic_map`), over a uniform grid of points.

The grid (:class:`BallGrid`): the points of several groups (a group is one (shape, side) pair, or
all the points) are binned into cubic cells of size ``c``, each group over its own bounding box
(``n_g`` cells per axis, corner ``o_g``), and sorted by group and cell; a table of cell starts then
gives the points of any cell, and the cells ``i_z = a .. b`` of one ``(g, i_x, i_y)`` column are
one contiguous run.  A group's box is thin where its shape is flat (a wall is one cell thick), so
the table stays about as long as the point list; where it would not (a huge box of tiny cells),
the cell size is doubled until it does.

* :func:`ball_average`: a ball of radius ``R`` around ``x`` meets the columns
  ``floor((x - R - o_g) / c) .. floor((x + R - o_g) / c)``; the exact test ``|x - p|^2 < R^2``
  keeps the points inside (floor and the rounding of ``x - R`` are monotone: no point inside is
  missed; a point on the sphere has zero weight either way).
* :func:`photon_kernel`: the cells around ``x`` are walked shell by shell (Chebyshev distance
  ``s`` in cells), collecting the points within ``R_max``; after shell ``s`` every point closer
  than the walked box's nearest face is found, so the walk stops as soon as ``K`` of them are,
  or the box holds the ball of ``R_max``; the ``K``-th smallest distance is then exact
  (quickselect), and the kernel sum runs over the collected points.  A query in a dense cell
  walks a finer grid instead (:func:`.caustic_map._grids`), so a bright focus costs a few
  ``K`` points a query, not every photon within ``R_max``.

The kernels are loops over the query points, compiled with numba (``nogil``: :func:`run_chunks`
runs chunks of queries on several threads).  They compute what the numpy / ``cKDTree`` code they
replace computed, each point inside the ball counted once; only the order of the sums differs
(the results agree to ~1e-15 relative, the kernel radii exactly, see ``tests/test_transfer.py``
and ``tests/test_caustic_map.py``).  Measured CPU time, old and new code in one process (2 cores
shared with other jobs, load ~8), replaying the queries of one ``display_meshes`` call:
:meth:`.point_radiance.ElementIndex.radiance_at` over the 91 queries of the Cornell box's
display meshes (193k points) 0.74-0.88 s -> 0.10-0.13 s, the caustic map over the 23 queries of
``cornell-box-specular`` (200k points, 143k photons, built and queried) 4.4-5.6 s -> 0.87 s.
The first compilation (no cache) took ~1 s for :func:`ball_average` and ~14 s for
:func:`photon_kernel` on that busy machine (compiled on first use and cached on disk,
``cache=True``, numba's ``__pycache__`` next to this file; loading the cache takes well under a
second).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

_CHUNK = 2048  # queries per thread, below which one thread runs them all


class BallGrid:
    """Points of ``groups`` binned in cubic cells of size ``cell``, per group over the group's
    own bounding box, sorted by group, then cell.

    Parameters
    ----------
    p : (n, 3) float64
        Point positions.
    group : (n,) int
        Group of each point, ``0 .. n_groups - 1``.
    n_groups : int
    cell : float
        Cell size (> 0); doubled while the cell tables would hold more than
        ``max(4 n, 2^20)`` cells.

    Attributes
    ----------
    order : (n,) int64
        The points' indices in cell order (``p[order]`` is ``self.p``).
    p : (n, 3) float64
        Sorted positions.
    origin : (g, 3) float64, dims : (g, 3) int64, base : (g,) int64
        Per group: the grid's corner, its cells per axis and the group's first cell.
    start : (cells + 1,) int64
        Sorted points ``start[c] .. start[c + 1]`` lie in cell ``c``, numbered
        ``base[g] + (i_x dims[g, 1] + i_y) dims[g, 2] + i_z``.
    cell : float
    """

    def __init__(self, p, group, n_groups: int, cell: float):
        p = np.asarray(p, np.float64).reshape(-1, 3)
        group = np.asarray(group, np.int64).ravel()
        n_groups = max(int(n_groups), 1)
        lo = np.full((n_groups, 3), np.inf)
        hi = np.full((n_groups, 3), -np.inf)
        np.minimum.at(lo, group, p)
        np.maximum.at(hi, group, p)
        empty = ~np.isfinite(lo[:, 0])
        lo[empty] = hi[empty] = 0.0
        cell = float(cell)
        limit = max(4 * len(p), 1 << 20)
        while True:
            dims_f = np.floor((hi - lo) / cell) + 1.0
            if float(np.prod(dims_f, axis=1).sum()) <= limit:
                break
            cell *= 2.0
        dims = dims_f.astype(np.int64)
        size = np.prod(dims, axis=1)
        self.cell = cell
        self.origin = lo
        self.dims = dims
        self.base = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
        ijk = np.minimum(np.floor((p - lo[group]) / cell).astype(np.int64), dims[group] - 1)
        d = dims[group]
        key = self.base[group] + (ijk[:, 0] * d[:, 1] + ijk[:, 1]) * d[:, 2] + ijk[:, 2]
        self.order = np.argsort(key, kind="stable").astype(np.int64)
        count = np.bincount(key, minlength=int(size.sum()))
        self.start = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
        self.p = np.ascontiguousarray(p[self.order])

    def sorted(self, a) -> np.ndarray:
        """Per-point array ``a`` in the grid's order (C-contiguous)."""
        return np.ascontiguousarray(np.asarray(a)[self.order])


_WORKERS = min(os.cpu_count() or 1, 8)
_POOL: list[ThreadPoolExecutor] = []


def run_chunks(kernel, k: int, *args) -> None:
    """``kernel(a, b, *args)`` over the query rows ``a:b`` of ``0 .. k``, split over threads
    (one pool, started on first use) when there are at least :data:`_CHUNK` rows per thread
    (the kernels release the GIL and write disjoint rows of their outputs)."""
    workers = min(_WORKERS, k // _CHUNK)
    if workers <= 1:
        kernel(0, k, *args)
        return
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(_WORKERS, thread_name_prefix="discrad-ball"))
    step = -(-k // workers)
    futures = [_POOL[0].submit(kernel, a, min(a + step, k), *args) for a in range(0, k, step)]
    for f in futures:
        f.result()


@njit(nogil=True, cache=True)
def _span(x, R, o, c, n):
    """First and last cell of one axis that the interval ``[x - R, x + R]`` meets (may be
    empty: last < first, also for a non-finite ``x``)."""
    a = math.floor((x - R - o) / c)
    b = math.floor((x + R - o) / c)
    if not (a < n and b >= 0):
        return np.int64(1), np.int64(0)
    return np.int64(max(a, 0.0)), np.int64(min(b, n - 1.0))


@njit(nogil=True, cache=True)
def _ball_sum(x0, x1, x2, q0, q1, q2, g, R, origin, dims, base, start, cell, p, n, area,
              order, L, min_cos, acc):
    """Kernel sums around one point over the points of group ``g`` within ``R``: ``acc[:c]``
    the weighted values, returns the weight sum.  ``min_cos`` < -1: no normal test."""
    c = L.shape[1]
    for j in range(c):
        acc[j] = 0.0
    den = 0.0
    R2 = R * R
    ax, bx = _span(x0, R, origin[g, 0], cell, dims[g, 0])
    ay, by = _span(x1, R, origin[g, 1], cell, dims[g, 1])
    az, bz = _span(x2, R, origin[g, 2], cell, dims[g, 2])
    if bx < ax or by < ay or bz < az:
        return den
    test = min_cos >= -1.0
    ny, nz = dims[g, 1], dims[g, 2]
    for ix in range(ax, bx + 1):
        for iy in range(ay, by + 1):
            col = base[g] + (ix * ny + iy) * nz
            for e in range(start[col + az], start[col + bz + 1]):
                d0 = p[e, 0] - x0
                d1 = p[e, 1] - x1
                d2 = p[e, 2] - x2
                r2 = d0 * d0 + d1 * d1 + d2 * d2
                if not r2 < R2:
                    continue
                if test and not (n[e, 0] * q0 + n[e, 2] * q2) + n[e, 1] * q1 > min_cos:
                    continue
                t = 1.0 - r2 / R2
                w = area[e] * (t * t)
                den += w
                o = order[e]
                for j in range(c):
                    acc[j] += w * L[o, j]
    return den


@njit(nogil=True, cache=True)
def ball_average(a, b, P, Nq, G, radii, origin, dims, base, start, cell, p, n, area, order, L,
                 min_cos, out, found):
    """The kernel average of ``L`` around the query points ``a:b``, radius grown over
    ``radii`` while no weight is found (:mod:`.point_radiance`).

    ``G`` is each query's group (< 0: none), ``p, n, area`` the grid-sorted points, ``L`` the
    values in the points' own order (``order``: the grid's sorted indices).  Writes
    ``out[i]`` and ``found[i]`` (False: no weight within the largest radius, ``out`` row
    untouched).
    """
    c = L.shape[1]
    acc = np.empty(c)
    for i in range(a, b):
        found[i] = False
        g = G[i]
        if g < 0:
            continue
        for R in radii:
            den = _ball_sum(P[i, 0], P[i, 1], P[i, 2], Nq[i, 0], Nq[i, 1], Nq[i, 2], g, R,
                            origin, dims, base, start, cell, p, n, area, order, L, min_cos,
                            acc)
            if den > 0:
                for j in range(c):
                    out[i, j] = acc[j] / den
                found[i] = True
                break


@njit(nogil=True, cache=True)
def _select(d, m, k):
    """The ``k``-th smallest (0-based) of ``d[:m]``, partially reordering ``d`` in place
    (quickselect, median-of-three pivots)."""
    lo, hi = 0, m - 1
    while hi > lo:
        mid = (lo + hi) // 2
        a, b, c = d[lo], d[mid], d[hi]
        pv = max(min(a, b), min(max(a, b), c))
        i, j = lo, hi
        while i <= j:
            while d[i] < pv:
                i += 1
            while d[j] > pv:
                j -= 1
            if i <= j:
                d[i], d[j] = d[j], d[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return d[k]
    return d[k]


@njit(nogil=True, cache=True)
def _collect(e0, e1, x0, x1, x2, p, R2max, d2, idx, m):
    """Append the points ``e0:e1`` within ``R_max`` of ``x`` (squared distance, index) to
    ``d2, idx`` from ``m`` on; returns the new count."""
    for e in range(e0, e1):
        u0 = p[e, 0] - x0
        u1 = p[e, 1] - x1
        u2 = p[e, 2] - x2
        r2 = u0 * u0 + u1 * u1 + u2 * u2
        if r2 < R2max:
            d2[m] = r2
            idx[m] = e
            m += 1
    return m


@njit(nogil=True, cache=True)
def _covered(x, o, c, i, s, n):
    """Distance from ``x`` to the nearer face of the cells ``i - s .. i + s`` of one axis
    (infinite on a side where those reach the grid's end: no point lies beyond), less a
    1e-9 cell margin for rounding."""
    lo = np.inf if i - s <= 0 else x - (o + (i - s) * c)
    hi = np.inf if i + s >= n - 1 else (o + (i + s + 1) * c) - x
    return min(lo, hi) - 1e-9 * c


@njit(nogil=True, cache=True)
def _nearest_shells(x0, x1, x2, g, K, R_max, origin, dims, base, start, cell, p, d2, idx,
                    scratch):
    """Collect the points of group ``g`` around ``x`` into ``d2, idx`` (squared distances below
    ``R_max^2`` and indices), shell of cells by shell, until either the ``K`` nearest are
    certainly among them or every point within ``R_max`` is.  Returns the count and the
    ``K``-th smallest squared distance (``inf``: fewer than ``K`` within ``R_max``; ``scratch``
    holds the selection's copy)."""
    R2max = R_max * R_max
    nx, ny, nz = dims[g, 0], dims[g, 1], dims[g, 2]
    o0, o1, o2 = origin[g, 0], origin[g, 1], origin[g, 2]
    s_max = np.int64(math.ceil(R_max / cell)) + 2
    f0 = math.floor((x0 - o0) / cell)
    f1 = math.floor((x1 - o1) / cell)
    f2 = math.floor((x2 - o2) / cell)
    m = 0
    # farther than R_max from the group's box (or not finite): no point within R_max
    if not (-s_max <= f0 < nx + s_max and -s_max <= f1 < ny + s_max
            and -s_max <= f2 < nz + s_max):
        return m, np.inf
    cx, cy, cz = np.int64(f0), np.int64(f1), np.int64(f2)
    for s in range(s_max + 1):
        for ix in range(max(cx - s, 0), min(cx + s, nx - 1) + 1):
            for iy in range(max(cy - s, 0), min(cy + s, ny - 1) + 1):
                col = base[g] + (ix * ny + iy) * nz
                if abs(ix - cx) == s or abs(iy - cy) == s:  # the whole column of the shell
                    z0, z1 = max(cz - s, 0), min(cz + s, nz - 1)
                    if z0 <= z1:
                        m = _collect(start[col + z0], start[col + z1 + 1], x0, x1, x2, p,
                                     R2max, d2, idx, m)
                else:  # its two end cells
                    if 0 <= cz - s < nz:
                        m = _collect(start[col + cz - s], start[col + cz - s + 1], x0, x1,
                                     x2, p, R2max, d2, idx, m)
                    if s > 0 and 0 <= cz + s < nz:
                        m = _collect(start[col + cz + s], start[col + cz + s + 1], x0, x1,
                                     x2, p, R2max, d2, idx, m)
        r = min(_covered(x0, o0, cell, cx, s, nx), _covered(x1, o1, cell, cy, s, ny),
                _covered(x2, o2, cell, cz, s, nz))
        if r >= R_max:
            break
        if m >= K and r > 0:
            r2 = r * r
            inside = 0
            for j in range(m):
                if d2[j] < r2:
                    inside += 1
            if inside >= K:
                break
    if m < K:
        return m, np.inf
    scratch[:m] = d2[:m]
    return m, _select(scratch, m, K - 1)


@njit(nogil=True, cache=True)
def _cell_count(x0, x1, x2, g, origin, dims, base, start, cell):
    """Number of points in the cell of group ``g`` holding ``x`` (0 outside the grid)."""
    f0 = math.floor((x0 - origin[g, 0]) / cell)
    f1 = math.floor((x1 - origin[g, 1]) / cell)
    f2 = math.floor((x2 - origin[g, 2]) / cell)
    if not (0 <= f0 < dims[g, 0] and 0 <= f1 < dims[g, 1] and 0 <= f2 < dims[g, 2]):
        return 0
    c = base[g] + (np.int64(f0) * dims[g, 1] + np.int64(f1)) * dims[g, 2] + np.int64(f2)
    return start[c + 1] - start[c]


@njit(nogil=True, cache=True)
def photon_kernel(a, b, P, Nq, G, K, R_max, coarse, fine, dense, min_cos, out, radius, cap):
    """The caustic map's estimate at the query points ``a:b`` (:mod:`.caustic_map`): ``R`` the
    distance to the ``K``-th nearest photon of the query's group ``G[i]`` when it is below
    ``R_max`` (else ``R_max``), then the biweight sum of the photons within ``R`` whose normal
    passes ``n . n_x > min_cos``.

    ``coarse`` and ``fine`` are grids ``(origin, dims, base, start, cell, p, n, flux)``; a query
    whose coarse cell holds more than ``dense`` photons searches the fine one (it holds every
    photon within ``R_max`` of such points).  Writes ``out[i]`` (3) and ``radius[i]``; ``cap``
    is the largest group's size (the scratch of the photons found)."""
    d2 = np.empty(max(cap, 1))
    scratch = np.empty(max(cap, 1))
    idx = np.empty(max(cap, 1), np.int64)
    for i in range(a, b):
        radius[i] = R_max
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
        g = G[i]
        if g < 0:
            continue
        x0, x1, x2 = P[i, 0], P[i, 1], P[i, 2]
        grid = coarse
        if _cell_count(x0, x1, x2, g, coarse[0], coarse[1], coarse[2], coarse[3],
                       coarse[4]) > dense:
            grid = fine
        origin, dims, base, start, cell, p, n, flux = grid
        m, dK = _nearest_shells(x0, x1, x2, g, K, R_max, origin, dims, base, start, cell, p,
                                d2, idx, scratch)
        R = R_max if dK == np.inf else math.sqrt(dK)
        R = max(R, 1e-12 * R_max)
        radius[i] = R
        R2 = R * R
        s = 3.0 / (math.pi * R2)
        q0, q1, q2 = Nq[i, 0], Nq[i, 1], Nq[i, 2]
        for j in range(m):
            t = 1.0 - d2[j] / R2
            if not t > 0.0:
                continue
            e = idx[j]
            if not (n[e, 0] * q0 + n[e, 2] * q2) + n[e, 1] * q1 > min_cos:
                continue
            w = s * (t * t) / math.pi
            out[i, 0] += w * flux[e, 0]
            out[i, 1] += w * flux[e, 1]
            out[i, 2] += w * flux[e, 2]
