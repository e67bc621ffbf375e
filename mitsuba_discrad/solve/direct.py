r"""First-shot direct light: each element's reflected radiance from the emitters, sampled.

With few discrete directions a small light source is seen along only a handful of them, and the
direct light it casts breaks into stripes and blotches (the *ray effect*).  The classical remedy
is to shoot the direct light once, accurately, and to leave only the interreflections to the
discrete directions:

.. math::  L = E + D + \rho\, A\, (L - E), \qquad
           D_i = \frac{\rho_i}{\pi} \int L_e(\omega)\, \cos\theta_i \, V \, d\omega

``D`` is estimated against the original Mitsuba scene with two strategies combined by multiple
importance sampling (power heuristic): Mitsuba's emitter sampling with a shadow ray (area lights,
every other emitter, environments too), and cosine-distributed rays that meet an emitter (which
keeps the variance bounded where a receiver touches an emitter, e.g. perpendicular plates sharing
an edge: emitter sampling alone read 1-3% low there); ``samples`` samples per element, their
origins spread over the element.  Every element uses the same ``samples`` points (a scrambled
Sobol' set, :func:`sample_pattern`), each element under its own random *digital shift* (the
first 23 bits of every coordinate XORed with a hash of the element, :mod:`.direct_kernel`): a
digital shift keeps the set's strata, so each element's quadrature is as good as the shared
pattern's, and the elements' errors are independent.  Measured on the Cornell box at resolution
64, against two 4096-sample solves with other seeds: median relative error per element 0.068%
without the shift, 0.066% with it (90th percentile 0.72% / 0.75%, 99th 10.4% / 10.4%, in
penumbrae); the largest error of a lit shape's mean 0.082% / 0.019%.  Without it the one
quadrature rule's error was a bias of whole surfaces where the light is near (issue 14): on the
inside of a lampshade 1-30 cm from its lamp (the room's, cut in three bands), at 2^15 random
points against a 2^22-sample cosine-sampling reference, the top band read +4.6% / +2.2% / +0.3%
with 16 / 64 / 256 samples, and with the shift +0.3% / +0.25% / +0.2%.  (Earlier, against 1024
samples of the same unshifted pattern, independent stratified samples per element had a median
error of 0.44%.)

Samples go where visibility varies: a first pass gives every element the pattern's first
``first`` points (:func:`first_pass`: a quarter of ``samples``, a power of two); an element
whose first pass saw the emitter samples partly lit and partly not (a penumbra, a shadow edge,
a light crossing its horizon), or some of its points behind its own surface, gets the other
points too, and so does every element in a neighbouring voxel (a penumbra's fringe that the
first pass saw all lit or all dark).  A refined element gets exactly the all-samples quadrature,
the others that of the first pass.  Cornell box, resolution 64, against 1024 samples (median /
99th percentile / max per element): 64 samples 0.091% / 25.3% / 102%; the default, 256 with a
first pass of 64 (28% of the elements refined), 0.067% / 10.3% / 78%, in 1.85x the rays of 64
samples; 64 with a first pass of 16, 0.28% / 25.3% / 102% in 0.45x the rays.  The kernel
(:mod:`.direct_kernel`) runs at ray-casting speed: 1.2-1.5x the time of ``ray_test`` on its
shadow rays and ``ray_intersect`` on its cosine rays, cast alone (``bench.direct_vs_rays``).

Mitsuba's emitter sampling handles every emitter type (area lights, textured ones by their
texture, point, spot with a texture, projector, directional, constant, envmap, sunsky).  Delta
lights (point, spot, projector, directional) *need* this (they have no elements or directions to
be gathered from); for area lights and the environment it is optional (``--direct discrete``
keeps the seed's pure gathering: the environment is then gathered along the discrete directions,
:func:`environment_radiance`).
"""

from __future__ import annotations

import numpy as np

from ..transport.sampling import sobol_pattern
from ..voxels.voxelize import Elements
from .direct_kernel import _B, _LIT, _NB, _S, pass_sums, setup

DIRECT_MODES = ("shoot", "discrete")
DEFAULT_DIRECT_SAMPLES = 256
#: The first pass's share of the samples (:func:`first_pass`).
FIRST_SHARE = 4
#: Samples per kernel launch: bounds the launch size only (no per-sample storage).
BATCH_SAMPLES = 1 << 26


def sample_pattern(m: int, seed: int = 0) -> np.ndarray:
    """The sample points every element shares, (m, 7) float64 in [0, 1).

    Columns 0-1: emitter sample, 2-3: cosine direction, 4-6: origin in the element's box.  A
    scrambled Sobol' sequence (Owen scrambling, ``seed``): its first ``m`` points stratify the
    light's and the hemisphere's squares.  All elements use the *same* points, so that the
    estimate's error is a smooth function of the receiver (a fixed quadrature) instead of
    independent noise per element, which the display would show as voxel-sized speckle and
    the adaptive subdivision would chase.

    The points are kept on disk (:func:`_pattern_file`) once computed: they depend only on
    ``m``, ``seed`` and scipy's version, and computing them imports ``scipy.stats`` (0.5-1 s
    in a fresh process, more than the direct light's kernels take on the Cornell box).
    """
    key = (int(m), int(seed))
    if key not in _PATTERNS:
        _PATTERNS[key] = _load_or_make_pattern(*key)
    return _PATTERNS[key].copy()


#: (m, seed) -> pattern, this process's copies of :func:`sample_pattern`
_PATTERNS: dict = {}
_DIMS = 7


def _pattern_file(m: int, seed: int):
    """``$XDG_CACHE_HOME/mitsuba-discrad/patterns/sobol-<m>x7-s<seed>-scipy<version>.npy``
    (``~/.cache`` without ``XDG_CACHE_HOME``), or None where no cache folder can be named."""
    import os
    from pathlib import Path

    import scipy

    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except RuntimeError:  # no home directory
        return None
    return (base / "mitsuba-discrad" / "patterns"
            / f"sobol-{m}x{_DIMS}-s{seed}-scipy{scipy.__version__}.npy")


def _load_or_make_pattern(m: int, seed: int) -> np.ndarray:
    """The pattern from its file when that holds a valid one, else computed (and written, if
    the folder is writable: a failure to write only costs the next process the computation)."""
    import os

    path = _pattern_file(m, seed)
    if path is not None:
        try:
            U = np.load(path, allow_pickle=False)
            if U.shape == (m, _DIMS) and U.dtype == np.float64 and np.all((U >= 0) & (U < 1)):
                return U
        except (OSError, ValueError, EOFError):
            pass
    U = sobol_pattern(m, _DIMS, seed)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npy")
            np.save(tmp, U)
            os.replace(tmp, path)
        except OSError:
            pass
    return U


def direct_irradiance(mi_scene, p: np.ndarray, n: np.ndarray, samples: int = DEFAULT_DIRECT_SAMPLES,
                      *, seed: int = 0, batch: int = BATCH_SAMPLES,
                      offset: float = 1e-4, box: tuple[np.ndarray, np.ndarray] | None = None,
                      own: tuple[np.ndarray, np.ndarray, float] | None = None,
                      first: int | None = None, cells: np.ndarray | None = None,
                      passes: list | None = None) -> np.ndarray:
    """``(1/pi) integral Le cos V d omega`` at points ``p`` (k, 3) with normals ``n`` (k, 3).

    Parameters
    ----------
    samples : int
        Samples per point (rounded up to a square; the same points for every element).
    offset : float
        Shadow-ray origin offset along the normal (scene units).
    box : ((k, 3), (k, 3)) float, optional
        Extent of each point's element: shadow rays then start at points spread over the
        element (uniform in the box, projected on the element's plane), so that the estimate
        is the element's mean, not its centroid's value.
    own : ((k,) int, (k,) int, float[, list]), optional
        Each point's own shape (index into ``mi_scene.shapes()``, or into the list given as
        fourth item: a shape an instance placed is not in the scene's list), its side (0
        front, 1 back) and a distance ``r``.  A sample point spread over a curved surface's
        element can fall *behind* the surface (the box's points are projected on the element's
        mean plane); a ray from it that meets its own shape, on the point's side, from behind,
        within ``r``,
        shows that, and the point is left out of the mean (the inside of the room's lampshade
        read 20% dark).  An element with no point left keeps the mean over all.
    first : int, optional
        Samples of the first pass (the pattern's first ``first`` points, every element); only
        the elements it finds partly lit (:func:`_refine`) get the other ``samples - first``
        points.  Default :func:`first_pass`; ``first >= samples``: every element gets all.
    cells : (k, 3) int, optional
        Each point's voxel: the refined elements are then those whose voxel or a neighbouring
        one (26-neighbourhood) holds an element the first pass found partly lit (a penumbra
        is wider than what one element's first samples see: this catches its fringes).
    batch : int
        Samples per kernel launch (the kernel keeps no per-sample storage: this only bounds
        the launch size).
    passes : list, optional
        Each pass's (element indices, first pattern row, rows) is appended to it.

    Returns
    -------
    (k, 3) float64
    """
    k = len(p)
    if k == 0 or samples <= 0 or not mi_scene.emitters():
        return np.zeros((k, 3))
    side = int(np.ceil(np.sqrt(samples)))
    m = side * side
    m0 = first_pass(m) if first is None else min(m, max(1, int(first)))
    ctx = setup(mi_scene, p, n, sample_pattern(m, seed), box, own, offset, seed)
    passes = [] if passes is None else passes
    passes.append((np.arange(k), 0, m0))
    sums = pass_sums(ctx, *passes[-1], batch)
    count = np.full(k, float(m0))
    if m0 < m:
        more = np.flatnonzero(_dilate(_refine(sums, m0), cells))
        if len(more):
            passes.append((more, m0, m - m0))
            sums[more] += pass_sums(ctx, *passes[-1], batch)
            count[more] = m
    return _means(sums, count, own is not None) / np.pi


def first_pass(m: int) -> int:
    """The default first pass for ``m`` samples: the largest power of two <= ``m / 4`` (the
    Sobol' points are balanced at powers of two), all ``m`` below 64."""
    return m if m < 16 * FIRST_SHARE else 1 << int(np.log2(m // FIRST_SHARE))


def _refine(sums: np.ndarray, m0: int) -> np.ndarray:
    """Elements whose first pass (``m0`` samples) shows that visibility varies over them: some
    emitter samples lit and some not (a penumbra, a shadow edge, a light at the horizon), or
    some points behind their own surface and some not."""
    lit, bad = sums[:, _LIT], sums[:, _NB]
    return ((lit > 0) & (lit < m0)) | ((bad > 0) & (bad < m0))


def _dilate(refine: np.ndarray, cells: np.ndarray | None) -> np.ndarray:
    """``refine`` grown to every point whose cell is within one cell (26-neighbourhood) of a
    refined point's cell (separable: along x, then y, then z; on a dense grid of the cells'
    bounding box where it is small, else on sorted keys)."""
    if cells is None or not refine.any():
        return refine
    c = np.asarray(cells, np.int64)
    c = c - c.min(0) + 1
    dims = c.max(0) + 2
    if np.prod(dims) <= 1 << 24:
        g = np.zeros(dims, bool)
        g[tuple(c[refine].T)] = True
        for ax in range(3):
            lo, hi = [slice(None)] * 3, [slice(None)] * 3
            lo[ax], hi[ax] = slice(0, -1), slice(1, None)
            grown = g.copy()
            grown[tuple(lo)] |= g[tuple(hi)]
            grown[tuple(hi)] |= g[tuple(lo)]
            g = grown
        return g[tuple(c.T)]
    stride = np.cumprod(np.r_[1, dims[:2]])
    keys = np.unique(c[refine] @ stride)
    for s in stride:
        keys = np.unique(np.concatenate([keys - s, keys, keys + s]))
    key = c @ stride
    at = np.minimum(np.searchsorted(keys, key), len(keys) - 1)
    return keys[at] == key


def _means(sums: np.ndarray, count: np.ndarray, own: bool) -> np.ndarray:
    """Each element's mean over its ``count`` samples (the sums of the first and any refining
    pass added), leaving out the samples behind their surface where any is left."""
    mean = sums[:, _S] / count[:, None]
    if not own:
        return mean
    good = count - sums[:, _NB]
    return np.where(good[:, None] > 0, (sums[:, _S] - sums[:, _B]) / np.maximum(good, 1)[:, None],
                    mean)


def environment_radiance(mi_scene, directions: np.ndarray) -> np.ndarray:
    """The radiance of the scene's environment emitter seen looking along ``directions``.

    What a ray of direction ``d`` that leaves the scene gathers (Mitsuba's miss: the emitter
    evaluated at an interaction with ``wi = -d``).

    Parameters
    ----------
    directions : (k, 3) float
        Unit directions (world space).

    Returns
    -------
    (k, 3) float64
        Zero where the scene has no environment.
    """
    import drjit as dr
    import mitsuba as mi

    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    env = mi_scene.environment()
    if env is None or len(d) == 0:
        return np.zeros((len(d), 3))
    si = dr.zeros(mi.SurfaceInteraction3f, len(d))
    si.wi = mi.Vector3f(*(-d[:, c].astype(np.float32) for c in range(3)))
    si.t = dr.inf
    val = env.eval(si)
    dr.eval(val)
    # (a constant environment's value comes back with width 1)
    out = np.stack([np.broadcast_to(np.array(val[c], dtype=np.float64), len(d))
                    for c in range(3)], 1)
    out[~np.isfinite(out)] = 0.0
    return out


def direct_incident(mi_scene, els: Elements, samples: int = DEFAULT_DIRECT_SAMPLES, *,
                    seed: int = 0, shapes=None, first: int | None = None) -> np.ndarray:
    """Direct irradiance / pi of every element (its mean over the element), (n, 3) float64.

    ``shapes``: the Mitsuba shape of each entry of ``els.shape_ids`` (the scene model's
    shapes), so that samples behind their own surface are left out (see
    :func:`direct_irradiance`); without it shapes are matched by id, where ids match.
    """
    return direct_irradiance(mi_scene, els.p, els.n, samples, seed=seed, first=first,
                             **incident_args(mi_scene, els, shapes))


def incident_args(mi_scene, els: Elements, shapes=None) -> dict:
    """:func:`direct_irradiance`'s ``offset``, ``box``, ``own`` and ``cells`` for ``els``."""
    mi_shapes = list(mi_scene.shapes())
    if shapes is not None:
        where = {id(s): i for i, s in enumerate(mi_shapes)}
        index = [where.get(id(s)) for s in shapes]
    else:
        by_id = {s.id(): i for i, s in enumerate(mi_shapes)}
        index = [by_id.get(sid) for sid in els.shape_ids]
    table = None
    if shapes is not None:
        # a shape an instance placed is not in mi_scene.shapes(); a ray that meets any
        # instance of it reports that shape: its own-surface test compares with it
        extra = [s for s in dict.fromkeys(shapes, None) if id(s) not in where]
        if extra:
            table = mi_shapes + extra
            where.update({id(s): len(mi_shapes) + k for k, s in enumerate(extra)})
            index = [where.get(id(s)) for s in shapes]
    own = None
    if len(index) == len(els.shape_ids) and all(i is not None for i in index):
        own = (np.array(index)[els.shape], els.side, 2.0 * els.grid.h, table)
    return {"offset": 1e-3 * els.grid.h, "box": (els.box_min, els.box_max), "own": own,
            "cells": els.ijk}


def direct_radiance(mi_scene, els: Elements, samples: int = DEFAULT_DIRECT_SAMPLES, *,
                    seed: int = 0) -> np.ndarray:
    """``D = rho * direct irradiance / pi`` for every element, (n, 3) float64."""
    return els.rho * direct_incident(mi_scene, els, samples, seed=seed)
