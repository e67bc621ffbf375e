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
by about ``R``; the display's transfer kernel blurs by as much), and about 0.1 s at resolution 64
(``F`` has ~10 non-zeros per row against ~120 for ``A``).

The default radius is 2 voxels.  Measured (``reports/subdivision/``, 160x160 at 64 spp against two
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
from scipy.spatial import cKDTree

from ..voxels.voxelize import Elements
from . import Transport

#: Normals of averaged elements must agree this well, and each centroid must lie this close to
#: the other's tangent plane (voxel sizes).
MIN_COS = 0.9
PLANE_TOL = 0.25
#: The disc's radius is at most this fraction of sqrt(surface area / pi) (shape and side).
SURFACE_FRACTION = 0.25
#: Default radius (voxel sizes, ``--footprint``); 0 turns the footprint off.
DEFAULT_FOOTPRINT = 2.0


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
    rows, cols, rad = [np.arange(n)], [np.arange(n)], [np.full(n, R)]
    key = els.shape.astype(np.int64) * 2 + els.side
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    for idx in np.split(order, bounds):
        if len(idx) < 2:
            continue
        # the disc must stay small against its surface (a lampshade a few voxels tall would be
        # averaged rim to rim): radius at most SURFACE_FRACTION of the radius of a disc of the
        # surface's area
        Rs = min(R, SURFACE_FRACTION * np.sqrt(els.area[idx].sum() / np.pi))
        pairs = cKDTree(els.p[idx]).query_pairs(Rs, output_type="ndarray")
        if not len(pairs):
            continue
        i, j = idx[pairs[:, 0]], idx[pairs[:, 1]]
        # the same plane: a curved surface (the inside of a lampshade) keeps its own gathers
        off = np.maximum(np.abs(np.einsum("ij,ij->i", els.p[j] - els.p[i], els.n[i])),
                         np.abs(np.einsum("ij,ij->i", els.p[i] - els.p[j], els.n[j])))
        ok = (np.einsum("ij,ij->i", els.n[i], els.n[j]) > MIN_COS) & (off <= PLANE_TOL * els.grid.h)
        i, j = i[ok], j[ok]
        rows += [i, j]
        cols += [j, i]
        rad += [np.full(len(i), Rs)] * 2
    r, c = np.concatenate(rows), np.concatenate(cols)
    Rr = np.concatenate(rad)
    d2 = np.sum((els.p[r] - els.p[c]) ** 2, axis=1) / (Rr * Rr)
    w = els.area[c] * np.clip(1.0 - d2, 0.0, 1.0) ** 2
    F = sp.csr_matrix((w, (r, c)), shape=(n, n))
    s = np.asarray(F.sum(axis=1)).ravel()
    return (sp.diags(1.0 / np.maximum(s, 1e-300)) @ F).tocsr()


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
