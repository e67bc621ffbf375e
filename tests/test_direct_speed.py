"""The direct light as one Dr.Jit kernel per pass (solve/direct.py, solve/direct_kernel.py).

* It computes what the previous host-side implementation computed (kept below as the
  reference: same pattern, same rule, each element's pattern under its own digital shift):
  measured max relative difference 6e-9 (Cornell box, resolution 32) and 5e-8 (room, 48),
  from float64 vs float32 summation order; asserted 1e-5.
* Adaptive samples: the elements refined get exactly the fixed quadrature of all the samples,
  the others that of the first pass; against 1024 samples the default (256, first pass 64)
  beats 64 samples everywhere (Cornell box, resolution 16: median 0.084% vs 0.175%, p99 11.0%
  vs 37.3%).
* ``null`` surfaces are passed through (shadow and cosine rays); a null emitter still lights.
* The kernel is compiled once per process: other element counts reuse it.
"""

from __future__ import annotations

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.solve import direct as D
from mitsuba_discrad.voxels.voxelize import voxelize

# -- the previous implementation (host-side numpy per batch), the reference -----------------


def _old_direct_irradiance(mi_scene, p, n, samples, *, seed=0, batch=1 << 22, offset=1e-4,
                           box=None, own=None):
    k = len(p)
    out = np.zeros((k, 3))
    side = int(np.ceil(np.sqrt(samples)))
    m = side * side
    U = D.sample_pattern(m, seed)
    per_batch = max(1, batch // m)
    for start in range(0, k, per_batch):
        stop = min(k, start + per_batch)
        q = stop - start
        idx = np.repeat(np.arange(start, stop), m)
        Uq = _digital_shift(np.tile(U, (q, 1)), idx, seed)
        it = _old_interactions(p, n, idx, Uq, box, offset)
        val, hits = _old_mis_estimate(mi_scene, it, Uq)
        bad = _old_behind_own(mi_scene, it, hits, own, idx, val) if own is not None else None
        out[start:stop] += _old_point_means(val, bad, q, m)
    return out / np.pi


def _digital_shift(Uq, idx, seed):
    """Each row's coordinates with the first 23 bits of their fraction XORed with its
    element's shifts (:func:`.direct_kernel.element_shifts`), as the kernel does, on the bits
    of ``1 + u``: the first four columns in float32, the box's three in float64."""
    from mitsuba_discrad.solve.direct_kernel import element_shifts

    h = element_shifts(int(idx.max()) + 1, seed)[idx] >> np.uint32(1)
    out = np.empty_like(Uq)
    for c in range(7):
        if c < 4:
            one = np.minimum(Uq[:, c].astype(np.float32) + np.float32(1),
                             np.nextafter(np.float32(2), np.float32(0)))
            b = one.view(np.uint32) ^ h[:, c]
            out[:, c] = b.view(np.float32) - np.float32(1)
        else:
            one = np.minimum(Uq[:, c] + 1.0, np.nextafter(2.0, 0.0))
            b = one.view(np.uint64) ^ (h[:, c].astype(np.uint64) << np.uint64(29))
            out[:, c] = b.view(np.float64) - 1.0
    return out


def _points2(Uq, cols):
    import mitsuba as mi

    return mi.Point2f(*(Uq[:, c].astype(np.float32) for c in cols))


def _old_interactions(p, n, idx, Uq, box, offset):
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


def _old_mis_estimate(mi_scene, it, Uq):
    import drjit as dr
    import mitsuba as mi

    frame = mi.Frame3f(it.n)
    ds, spec = mi_scene.sample_emitter_direction(it, _points2(Uq, (0, 1)), False)
    shadow = it.spawn_ray_to(ds.p)
    si1 = mi_scene.ray_intersect(shadow, ray_flags=mi.RayFlags.Minimal, coherent=False)
    cos_e = dr.maximum(dr.dot(it.n, ds.d), 0.0)
    pdf_c = cos_e / dr.pi
    w_e = dr.select(ds.delta, 1.0, dr.square(ds.pdf) / (dr.square(ds.pdf) + dr.square(pdf_c)))
    val = dr.select((ds.pdf > 0) & ~si1.is_valid(), spec * cos_e * w_e, 0.0)
    wo = frame.to_world(mi.warp.square_to_cosine_hemisphere(_points2(Uq, (2, 3))))
    ray2 = it.spawn_ray(wo)
    si = mi_scene.ray_intersect(ray2)
    Le = si.emitter(mi_scene).eval(si)
    pdf_e = mi_scene.pdf_emitter_direction(it, mi.DirectionSample3f(mi_scene, si, it))
    pdf_c2 = dr.maximum(dr.dot(it.n, wo), 0.0) / dr.pi
    w_c = dr.square(pdf_c2) / (dr.square(pdf_c2) + dr.square(pdf_e))
    val += dr.select(pdf_c2 > 0, Le * dr.pi * w_c, 0.0)
    return val, ((si1, shadow.d), (si, ray2.d))


def _old_behind_own(mi_scene, it, hits, own, idx, val):
    import drjit as dr
    import mitsuba as mi

    table = mi_scene.shapes_dr() if len(own) < 4 or own[3] is None else mi.ShapePtr(own[3])
    own_ptr = dr.gather(mi.ShapePtr, table, mi.UInt32(np.asarray(own[0])[idx].astype(np.uint32)))
    sign = mi.Float(np.where(np.asarray(own[1])[idx] == 1, -1.0, 1.0).astype(np.float32))
    bad = mi.Bool(False)
    for hit, d in hits:
        bad |= (hit.is_valid() & (hit.t < own[2]) & (dr.dot(it.n, d) > 0)
                & (sign * dr.dot(hit.n, d) > 0) & (hit.shape == own_ptr))
    dr.eval(val, bad)
    return bad


def _old_point_means(val, bad, q, m):
    arr = np.stack([np.array(val[c]) for c in range(3)], 1).astype(np.float64)
    arr[~np.isfinite(arr)] = 0.0
    arr = arr.reshape(q, m, 3)
    if bad is None:
        return arr.mean(1)
    good = ~np.array(bad).reshape(q, m)
    cnt = good.sum(1)
    mean_good = np.einsum("qm,qmc->qc", good, arr) / np.maximum(cnt, 1)[:, None]
    return np.where(cnt[:, None] > 0, mean_good, arr.mean(1))


# -- the kernel against the reference ------------------------------------------------------


def _setup(name, res):
    scene = load_scene(name)
    els = voxelize(scene, res)
    args = D.incident_args(scene.mi_scene, els, [s.mi_shape for s in scene.shapes])
    return scene, els, args


@pytest.mark.parametrize("name,res", [("cornell-box", 16), ("room", 16)])
def test_kernel_matches_the_host_implementation(name, res):
    """Every sample (first >= samples): the old rule to float32 rounding; the room has curved
    shapes (the lampshade), so its own-surface test is exercised (some points behind)."""
    scene, els, args = _setup(name, res)
    new = D.direct_irradiance(scene.mi_scene, els.p, els.n, 16, first=16, **args)
    old_args = {k: v for k, v in args.items() if k != "cells"}
    old = _old_direct_irradiance(scene.mi_scene, els.p, els.n, 16, **old_args)
    assert old.max() > 0.1
    np.testing.assert_allclose(new, old, rtol=1e-5, atol=1e-9 * old.max())


def test_adaptive_refines_with_the_same_fixed_quadrature():
    """Refined elements hold the all-samples estimate, the others the first pass's."""
    scene, els, args = _setup("cornell-box", 16)
    passes = []
    H = D.direct_irradiance(scene.mi_scene, els.p, els.n, 64, first=16, passes=passes, **args)
    full = D.direct_irradiance(scene.mi_scene, els.p, els.n, 64, first=64, **args)
    first = D.direct_irradiance(scene.mi_scene, els.p, els.n, 16, first=16, **args)
    assert [(j0, mp) for _, j0, mp in passes] == [(0, 16), (16, 48)]
    more = passes[1][0]
    rest = np.setdiff1d(np.arange(len(els)), more)
    assert 0.05 < len(more) / len(els) < 0.6
    np.testing.assert_allclose(H[more], full[more], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(H[rest], first[rest], rtol=1e-9, atol=1e-12)
    # most elements whose first pass is off by > 5% are refined (measured 206 of 229; the rest
    # are fully lit at grazing angles: wall tops right under the ceiling's lamp)
    Y, Y0 = full.mean(1), first.mean(1)
    off = np.abs(Y0 - Y) > 0.05 * np.maximum(Y, 1e-3 * Y.max())
    assert np.isin(np.flatnonzero(off), more).mean() > 0.85


def test_default_adaptive_beats_64_samples():
    """Against 1024 samples (Cornell box, resolution 16), the default (256 samples, first pass
    64) has a lower median and 99th-percentile error per element than 64 for every element
    (measured: median 0.084% vs 0.175%, p99 11.0% vs 37.3%)."""
    scene = load_scene("cornell-box")
    els = voxelize(scene, 16)
    sh = [s.mi_shape for s in scene.shapes]
    ref = D.direct_incident(scene.mi_scene, els, 1024, shapes=sh, first=1024).mean(1)
    lit = ref > 1e-3 * ref.max()

    def err(samples, first=None):
        H = D.direct_incident(scene.mi_scene, els, samples, shapes=sh, first=first).mean(1)
        e = np.abs(H[lit] / ref[lit] - 1)
        return np.median(e), np.percentile(e, 99)

    assert D.DEFAULT_DIRECT_SAMPLES == 256 and D.first_pass(256) == 64
    med, p99 = err(D.DEFAULT_DIRECT_SAMPLES)
    med64, p99_64 = err(64, 64)
    assert med < 0.7 * med64 and p99 < 0.5 * p99_64
    assert med < 0.0012 and p99 < 0.15


# -- null surfaces --------------------------------------------------------------------------


def _null_scene(veils=(), lamp_bsdf="diffuse"):
    import mitsuba as mi

    T = mi.ScalarTransform4f
    bsdf = ({"type": "null"} if lamp_bsdf == "null" else
            {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}})
    d = {"type": "scene", "floor": {"type": "rectangle"},
         "lamp": {"type": "rectangle", "bsdf": bsdf,
                  "to_world": T().translate([0, 0, 1]).rotate([1, 0, 0], 180).scale(0.3),
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 5.0}}}}
    for i, z in enumerate(veils):
        d[f"veil{i}"] = {"type": "rectangle", "bsdf": {"type": "null"},
                         "to_world": T().translate([0, 0, z]).scale(0.8)}
    return mi.load_dict(d)


@pytest.mark.parametrize("veils,lamp", [((0.5,), "diffuse"), ((0.5, 0.7), "diffuse"),
                                        ((), "null"), ((0.5,), "null")])
def test_null_surfaces_let_the_light_through(veils, lamp):
    """A floor under a lamp: null-BSDF planes between them change nothing, and a lamp whose
    own BSDF is null still lights (measured: within 4e-4 relative; without the pass-through
    the veiled floor read 0 under the veil)."""
    g = np.linspace(-0.9, 0.9, 7)
    X, Y = np.meshgrid(g, g)
    p = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    n = np.tile([0.0, 0.0, 1.0], (len(p), 1))
    ref = D.direct_irradiance(_null_scene(), p, n, 64, first=64)
    H = D.direct_irradiance(_null_scene(veils, lamp), p, n, 64, first=64)
    assert ref.min() > 0.05
    np.testing.assert_allclose(H, ref, rtol=1e-3)


# -- compiled once -------------------------------------------------------------------------


def test_kernel_is_compiled_once_for_any_size():
    """Two solves' direct light with other element counts and other refined sets: the second
    compiles nothing (Dr.Jit's kernel cache: every size is an opaque scalar)."""
    import drjit as dr

    scene = load_scene("cornell-box")
    sh = [s.mi_shape for s in scene.shapes]
    D.direct_incident(scene.mi_scene, voxelize(scene, 12), 64, shapes=sh)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history_clear()
        D.direct_incident(scene.mi_scene, voxelize(scene, 14), 64, shapes=sh)
        jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(jit) == 2 and all(k["cache_hit"] for k in jit)


def test_bench_times_the_direct_light_against_its_rays():
    """``bench.direct_vs_rays``: the rays counted are those of both passes."""
    from mitsuba_discrad.solve.bench import direct_vs_rays

    scene = load_scene("cornell-box")
    els = voxelize(scene, 12)
    r = direct_vs_rays(scene, els, 64, repeats=1)
    k = len(els)
    assert r["rays"] == 2 * (k * 16 + round(r["refined"] * k) * 48)
    assert r["direct_seconds"] > 0 and r["cast_seconds"] > 0 and r["ratio"] > 0


def test_pattern_is_kept_on_disk(tmp_path, monkeypatch):
    """``sample_pattern`` computes the Sobol' points once and keeps them on disk (a later
    process reads the file instead of importing scipy.stats): bit-identical to
    ``sobol_pattern``; a damaged file is computed again and rewritten; a valid one is read."""
    from mitsuba_discrad.transport.sampling import sobol_pattern

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(D, "_PATTERNS", {})
    ref = sobol_pattern(64, 7, 3)
    U = D.sample_pattern(64, 3)
    f = D._pattern_file(64, 3)
    assert f.is_file() and f.is_relative_to(tmp_path)
    assert np.array_equal(U, ref) and np.array_equal(np.load(f), ref)
    np.save(f, np.full_like(ref, 2.0))  # out of [0, 1): damaged
    monkeypatch.setattr(D, "_PATTERNS", {})
    assert np.array_equal(D.sample_pattern(64, 3), ref) and np.array_equal(np.load(f), ref)
    np.save(f, 0.5 * ref)  # valid: read as it is
    monkeypatch.setattr(D, "_PATTERNS", {})
    assert np.array_equal(D.sample_pattern(64, 3), 0.5 * ref)
    U2 = D.sample_pattern(64, 3)  # this process's copy: callers may change theirs
    U2[:] = 0
    assert np.array_equal(D.sample_pattern(64, 3), 0.5 * ref)
