"""``discrad solve`` (a solution directory from a scene) and ``discrad bench`` (solver speed)."""

from __future__ import annotations

import time

import click

from ..solve.pipeline import Params
from ..transport import METHODS
from .app import Progress, UserError, emit, flag
from .options import (
    QUALITY_SETS,
    json_option,
    make_mesh_params,
    make_params,
    mesh_options,
    parse_defines,
    quality_options,
    scene_params,
    solve_options,
)


def build_meshes(result, mesh_params, prog):
    """The display meshes of ``result``, one progress step per solved shape."""
    from ..display.meshes import display_meshes

    n = sum(1 for s in result.scene.shapes if s.material != "none")
    prog.stage(f"display meshes ({mesh_params.mesh})", n)
    return display_meshes(result, mesh_params, progress=lambda sid: prog.advance(1))


@click.command("solve")
@click.argument("scene")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Solution directory to write (replaced atomically).")
@solve_options
@quality_options
@mesh_options
@scene_params
@json_option
@click.option("--quiet", is_flag=True, help="No progress bars.")
def solve(scene, out_dir, defines, as_json, quiet, quality, target_error, want_estimate, **opts):
    """Voxelise SCENE, build the transport, solve the discrete radiosity equation."""
    from ..solution.format import Solution

    t_start = time.perf_counter()
    mesh_params = make_mesh_params(opts)
    params = make_params(**opts)
    check_quality_flags(quality, target_error)
    with Progress(enabled=not quiet) as prog:
        result = run_solve(scene, params, parse_defines(defines), prog, quality, target_error,
                           want_estimate)
        t = time.perf_counter()
        meshes = build_meshes(result, mesh_params, prog)
        t_meshes = time.perf_counter() - t
    t = time.perf_counter()
    Solution.from_result(result, meshes, mesh_params).write(out_dir)
    t_write = time.perf_counter() - t
    info = result.summary()
    info["seconds"] = command_seconds(result.seconds, t_start, meshes=t_meshes, write=t_write)
    info["solution"] = str(out_dir)
    info["quality"] = quality
    info["target"] = getattr(result, "target", None)

    def human(o):
        click.echo(f"{o['method']}/{o['solver']}: {o['elements']} elements, {o['directions']} "
                   f"directions, {o['iterations']} sweeps, residual {o['residual']:.2e}", err=True)
        if o.get("error_estimate"):
            e = o["error_estimate"]
            click.echo(f"error estimate: {100 * e['max']:.2f}% ({e['shape']} {e['channel']}; "
                       f"a solve at resolution {e['coarse_resolution']} with rotated "
                       f"directions, {e['seconds']:.1f} s)", err=True)
        if o.get("caustics"):
            c = o["caustics"]
            click.echo(f"caustics: {c['photons']} photons, {c['deposited']} deposited through "
                       f"or off specular surfaces", err=True)
        for s in o["shapes"]:
            r = ", ".join(f"{x:.5f}" for x in s["mean_radiance"])
            click.echo(f"  {s['id']:20s} mean radiance ({r})")
        t = ", ".join(f"{k} {v:.2f}s" for k, v in o["seconds"].items() if v is not None)
        click.echo(f"times: {t}; solution written to {o['solution']}", err=True)

    emit(info, as_json, human)


def check_quality_flags(quality, target_error) -> None:
    """``--quality`` and ``--target-error`` exclude each other and the options they set."""
    from ..solve.quality import check_target

    given = [k for k in QUALITY_SETS if click.get_current_context().get_parameter_source(k)
             == click.core.ParameterSource.COMMANDLINE]
    if quality is not None and target_error is not None:
        raise UserError("--quality and --target-error exclude each other: give one")
    if (quality is not None or target_error is not None) and given:
        which = "--quality" if quality is not None else "--target-error"
        raise UserError(f"{which} sets {', '.join(flag(k) for k in given)}: give one or the "
                        f"other")
    if target_error is not None:
        check_target(target_error)


def run_solve(scene, params, defines: dict, prog, quality, target_error, want_estimate):
    """The solve of the flags: as given, at a ``quality`` level, or to a ``target_error``;
    with the error estimate for the last two or with ``want_estimate``."""
    from ..scene.model import load_scene
    from ..solve import pipeline
    from ..solve import quality as Q

    if quality is None and target_error is None:
        result = pipeline.solve_scene(scene, params, progress=prog, **defines)
        if want_estimate:
            result.error_estimate = Q.error_estimate(result.scene, result, progress=prog)
        return result
    t = time.perf_counter()
    model = load_scene(scene, **defines)
    t_load = time.perf_counter() - t
    if quality is not None:
        result = Q.solve_with_estimate(model, Q.choose_params(model, quality, params), prog)
    else:
        def log(row):
            click.echo(f"target {100 * target_error:.3g}%: resolution {row['resolution']}, "
                       f"R {row['sphere_radius']:.2g}: estimate {100 * row['estimate']:.2f}% "
                       f"({row['seconds']:.1f} s)", err=True)

        result = Q.solve_to_target(model, target_error, params, prog, log=log)
    result.seconds["load"] = t_load
    result.seconds["total"] += t_load
    return result


def process_startup_seconds() -> float | None:
    """Seconds from the process's start to now (Linux ``/proc``), else None."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        import os

        return uptime - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def command_seconds(solve_seconds: dict, t_start: float, **stages) -> dict:
    """Every second of the command: the solve's stages, then ``stages`` (display meshes,
    files, ...), ``total`` (all of them), ``command`` (wall time since the command started:
    the total plus option parsing and the progress display) and ``startup`` (interpreter and
    imports before the command started; None where ``/proc`` is not there).

    The solve's own ``total`` is kept as ``solve_total``.
    """
    out = {k: v for k, v in solve_seconds.items() if k != "total"}
    out["solve_total"] = solve_seconds.get("total")
    out.update(stages)
    out["total"] = sum(v for k, v in out.items() if k != "solve_total")
    now = time.perf_counter()
    out["command"] = now - t_start
    up = process_startup_seconds()
    out["startup"] = None if up is None else max(up - out["command"], 0.0)
    return out


@click.command("bench")
@click.argument("scene", default="cornell-box")
@click.option("--method", type=click.Choice(METHODS), default=Params.method,
              show_default=True)
@click.option("--quick", is_flag=True, help="A short ladder (small resolutions).")
@json_option
def bench(scene, method, quick, as_json):
    """Solver throughput (updates/s) and growth of solve time with elements x directions."""
    from ..solve import bench as B

    ladder = ((24, 3.0), (32, 3.0), (48, 3.0)) if quick else B.DEFAULT_LADDER

    def log(row):
        st, q = row["stages"], row["ratio_to_sweeps"]
        stages = ", ".join(f"{k} {st[k]:.2f}s ({q[k]:.1f}x)" for k in ("voxelise", "transport",
                                                                       "direct"))
        click.echo(f"res {row['resolution']:4d} R {row['sphere_radius']:4.1f}: "
                   f"{row['elements']:7d} elements x {row['directions']:5d} directions; "
                   f"{stages}; sweeps {st['solve']:.2f}s ({row['iterations']} x "
                   f"{1e3 * row['sweep_seconds']:.2f} ms), "
                   f"{row['updates_per_second']:.3g} updates/s", err=True)
        dr_ = row.get("direct_rays") or {}
        if dr_.get("ratio"):
            click.echo(f"    direct light {dr_['direct_seconds']:.3f}s = {dr_['ratio']:.2f}x "
                       f"casting its {dr_['rays'] / 1e6:.2f}M rays alone "
                       f"({dr_['cast_seconds']:.3f}s; traversal only "
                       f"{dr_['traversal_ratio']:.2f}x), {100 * dr_['refined']:.0f}% of the "
                       f"elements refined", err=True)

    # issue 14's ratios first: the command's cold time is this process's first solve
    vs_path = B.command_vs_path(scene, _command_after_solve, _path_seconds)
    click.echo(_vs_path_line(vs_path), err=True)
    out = B.run(scene, ladder, method, log=log)
    out["command_vs_path"] = vs_path

    def human(o):
        click.echo(_vs_path_line(o["command_vs_path"]))
        g = o["growth_exponent"]
        def fmt(v):
            return "n/a" if v is None else f"{v:.2f}"

        click.echo(f"growth exponent (time ~ (elements x directions)^k): sweep "
                   f"{fmt(g['sweep'])}, set-up {fmt(g['transport'])}, direct "
                   f"{fmt(g['stage_direct'])}, voxelise {fmt(g['stage_voxelise'])}, total "
                   f"{fmt(g['total'])}")
        u = o["updates_per_second_at_100k_256"]
        click.echo("updates/s at >= 100k elements and >= 256 directions: "
                   + (f"{u:.3g}" if u else "not measured (ladder too small)"))

    emit(out, as_json, human)


def _command_after_solve(result) -> dict:
    """``discrad solve``'s work after the solve (default mesh options): the display meshes and
    the solution written (to a temporary folder, removed); seconds of each."""
    import tempfile
    from pathlib import Path

    from ..display.meshes import MeshParams, display_meshes
    from ..solution.format import Solution

    t = time.perf_counter()
    meshes = display_meshes(result, MeshParams())
    t_meshes = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        Solution.from_result(result, meshes, MeshParams()).write(Path(d) / "solution")
        t_write = time.perf_counter() - t
    return {"meshes": t_meshes, "write": t_write}


def _path_seconds(model) -> float:
    """Seconds of Mitsuba's ``path`` at the bench's spp and resolution, warm (a 1-spp render
    first compiles its kernels), kernel work finished."""
    from ..render.images import integrator_dict, make_sensor, render_image
    from ..solve import bench as B

    sensor = make_sensor(model.mi_scene, B.PATH_RES, B.PATH_SPP, 0)
    integrator = integrator_dict("path")
    render_image(model.mi_scene, integrator, sensor, 1, 0)
    return render_image(model.mi_scene, integrator, sensor, B.PATH_SPP, 0)[1]


def _vs_path_line(v: dict) -> str:
    """One line of :func:`~mitsuba_discrad.solve.bench.command_vs_path`'s ratios."""
    c, w, r, q = v["cold"], v["warm"], v["command_to_path"], v["setup_to_sweeps"]
    res = "x".join(str(x) for x in v["path_resolution"])
    return (f"default solve command: cold {c['command']:.2f}s, warm {w['command']:.2f}s; path "
            f"{v['path_spp']} spp {res}: {v['path_seconds']:.2f}s; command / path: cold "
            f"{r['cold']:.3f}, warm {r['warm']:.3f} (target <= "
            f"{v['targets']['command_to_path']}); line set-up / sweeps: cold {q['cold']:.2f}, "
            f"warm {q['warm']:.2f} (target <= {v['targets']['setup_to_sweeps']})")
