"""Surface point -> surface element: which element stands for a point that a ray met.

A ray traced against the real geometry (Mitsuba's) meets a shape at a point ``p`` with normal
``n``, on one of its sides; the radiosity keeps that point's light in an element: one per (voxel,
shape, orientation bin, side) (:mod:`.voxelize`).  :func:`locate` finds it: among the elements of
``p``'s voxel with the same shape and side, the one whose normal is closest to ``n``; where the
voxel has none (a sample of the facet that fell into the neighbouring voxel, a curved shape whose
element sits one voxel over), the element of that shape and side with the nearest centroid in the
3 x 3 x 3 voxels around it, normals in the same hemisphere.
"""

from __future__ import annotations

import numpy as np

from .voxelize import Elements

#: The 27 voxel offsets of a neighbourhood, the voxel itself first.
_NEIGHBOURS = np.array([(0, 0, 0)] + [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1)
                                      for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)], np.int64)


def _candidates(els: Elements, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[lo, hi)`` ranges of the elements in each voxel ``keys`` (elements sorted by key)."""
    lo = np.searchsorted(els.key, keys, side="left")
    hi = np.searchsorted(els.key, keys, side="right")
    return lo, hi


def _best(els: Elements, q: np.ndarray, keys: np.ndarray, p, n, shape, side,
          score: str, el_shape: np.ndarray) -> np.ndarray:
    """For queries ``q`` (indices) and one voxel each, the best matching element or -1."""
    lo, hi = _candidates(els, keys)
    best = np.full(len(q), -1, np.int64)
    best_s = np.full(len(q), -np.inf)
    width = int((hi - lo).max()) if len(q) else 0
    for k in range(width):
        e = lo + k
        ok = e < hi
        e = np.where(ok, e, 0)
        ok &= (el_shape[e] == shape[q]) & (els.side[e] == side[q])
        cos = np.einsum("ij,ij->i", els.n[e], n[q])
        ok &= cos > 0
        if score == "normal":
            s = cos
        else:
            s = -np.einsum("ij,ij->i", els.p[e] - p[q], els.p[e] - p[q])
        better = ok & (s > best_s)
        best = np.where(better, e, best)
        best_s = np.where(better, s, best_s)
    return best


def locate(els: Elements, p: np.ndarray, n: np.ndarray, shape: np.ndarray,
           side: np.ndarray, el_shape: np.ndarray | None = None) -> np.ndarray:
    """The element that stands for each surface point.

    Parameters
    ----------
    els : Elements
    p : (k, 3) float
        Points on the surfaces.
    n : (k, 3) float
        Unit normals of the side met (pointing to where the ray came from).
    shape : (k,) int
        Index into ``els.shape_ids`` of the shape each point lies on.
    side : (k,) int
        0 front, 1 back.
    el_shape : (n,) int, optional
        What ``shape`` is compared with, per element (default ``els.shape``; e.g. the Mitsuba
        registry id of each element's shape, which the instances of one shape share).

    Returns
    -------
    (k,) int64
        Element index, -1 where the shape has no element of that side near the point (the back
        of a one-sided shape, a shape that was not voxelised).
    """
    p = np.asarray(p, np.float64).reshape(-1, 3)
    n = np.asarray(n, np.float64).reshape(-1, 3)
    shape = np.asarray(shape, np.int64)
    side = np.asarray(side, np.int64)
    out = np.full(len(p), -1, np.int64)
    if len(p) == 0 or len(els) == 0:
        return out
    el_shape = els.shape if el_shape is None else np.asarray(el_shape)
    g = els.grid
    ijk = g.voxel_of(p)
    q = np.arange(len(p))
    out[q] = _best(els, q, g.key(np.clip(ijk, 0, g.dims - 1)), p, n, shape, side, "normal",
                   el_shape)
    best_d = np.full(len(p), np.inf)
    for off in _NEIGHBOURS[1:]:
        # unresolved, or resolved by a neighbour (a nearer one may follow)
        q = np.flatnonzero((out < 0) | np.isfinite(best_d))
        if len(q) == 0:
            break
        nb = ijk[q] + off
        inside = np.all((nb >= 0) & (nb < g.dims), axis=1)
        q, nb = q[inside], nb[inside]
        e = _best(els, q, g.key(nb), p, n, shape, side, "distance", el_shape)
        found = e >= 0
        d = np.full(len(q), np.inf)
        d[found] = np.einsum("ij,ij->i", els.p[e[found]] - p[q[found]],
                             els.p[e[found]] - p[q[found]])
        better = found & (d < best_d[q])
        out[q[better]] = e[better]
        best_d[q[better]] = d[better]
    return out
