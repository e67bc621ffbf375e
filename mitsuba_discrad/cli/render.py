"""``discrad render``, ``flythrough`` and ``export``: pictures and meshes of a solution."""

from __future__ import annotations

import time

import click

from ..render.denoise import denoiser_available
from ..render.export import FORMATS
from ..render.flythrough import AXES
from ..render.images import (
    DEFAULT_DIRECT,
    DEFAULT_GATHER,
    DEFAULT_SPP,
    DIRECT_LIGHT,
    GATHER_AUTO,
    PREVIEW_SPP,
    WALK_DIRECT,
    WALK_GATHER,
    WALK_SPP,
)
from .app import Progress, UserError, emit
from .options import SOLUTION_INTEGRATORS, json_option, parse_defines, scene_params
from .solve import command_seconds

#: Smallest film side denoised by default (a meter's one pixel has no neighbourhood to use)
MIN_DENOISE_SIZE = 16


@click.command("render")
@click.argument("scene")
@click.option("--solution", "sol_dir", required=True, type=click.Path(file_okay=False),
              help="Solution directory written by `discrad solve`.")
@click.option("--integrator", type=click.Choice(SOLUTION_INTEGRATORS), default="discrad",
              show_default=True, help="The hybrid, or the Z-buffer preview.")
@click.option("--spp", type=int, default=None, help=f"Samples per pixel (default: {DEFAULT_SPP} "
              f"for the hybrid, {PREVIEW_SPP} for the preview).")
@click.option("--res", default=None, metavar="WxH", help="Image size (default: the scene's).")
@click.option("--facets", is_flag=True, help="Draw the facet edges over the image.")
@click.option("--max-depth", type=int, default=None, help="Hybrid: longest specular chain.")
@click.option("--direct", type=click.Choice(DIRECT_LIGHT), default=DEFAULT_DIRECT,
              show_default=True, help="Hybrid: direct light from the radiosity, or rendered per "
              "pixel (emitter sampling + MIS; the radiosity gives the indirect light).")
@click.option("--gather", default=GATHER_AUTO, show_default=True,
              help="Hybrid: final-gather "
              "rays per camera-visible diffuse point (0: none: the point's own interpolated "
              "radiance; N: the radiosity is looked up where the rays land; auto: from the "
              f"indirect share s of the solution's light, round({DEFAULT_GATHER} s / (1 - s)) "
              f"in 1..{DEFAULT_GATHER}).")
@click.option("--denoise/--no-denoise", default=None, help="Denoise the still with Intel Open "
              "Image Denoise (pyoidn), guided by albedo and normal AOVs of the rendered scene "
              "(default: the hybrid's still is denoised when pyoidn is installed and the film "
              "is at least 16 pixels on each side).")
@click.option("--time", "time_budget", type=float, default=None, metavar="S",
              help="Spend about S seconds on the image (solution loading, probe renders, the "
              "render and, with --denoise, AOVs and denoising): the spp is chosen from a timed "
              "probe render; not with --spp.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--bmp", is_flag=True, help="Also write OUT.bmp (the seed's format).")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="OUT.exr (linear); OUT.png (tone-mapped) is written beside it.")
@scene_params
@json_option
@click.pass_context
def render(ctx, scene, sol_dir, integrator, spp, res, facets, max_depth, direct, gather, denoise,
           time_budget, seed, bmp, out, defines, as_json):
    """Render SCENE with a solution: the hybrid (default) or the preview."""
    from ..render import images as R
    from ..scene.model import load_scene

    hybrid = integrator == "discrad"
    if spp is None:
        spp = DEFAULT_SPP if hybrid else PREVIEW_SPP
    if spp < 1:
        raise UserError(f"--spp must be >= 1, got {spp}")
    gather = _gather_value(gather)
    explicit = ctx.get_parameter_source("gather") == click.core.ParameterSource.COMMANDLINE
    if gather != 0 and not hybrid and explicit:
        raise UserError(f"--gather needs --integrator discrad, got {integrator}")
    if time_budget is not None:
        if not time_budget > 0 or time_budget == float("inf"):
            raise UserError(f"--time must be a number of seconds > 0, got {time_budget}")
        if ctx.get_parameter_source("spp") == click.core.ParameterSource.COMMANDLINE:
            raise UserError("--time chooses the spp itself: give --time or --spp, not both")
    t0 = time.perf_counter()
    model = load_scene(scene, **parse_defines(defines))
    load = time.perf_counter() - t0
    if denoise is None:  # auto: the hybrid's still, where the film is an image worth it
        sensors = model.mi_scene.sensors()
        size = R.parse_res(res) or (tuple(sensors[0].film().size()) if sensors else (0, 0))
        denoise = hybrid and min(size) >= MIN_DENOISE_SIZE and denoiser_available()
    # a denoised still is rendered as two halves: the denoised image is blended with the
    # noisy one where the halves' difference says the denoiser is the worse (render/denoise.py)
    r = R.render_solution(model, sol_dir, integrator, spp, R.parse_res(res), facets, seed,
                          max_depth, direct if hybrid else None, gather if hybrid else None,
                          time_budget=None if time_budget is None else time_budget - load,
                          extra_cost=_denoise_cost if denoise is not False and hybrid
                          and denoiser_available() else None, halves=bool(denoise))
    spp = r["spp"]
    # every second of the command: the scene, the solution bound to it (loaded, substituted),
    # probes, the render, AOVs + denoiser, the files; total, command wall and start-up
    seconds = {"load": load, "bind": r["seconds"]["load"], "render": r["seconds"]["render"]}
    if "probe" in r["seconds"]:
        seconds["probe"] = r["seconds"]["probe"]
    if denoise:
        from ..render.denoise import denoise_still

        sensor = R.make_sensor(model.mi_scene, R.parse_res(res), spp, seed)
        d = denoise_still(r["scene"], sensor, r["image"], spp, seed, halves=r.get("halves"))
        r["image"] = d["image"]
        seconds.update(d["seconds"])
    t_write = time.perf_counter()
    files = R.write_images(r["image"], out, bmp)
    seconds = command_seconds(seconds, t0, write=time.perf_counter() - t_write)
    seconds.pop("solve_total", None)
    info = {"integrator": integrator, "spp": spp, "resolution": r["resolution"],
            "direct": direct if hybrid else None, "gather": r["gather"] if hybrid else None,
            "denoised": denoise, "seconds": seconds,
            "mean": r["image"].reshape(-1, 3).mean(0).tolist(), "files": files}
    if time_budget is not None:
        info["time_budget"] = {"seconds": time_budget, "spent": time.perf_counter() - t0,
                               "seconds_per_spp": r["budget"]["seconds_per_spp"]}

    def human(o):
        dn = (f" + AOVs {o['seconds']['aovs']:.2f}s + denoise {o['seconds']['denoise']:.2f}s"
              if o["denoised"] else "")
        g = f"gather {o['gather']}, " if o["gather"] is not None else ""
        click.echo(f"{o['integrator']}: {o['resolution'][0]}x{o['resolution'][1]}, "
                   f"{o['spp']} spp, {g}render {o['seconds']['render']:.2f}s{dn} -> "
                   f"{o['files']['exr']}")

    emit(info, as_json, human)


def _denoise_cost(scene, sensor_at) -> tuple:
    """``--time --denoise``: (AOV seconds per spp, denoiser seconds) from a timed probe."""
    from ..render.denoise import aov_images, blend, denoise
    from ..render.images import PROBE_SPP

    aov_images(scene, sensor_at(1, 1), 1, 1)  # compiles
    albedo, normal, t_aov = aov_images(scene, sensor_at(PROBE_SPP, 2), PROBE_SPP, 2)
    t0 = time.perf_counter()
    blend(((albedo, 1), (normal, 1)), denoise(albedo, albedo, normal))
    return t_aov / PROBE_SPP, time.perf_counter() - t0


@click.command("flythrough")
@click.argument("scene")
@click.option("--solution", "sol_dir", required=True, type=click.Path(file_okay=False),
              help="Solution directory written by `discrad solve` (solved once, for all frames).")
@click.option("--frames", type=int, default=30, show_default=True,
              help="Frames of the orbit (360 / FRAMES degrees each).")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Directory for frame_000.png, frame_001.png, ...")
@click.option("--integrator", type=click.Choice(SOLUTION_INTEGRATORS), default="discrad",
              show_default=True, help="The hybrid, or the Z-buffer preview.")
@click.option("--spp", type=int, default=None, help=f"Samples per pixel (default: {WALK_SPP} "
              f"for the hybrid, 4 for the preview).")
@click.option("--direct", type=click.Choice(DIRECT_LIGHT), default=WALK_DIRECT,
              show_default=True, help="Hybrid: direct light from the radiosity (cheapest per "
              "frame), or rendered per pixel.")
@click.option("--gather", type=int, default=WALK_GATHER, show_default=True,
              help="Hybrid: final-gather rays per camera-visible diffuse point.")
@click.option("--res", default=None, metavar="WxH", help="Image size (default: the scene's).")
@click.option("--axis", type=click.Choice(AXES), default="up", show_default=True,
              help="Orbit about the camera's up vector or world +y, through the bbox centre.")
@click.option("--distance", type=float, default=None,
              help="Distance from the centre (default: the camera's own).")
@click.option("--facets", is_flag=True, help="Draw the facet edges over the frames.")
@click.option("--exr", is_flag=True, help="Also write frame_NNN.exr (linear).")
@click.option("--seed", type=int, default=0, show_default=True)
@scene_params
@json_option
@click.option("--quiet", is_flag=True, help="No progress bar.")
def flythrough(scene, sol_dir, frames, out_dir, integrator, spp, direct, gather, res, axis,
               distance, facets, exr, seed, defines, as_json, quiet):
    """Orbit the camera around SCENE and render every frame from ONE solution."""
    from ..render import flythrough as FT
    from ..render import images as R
    from ..scene.model import load_scene

    if frames < 1:
        raise UserError(f"--frames must be >= 1, got {frames}")
    hybrid = integrator == "discrad"
    if spp is None:
        spp = WALK_SPP if hybrid else 4
    if spp < 1:
        raise UserError(f"--spp must be >= 1, got {spp}")
    if gather < 0:
        raise UserError(f"--gather must be >= 0, got {gather}")
    model = load_scene(scene, **parse_defines(defines))
    with Progress(enabled=not quiet) as prog:
        prog.stage(f"flythrough ({integrator})", frames)
        info = FT.render_orbit(model, sol_dir, out_dir, frames, integrator, spp,
                               R.parse_res(res), axis, distance, seed, exr, facets,
                               progress=lambda i, s: prog.advance(1, s=float(s)),
                               direct=direct if hybrid else None,
                               gather=gather if hybrid else None)

    def human(o):
        click.echo(f"{o['frames']} frames {o['resolution'][0]}x{o['resolution'][1]}, "
                   f"{o['spp']} spp ({o['integrator']}): {1e3 * o['mean_seconds_per_frame']:.1f} "
                   f"ms/frame ({1e3 * o['mean_seconds_per_frame_warm']:.1f} without the first) "
                   f"-> {o['output']}")

    emit(info, as_json, human)


@click.command("export")
@click.argument("sol_dir", type=click.Path(file_okay=False))
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="ply",
              show_default=True, help="PLY, or binary glTF (.glb).")
@click.option("--exposure", type=float, default=None,
              help="Tone-mapping scale (default: automatic).")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False))
@json_option
def export_cmd(sol_dir, fmt, exposure, out, as_json):
    """One vertex-coloured mesh of a solution (tone-mapped sRGB colours + linear radiance)."""
    from ..render.export import export

    info = export(sol_dir, out, fmt, exposure)
    emit(info, as_json, lambda o: click.echo(
        f"{o['format']}: {o['vertices']} vertices, {o['faces']} faces -> {o['file']}"))


def _gather_value(gather):
    """``--gather``: ``auto`` or an integer >= 0 (one ``error:`` line otherwise)."""
    if gather == GATHER_AUTO:
        return gather
    try:
        n = int(gather)
    except (TypeError, ValueError):
        raise UserError(f"--gather must be 'auto' or an integer >= 0, got {gather!r}") from None
    if n < 0:
        raise UserError(f"--gather must be 'auto' or an integer >= 0, got {gather}")
    return n
