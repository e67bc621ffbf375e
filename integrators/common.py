"""What the discrad integrators share (Mitsuba's ``ad/integrators/common.py`` habit).

The checked plugin parameters (:func:`read_params`), the solution binding
(:class:`SolutionIntegrator`: a solution given in XML is attached to the scene's meshes once;
the final gather's short-ray length is taken from its voxel size when not given),
the Gouraud-interpolated incident radiance of the side a ray hits (:func:`incident`: total, or its
indirect part), the power heuristic (:func:`mis_weight`), and the facet overlay
(:func:`facet_mask`, lines a given number of pixels wide).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from mitsuba_discrad.errors import SolutionError
from mitsuba_discrad.render.images import DIRECT_LIGHT, GATHER_GLOSSY, gather_cutoff
from mitsuba_discrad.solution.binding import attach
from mitsuba_discrad.solution.format import (
    ATTR_LIN,
    ATTR_LIN_BACK,
    ATTR_LIN_IND,
    ATTR_LIN_IND_BACK,
    ATTR_LIN_SPEC,
    ATTR_LIN_SPEC_BACK,
)

PARAMS = ("solution", "max_depth", "glossy", "facets", "facet_width", "hide_emitters",
          "direct", "gather", "gather_min_distance", "gather_glossy", "emitter_samples")
GLOSSY_MODES = ("trace", "radiosity")
#: the most ``emitter_samples`` (the loop over them is unrolled in the compiled kernel)
MAX_EMITTER_SAMPLES = 16
#: ``emitter_samples`` by default: the scene's emitter count, at most this many
AUTO_EMITTER_SAMPLES = 4


def auto_emitter_samples(scene) -> int:
    """The default ``emitter_samples``: one per emitter of the scene, 1 to
    :data:`AUTO_EMITTER_SAMPLES` (one emitter sample picks one emitter: with several lights
    most of the direct light's noise is which one it picked)."""
    return int(min(max(len(scene.emitters()), 1), AUTO_EMITTER_SAMPLES))
DIRECT_MODES = DIRECT_LIGHT  # the ``direct`` parameter: radiosity (default) or render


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
        "direct": props.get("direct", DIRECT_MODES[0]),
        "facets": bool(props.get("facets", False)),
        "facet_width": float(props.get("facet_width", 1.0)),
        "hide_emitters": bool(props.get("hide_emitters", False)),
        "gather": int(props.get("gather", 0)),
        "emitter_samples": (int(props["emitter_samples"]) if "emitter_samples" in props
                            else None),
        "gather_min_distance": (float(props["gather_min_distance"])
                                if "gather_min_distance" in props else None),
        "gather_glossy": props.get("gather_glossy", GATHER_GLOSSY[0]),
    }
    if out["max_depth"] < 1:
        raise ValueError(f"{name} integrator: max_depth must be >= 1, got {out['max_depth']}")
    if out["glossy"] not in GLOSSY_MODES:
        raise ValueError(f"{name} integrator: glossy={out['glossy']!r} is not allowed; "
                         f"allowed: {', '.join(GLOSSY_MODES)}")
    if out["direct"] not in DIRECT_MODES:
        raise ValueError(f"{name} integrator: direct={out['direct']!r} is not allowed; "
                         f"allowed: {', '.join(DIRECT_MODES)}")
    if out["emitter_samples"] is not None and \
            not 1 <= out["emitter_samples"] <= MAX_EMITTER_SAMPLES:
        raise ValueError(f"{name} integrator: emitter_samples must be in 1..{MAX_EMITTER_SAMPLES}"
                         f", got {out['emitter_samples']}")
    if out["gather"] < 0:
        raise ValueError(f"{name} integrator: gather must be >= 0, got {out['gather']}")
    gmd = out["gather_min_distance"]
    if gmd is not None and not (gmd >= 0 and gmd < float("inf")):
        raise ValueError(f"{name} integrator: gather_min_distance must be a finite length "
                         f">= 0, got {gmd}")
    if out["gather_glossy"] not in GATHER_GLOSSY:
        raise ValueError(f"{name} integrator: gather_glossy={out['gather_glossy']!r} is not "
                         f"allowed; allowed: {', '.join(GATHER_GLOSSY)}")
    if out["facet_width"] <= 0:
        raise ValueError(f"{name} integrator: facet_width must be > 0, got "
                         f"{out['facet_width']}")
    return out


def pixel_angle(scene) -> float:
    """Angle subtended by one pixel of the first sensor (radians), for facet line widths;
    0 for a sensor without a field of view (orthographic: see :func:`pixel_width`)."""
    sensors = scene.sensors()
    if not sensors:
        return 1e-3
    sensor = sensors[0]
    params = mi.traverse(sensor)
    if "x_fov" not in params and sensor.class_name() == "OrthographicCamera":
        return 0.0
    fov = float(params["x_fov"][0]) if "x_fov" in params else 40.0
    width = int(sensor.film().crop_size()[0])
    return float(dr.deg2rad(fov)) / max(width, 1)


def pixel_width(scene) -> float:
    """World width of one pixel of the first sensor when it is orthographic (its ``to_world``
    scales the camera's [-1, 1] image plane), else 0."""
    sensors = scene.sensors()
    if not sensors or sensors[0].class_name() != "OrthographicCamera":
        return 0.0
    sensor = sensors[0]
    M = np.array(sensor.world_transform().matrix, dtype=np.float64).reshape(4, 4)
    width = int(sensor.film().crop_size()[0])
    return 2.0 * float(np.linalg.norm(M[:3, 0])) / max(width, 1)


def pixel_footprint(scene, sampler, ray):
    """Angle (radians) between the rays of neighbouring pixels at this sample.

    Taken from the camera ray's differentials, so it is the footprint of the sensor being
    rendered (``mi.render(..., sensor=...)`` may use another sensor, at another resolution, than
    the scene's first).  Mitsuba scales the differentials by ``1 / sqrt(spp)``
    (``SamplingIntegrator::render_sample``), which is undone here.  Without differentials, the
    first sensor's :func:`pixel_angle`.  Parallel rays (an orthographic camera) have no angle:
    their footprint is :func:`pixel_offset`, a width.
    """
    if isinstance(ray, mi.RayDifferential3f) and ray.has_differentials:
        return dr.norm(ray.d_x - ray.d) * dr.sqrt(mi.Float(sampler.sample_count()))
    return mi.Float(pixel_angle(scene))


def pixel_offset(scene, sampler, ray):
    """World distance between the origins of neighbouring pixels' rays at this sample (the
    footprint of an orthographic camera; 0 for rays from one point), from the differentials
    as :func:`pixel_footprint`; without them the first sensor's :func:`pixel_width`.

    A facet line ``k`` pixels wide at distance ``t`` is ``k * (footprint * t + offset)``.
    """
    if isinstance(ray, mi.RayDifferential3f) and ray.has_differentials:
        return dr.norm(ray.o_x - ray.o) * dr.sqrt(mi.Float(sampler.sample_count()))
    return mi.Float(pixel_width(scene))


def facet_mask(si, width_world):
    """True where the hit lies within ``width_world`` of an edge of its triangle.

    The distances to the three edges are taken from the triangle's own vertices (the mesh's
    ``face_indices``/``vertex_position``), not from ``si.uv``/``dp_du``, which are texture
    coordinates and their tangents on a mesh with texture coordinates.  Hits on shapes that are
    not meshes are never on an edge.
    """
    is_mesh = si.is_valid() & si.shape.is_mesh()
    mesh = mi.MeshPtr(si.shape)
    fi = mesh.face_indices(si.prim_index, is_mesh)
    p0 = mesh.vertex_position(fi[0], is_mesh)
    p1 = mesh.vertex_position(fi[1], is_mesh)
    p2 = mesh.vertex_position(fi[2], is_mesh)

    def dist(a, b):  # distance from si.p to the line through a and b
        e = b - a
        return dr.norm(dr.cross(e, si.p - a)) / dr.maximum(dr.norm(e), 1e-12)

    d = dr.minimum(dr.minimum(dist(p0, p1), dist(p1, p2)), dist(p2, p0))
    return is_mesh & (d < width_world)


def incident(si, ray, active, indirect: bool = False, specular: bool = False):
    """Interpolated incident radiance of the side of the surface the ray hit; with
    ``indirect``, its indirect part (``vertex_LinInd``: no emitters, no environment); with
    ``specular``, the part of that which came through specular chains (``vertex_LinSpec``:
    the specular links and the caustic photons)."""
    front, back_name = ((ATTR_LIN_SPEC, ATTR_LIN_SPEC_BACK) if specular else
                        (ATTR_LIN_IND, ATTR_LIN_IND_BACK) if indirect else
                        (ATTR_LIN, ATTR_LIN_BACK))
    back = dr.dot(si.n, ray.d) > 0
    front_val = si.shape.eval_attribute_3(front, si, active & ~back)
    back_val = si.shape.eval_attribute_3(back_name, si, active & back)
    return dr.select(back, back_val, front_val)


def mis_weight(pdf_a, pdf_b):
    """The power heuristic ``a^2 / (a^2 + b^2)`` (0 where it is not finite), as Mitsuba's."""
    a2, b2 = dr.square(pdf_a), dr.square(pdf_b)
    w = a2 / (a2 + b2)
    return dr.select(dr.isfinite(w), w, 0.0)


def check_indirect(scene, gather: bool = False) -> None:
    """Refuse a scene whose solved meshes carry ``vertex_Lin`` but not ``vertex_LinInd``
    (a solution written before ``direct=render``), which ``direct=render`` and ``gather`` need,
    or, with ``gather``, not ``vertex_LinSpec``."""
    need = (ATTR_LIN_IND, ATTR_LIN_SPEC) if gather else (ATTR_LIN_IND,)
    old = [sh.id() for sh in scene.shapes()
           if sh.is_mesh() and sh.has_attribute(ATTR_LIN)
           and not all(sh.has_attribute(a) for a in need)]
    if old:
        raise SolutionError(f"discrad integrator: direct='render' and gather need the indirect "
                            f"incident "
                            f"radiance ({', '.join(need)}), which the meshes {old[:5]} have not: "
                            f"the "
                            f"solution was written by an older mitsuba-discrad; solve again")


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
        self.direct = p["direct"]
        self.gather = p["gather"]
        self.gather_min_distance = p["gather_min_distance"]
        self.gather_glossy = p["gather_glossy"]
        self._bound = set()

    def bind(self, scene) -> None:
        """Attach the solution's radiance to ``scene`` once (:func:`binding.attach`); without
        a solution the meshes must already carry it (``discrad render`` scenes)."""
        if id(scene) in self._bound:
            return
        if self.solution:
            attach(scene, self.solution)
        if self.direct == "render" or self.gather:
            check_indirect(scene, bool(self.gather))
        if self.gather and self.gather_min_distance is None:
            if not self.solution:
                raise SolutionError("discrad integrator: gather > 0 needs gather_min_distance "
                                    "(no solution to take the voxel size from)")
            self.gather_min_distance = gather_cutoff(self.solution)
        self.null_surfaces = has_null(scene)
        self._bound.add(id(scene))

    def aov_names(self):
        return []


#: Most pure ``null`` surfaces a ray passes through (as the solve's direct light does).
MAX_NULL_HITS = 8


def is_null(bsdf):
    """Per lane: a pure ``null`` BSDF (no lobe but the null one): light passes straight
    through it (Mitsuba's path tracer passes it by a null bounce)."""
    F = mi.BSDFFlags
    return (bsdf.flags() & int(F.All)) == int(F.Null)


def see_through(bsdf, active):
    """Per lane: a BSDF that blends a ``null`` lobe with smooth ones only (a ``mask``'s holes),
    which the direct light's rays and the gather's pass by its null transmission.  A null lobe
    beside a delta one (a ``thindielectric`` pane: its transmission is sampled as null, its
    reflection is delta) does not count: the light through such a pane is the solve's caustic
    photons' (``Lin_spec``, :mod:`mitsuba_discrad.solve.caustics`), which shadow rays passing it
    counted a second time (a room lit through a window pane, daylight outside: its pixels
    1.33x path's brightness with the render's defaults; 0.97x with this rule)."""
    F = mi.BSDFFlags
    flags = bsdf.flags()
    # (``BSDFFlags.Delta`` holds ``Null`` too: the delta lobes are named one by one)
    return (active & ~is_null(bsdf) & mi.has_flag(flags, F.Null)
            & ~mi.has_flag(flags, F.DeltaReflection) & ~mi.has_flag(flags, F.DeltaTransmission))


def has_null(scene) -> bool:
    """Whether any shape of ``scene`` has a BSDF with a ``null`` lobe: a pure ``null`` one
    (rays pass it) or a see-through one, a mask's blend (:func:`intersect_past_null`)."""
    F = mi.BSDFFlags
    return any(s.bsdf() is not None and (int(s.bsdf().flags()) & int(F.Null)) != 0
               for s in scene.shapes())


def _pass_decision(si, ray, on, sampler):
    """At hit ``si``: whether a ray passes it (a pure ``null`` surface always; with
    ``sampler``, a see-through one with probability its null transmission ``t``, the mean over
    the channels) and the scale of what it finds there if it stops on a see-through surface
    (``1 / (1 - t)``: its reflection, met with probability ``1 - t``)."""
    bsdf = si.bsdf(ray)
    pure = is_null(bsdf)
    if sampler is None:
        return on & pure, mi.Float(1.0)
    part = see_through(bsdf, on)
    t = dr.clip(dr.mean(bsdf.eval_null_transmission(si, part)), 0.0, 1.0)
    hop = part & (sampler.next_1d(part) < t)
    scale = dr.select(part & ~hop, 1.0 / dr.maximum(1.0 - t, 1e-6), 1.0)
    return on & (pure | hop), scale


@dr.syntax
def intersect_past_null(scene, ray, active, sampler=None):
    """``scene.ray_intersect`` that passes pure ``null`` surfaces (at most
    :data:`MAX_NULL_HITS`) and, with ``sampler``, see-through ones (a ``mask``'s blend of
    ``null`` and its BSDF) by their null transmission, as Mitsuba's path tracer does by a null
    bounce: ``(si, scale)``, the first surface the ray stops on and the scale of what it finds
    there (:func:`_pass_decision`).  Emitter sampling passes see-through surfaces too, by
    their transmittance (:func:`visible_past_null`), so what such a ray meets behind one is
    MIS-weighted as usual."""
    ray = mi.Ray3f(ray)
    si = scene.ray_intersect(ray, active)
    k = mi.UInt32(0)
    on, scale = _pass_decision(si, ray, mi.Bool(active) & si.is_valid(), sampler)
    while dr.hint(on, max_iterations=-1, label="past null surfaces"):
        ray = dr.select(on, si.spawn_ray(ray.d), ray)
        si = dr.select(on, scene.ray_intersect(ray, on), si)
        k += 1
        nxt, s = _pass_decision(si, ray, on & si.is_valid() & (k < MAX_NULL_HITS), sampler)
        scale = dr.select(on, s, scale)
        on = nxt
    return si, scale


@dr.syntax
def visible_past_null(scene, it, p, active, delta=True):
    """The transmittance of the straight line from ``it`` to ``p`` (a shadow ray, at most
    :data:`MAX_NULL_HITS` surfaces passed): 1 past pure ``null`` surfaces, x the null
    transmission ``t`` (mean over the channels) past see-through ones (a ``mask``'s blend)
    where ``delta`` is False, 0 at any other surface, and at a see-through one for a delta
    emitter (``delta``, per lane): as Mitsuba's path tracer, which finds the light of an area
    emitter or an environment behind a mask's holes (by a null bounce) but never a point,
    spot or directional light's."""
    ray = it.spawn_ray_to(p)
    si = scene.ray_intersect(ray, active)
    k = mi.UInt32(0)
    T = mi.Float(1.0)
    on = mi.Bool(active) & si.is_valid()
    go, factor = _shadow_step(si, ray, on, delta)
    T = dr.select(on, dr.select(go, factor, 0.0), T)
    while dr.hint(go, max_iterations=-1, label="shadow past null surfaces"):
        ray = dr.select(go, si.spawn_ray_to(p), ray)
        si = dr.select(go, scene.ray_intersect(ray, go), si)
        k += 1
        on = go & si.is_valid()
        nxt, factor = _shadow_step(si, ray, on & (k < MAX_NULL_HITS), delta)
        T = dr.select(on, dr.select(nxt, T * factor, 0.0), T)
        go = nxt
    return T


def _shadow_step(si, ray, hit, delta):
    """At a surface a shadow ray meets (``hit``): whether it goes on (a pure ``null`` surface;
    a see-through one unless ``delta``) and the factor of its transmittance there (the
    see-through surface's null transmission, mean over the channels; 1 past pure ``null``)."""
    bsdf = si.bsdf(ray)
    pure = is_null(bsdf)
    part = see_through(bsdf, hit) & ~mi.Bool(delta)
    t = dr.clip(dr.mean(bsdf.eval_null_transmission(si, part)), 0.0, 1.0)
    return hit & (pure | part), dr.select(part, t, 1.0)
