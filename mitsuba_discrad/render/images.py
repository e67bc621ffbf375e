"""Rendering a solved scene (hybrid or preview) or a path-traced image, and writing pictures.

Images are linear radiance (``(h, w, 3) float32``); :func:`write_images` writes the linear EXR and
a tone-mapped sRGB PNG (and the seed's BMP on request).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import DiscradError, ParameterError
from ..files import read_exr, write_exr  # noqa: F401  (read_exr: part of this module's API)
from .gather_rule import GATHER_AUTO, auto_gather, indirect_share, resolve_gather  # noqa: F401

INTEGRATORS = {"discrad": "discrad", "preview": "discrad_preview", "path": "path"}
#: The hybrid's ``direct`` parameter: the direct light from the radiosity (``vertex_Lin``), or
#: rendered per pixel by emitter sampling + MIS, the radiosity giving the indirect light only.
DIRECT_LIGHT = ("radiosity", "render")
#: ``discrad render``'s defaults for the hybrid, chosen by measurement (benchmarks/defaults.py,
#: 256x256, the default solve, discrad render's own pipeline against path + OIDN at equal time):
#: direct light per pixel; final-gather rays from the solution's indirect share, at most four
#: (:func:`.gather_rule.auto_gather`: four on the Cornell box and the room, one where the light
#: is nearly all direct); 128 spp; denoised when pyoidn is installed.  In one run
#: (results/defaults.json) 64 / 128 / 256 spp gave 1.03x / 1.41x / 1.35x on the Cornell box and
#: 2.00x / 2.02x / 2.25x on the room (the denoised path tracer's error flattens with its spp, the
#: hybrid's keeps falling; 128 spp keeps a Cornell-box still under path's 256-spp image); gather
#: 1 at 64 spp gave 0.98x and 1.71x.  The preview's spp
DEFAULT_DIRECT = "render"
DEFAULT_GATHER = 4  # the most rays of ``--gather auto`` (:func:`.gather_rule.auto_gather`)
DEFAULT_SPP = 128
PREVIEW_SPP = 16
#: ``discrad flythrough``'s hybrid defaults (a walkthrough: many frames from one solve): the
#: radiosity's light as is, 64 spp, no per-frame denoiser (reports/figure-walkthrough: cheaper
#: per frame than rendering the direct light, which wins on a still but not over 30 frames)
WALK_DIRECT = "radiosity"
WALK_GATHER = 0
WALK_SPP = 64
#: The hybrid's short-gather-ray rule: a final-gather ray shorter than this many voxels of the
#: solution (``c`` in ``t < c h``) takes the receiver's own incident radiance instead of the
#: radiosity where it lands (contacts and corners, where the solution is only voxel-accurate).
#: 0: the rule is off by default, by measurement (benchmarks/render_modes.py, 256x256, gather 4,
#: 64 spp, default solve): c = 0, 0.5, 1, 2 gave contact-pixel relMSE 5.1e-4, 5.8e-4, 6.8e-4,
#: 8.8e-4 on the Cornell box (direct=render; radiosity 6.4e-4 ... 1.1e-3) and 1.07e-2 ... 1.15e-2
#: on the room, the overall and blurred relMSE rising with c too: the hit's radiosity is better
#: than the receiver's own voxel-scale value even for short rays.
GATHER_MIN_VOXELS = 0.0
#: What a final-gather ray that lands on a glossy or specular surface looks up (the ``discrad``
#: integrator's ``gather_glossy``; the first is the default).
GATHER_GLOSSY = ("receiver", "diffuse")


def voxel_size(solution) -> float:
    """The voxel size ``h`` of a solution (a :class:`~mitsuba_discrad.solution.format.Solution`
    or a solution directory): its manifest's ``statistics.voxel_size``, else the elements'
    grid ``h``."""
    from ..solution.format import Solution, read_manifest

    if isinstance(solution, Solution):
        manifest = solution.manifest
    else:
        manifest = read_manifest(solution, check_files=False)
    h = manifest.get("statistics", {}).get("voxel_size")
    if h is None and isinstance(solution, Solution):
        h = float(np.max(solution.element_arrays()["h"]))
    if h is None:
        raise DiscradError("the solution does not record its voxel size (statistics."
                           "voxel_size): solve again")
    return float(h)


def gather_cutoff(solution, c: float = GATHER_MIN_VOXELS) -> float:
    """``c h``: the length under which a final-gather ray takes the receiver's own radiance."""
    return float(c) * voxel_size(solution)


def parse_res(res: str | None):
    """``"WxH"`` -> (W, H); None -> None."""
    if res is None:
        return None
    try:
        w, h = (int(x) for x in res.lower().split("x"))
    except ValueError:
        raise ParameterError("res", res, f"expects WxH (e.g. 256x256), got {res!r}") from None
    if w < 1 or h < 1 or w * h > 1 << 26:
        raise ParameterError("res", res, f"{res!r} is out of range")
    return w, h


#: Mitsuba sensor classes that :func:`make_sensor` can rebuild (re-size, move), by plugin name.
SENSOR_PLUGINS = {"PerspectiveCamera": "perspective", "ThinLensCamera": "thinlens",
                  "OrthographicCamera": "orthographic"}
#: Film classes that can be rebuilt at another size.
FILM_PLUGINS = {"HDRFilm": "hdrfilm"}


def make_sensor(mi_scene, res=None, spp: int = 16, seed: int = 0, to_world=None):
    """The scene's first sensor, of its own type and film, at resolution ``res``.

    A perspective, thin-lens or orthographic camera on an ``hdrfilm`` is rebuilt as a new
    sensor (nothing the scene holds is changed): same plugin, every traversed parameter
    (field of view, clip planes, aperture, focus distance, principal point, shutter), the
    film's pixel format, reconstruction filter, crop window (unless ``res`` is given) and a
    clone of its sampler; ``res`` changes only the film size, ``to_world`` (4x4) the placement.
    Another sensor or film is returned as the scene has it, which needs ``res`` to be None or
    its own size and ``to_world`` None.  ``spp`` and ``seed`` are given to ``mi.render``
    (:func:`render_image`), which overrides the sampler's.

    Raises
    ------
    DiscradError
        The scene has no sensor, or ``res``/``to_world`` asks to re-frame a sensor that cannot
        be rebuilt.
    """
    import mitsuba as mi

    sensors = mi_scene.sensors()
    if not sensors:
        raise DiscradError("the scene has no sensor (camera) to render from")
    s = sensors[0]
    film = s.film()
    size = (int(film.size()[0]), int(film.size()[1]))
    if s.class_name() not in SENSOR_PLUGINS or film.class_name() not in FILM_PLUGINS:
        if (res is None or tuple(res) == size) and to_world is None:
            return s
        raise DiscradError(f"only {', '.join(SENSOR_PLUGINS.values())} sensors on an hdrfilm "
                           f"can be re-framed (res, placement); this scene's sensor is "
                           f"{s.class_name()} on {film.class_name()}")
    if to_world is None:
        to_world = np.array(s.world_transform().matrix, dtype=np.float64).reshape(4, 4)
    d = _sensor_values(mi.traverse(s))
    d.update({"type": SENSOR_PLUGINS[s.class_name()],
              "to_world": mi.ScalarTransform4f(np.asarray(to_world, np.float64).tolist()),
              "film": _film_dict(film, res), "sampler": _sampler(s.sampler(), spp, seed)})
    return mi.load_dict(d)


#: Mitsuba sampler classes -> plugin names (rebuilt with the render's spp and seed)
SAMPLER_PLUGINS = {"IndependentSampler": "independent", "StratifiedSampler": "stratified",
                   "MultijitterSampler": "multijitter", "OrthogonalSampler": "orthogonal",
                   "LowDiscrepancySampler": "ldsampler"}


def _sampler(sampler, spp: int, seed: int):
    """The scene's kind of sampler with ``spp`` samples and base seed ``seed`` (a clone of it,
    with the sample count set, for a kind not listed in :data:`SAMPLER_PLUGINS`)."""
    import mitsuba as mi

    kind = SAMPLER_PLUGINS.get(sampler.class_name())
    if kind is not None:
        return mi.load_dict({"type": kind, "sample_count": int(spp), "seed": int(seed)})
    out = sampler.clone()
    out.set_sample_count(int(spp))
    return out


def _sensor_values(params) -> dict:
    """A sensor's traversed scalar parameters as ``load_dict`` properties (``x_fov`` becomes
    ``fov`` along x, ``shutter_open_time`` becomes ``shutter_close``)."""
    d = {}
    for key in params.keys():
        if key.startswith("film.") or key == "to_world":
            continue
        v = params[key]
        try:
            v = float(v[0]) if hasattr(v, "__len__") else float(v)
        except (TypeError, ValueError, IndexError):
            continue  # not a scalar (a medium, a texture...): the rebuilt sensor leaves it out
        if key == "x_fov":
            d.update(fov=v, fov_axis="x")
        elif key == "shutter_open_time":
            d["shutter_close"] = float(params["shutter_open"]) + v
        else:
            d[key] = v
    return d


def _film_dict(film, res) -> dict:
    """A ``load_dict`` film like ``film`` (pixel format, filter, border, crop unless ``res``)
    of size ``res`` (default: its own)."""
    import re

    text = str(film)
    fmt = re.search(r"pixel_format = (\w+)", text)
    border = re.search(r"sample_border = (\w+)", text)
    size = (int(film.size()[0]), int(film.size()[1]))
    w, h = (int(res[0]), int(res[1])) if res is not None else size
    d = {"type": FILM_PLUGINS[film.class_name()], "width": w, "height": h,
         "rfilter": film.rfilter(), "pixel_format": fmt.group(1) if fmt else "rgb",
         "sample_border": bool(border and border.group(1) not in ("0", "false"))}
    crop, offset = film.crop_size(), film.crop_offset()
    if res is None and (int(crop[0]), int(crop[1])) != size:
        d.update(crop_offset_x=int(offset[0]), crop_offset_y=int(offset[1]),
                 crop_width=int(crop[0]), crop_height=int(crop[1]))
    return d


def integrator_dict(kind: str, facets: bool = False, max_depth: int | None = None,
                    direct: str | None = None, gather: int | None = None,
                    gather_min_distance: float | None = None,
                    gather_glossy: str | None = None) -> dict:
    """The ``load_dict`` dictionary of integrator ``kind``; ``direct`` (one of
    :data:`DIRECT_LIGHT`), ``gather`` (final-gather rays per camera-visible diffuse hit, 0:
    none), ``gather_min_distance`` (world units) and ``gather_glossy`` (one of
    :data:`GATHER_GLOSSY`) are the hybrid's (None: the plugin's default) and ignored otherwise.
    """
    if kind not in INTEGRATORS:
        raise ParameterError("kind", kind, f"{kind!r} is not allowed; allowed: "
                             f"{', '.join(INTEGRATORS)}")
    d = {"type": INTEGRATORS[kind]}
    if kind == "path":
        d["max_depth"] = -1 if max_depth is None else max_depth
    elif facets:
        d["facets"] = True
    if kind == "discrad" and max_depth is not None:
        d["max_depth"] = max_depth
    if kind == "discrad" and direct is not None:
        if direct not in DIRECT_LIGHT:
            raise ParameterError("direct", direct, f"{direct!r} is not allowed; allowed: "
                                 f"{', '.join(DIRECT_LIGHT)}")
        d["direct"] = direct
    if kind == "discrad":
        d.update(_gather_props(gather, gather_min_distance, gather_glossy))
    return d


def _gather_props(gather, min_distance, glossy) -> dict:
    """The hybrid's checked final-gather properties (the ones given)."""
    d = {}
    if gather is not None:
        if isinstance(gather, bool) or not isinstance(gather, (int, np.integer)) or gather < 0:
            raise ParameterError("gather", gather, f"must be an integer >= 0, got {gather!r}")
        d["gather"] = int(gather)
    if min_distance is not None:
        if not np.isfinite(min_distance) or min_distance < 0:
            raise ParameterError("gather_min_distance", min_distance,
                                 f"must be a finite length >= 0, got {min_distance!r}")
        d["gather_min_distance"] = float(min_distance)
    if glossy is not None:
        if glossy not in GATHER_GLOSSY:
            raise ParameterError("gather_glossy", glossy, f"{glossy!r} is not allowed; allowed: "
                                 f"{', '.join(GATHER_GLOSSY)}")
        d["gather_glossy"] = glossy
    return d


def render_image(mi_scene, integrator: dict, sensor, spp: int, seed: int = 0) -> tuple:
    """Render; returns (image (h, w, 3) float32, seconds) with the kernel's work finished."""
    import drjit as dr
    import mitsuba as mi

    integ = mi.load_dict(integrator)
    t0 = time.perf_counter()
    img = mi.render(mi_scene, sensor=sensor, integrator=integ, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    seconds = time.perf_counter() - t0
    return as_rgb(np.array(img, dtype=np.float32)), seconds


def as_rgb(img: np.ndarray) -> np.ndarray:
    """A film's image as (h, w, 3): alpha (and any further channel) dropped, one channel
    (luminance) repeated."""
    if img.ndim == 2:
        img = img[..., None]
    if img.shape[2] == 1:
        return np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img[..., :3])


def render_solution(scene_model, solution, kind: str = "discrad", spp: int = 16, res=None,
                    facets: bool = False, seed: int = 0, max_depth: int | None = None,
                    direct: str | None = None, gather: int | None = None,
                    gather_min_distance: float | None = None,
                    gather_glossy: str | None = None, time_budget: float | None = None,
                    extra_cost=None, halves: bool = False) -> dict:
    """Render a solved scene: substitute the solution's meshes, then render.

    ``solution`` is a :class:`~mitsuba_discrad.solution.format.Solution` (in memory: nothing is
    read or written) or a solution directory.  ``direct``: the hybrid's (:data:`DIRECT_LIGHT`);
    ``render`` needs a solution with the indirect incident radiance (written since it exists),
    and so does a gather.  ``gather``: the hybrid's final gather (rays per camera-visible
    diffuse hit; 0 or None: none; :data:`GATHER_AUTO`: :func:`auto_gather`); its short-ray
    length ``gather_min_distance`` defaults to :data:`GATHER_MIN_VOXELS` voxels of the
    solution (:func:`gather_cutoff`; 0 turns the rule off); ``gather_glossy``: see
    :data:`GATHER_GLOSSY`.  ``time_budget`` (seconds, from the call to the image): ``spp`` is
    ignored and chosen by :func:`fit_budget` (``extra_cost``: its callable for what follows
    the render, e.g. denoising); the result then has ``budget``.
    ``halves`` (and ``spp >= 2``): the ``spp`` are rendered as two independent halves (seeds
    ``seed`` and ``seed + HALF_SEED_OFFSET``, :func:`split_spp`
    samples, or the counts the scene's sampler rounds them to, which ``halves`` records),
    ``image`` is their sample-weighted mean and ``halves`` holds ``((A, n_A), (B, n_B))`` (for
    :func:`~mitsuba_discrad.render.denoise.blend`); the render's seconds are both renders'.

    Raises
    ------
    ParameterError
        ``direct="render"`` or ``gather`` with a solution written before it (no ``Lin_ind``),
        or a bad ``gather``, ``gather_min_distance``, ``gather_glossy``.

    Returns ``{"image", "seconds": {"load", "render"}, "spp", "resolution", "scene", "gather"}``
    (``scene``: the substituted Mitsuba scene that was rendered; ``gather``: the rays used).
    """
    from ..solution.binding import substitute
    from ..solution.format import as_solution

    t0 = time.perf_counter()
    if kind == "discrad" and gather == GATHER_AUTO:
        solution = as_solution(solution, scene=scene_model)
        gather = auto_gather(solution)
    elif gather == GATHER_AUTO:
        gather = None
    if kind == "discrad" and (direct == "render" or gather):
        solution = as_solution(solution, scene=scene_model)
        check_indirect(solution, "direct" if direct == "render" else "gather")
    integ = integrator_dict(kind, facets, max_depth, direct, gather, gather_min_distance,
                            gather_glossy)
    if kind == "discrad" and gather and gather_min_distance is None:
        integ["gather_min_distance"] = gather_cutoff(solution)
    scene = substitute(scene_model, solution)
    load = time.perf_counter() - t0
    budget = None
    if time_budget is not None:
        budget = fit_budget(scene, integ, scene_model.mi_scene, res, seed,
                            time_budget - load, extra_cost)
        spp = budget["spp"]
    sensor = make_sensor(scene_model.mi_scene, res, spp, seed)
    parts = _render_halves(scene, integ, scene_model.mi_scene, res, spp, seed) if halves \
        else None
    if parts is None:
        img, secs = render_image(scene, integ, sensor, spp, seed)
    else:
        img, secs = parts["image"], parts["seconds"]
    out = {"image": img, "seconds": {"load": load, "render": secs}, "spp": spp,
           "resolution": [img.shape[1], img.shape[0]], "scene": scene, "gather": gather}
    if parts is not None:
        out["halves"] = parts["halves"]
    if budget is not None:
        out["budget"] = budget
        out["seconds"]["probe"] = budget["probe_seconds"]
    return out


#: The second half's seed is the still's seed plus this (the halves: independent samples)
HALF_SEED_OFFSET = 1000003


def split_spp(spp: int) -> tuple:
    """The samples of the two halves of a ``spp`` still, ``(ceil(spp / 2), floor(spp / 2))``;
    None below 2 spp (no halves)."""
    spp = int(spp)
    return None if spp < 2 else ((spp + 1) // 2, spp // 2)


def _render_halves(scene, integ: dict, src_scene, res, spp: int, seed: int):
    """``spp`` as two independent renders: ``{"image", "halves", "seconds"}``, None below 2."""
    n = split_spp(spp)
    if n is None:
        return None
    import mitsuba as mi

    parts, secs = [], 0.0
    for k, s in zip(n, (seed, (seed + HALF_SEED_OFFSET) % 2**32), strict=True):
        # a stratified or multi-jitter sampler rounds the half's count up (36 for 32: the
        # halves then take more samples than the still's spp) and warns: the count it takes
        # is the half's, without the warning
        level = mi.logger().log_level()
        mi.logger().set_log_level(mi.LogLevel.Error)
        try:
            sensor = make_sensor(src_scene, res, k, s)
        finally:
            mi.logger().set_log_level(level)
        k = int(sensor.sampler().sample_count()) or k
        img, t = render_image(scene, integ, sensor, k, s)
        parts.append((img, k))
        secs += t
    n = (parts[0][1], parts[1][1])
    img = (n[0] * parts[0][0] + n[1] * parts[1][0]) / float(sum(n))
    return {"image": img.astype(np.float32), "halves": tuple(parts), "seconds": secs}


#: spp of the timed probe render of :func:`fit_budget` (after a 1-spp render that compiles)
PROBE_SPP = 4


def fit_budget(scene, integrator: dict, src_scene, res, seed: int, seconds: float,
               extra_cost=None) -> dict:
    """The spp that fills ``seconds`` (probes included) with renders of ``scene``.

    A 1-spp render compiles the kernels (Dr.Jit keeps them for every spp), then a 1-spp and a
    :data:`PROBE_SPP`-spp render are timed warm: the line through them gives the seconds per
    spp and the launch overhead (``fixed``), and ``spp = (seconds - probes - fixed) /
    per_spp``, at least 1 (a budget already spent gives 1).
    ``extra_cost(scene, sensor_at)`` (``sensor_at(spp, seed)``: a sensor) may return the
    ``(seconds per spp, fixed seconds)`` of what follows the render (AOVs and denoising).

    Returns ``{"spp", "seconds", "probe_seconds", "seconds_per_spp", "fixed_seconds"}``.
    """
    t0 = time.perf_counter()

    def sensor_at(spp, s):
        return make_sensor(src_scene, res, spp, s)

    render_image(scene, integrator, sensor_at(1, seed + 7919), 1, seed + 7919)
    _, t1 = render_image(scene, integrator, sensor_at(1, seed + 7921), 1, seed + 7921)
    _, t = render_image(scene, integrator, sensor_at(PROBE_SPP, seed + 7920), PROBE_SPP,
                        seed + 7920)
    # t(spp) = overhead + spp x per_spp, from the warm 1-spp and PROBE_SPP-spp renders (the
    # slope kept within [1/4, 1] x t / PROBE_SPP against timing noise)
    per_spp = min(max((t - t1) / (PROBE_SPP - 1), 0.25 * t / PROBE_SPP), t / PROBE_SPP)
    fixed = max(t - PROBE_SPP * per_spp, 0.0)
    if extra_cost is not None:
        e_per, e_fixed = extra_cost(scene, sensor_at)
        per_spp, fixed = per_spp + e_per, fixed + e_fixed
    probe = time.perf_counter() - t0
    spp = max(1, int((seconds - probe - fixed) / max(per_spp, 1e-9)))
    return {"spp": spp, "seconds": seconds, "probe_seconds": probe, "seconds_per_spp": per_spp,
            "fixed_seconds": fixed}


def check_indirect(solution, param: str = "direct") -> None:
    """Refuse ``direct="render"`` (``param="direct"``) or a final gather (``"gather"``) for a
    solution whose meshes lack the indirect incident radiance (written before it existed)."""
    if any(m.Lin_ind is None or (param == "gather" and getattr(m, "Lin_spec", None) is None)
           for m in solution.meshes):
        where = f" in {solution.path}" if solution.path is not None else ""
        what = "{direct} render needs" if param == "direct" else "{gather} > 0 needs"
        raise ParameterError(param, "render" if param == "direct" else "gather", template=(
            f"{what} the indirect incident radiance per vertex, which the "
            f"solution{where} has not (written by an older mitsuba-discrad): solve again"))


def tonemap(img: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance -> 8-bit sRGB (clamped), (h, w, 3) uint8."""
    x = np.clip(np.nan_to_num(img * exposure), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (srgb * 255 + 0.5).astype(np.uint8)


def write_images(img: np.ndarray, out_exr, bmp: bool = False, exposure: float = 1.0) -> dict:
    """Write ``OUT.exr`` (linear), ``OUT.png`` (tone-mapped sRGB), optionally ``OUT.bmp``."""
    from PIL import Image

    out = Path(out_exr)
    if out.suffix.lower() != ".exr":
        raise ParameterError("out_exr", out_exr, f"must name an .exr file, got {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_exr(img, out)
    files = {"exr": str(out), "png": str(out.with_suffix(".png"))}
    ldr = Image.fromarray(tonemap(img, exposure))
    ldr.save(files["png"])
    if bmp:
        files["bmp"] = str(out.with_suffix(".bmp"))
        ldr.save(files["bmp"])
    return files


