"""Compiled kernels of the discrete-lines transport (:mod:`.lines`): one direction's line
entries, their sort along the lines and the neighbour search (the accumulation into ``A``:
:mod:`.assembly_kernels`).

Each step is a loop over the entries of one direction, compiled with numba.  Why numba (a
dependency of its own, next to Dr.Jit): the set-up is a sort of each direction's entries by
``(line, t)`` followed by a walk of variable length along each line with early exits (the guards
of :func:`find_sources`); Dr.Jit has no sort and would evaluate every guard for every step of the
walk, while numba runs the loops as written, on the CPU, releasing the GIL so that
:func:`.lines.build` can run directions on several threads.  Measured in one run (2 shared
cores, best of two; the sweeps of the same solve in brackets): the Cornell box at resolution
64 (27.5k elements, 339 half directions) took 4.99 s with the numpy set-up this replaces (a
vectorised pass per direction, ``lexsort``, a masked walk of ``max_skip`` steps, scipy's
duplicate summation), 0.51 s with these kernels (0.16 s); at resolution 96 7.2 s, 1.9 s
(0.54 s).  :func:`entries` in two passes (issue 14) then took 0.25 s of CPU over the 339
directions where the one-pass version, which grew its arrays inside the loop, took 0.55 s, and
the whole set-up 0.79 s of CPU where it took 1.20 s (best of 6, alternating, in one process,
on a loaded machine).  Then (issue 14, later): the bounds of :func:`entries` over ``(3, n)``
arrays times ``1 / s`` (:func:`_bounds`), one pass with a proven bound on each element's
candidates in place of the counting pass, and :func:`.assembly_kernels.coalesce` writing in
place: ``lines.build`` on the Cornell box took 0.340 s best / 0.368 s median on 2 threads
where it took 0.392 / 0.469 s, 0.595 / 0.642 s where 0.645 / 0.804 s on one; on the room
0.214 / 0.222 s where 0.228 / 0.284 s (8 alternating runs each, one process, ``A``
identical).

Floating point follows the numpy code this replaces, operation by operation, so that every
``t``, every guard and every weight is bit-identical to it (numba does not contract ``a * b + c``
into a fused multiply-add without ``fastmath``).  The dot products ``t`` depends on
(``n . omega``, ``n . u``, ``n . v``, ``n . p``) are computed by numpy, per element, by the
caller (:mod:`.lines`), as BLAS and ``einsum`` computed them per entry; the box's projection,
which only bounds the candidate lattice points of the exact test (widened by 1e-9 cell), is
computed here; the tangent-plane guard's dot product (per entry pair) follows numpy's
``einsum`` order for three terms on this build, ``(x0 y0 + x2 y2) + x1 y1`` (the one difference
left, the order of one pair's sums in ``A``: :mod:`.assembly_kernels`).

The kernels are compiled on first use and cached on disk (``cache=True``: numba's
``__pycache__`` next to this file, or its user cache when that is read-only); the first
compilation takes ~10-25 s, loading the cache well under a second.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_OFF = 1 << 31  # line key: (qu + off) * 2^32 + (qv + off)


@njit(nogil=True, cache=True)
def _bounds(cT, hT, u, v, s, shift0, shift1):
    """The candidate lattice points of every element: ``B[0] .. B[1]`` x ``B[2] .. B[3]``
    (4, n) float64, those inside the projection of its box (widened by 1e-9 cell).

    ``cT, hT`` (3, n) are the boxes' centres and half extents, one row per axis: a loop that
    reads them so and multiplies by ``1 / s`` took 0.43x the time of one that read ``(n, 3)``
    rows and divided by ``s`` (the bounds only select the candidates of the exact test, with
    a margin of 1e-9 cell against rounding)."""
    n = cT.shape[1]
    B = np.empty((4, n))
    si = 1.0 / s
    u0, u1, u2, v0, v1, v2 = u[0], u[1], u[2], v[0], v[1], v[2]
    a0, a1, a2, b0, b1, b2 = abs(u0), abs(u1), abs(u2), abs(v0), abs(v1), abs(v2)
    cx, cy, cz, hx, hy, hz = cT[0], cT[1], cT[2], hT[0], hT[1], hT[2]
    for i in range(n):
        cu = (cx[i] * u0 + cy[i] * u1 + cz[i] * u2 - shift0) * si
        cv = (cx[i] * v0 + cy[i] * v1 + cz[i] * v2 - shift1) * si
        ru = (hx[i] * a0 + hy[i] * a1 + hz[i] * a2) * si
        rv = (hx[i] * b0 + hy[i] * b1 + hz[i] * b2) * si
        B[0, i] = np.ceil(cu - ru - 1e-9)
        B[1, i] = np.floor(cu + ru + 1e-9)
        B[2, i] = np.ceil(cv - rv - 1e-9)
        B[3, i] = np.floor(cv + rv + 1e-9)
    return B


@njit(nogil=True, cache=True)
def _inside_rim(rim, r0, r1, x0, x1, x2):
    """Whether ``x`` is inside one of the rim facets ``r0 <= f < r1`` (:mod:`..voxels.rims`:
    all three of its edge functions ``m . x >= o - tau``)."""
    for f in range(r0, r1):
        if ((x0 * rim[f, 0, 0] + x1 * rim[f, 0, 1] + x2 * rim[f, 0, 2] >= rim[f, 0, 3])
                and (x0 * rim[f, 1, 0] + x1 * rim[f, 1, 1] + x2 * rim[f, 1, 2] >= rim[f, 1, 3])
                and (x0 * rim[f, 2, 0] + x1 * rim[f, 2, 1] + x2 * rim[f, 2, 2] >= rim[f, 2, 3])):
            return True
    return False


@njit(nogil=True, cache=True)
def entries(ndw, nu_, nv_, np_, cT, hT, box_min, box_max, rim_start, rim, omega, u, v, s,
            shift0, shift1, tol, per=-1):
    """Every (element, line) pair whose centre ray meets the element's box, in element order,
    then lattice ``qu``, then ``qv`` (the order of the numpy code).

    ``ndw, nu_, nv_`` are ``n . omega, n . u, n . v`` and ``np_ = n . p`` per element; ``cT``,
    ``hT`` (3, n) the centre and half-extent of each element's box.  The candidate lattice points
    are those inside the box's projection (widened by 1e-9 cell, :func:`_bounds`); each is then
    tested exactly, and a hit in the box of an element with rim facets (``rim_start``, ``rim``:
    :mod:`..voxels.rims`) must also lie inside one of them (:func:`_inside_rim`; a second
    pass over that element's hits, which leaves the box test's loop as it was).  The output
    arrays are allocated once (growing them inside the loop made numba count references to
    them for every element: 1.5x the time), for ``per`` candidates an element
    (:func:`candidates_bound`), or, with ``per < 0``, for the candidates counted by a first
    pass over the elements (which took 38% of this kernel's time).  Returns ``e, qu, qv, t``
    and whether every element fitted (``per`` too small: call again with ``per = -1``).
    """
    n = len(ndw)
    B = _bounds(cT, hT, u, v, s, shift0, shift1)
    if per >= 0:
        cap = n * per
    else:
        cap = 0
        for i in range(n):
            if abs(ndw[i]) > 1e-7:
                cap += (max(np.int64(B[1, i]) - np.int64(B[0, i]) + 1, 0)
                        * max(np.int64(B[3, i]) - np.int64(B[2, i]) + 1, 0))
    e = np.empty(cap, np.int64)
    qu = np.empty(cap, np.int64)
    qv = np.empty(cap, np.int64)
    t = np.empty(cap, np.float64)
    k = 0
    u_0, u_1, u_2 = u[0], u[1], u[2]
    v_0, v_1, v_2 = v[0], v[1], v[2]
    w0, w1, w2 = omega[0], omega[1], omega[2]
    flat_tol = 2 * tol
    for i in range(n):
        di = ndw[i]
        if not abs(di) > 1e-7:
            continue
        u0, u1 = np.int64(B[0, i]), np.int64(B[1, i])
        v0, v1 = np.int64(B[2, i]), np.int64(B[3, i])
        if u1 < u0 or v1 < v0:
            continue
        if k + (u1 - u0 + 1) * (v1 - v0 + 1) > cap:
            return e[:0], qu[:0], qv[:0], t[:0], False
        pi, nui, nvi = np_[i], nu_[i], nv_[i]
        # the box test of the numpy code: x >= min - tol and (x < max - tol, or x <= max + tol
        # on a flat axis), each bound computed as there
        lo0, lo1, lo2 = box_min[i, 0] - tol, box_min[i, 1] - tol, box_min[i, 2] - tol
        g0, g1, g2 = box_max[i, 0], box_max[i, 1], box_max[i, 2]
        f0 = g0 - box_min[i, 0] <= flat_tol
        f1 = g1 - box_min[i, 1] <= flat_tol
        f2 = g2 - box_min[i, 2] <= flat_tol
        gm0, gm1, gm2 = g0 - tol, g1 - tol, g2 - tol
        gp0, gp1, gp2 = g0 + tol, g1 + tol, g2 + tol
        k0 = k
        for a_q in range(u0, u1 + 1):
            a = s * np.float64(a_q) + shift0
            pa = pi - a * nui
            au, av, aw = a * u_0, a * u_1, a * u_2
            for b_q in range(v0, v1 + 1):
                b = s * np.float64(b_q) + shift1
                tt = (pa - b * nvi) / di
                x0 = au + b * v_0 + tt * w0
                x1 = av + b * v_1 + tt * w1
                x2 = aw + b * v_2 + tt * w2
                ok = ((x0 >= lo0) & ((x0 < gm0) | (f0 & (x0 <= gp0)))
                      & (x1 >= lo1) & ((x1 < gm1) | (f1 & (x1 <= gp1)))
                      & (x2 >= lo2) & ((x2 < gm2) | (f2 & (x2 <= gp2))))
                e[k] = i  # written always, kept when inside (no unpredictable branch)
                qu[k] = a_q
                qv[k] = b_q
                t[k] = tt
                k += np.int64(ok)
        r0, r1 = rim_start[i], rim_start[i + 1]
        if r1 > r0:  # rim facets: keep the hits inside one (x recomputed as above)
            k1, k = k, k0
            for j in range(k0, k1):
                a = s * np.float64(qu[j]) + shift0
                b = s * np.float64(qv[j]) + shift1
                tt = t[j]
                x0 = a * u_0 + b * v_0 + tt * w0
                x1 = a * u_1 + b * v_1 + tt * w1
                x2 = a * u_2 + b * v_2 + tt * w2
                if _inside_rim(rim, r0, r1, x0, x1, x2):
                    qu[k], qv[k], t[k] = qu[j], qv[j], tt
                    k += 1
    return e[:k], qu[:k], qv[:k], t[:k], True


def candidates_bound(half: np.ndarray, s: float) -> int:
    """At most how many lattice points of spacing ``s`` :func:`_bounds` gives an element
    whose box has the half extents ``half`` (3, n): the box's projection has a radius
    ``r = h . |u| / s <= |h| / s`` along each lattice axis, so ``floor(c + r + 1e-9) -
    ceil(c - r - 1e-9) + 1 <= floor(2 r + 2e-9) + 1`` points along it (4 for voxel-sized
    boxes and lines one voxel apart)."""
    if half.shape[1] == 0:
        return 0
    r = float(np.sqrt(np.max(np.einsum("ij,ij->j", half, half)))) / s
    return (math.floor(2 * r + 1e-6) + 1) ** 2


@njit(nogil=True, cache=True)
def line_keys(qu, qv):
    """The int64 line key of lattice points ``(qu, qv)``."""
    return (qu + _OFF) * (np.int64(1) << 32) + (qv + _OFF)


@njit(nogil=True, cache=True)
def sort_entries(qu, qv, t, dk, eps):
    """Stable order of the entries by line, then ``rint(t / eps)``, then ``-dk`` (``dk = n . omega``
    of each entry): the order of ``np.lexsort((-dk, np.rint(t / eps), line))``.

    A counting sort by line, then an insertion sort inside each line (lines hold a few
    entries).  Lines are ordered like their int64 keys (:func:`line_keys`): ``qu``, then ``qv``,
    except that the key wraps around for ``qu >= 0`` (``(qu + 2^31) 2^32 >= 2^63``), which puts
    the lines of ``qu >= 0`` first; keys stay distinct, and this order is kept.
    """
    k = len(qu)
    order = np.empty(k, np.int64)
    if k == 0:
        return order
    umin, umax, vmin, vmax = qu.min(), qu.max(), qv.min(), qv.max()
    nvb = vmax - vmin + 1
    nbins = (umax - umin + 1) * nvb
    if nbins > 8 * k + 4096:  # a sparse lattice: sort the keys instead
        order[:] = np.argsort(line_keys(qu, qv), kind="mergesort")
        start = np.empty(k + 1, np.int64)
        m = 0
        key = line_keys(qu, qv)
        for j in range(k):
            if j == 0 or key[order[j]] != key[order[j - 1]]:
                start[m] = j
                m += 1
        start[m] = k
        start = start[:m + 1]
    else:
        p0 = max(umin, 0)
        npos = max(umax - p0 + 1, 0)  # bins of qu >= 0 first (the keys' order)
        count = np.zeros(nbins + 1, np.int64)
        bins = np.empty(k, np.int64)
        for j in range(k):
            ur = qu[j] - p0 if qu[j] >= 0 else npos + qu[j] - umin
            bins[j] = ur * nvb + (qv[j] - vmin)
            count[bins[j] + 1] += 1
        for b in range(nbins):
            count[b + 1] += count[b]
        pos = count[:-1].copy()
        for j in range(k):
            order[pos[bins[j]]] = j
            pos[bins[j]] += 1
        start = count
    tq = np.rint(t / eps)
    nd = -dk
    for g in range(len(start) - 1):
        lo, hi = start[g], start[g + 1]
        for j in range(lo + 1, hi):  # stable insertion sort by (tq, nd)
            x = order[j]
            m = j - 1
            while m >= lo:
                y = order[m]
                if tq[y] > tq[x] or (tq[y] == tq[x] and nd[y] > nd[x]):
                    order[m + 1] = y
                    m -= 1
                else:
                    break
            order[m + 1] = x
    return order


@njit(nogil=True, cache=True)
def find_sources(e, line, t, d, grp, shp, sde, ijk, P, Nn, eps, max_skip):
    """Source element of each sorted entry along the side it faces (``sign d > 0``).

    The guards of :func:`.lines.gather_direction`, per entry: a receiver walks along its line,
    at most ``max_skip`` entries, and takes the first one that is on the same line, not masked
    (a back face with a facing entry right behind it), not the other side of its own shape in
    its voxel or one touching it, not of its own surface, in front of its tangent plane and
    either farther than ``eps`` along the ray or facing it.  Returns ``src`` (k,) int64: the
    source element, -1 escaped (off the end of the line), -2 blocked (a back face, or
    ``max_skip`` exhausted).  ``grp, shp, sde, ijk, P, Nn`` are per element (indexed by ``e``).
    """
    k = len(e)
    src = np.full(k, -1, np.int64)
    same_next = np.zeros(k, np.bool_)
    for j in range(k - 1):
        same_next[j] = (line[j + 1] == line[j]) and (abs(t[j + 1] - t[j]) <= eps)
    for i in range(k):
        sign = 1 if d[i] > 0 else -1
        if not d[i] * sign > 0:
            continue
        ei = e[i]
        m = i + sign
        res = -2  # too many own-surface entries in a row: treat as blocked
        for _ in range(max_skip):
            if m < 0 or m >= k or line[m] != line[i]:
                res = -1  # off the end of the line: escaped
                break
            if sign == 1:
                masked = m < k - 1 and same_next[m] and d[m] > 0 and d[m + 1] < 0
            else:
                masked = m >= 1 and same_next[m - 1] and d[m] < 0 and d[m - 1] > 0
            em = e[m]
            facing = d[m] * sign < 0
            # the other side of the receiver's own shape in a touching voxel, or its own side
            # met from behind there (a neighbouring facet's plane met beside that facet, past
            # a crease): behind the surface, look past it
            other_side = shp[em] == shp[ei] and (sde[em] != sde[ei] or not facing) and (
                abs(ijk[em, 0] - ijk[ei, 0]) <= 1 and abs(ijk[em, 1] - ijk[ei, 1]) <= 1
                and abs(ijk[em, 2] - ijk[ei, 2]) <= 1)
            if (not masked and not other_side and grp[em] != grp[ei]
                    and ((t[m] - t[i]) * sign > eps or facing)):
                x0 = (P[em, 0] - P[ei, 0]) * Nn[ei, 0]
                x1 = (P[em, 1] - P[ei, 1]) * Nn[ei, 1]
                x2 = (P[em, 2] - P[ei, 2]) * Nn[ei, 2]
                if (x0 + x2) + x1 > 0:  # numpy einsum's order for three terms
                    res = em if facing else -2
                    break
            m += sign
        src[i] = res
    return src


@njit(nogil=True, cache=True)
def direction(ndw, nu_, nv_, np_, cT, hT, box_min, box_max, rim_start, rim, omega, u, v, s,
              shift0, shift1, tol, eps, grp, shp, sde, ijk, P, Nn, area, wscale, max_skip,
              per=-1):
    """One direction end to end: entries, sorted, their sources and weights.

    Returns ``e, line, t, src, w`` in the sorted order and the number of non-empty lines;
    ``w = wscale / area_e`` with ``wscale = weight s^2 / pi``.  ``per``: :func:`entries`.
    """
    e, qu, qv, t, ok = entries(ndw, nu_, nv_, np_, cT, hT, box_min, box_max, rim_start, rim,
                               omega, u, v, s, shift0, shift1, tol, per)
    if not ok:
        e, qu, qv, t, ok = entries(ndw, nu_, nv_, np_, cT, hT, box_min, box_max, rim_start,
                                   rim, omega, u, v, s, shift0, shift1, tol, -1)
    k = len(e)
    dk = np.empty(k)
    for j in range(k):
        dk[j] = ndw[e[j]]
    order = sort_entries(qu, qv, t, dk, eps)
    e, t, dk = e[order], t[order], dk[order]
    line = line_keys(qu[order], qv[order])
    src = find_sources(e, line, t, dk, grp, shp, sde, ijk, P, Nn, eps, max_skip)
    w = np.empty(k)
    for j in range(k):
        w[j] = wscale / max(area[e[j]], 1e-300)
    nlines = 0
    for j in range(k):
        if j == 0 or line[j] != line[j - 1]:
            nlines += 1
    return e, line, t, dk, src, w, nlines
