"""``discrad reference``, ``compare`` and ``report``: the comparison commands (the work is done
by :mod:`mitsuba_discrad.compare`)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..compare.presets import METHOD_CHOICES, PRESETS, build_specs
from ..render.images import parse_res
from .app import Progress, UserError, emit
from .options import json_option, parse_defines, scene_params


def _scene_res(model, res):
    """``res`` or the scene's own film size."""
    if res is not None:
        return res
    sensors = model.mi_scene.sensors()
    if not sensors:
        raise UserError("the scene has no sensor (camera) to render from")
    size = sensors[0].film().crop_size()
    return int(size[0]), int(size[1])


def _ladder(text, cast=int, name="ladder"):
    if text is None:
        return None
    try:
        vals = [cast(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"--{name} expects comma-separated numbers, got {text!r}") from None
    if not vals or min(vals) <= 0:
        raise UserError(f"--{name} expects positive numbers, got {text!r}")
    return vals


def _discrad_ladder(text):
    """``"48x4,64x6u"`` -> [{"resolution": 48, "sphere_radius": 4}, {..., "mesh": "uniform"}]."""
    if text is None:
        return None
    out = []
    for item in text.split(","):
        item = item.strip()
        d = {}
        if item.endswith("u"):
            d["mesh"] = "uniform"
            item = item[:-1]
        try:
            r, R = item.lower().split("x")
            d.update(resolution=int(r), sphere_radius=float(R))
        except ValueError:
            raise UserError(f"--discrad expects RESxR items (e.g. 48x4,64x6u), got "
                            f"{text!r}") from None
        if d["resolution"] < 2 or d["sphere_radius"] < 1:
            raise UserError(f"--discrad: resolution >= 2 and R >= 1, got {item!r}")
        out.append(d)
    return out


@click.command("reference")
@click.argument("scene")
@click.option("--spp", type=int, default=4096, show_default=True)
@click.option("--res", default=None, metavar="WxH", help="Image size (default: the scene's).")
@click.option("--passes", type=int, default=None,
              help="Seeded passes (default: the largest divisor of spp up to 16).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--no-cache", is_flag=True, help="Render even when cached; write no cache.")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="REF.exr (mean); REF.var.exr (variance of the mean) and REF.png beside it.")
@scene_params
@json_option
@click.option("--quiet", is_flag=True, help="No progress bar.")
def reference(scene, spp, res, passes, seed, no_cache, out, defines, as_json, quiet):
    """Path-traced reference image of SCENE (Mitsuba `path`, unbounded depth), cached."""
    from ..compare import metrics as M
    from ..compare.references import cache_dir, default_passes, reference_image, write_reference
    from ..scene.model import load_scene

    if spp < 1:
        raise UserError(f"--spp must be >= 1, got {spp}")
    if not str(out).lower().endswith(".exr"):
        raise UserError(f"-o must name an .exr file, got {out}")
    passes = passes or default_passes(spp)
    if passes < 1 or spp % passes:
        raise UserError(f"--passes must divide --spp ({spp}), got {passes}")
    model = load_scene(scene, **parse_defines(defines))
    wh = _scene_res(model, parse_res(res))
    with Progress(enabled=not quiet) as prog:
        prog.stage(f"reference ({spp} spp, {passes} passes)", passes)
        done = [0]

        def step(k, n):
            prog.advance(k - done[0])
            done[0] = k

        ref = reference_image(model, spp, wh, passes=passes, seed=seed, cache=not no_cache,
                              progress=step)
    files = write_reference(ref, out)
    info = {"scene": model.source, "spp": spp, "res": list(wh), "passes": passes, "seed": seed,
            "cached": ref["cached"], "seconds": ref["meta"]["seconds"],
            "samples_per_second": ref["meta"]["samples_per_second"],
            "mean": ref["image"].reshape(-1, 3).mean(0).tolist(),
            "noise_relmse": M.reference_noise(ref["image"], ref["variance"]),
            "key": ref["meta"]["key"], "cache_dir": str(cache_dir()), "files": files}

    def human(o):
        how = "cached" if o["cached"] else f"rendered in {o['seconds']:.1f} s"
        click.echo(f"reference {o['res'][0]}x{o['res'][1]}, {o['spp']} spp ({how}); its own "
                   f"noise (relMSE) {o['noise_relmse']:.2e} -> {o['files']['exr']}")

    emit(info, as_json, human)


def _compare_options(f):
    opts = [
        click.option("--preset", type=click.Choice(tuple(PRESETS)), default="quick",
                     show_default=True, help="Ladders and resolution (see reports/README.md)."),
        click.option("--res", default=None, metavar="WxH",
                     help="Image size (default: the preset's)."),
        click.option("--ref-spp", type=int, default=None,
                     help="Reference spp (default: the preset's)."),
        click.option("--methods", default=",".join(METHOD_CHOICES), show_default=True,
                     help=f"Comma-separated subset of {', '.join(METHOD_CHOICES)}."),
        click.option("--discrad", "discrad_ladder", default=None, metavar="RESxR,...",
                     help="discrad ladder: voxel resolution x sphere radius, 'u' suffix for "
                     "uniform display meshes (e.g. 32x4,48x6u)."),
        click.option("--discrad-spp", type=int, default=None, help="Hybrid render spp."),
        click.option("--path-spp", default=None, metavar="N,...", help="path spp ladder."),
        click.option("--bake-samples", default=None, metavar="N,...",
                     help="Vertex-bake samples ladder."),
        click.option("--bake-mesh-resolution", type=int, default=None,
                     help="Vertex bake: bbox / edge length of its mesh."),
        click.option("--ptracer-spp", default=None, metavar="N,...", help="ptracer spp ladder."),
        click.option("--workers", type=int, default=1, show_default=True,
                     help="LocalCluster worker processes (0: run in this process, no Dask). "
                     "More than 1 on one machine makes runs share cores and skews timings."),
        click.option("--scheduler", default=None, metavar="ADDRESS",
                     help="Use an existing dask.distributed cluster (e.g. tcp://host:8786); "
                     "the output directory must be on a file system the workers share."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def _overrides(discrad_ladder, discrad_spp, path_spp, bake_samples, bake_mesh_resolution,
               ptracer_spp):
    o = {}
    for key, val in (("discrad", _discrad_ladder(discrad_ladder)),
                     ("path", _ladder(path_spp, name="path-spp")),
                     ("bake", _ladder(bake_samples, name="bake-samples")),
                     ("ptracer", _ladder(ptracer_spp, name="ptracer-spp"))):
        if val is not None:
            o[key] = val
    if discrad_spp is not None:
        if discrad_spp < 1:
            raise UserError(f"--discrad-spp must be >= 1, got {discrad_spp}")
        o["discrad_spp"] = discrad_spp
    if bake_mesh_resolution is not None:
        if bake_mesh_resolution < 1:
            raise UserError("--bake-mesh-resolution must be >= 1")
        o["bake_mesh_resolution"] = bake_mesh_resolution
    return o


def _methods(text):
    ms = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in ms if m not in METHOD_CHOICES]
    if bad or not ms:
        raise UserError(f"--methods: unknown {', '.join(bad) or '(none)'}; allowed: "
                        f"{', '.join(METHOD_CHOICES)}")
    return tuple(ms)


def _run_logger(prog, total):
    prog.stage("runs", total)

    def log(rec):
        m = rec.get("metrics", {})
        prog.advance(1, last=rec["name"], relmse=float(m.get("relmse_vs_truth", 0.0)))

    return log


@click.command("compare")
@click.argument("scene")
@_compare_options
@click.option("-o", "--output", "out_dir", default=None, type=click.Path(file_okay=False),
              help="Output directory (default: out/compare/<scene>).")
@click.option("--keep-exr", is_flag=True, help="Keep every run's EXR (default: featured only).")
@click.option("--plots/--no-plots", default=True, show_default=True, help="Draw the charts.")
@scene_params
@json_option
@click.option("--quiet", is_flag=True, help="No progress bars.")
def compare(scene, preset, res, ref_spp, methods, discrad_ladder, discrad_spp, path_spp,
            bake_samples, bake_mesh_resolution, ptracer_spp, workers, scheduler, out_dir,
            keep_exr, plots, defines, as_json, quiet):
    """Compare discrad with Mitsuba's path tracer (and a vertex bake, ptracer) on SCENE."""
    from ..compare import report as RP

    if workers < 0:
        raise UserError(f"--workers must be >= 0, got {workers}")
    if ref_spp is not None and ref_spp < 1:
        raise UserError(f"--ref-spp must be >= 1, got {ref_spp}")
    ms = _methods(methods)
    over = _overrides(discrad_ladder, discrad_spp, path_spp, bake_samples,
                      bake_mesh_resolution, ptracer_spp)
    out = Path(out_dir or Path("out") / "compare" / Path(scene).stem)
    cfg = dict(PRESETS[preset], **over)
    n = (len(build_specs(cfg, ms)) + 1) * max(1, int(cfg.get("repeats", 1)))
    with Progress(enabled=not quiet) as prog:
        prog.stage("reference", 1)
        cmp = RP.compute_compare(scene, out, defines=parse_defines(defines), preset=preset,
                                 res=parse_res(res), ref_spp=ref_spp, methods=ms, cfg_override=over,
                                 workers=workers, scheduler=scheduler, keep_exr=keep_exr,
                                 ref_progress=lambda k, total: prog.bar.update(
                                     prog.task, completed=k, total=total),
                                 log=None if quiet else _lazy_log(prog, n))
    if plots:
        cmp["charts"] = RP.plot_compare(out)
    info = {"scene": cmp["scene"], "res": cmp["res"], "preset": preset, "output": str(out),
            "reference": cmp["reference"], "reference_noise_relmse":
            cmp["reference_noise_relmse"], "runs": [_run_row(r) for r in cmp["runs"]],
            "headline": cmp["headline"], "comparison": cmp["aggregate"]["runs"],
            "seconds": cmp["seconds"], "charts": cmp.get("charts", [])}

    def human(o):
        click.echo(f"{o['scene']} {o['res'][0]}x{o['res'][1]}: reference {o['reference']['spp']} "
                   f"spp (noise {o['reference_noise_relmse']:.2e} relMSE, subtracted)")
        click.echo(f"{'run':32s} {'time s':>8s} {'relMSE':>9s} {'RMSE':>8s} {'SSIM':>6s} "
                   f"{'FLIP':>6s} {'bright':>6s}")
        for r in o["runs"]:
            click.echo(f"{r['name']:32s} {r['time']:8.2f} {r['relmse']:9.2e} {r['rmse']:8.4f} "
                       f"{r['ssim']:6.3f} {r['flip']:6.3f} {r['brightness_ratio']:6.3f}")
        h = o["headline"]
        if h:
            click.echo(f"discrad {h['discrad_run']} ({h['discrad_time']:.2f} s): path's error "
                       f"at equal time / discrad's = {h['equal_time_error_ratio']:.2f}; path's "
                       f"time to equal error / discrad's = {h['equal_error_time_ratio']:.2f}")
        click.echo(f"written: {o['output']}/compare.json")

    emit(info, as_json, human)


class _lazy_log:
    """A run logger that opens its progress stage at the first finished run."""

    def __init__(self, prog, total):
        self.prog, self.total, self.log = prog, total, None

    def __call__(self, rec):
        if self.log is None:
            self.log = _run_logger(self.prog, self.total)
        self.log(rec)


def _run_row(r: dict) -> dict:
    m = r.get("metrics", {})
    return {"name": r["name"], "method": r["spec"]["method"], "spec": r["spec"],
            "time": r["time"], "seconds": r["seconds"], "relmse": m.get("relmse_vs_truth"),
            "relmse_raw": m.get("relmse"), "rmse": m.get("rmse"), "ssim": m.get("ssim"),
            "flip": m.get("flip"), "brightness_ratio": m.get("brightness_ratio"),
            "stats": {k: v for k, v in r.get("stats", {}).items() if k != "shapes"}}


@click.command("report")
@click.argument("scenes", nargs=-1)
@click.option("-o", "--output", "out_dir", default="reports", show_default=True,
              type=click.Path(file_okay=False))
@click.option("--preset", type=click.Choice(tuple(PRESETS)), default="quick",
              show_default=True)
@click.option("--stability/--no-stability", default=True, show_default=True,
              help="Run the stability suite (and the image-resolution figure) too.")
@click.option("--only", default=None, metavar="ITEM,...",
              help="Stability items or figures to run alone (default: all, after the scenes' "
              "comparisons; with --only, only the SCENES named are compared); see "
              "reports/README.md.")
@click.option("--plot-only", is_flag=True,
              help="Redo the cheap plot step from the JSON already there.")
@click.option("--workers", type=int, default=1, show_default=True,
              help="LocalCluster worker processes (0: no Dask).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="An existing dask.distributed scheduler.")
@json_option
@click.option("--quiet", is_flag=True, help="No progress bars.")
def report(scenes, out_dir, preset, stability, only, plot_only, workers, scheduler, as_json,
           quiet):
    """Regenerate the reports: one comparison per SCENE (default: cornell-box), the stability
    suite, and the README.md index."""
    from ..compare import index as IX
    from ..compare import modes as MD
    from ..compare import report as RP
    from ..compare import stability as ST

    if workers < 0:
        raise UserError(f"--workers must be >= 0, got {workers}")
    # --only ITEM,... regenerates those items alone (and the scenes named, if any)
    scenes = list(scenes) or ([] if only else ["cornell-box"])
    known = list(ST.FIGURES) + list(MD.ITEMS) + list(ST.ITEMS)
    items = known if stability else []
    if only:
        items = [x.strip() for x in only.split(",") if x.strip()]
        bad = [x for x in items if x not in known]
        if bad:
            raise UserError(f"--only: unknown item(s) {', '.join(bad)}; known: "
                            f"{', '.join(known)}")
    out = Path(out_dir)
    t0 = time.perf_counter()
    timings = {}
    with Progress(enabled=not quiet) as prog:
        for scene in scenes:
            d = out / Path(scene).stem
            if not plot_only:
                prog.stage(f"compare {Path(scene).stem}", 1)
                t = time.perf_counter()
                RP.compute_compare(scene, d, preset=preset, workers=workers,
                                   scheduler=scheduler)
                timings[f"compare {scene}"] = time.perf_counter() - t
                prog.advance(1)
            if not (d / "compare.json").is_file():
                raise UserError(f"no {d / 'compare.json'}: run without --plot-only first")
            RP.plot_compare(d)
        for item in items:
            mod = MD if item in MD.ITEMS else ST  # the render-modes figures, or the suite's
            d = out / mod.folder(item)
            if not plot_only:
                prog.stage(f"stability: {item}", 1)
                t = time.perf_counter()
                mod.compute(item, d, preset)
                timings[f"stability {item}"] = time.perf_counter() - t
                prog.advance(1)
            if not (d / "data.json").is_file():
                raise UserError(f"no {d / 'data.json'}: run without --plot-only first")
            mod.plot(item, d)
    total = time.perf_counter() - t0
    if not plot_only:
        IX.record_timings(out, preset, timings)
    index = IX.write_index(out)
    info = {"output": str(out), "preset": preset, "scenes": scenes, "stability": items,
            "plot_only": plot_only, "seconds": total, "timings": timings, "index": str(index)}

    def human(o):
        for k, v in o["timings"].items():
            click.echo(f"{k:36s} {v:7.1f} s", err=True)
        click.echo(f"reports written to {o['output']} ({o['seconds']:.0f} s); index {o['index']}")

    emit(info, as_json, human)
