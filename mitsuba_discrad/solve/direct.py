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
Sobol' set, :func:`sample_pattern`), so the estimate is one fixed quadrature rule and its error
varies smoothly from element to element.  Measured on the Cornell box at resolution 64, 64 samples,
against 1024: median relative error per element 0.09% (independent stratified samples per
element: 0.44%); the 99th percentile (penumbrae, partly hidden elements) is alike, 27% against
34%.

Mitsuba's emitter sampling handles every emitter type (area lights, textured ones by their
texture, point, spot with a texture, projector, directional, constant, envmap, sunsky).  Delta
lights (point, spot, projector, directional) *need* this (they have no elements or directions to
be gathered from); for area lights and the environment it is optional (``--direct discrete``
keeps the seed's pure gathering: the environment is then gathered along the discrete directions,
:func:`environment_radiance`).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..voxels.voxelize import Elements

DIRECT_MODES = ("shoot", "discrete")
DEFAULT_DIRECT_SAMPLES = 64


def sample_pattern(m: int, seed: int = 0) -> np.ndarray:
    """The sample points every element shares, (m, 7) float64 in [0, 1).

    Columns 0-1: emitter sample, 2-3: cosine direction, 4-6: origin in the element's box.  A
    scrambled Sobol' sequence (Owen scrambling, ``seed``): its first ``m`` points stratify the
    light's and the hemisphere's squares.  All elements use the *same* points, so that the
    estimate's error is a smooth function of the receiver (a fixed quadrature) instead of
    independent noise per element, which the display would show as voxel-sized speckle and
    the adaptive subdivision would chase.
    """
    from scipy.stats import qmc

    sob = qmc.Sobol(7, scramble=True, seed=seed)
    with warnings.catch_warnings():  # balance is best at powers of two; any m is allowed
        warnings.simplefilter("ignore", UserWarning)
        U = sob.random(m)
    return np.minimum(U, 1.0 - 2.0**-24)  # float32 must stay below 1


def direct_irradiance(mi_scene, p: np.ndarray, n: np.ndarray, samples: int = DEFAULT_DIRECT_SAMPLES,
                      *, seed: int = 0, batch: int = 1 << 22,
                      offset: float = 1e-4, box: tuple[np.ndarray, np.ndarray] | None = None,
                      own: tuple[np.ndarray, np.ndarray, float] | None = None
                      ) -> np.ndarray:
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

    Returns
    -------
    (k, 3) float64
    """
    k = len(p)
    out = np.zeros((k, 3))
    if k == 0 or samples <= 0:
        return out
    if not mi_scene.emitters():
        return out
    side = int(np.ceil(np.sqrt(samples)))
    m = side * side
    U = sample_pattern(m, seed)
    per_batch = max(1, batch // m)
    for start in range(0, k, per_batch):
        stop = min(k, start + per_batch)
        q = stop - start
        idx = np.repeat(np.arange(start, stop), m)
        Uq = np.tile(U, (q, 1))
        it = _interactions(p, n, idx, Uq, box, offset)
        val, hits = _mis_estimate(mi_scene, it, Uq)
        bad = _behind_own(mi_scene, it, hits, own, idx, val) if own is not None else None
        out[start:stop] += _point_means(val, bad, q, m)
    return out / np.pi


def _points2(Uq: np.ndarray, cols):
    import mitsuba as mi

    return mi.Point2f(*(Uq[:, c].astype(np.float32) for c in cols))


def _interactions(p, n, idx, Uq, box, offset: float):
    """Shadow-ray origins of the samples ``idx`` (into ``p``): spread over the element's box
    (projected on its plane) when given, lifted by ``offset`` along the normal."""
    import drjit as dr
    import mitsuba as mi

    pp = p[idx]
    if box is not None:
        lo, hi = box[0][idx], box[1][idx]
        x = lo + Uq[:, 4:7] * (hi - lo)
        pp = x - np.einsum("ij,ij->i", x - pp, n[idx])[:, None] * n[idx]
    pp = pp + offset * n[idx]
    it = dr.zeros(mi.Interaction3f, len(idx))
    it.p = mi.Point3f(*(pp[:, c].astype(np.float32) for c in range(3)))
    it.n = mi.Normal3f(*(n[idx, c].astype(np.float32) for c in range(3)))
    return it


def _mis_estimate(mi_scene, it, Uq):
    """Emitter sampling and cosine sampling combined by the power heuristic: the estimate of
    ``integral Le cos V d omega`` per sample (Color3f), and each strategy's (hit, ray direction)."""
    import drjit as dr
    import mitsuba as mi

    frame = mi.Frame3f(it.n)
    # strategy 1: emitter sampling with our own shadow ray, MIS against cosine sampling
    ds, spec = mi_scene.sample_emitter_direction(it, _points2(Uq, (0, 1)), False)
    shadow = it.spawn_ray_to(ds.p)
    si1 = mi_scene.ray_intersect(shadow, ray_flags=mi.RayFlags.Minimal, coherent=False)
    cos_e = dr.maximum(dr.dot(it.n, ds.d), 0.0)
    pdf_c = cos_e / dr.pi
    w_e = dr.select(ds.delta, 1.0, dr.square(ds.pdf) / (dr.square(ds.pdf) + dr.square(pdf_c)))
    val = dr.select((ds.pdf > 0) & ~si1.is_valid(), spec * cos_e * w_e, 0.0)
    # strategy 2: cosine-distributed directions that happen to meet an emitter
    wo = frame.to_world(mi.warp.square_to_cosine_hemisphere(_points2(Uq, (2, 3))))
    ray2 = it.spawn_ray(wo)
    si = mi_scene.ray_intersect(ray2)
    Le = si.emitter(mi_scene).eval(si)
    pdf_e = mi_scene.pdf_emitter_direction(it, mi.DirectionSample3f(mi_scene, si, it))
    pdf_c2 = dr.maximum(dr.dot(it.n, wo), 0.0) / dr.pi
    w_c = dr.square(pdf_c2) / (dr.square(pdf_c2) + dr.square(pdf_e))
    val += dr.select(pdf_c2 > 0, Le * dr.pi * w_c, 0.0)
    return val, ((si1, shadow.d), (si, ray2.d))


def _behind_own(mi_scene, it, hits, own, idx, val):
    """Whether each sample point lies behind its own surface (see ``own`` in
    :func:`direct_irradiance`), evaluated together with ``val``."""
    import drjit as dr
    import mitsuba as mi

    # a ray into the sample's hemisphere that meets the sample's own shape, on the
    # sample's side, from behind, within own[2]: the sample point lies behind its
    # surface (see ``own``; a ray below the horizon proves nothing: it contributes 0
    # anyway, and Mitsuba starts it behind the sample's plane)
    table = mi_scene.shapes_dr() if len(own) < 4 or own[3] is None else mi.ShapePtr(own[3])
    own_ptr = dr.gather(mi.ShapePtr, table, mi.UInt32(np.asarray(own[0])[idx].astype(np.uint32)))
    sign = mi.Float(np.where(np.asarray(own[1])[idx] == 1, -1.0, 1.0).astype(np.float32))
    bad = mi.Bool(False)
    for hit, d in hits:
        bad |= (hit.is_valid() & (hit.t < own[2]) & (dr.dot(it.n, d) > 0)
                & (sign * dr.dot(hit.n, d) > 0) & (hit.shape == own_ptr))
    dr.eval(val, bad)
    return bad


def _point_means(val, bad, q: int, m: int) -> np.ndarray:
    """Mean of the ``m`` samples of each of ``q`` points, (q, 3) float64, leaving out the samples
    behind their surface (``bad``) where any is left."""
    arr = np.stack([np.array(val[c]) for c in range(3)], 1).astype(np.float64)
    arr[~np.isfinite(arr)] = 0.0
    arr = arr.reshape(q, m, 3)
    if bad is None:
        return arr.mean(1)
    good = ~np.array(bad).reshape(q, m)
    cnt = good.sum(1)
    mean_good = np.einsum("qm,qmc->qc", good, arr) / np.maximum(cnt, 1)[:, None]
    return np.where(cnt[:, None] > 0, mean_good, arr.mean(1))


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
                    seed: int = 0, shapes=None) -> np.ndarray:
    """Direct irradiance / pi of every element (its mean over the element), (n, 3) float64.

    ``shapes``: the Mitsuba shape of each entry of ``els.shape_ids`` (the scene model's
    shapes), so that samples behind their own surface are left out (see
    :func:`direct_irradiance`); without it shapes are matched by id, where ids match.
    """
    offset = 1e-3 * els.grid.h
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
    return direct_irradiance(mi_scene, els.p, els.n, samples, seed=seed, offset=offset,
                             box=(els.box_min, els.box_max), own=own)


def direct_radiance(mi_scene, els: Elements, samples: int = DEFAULT_DIRECT_SAMPLES, *,
                    seed: int = 0) -> np.ndarray:
    """``D = rho * direct irradiance / pi`` for every element, (n, 3) float64."""
    return els.rho * direct_incident(mi_scene, els, samples, seed=seed)
