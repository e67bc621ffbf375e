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
  outside), nor its own side met from behind there (a neighbouring facet's plane met beside
  that facet, past a shallow crease: in a closed one-sided cavity of 16 facets the light was
  10% / 6.5% low at 24 / 48 voxels from such blocks, 3.8% / 3.6% without them), and accept
  only neighbours in front of the receiver's tangent plane;
* order by where the centre ray meets each element's plane, not by centroids (a luminaire just
  under a ceiling, the two sides of a thin wall);
* insert each element into every line that meets it (no coverage holes, no dilated emitters);
* the first acceptable entry that faces away from the receiver (the back of a one-sided surface)
  blocks the ray (it gathers black); running off the end of the line gathers the environment.

The loops over each direction's entries (insertion, sort along the lines, the neighbour search
with its guards: :mod:`.line_kernels`; the accumulation into ``A``: :mod:`.assembly_kernels`)
are compiled kernels (numba); this module prepares their per-element inputs with numpy and runs
directions on threads.

Lines through the lattice of centre rays are continuous rays, so they cannot slip through a
6-separating surface between two of its voxels: a surface's elements cover it without gaps.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp

from ..voxels.voxelize import Elements
from . import Transport
from . import assembly_kernels as AK
from . import line_kernels as K

DEFAULT_SPACING = 1.0
DEFAULT_MAX_SKIP = 24
#: The lattice is shifted by an irrational fraction of a cell so that centre rays of the
#: (rational) discrete directions do not line up with voxel faces.
LATTICE_SHIFT = np.array([0.6180339887498949, 0.4142135623730951])


def orthonormal_basis(omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``u, v`` with ``(u, v, omega)`` orthonormal (Frisvad/Duff et al.)."""
    x, y, z = omega
    sign = 1.0 if z >= 0 else -1.0
    a = -1.0 / (sign + z)
    b = x * y * a
    u = np.array([1.0 + sign * x * x * a, sign * b, -sign * x])
    v = np.array([b, sign + y * y * a, -y])
    return u, v


class _Setup:
    """The direction-independent inputs of the kernels (per element) for one spacing."""

    def __init__(self, els: Elements, spacing: float):
        self.els = els
        self.s = spacing * els.grid.h
        self.shift = LATTICE_SHIFT * self.s
        self.tol = 1e-9 * els.grid.h
        self.eps = 1e-4 * els.grid.h  # entries closer than this along the ray touch each other
        lo, hi = els.box_min, els.box_max
        # the boxes' centres and half extents, (3, n): :func:`.line_kernels._bounds`
        self.cT = np.ascontiguousarray((0.5 * (lo + hi)).T)
        self.hT = np.ascontiguousarray((0.5 * (hi - lo)).T)
        # n . p of each element; the numpy code took it per entry with the same einsum
        self.np_ = np.einsum("ij,ij->i", els.n, els.p)
        self.per = K.candidates_bound(self.hT, self.s)
        # rim facets (voxels.rims): none when the elements have none
        if els.rim_start is None:
            self.rim_start, self.rim = np.zeros(len(els) + 1, np.int64), np.zeros((0, 3, 4))
        else:
            self.rim_start, self.rim = els.rim_start, els.rim

    def direction(self, omega: np.ndarray, weight: float, max_skip: int):
        """Sorted entries of ``omega`` with their sources: :func:`.line_kernels.direction`."""
        els = self.els
        u, v = orthonormal_basis(omega)
        # the dot products that t depends on with numpy's BLAS (row by row the values the
        # numpy code took per entry), then the kernel
        s2 = self.s ** 2
        return K.direction(
            els.n @ omega, els.n @ u, els.n @ v, self.np_, self.cT, self.hT, els.box_min,
            els.box_max, self.rim_start, self.rim, omega, u, v, self.s, self.shift[0],
            self.shift[1], self.tol, self.eps, els.group, els.shape, els.side, els.ijk, els.p,
            els.n, els.area, weight * s2 / np.pi, max_skip, self.per)


def line_entries(els: Elements, omega: np.ndarray, spacing: float):
    """Insert every element into the lines of direction ``omega`` that meet it.

    A lattice of spacing ``s`` in the plane orthogonal to ``omega`` (shifted by
    :data:`LATTICE_SHIFT` cells); a lattice point's centre ray meets an element when the ray's
    hit on the element's plane lies in the element's box (half-open boxes ``[min, max)``
    partition space, flat axes are closed).

    Returns
    -------
    e : (k,) int64 element of each entry
    line : (k,) int64 line key
    t : (k,) float64 ray parameter of the hit on the element's plane
    """
    S = _Setup(els, spacing)
    u, v = orthonormal_basis(omega)
    args = (els.n @ omega, els.n @ u, els.n @ v, S.np_, S.cT, S.hT, els.box_min, els.box_max,
            S.rim_start, S.rim, omega, u, v, S.s, S.shift[0], S.shift[1], S.tol)
    e, qu, qv, t, ok = K.entries(*args, S.per)
    if not ok:  # more candidates than the bound: as :func:`.line_kernels.direction`
        e, qu, qv, t, ok = K.entries(*args, -1)
    return e, K.line_keys(qu, qv), t


def gather_direction(els: Elements, omega: np.ndarray, weight: float, spacing: float,
                     max_skip: int):
    """Gathered samples of one antipodal pair of directions (``omega`` and ``-omega``).

    The entries of :func:`line_entries` sorted by line, then along it (at equal ``t``, quantised
    to ``eps = 1e-4`` voxel so that rounding cannot split a tie, entries facing ``+omega`` come
    first: a receiver's touching neighbour, a shared edge, then lies on the side it gathers
    from); each receiver then walks along its line towards the side it faces
    (:func:`.line_kernels.find_sources`, the guards of the module docstring).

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
    e, _, _, d, src, w, lines = _Setup(els, spacing).direction(omega, weight, max_skip)
    is_recv = d != 0
    covered = np.bincount(e[is_recv], weights=w[is_recv], minlength=len(els))
    return e[is_recv], src[is_recv], w[is_recv], covered, lines


# Weight of one line's sample (the kernels' ``w = wscale / A_e``): each line stands for the
# s x s bundle of rays around its centre ray.  Element i is met by A_i |n_i . omega| / s^2 lines
# on average, so one line carries the weight (dOmega |n.omega| / pi) / (A_i |n.omega| / s^2)
# = dOmega s^2 / (pi A_i): an unbiased estimate even for directions that happen to meet an
# element with no line at all (dividing by the actual count instead would give grazing
# directions, which miss small elements most often, too little weight: +23% on the
# parallel-plates view factor).


def build(els: Elements, omega: np.ndarray, dOmega: np.ndarray, spacing: float = DEFAULT_SPACING,
          max_skip: int = DEFAULT_MAX_SKIP, threads: int | None = None,
          progress=None, env=None) -> Transport:
    """Discrete-lines transport over the half direction set ``omega`` (D/2, 3), ``dOmega`` (D/2,).

    Each half direction stands for itself and its antipode (equal weights).  Each receiver's
    weights (hits, escapes and blocked rays) are normalised to sum to one.

    Parameters
    ----------
    spacing : float
        Line spacing in voxels (smaller: more lines per element, less aliasing, more set-up).
    max_skip : int
        How many own-surface entries a receiver may skip along a line before giving up.
    threads : int, optional
        Worker threads for the per-direction set-up (default: CPU count, at most 8).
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
    S = _Setup(els, spacing)
    covered, env_w = np.zeros(n), np.zeros(n)
    env_L = np.zeros((n, 3)) if Le is not None else np.zeros((0, 3))
    counts = np.zeros(n, np.int64)
    scratch = np.zeros((n, 5))
    zero3 = np.zeros(3)
    hits, lines, samples, blocked = [], 0, 0, 0
    threads = threads or min(os.cpu_count() or 1, 8)
    bounds = _row_ranges(els.area, threads)

    def one(d):
        e, _, _, dk, src, w, nl = S.direction(omega[d], float(dOmega[d]), max_skip)
        return e, src, w, dk, nl, AK.compact_hits(e, src, w, bounds)

    with ThreadPoolExecutor(max_workers=threads) as pool:
        for done, (recv, src, w, dk, nl, hit) in enumerate(pool.map(one, range(len(omega)))):
            blocked += AK.reduce_direction(
                recv, src, w, dk, zero3 if Le is None else Le[0][done],
                zero3 if Le is None else Le[1][done], covered, env_w, env_L, counts, scratch)
            hits.append(hit)
            samples += len(recv)
            lines += nl
            if progress:
                progress(done + 1)
        scale = np.where(covered > 0, 1.0 / np.maximum(covered, 1e-300), 0.0)
        A = _assemble(hits, counts, scale, n, pool, bounds)
    stats = {"lines": lines, "spacing": spacing, "samples": samples, "blocked": blocked,
             "nnz": int(A.nnz), "uncovered": int((covered == 0).sum())}
    return Transport(A, env_w * scale, "lines", 2 * len(omega), time.perf_counter() - t0, stats,
                     env_L=None if Le is None else env_L * scale[:, None])


def _row_ranges(area: np.ndarray, threads: int) -> np.ndarray:
    """Rows split into ``threads`` ranges of about equal area (int64 bounds, from 0 to ``n``): an
    element meets lines in proportion to its area, so the ranges hold about as many hits."""
    n = len(area)
    c = np.cumsum(area)
    cuts = np.searchsorted(c, np.linspace(0, c[-1] if n else 0.0, threads + 1)[1:-1])
    return np.array([0, *sorted(set(int(x) for x in cuts) - {0, n}), n], np.int64)


def _assemble(hits, counts: np.ndarray, scale: np.ndarray, n: int, pool,
              bounds: np.ndarray) -> sp.csr_matrix:
    """``diag(scale) A`` from the hits ``(recv, src, w, start)`` of each direction (grouped by
    the row ranges ``bounds``, :func:`.assembly_kernels.compact_hits`), in direction order: the
    samples of one (receiver, source) pair are summed in that order.  Each row range is
    assembled on its own thread, from its own hits of each direction only."""
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    cols = np.empty(indptr[-1], np.int32)
    vals = np.empty(indptr[-1])
    pos = indptr[:-1].copy()

    def rows(k):
        for recv, src, w, start in hits:
            AK.scatter_hits(recv, src, w, start[k], start[k + 1], pos, cols, vals)
        return AK.coalesce(indptr, cols, vals, scale, bounds[k], bounds[k + 1], n)

    parts = list(pool.map(rows, range(len(bounds) - 1)))
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.concatenate([p[0] for p in parts]), out=ptr[1:])
    # each range was coalesced in place from its first bucket on: move them together (numpy
    # copies overlapping slices as if through a buffer)
    for k in range(1, len(parts)):
        src, dst, m = indptr[bounds[k]], ptr[bounds[k]], parts[k][1]
        if dst < src:
            cols[dst:dst + m] = cols[src:src + m]
            vals[dst:dst + m] = vals[src:src + m]
    nnz = int(ptr[-1])
    itype = np.int32 if nnz < 2**31 else np.int64
    A = sp.csr_matrix((vals[:nnz], cols[:nnz].astype(itype, copy=False), ptr.astype(itype)),
                      shape=(n, n))
    A.has_sorted_indices = True
    return A
