r"""Path-traced references for the solver: per-shape mean outgoing radiance, by Monte Carlo.

For a Lambertian surface the outgoing radiance at ``x`` is the same in every direction, ``L(x) =
Le(x) + rho(x) / pi * integral L_in(x, omega) cos(theta) d omega``.  With ``x`` drawn uniformly on
the shape (``Shape.sample_position``), Mitsuba's own ``path`` integrator (unbounded depth,
next-event estimation, Russian roulette) evaluates ``L(x)`` on a ray that looks at ``x`` along its
normal from a hair in front of it; the mean over ``x`` estimates the shape's area-mean outgoing
radiance without bias.  Where that ray meets another shape first (a point in contact with another
surface), the sample falls back to ``Le + rho L_in(omega)`` with one cosine-distributed ``omega``
(dropping those samples would bias the mean: +20% on a Cornell box block, whose bottom face rests
on the floor).  This is independent of the radiosity code: it reads only the Mitsuba scene.
"""

from __future__ import annotations

import numpy as np


def shape_radiance(mi_scene, samples_per_shape: int = 1 << 18, *, seed: int = 0,
                   max_depth: int = -1, batch: int = 1 << 20) -> dict[str, dict]:
    """Area-mean outgoing radiance of each shape's front side, by path tracing.

    Parameters
    ----------
    mi_scene : mitsuba.Scene
    samples_per_shape : int
        Monte Carlo samples per shape.
    seed : int
    max_depth : int
        Path depth (-1: unbounded).

    Returns
    -------
    dict
        ``{shape_id: {"mean": (3,) float, "stderr": (3,) float}}`` (shapes with a BSDF
        that has no diffuse lobe get ``rho = 0``, i.e. just their emission).
    """
    import drjit as dr
    import mitsuba as mi

    integrator = mi.load_dict({"type": "path", "max_depth": max_depth})
    out = {}
    for index, shape in enumerate(mi_scene.shapes()):
        sid = shape.id() or f"shape-{index}"
        sums = np.zeros(3)
        sq = np.zeros(3)
        n_done = n_ok = n_direct = 0
        while n_done < samples_per_shape:
            n = min(batch, samples_per_shape - n_done)
            sampler = mi.load_dict({"type": "independent"})
            sampler.seed(seed * 7919 + index * 104729 + n_done, n)
            ps = shape.sample_position(0.0, sampler.next_2d())
            # look at x from a hair in front of it: the path integrator then returns the
            # outgoing radiance L_o(x, n), emission included, with next-event estimation.
            # The view is tilted by 1e-3 rad off the normal: Mitsuba's coherent first-hit
            # tracing (what its path integrator uses) misses most rays that run exactly along
            # a coordinate axis (the room's lamp, a horizontal disc, came out at 5.7 instead
            # of 150: 97% of the vertical rays went through it)
            eps = 1e-5 * (1.0 + dr.max(dr.abs(ps.p)))
            d = -dr.normalize(ps.n + 1e-3 * mi.Frame3f(ps.n).s)
            ray = mi.Ray3f(ps.p - d * eps, mi.Vector3f(d))
            ray.maxt = 4 * eps
            hit = mi_scene.ray_intersect(ray)
            ok = hit.is_valid() & dr.eq(hit.shape, mi.ShapePtr(shape)) if hasattr(dr, "eq") \
                else hit.is_valid() & (hit.shape == mi.ShapePtr(shape))
            est, _, _ = integrator.sample(mi_scene, sampler, ray)
            # where that ray meets another surface first (x lies on a contact with another
            # shape, e.g. a box's bottom on the floor), estimate L(x) = Le + rho L_in(omega)
            # with one cosine-distributed omega instead
            si = dr.zeros(mi.SurfaceInteraction3f, n)
            si.p, si.n, si.uv = ps.p, ps.n, ps.uv
            si.sh_frame = mi.Frame3f(ps.n)
            si.wi = mi.Vector3f(0, 0, 1)
            si.shape = mi.ShapePtr(shape)
            wo = si.sh_frame.to_world(mi.warp.square_to_cosine_hemisphere(sampler.next_2d()))
            L_in, _, _ = integrator.sample(mi_scene, sampler, si.spawn_ray(wo), active=~ok)
            bsdf = shape.bsdf()
            rho = bsdf.eval_diffuse_reflectance(si) if bsdf is not None else mi.Color3f(0)
            Le = shape.emitter().eval(si) if shape.emitter() is not None else mi.Color3f(0)
            est = dr.select(ok, est, Le + rho * L_in)
            arr = np.stack([np.array(est[c]) for c in range(3)], 1).astype(np.float64)
            sums += arr.sum(0)
            sq += (arr**2).sum(0)
            n_ok += len(arr)
            n_direct += int(np.array(ok).sum())
            n_done += n
        mean = sums / max(n_ok, 1)
        var = np.maximum(sq / max(n_ok, 1) - mean**2, 0)
        out[sid] = {"mean": mean, "stderr": np.sqrt(var / max(n_ok, 1)),
                    "samples": n_ok, "fallback": n_ok - n_direct}
    return out
