"""Element radiance -> radiance at surface points (the kernel average of the display's transfer).

The seed's display rule (method section 6): "a facet vertex takes the average of the voxels around
it", then Gouraud interpolation across the facet.  This module computes that average for arbitrary
surface points:

    L(x) = sum_e w_e L_e / sum_e w_e,   w_e = A_e * (1 - (|x - p_e| / R)^2)^2,   R = radius * h,

over the elements ``e`` whose centroid ``p_e`` lies in the ball of radius ``R`` around ``x``
(``A_e`` element area, ``h`` voxel size; the biweight kernel goes smoothly to zero at ``R``).

The radius defaults to 2 voxel sizes (``--transfer-radius``).  Element centroids lie about one
voxel apart, so a ball of one voxel holds only a few of them and the reconstructed field ripples
at the voxel scale (flat spots around each centroid, steep steps between); two voxels smooth the
ripple out without moving shadow edges by more than the voxel scale.  Measured against Mitsuba's
path tracer (160x160, 64 spp, resolution 64, display mesh of 0.5 voxel edges): relMSE on the
Cornell box 3.6e-4 at R = 1, 3.1e-4 at R = 2, 3.3e-4 at R = 3; on ``room`` 0.040, 0.025, 0.022
(measured before the lampshade leak and the direct-light fixes of the solve).

Two element selections (``mode``):

``"restricted"`` (default)
    only elements of the point's own shape and side whose normal is compatible with the point's
    normal (``n_e . n_x > min_cos``, 0.5 by default).  Elements of another wall, of the back side of
    a thin wall, of a luminaire just under the ceiling, or of the other face of a box edge are not
    averaged in, so room corners get neither dark nor bright seams (this plays the role of the
    seed's "removal of non-visible simple points", method section 9, without a topology pass).
``"plain"``
    the seed's rule taken literally: every element in the ball, of any shape, side or normal.

Fallbacks, so that no point is left without a value (never NaN): when no qualifying element lies in
the ball (or all have zero weight), the radius is grown to ``2 R`` and then ``4 R``; failing that
the point takes the value of the nearest qualifying element (nearest element of its shape and side
whose normal is compatible; else the nearest of its shape and side; else, for a shape with no
element on that side, the nearest element of any shape).  With no element at all the value is 0.

Element queries use one :class:`scipy.spatial.cKDTree` built once per element set
(:class:`ElementIndex`; :func:`radiance_at` keeps a small cache keyed on the identity of the element
arrays, so repeated calls with the same arrays do not rebuild it).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

MODES = ("restricted", "plain")
DEFAULT_RADIUS = 2.0
DEFAULT_MIN_COS = 0.5
_BATCH = 100_000
_GROW = (1.0, 2.0, 4.0)


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-300)


class ElementIndex:
    """Spatial index over surface elements for radiance queries.

    Parameters
    ----------
    p : (n, 3) float64
        Element centroids.
    n : (n, 3) float64
        Element unit normals (of the element's side).
    area : (n,) float64
        Element areas.
    shape : (n,) int
        Shape index of each element.
    side : (n,) int
        0 front, 1 back.
    h : float
        Voxel size; query radii are in units of ``h``.
    """

    def __init__(self, p, n, area, shape, side, h: float):
        self.p = np.asarray(p, np.float64).reshape(-1, 3)
        self.n = np.asarray(n, np.float64).reshape(-1, 3)
        self.area = np.asarray(area, np.float64).ravel()
        self.shape = np.asarray(shape).ravel().astype(np.int64)
        self.side = np.asarray(side).ravel().astype(np.int64)
        self.h = float(h)
        if not (len(self.p) == len(self.n) == len(self.area) == len(self.shape)
                == len(self.side)):
            raise ValueError("element arrays must all have the same length")
        if not self.h > 0:
            raise ValueError(f"voxel size h must be > 0, got {h}")
        self.tree = cKDTree(self.p) if len(self.p) else None
        self._groups: dict[tuple[int, int], tuple[np.ndarray, cKDTree | None]] = {}

    @classmethod
    def from_elements(cls, els) -> ElementIndex:
        """Index of a :class:`~mitsuba_discrad.voxelize.Elements` set."""
        return cls(els.p, els.n, els.area, els.shape, els.side, els.grid.h)

    def __len__(self) -> int:
        return len(self.p)

    # -- queries ---------------------------------------------------------------------------------

    def radiance_at(self, points, normals, shape_index, side, L, mode: str = "restricted",
                    radius: float = DEFAULT_RADIUS, min_cos: float = DEFAULT_MIN_COS):
        """Radiance at surface points: kernel-weighted average of element values around each point.

        Parameters
        ----------
        points : (k, 3) float64
        normals : (k, 3) or (3,) float64
            Surface normals at the points (of the side asked for); unused in ``"plain"`` mode.
        shape_index : (k,) int or int
            Shape of each point (index into the elements' ``shape_ids``).
        side : (k,) int or int
            Side of each point (0 front, 1 back).
        L : (n,) or (n, c) float64
            Per-element values (outgoing radiance), in the order of the index's elements.
        mode : {"restricted", "plain"}
        radius : float
            Ball radius in voxel sizes.
        min_cos : float
            Restricted mode: smallest accepted ``n_e . n_x``.

        Returns
        -------
        (k, c) float64 (or (k,) when ``L`` is 1-D); finite everywhere.
        """
        if mode not in MODES:
            raise ValueError(f"mode {mode!r} is not one of {MODES}")
        L = np.asarray(L, np.float64)
        flat = L.ndim == 1
        L2 = L[:, None] if flat else L.reshape(len(L), int(np.prod(L.shape[1:])))
        if len(L2) != len(self):
            raise ValueError(f"L has {len(L2)} rows, the index has {len(self)} elements")
        P = np.asarray(points, np.float64).reshape(-1, 3)
        k = len(P)
        Nq = np.broadcast_to(np.asarray(normals, np.float64), (k, 3)) if k else np.zeros((0, 3))
        S = np.broadcast_to(np.asarray(shape_index).astype(np.int64), (k,))
        D = np.broadcast_to(np.asarray(side).astype(np.int64), (k,))
        out = np.zeros((k, L2.shape[1]))
        if k == 0 or len(self) == 0:
            return out[:, 0] if flat else out
        restricted = mode == "restricted"
        for a in range(0, k, _BATCH):
            b = min(a + _BATCH, k)
            out[a:b] = self._batch(P[a:b], _unit(np.array(Nq[a:b])), S[a:b], D[a:b], L2,
                                   restricted, radius, min_cos)
        return out[:, 0] if flat else out

    def _batch(self, P, Nq, S, D, L, restricted, radius, min_cos):
        out = np.zeros((len(P), L.shape[1]))
        todo = np.arange(len(P))
        for g in _GROW:
            if not len(todo):
                break
            R = radius * g * self.h
            num, den = self._ball_sums(P[todo], Nq[todo], S[todo], D[todo], L, R, restricted,
                                       min_cos)
            ok = den > 0
            out[todo[ok]] = num[ok] / den[ok, None]
            todo = todo[~ok]
        if len(todo):
            out[todo] = L[self._nearest(P[todo], Nq[todo], S[todo], D[todo], restricted, min_cos)]
        return out

    def _ball_sums(self, P, Nq, S, D, L, R, restricted, min_cos):
        """Kernel-weighted sums over all qualifying elements in the ball of radius R.

        Restricted mode queries the tree of the points' own (shape, side) group: only those
        elements qualify, and near corners the global tree's nearest neighbours are mostly
        elements of the other shapes.
        """
        num = np.zeros((len(P), L.shape[1]))
        den = np.zeros(len(P))
        if not restricted:
            self._tree_sums(self.tree, None, P, Nq, L, R, None, np.arange(len(P)), num, den)
            return num, den
        for s, sd in np.unique(np.stack([S, D], 1), axis=0):
            rows = np.flatnonzero((S == s) & (D == sd))
            idx, tree = self._group(int(s), int(sd))
            if tree is not None:
                self._tree_sums(tree, idx, P, Nq, L, R, min_cos, rows, num, den)
        return num, den

    def _tree_sums(self, tree, idx, P, Nq, L, R, min_cos, rows, num, den):
        """Write the sums of ``rows`` over the elements of ``tree`` (global indices ``idx``, or
        all elements when None) into ``num`` and ``den`` (exact: K grows until the ball is
        exhausted); ``min_cos`` None: no normal test."""
        n = tree.n
        K = 16
        while len(rows):
            Kq = min(K, n)
            d, i = tree.query(P[rows], k=Kq, distance_upper_bound=R,
                              workers=-1 if len(rows) > 20_000 else 1)
            d = d.reshape(len(rows), Kq)
            i = i.reshape(len(rows), Kq)
            valid = i < n
            ii = np.where(valid, i, 0)
            if idx is not None:
                ii = idx[ii]
            w = self.area[ii] * np.square(1.0 - np.square(np.where(valid, d, R) / R))
            ok = valid
            if min_cos is not None:
                ok = ok & (np.einsum("kjc,kc->kj", self.n[ii], Nq[rows]) > min_cos)
            w = np.where(ok, w, 0.0)
            # rows whose K-th neighbour is still inside the ball may have more: redo them with 2K
            more = valid[:, -1] & (Kq < n)
            done = ~more
            r = rows[done]
            den[r] = w[done].sum(1)
            num[r] = np.einsum("kj,kjc->kc", w[done], L[ii[done]])
            rows = rows[more]
            K *= 2

    def _group(self, shape: int, side: int):
        key = (shape, side)
        if key not in self._groups:
            idx = np.flatnonzero((self.shape == shape) & (self.side == side))
            self._groups[key] = (idx, cKDTree(self.p[idx]) if len(idx) else None)
        return self._groups[key]

    def _nearest(self, P, Nq, S, D, restricted, min_cos):
        """Index of the nearest qualifying element of each point (see the module docstring)."""
        res = np.empty(len(P), np.int64)
        if not restricted:
            return self.tree.query(P, k=1)[1].astype(np.int64)
        pairs = np.unique(np.stack([S, D], 1), axis=0)
        for s, sd in pairs:
            rows = np.flatnonzero((S == s) & (D == sd))
            idx, tree = self._group(int(s), int(sd))
            if tree is None:  # the shape has no element on this side: nearest of any shape
                res[rows] = self.tree.query(P[rows], k=1)[1]
                continue
            kk = min(32, len(idx))
            while True:
                d, j = tree.query(P[rows], k=kk)
                j = j.reshape(len(rows), kk)
                e = idx[j]
                good = np.einsum("kjc,kc->kj", self.n[e], Nq[rows]) > min_cos
                has = good.any(1)
                first = np.argmax(good, axis=1)
                pick = np.where(has, e[np.arange(len(rows)), first], e[:, 0])
                if has.all() or kk >= len(idx):
                    res[rows] = pick
                    break
                res[rows[has]] = pick[has]
                rows = rows[~has]
                kk = min(kk * 4, len(idx))
        return res


_CACHE: list[tuple[tuple, ElementIndex]] = []
_CACHE_SIZE = 4


def element_index(els_p, els_n, els_area, els_shape, els_side, h: float) -> ElementIndex:
    """Cached :class:`ElementIndex` for these arrays (same array objects -> same index).

    The cache holds references to the arrays, so identity is reliable; arrays modified in place
    after a query are not detected (build a fresh :class:`ElementIndex` then).
    """
    arrays = (els_p, els_n, els_area, els_shape, els_side)
    for key, index in _CACHE:
        if all(a is b for a, b in zip(key[:5], arrays, strict=True)) and key[5] == float(h):
            return index
    index = ElementIndex(els_p, els_n, els_area, els_shape, els_side, h)
    _CACHE.insert(0, (arrays + (float(h),), index))
    del _CACHE[_CACHE_SIZE:]
    return index


def radiance_at(points, normals, shape_index, side, els_p, els_n, els_area, els_shape, els_side,
                L, h: float, mode: str = "restricted", radius: float = DEFAULT_RADIUS,
                min_cos: float = DEFAULT_MIN_COS):
    """Radiance at surface points from element radiance (see the module docstring).

    Parameters
    ----------
    points : (k, 3) float64
    normals : (k, 3) or (3,) float64
        Surface normals of the side asked for (unused in ``"plain"`` mode).
    shape_index : (k,) int or int
        Shape of each point (index into the elements' ``shape_ids``).
    side : (k,) int or int
        0 front, 1 back.
    els_p, els_n : (n, 3) float64
        Element centroids and unit normals.
    els_area : (n,) float64
    els_shape, els_side : (n,) int
    L : (n, c) or (n,) float64
        Per-element outgoing radiance.
    h : float
        Voxel size.
    mode : {"restricted", "plain"}
    radius : float
        Ball radius in voxel sizes (grown 2x, 4x, then nearest element, when nothing qualifies).
    min_cos : float
        Restricted mode: smallest accepted cosine between element and point normals.

    Returns
    -------
    (k, c) float64 (or (k,) for 1-D ``L``), never NaN.
    """
    index = element_index(els_p, els_n, els_area, els_shape, els_side, h)
    return index.radiance_at(points, normals, shape_index, side, L, mode, radius, min_cos)
