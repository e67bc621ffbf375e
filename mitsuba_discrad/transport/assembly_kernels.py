"""Compiled kernels of the discrete-lines transport's accumulation (:mod:`.lines`): each
direction's samples reduced per receiver, its hits grouped by row range, and ``A`` assembled
in CSR form, each row's samples summed by source.

numba, as :mod:`.line_kernels` (its module docstring says why), releasing the GIL so that
:func:`.lines.build` assembles each row range on its own thread.  Measured: :func:`coalesce`
sorting each row's sources with a bitmap (issue 14) took the whole transport (``build`` +
``widen``) from 0.80 s to 0.73 s of CPU (best of 9, alternating, one process; wall 0.56 s to
0.52 s on 2 threads), ``A`` bit-identical.  :func:`compact_hits` grouping each direction's hits
by the assembly's row ranges, so that each range's thread scatters only its own
(:func:`scatter_hits`) where every thread scanned all the hits, together with the compiled
footprint (:mod:`.footprint_kernels`), then took the transport from 0.81 s to 0.73 s of CPU and
from 0.46 s to 0.41 s wall on 2 threads (best of 15, alternating, one process, load average 3.5
on the 2 cores), ``A`` and ``F`` bit-identical; the assembly alone barely moved (0.106 s to
0.104 s wall): its scatter and :func:`coalesce` are bound by their writes and sums, not by
reading the hits.  :func:`coalesce` then wrote in place (no second copy of ``A``, no
concatenation of the ranges; measured with :mod:`.line_kernels`' one-pass entries, see there).

Floating point: the one difference from the numpy code these kernels replaced is the order in
which :func:`coalesce` sums the samples of one (receiver, source) pair: direction order, where
scipy's duplicate summation followed its (unstable) index sort; ``A`` has the same rows and
columns and its values differ in the last bits (at most 2.2e-15 relative on the bundled scenes;
``env``, ``env_L`` and the stats are bit-identical; see ``tests/test_transport_speed.py``).
Compiled on first use and cached on disk (``cache=True``), as :mod:`.line_kernels`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(nogil=True, cache=True)
def reduce_direction(recv, src, w, d, Le0, Le1, covered, env, env_L, counts, scratch):
    """Add one direction's samples to ``covered``, ``env``, ``env_L`` (if it has rows) and the
    per-receiver hit ``counts``, summing each receiver's samples of this direction first (in
    entry order), then adding that sum: the order of ``np.bincount`` per direction.

    ``scratch`` (n, 5) is zero on entry and left zero.  Returns the number of blocked samples.
    """
    has_env = env_L.shape[0] > 0
    blocked = 0
    for j in range(len(recv)):
        r = recv[j]
        scratch[r, 0] += w[j]
        if src[j] == -1:
            scratch[r, 1] += w[j]
            if has_env:
                Le = Le0 if d[j] > 0 else Le1
                for c in range(3):
                    scratch[r, 2 + c] += w[j] * Le[c]
        elif src[j] >= 0:
            counts[r] += 1
        else:
            blocked += 1
    for j in range(len(recv)):
        r = recv[j]
        if scratch[r, 0] != 0.0 or scratch[r, 1] != 0.0:
            covered[r] += scratch[r, 0]
            env[r] += scratch[r, 1]
            if has_env:
                for c in range(3):
                    env_L[r, c] += scratch[r, 2 + c]
            for c in range(5):
                scratch[r, c] = 0.0
    return blocked


@njit(nogil=True, cache=True)
def _range_of(r, cut):
    """The row range ``k`` (``cut[k] <= r < cut[k + 1]``) of row ``r``."""
    k = 0
    while r >= cut[k + 1]:
        k += 1
    return k


@njit(nogil=True, cache=True)
def compact_hits(recv, src, w, cut):
    """The hits (``src >= 0``) of one direction: ``recv, src`` as int32 and ``w``, grouped by
    the receiver's row range (rows ``cut[k] <= r < cut[k + 1]``, entry order kept inside each),
    and ``start`` (``len(cut)``,): range ``k``'s hits are ``start[k]:start[k + 1]``."""
    start = np.zeros(len(cut), np.int64)
    for j in range(len(src)):
        if src[j] >= 0:
            start[_range_of(recv[j], cut) + 1] += 1
    for k in range(len(cut) - 1):
        start[k + 1] += start[k]
    pos = start[:-1].copy()
    r32 = np.empty(start[-1], np.int32)
    s32 = np.empty(start[-1], np.int32)
    wh = np.empty(start[-1])
    for j in range(len(src)):
        if src[j] >= 0:
            k = _range_of(recv[j], cut)
            q = pos[k]
            r32[q] = recv[j]
            s32[q] = src[j]
            wh[q] = w[j]
            pos[k] = q + 1
    return r32, s32, wh, start


@njit(nogil=True, cache=True)
def scatter_hits(recv, src, w, j0, j1, pos, cols, vals):
    """Append the hits ``j0 <= j < j1`` of one direction to their receiver's bucket (CSR
    layout, ``pos`` the next free slot of each row): buckets keep direction order."""
    for j in range(j0, j1):
        r = recv[j]
        cols[pos[r]] = src[j]
        vals[pos[r]] = w[j]
        pos[r] += 1


#: De Bruijn sequence and table: the index of the lowest set bit of a uint64 ``x`` is
#: ``_DEBRUIJN_INDEX[((x & -x) * _DEBRUIJN) >> 58]``.
_DEBRUIJN = np.uint64(0x03F79D71B4CB0A89)
_DEBRUIJN_INDEX = np.array([
    0, 1, 48, 2, 57, 49, 28, 3, 61, 58, 50, 42, 38, 29, 17, 4, 62, 55, 59, 36, 53, 51, 43, 22,
    45, 39, 33, 30, 24, 18, 12, 5, 63, 47, 56, 27, 60, 41, 37, 16, 54, 35, 52, 21, 44, 32, 23,
    11, 46, 26, 40, 15, 34, 20, 31, 10, 25, 14, 19, 9, 13, 8, 7, 6], np.int64)


@njit(nogil=True, cache=True)
def coalesce(indptr, cols, vals, scale, rlo, rhi, n):
    """Rows ``rlo <= r < rhi`` of ``diag(scale) A``: each row's samples summed by source, in
    bucket order, written in place: the rows' column indices (sorted per row) and values
    follow each other in ``cols, vals`` from ``indptr[rlo]`` on (a row's output never reaches
    past the start of the next row's input).  Returns the row lengths and their sum.

    The sources of a row are sorted with a bitmap of the columns when the row's column range
    spans at most 4 bitmap words per sample (a scan of the words between its smallest and
    largest source, lowest set bit first), else by ``sort``.  On the Cornell box (resolution 64,
    339 half directions, 3.47M samples, 3.3M non-zeros) this took 0.11-0.13 s with ``sort`` for
    every row (0.02-0.04 s without the sort), 0.06 s with the bitmap (best of 5, one process,
    single thread).  Either way each (row, source) sum is taken in bucket order: the same values.
    """
    acc = np.zeros(n)
    seen = np.zeros(n, np.bool_)
    bits = np.zeros((n >> 6) + 1, np.uint64)
    one = np.uint64(1)
    nrow = np.zeros(rhi - rlo, np.int64)
    base = indptr[rlo]
    out_idx, out_val = cols[base:indptr[rhi]], vals[base:indptr[rhi]]
    m = 0
    for r in range(rlo, rhi):
        m0 = m
        j0, j1 = indptr[r], indptr[r + 1]
        if j1 == j0:
            continue
        cmin, cmax = cols[j0], cols[j0]
        for j in range(j0, j1):
            cmin = min(cmin, cols[j])
            cmax = max(cmax, cols[j])
        w0, w1 = cmin >> 6, cmax >> 6
        sr = scale[r]
        if w1 - w0 + 1 <= 4 * (j1 - j0):
            for j in range(j0, j1):
                cj = cols[j]
                bits[cj >> 6] |= one << np.uint64(cj & 63)
                acc[cj] += vals[j]
            for q in range(w0, w1 + 1):
                x = bits[q]
                while x != 0:
                    low = x & (~x + one)
                    cj = (q << 6) + _DEBRUIJN_INDEX[(low * _DEBRUIJN) >> np.uint64(58)]
                    out_idx[m] = cj
                    out_val[m] = sr * acc[cj]
                    acc[cj] = 0.0
                    m += 1
                    x ^= low
                bits[q] = 0
        else:
            for j in range(j0, j1):  # out_idx[m] is cols[base + m], m <= j - base: read first
                cj = cols[j]
                acc[cj] += vals[j]
                if not seen[cj]:
                    seen[cj] = True
                    out_idx[m] = cj
                    m += 1
            out_idx[m0:m].sort()  # in place: no array per row
            for q in range(m0, m):
                cj = out_idx[q]
                out_val[q] = sr * acc[cj]
                acc[cj] = 0.0
                seen[cj] = False
        nrow[r - rlo] = m - m0
    return nrow, m
