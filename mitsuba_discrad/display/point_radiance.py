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

Ball queries walk a uniform grid of the element centroids (cells of ``R``, one group per (shape,
side) pair in restricted mode) in a compiled kernel (:mod:`.ball_kernels`, all three radii in one
pass); the nearest-element fallback uses :class:`scipy.spatial.cKDTree` (per group, built on first
use).  Both are built once per element set (:class:`ElementIndex`; :func:`radiance_at` keeps a
small cache keyed on the identity of the element arrays, so repeated calls with the same arrays do
not rebuild them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .ball_kernels import BallGrid, ball_average, run_chunks

MODES = ("restricted", "plain")
DEFAULT_RADIUS = 2.0
DEFAULT_MIN_COS = 0.5
_GROW = (1.0, 2.0, 4.0)
_CELL = 1.0  # the element grid's cell size, in ball radii

if TYPE_CHECKING:
    from scipy.spatial import cKDTree


def _kdtree(points: np.ndarray) -> cKDTree:
    """A :class:`scipy.spatial.cKDTree` of ``points``; scipy.spatial (0.1-0.2 s to import) is
    imported on the first fallback only, not with the package (the Cornell box's display meshes
    never fall back to the nearest element: issue 14's start-up time)."""
    from scipy.spatial import cKDTree

    return cKDTree(points)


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
        self._tree: cKDTree | None = None
        self._groups: dict[tuple[int, int], tuple[np.ndarray, cKDTree | None]] = {}
        self._grids: dict[tuple[bool, float], tuple] = {}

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
        ukeys, grid, n_s, a_s = self._grid(restricted, _CELL * radius * self.h)
        if restricted:
            qkey = S * 2 + D
            pos = np.minimum(np.searchsorted(ukeys, qkey), len(ukeys) - 1)
            G = np.where((ukeys[pos] == qkey) & ((D == 0) | (D == 1)), pos, -1)
            Nu = _unit(np.array(Nq))
        else:
            G = np.zeros(k, np.int64)
            Nu = np.zeros((k, 3))
        found = np.zeros(k, bool)
        radii = np.array([radius * g * self.h for g in _GROW])
        run_chunks(ball_average, k, np.ascontiguousarray(P), Nu, G.astype(np.int64), radii,
                   grid.origin, grid.dims, grid.base, grid.start, grid.cell, grid.p, n_s, a_s,
                   grid.order, np.ascontiguousarray(L2), min_cos if restricted else -2.0, out,
                   found)
        todo = np.flatnonzero(~found)
        if len(todo):
            out[todo] = L2[self._nearest(P[todo], Nu[todo], S[todo], D[todo], restricted,
                                         min_cos)]
        return out[:, 0] if flat else out

    def _grid(self, restricted: bool, cell: float):
        """The hash grid of the elements (:class:`.ball_kernels.BallGrid`, one group per
        (shape, side) pair in restricted mode, ``ukeys`` their keys ``2 shape + side``) with
        the sorted normals and areas; cached per mode and cell size."""
        key = (restricted, float(cell))
        if key not in self._grids:
            if restricted:
                ukeys, G = np.unique(self.shape * 2 + self.side, return_inverse=True)
            else:
                ukeys, G = np.zeros(1, np.int64), np.zeros(len(self), np.int64)
            grid = BallGrid(self.p, G.ravel(), len(ukeys), cell)
            self._grids[key] = (ukeys, grid, grid.sorted(self.n), grid.sorted(self.area))
        return self._grids[key]

    @property
    def tree(self) -> cKDTree | None:
        """A :class:`scipy.spatial.cKDTree` of all elements (built on first use)."""
        if self._tree is None and len(self.p):
            self._tree = _kdtree(self.p)
        return self._tree

    def _group(self, shape: int, side: int):
        key = (shape, side)
        if key not in self._groups:
            idx = np.flatnonzero((self.shape == shape) & (self.side == side))
            self._groups[key] = (idx, _kdtree(self.p[idx]) if len(idx) else None)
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
