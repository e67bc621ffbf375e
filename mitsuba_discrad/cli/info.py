"""``discrad doctor`` and ``discrad scene-info``: what the machine and a scene hold."""

from __future__ import annotations

import click

from .app import emit
from .options import json_option, parse_defines, scene_params


@click.command("doctor")
@json_option
def doctor(as_json):
    """Print the Dr.Jit variant, the libLLVM in use, the GPU and versions."""
    from .. import runtime

    info = runtime.describe()

    def human(o):
        for k, v in o.items():
            if k == "llvm_candidates":
                v = ", ".join(f"{c['version']}:{c['path']}" for c in v) or "-"
            click.echo(f"{k:16s} {v}")

    emit(info, as_json, human)


@click.command("scene-info")
@click.argument("scene")
@scene_params
@click.option("--tessellation", default=3, show_default=True, type=int,
              help="Subdivision level for analytic shapes (sphere, disk, cylinder).")
@json_option
def scene_info(scene, defines, tessellation, as_json):
    """Shapes, materials, emitters and bounding box of SCENE."""
    from ..scene.model import load_scene

    model = load_scene(scene, tessellation=tessellation, **parse_defines(defines))
    info = model.summary()

    def human(o):
        click.echo(f"scene: {o['source']}")
        click.echo(f"{'id':20s} {'tris':>6s} {'area':>9s} {'material':9s} reflectance / emission")
        for s in o["shapes"]:
            r = ", ".join(f"{x:.3f}" for x in s["reflectance"])
            e = ", ".join(f"{x:.3g}" for x in s["emission"])
            click.echo(f"{s['id']:20s} {s['triangles']:6d} {s['area']:9.4f} {s['material']:9s} "
                       f"({r}) / ({e})")
        for e in o["emitters"]:
            click.echo(f"emitter: {e['type']} {e.get('shape', '')}")
        click.echo(f"bbox: {o['bbox']}")

    emit(info, as_json, human)
