"""``discrad solve`` (a solution directory from a scene) and ``discrad bench`` (solver speed)."""

from __future__ import annotations

import click

from ..solve.pipeline import Params
from ..transport import METHODS
from .app import Progress, emit
from .options import (
    json_option,
    make_mesh_params,
    make_params,
    mesh_options,
    parse_defines,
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
@mesh_options
@scene_params
@json_option
@click.option("--quiet", is_flag=True, help="No progress bars.")
def solve(scene, out_dir, defines, as_json, quiet, **opts):
    """Voxelise SCENE, build the transport, solve the discrete radiosity equation."""
    from ..solution import format as solution
    from ..solve import pipeline

    mesh_params = make_mesh_params(opts)
    params = make_params(**opts)
    with Progress(enabled=not quiet) as prog:
        result = pipeline.solve_scene(scene, params, progress=prog, **parse_defines(defines))
        meshes = build_meshes(result, mesh_params, prog)
    solution.write(result, out_dir, meshes, mesh_params)
    info = result.summary()
    info["solution"] = str(out_dir)

    def human(o):
        click.echo(f"{o['method']}/{o['solver']}: {o['elements']} elements, {o['directions']} "
                   f"directions, {o['iterations']} sweeps, residual {o['residual']:.2e}", err=True)
        for s in o["shapes"]:
            r = ", ".join(f"{x:.5f}" for x in s["mean_radiance"])
            click.echo(f"  {s['id']:20s} mean radiance ({r})")
        t = ", ".join(f"{k} {v:.2f}s" for k, v in o["seconds"].items())
        click.echo(f"times: {t}; solution written to {o['solution']}", err=True)

    emit(info, as_json, human)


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
        click.echo(f"res {row['resolution']:4d} R {row['sphere_radius']:4.1f}: "
                   f"{row['elements']:7d} elements x {row['directions']:5d} directions, "
                   f"set-up {row['transport_seconds']:6.2f}s, sweep "
                   f"{1e3 * row['sweep_seconds']:7.2f} ms, "
                   f"{row['updates_per_second']:.3g} updates/s", err=True)

    out = B.run(scene, ladder, method, log=log)

    def human(o):
        g = o["growth_exponent"]
        click.echo(f"growth exponent (time ~ (elements x directions)^k): sweep {g['sweep']:.2f}, "
                   f"set-up {g['transport']:.2f}, total {g['total']:.2f}")
        u = o["updates_per_second_at_100k_256"]
        click.echo("updates/s at >= 100k elements and >= 256 directions: "
                   + (f"{u:.3g}" if u else "not measured (ladder too small)"))

    emit(out, as_json, human)
