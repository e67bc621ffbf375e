r"""Caustics: direct light that reaches diffuse surfaces through or off specular ones, by photons.

The radiosity moves light diffusely between elements, and its first shot (:mod:`.direct`) casts
shadow rays that stop at any surface: light off a mirror, through a glass sphere or a window pane
(a ``conductor``, ``dielectric``, ``thindielectric`` or ``null`` surface: material classes
``delta`` and ``none``, :mod:`..scene.materials`) never reaches the diffuse elements.  This module
shoots that light from the emitters, as Mitsuba's particle tracer does:

* photons from Mitsuba's own ``Scene.sample_emitter_ray`` (every emitter type: area, point,
  spot, projector, directional, constant, envmap, sunsky; its weight is the emitter's power
  over the sample's density, so that ``sum(weight) / N`` estimates the scene's emitted flux);
* traced vectorised, one Dr.Jit kernel per bounce (:func:`trace_photons`): at a hit whose
  BSDF has no diffuse or glossy lobe (purely delta, or null) Mitsuba's BSDF is sampled in
  importance mode (``TransportMode.Importance``: no radiance scaling at refraction) and the
  photon goes on with ``throughput *= weight`` (a null surface passes it straight through);
* at a hit with a diffuse or glossy lobe (what the radiosity has elements for), if the photon
  met a delta surface since it left the emitter (or its last diffuse bounce), its flux is
  deposited on the element there.  Photons that reach a diffuse surface directly are the
  direct light, already in ``H`` (:mod:`.direct`), as are those that only passed pure ``null``
  surfaces (the direct light's rays pass them): neither is deposited;
* then, with ``indirect`` (the solve's choice where the transport has no specular links,
  :mod:`..transport.specular`), the photon goes on by Mitsuba's BSDF sampling (Russian
  roulette), so that light a diffuse surface reflects onto a mirror or into glass is deposited
  where it lands too (paths ``L (D|S)* D S+ D``; the radiosity's own lines stop at specular
  elements, so nothing is counted twice); without it it stops (paths ``L S+ D`` only, the
  links carrying the rest).  At most ``max_depth`` interactions.

The element of a hit: its voxel (``els.grid``), the elements there of the same Mitsuba shape
(matched by the shape's registry id; the shapes an instance places report the shapegroup's
shape, and the voxel tells the instances apart), of the side the photon arrives from, whose
normal is closest to the side's normal at the hit; where the voxel has none (a tessellated
sphere's elements lie inside Mitsuba's analytic one), the nearest such element in the 3x3x3
neighbourhood.  Its irradiance over pi is then

.. math::  H^c_i = \frac{1}{\pi A_i} \sum_{k \to i} \Phi_k, \qquad
           \Phi_k = \frac{w_k\, \beta_k}{N}

with ``w`` the emitter sample's weight, ``beta`` the specular chain's throughput and ``N`` the
photon count.  Its noise: the relative standard deviation of an element's estimate is about
``1 / sqrt(photons deposited there)`` (a chain of equal weights), see :func:`auto_photons`.

The solve then takes the photons' density over each element's footprint disc (the receiver
footprint ``F`` of :mod:`..transport.footprint`, :func:`disc_density`): ``F H^c``, whose
``A_k`` weights cancel the ``1 / A_k`` above, is the flux that lands in the disc over the
disc's area.  Per element, ``A_i`` is only as good as the voxelisation's samples: an element
that is a sliver of a facet (a wall a sixth of a voxel past a voxel face) can hold no
scan-conversion sample, and its area is then the token weight of its edge samples, hundreds of
times too small, while the photons land on its true area.  In a room lit through a window (a
``thindielectric`` pane, daylight outside; a scene written outside the project), at 32 voxels
(R 4) the largest such element read about 900 times its wall's irradiance and the room's shapes
came out 2.1-4.6x path's mean radiance, at 64 voxels 1.06-1.30x; over the disc -3.2% .. +4.2%
and -2.8% .. +4.7% (2^21 samples per shape; ``tests/test_caustics.py`` has a copy of the room).

The deposits themselves are kept too (:func:`caustic_photons`, :class:`CausticPhotons`: hit
point, shape, side, front normal, flux ``Phi_k``; at most ``MAX_STORED_PHOTONS``, a uniform
random subset with its flux scaled up where there are more): the display's caustic map
(:mod:`..display.caustic_map`) estimates the caustic at the display vertices from them, sharper
than the voxels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..voxels.locate import locate
from ..voxels.voxelize import Elements

#: ``Params.specular``: photons through delta/null surfaces (``on``) or none (``off``)
SPECULAR_MODES = ("on", "off")
DEFAULT_MAX_DEPTH = 8
#: photons per element in the auto rule (:func:`auto_photons`), and its bounds
PHOTONS_PER_ELEMENT = 64
MIN_PHOTONS = 1 << 18
MAX_PHOTONS = 1 << 23
#: photons traced per Dr.Jit launch
BATCH = 1 << 21
#: material classes the photons pass through (:func:`.scene.materials.classify_bsdf`)
SPECULAR_CLASSES = ("delta", "none")
#: deposits kept for the display's caustic map (:class:`CausticPhotons`; 28 bytes each)
MAX_STORED_PHOTONS = 500_000


@dataclass
class CausticPhotons:
    """The deposited caustic photons: ``p`` (k, 3) hit points, ``n`` (k, 3) the shape's front
    geometric normal there, ``shape`` (k,) shape index (into ``Elements.shape_ids``), ``side``
    (k,) 0 front / 1 back (the side the photon arrived on), ``flux`` (k, 3) ``Phi_k`` (the
    emitter weight times the chain's throughput over the photons shot, scaled by
    ``deposited / k`` where a subset was kept): ``sum(flux)`` over an area is the caustic flux
    it receives (the units of ``pi A H``)."""

    p: np.ndarray
    n: np.ndarray
    shape: np.ndarray
    side: np.ndarray
    flux: np.ndarray

    def __len__(self) -> int:
        return len(self.p)

    def memory_bytes(self) -> int:
        return sum(x.nbytes for x in (self.p, self.n, self.shape, self.side, self.flux))


def auto_photons(n_elements: int) -> int:
    """The default photon count: ``PHOTONS_PER_ELEMENT`` per element, within
    ``[MIN_PHOTONS, MAX_PHOTONS]``.

    The share of the photons that meets a specular surface is the share of the emitted flux
    that does: an element under a caustic that takes a fraction ``f`` of the scene's flux gets
    about ``f N`` photons, relative noise ``1 / sqrt(f N)``.
    """
    return int(np.clip(PHOTONS_PER_ELEMENT * int(n_elements), MIN_PHOTONS, MAX_PHOTONS))


def has_specular(model) -> bool:
    """Whether any shape of the scene model is purely specular or null (the photons' only
    way to matter): the solve skips the photons otherwise."""
    return any(s.material in SPECULAR_CLASSES for s in model.shapes)


def caustic_incident(mi_scene, els: Elements, shapes, photons: int, seed: int = 0,
                     max_depth: int = DEFAULT_MAX_DEPTH, indirect: bool = True,
                     stats: dict | None = None) -> np.ndarray:
    """Caustic irradiance / pi of every element, (n, 3) float64 (the units of ``H``).

    Parameters
    ----------
    mi_scene : mitsuba.Scene
    els : Elements
    shapes : list of mitsuba.Shape
        The Mitsuba shape of each entry of ``els.shape_ids`` (the scene model's shapes; a
        shape an instance placed: the shapegroup's shape).
    photons : int
        Photons shot (> 0).
    seed : int
    max_depth : int
        Longest chain of specular (or null) interactions followed.
    stats : dict, optional
        Filled with ``photons``, ``specular`` (photons that met a specular surface and then
        stopped at a diffuse or glossy one), ``deposited`` (of those, the ones given to an
        element) and ``lost`` (no element found: one-sided backs, shapes left out).

    Returns
    -------
    (n, 3) float64
    """
    return caustic_photons(mi_scene, els, shapes, photons, seed, max_depth, indirect, stats,
                           keep=0)[0]


def caustic_photons(mi_scene, els: Elements, shapes, photons: int, seed: int = 0,
                    max_depth: int = DEFAULT_MAX_DEPTH, indirect: bool = True,
                    stats: dict | None = None, keep: int = MAX_STORED_PHOTONS):
    """:func:`caustic_incident` and the deposits: ``(H_c, CausticPhotons or None)``.

    ``keep``: the most deposits kept (0: none, the second item is None); where more were
    deposited a uniform random subset is kept, its flux scaled by ``deposited / keep`` (an
    unbiased estimate of the same irradiance, noisier).
    """
    H_c = np.zeros((len(els), 3))
    kept = []
    st = {"photons": int(photons), "specular": 0, "deposited": 0, "lost": 0}
    if photons > 0 and len(els) and mi_scene.emitters():
        rid = np.array([_registry_id(s) for s in shapes], np.int64)
        done = 0
        while done < photons:
            n = min(BATCH, photons - done)
            p, n_geo, d, sid, flux = trace_photons(mi_scene, n, seed + done, max_depth,
                                                   indirect)
            st["specular"] += len(p)
            idx = deposit_elements(els, rid, p, n_geo, d, sid)
            ok = idx >= 0
            st["deposited"] += int(ok.sum())
            for c in range(3):
                H_c[:, c] += np.bincount(idx[ok], flux[ok, c], minlength=len(els))
            if keep > 0:
                e = idx[ok]
                kept.append((p[ok].astype(np.float32), n_geo[ok].astype(np.float32),
                             els.shape[e].astype(np.int32), els.side[e].astype(np.int8),
                             (flux[ok] / float(photons)).astype(np.float32)))
            done += n
        H_c /= float(photons) * np.pi * np.maximum(els.area, 1e-300)[:, None]
    st["lost"] = st["specular"] - st["deposited"]
    if stats is not None:
        stats.update(st)
    return H_c, (_keep_photons(kept, keep, seed) if keep > 0 else None)


def disc_density(H_c: np.ndarray, F) -> np.ndarray:
    """``F H_c``: the caustic irradiance of every element over its footprint disc (``F`` the
    row-stochastic footprint, :func:`..transport.footprint.footprint_matrix`; ``H_c`` as it is
    when ``F`` is None, the footprint off), (n, 3).

    ``F_ik = A_k K_ik / sum_j A_j K_ij`` and ``H_c,k = Phi_k / (pi A_k)`` (``Phi_k`` the flux
    deposited on element ``k``), so ``(F H_c)_i = sum_k K_ik Phi_k / (pi sum_k A_k K_ik)``: the
    photons' flux in the disc over its area, whatever the area of each element.
    """
    if F is None:
        return H_c
    return np.asarray(F @ H_c)


def _keep_photons(parts: list, keep: int, seed: int) -> CausticPhotons:
    """The deposits of every batch as one :class:`CausticPhotons`, at most ``keep`` of them (a
    uniform random subset, flux scaled by ``total / keep``)."""
    if not parts:
        z = np.zeros((0, 3), np.float32)
        return CausticPhotons(z, z.copy(), np.zeros(0, np.int32), np.zeros(0, np.int8), z.copy())
    cat = [np.concatenate([q[k] for q in parts]) for k in range(5)]
    if len(cat[0]) > keep:
        sel = np.sort(np.random.default_rng(seed).choice(len(cat[0]), keep, replace=False))
        scale = len(cat[0]) / keep
        cat = [x[sel] for x in cat]
        cat[4] = (cat[4] * scale).astype(np.float32)
    return CausticPhotons(*cat)


def _registry_id(shape) -> int:
    """The Dr.Jit registry id of a Mitsuba shape (what a hit's ``si.shape`` holds)."""
    import drjit as dr
    import mitsuba as mi

    return int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])


def trace_photons(mi_scene, n: int, seed: int, max_depth: int = DEFAULT_MAX_DEPTH,
                  indirect: bool = True):
    """Shoot ``n`` photons; their deposits (a diffuse or glossy hit reached through at least
    one delta interaction since the emitter or the last diffuse or glossy bounce) as numpy
    arrays: hit point ``p`` (k, 3), geometric normal ``n`` (k, 3, the shape's front side),
    photon direction ``d`` (k, 3), the hit shape's registry id ``sid`` (k,) and the photon's
    ``w * beta`` (k, 3; not yet divided by the count).

    A wavefront loop, one Dr.Jit kernel per bounce (the same kernel every bounce), the photons
    still alive compacted in between, the deposits of each bounce read back: a photon deposits
    at every diffuse hit after a specular chain, which one symbolic loop could not hand back
    without a buffer of ``n * max_depth`` slots.  With ``indirect`` photons go on from diffuse
    and glossy hits by Mitsuba's BSDF sampling (Russian roulette on the throughput), so that
    light that left a diffuse surface and then met a mirror or glass is deposited too (paths
    ``L (D|S)* D S+ D``); else they stop at the first one.
    """
    import drjit as dr
    import mitsuba as mi

    rng = mi.PCG32(n, initstate=mi.UInt64((seed * 0x9E3779B97F4A7C15 + 0x853C49E6748FEA9B)
                                            % (1 << 64)),
                   initseq=dr.arange(mi.UInt64, n))
    ray, w0, _ = mi_scene.sample_emitter_ray(
        0.0, rng.next_float32(), mi.Point2f(rng.next_float32(), rng.next_float32()),
        mi.Point2f(rng.next_float32(), rng.next_float32()), True)
    state = [mi.Ray3f(ray), mi.Spectrum(w0), mi.Bool(False), rng]
    out = []
    for depth in range(max_depth + 1):
        dep, state, alive = _bounce(mi_scene, *state, last=depth == max_depth,
                                    indirect=indirect)
        # (.numpy(): np.array with a dtype converts a Dr.Jit array element by element)
        out.append([x.numpy().astype(np.int64 if k == 3 else np.float64)
                    for k, x in enumerate(dep)])
        if alive == 0:
            break
    if not out or sum(len(o[3]) for o in out) == 0:
        z = np.zeros((0, 3))
        return z, z, z, np.zeros(0, np.int64), z
    cat = [np.concatenate([o[k] for o in out], axis=-1) for k in range(5)]
    return cat[0].T, cat[1].T, cat[2].T, cat[3], cat[4].T


def _bounce(scene, ray, beta, spec, rng, last: bool, indirect: bool):
    """One bounce of every live photon: ``(deposits, next state, photons alive)``.

    ``spec``: the photon met a delta surface since the emitter or its last diffuse/glossy hit
    (a pure ``null`` surface alone leaves it direct light: :mod:`.direct` passes those).  The
    deposits are Dr.Jit arrays ``(p, n, d, shape id, w beta)`` of the photons that stop here
    after a specular chain (compacted)."""
    import drjit as dr
    import mitsuba as mi

    F = mi.BSDFFlags
    si = scene.ray_intersect(ray)
    valid = si.is_valid()
    bsdf = si.bsdf(ray)
    smooth = mi.has_flag(bsdf.flags(), F.Smooth)
    here = valid & smooth & spec
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    go = valid & (~smooth | indirect) & (not last)
    bs, w = bsdf.sample(ctx, si, rng.next_float32(), mi.Point2f(rng.next_float32(),
                                                               rng.next_float32()), go)
    beta2 = beta * w
    # Russian roulette at diffuse/glossy bounces: survive with the probability of the
    # bounce's weight (its largest channel, at most 0.95), so that the flux stays about even
    q = dr.select(smooth, dr.minimum(dr.max(w), 0.95), 1.0)
    go &= (bs.pdf > 0) & (dr.max(beta2) > 0) & (rng.next_float32() < q)
    beta2 = beta2 / dr.select(smooth, q, 1.0)
    # a pure null surface (no lobe but null) is the direct light's to pass (:mod:`.direct`);
    # a thindielectric's transmission is sampled as a null lobe too, but it is Fresnel-weighted
    pure_null = (bsdf.flags() & int(F.All)) == int(F.Null)
    spec2 = dr.select(smooth, False, spec | ~pure_null)
    ray2 = si.spawn_ray(si.to_world(bs.wo))
    idx = dr.compress(here)
    dep = [dr.gather(type(x), x, idx) for x in
           (si.p, mi.Vector3f(si.n), ray.d, dr.reinterpret_array(mi.UInt32, si.shape), beta)]
    keep = dr.compress(go)
    nxt = [dr.gather(type(x), x, keep) for x in (ray2, beta2, spec2)]
    rng2 = mi.PCG32(rng)
    rng2.state = dr.gather(mi.UInt64, rng.state, keep)
    rng2.inc = dr.gather(mi.UInt64, rng.inc, keep)
    dr.eval(dep, nxt, rng2)
    return dep, nxt + [rng2], dr.width(keep)


def deposit_elements(els: Elements, rid: np.ndarray, p: np.ndarray, n: np.ndarray,
                     d: np.ndarray, sid: np.ndarray) -> np.ndarray:
    """The element each photon hit lands on, (k,) int64, -1 where there is none.

    Parameters
    ----------
    els : Elements
    rid : (S,) int
        Registry id of the Mitsuba shape of each entry of ``els.shape_ids``.
    p, n, d : (k, 3) float
        Hit points, geometric (front) normals, photon directions.
    sid : (k,) int
        Registry id of the shape hit.

    In the hit's voxel: the elements of the same shape and of the side the photon arrives from
    (``d . n > 0``: the back), the one whose normal is closest to that side's normal (and
    facing it); else the nearest such element in the 3x3x3 neighbourhood
    (:func:`..voxels.locate.locate`, matching shapes by registry id: a hit on a shape an
    instance placed matches that shape's elements of any instance).
    """
    back = np.einsum("ij,ij->i", d, n) > 0
    return locate(els, p, np.where(back[:, None], -n, n), sid, back.astype(np.int64),
                  el_shape=rid[els.shape])
