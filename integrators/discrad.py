r"""The hybrid ``discrad`` integrator: radiosity for diffuse light, ray tracing for the rest.

.. _integrator-discrad:

Hybrid discrete radiosity (:monosp:`discrad`)
----------------------------------------------

.. pluginparameters::

 * - solution
   - |string|
   - Solution directory written by ``discrad solve``. When given, its per-vertex radiance is
     attached to the scene's meshes (matched by shape id and vertex positions; a mismatch is an
     error). When omitted, the meshes must already carry the ``vertex_Lin`` attribute (scenes
     built by ``discrad render``). (Default: none)
 * - max_depth
   - |int|
   - Longest chain of specular/glossy bounces followed. (Default: 8)
 * - glossy
   - |string|
   - ``trace``: glossy lobes are sampled and followed like specular ones; ``radiosity``: they are
     treated as diffuse (they take the precomputed radiance, weighted by their albedo).
     (Default: ``trace``)
 * - direct
   - |string|
   - ``radiosity``: the direct light too comes from the solution (``vertex_Lin``); ``render``:
     it is rendered per pixel, by Mitsuba's emitter sampling with a shadow ray at every diffuse
     or glossy hit, combined by MIS (power heuristic) with BSDF sampling as in Mitsuba's
     ``path``, every emitter type; the diffuse lobe then takes only the *indirect* incident
     radiance of the solution (``vertex_LinInd``: solutions written before it are refused).
     (Default: ``radiosity``)
 * - emitter_samples
   - |int|
   - With ``direct=render``: emitter samples (each with its shadow ray) per diffuse or glossy
     hit, combined with BSDF sampling by the power heuristic with the sample counts (Veach's
     multi-sample model). More of them lower the direct light's noise for the price of shadow
     rays only (the camera ray, the lookups and the gather are shared). (Default: one per
     emitter of the scene, at most 4: one sample picks one emitter, and with several lights
     most of the direct light's noise is which one it picked; measured on the glossy plates of
     ``benchmarks/glossy_plates.py``, 4 spheres and a constant sky, 128x128, 64 spp: relMSE
     1.38e-3 with 1 in 1.33 s, 5.5e-4 with 4 in 1.76 s; on the Cornell box's single light 4
     samples change nothing, 1.41e-4 against 1.37e-4 denoised, for 1.8x the time)
 * - gather
   - |int|
   - Final gather: ``N >= 1`` rays, sampled from the diffuse lobe, at every camera-visible
     diffuse hit (the camera ray's hit and hits after delta bounces only); each ray's hit
     gives the radiosity's *outgoing* diffuse radiance (its interpolated ``vertex_Lin`` times
     its diffuse lobe) instead of the receiver's own interpolated incident radiance. ``0``: no
     gather (the receiver's ``vertex_Lin`` / ``vertex_LinInd``). (Default: 0)
 * - gather_min_distance
   - |float|
   - Short-ray rule of the gather: a gather ray that hits a surface nearer than this (world
     units) takes the receiver's own interpolated incident radiance instead of the hit's (at
     contacts and in corners the radiosity is only voxel-accurate, and the hit's value would
     bring the voxel error back). ``0`` turns the rule off. ``discrad render`` sets it to
     ``c h`` (``h`` the solution's voxel size, ``c = GATHER_MIN_VOXELS``, ``render/images.py``:
     0, the rule off, since c = 0.5, 1, 2 measured a higher error at contacts and overall).
     (Default: ``c h`` of ``solution``; without one it must be given)
 * - gather_glossy
   - |string|
   - A gather ray that lands on a surface with a delta or traced glossy lobe: ``receiver``:
     that lobe's part is the lobe's albedo (one sample of it) times the receiver's own incident
     radiance (a mirror then passes on what the receiver sees), plus, on a glossy lobe, the
     emitters' light it reflects there (one emitter sample with a shadow ray: a spot on a
     rough metal sphere lit the floor around it 3% too dark without), ``diffuse``: only the hit's
     diffuse radiosity part is taken (a mirror is black: its reflection is lost). Either way
     the hit's diffuse part is its radiosity. Measured on ``cornell-box-specular`` (128x128,
     gather 4, 64 spp): relMSE 5.5e-3, brightness 0.985 (receiver) against 6.4e-3, 0.957
     (diffuse). (Default: ``receiver``)
 * - facets
   - |bool|
   - Draw the facet edges of the meshes over the image (the seed's facet view). (Default: false)
 * - facet_width
   - |float|
   - Width of the facet lines in pixels. (Default: 1.0)
 * - hide_emitters
   - |bool|
   - Hide directly visible emitters. (Default: false)

This is the seed's ray-traced display mode. One camera ray per sample; at every hit:

* emitters are evaluated as Mitsuba does (area lights on the surface, the environment on a miss);
* the *diffuse* part of the BSDF is not traced: one sample of its diffuse lobe gives the weight
  ``f cos / pdf`` (``rho`` for a Lambertian surface, Mitsuba's Fresnel-weighted base for
  ``plastic``), applied to the Gouraud-interpolated incident radiance ``vertex_Lin`` of the
  radiosity solution;
* the *delta* part (and the glossy part with ``glossy=trace``) is sampled with Mitsuba's BSDF and
  followed: reflection and transparency rays, recursively, up to ``max_depth``.

With ``direct=render`` (the two-pass method of Wallace, Cohen & Greenberg 1987), at every hit with
a diffuse or glossy lobe one emitter sample (``scene.sample_emitter_direction``, visibility tested)
is weighted by each lobe's BSDF value and MIS weight against that lobe's own sampling (1 for delta
emitters); the diffuse lobe's sampled direction is traced once more, only to count the emitter it
meets (environment included) with its MIS weight, and weights the indirect ``vertex_LinInd``;
emitters met by the followed (glossy) rays get their MIS weight too, as Mitsuba's ``path`` does.

With ``gather=N`` (the final gather of Piwowar & Malgouyres 2009, after Wallace, Cohen &
Greenberg's two-pass method), the radiosity is looked up one bounce further from the camera: at
a camera-visible diffuse hit, ``N`` directions are sampled from the diffuse lobe (weight ``f cos
/ pdf``), each traced; at its hit the outgoing diffuse radiance of the solution (``vertex_Lin``
x the hit's diffuse lobe, one ``bsdf.sample`` with the diffuse context). The gather replaces the
receiver's ``vertex_LinInd``: with ``direct=render`` the emission met (the environment on a
miss) is added, MIS-weighted against the emitter sample as the single diffuse-lobe ray does
without a gather, so direct light is counted once; with ``direct=radiosity`` the direct part
stays the solution's (``vertex_Lin - vertex_LinInd`` at the receiver) and the gather gives the
indirect light only (gathering the emission too, by BSDF sampling alone, measured 0.50 and 0.14
relMSE at 16 spp, gather 1 and 4, on a 48x48 Cornell box against 1.5e-3 without a gather: small
lights are found by chance). Either way the solution must have ``vertex_LinInd``. A ray shorter
than ``gather_min_distance`` takes the receiver's own ``vertex_LinInd`` (the emission met
still counted with ``direct=render``). Hits after a glossy bounce keep the plain lookup.

Light that reaches a diffuse surface through or off a specular object (caustics, the bright spot
under a glass sphere, light through a window pane) comes from the solution: the solve shoots it
from the emitters as photons (``discrad solve --specular on``, the default;
``mitsuba_discrad/solve/caustics.py``) into ``vertex_Lin`` and, for ``direct=render``, into
``vertex_LinInd`` too (emitter sampling cannot find it); it is as sharp as the voxels. Solved
with ``--specular off``, specular surfaces are black to the radiosity and the shadows of glass
objects fully dark. Participating media are ignored.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
from mitsuba_discrad.integrators.common import (
    SolutionIntegrator,
    auto_emitter_samples,
    bsdf_context,
    facet_mask,
    incident,
    intersect_past_null,
    mis_weight,
    pixel_footprint,
    pixel_offset,
    visible_past_null,
)


def lobe_contexts(glossy: str):
    """``(diffuse, traced)`` BSDF contexts: the lobes that take the radiosity (diffuse, and
    glossy with ``glossy="radiosity"``) and the lobes that are sampled and followed (delta, and
    glossy with ``glossy="trace"``)."""
    F = mi.BSDFFlags
    diffuse_mask = F.DiffuseReflection | F.DiffuseTransmission
    traced_mask = F.Delta
    if glossy == "trace":
        traced_mask = traced_mask | F.Glossy
    else:
        diffuse_mask = diffuse_mask | F.Glossy
    return bsdf_context(diffuse_mask), bsdf_context(traced_mask)


def emitted(scene, si, prev_si, prev_pdf, prev_delta, k: int = 1):
    """Emission met at ``si`` by a ray sampled at ``prev_si`` with density ``prev_pdf``,
    MIS-weighted against the ``k`` emitter samples there (weight 1 after a delta lobe or the
    camera)."""
    ds = mi.DirectionSample3f(scene, si=si, ref=prev_si)
    em_pdf = scene.pdf_emitter_direction(prev_si, ds, ~prev_delta)
    return mis_weight(prev_pdf, k * em_pdf) * ds.emitter.eval(si)


def emitter_sample(scene, sampler, si, bsdf, contexts, active, null: bool = False, k: int = 1):
    """Direct light by ``k`` emitter samples, each with a shadow ray: their mean of ``sum over
    lobes of f cos Le / pdf x MIS(k x emitter pdf, that lobe's pdf)`` (Veach's multi-sample
    power heuristic with the sample counts; 1 for a delta emitter), zero for a BSDF without a
    diffuse or glossy lobe.  ``null``: the scene has pure ``null`` surfaces, which the shadow
    rays pass."""
    smooth = active & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
    out = mi.Spectrum(0.0)
    for _ in range(k):  # unrolled: k is a small plugin constant
        ds, em_weight = scene.sample_emitter_direction(si, sampler.next_2d(), not null, smooth)
        if null:
            em_weight *= visible_past_null(scene, si, ds.p, smooth, ds.delta)
        active_em = smooth & (ds.pdf != 0.0)
        wo = si.to_local(ds.d)
        f = mi.Spectrum(0.0)
        for ctx in contexts:
            value, pdf = bsdf.eval_pdf(ctx, si, wo, active_em)
            f += value * dr.select(ds.delta, 1.0, mis_weight(k * ds.pdf, pdf))
        out += dr.select(active_em, f * em_weight, 0.0)
    return out / k


def sampled_emission(scene, si, bs, active, null: bool = False, k: int = 1, sampler=None):
    """The emitter (or environment) met by the direction ``bs`` sampled at ``si``, MIS-weighted
    against ``k`` emitter samples (the diffuse lobe's half of the direct light; the ray goes no
    further, but past ``null`` and see-through surfaces when ``null``,
    :func:`.common.intersect_past_null`)."""
    ray = si.spawn_ray(si.to_world(bs.wo))
    if null:
        si_next, scale = intersect_past_null(scene, ray, active, sampler)
    else:
        si_next, scale = scene.ray_intersect(ray, active), mi.Float(1.0)
    ds = mi.DirectionSample3f(scene, si=si_next, ref=si)
    em_pdf = scene.pdf_emitter_direction(si, ds, active)
    w = mis_weight(bs.pdf, k * em_pdf)
    return dr.select(active, w * scale * ds.emitter.eval(si_next, active), 0.0)


def glossy_direct(scene, sampler, si, bsdf, ctx, active, null: bool = False):
    """The emitters' light reflected by the lobes of ``ctx`` at ``si`` towards ``-si.wi``, by
    one emitter sample with a shadow ray (weight 1: the only estimate of it)."""
    ds, em_weight = scene.sample_emitter_direction(si, sampler.next_2d(), not null, active)
    if null:
        em_weight *= visible_past_null(scene, si, ds.p, active, ds.delta)
    on = active & (ds.pdf != 0.0)
    return dr.select(on, bsdf.eval(ctx, si, si.to_local(ds.d), on) * em_weight, 0.0)


@dr.syntax
def final_gather(scene, sampler, si, bsdf, contexts, Lin_own, Lin_spec, n: int,
                 min_distance: float, emission: bool, glossy: str, active, null: bool = False,
                 emitter_samples: int = 1):
    """The mean over ``n`` diffuse-lobe rays of ``f cos / pdf x`` the radiance each one meets:
    the radiosity's outgoing diffuse radiance at its hit (``vertex_Lin`` x the hit's diffuse
    lobe), plus, with ``emission``, the emission met (the environment on a miss), MIS-weighted
    against the ``emitter_samples`` emitter samples; the receiver's own indirect incident
    radiance less its specular-chain part (``Lin_own - Lin_spec``) for a hit nearer than
    ``min_distance``; with ``glossy == "receiver"``, that x a glossy hit's traced lobes' albedo.
    A purely specular hit gathers nothing: the light through specular chains is the receiver's
    ``Lin_spec`` (specular links and caustic photons, which gather rays cannot follow to the
    light), added once, weighted by the rays' mean diffuse weight.  Without ``emission`` it is
    the indirect light only."""
    ctx_diffuse, ctx_traced = contexts
    G = mi.Spectrum(0.0)
    W = mi.Spectrum(0.0)  # the diffuse lobe's weight, summed: it weights Lin_spec
    k = mi.UInt32(0)
    active = mi.Bool(active)
    while dr.hint(active, max_iterations=-1, label="discrad final gather"):
        bs, w = bsdf.sample(ctx_diffuse, si, sampler.next_1d(), sampler.next_2d(), active)
        on = active & (bs.pdf > 0)
        ray_g = si.spawn_ray(si.to_world(bs.wo))
        if null:  # past null and see-through surfaces (a mask's holes)
            si_g, scale = intersect_past_null(scene, ray_g, on, sampler)
        else:
            si_g, scale = scene.ray_intersect(ray_g, on), mi.Float(1.0)
        far = on & si_g.is_valid() & (si_g.t >= min_distance)
        short = on & si_g.is_valid() & ~far
        Le = mi.Spectrum(0.0)
        if emission:
            ds = mi.DirectionSample3f(scene, si=si_g, ref=si)
            em_pdf = scene.pdf_emitter_direction(si, ds, on)
            Le = mis_weight(bs.pdf, emitter_samples * em_pdf) * ds.emitter.eval(si_g, on)
        bsdf_g = si_g.bsdf(ray_g)
        bs_h, w_h = bsdf_g.sample(ctx_diffuse, si_g, sampler.next_1d(), sampler.next_2d(), far)
        Lo = dr.select(far & (bs_h.pdf > 0), w_h * incident(si_g, ray_g, far), 0.0)
        if glossy == "receiver":
            # a glossy hit (its light is in the radiosity's elements): the receiver's own
            # light x its lobe's albedo; a purely specular hit gathers nothing here: what
            # comes through specular chains is Lin_spec, added once below
            glossy_hit = far & mi.has_flag(bsdf_g.flags(), mi.BSDFFlags.Glossy)
            bs_t, w_t = bsdf_g.sample(ctx_traced, si_g, sampler.next_1d(), sampler.next_2d(),
                                      glossy_hit)
            Lo += dr.select(glossy_hit & (bs_t.pdf > 0), w_t * (Lin_own - Lin_spec), 0.0)
            # ... and the emitters' light that the glossy lobe reflects there (one emitter
            # sample, no MIS: no ray leaves the hit), which the receiver's own indirect
            # light has not (a spot on a rough metal lighting the floor beside it)
            Lo += glossy_direct(scene, sampler, si_g, bsdf_g, ctx_traced, glossy_hit, null)
        Lo *= scale  # stopped on a see-through surface: met with probability 1 - t
        G += dr.select(on, w * (dr.select(short, Lin_own - Lin_spec, Lo) + Le), 0.0)
        W += dr.select(on, w, 0.0)
        k += 1
        active &= k < n
    return (G + W * Lin_spec) / n


class DiscradIntegrator(SolutionIntegrator):
    """Hybrid radiosity + ray tracing (see the module docstring)."""

    def __init__(self, props):
        super().__init__(props)
        self.max_depth = self.params["max_depth"]
        self.glossy = self.params["glossy"]
        self.emitter_samples = self.params["emitter_samples"] or 1  # set per scene in sample

    def gather_at(self, scene, sampler, si, bsdf, contexts, Lin_own, active, ray):
        """:func:`final_gather` with this integrator's settings (``Lin_own``: the receiver's
        indirect incident radiance; its specular-chain part is read here)."""
        Lin_spec = incident(si, ray, active, specular=True)
        return final_gather(scene, sampler, si, bsdf, contexts, Lin_own, Lin_spec, self.gather,
                            float(self.gather_min_distance or 0.0), self.direct == "render",
                            self.gather_glossy, active, self.null_surfaces, self.emitter_samples)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        self.bind(scene)
        self.emitter_samples = self.params["emitter_samples"] or auto_emitter_samples(scene)
        if self.direct == "render":
            return self.sample_render(scene, sampler, ray, active)
        return self.sample_radiosity(scene, sampler, ray, active)

    @dr.syntax
    def sample_radiosity(self, scene, sampler, ray, active=True):
        """``direct=radiosity``: the solution's incident radiance, direct light included."""
        ctx_diffuse, ctx_traced = lobe_contexts(self.glossy)
        # half the line on each side of an edge: lines facet_width pixels wide
        facet_width = 0.5 * self.facet_width * pixel_footprint(scene, sampler, ray)
        facet_offset = 0.5 * self.facet_width * pixel_offset(scene, sampler, ray)

        ray = mi.Ray3f(ray)
        L = mi.Spectrum(0.0)
        beta = mi.Spectrum(1.0)
        depth = mi.UInt32(0)
        active = mi.Bool(active)
        valid = mi.Bool(True)
        facet = mi.Bool(False)
        prev_delta = mi.Bool(True)  # camera ray, or delta bounces only: the gather's hits
        while dr.hint(active, max_iterations=-1, label="discrad"):
            si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=depth == 0)
            show_emitter = (depth > 0) | (not self.hide_emitters)
            # emitters, as Mitsuba evaluates them (area lights and the environment on a miss)
            L += dr.select(show_emitter, beta * si.emitter(scene).eval(si), 0.0)
            hit = si.is_valid()
            if self.facets:
                facet |= (depth == 0) & hit & facet_mask(si, facet_width * si.t + facet_offset)
            bsdf = si.bsdf(ray)
            # diffuse part: the radiosity's incident radiance, weighted by the diffuse lobe
            bs_d, w_d = bsdf.sample(ctx_diffuse, si, sampler.next_1d(), sampler.next_2d(), hit)
            Lin = incident(si, ray, hit)
            on_d = hit & (bs_d.pdf > 0)
            if self.gather > 0:  # final gather of the indirect light at camera-visible hits
                at = on_d & prev_delta
                Lin_ind = incident(si, ray, at, indirect=True)
                G = self.gather_at(scene, sampler, si, bsdf, (ctx_diffuse, ctx_traced), Lin_ind,
                                   at, ray)
                L += dr.select(at, beta * (w_d * (Lin - Lin_ind) + G),
                               dr.select(on_d, beta * w_d * Lin, 0.0))
            else:
                L += dr.select(on_d, beta * w_d * Lin, 0.0)
            # specular (and glossy) part: sampled and followed
            bs, w = bsdf.sample(ctx_traced, si, sampler.next_1d(), sampler.next_2d(), hit)
            beta *= w
            ray = si.spawn_ray(si.to_world(bs.wo))
            prev_delta &= mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            depth += 1
            # Russian roulette after a few bounces, as Mitsuba's path tracer
            q = dr.minimum(dr.max(beta), 0.95)
            rr = (depth >= 5) & (sampler.next_1d() >= q)
            beta = dr.select(depth >= 5, beta / dr.maximum(q, 1e-6), beta)
            active = hit & (bs.pdf > 0) & (dr.max(beta) > 0) & (depth < self.max_depth) & ~rr
        if self.facets:
            L = dr.select(facet, 0.02 + 0.3 * L, L)
        return L, valid, []

    @dr.syntax
    def sample_render(self, scene, sampler, ray, active=True):
        """``direct=render``: emitter sampling + MIS per hit, the solution's indirect light."""
        ctx_diffuse, ctx_traced = lobe_contexts(self.glossy)
        contexts = (ctx_diffuse, ctx_traced) if self.glossy == "trace" else (ctx_diffuse,)
        k = self.emitter_samples
        facet_width = 0.5 * self.facet_width * pixel_footprint(scene, sampler, ray)
        facet_offset = 0.5 * self.facet_width * pixel_offset(scene, sampler, ray)

        ray = mi.Ray3f(ray)
        L = mi.Spectrum(0.0)
        beta = mi.Spectrum(1.0)
        depth = mi.UInt32(0)
        active = mi.Bool(active)
        facet = mi.Bool(False)
        prev_si = dr.zeros(mi.SurfaceInteraction3f)
        prev_pdf = mi.Float(1.0)
        prev_delta = mi.Bool(True)
        chain_delta = mi.Bool(True)  # camera ray, or delta bounces only: the gather's hits
        while dr.hint(active, max_iterations=-1, label="discrad (direct=render)"):
            si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=depth == 0)
            show_emitter = (depth > 0) | (not self.hide_emitters)
            L += dr.select(show_emitter,
                           beta * emitted(scene, si, prev_si, prev_pdf, prev_delta, k), 0.0)
            hit = si.is_valid()
            if self.facets:
                facet |= (depth == 0) & hit & facet_mask(si, facet_width * si.t + facet_offset)
            bsdf = si.bsdf(ray)
            # direct light: k emitter samples, weighted per lobe
            L += beta * emitter_sample(scene, sampler, si, bsdf, contexts, hit,
                                       self.null_surfaces, k)
            # diffuse part: the solution's indirect light + the emitter its direction meets
            bs_d, w_d = bsdf.sample(ctx_diffuse, si, sampler.next_1d(), sampler.next_2d(), hit)
            on_d = hit & (bs_d.pdf > 0)
            Lin_ind = incident(si, ray, on_d, indirect=True)
            at = on_d & chain_delta & (self.gather > 0)  # the final gather's hits
            Lin = Lin_ind + sampled_emission(scene, si, bs_d, on_d & ~at, self.null_surfaces, k,
                                             sampler)
            if self.gather > 0:
                G = self.gather_at(scene, sampler, si, bsdf, (ctx_diffuse, ctx_traced), Lin_ind,
                                   at, ray)
                L += dr.select(at, beta * G, dr.select(on_d, beta * w_d * Lin, 0.0))
            else:
                L += dr.select(on_d, beta * w_d * Lin, 0.0)
            # specular (and glossy) part: sampled and followed
            bs, w = bsdf.sample(ctx_traced, si, sampler.next_1d(), sampler.next_2d(), hit)
            beta *= w
            ray = si.spawn_ray(si.to_world(bs.wo))
            prev_si = si
            prev_pdf = bs.pdf
            prev_delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            chain_delta &= prev_delta
            depth += 1
            q = dr.minimum(dr.max(beta), 0.95)
            rr = (depth >= 5) & (sampler.next_1d() >= q)
            beta = dr.select(depth >= 5, beta / dr.maximum(q, 1e-6), beta)
            active = hit & (bs.pdf > 0) & (dr.max(beta) > 0) & (depth < self.max_depth) & ~rr
        if self.facets:
            L = dr.select(facet, 0.02 + 0.3 * L, L)
        return L, mi.Bool(True), []

    def to_string(self):
        return (f"DiscradIntegrator[solution={self.solution!r}, max_depth={self.max_depth}, "
                f"glossy={self.glossy!r}, direct={self.direct!r}, gather={self.gather}, "
                f"emitter_samples={self.emitter_samples}, "
                f"gather_min_distance={self.gather_min_distance}, "
                f"gather_glossy={self.gather_glossy!r}, facets={self.facets}]")


mi.register_integrator("discrad", lambda props: DiscradIntegrator(props))
