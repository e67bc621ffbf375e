"""The direct light's kernel: one Dr.Jit kernel per pass, every sample of every element in it.

A sample index ``i`` of a pass maps to its element (``i // rows``) and to its row of the
shared pattern (:func:`.direct.sample_pattern`) by integer arithmetic on a ``dr.arange``; the
elements' data, the pattern and the own-shape table are uploaded once (:func:`setup`) and
gathered; each sample's estimate is added into its element's sums by ``dr.scatter_reduce``
(packet-local reduction, then one atomic), so no per-sample array is ever stored and the only
readback is the sums at the end of the pass.  Every size (elements, rows, first row, launch
offset) enters as an opaque scalar: the kernel's source does not depend on them, and Dr.Jit
compiles it once per process (and caches it on disk) whatever the scene's size.

Rays: a shadow ray is ``ray_test`` (any hit, the cheapest query), plus a short closest-hit ray
only where something lies within the own-surface distance; a cosine ray is a preliminary
intersection, its surface interaction computed only where it meets an emitter (or the
environment) or its own shape.  A pure ``null`` surface (no lobe but the null one) is passed
through, as Mitsuba's path tracer does: shadow rays continue past it, cosine rays too, picking
up the emission of a null emitter on the way (:func:`_trace`).
"""

from __future__ import annotations

import numpy as np

#: Sums kept per element: the estimate (3), the samples lit by emitter sampling, and over
#: the samples behind their own surface (with ``own`` only) the estimate (3) and their count.
_S, _LIT, _B, _NB = slice(0, 3), 3, slice(4, 7), 7
_NSUMS = 8
#: Null surfaces a ray passes through at most before it counts as blocked.
MAX_NULL_HITS = 16
#: the largest float32 / float64 below 2
_BELOW_2_F32 = float(np.nextafter(np.float32(2), np.float32(0)))
_BELOW_2_F64 = float(np.nextafter(2.0, 0.0))


def setup(mi_scene, p, n, U, box, own, offset: float, seed: int = 0) -> dict:
    """The elements, the shared pattern and the own-shape data as Dr.Jit arrays (uploaded
    once; every kernel launch gathers from them)."""
    import drjit as dr
    import mitsuba as mi

    def f64(a):
        a = np.asarray(a, np.float64)
        return mi.Vector3d(*(a[:, c] for c in range(3))) if a.ndim == 2 else mi.Float64(a)

    ctx = {"scene": mi_scene, "p": f64(p), "n": f64(n),
           "n32": mi.Normal3f(*(np.asarray(n)[:, c].astype(np.float32) for c in range(3))),
           "U32": [mi.Float(U[:, c].astype(np.float32)) for c in range(4)],
           "U64": f64(U[:, 4:7]), "box": None if box is None else (f64(box[0]), f64(box[1])),
           "offset": dr.opaque(mi.Float64, offset), "own": None,
           "shifts": [mi.UInt32(c) for c in element_shifts(len(p), seed).T]}
    shapes = list(mi_scene.shapes())
    if own is not None:
        table = shapes if len(own) < 4 or own[3] is None else list(own[3])
        shapes = shapes + table
        ctx["own"] = (mi.ShapePtr(table), mi.UInt32(np.asarray(own[0]).astype(np.uint32)),
                      mi.Float(np.where(np.asarray(own[1]) == 1, -1.0, 1.0).astype(np.float32)),
                      dr.opaque(mi.Float, own[2]))
    # per shape (by its registry id, what a ShapePtr holds): 1 emitter, 2 pure null BSDF
    ids = [int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s))[0]) for s in shapes]
    kind = np.zeros(max(ids, default=0) + 1, np.uint32)
    for i, s in zip(ids, shapes, strict=True):
        kind[i] = (1 if s.is_emitter() else 0) | (2 if s.bsdf() is not None
                                                   and _is_null(s.bsdf()) else 0)
    ctx["kind"] = (mi.UInt32(kind), dr.opaque(mi.UInt32, len(kind)))
    ctx["null"] = bool((kind & 2).any())
    ctx["instances"] = any(s.class_name() == "Instance" for s in mi_scene.shapes())
    return ctx


def _is_null(bsdf):
    """A pure ``null`` BSDF (no lobe but the null one): light passes straight through."""
    import mitsuba as mi

    F = mi.BSDFFlags
    return (bsdf.flags() & int(F.All)) == int(F.Null)


def pass_sums(ctx: dict, elems: np.ndarray, j0: int, mp: int, batch: int) -> np.ndarray:
    """Sums (:data:`_S` ...) over pattern rows ``j0 .. j0 + mp`` for the elements ``elems``,
    (q, 8) float64: one kernel per launch, every size an opaque scalar (the same kernel for
    any element count, pass or batch), one readback at the end."""
    import drjit as dr
    import mitsuba as mi

    q = len(elems)
    elems = mi.UInt32(np.asarray(elems, np.uint32))

    own = ctx["own"] is not None
    out = [dr.zeros(mi.Float64, q) for _ in range(_NSUMS if own else _LIT + 1)]
    dr.eval(out)
    step = max(mp, batch // mp * mp)
    mp_o, j0_o = dr.opaque(mi.UInt32, mp), dr.opaque(mi.UInt32, j0)
    for start in range(0, q * mp, step):
        i = dr.arange(mi.UInt32, min(step, q * mp - start)) + dr.opaque(mi.UInt32, start)
        el = i // mp_o
        row = i - el * mp_o + j0_o
        val, lit, bad = _sample(ctx, dr.gather(mi.UInt32, elems, el), row)
        val = [mi.Float64(dr.select(dr.isfinite(v), v, 0.0)) for v in val]
        add = val + [mi.Float64(dr.select(lit, 1.0, 0.0))]
        if own:
            add += [dr.select(bad, v, 0.0) for v in val] + [mi.Float64(dr.select(bad, 1.0, 0.0))]
        for target, v in zip(out, add, strict=True):
            dr.scatter_reduce(dr.ReduceOp.Add, target, v, el, mode=dr.ReduceMode.Local)
        dr.eval(out)
    sums = np.zeros((q, _NSUMS))
    sums[:, :len(out)] = np.stack([np.array(v) for v in out], 1)
    return sums


def _sample(ctx: dict, e, row):
    """Sample ``row`` of the pattern at element ``e``: its estimate (Color3f), whether the
    emitter sample was lit (unblocked, above the horizon, nonzero), whether the point lies
    behind its own surface."""
    import drjit as dr
    import mitsuba as mi

    # the element's own random digital shift of the shared pattern (its coordinates' first
    # 23 bits XORed with a hash of the element): each element's points stay a stratified set
    # (a digital shift keeps the Sobol' net's strata), and their errors are independent
    # between elements (one pattern for all made its error a smooth bias of whole surfaces)
    h = [dr.gather(mi.UInt32, c, e) for c in ctx["shifts"]]
    U = [_xor_shift(dr.gather(mi.Float, u, row), h[k], mi.Float)
         for k, u in enumerate(ctx["U32"])]
    b = dr.gather(mi.Vector3d, ctx["U64"], row)
    b = mi.Vector3d(*(_xor_shift(b[k], h[4 + k], mi.Float64) for k in range(3)))
    it = _interactions(ctx, e, b)
    near = None
    if ctx["own"] is not None:
        table, index, side_sign, r = ctx["own"]
        own_ptr = dr.gather(mi.ShapePtr, table, dr.gather(mi.UInt32, index, e))

        def near(t, shape):  # a hit that may show the point behind its own surface
            return (t < r) & (shape == own_ptr)
    val, lit, hits = _mis_estimate(ctx, it, U, near)
    bad = mi.Bool(False)
    if near is not None:
        bad = _behind_own(it, hits, near, dr.gather(mi.Float, side_sign, e))
    return val, lit, bad


def element_shifts(k: int, seed: int = 0) -> np.ndarray:
    """The digital shifts of ``k`` elements' patterns, (k, 7) uint32 under 2^24: SplitMix64 of
    ``(seed, element, coordinate)`` (computed once on the host; the kernel gathers them, which
    costs less than hashing per sample: TEA in the kernel made the direct light 10-15%
    slower; with these and the XOR on the bits of ``1 + u`` it is 7-9% slower than without a
    shift, measured 1.45-1.50x the time of casting its rays alone against 1.34-1.37x, one
    process, Cornell box at 64)."""
    x = (np.arange(k, dtype=np.uint64)[:, None] * np.uint64(7) + np.arange(7, dtype=np.uint64)
         + np.uint64((int(seed) * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019) % (1 << 64)))
    with np.errstate(over="ignore"):
        z = x * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z ^= z >> np.uint64(31)
    return (z >> np.uint64(40)).astype(np.uint32)


def _xor_shift(u, h, Float):
    """``u`` in [0, 1) with the first 23 bits of its fraction XORed with ``h`` (UInt32 under
    2^24, its top 23 bits; the bits below kept): a random digital shift, on the bits of
    ``1 + u`` (whose exponent is fixed: its mantissa is ``u``'s binary fraction)."""
    import drjit as dr
    import mitsuba as mi

    # 1 + u below 2 (u within half an ulp of 1 would round up to it)
    if Float is mi.Float:
        one_u = dr.minimum(u + 1.0, _BELOW_2_F32)
        bits = dr.reinterpret_array(mi.UInt32, one_u) ^ (h >> 1)
        return dr.reinterpret_array(mi.Float, bits) - 1.0
    one_u = dr.minimum(u + 1.0, _BELOW_2_F64)
    bits = dr.reinterpret_array(mi.UInt64, one_u) ^ (mi.UInt64(h >> 1) << 29)
    return dr.reinterpret_array(mi.Float64, bits) - 1.0


def _interactions(ctx: dict, e, u):
    """Shadow-ray origins of the samples at elements ``e`` with box coordinates ``u`` (float64,
    as on the host before): spread over the element's box (projected on its plane) when
    given, lifted by ``offset`` along the normal."""
    import drjit as dr
    import mitsuba as mi

    p = dr.gather(mi.Vector3d, ctx["p"], e)
    n = dr.gather(mi.Vector3d, ctx["n"], e)
    if ctx["box"] is not None:
        lo = dr.gather(mi.Vector3d, ctx["box"][0], e)
        hi = dr.gather(mi.Vector3d, ctx["box"][1], e)
        x = lo + u * (hi - lo)
        d = x - p
        p = x - (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) * n
    p = p + ctx["offset"] * n
    it = dr.zeros(mi.Interaction3f, dr.width(e))
    it.p = mi.Point3f(p)
    it.n = dr.gather(mi.Normal3f, ctx["n32"], e)
    return it


def _trace(ctx: dict, ray, near=None, to=None, it=None, weight=None, active=True):
    """The first hit along ``ray`` that is not a pure ``null`` surface, as (valid, t, normal,
    shape): those it passes through (as Mitsuba's path tracer does),
    ``to`` being a shadow ray's target.  With ``weight``, also the emitted radiance met on the
    way (at null emitters, at the final hit or the environment), each weighted by
    ``weight(pdf of emitter sampling from it)``; else that radiance is 0.  The surface
    interaction is computed only where needed: emitters, null surfaces, and hits that
    ``near(t, shape)`` marks (the normal is not meaningful elsewhere).  ``active``: the rays
    cast (elsewhere no hit)."""
    import drjit as dr
    import mitsuba as mi

    F = mi.RayFlags
    flags = F.Minimal if weight is None else F.Minimal | F.UV | F.ShadingFrame
    mi_scene, passthrough = ctx["scene"], ctx["null"]
    env = weight is not None and mi_scene.environment() is not None

    def classify(valid, t, shape, active):
        sid = dr.reinterpret_array(mi.UInt32, shape)
        kind = dr.gather(mi.UInt32, ctx["kind"][0], sid, valid & (sid < ctx["kind"][1]))
        need = mi.Bool(False) if near is None else valid & near(t, shape)
        nul = valid & ((kind & 2) != 0)
        if passthrough:
            need |= nul
        em = None
        if weight is not None:
            em = active & ((valid & ((kind & 1) != 0)) | (~valid if env else False))
            need |= em
        return need, nul, em

    def hit(ray, active):
        pi = mi_scene.ray_intersect_preliminary(ray, coherent=False, active=active)
        valid = pi.is_valid()
        need, nul, em = classify(valid, pi.t, pi.shape, active)
        # a preliminary hit on an instance names no shape (pi.shape is null): the surface
        # interaction gives the shapegroup's shape, for the own-surface test and the kind
        inst = (valid & (dr.reinterpret_array(mi.UInt32, pi.instance) != 0)
                if ctx["instances"] else mi.Bool(False))
        si = pi.compute_surface_interaction(ray, flags, active & (need | inst))
        shape = pi.shape
        if ctx["instances"]:
            shape = dr.select(inst, si.shape, pi.shape)
            _, nul, em = classify(valid, pi.t, shape, active)
        Le = mi.Color3f(0.0)
        if weight is not None:
            Le = si.emitter(mi_scene, em).eval(si, em)
            ds = mi.DirectionSample3f(mi_scene, si, it)
            Le = dr.select(em, Le * weight(mi_scene.pdf_emitter_direction(it, ds, em)), 0.0)
        return (valid, pi.t, si.n, shape), si, nul, Le

    h, si, nul, Le = hit(ray, mi.Bool(active))
    if not passthrough:
        return h, Le

    def step(p, n, d, valid, t, nrm, shape, Le, active, k):
        o = dr.zeros(mi.Interaction3f, dr.width(p))
        o.p, o.n = p, n
        (v2, t2, n2, s2), si2, nul2, L2 = hit(o.spawn_ray(d) if to is None
                                              else o.spawn_ray_to(to), active)
        valid, t = dr.select(active, v2, valid), dr.select(active, t + t2, t)
        nrm, shape = dr.select(active, n2, nrm), dr.select(active, s2, shape)
        p, n = dr.select(active, si2.p, p), dr.select(active, si2.n, n)
        active &= nul2 & (k < MAX_NULL_HITS)
        return p, n, d, valid, t, nrm, shape, Le + L2, active, k + 1

    _, _, _, *h, Le, _, _ = dr.while_loop(
        (si.p, si.n, ray.d, *h, Le, nul, mi.UInt32(1)), lambda *st: st[-2], step)
    return tuple(h), Le


def _shadow(ctx: dict, ray, near=None):
    """Whether a shadow ray is blocked (``ray_test``: any hit, the cheapest query; no null
    surface in the scene), and for the own-surface test its first hit within ``r`` (a short
    ray: the test looks no further)."""
    import drjit as dr
    import mitsuba as mi

    blocked = ctx["scene"].ray_test(ray, coherent=False)
    if near is None:
        return blocked, None
    short = mi.Ray3f(ray)
    short.maxt = dr.minimum(ray.maxt, ctx["own"][3])
    # closest-hit queries cost more than any-hit ones: only where something is that near
    close = ctx["scene"].ray_test(short, coherent=False, active=blocked)
    (valid, t, n, shape), _ = _trace(ctx, short, near, active=close)
    return blocked, (valid & close, t, n, shape)


def _mis_estimate(ctx: dict, it, U, near=None):
    """Emitter sampling and cosine sampling combined by the power heuristic: the estimate of
    ``integral Le cos V d omega`` per sample (Color3f), whether the emitter sample is lit, and
    each strategy's (hit, ray direction)."""
    import drjit as dr
    import mitsuba as mi

    mi_scene = ctx["scene"]
    frame = mi.Frame3f(it.n)
    # strategy 1: emitter sampling with our own shadow ray, MIS against cosine sampling
    ds, spec = mi_scene.sample_emitter_direction(it, mi.Point2f(U[0], U[1]), False)
    shadow = it.spawn_ray_to(ds.p)
    if ctx["null"]:
        hit1, _ = _trace(ctx, shadow, near, to=ds.p)
        blocked = hit1[0]
    else:
        blocked, hit1 = _shadow(ctx, shadow, near)
    cos_e = dr.maximum(dr.dot(it.n, ds.d), 0.0)
    pdf_c = cos_e / dr.pi
    w_e = dr.select(ds.delta, 1.0, dr.square(ds.pdf) / (dr.square(ds.pdf) + dr.square(pdf_c)))
    val = dr.select((ds.pdf > 0) & ~blocked, spec * cos_e * w_e, 0.0)
    lit = dr.max(val) > 0
    # strategy 2: cosine-distributed directions that happen to meet an emitter
    wo = frame.to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(U[2], U[3])))
    ray2 = it.spawn_ray(wo)
    pdf_c2 = dr.maximum(dr.dot(it.n, wo), 0.0) / dr.pi

    def weight(pdf_e):
        return dr.pi * dr.square(pdf_c2) / (dr.square(pdf_c2) + dr.square(pdf_e))

    hit2, Le = _trace(ctx, ray2, near, it=it, weight=weight)
    val += dr.select(pdf_c2 > 0, Le, 0.0)
    hits = ((hit2, ray2.d),) if hit1 is None else ((hit1, shadow.d), (hit2, ray2.d))
    return val, lit, hits


def _behind_own(it, hits, near, sign):
    """Whether each sample point lies behind its own surface (see ``own`` in
    :func:`direct_irradiance`): ``near`` marks the hits on its own shape within ``r``."""
    import drjit as dr
    import mitsuba as mi

    # a ray into the sample's hemisphere that meets the sample's own shape, on the
    # sample's side, from behind, within r: the sample point lies behind its surface (a ray
    # below the horizon proves nothing: it contributes 0 anyway, and Mitsuba starts it behind
    # the sample's plane)
    bad = mi.Bool(False)
    for (valid, t, n, shape), d in hits:
        bad |= valid & near(t, shape) & (dr.dot(it.n, d) > 0) & (sign * dr.dot(n, d) > 0)
    return bad
