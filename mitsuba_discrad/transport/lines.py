r"""Discrete-lines transport (after Chatelier & Malgouyres 2006): no ray marching at all.

For each direction ``omega`` of the half discrete sphere, space is partitioned into parallel
digital lines: a square lattice of spacing ``s`` (``spacing`` x voxel size) in the plane orthogonal
to ``omega``, one *centre ray* ``q + t omega`` per lattice point ``q``.  Every surface element is
inserted into each line whose centre ray actually meets it (the ray's intersection with the
element's plane lies in the element's box), at the parameter ``t`` of that intersection.  Sorting
the entries by ``(line, t)`` puts each element next to its neighbours along ``omega``; an element
facing ``+omega`` gathers from the next entry, one facing ``-omega`` from the previous one:

.. math::  L_i \mathrel{+}= \rho_i \, \frac{d\Omega_d\, s^2}{\pi\, A_i}\, L_{j(i,\ell)}

for every line ``l`` of direction ``d`` that meets element ``i`` (of area ``A_i``): on average
``A_i |n_i . omega_d| / s^2`` lines meet it, so the weights estimate ``dOmega |n.omega| / pi``
without bias; each receiver's weights are finally normalised to sum to one.  One sweep
then costs O(elements x directions) gathers.  Guards measured to matter (``../shared/method.md``):

* never take an element of the receiver's own surface (same shape, orientation bin and side) as
  its neighbour, nor the other side of its own shape in its voxel or one touching it (the back of
  the next facet of a thin curved shell: the centre ray meets that facet's plane inside the
  facet's box but beside the facet, behind the surface; the room's lampshade was 3.4x too bright
  outside), and accept only neighbours in front of the receiver's tangent plane;
* order by where the centre ray meets each element's plane, not by centroids (a luminaire just
  under a ceiling, the two sides of a thin wall);
* insert each element into every line that meets it (no coverage holes, no dilated emitters);
* the first acceptable entry that faces away from the receiver (the back of a one-sided surface)
  blocks the ray (it gathers black); running off the end of the line gathers the environment.

Lines through the lattice of centre rays are continuous rays, so they cannot slip through a
6-separating surface between two of its voxels: a surface's elements cover it without gaps.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..voxels.voxelize import Elements
from . import PairAccumulator, Transport

DEFAULT_SPACING = 1.0
DEFAULT_MAX_SKIP = 24


def orthonormal_basis(omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``u, v`` with ``(u, v, omega)`` orthonormal (Frisvad/Duff et al.)."""
    x, y, z = omega
    sign = 1.0 if z >= 0 else -1.0
    a = -1.0 / (sign + z)
    b = x * y * a
    u = np.array([1.0 + sign * x * x * a, sign * b, -sign * x])
    v = np.array([b, sign + y * y * a, -y])
    return u, v


def line_entries(els: Elements, omega: np.ndarray, spacing: float):
    """Insert every element into the lines of direction ``omega`` that meet it.

    Returns
    -------
    e : (k,) int64 element of each entry
    line : (k,) int64 line key
    t : (k,) float64 ray parameter of the hit on the element's plane
    """
    s = spacing * els.grid.h
    u, v = orthonormal_basis(omega)
    # the lattice is shifted by an irrational fraction of a cell so that centre rays of the
    # (rational) discrete directions do not line up with voxel faces
    shift = np.array([0.6180339887498949, 0.4142135623730951]) * s
    ndw = els.n @ omega
    idx = np.nonzero(np.abs(ndw) > 1e-7)[0]
    lo, hi = els.box_min[idx], els.box_max[idx]
    c = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    # candidate lines: lattice points inside the projection of the element's box
    cu, cv = (c @ u - shift[0]) / s, (c @ v - shift[1]) / s
    ru, rv = half @ np.abs(u) / s, half @ np.abs(v) / s
    u0 = np.ceil(cu - ru - 1e-9).astype(np.int64)
    v0 = np.ceil(cv - rv - 1e-9).astype(np.int64)
    nu = np.maximum(np.floor(cu + ru + 1e-9).astype(np.int64) - u0 + 1, 0)
    nv = np.maximum(np.floor(cv + rv + 1e-9).astype(np.int64) - v0 + 1, 0)
    count = nu * nv
    rep = np.repeat(np.arange(len(idx)), count)
    local = np.arange(len(rep)) - np.repeat(np.cumsum(count) - count, count)
    qu = u0[rep] + local // nv[rep]
    qv = v0[rep] + local % nv[rep]
    e = idx[rep]
    # the centre ray q + t omega meets the element's plane n.(x - p) = 0 at t
    a = s * qu + shift[0]
    b = s * qv + shift[1]
    n_e = els.n[e]
    t = (np.einsum("ij,ij->i", n_e, els.p[e]) - a * (n_e @ u) - b * (n_e @ v)) / ndw[e]
    # half-open boxes [min, max) partition space: a ray on a shared face counts once; flat
    # axes (the plane of an axis-aligned facet) are closed
    tol = 1e-9 * els.grid.h
    inside = np.ones(len(e), bool)
    for k in range(3):
        x = a * u[k] + b * v[k] + t * omega[k]
        lk, hk = lo[rep, k], hi[rep, k]
        flat = hk - lk <= 2 * tol
        inside &= (x >= lk - tol) & ((x < hk - tol) | (flat & (x <= hk + tol)))
    e, qu, qv, t = e[inside], qu[inside], qv[inside], t[inside]
    off = 1 << 31
    line = (qu + off) * (1 << 32) + (qv + off)
    return e, line, t


def gather_direction(els: Elements, omega: np.ndarray, weight: float, spacing: float,
                     max_skip: int):
    """Gathered samples of one antipodal pair of directions (``omega`` and ``-omega``).

    Returns
    -------
    recv, src : (k,) int64
        Receiver and source element (-1: escaped, -2: blocked by a back face or unresolved).
    w : (k,) float64
        ``weight * |n . omega| / pi / c`` per sample.
    covered : (n,) float64
        ``weight * |n . omega| / pi`` for each element with at least one sample.
    lines : int
        Number of non-empty lines.
    """
    n = len(els)
    e, line, t, d, eps = _sorted_entries(els, omega, spacing)
    k = len(e)
    src = _find_sources(els, e, line, t, d, eps, max_skip)
    is_recv = d != 0
    w = _line_weights(els, e, weight, spacing)
    covered = np.bincount(e[is_recv], weights=w[is_recv], minlength=n)
    lines = int(k > 0) + int(np.count_nonzero(line[1:] != line[:-1]))  # sorted by line
    return e[is_recv], src[is_recv], w[is_recv], covered, lines


def _sorted_entries(els: Elements, omega: np.ndarray, spacing: float):
    """The line entries of ``omega`` sorted by line, then along it (:func:`line_entries`).

    Returns ``e``, ``line``, ``t`` (sorted), ``d = n_e . omega`` of each entry and the tie
    distance ``eps``.
    """
    e, line, t = line_entries(els, omega, spacing)
    ndw = els.n @ omega
    # at equal t, entries facing +omega come first: a receiver's touching neighbour (a shared
    # edge) then lies on the side it gathers from (see the tie rules in _find_sources)
    # (t is quantised to eps for the tie rule, so that rounding cannot split a tie)
    eps = 1e-4 * els.grid.h  # entries closer than this along the ray touch each other
    order = np.lexsort((-ndw[e], np.rint(t / eps), line))
    e, line, t = e[order], line[order], t[order]
    return e, line, t, ndw[e], eps


def _find_sources(els: Elements, e, line, t, d, eps: float, max_skip: int) -> np.ndarray:
    """Source element of each sorted entry along the direction it faces (``sign d > 0``).

    Each receiver walks along its line, at most ``max_skip`` entries, towards the side its
    normal faces.  Returns ``src`` (k,) int64: the source element, -1 escaped (off the end of
    the line, also for entries with ``d = 0``), -2 blocked (a back face, or unresolved).
    """
    k = len(e)
    grp = els.group[e]
    shp, sde, ijk = els.shape[e], els.side[e], els.ijk[e]
    P = els.p[e]
    Nn = els.n[e]
    src = np.full(k, -1, np.int64)
    same_next = np.zeros(k, bool)
    same_next[:-1] = (line[1:] == line[:-1]) & (np.abs(t[1:] - t[:-1]) <= eps)
    for sign in (1, -1):
        # a back face with a facing entry right behind it (the two sides of a two-sided
        # surface, in either order) does not block: the ray meets the facing side
        if sign == 1:
            masked = np.zeros(k, bool)
            masked[:-1] = same_next[:-1] & (d[:-1] > 0) & (d[1:] < 0)
        else:
            masked = np.zeros(k, bool)
            masked[1:] = same_next[:-1] & (d[1:] < 0) & (d[:-1] > 0)
        recv_idx = np.nonzero(d * sign > 0)[0]
        m = recv_idx + sign
        pending = recv_idx
        for _ in range(max_skip):
            if len(pending) == 0:
                break
            valid = (m >= 0) & (m < k)
            mm = np.clip(m, 0, k - 1)
            same_line = valid & (line[mm] == line[pending])
            # found: facing the receiver -> source; facing away -> blocked; an entry that
            # touches the receiver (a shared edge) counts only if it faces it
            facing = d[mm] * sign < 0
            # the other side of the receiver's own shape in the receiver's voxel or one
            # touching it lies behind the surface (a facet of a thin curved shell whose plane
            # the ray meets inside the facet's box but beside the facet): look past it
            other_side = (shp[mm] == shp[pending]) & (sde[mm] != sde[pending]) & (
                np.abs(ijk[mm] - ijk[pending]).max(axis=1) <= 1)
            ok = same_line & ~masked[mm] & ~other_side & (grp[mm] != grp[pending]) & (
                ((t[mm] - t[pending]) * sign > eps) | facing) & (
                np.einsum("ij,ij->i", P[mm] - P[pending], Nn[pending]) > 0)
            found = ok
            src[pending[found & facing]] = e[mm[found & facing]]
            src[pending[found & ~facing]] = -2
            # off the end of the line: escaped (src stays -1)
            keep = ~found & same_line
            pending, m = pending[keep], m[keep] + sign
        src[pending] = -2  # too many own-surface entries in a row: treat as blocked
    return src


def _line_weights(els: Elements, e, weight: float, spacing: float) -> np.ndarray:
    """Weight of one line's sample at each entry: ``weight s^2 / (pi A_e)``."""
    # Each line stands for the s x s bundle of rays around its centre ray.  Element i is met
    # by A_i |n_i . omega| / s^2 lines on average, so one line carries the weight
    # (dOmega |n.omega| / pi) / (A_i |n.omega| / s^2) = dOmega s^2 / (pi A_i): an unbiased
    # estimate even for directions that happen to meet an element with no line at all
    # (dividing by the actual count instead would give grazing directions, which miss small
    # elements most often, too little weight: +23% on the parallel-plates view factor).
    s2 = (spacing * els.grid.h) ** 2
    return (weight * s2 / np.pi) / np.maximum(els.area[e], 1e-300)


def build(els: Elements, omega: np.ndarray, dOmega: np.ndarray, spacing: float = DEFAULT_SPACING,
          max_skip: int = DEFAULT_MAX_SKIP, threads: int | None = None,
          progress=None, env=None) -> Transport:
    """Discrete-lines transport over the half direction set ``omega`` (D/2, 3), ``dOmega`` (D/2,).

    Each half direction stands for itself and its antipode (equal weights).

    Parameters
    ----------
    spacing : float
        Line spacing in voxels (smaller: more lines per element, less aliasing, more set-up).
    max_skip : int
        How many own-surface entries a receiver may skip along a line before giving up.
    threads : int, optional
        Worker threads for the per-direction set-up (default: CPU count).
    progress : callable(int), optional
        Called with the number of directions done after each one.
    env : callable((k, 3) directions) -> (k, 3) radiance, optional
        The environment's radiance looking along each direction, evaluated once for ``omega``
        and once for ``-omega``: a receiver facing ``+omega`` escapes along ``+omega``, the
        others along ``-omega``; it fills ``Transport.env_L``.
    """
    t0 = time.perf_counter()
    Le = None if env is None else (np.asarray(env(omega), float), np.asarray(env(-omega), float))
    n = len(els)
    acc = PairAccumulator(n)
    lines = 0
    threads = threads or min(os.cpu_count() or 1, 8)

    def one(d):
        return gather_direction(els, omega[d], float(dOmega[d]), spacing, max_skip)

    with ThreadPoolExecutor(max_workers=threads) as pool:
        for done, (recv, src, w, covered, nl) in enumerate(pool.map(one, range(len(omega)))):
            acc.add(recv, src, w, None if Le is None else np.where(
                (els.n[recv] @ omega[done] > 0)[:, None], Le[0][done], Le[1][done]))
            acc.covered += covered
            lines += nl
            if progress:
                progress(done + 1)
    stats = {"lines": lines, "spacing": spacing}
    return acc.finish("lines", 2 * len(omega), time.perf_counter() - t0, stats)
