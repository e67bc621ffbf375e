"""``discrad demo``: the main job on the bundled Cornell box (:mod:`mitsuba_discrad.compare.demo`
does the work; this parses the options and prints)."""

from __future__ import annotations

import click
import numpy as np

from ..render.images import DEFAULT_SPP
from .app import Progress, emit
from .options import json_option


def _human(o: dict) -> None:
    sv, im = o["solve"], o["images"]
    click.echo(f"Cornell box: {sv['elements']} elements, {sv['directions']} directions, "
               f"{sv['iterations']} sweeps; discrad solve + meshes + render "
               f"{im['discrad_seconds']:.1f} s")
    click.echo(f"{'shape':14s} {'discrad (R,G,B)':>26s} {'path tracer (R,G,B)':>26s}  error")
    for r in o["comparison"]:
        c = int(np.argmax(r["path"]))
        click.echo(f"{r['id']:14s} " + " ".join(f"{x:8.4f}" for x in r["discrad"]) + " "
                   + " ".join(f"{x:8.4f}" for x in r["path"])
                   + f"  {100 * r['relative_error'][c]:+6.2f}%")
    click.echo(f"image {im['resolution'][0]}x{im['resolution'][1]} against path "
               f"{im['reference_spp']} spp: hybrid ({im['hybrid_spp']} spp) relMSE "
               f"{im['relmse_hybrid']:.2e}, brightness ratio "
               f"{im['brightness_ratio_hybrid']:.4f}; path at equal time "
               f"({im['path_equal_time_spp']} spp) relMSE {im['relmse_path_equal_time']:.2e}")
    click.echo(f"written: {o['output']}/ (solution/, hybrid.png, path_reference.png, "
               f"path_equal_time.png, side_by_side.png, demo.json)")


@click.command("demo")
@click.option("-o", "--output", "out_dir", default="out/demo", show_default=True,
              type=click.Path(file_okay=False))
@click.option("--resolution", type=int, default=None, help="Voxel resolution (default: solver's).")
@click.option("--res", default="256x256", show_default=True, metavar="WxH", help="Image size.")
@click.option("--spp", type=int, default=DEFAULT_SPP, show_default=True,
              help="Hybrid samples per pixel (discrad render's default).")
@click.option("--reference-spp", type=int, default=1024, show_default=True,
              help="Samples per pixel of the path-traced reference image.")
@click.option("--reference-samples", type=int, default=1 << 18, show_default=True,
              help="Path-traced samples per shape for the per-shape reference.")
@json_option
@click.option("--quiet", is_flag=True, help="No progress bars.")
def demo(out_dir, resolution, res, spp, reference_spp, reference_samples, as_json, quiet):
    """The main job on the bundled Cornell box: solve, hybrid render, compare with path tracing.

    Writes the solution, the hybrid image, a path-traced reference image, a path-traced image
    of the same render time as the hybrid's solve + render, a side-by-side still and demo.json.
    """
    from ..compare.demo import run_demo
    from ..render.images import parse_res

    size = parse_res(res)
    with Progress(enabled=not quiet) as prog:
        info = run_demo(out_dir, resolution=resolution, size=size, spp=spp,
                        reference_spp=reference_spp, reference_samples=reference_samples,
                        progress=prog)
    emit(info, as_json, _human)
