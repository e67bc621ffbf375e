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

from mitsuba_discrad.solution.binding import ATTR_LIN, ATTR_LIN_BACK, attach

PARAMS = ("solution", "max_depth", "glossy", "facets", "facet_width", "hide_emitters")
GLOSSY_MODES = ("trace", "radiosity")


def read_params(props, allowed=PARAMS, name="discrad"):
    """Check the keys of a Mitsuba ``Properties`` object; returns a dict of the values.

    ``name`` is the plugin named in the error messages.
    """
    for key in props.keys():
        if key not in allowed:
            raise ValueError(f"{name} integrator: unknown parameter {key!r}; allowed: "
                             f"{', '.join(allowed)}")
    out = {
        "solution": props.get("solution", ""),
        "max_depth": int(props.get("max_depth", 8)),
        "glossy": props.get("glossy", "trace"),
        "facets": bool(props.get("facets", False)),
        "facet_width": float(props.get("facet_width", 1.0)),
        "hide_emitters": bool(props.get("hide_emitters", False)),
    }
    if out["max_depth"] < 1:
        raise ValueError(f"{name} integrator: max_depth must be >= 1, got {out['max_depth']}")
    if out["glossy"] not in GLOSSY_MODES:
        raise ValueError(f"{name} integrator: glossy={out['glossy']!r} is not allowed; "
                         f"allowed: {', '.join(GLOSSY_MODES)}")
    if out["facet_width"] <= 0:
        raise ValueError(f"{name} integrator: facet_width must be > 0, got "
                         f"{out['facet_width']}")
    return out


def pixel_angle(scene) -> float:
    """Angle subtended by one pixel of the first sensor (radians), for facet line widths."""
    sensors = scene.sensors()
    if not sensors:
        return 1e-3
    sensor = sensors[0]
    params = mi.traverse(sensor)
    fov = float(params["x_fov"][0]) if "x_fov" in params else 40.0
    width = int(sensor.film().crop_size()[0])
    return float(dr.deg2rad(fov)) / max(width, 1)


def pixel_footprint(scene, sampler, ray):
    """Angle (radians) between the rays of neighbouring pixels at this sample.

    Taken from the camera ray's differentials, so it is the footprint of the sensor being
    rendered (``mi.render(..., sensor=...)`` may use another sensor, at another resolution, than
    the scene's first).  Mitsuba scales the differentials by ``1 / sqrt(spp)``
    (``SamplingIntegrator::render_sample``), which is undone here.  Without differentials, the
    first sensor's :func:`pixel_angle`.
    """
    if isinstance(ray, mi.RayDifferential3f) and ray.has_differentials:
        return dr.norm(ray.d_x - ray.d) * dr.sqrt(mi.Float(sampler.sample_count()))
    return mi.Float(pixel_angle(scene))


def facet_mask(si, width_world):
    """True where the hit lies within ``width_world`` of an edge of its triangle.

    For meshes without texture coordinates Mitsuba gives barycentric ``uv`` and the edge
    vectors ``dp_du = p1 - p0``, ``dp_dv = p2 - p0``.
    """
    b1, b2 = si.uv.x, si.uv.y
    b0 = 1.0 - b1 - b2
    twice_area = dr.norm(dr.cross(si.dp_du, si.dp_dv))
    d0 = b0 * twice_area / dr.maximum(dr.norm(si.dp_dv - si.dp_du), 1e-12)
    d1 = b1 * twice_area / dr.maximum(dr.norm(si.dp_dv), 1e-12)
    d2 = b2 * twice_area / dr.maximum(dr.norm(si.dp_du), 1e-12)
    return dr.minimum(dr.minimum(d0, d1), d2) < width_world


def incident(si, ray, active):
    """Interpolated incident radiance of the side of the surface the ray hit."""
    back = dr.dot(si.n, ray.d) > 0
    front_val = si.shape.eval_attribute_3(ATTR_LIN, si, active & ~back)
    back_val = si.shape.eval_attribute_3(ATTR_LIN_BACK, si, active & back)
    return dr.select(back, back_val, front_val)


def bsdf_context(mask: int) -> mi.BSDFContext:
    ctx = mi.BSDFContext()
    ctx.type_mask = int(mask)
    return ctx


class SolutionIntegrator(mi.SamplingIntegrator):
    """What both discrad integrators share: the checked parameters and binding a solution."""

    def __init__(self, props, allowed=PARAMS, plugin="discrad"):
        super().__init__(props)
        p = read_params(props, allowed, plugin)
        self.params = p
        self.solution = p["solution"]
        self.facets = p["facets"]
        self.facet_width = p["facet_width"]
        self.hide_emitters = p["hide_emitters"]
        self._bound = set()

    def bind(self, scene) -> None:
        """Attach the solution's radiance to ``scene`` once (:func:`binding.attach`); without
        a solution the meshes must already carry it (``discrad render`` scenes)."""
        if id(scene) in self._bound:
            return
        if self.solution:
            attach(scene, self.solution)
        self._bound.add(id(scene))

    def aov_names(self):
        return []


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
                facet |= (depth == 0) & hit & facet_mask(si, facet_width * si.t)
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
