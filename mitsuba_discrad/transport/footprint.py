r"""Receiver footprint: an element gathers over a disc of its own surface, not over itself alone.

Each element's gathered (indirect) radiance is a sum over the lines (or rays) that meet it, and
which lines meet an element of one voxel depends on where the lattice happens to cross it: a
direction is met by 0, 1 or 2 lines with the same mean.  The weights are unbiased, but
neighbouring elements differ by this sampling noise (5-7% of the indirect light on the Cornell
box's walls at resolution 64, with 678 directions), which the display shows as voxel-sized
speckle and the adaptive subdivision chases.  Widening the receiver to a disc of radius
``R = radius * h`` of its own surface averages the gather of the elements there:

.. math::  A' = F A, \qquad env' = F\, env, \qquad
           F_{ik} = \frac{w_{ik}}{\sum_k w_{ik}}, \quad
           w_{ik} = A_k \left(1 - \frac{|p_i - p_k|^2}{R^2}\right)^2
           \ [\text{same shape and side},\ n_i \cdot n_k > 0.9,\
               |n_i \cdot (p_k - p_i)|, |n_k \cdot (p_i - p_k)| \le h / 4]

with ``R = min(radius * h, sqrt(A_s / pi) / 4)``, ``A_s`` the area of the shape's side: the disc
stays small against its surface.

``F`` is row-stochastic, so every row of ``A'`` keeps its sum (energy is conserved: a closed
furnace stays exactly closed) and a uniform field stays uniform.  The kernel is the display's
(:mod:`mitsuba_discrad.transfer`), the selection stricter: a disc of the receiver's own plane (no
average across a corner, between the two sides of a wall, between a luminaire and the ceiling
behind it, or around a curved surface, whose orientations see different light).  Only the
indirect part is widened: emission and the shot direct light (``D``) keep their own element.
What it costs: the indirect light is blurred over ``R`` (a contact shadow of indirect light widens
by about ``R``; the display's transfer kernel blurs by as much), and ~0.02 s at resolution 64
(``F`` has ~10 non-zeros per row against ~120 for ``A``): the pairs are found and weighted by
compiled kernels (:mod:`.footprint_kernels`, a uniform grid in place of ``cKDTree``, the CSR
written directly, ``F`` bit-identical to the scipy code's); on the Cornell box (27.5k elements)
0.022 s where ``cKDTree`` and scipy's matrices took 0.070 s (best of 7, alternating, one
process, 2 loaded cores).

The default radius is 1 voxel (issue 14; it was 2).  The blur moves light away from where the
gather peaks (a concave edge, where the neighbouring surface fills half the view) and that
darkens the next bounce: on Mitsuba's ``cornell_box()`` against 2^22-sample path shape
references the largest shape error was 1.00% at resolution 64 with a radius of 2, 0.84% with
1, 0.83% with none; at 192 voxels and R 4 0.52%, 0.32%, 0.30%.  ``discrad render``'s default
image (128 spp, 2^27-sample references) with a radius of 1 against 2: the Cornell box relMSE
6.19e-5 against 6.79e-5, the room 2.645e-4 against 2.670e-4.  Earlier, with a radius of 2
(``reports/subdivision/``, 160x160 at 64 spp against two
1024-spp path references, finest display): relMSE on ``room`` 0.0108 without, 0.0100 with it,
on the Cornell box 3.09e-4 and 3.06e-4 (at a radius of 3, with a first version of the selection:
0.0097 and 3.15e-4); the voxel-to-
voxel noise of the indirect light on the Cornell box's back wall at resolution 32 falls from 8.9%
to 4.7% of its mean (``tests/test_footprint.py``).  Without the cap by the surface's size a
surface only a few voxels across has its real variation blurred: at resolution 16 (25 cm voxels)
the inside of the room's lampshade, lit by its lamp, was averaged from rim to rim along its
height, more of its light reached the openings, and the whole room came out 4-9% brighter than
without the footprint; with the cap, 0-2% (at resolution 64: 0-1%, the lampshade 2.7%).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from ..voxels.voxelize import Elements
from . import Transport
from . import footprint_kernels as FK

#: Normals of averaged elements must agree this well, and each centroid must lie this close to
#: the other's tangent plane (voxel sizes).
MIN_COS = 0.9
PLANE_TOL = 0.25
#: The disc's radius is at most this fraction of sqrt(surface area / pi) (shape and side).
SURFACE_FRACTION = 0.25
#: Default radius (voxel sizes, ``--footprint``); 0 turns the footprint off.
DEFAULT_FOOTPRINT = 1.0


def footprint_matrix(els: Elements, radius: float) -> sp.csr_matrix:
    """The row-stochastic averaging matrix ``F`` (n, n) over discs of ``radius`` voxel sizes.

    Parameters
    ----------
    els : Elements
    radius : float
        Disc radius in voxel sizes (> 0).

    Returns
    -------
    scipy.sparse.csr_matrix, (n, n) float64
        Rows sum to one; the diagonal is the largest entry of its row (an element always
        averages itself in, with weight ``A_i``).
    """
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius}")
    n = len(els)
    R = float(radius) * els.grid.h
    if n == 0:
        return sp.csr_matrix((0, 0))
    key = els.shape.astype(np.int64) * 2 + els.side
    order = np.argsort(key, kind="stable")
    gstart = np.concatenate([[0], np.flatnonzero(np.diff(key[order])) + 1, [n]])
    # the disc must stay small against its surface (a lampshade a few voxels tall would be
    # averaged rim to rim): radius at most SURFACE_FRACTION of the radius of a disc of the
    # surface's area
    Rs = np.array([min(R, SURFACE_FRACTION * np.sqrt(els.area[idx].sum() / np.pi))
                   for idx in np.split(order, gstart[1:-1])], float)
    # the pairs within Rs of the same surface and plane (a curved surface, the inside of a
    # lampshade, keeps its own gathers), their weights and the diagonal's, in CSR form
    indptr, indices, w = FK.weights(
        np.ascontiguousarray(els.p, float), np.ascontiguousarray(els.n, float),
        np.ascontiguousarray(els.area, float), order, gstart, Rs, R, PLANE_TOL * els.grid.h,
        MIN_COS)
    s = np.add.reduceat(w, indptr[:-1])  # scipy's F.sum(axis=1), zeros included
    ptr, idx, val = FK.normalise(indptr, indices, w, 1.0 / np.maximum(s, 1e-300))
    return sp.csr_matrix((val, idx, ptr), shape=(n, n))


def widen(T: Transport, els: Elements, radius: float) -> Transport:
    """``T`` with every receiver widened to its footprint (``T.F = F``; ``A`` is kept as it is:
    ``F A`` would have about 9x its non-zeros at a radius of 2 voxels).

    ``stats`` gains ``footprint_radius``, ``footprint_nnz`` (non-zeros of ``F``) and
    ``footprint_seconds``; ``seconds`` includes the time spent here.
    """
    t0 = time.perf_counter()
    F = footprint_matrix(els, radius)
    secs = time.perf_counter() - t0
    stats = dict(T.stats, footprint_radius=float(radius), footprint_nnz=int(F.nnz),
                 footprint_seconds=secs)
    return replace(T, F=F, seconds=T.seconds + secs, stats=stats)
