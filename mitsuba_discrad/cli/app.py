"""The ``discrad`` command: a thin layer over the library.

Contract (kept stable): ``--json`` prints exactly one JSON object on stdout, human-readable progress
goes to stderr; exit 0 on success, 2 on a user error (one ``error: ...`` line on stderr, no
traceback), 1 on an internal error.
"""

from __future__ import annotations

import json
import sys
import time
import warnings

import click
import numpy as np

from ..solution.format import jsonable

EXIT_USER = 2


class UserError(click.ClickException):
    exit_code = EXIT_USER

    def show(self, file=None):
        click.echo(f"error: {self.format_message()}", err=True)


def _emit(obj: dict, as_json: bool, human) -> None:
    if as_json:
        click.echo(json.dumps(obj, default=jsonable))
    else:
        human(obj)


def _lib():
    """Import the library (chooses the backend); backend problems are user errors."""
    try:
        import mitsuba_discrad
    except ImportError as ex:  # pragma: no cover - broken install
        raise click.ClickException(f"cannot import mitsuba_discrad: {ex}") from ex
    return mitsuba_discrad


class DiscradGroup(click.Group):
    """Turns library errors into the CLI's exit codes."""

    def invoke(self, ctx):
        from ..errors import DiscradError
        from ..runtime import BackendError

        try:
            return super().invoke(ctx)
        except (DiscradError, BackendError) as ex:
            raise UserError(str(ex)) from None


@click.group(cls=DiscradGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mitsuba-discrad")
def main():
    """Discrete radiosity for Mitsuba 3: solve, render, compare against path tracing.

    SCENE is a Mitsuba XML file or the name of a bundled scene (e.g. cornell-box).
    """
    warnings.filterwarnings("default")


def scene_params(f):
    return click.option("-D", "--define", "defines", multiple=True, metavar="NAME=VALUE",
                        help="Set an XML $parameter (repeatable), e.g. -D wall_thickness=0.01.")(f)


def parse_defines(defines) -> dict:
    out = {}
    for d in defines:
        if "=" not in d:
            raise UserError(f"--define expects NAME=VALUE, got {d!r}")
        k, v = d.split("=", 1)
        if not k.strip().isidentifier():
            raise UserError(f"--define expects NAME=VALUE with a parameter name, got {d!r}")
        out[k.strip()] = v.strip()
    return out


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def doctor(as_json):
    """Print the Dr.Jit variant, the libLLVM in use, the GPU and versions."""
    from .. import runtime

    info = runtime.describe()

    def human(o):
        for k, v in o.items():
            if k == "llvm_candidates":
                v = ", ".join(f"{c['version']}:{c['path']}" for c in v) or "-"
            click.echo(f"{k:16s} {v}")

    _emit(info, as_json, human)


@main.command("scene-info")
@click.argument("scene")
@scene_params
@click.option("--tessellation", default=3, show_default=True, type=int,
              help="Subdivision level for analytic shapes (sphere, disk, cylinder).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def scene_info(scene, defines, tessellation, as_json):
    """Shapes, materials, emitters and bounding box of SCENE."""
    lib = _lib()
    model = lib.load_scene(scene, tessellation=tessellation, **parse_defines(defines))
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

    _emit(info, as_json, human)


class Progress:
    """A rich progress display on stderr, one bar per pipeline stage."""

    def __init__(self, enabled: bool = True):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as RichProgress

        self.enabled = enabled
        self.bar = RichProgress(
            TextColumn("{task.description:28s}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
            console=Console(stderr=True), disable=not enabled, transient=False)
        self.task = None

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        return self.bar.__exit__(*exc)

    def stage(self, name: str, total: int) -> None:
        if self.task is not None:
            self.bar.update(self.task, completed=self.bar.tasks[self.task].total)
        self.task = self.bar.add_task(name, total=total, info="")

    def advance(self, n: int = 1, **info) -> None:
        text = " ".join(f"{k} {v:.2e}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in info.items())
        self.bar.update(self.task, advance=n, info=text)


def solve_options(f):
    from ..solve.pipeline import DEFAULT_SPHERE_RADIUS, Params
    from ..voxels.voxelize import DEFAULT_RESOLUTION

    opts = [
        click.option("--method", type=click.Choice(["lines", "sphere"]), default="lines",
                     show_default=True, help="Transport: discrete lines (fast) or the seed's "
                     "per-element rays through the discrete sphere."),
        click.option("--solver", type=click.Choice(["jacobi", "gauss-seidel"]),
                     default="jacobi", show_default=True),
        click.option("--resolution", type=int, default=DEFAULT_RESOLUTION, show_default=True,
                     help="Voxels along the longest side of the scene's bounding box."),
        click.option("--voxel-size", type=float, default=None,
                     help="Voxel edge length (overrides --resolution)."),
        click.option("--sphere-radius", type=float, default=DEFAULT_SPHERE_RADIUS,
                     show_default=True, help="Radius R of the discrete sphere (sets the "
                     "direction count, ~19 R^2 with surfel nodes)."),
        click.option("--nodes", type=click.Choice(["surfel", "voxel"]), default="surfel",
                     show_default=True, help="One direction per outer surfel (centroid) or "
                     "per sphere voxel (the seed)."),
        click.option("--direct", type=click.Choice(["shoot", "discrete"]), default="shoot",
                     show_default=True, help="Direct light shot by emitter sampling, or "
                     "gathered along the discrete directions like everything else."),
        click.option("--direct-samples", type=int, default=Params.direct_samples,
                     show_default=True, help="Emitter samples per element (--direct shoot)."),
        click.option("--footprint", type=float, default=Params.footprint, show_default=True,
                     help="Receiver footprint (voxel sizes): each element's gathered indirect "
                     "light is averaged over a disc of its own plane (less voxel-sized "
                     "noise, indirect light blurred over the disc); 0: off."),
        click.option("--tol", type=float, default=Params.tol, show_default=True,
                     help="Stop when the max relative change between sweeps is below it."),
        click.option("--max-iterations", type=int, default=Params.max_iterations,
                     show_default=True),
        click.option("--max-memory", type=float, default=Params.max_memory / 2**30,
                     show_default=True, help="Refuse solves estimated to need more (GiB)."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def mesh_options(f):
    from ..display.meshes import MeshParams

    d = MeshParams()
    opts = [
        click.option("--mesh", type=click.Choice(["adaptive", "uniform", "original"]),
                     default=d.mesh, show_default=True,
                     help="Display meshes: adaptive subdivision where radiance varies, uniform "
                     "subdivision, or the scene's own triangles."),
        click.option("--transfer", type=click.Choice(["restricted", "plain"]),
                     default=d.transfer, show_default=True,
                     help="Vertex radiance from elements of the same shape, side and "
                     "orientation, or the seed's plain average of all elements around."),
        click.option("--transfer-radius", type=float, default=d.transfer_radius,
                     show_default=True,
                     help="Radius of the averaging kernel around each vertex (voxel sizes)."),
        click.option("--simple-points", type=click.Choice(["keep", "remove-hidden",
                                                            "remove-all"]),
                     default=d.simple_points, show_default=True,
                     help="Remove non-visible 26-simple voxels (or all simple voxels) before "
                     "the vertex transfer (the seed's chapter 4)."),
        click.option("--min-size", type=float, default=d.min_size, show_default=True,
                     help="Never split a triangle smaller than this (voxel sizes)."),
        click.option("--size-limit", type=float, default=d.size_limit, show_default=True,
                     help="sigma: small/large triangle limit (voxel sizes); 0: all triangles "
                     "are large (split when s d l > 1)."),
        click.option("--sensitivity", type=float, default=d.sensitivity, show_default=True,
                     help="s: the higher, the more splitting."),
        click.option("--criterion", type=click.Choice(["interpolation", "seed"]),
                     default=d.criterion, show_default=True,
                     help="Split where Gouraud interpolation is wrong, or (the seed's reading) "
                     "where the control points' colours are far apart."),
        click.option("--control-density", type=int, default=d.control_density,
                     show_default=True, help="Control points per triangle edge."),
        click.option("--max-edge", type=float, default=d.max_edge, show_default=True,
                     help="Uniform mode: longest edge (voxel sizes)."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def make_mesh_params(opts: dict):
    """Pop the mesh options out of ``opts`` into a MeshParams."""
    from ..display.meshes import MeshParams

    keys = ("mesh", "transfer", "transfer_radius", "simple_points", "min_size", "size_limit",
            "sensitivity", "criterion", "control_density", "max_edge")
    return MeshParams(**{k: opts.pop(k) for k in keys})


def build_meshes(result, mesh_params, prog):
    from ..display.meshes import display_meshes

    n = sum(1 for s in result.scene.shapes if s.material != "none")
    prog.stage(f"display meshes ({mesh_params.mesh})", n)
    return display_meshes(result, mesh_params, progress=lambda sid: prog.advance(1))


def make_params(method, solver, resolution, voxel_size, sphere_radius, nodes, direct,
                direct_samples, footprint, tol, max_iterations, max_memory):
    from ..solve.pipeline import Params

    return Params(method=method, solver=solver, resolution=resolution, voxel_size=voxel_size,
                  sphere_radius=sphere_radius, nodes=nodes, direct=direct,
                  direct_samples=direct_samples, footprint=footprint, tol=tol,
                  max_iterations=max_iterations,
                  max_memory=int(max_memory * 2**30))


@main.command()
@click.argument("scene")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Solution directory to write (replaced atomically).")
@solve_options
@mesh_options
@scene_params
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quiet", is_flag=True, help="No progress bars.")
def solve(scene, out_dir, defines, as_json, quiet, **opts):
    """Voxelise SCENE, build the transport, solve the discrete radiosity equation."""
    _lib()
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

    _emit(info, as_json, human)


@main.command()
@click.argument("scene", default="cornell-box")
@click.option("--method", type=click.Choice(["lines", "sphere"]), default="lines",
              show_default=True)
@click.option("--quick", is_flag=True, help="A short ladder (small resolutions).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def bench(scene, method, quick, as_json):
    """Solver throughput (updates/s) and growth of solve time with elements x directions."""
    _lib()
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

    _emit(out, as_json, human)


@main.command()
@click.option("-o", "--output", "out_dir", default="out/demo", show_default=True,
              type=click.Path(file_okay=False))
@click.option("--resolution", type=int, default=None, help="Voxel resolution (default: solver's).")
@click.option("--res", default="256x256", show_default=True, metavar="WxH", help="Image size.")
@click.option("--spp", type=int, default=64, show_default=True, help="Hybrid samples per pixel.")
@click.option("--reference-spp", type=int, default=1024, show_default=True,
              help="Samples per pixel of the path-traced reference image.")
@click.option("--reference-samples", type=int, default=1 << 18, show_default=True,
              help="Path-traced samples per shape for the per-shape reference.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quiet", is_flag=True, help="No progress bars.")
def demo(out_dir, resolution, res, spp, reference_spp, reference_samples, as_json, quiet):
    """The main job on the bundled Cornell box: solve, hybrid render, compare with path tracing.

    Writes the solution, the hybrid image, a path-traced reference image, a path-traced image
    of the same render time as the hybrid's solve + render, a side-by-side still and demo.json.
    """
    _lib()
    from pathlib import Path

    from ..compare.shape_reference import shape_radiance
    from ..display.meshes import MeshParams
    from ..render import images as R
    from ..solution import format as solution
    from ..solve import pipeline

    out = Path(out_dir)
    params = pipeline.Params()
    if resolution:
        params.resolution = resolution
    size = R.parse_res(res)
    with Progress(enabled=not quiet) as prog:
        result = pipeline.solve_scene("cornell-box", params, progress=prog)
        mesh_params = MeshParams()
        t0 = time.perf_counter()
        meshes = build_meshes(result, mesh_params, prog)
        result.seconds["meshes"] = time.perf_counter() - t0
        solution.write(result, out / "solution", meshes, mesh_params)
        prog.stage("hybrid render", 1)
        model = result.scene
        R.render_solution(model, out / "solution", "discrad", 1, (16, 16))  # JIT warm-up
        hyb = R.render_solution(model, out / "solution", "discrad", spp, size)
        prog.advance(1)
        prog.stage("path-traced reference image", 1)
        sensor = R.make_sensor(model.mi_scene, size, reference_spp, seed=1)
        ref_img, ref_secs = R.render_image(model.mi_scene, R.integrator_dict("path"), sensor,
                                           reference_spp, seed=1)
        prog.advance(1)
        # the path tracer given the hybrid's whole time (solve + meshes + render)
        discrad_secs = result.seconds["total"] + result.seconds["meshes"] + \
            hyb["seconds"]["render"]
        per_spp = ref_secs / reference_spp
        eq_spp = max(1, int(discrad_secs / per_spp))
        prog.stage(f"path tracer at equal time ({eq_spp} spp)", 1)
        sensor = R.make_sensor(model.mi_scene, size, eq_spp, seed=2)
        eq_img, eq_secs = R.render_image(model.mi_scene, R.integrator_dict("path"), sensor,
                                         eq_spp, seed=2)
        prog.advance(1)
        prog.stage("per-shape path-traced reference", 1)
        ref = shape_radiance(model.mi_scene, reference_samples)
        prog.advance(1)

    def relmse(x, y):
        return float(np.mean((x - y) ** 2 / (y**2 + 0.01)))

    files = {"hybrid": R.write_images(hyb["image"], out / "hybrid.exr"),
             "reference": R.write_images(ref_img, out / "path_reference.exr"),
             "path_equal_time": R.write_images(eq_img, out / "path_equal_time.exr")}
    from PIL import Image

    stills = [Image.open(files[k]["png"]) for k in ("hybrid", "path_equal_time", "reference")]
    side = Image.new("RGB", (sum(im.width for im in stills), stills[0].height))
    for k, im in enumerate(stills):
        side.paste(im, (k * im.width, 0))
    side.save(out / "side_by_side.png")
    rows = []
    for s in result.shape_means():
        r = ref[s["id"]]
        got, want = np.asarray(s["mean_radiance"]), r["mean"]
        rel = (got - want) / np.maximum(want, 1e-12)
        rows.append({"id": s["id"], "discrad": got.tolist(), "path": want.tolist(),
                     "path_stderr": r["stderr"].tolist(), "relative_error": rel.tolist()})
    images = {
        "resolution": list(size), "hybrid_spp": spp, "reference_spp": reference_spp,
        "discrad_seconds": discrad_secs, "hybrid_render_seconds": hyb["seconds"]["render"],
        "path_equal_time_spp": eq_spp, "path_equal_time_seconds": eq_secs,
        "brightness_ratio_hybrid": float(hyb["image"].mean() / ref_img.mean()),
        "relmse_hybrid": relmse(hyb["image"], ref_img),
        "relmse_path_equal_time": relmse(eq_img, ref_img),
    }
    info = {"solve": result.summary(), "comparison": rows, "images": images, "files": files,
            "output": str(out)}
    (out / "demo.json").write_text(json.dumps(info, indent=1, default=jsonable))

    def human(o):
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

    _emit(info, as_json, human)


@main.command()
@click.argument("scene")
@click.option("--solution", "sol_dir", required=True, type=click.Path(file_okay=False),
              help="Solution directory written by `discrad solve`.")
@click.option("--integrator", type=click.Choice(["discrad", "preview"]), default="discrad",
              show_default=True, help="The hybrid, or the Z-buffer preview.")
@click.option("--spp", type=int, default=16, show_default=True)
@click.option("--res", default=None, metavar="WxH", help="Image size (default: the scene's).")
@click.option("--facets", is_flag=True, help="Draw the facet edges over the image.")
@click.option("--max-depth", type=int, default=None, help="Hybrid: longest specular chain.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--bmp", is_flag=True, help="Also write OUT.bmp (the seed's format).")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="OUT.exr (linear); OUT.png (tone-mapped) is written beside it.")
@scene_params
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def render(scene, sol_dir, integrator, spp, res, facets, max_depth, seed, bmp, out, defines,
           as_json):
    """Render SCENE with a solution: the hybrid (default) or the preview."""
    lib = _lib()
    from ..render import images as R

    if spp < 1:
        raise UserError(f"--spp must be >= 1, got {spp}")
    t0 = time.perf_counter()
    model = lib.load_scene(scene, **parse_defines(defines))
    load = time.perf_counter() - t0
    r = R.render_solution(model, sol_dir, integrator, spp, R.parse_res(res), facets, seed,
                          max_depth)
    files = R.write_images(r["image"], out, bmp)
    info = {"integrator": integrator, "spp": spp, "resolution": r["resolution"],
            "seconds": {"load": load + r["seconds"]["load"], "render": r["seconds"]["render"]},
            "mean": r["image"].reshape(-1, 3).mean(0).tolist(), "files": files}

    def human(o):
        click.echo(f"{o['integrator']}: {o['resolution'][0]}x{o['resolution'][1]}, {o['spp']} spp, "
                   f"render {o['seconds']['render']:.2f}s -> {o['files']['exr']}")

    _emit(info, as_json, human)


@main.command()
@click.argument("scene")
@click.option("--solution", "sol_dir", required=True, type=click.Path(file_okay=False),
              help="Solution directory written by `discrad solve` (solved once, for all frames).")
@click.option("--frames", type=int, default=30, show_default=True,
              help="Frames of the orbit (360 / FRAMES degrees each).")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Directory for frame_000.png, frame_001.png, ...")
@click.option("--integrator", type=click.Choice(["discrad", "preview"]), default="preview",
              show_default=True, help="The hybrid, or the Z-buffer preview.")
@click.option("--spp", type=int, default=4, show_default=True)
@click.option("--res", default=None, metavar="WxH", help="Image size (default: the scene's).")
@click.option("--axis", type=click.Choice(["up", "y"]), default="up", show_default=True,
              help="Orbit about the camera's up vector or world +y, through the bbox centre.")
@click.option("--distance", type=float, default=None,
              help="Distance from the centre (default: the camera's own).")
@click.option("--facets", is_flag=True, help="Draw the facet edges over the frames.")
@click.option("--exr", is_flag=True, help="Also write frame_NNN.exr (linear).")
@click.option("--seed", type=int, default=0, show_default=True)
@scene_params
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def flythrough(scene, sol_dir, frames, out_dir, integrator, spp, res, axis, distance, facets,
               exr, seed, defines, as_json, quiet):
    """Orbit the camera around SCENE and render every frame from ONE solution."""
    lib = _lib()
    from ..render import flythrough as FT
    from ..render import images as R

    if frames < 1:
        raise UserError(f"--frames must be >= 1, got {frames}")
    if spp < 1:
        raise UserError(f"--spp must be >= 1, got {spp}")
    model = lib.load_scene(scene, **parse_defines(defines))
    with Progress(enabled=not quiet) as prog:
        prog.stage(f"flythrough ({integrator})", frames)
        info = FT.render_orbit(model, sol_dir, out_dir, frames, integrator, spp,
                               R.parse_res(res), axis, distance, seed, exr, facets,
                               progress=lambda i, s: prog.advance(1, s=float(s)))

    def human(o):
        click.echo(f"{o['frames']} frames {o['resolution'][0]}x{o['resolution'][1]}, "
                   f"{o['spp']} spp ({o['integrator']}): {1e3 * o['mean_seconds_per_frame']:.1f} "
                   f"ms/frame ({1e3 * o['mean_seconds_per_frame_warm']:.1f} without the first) "
                   f"-> {o['output']}")

    _emit(info, as_json, human)


@main.command("export")
@click.argument("sol_dir", type=click.Path(file_okay=False))
@click.option("--format", "fmt", type=click.Choice(["ply", "gltf"]), default="ply",
              show_default=True, help="PLY, or binary glTF (.glb).")
@click.option("--exposure", type=float, default=None,
              help="Tone-mapping scale (default: automatic).")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def export_cmd(sol_dir, fmt, exposure, out, as_json):
    """One vertex-coloured mesh of a solution (tone-mapped sRGB colours + linear radiance)."""
    _lib()
    from ..render.export import export

    info = export(sol_dir, out, fmt, exposure)
    _emit(info, as_json, lambda o: click.echo(
        f"{o['format']}: {o['vertices']} vertices, {o['faces']} faces -> {o['file']}"))


def _not_yet(name):
    @main.command(name, help="(not implemented yet)",
                  context_settings={"ignore_unknown_options": True, "allow_extra_args": True})
    @click.pass_context
    def cmd(ctx):
        raise UserError(f"'discrad {name}' is not implemented yet")

    return cmd


from . import reports as cli_reports  # noqa: E402,F401  (registers reference, compare, report)

for _name in ("reference", "compare", "report", "export"):
    if _name not in main.commands:
        _not_yet(_name)


def run():  # pragma: no cover
    sys.exit(main())
