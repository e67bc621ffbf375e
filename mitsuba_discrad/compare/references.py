r"""Path-traced references: cached reference images, and per-shape mean radiance for the solver.

**Images** (:func:`reference_image`).  A reference is Mitsuba's ``path`` integrator with unbounded
depth (Russian roulette after depth 5, as Mitsuba does), rendered from the scene's first sensor
(re-framed to the requested resolution by :func:`mitsuba_discrad.render.images.make_sensor`) in
``passes`` independent passes with seeds ``seed, seed + 1, ...``.  Their mean is the reference;
the spread of the pass means gives a per-pixel estimate of the variance *of that mean*, which
:mod:`.metrics` uses to subtract the reference's own noise from the errors measured against it.

Cache: ``$DISCRAD_CACHE/references`` (default ``$XDG_CACHE_HOME/mitsuba-discrad`` or
``~/.cache/mitsuba-discrad``), one ``<key>.exr`` (mean), ``<key>.var.exr`` (variance of the mean)
and ``<key>.json`` (metadata) per reference.  The key hashes the scene hash (geometry and
materials, :meth:`SceneModel.hash`), the camera (which the scene hash does not cover), spp, the
resolution, passes, seed, the Dr.Jit variant and Mitsuba's version; a second call with the same
key reads the files and renders nothing.

**Per-shape radiance** (:func:`shape_radiance`), by Monte Carlo.  For a Lambertian surface the
outgoing radiance at ``x`` is the same in every direction, ``L(x) = Le(x) + rho(x) / pi *
integral L_in(x, omega) cos(theta) d omega``.  With ``x`` drawn uniformly on the shape
(``Shape.sample_position``), Mitsuba's own ``path`` integrator (unbounded depth, next-event
estimation, Russian roulette) evaluates ``L(x)`` on a ray that looks at ``x`` along its normal
from a hair in front of it; the mean over ``x`` estimates the shape's area-mean outgoing radiance
without bias.  Where that ray meets another shape first (a point in contact with another
surface), the sample falls back to ``Le + rho L_in(omega)`` with one cosine-distributed ``omega``
(dropping those samples would bias the mean: +20% on a Cornell box block, whose bottom face rests
on the floor).  This is independent of the radiosity code: it reads only the Mitsuba scene.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..errors import DiscradError, ParameterError
from ..files import read_exr, write_exr, write_json
from ..render import images as R


def cache_dir() -> Path:
    """The cache root: ``$DISCRAD_CACHE``, else ``$XDG_CACHE_HOME/mitsuba-discrad``, else
    ``~/.cache/mitsuba-discrad``."""
    if os.environ.get("DISCRAD_CACHE"):
        return Path(os.environ["DISCRAD_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mitsuba-discrad"


def default_passes(spp: int, max_passes: int = 16) -> int:
    """The largest divisor of ``spp`` that is at most ``max_passes`` (so all passes are equal)."""
    return max(p for p in range(1, min(spp, max_passes) + 1) if spp % p == 0)


def camera_digest(mi_scene) -> str:
    """Hash of the first sensor: its class, every traversed value (placement, field of view,
    clip planes, aperture, ...; film size included) and its film's class and filter."""
    import mitsuba as mi

    sensors = mi_scene.sensors()
    if not sensors:
        return "no-sensor"
    s = sensors[0]
    params = mi.traverse(s)
    h = hashlib.sha256(f"{s.class_name()}|{s.film().class_name()}|"
                       f"{s.film().rfilter().class_name()}".encode())
    for key in sorted(params.keys()):
        value = params[key]
        value = value.matrix if hasattr(value, "matrix") else value
        h.update(key.encode())
        h.update(np.round(np.array(value, dtype=np.float64).ravel(), 9).tobytes())
    return h.hexdigest()


def reference_key(scene_model, spp: int, res, passes: int, seed: int) -> str:
    """The cache key (hex) of a reference."""
    import mitsuba as mi

    parts = {"scene": scene_model.hash(), "camera": camera_digest(scene_model.mi_scene),
             "spp": int(spp), "res": [int(res[0]), int(res[1])], "passes": int(passes),
             "seed": int(seed), "variant": mi.variant(), "mitsuba": mi.__version__,
             "integrator": "path/max_depth=-1"}
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]


def reference_files(key: str) -> dict:
    """The cache files of a reference key: ``exr`` (mean), ``var`` (variance), ``json``."""
    root = cache_dir() / "references"
    return {"exr": root / f"{key}.exr", "var": root / f"{key}.var.exr",
            "json": root / f"{key}.json"}


def read_cached(files: dict, res) -> dict | None:
    """A cached reference (``image``, ``variance``, ``meta``), or None when its files are
    missing, unreadable or of another resolution."""
    if not all(p.is_file() for p in files.values()):
        return None
    try:
        meta = json.loads(files["json"].read_text())
        img, var = read_exr(files["exr"]), read_exr(files["var"])
    except (OSError, ValueError, RuntimeError):
        return None  # unreadable cache entry: render again and overwrite it
    if img.shape[:2] != (res[1], res[0]):
        return None
    return {"image": img, "variance": var, "meta": meta}


def render_passes(scene_model, spp: int, res, passes: int, seed: int, progress=None) -> tuple:
    """``passes`` seeded passes of ``spp / passes`` samples: ``(mean, variance of the mean,
    seconds)`` (float64 arrays)."""
    per = spp // passes
    sensor = R.make_sensor(scene_model.mi_scene, res, per, seed)
    integrator = R.integrator_dict("path")
    total = None
    total_sq = None
    seconds = 0.0
    for k in range(passes):
        img, s = R.render_image(scene_model.mi_scene, integrator, sensor, per, seed + k)
        seconds += s
        x = img.astype(np.float64)
        total = x if total is None else total + x
        total_sq = x * x if total_sq is None else total_sq + x * x
        if progress:
            progress(k + 1, passes)
    mean = total / passes
    if passes > 1:
        var = np.maximum(total_sq / passes - mean * mean, 0.0) * passes / (passes - 1) / passes
    else:
        var = np.zeros_like(mean)
    return mean, var, seconds


def reference_image(scene_model, spp: int = 4096, res=(128, 128), *, passes: int | None = None,
                    seed: int = 0, cache: bool = True, progress=None) -> dict:
    """The path-traced reference of a scene, from the cache when it is there.

    Parameters
    ----------
    scene_model : SceneModel
        From :func:`mitsuba_discrad.load_scene`.
    spp : int
        Samples per pixel in all (split evenly over the passes).
    res : (int, int)
        Width and height.
    passes : int, optional
        Independent passes (default :func:`default_passes`); at least 2 for a variance estimate.
    seed : int
        Pass ``k`` uses seed ``seed + k``.
    cache : bool
        Read and write the cache (False: always render, write nothing).
    progress : callable, optional
        ``progress(done_passes, passes)`` after each pass.

    Returns
    -------
    dict
        ``image`` (h, w, 3) float32 mean, ``variance`` (h, w, 3) float32 variance of the mean,
        ``meta`` (spp, res, passes, seed, seconds, key, scene hash, variant), ``cached`` (bool),
        ``files`` (``exr``, ``var``, ``json`` in the cache; empty without cache).
    """
    import mitsuba as mi

    spp = int(spp)
    if spp < 1:
        raise ParameterError("spp", spp, f"must be >= 1, got {spp}")
    passes = int(passes or default_passes(spp))
    if spp % passes:
        raise DiscradError(f"spp {spp} is not a multiple of passes {passes}")
    res = (int(res[0]), int(res[1]))
    key = reference_key(scene_model, spp, res, passes, seed)
    files = reference_files(key)
    hit = read_cached(files, res) if cache else None
    if hit is not None:
        if progress:
            progress(passes, passes)
        return dict(hit, cached=True, files={k: str(v) for k, v in files.items()})
    mean, var, seconds = render_passes(scene_model, spp, res, passes, seed, progress)
    meta = {"scene": scene_model.source, "scene_hash": scene_model.hash(), "spp": spp,
            "res": list(res), "passes": passes, "seed": seed, "seconds": seconds,
            "samples_per_second": spp * res[0] * res[1] / max(seconds, 1e-9),
            "variant": mi.variant(), "mitsuba": mi.__version__, "key": key,
            "integrator": {"type": "path", "max_depth": -1}}
    out = {"image": mean.astype(np.float32), "variance": var.astype(np.float32), "meta": meta,
           "cached": False, "files": {}}
    if cache:
        write_exr(out["image"], files["exr"])
        write_exr(out["variance"], files["var"])
        write_json(meta, files["json"])
        out["files"] = {k: str(v) for k, v in files.items()}
    return out


def write_reference(ref: dict, out_exr) -> dict:
    """Write a reference to ``OUT.exr`` (mean), ``OUT.var.exr`` (variance of the mean) and
    ``OUT.png`` (tone-mapped); returns the paths."""
    out = Path(out_exr)
    files = R.write_images(ref["image"], out)
    files["var"] = str(out.with_name(out.stem + ".var.exr"))
    write_exr(ref["variance"], files["var"])
    return files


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
