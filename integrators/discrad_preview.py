r"""The ``discrad_preview`` integrator: the seed's Z-buffer display of a radiosity solution.

.. _integrator-discrad_preview:

Discrete radiosity preview (:monosp:`discrad_preview`)
------------------------------------------------------

.. pluginparameters::

 * - solution
   - |string|
   - Solution directory written by ``discrad solve`` (attached as by ``discrad``; see there).
     (Default: none: the meshes must already carry ``vertex_Lin``)
 * - facets
   - |bool|
   - Draw the facet edges over the image. (Default: false)
 * - facet_width
   - |float|
   - Width of the facet lines in pixels. (Default: 1.0)
 * - hide_emitters
   - |bool|
   - Hide directly visible emitters. (Default: false)

Primary visibility only: the first surface a camera ray meets shows its emission plus its
diffuse reflectance times the Gouraud-interpolated incident radiance of the solution (``rho
Lin``); no secondary ray is traced, so mirrors and glass show only their (usually black) diffuse
part. It is view independent and deterministic: navigating the scene needs no new solve, and one
sample per pixel already gives the final picture (use a few for anti-aliased edges).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
from mitsuba_discrad.integrators.common import (
    SolutionIntegrator,
    facet_mask,
    incident,
    pixel_footprint,
    pixel_offset,
)

PARAMS = ("solution", "facets", "facet_width", "hide_emitters")


class DiscradPreviewIntegrator(SolutionIntegrator):
    """Z-buffer display of the radiosity solution (see the module docstring)."""

    def __init__(self, props):
        super().__init__(props, PARAMS, "discrad_preview")

    def sample(self, scene, sampler, ray, medium=None, active=True):
        self.bind(scene)
        si = scene.ray_intersect(mi.Ray3f(ray), ray_flags=mi.RayFlags.All, coherent=True)
        hit = si.is_valid()
        L = mi.Spectrum(0.0)
        if not self.hide_emitters:
            L += si.emitter(scene).eval(si)
        bsdf = si.bsdf(ray)
        rho = bsdf.eval_diffuse_reflectance(si, hit)
        L += dr.select(hit, rho * incident(si, ray, hit), 0.0)
        if self.facets:
            # lines facet_width pixels wide (half on each side of an edge); misses are no facet
            width = 0.5 * self.facet_width * pixel_footprint(scene, sampler, ray)
            offset = 0.5 * self.facet_width * pixel_offset(scene, sampler, ray)
            L = dr.select(hit & facet_mask(si, width * si.t + offset), 0.02 + 0.3 * L, L)
        return L, mi.Bool(True), []

    def to_string(self):
        return f"DiscradPreviewIntegrator[solution={self.solution!r}, facets={self.facets}]"


mi.register_integrator("discrad_preview", lambda props: DiscradPreviewIntegrator(props))
