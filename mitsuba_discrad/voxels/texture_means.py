r"""A textured shape's elements take the texture's mean over their own part of the surface.

Voxelisation (:mod:`.voxelize`) reads a shape's reflectance at its samples, a few per voxel; a
reflectance texture finer than the sample spacing aliases there: the element's mean is a few
point values, not the texture's mean over the element.  Here the element reflectance of every
textured shape is the area mean of the texture over the element's part of its facets,

.. math::  \rho_e = \frac{\sum_{x \in e} a_x\, \rho(x)}{\sum_{x \in e} a_x},

over an area-uniform set of points ``x`` on every facet of the shape (the centroids of
``n x n`` equal sub-triangles, :func:`..scene.materials.subtriangle_centroids`, each of area
``a_x = A_f / n^2``), each point binned into the element its facet's samples there belong to
(the same voxel, shape and orientation key, :func:`.voxelize._element_keys`).  About
:data:`POINTS_PER_SAMPLE` points per sample of the shape, at least :data:`MIN_POINTS` and at most
:data:`MAX_POINTS`; an element none of whose points falls in it (a sliver) keeps its samples'
mean.

Measured (issue 14, the bundled ``textured-room``; the texture's area mean from 2^16 points per
facet, :func:`..scene.materials.mean_reflectance`): the element-area mean of the elements'
reflectance against it, point samples -> these means: the wood floor +2.8 to +3.5% -> under
0.1% at resolutions 32 to 96; the framed picture (a 128 x 96 bitmap with a border, on a
1.2 m x 0.9 m rectangle) +5.2 / +5.2 / +6.5% at 32 and -1.3 / -2.2 / -2.5% at 64 -> under 0.1%.
A first attempt, each sample's ``delta x delta`` patch averaged by sub-points, fixed the floor
but left the picture at +3.9 / +4.4 / +5.1% and -1.6 / -2.2 / -2.4%: the patches of the samples
along a facet's border are cut by it, and the cells whose centre lies outside the facet have no
sample at all, so a border unlike the middle (the picture's frame) was weighed wrong.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene.materials import eval_reflectance, subtriangle_centroids
from ..scene.model import SceneModel

#: points of the texture per sample of a textured shape (:func:`element_means`)
POINTS_PER_SAMPLE = 64
#: at least / at most this many points per textured shape
MIN_POINTS = 1 << 16
MAX_POINTS = 1 << 21


def element_means(scene: SceneModel, fshape: np.ndarray, fface: np.ndarray, T: np.ndarray,
                  A: np.ndarray, tri: np.ndarray, key_of, ekeys: np.ndarray,
                  area: np.ndarray):
    """The texture's area mean over each element of every textured shape.

    Parameters
    ----------
    scene : SceneModel
    fshape, fface : (m,) int
        Shape of every facet and its index in the shape (:func:`.voxelize._faces`).
    T : (m, 3, 3) float64
        The facets' corners.
    A : (m,) float64
        The facets' areas.
    tri : (s,) int64
        Facet of every sample (the shape's sample count sets the number of points).
    key_of : callable((k,) facet, (k, 3) point) -> (k,) int64
        The element key of points on facets (:func:`.voxelize._element_keys`' keys).
    ekeys : (ne,) int64
        The elements' keys, sorted.
    area : (ne,) float64
        The elements' areas from their samples (their sum over the elements given points is
        kept: points in a sliver with no element are dropped, 0.5% of the textured room's
        floor at resolution 48).

    Returns
    -------
    idx : (k,) int64
        Elements of textured shapes that hold points.
    rho : (k, 3) float64
        Their reflectance: the area mean of the texture over the element.
    area : (k,) float64
        Their area: the points' (the facets' part in the element, scaled to the samples' sum
        over these elements), where the samples' counts quantise it (the mean over the shape
        weighs its elements by it).
    """
    idx, out, areas = [], [], []
    counts = np.bincount(fshape[tri], minlength=len(scene.shapes)) if len(tri) else \
        np.zeros(len(scene.shapes), np.int64)
    for si, s in enumerate(scene.shapes):
        if not s.textured or s.material == "none":
            continue
        faces = np.flatnonzero(fshape == si)
        if not len(faces):
            continue
        budget = min(max(POINTS_PER_SAMPLE * int(counts[si]), MIN_POINTS), MAX_POINTS)
        n = max(1, math.floor(math.sqrt(budget / len(faces))))  # at most the budget
        bary = subtriangle_centroids(n)
        k = len(bary)
        f = np.repeat(faces, k)
        b = np.tile(bary, (len(faces), 1))
        P = np.einsum("kj,kjd->kd", b, T[f])
        rho = eval_reflectance(s, fface[f], b)
        a = A[f] / k
        key = key_of(f, P)
        e = np.minimum(np.searchsorted(ekeys, key), len(ekeys) - 1)
        ok = ekeys[e] == key
        e, a, rho = e[ok], a[ok], rho[ok]
        ne = len(ekeys)
        wsum = np.bincount(e, weights=a, minlength=ne)
        has = np.flatnonzero(wsum > 0)
        sums = np.stack([np.bincount(e, weights=a * rho[:, c], minlength=ne) for c in range(3)],
                        1)
        idx.append(has)
        out.append(sums[has] / wsum[has, None])
        areas.append(wsum[has] * (area[has].sum() / max(wsum[has].sum(), 1e-300)))
    if not idx:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0)
    return np.concatenate(idx), np.concatenate(out), np.concatenate(areas)
