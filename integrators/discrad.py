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

What it does not do: light that reaches a diffuse surface through or off a specular object
(caustics, the bright spot under a glass sphere, light through a window pane) is missing, because
the radiosity pass treats every surface as diffuse and specular ones as black; shadows of glass
objects are therefore fully dark. Participating media are ignored.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
from mitsuba_discrad.integrators.common import (
    SolutionIntegrator,
    bsdf_context,
    facet_mask,
    incident,
    pixel_footprint,
    pixel_offset,
)


class DiscradIntegrator(SolutionIntegrator):
    """Hybrid radiosity + ray tracing (see the module docstring)."""

    def __init__(self, props):
        super().__init__(props)
        self.max_depth = self.params["max_depth"]
        self.glossy = self.params["glossy"]

    @dr.syntax
    def sample(self, scene, sampler, ray, medium=None, active=True):
        self.bind(scene)
        F = mi.BSDFFlags
        diffuse_mask = F.DiffuseReflection | F.DiffuseTransmission
        traced_mask = F.Delta
        if self.glossy == "trace":
            traced_mask = traced_mask | F.Glossy
        else:
            diffuse_mask = diffuse_mask | F.Glossy
        ctx_diffuse = bsdf_context(diffuse_mask)
        ctx_traced = bsdf_context(traced_mask)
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
            L += dr.select(hit & (bs_d.pdf > 0), beta * w_d * Lin, 0.0)
            # specular (and glossy) part: sampled and followed
            bs, w = bsdf.sample(ctx_traced, si, sampler.next_1d(), sampler.next_2d(), hit)
            beta *= w
            ray = si.spawn_ray(si.to_world(bs.wo))
            depth += 1
            # Russian roulette after a few bounces, as Mitsuba's path tracer
            q = dr.minimum(dr.max(beta), 0.95)
            rr = (depth >= 5) & (sampler.next_1d() >= q)
            beta = dr.select(depth >= 5, beta / dr.maximum(q, 1e-6), beta)
            active = hit & (bs.pdf > 0) & (dr.max(beta) > 0) & (depth < self.max_depth) & ~rr
        if self.facets:
            L = dr.select(facet, 0.02 + 0.3 * L, L)
        return L, valid, []

    def to_string(self):
        return (f"DiscradIntegrator[solution={self.solution!r}, max_depth={self.max_depth}, "
                f"glossy={self.glossy!r}, facets={self.facets}]")


mi.register_integrator("discrad", lambda props: DiscradIntegrator(props))
