"""``discrad compare`` and ``discrad report``: the comparison of one scene, and the reports on disk.

Each figure has a *compute* step, which renders and solves and writes JSON (and EXR/PNG
stills), and a cheap *plot* step, which reads only those files and draws the matplotlib charts;
``discrad report --plot-only`` redoes the plot step alone.

Layout of ``reports/``::

    README.md                      the index (regenerated)
    <scene>/compare.json           every run's figures + the aggregation (compute step)
    <scene>/reference.exr|.png     the path-traced reference (+ reference.var.exr)
    <scene>/runs/<run>.json|.png   one record and still per run (EXR kept for featured runs)
    <scene>/maps/<run>.*.png       FLIP and relative-error maps of the featured runs
    <scene>/*.png                  charts (plot step)
    stability-<item>/data.json     one stability item (compute step) + its chart(s)
    figure-<name>/data.json        other figures (the image-resolution study), likewise
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

_BASE_LADDER = [  # discrad configurations of both presets
    {"resolution": 24, "sphere_radius": 3.0},
    {"resolution": 32, "sphere_radius": 4.0},
    {"resolution": 48, "sphere_radius": 4.0},
    {"resolution": 48, "sphere_radius": 6.0},
    {"resolution": 48, "sphere_radius": 6.0, "mesh": "uniform"},
]

#: The ladders.  ``quick`` finishes in minutes on 2 cores; ``full`` is documented in
#: reports/README.md with its run time.
PRESETS = {
    "quick": {
        "res": (256, 256), "ref_spp": 1024,
        "discrad": [*_BASE_LADDER, {"resolution": 64, "sphere_radius": 6.0, "mesh": "uniform"}],
        "discrad_spp": 64,
        "path": [4, 16, 64, 256],
        "bake": [4, 16, 64], "bake_mesh_resolution": 32,
        "ptracer": [16, 64],
        "repeats": 2,
    },
    "full": {
        "res": (512, 512), "ref_spp": 8192,
        "discrad": [
            *_BASE_LADDER,
            {"resolution": 64, "sphere_radius": 6.0},
            {"resolution": 64, "sphere_radius": 6.0, "mesh": "uniform"},
            {"resolution": 96, "sphere_radius": 6.0},
            {"resolution": 96, "sphere_radius": 8.0, "mesh": "uniform"},
            {"resolution": 128, "sphere_radius": 8.0, "mesh": "uniform"},
        ],
        "discrad_spp": 32,
        "path": [4, 16, 64, 256, 1024, 4096],
        "bake": [4, 16, 64, 256, 1024], "bake_mesh_resolution": 64,
        "ptracer": [16, 64, 256, 1024],
        "repeats": 3,
    },
}
METHOD_CHOICES = ("discrad", "path", "bake", "ptracer")


def _spec_name(spec: dict) -> str:
    m = spec["method"]
    if m == "discrad":
        s = f"discrad-r{spec['resolution']}-R{spec['sphere_radius']:g}"
        if spec.get("mesh"):
            s += f"-{spec['mesh']}"
        if spec.get("direct") == "discrete":
            s += "-discrete"
        return s
    if m == "bake":
        return f"bake-{spec['samples']:05d}"
    return f"{m}-{spec['spp']:05d}"


def build_specs(cfg: dict, methods=METHOD_CHOICES) -> list[dict]:
    """The method specs of a preset (only ``methods``)."""
    specs = []
    if "discrad" in methods:
        for d in cfg["discrad"]:
            specs.append({"method": "discrad", "spp": cfg["discrad_spp"], **d})
    if "path" in methods:
        specs += [{"method": "path", "spp": s} for s in cfg["path"]]
    if "bake" in methods:
        specs += [{"method": "bake", "samples": s, "mesh_resolution": cfg["bake_mesh_resolution"],
                   "spp": cfg["discrad_spp"]} for s in cfg["bake"]]
    if "ptracer" in methods:
        specs += [{"method": "ptracer", "spp": s} for s in cfg["ptracer"]]
    return specs


def _dump(obj, path: Path) -> None:
    from ..solution.format import jsonable

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=1, default=jsonable))
    os.replace(tmp, path)


def write_half_exr(img, path) -> str:
    """A float16 EXR (half the size; the reports keep their EXRs in it)."""
    import mitsuba as mi

    bmp = mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32))
    bmp = bmp.convert(component_format=mi.Struct.Type.Float16)
    bmp.write(str(path))
    return str(path)


def get_reference(model, spp, res, out_dir: Path | None = None, progress=None) -> dict:
    """The cached reference, copied as ``reference.exr`` (+ ``.var.exr``, ``.png``) into
    ``out_dir``; returns ``{"image", "variance", "meta", "cached", "files"}`` with ``files``
    pointing at the copies when ``out_dir`` is given."""
    from ..render.images import write_images
    from .references import reference_image

    ref = reference_image(model, spp, res, progress=progress)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        files = write_images(ref["image"], out_dir / "reference.exr")
        files["var"] = str(out_dir / "reference.var.exr")
        import mitsuba as mi

        mi.Bitmap(np.ascontiguousarray(ref["variance"], np.float32)).write(files["var"])
        ref = dict(ref, files=files)
    return ref


def compute_compare(scene: str, out_dir, *, defines=None, preset: str = "quick", res=None,
                    ref_spp=None, methods=METHOD_CHOICES, cfg_override=None, workers: int = 1,
                    scheduler=None, keep_exr: bool = False, equal_time_run: bool = True,
                    log=None, ref_progress=None) -> dict:
    """The compute step of one scene's comparison: reference, every run (as Dask tasks), an
    extra path run at discrad's equal time, aggregation, error maps; writes ``compare.json``.

    Returns the ``compare.json`` dict.
    """
    from .. import load_scene
    from ..render.images import read_exr
    from . import metrics as M
    from .methods import spec_time
    from .sweep import aggregate, run_tasks

    t_start = time.perf_counter()
    cfg = dict(PRESETS[preset], **(cfg_override or {}))
    res = tuple(res or cfg["res"])
    ref_spp = int(ref_spp or cfg["ref_spp"])
    out = Path(out_dir)
    run_dir = out / "runs"
    run_dir.mkdir(parents=True, exist_ok=True)
    for p in run_dir.glob("*"):
        if p.is_file():
            p.unlink()
    model = load_scene(scene, **(defines or {}))
    ref = get_reference(model, ref_spp, res, out, progress=ref_progress)
    reference = {"exr": str(Path(ref["files"]["exr"]).resolve()),
                 "var": str(Path(ref["files"]["var"]).resolve())}

    def task(spec, seed):
        return {"name": _spec_name(spec), "scene": scene, "defines": defines or {},
                "res": list(res), "spec": spec, "seed": seed, "reference": reference,
                "out_dir": str(run_dir.resolve())}

    specs = build_specs(cfg, methods)
    tasks = [task(s, 1000 + 17 * i) for i, s in enumerate(specs)]
    repeats = max(1, int(cfg.get("repeats", 1)))
    records = best_of(run_tasks(tasks * repeats, workers, scheduler, progress=log), run_dir)
    agg = aggregate(records)
    # a path run at the best discrad run's wall time: the equal-time still, and a direct check
    # of the interpolated equal-time ratio
    eq = None
    h = agg.get("headline")
    paths = sorted((r for r in records if r["spec"]["method"] == "path"), key=spec_time)
    if equal_time_run and h and len(paths) >= 2:
        t_target = h["best_equal_time"]["time"]
        # path's cost is linear in spp: the ladder's mean rate (robust to noisy small runs)
        rate = sum(r["spec"]["spp"] for r in paths) / max(sum(r["time"] for r in paths), 1e-9)
        top = max(r["spec"]["spp"] for r in paths)
        spp = int(min(max(1, round(rate * t_target)), 4 * top))
        spec = {"method": "path", "spp": spp, "equal_time_of": h["best_equal_time"]["name"]}
        t = task(spec, 99991)
        t["name"] = "path-equal-time"
        eq = best_of(run_tasks([t] * repeats, workers, scheduler, progress=log), run_dir)[0]
        records.append(eq)
    # error maps of the featured runs
    featured = feature_runs(records, agg, eq)
    (out / "maps").mkdir(exist_ok=True)
    ref_img, ref_var = ref["image"], ref["variance"]
    maps = {}
    from PIL import Image

    for label, rec in featured.items():
        img = read_exr(run_dir / f"{rec['name']}.exr")
        _, fmap = M.flip(img, ref_img, error_map=True)
        fp = out / "maps" / f"{rec['name']}.flip.png"
        Image.fromarray((np.clip(fmap, 0, 1) * 255 + 0.5).astype(np.uint8)).save(fp)
        rp = out / "maps" / f"{rec['name']}.relerr.png"
        Image.fromarray(M.error_map_rgb(M.relative_error_map(img, ref_img), 0.5)).save(rp)
        sp = out / "maps" / f"{rec['name']}.signed.png"
        Image.fromarray(M.signed_error_map_rgb(img, ref_img, 0.25)).save(sp)
        maps[label] = {"run": rec["name"], "flip": str(fp.relative_to(out)),
                       "relerr": str(rp.relative_to(out)), "signed": str(sp.relative_to(out)),
                       "png": f"runs/{rec['name']}.png"}
    for k in ("exr", "var"):  # the report's copies of the reference, in half precision
        write_half_exr(read_exr(ref["files"][k]), ref["files"][k])
    keep = {r["name"] for r in featured.values()}
    for p in run_dir.glob("*.exr"):
        if keep_exr:
            continue
        if p.stem in keep:
            img = read_exr(p)
            p.unlink()
            write_half_exr(img, p)
        else:
            p.unlink()
    for r in records:
        for k, v in list(r.get("files", {}).items()):
            if not Path(v).exists():
                r["files"].pop(k)
            else:
                r["files"][k] = str(Path(v).resolve().relative_to(out.resolve()))
    headline = summarize(agg, eq)
    cmp = {"scene": scene, "defines": defines or {}, "res": list(res), "preset": preset,
           "reference": {k: v for k, v in ref["meta"].items()},
           "reference_noise_relmse": M.reference_noise(ref_img, ref_var),
           "reference_cached": ref["cached"], "runs": records, "aggregate": agg,
           "headline": headline, "featured": maps,
           "workers": workers, "scheduler": scheduler, "repeats": repeats,
           "seconds": time.perf_counter() - t_start,
           "cpu_count": os.cpu_count(), "created": time.strftime("%Y-%m-%d %H:%M:%S")}
    _dump(cmp, out / "compare.json")
    return cmp


def best_of(records: list[dict], run_dir: Path) -> list[dict]:
    """Merge repeated runs of the same task (same name and seed, so the same image): the
    fastest one's record, with every wall time in ``times``; rewrites the run's JSON."""
    by: dict[str, list[dict]] = {}
    for r in records:
        by.setdefault(r["name"], []).append(r)
    out = []
    for name, rs in by.items():
        best = dict(min(rs, key=lambda r: r["time"]))
        best["times"] = [r["time"] for r in rs]
        if len(rs) > 1:
            _dump(best, run_dir / f"{name}.json")
        out.append(best)
    return out


def feature_runs(records, agg, eq) -> dict:
    """The runs shown as stills: best discrad (equal time), path at equal time, and the bake and
    ptracer runs closest to discrad's time."""
    out = {}
    h = agg.get("headline")
    by_name = {r["name"]: r for r in records}
    if h:
        d = by_name[h["best_equal_time"]["name"]]
        out["discrad"] = d
        if h["lowest_error"]["name"] != d["name"]:
            out["discrad (lowest error)"] = by_name[h["lowest_error"]["name"]]
        t = d["time"]
    else:
        t = None
    if eq is not None:
        out["path (equal time)"] = eq
    for m in ("path", "bake", "ptracer"):
        rs = [r for r in records if r["spec"]["method"] == m and r["name"] != "path-equal-time"]
        if not rs:
            continue
        if t is None:
            out[m] = rs[-1]
        elif m != "path" or eq is None:
            out[m] = min(rs, key=lambda r: abs(np.log(r["time"] / t)))
    return out


def summarize(agg: dict, eq: dict | None) -> dict | None:
    """The headline figures: equal-time error ratio and equal-error time ratio of discrad
    versus path (interpolated), the direct equal-time check, the crossover."""
    h = agg.get("headline")
    if not h:
        return None
    b = h["best_equal_time"]
    out = {"discrad_run": b["name"], "discrad_time": b["time"], "discrad_error": b["error"],
           "path_error_at_equal_time": b["baseline_error_at_equal_time"],
           "equal_time_error_ratio": b["equal_time_error_ratio"],
           "path_time_at_equal_error": b["baseline_time_at_equal_error"],
           "equal_error_time_ratio": b["equal_error_time_ratio"],
           "extrapolated": b["extrapolated"],
           "lowest_error_run": h["lowest_error"]["name"],
           "lowest_error": h["lowest_error"]["error"],
           "crossover_time": h["crossover_time"], "metric": agg["metric"]}
    if eq is not None:
        e = eq["metrics"][agg["metric"]]
        out["path_equal_time_run"] = {"spp": eq["spec"]["spp"], "time": eq["time"],
                                      "error": e, "error_ratio": e / max(b["error"], 1e-12)}
    return out


def plot_compare(out_dir) -> list[str]:
    """The plot step of one scene's comparison (reads ``compare.json`` and the PNGs)."""
    from . import charts

    out = Path(out_dir)
    cmp = json.loads((out / "compare.json").read_text())
    files = [charts.error_vs_time(cmp, out / "error_vs_time.png"),
             charts.metrics_grid(cmp, out / "metrics_vs_time.png"),
             charts.equal_time_chart(cmp, out / "equal_time_equal_error.png")]
    feat = cmp.get("featured", {})
    runs = {r["name"]: r for r in cmp["runs"]}

    def cap(label, name):
        r = runs[name]
        m = r["metrics"]
        return (f"{label}: {name}\n{r['time']:.2f} s, relMSE {m['relmse_vs_truth']:.2e}, "
                f"FLIP {m['flip']:.3f}")

    panels = [("reference.png", f"reference: path {cmp['reference']['spp']} spp")]
    panels += [(v["png"], cap(k, v["run"])) for k, v in feat.items()]
    n = len(panels)
    panels += [(None, "FLIP map (LDR)")] + [(v["flip"], f"FLIP: {v['run']}")
                                             for v in feat.values()]
    panels += [(None, "relative error\n|x - ref| / (ref + 0.1), 0 to 0.5")]
    panels += [(v["relerr"], f"rel. error: {v['run']}") for v in feat.values()]
    panels = [(str(out / p) if p else None, c) for p, c in panels]
    files.append(charts.image_grid(panels, out / "stills.png", ncols=n,
                                   title=f"{cmp['scene']} {cmp['res'][0]}x{cmp['res'][1]}"))
    return [f for f in files if f]


# --------------------------------------------------------------------------------------------
# the index


def _fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def scene_section(out: Path, d: Path) -> list[str]:
    """The README lines of one scene's comparison."""
    cmp = json.loads((d / "compare.json").read_text())
    rel = d.relative_to(out).as_posix()
    h = cmp.get("headline")
    lines = [f"## {cmp['scene']} ({cmp['res'][0]}x{cmp['res'][1]}): [{rel}/]({rel}/)", ""]
    ref = cmp["reference"]
    lines.append(f"Reference: Mitsuba `path`, unbounded depth, {ref['spp']} spp in "
                 f"{ref['passes']} seeded passes ({ref['seconds']:.0f} s when rendered, cached "
                 f"by scene hash, camera, spp, resolution and variant); its own noise, "
                 f"relMSE {cmp['reference_noise_relmse']:.2e}, is subtracted from every "
                 f"relMSE below (raw values in `compare.json`). Compute step "
                 f"{cmp['seconds']:.0f} s on {cmp['cpu_count']} cores, {cmp['created']}.")
    lines.append("")
    if h:
        eq = h.get("path_equal_time_run")
        lines += [
            f"**discrad versus path, from this run** (best discrad run at equal time: "
            f"`{h['discrad_run']}`, {h['discrad_time']:.2f} s including solve, display meshes "
            f"and render):", "",
            "| figure | value |", "|---|---|",
            f"| discrad relMSE | {h['discrad_error']:.2e} |",
            f"| path relMSE at the same wall time (interpolated) | "
            f"{h['path_error_at_equal_time']:.2e} |",
            f"| **equal-time error ratio** (path / discrad) | "
            f"**{h['equal_time_error_ratio']:.2f}** |",
        ]
        if eq:
            lines.append(f"| path run at that time, measured ({eq['spp']} spp, {eq['time']:.2f} s)"
                         f" | relMSE {eq['error']:.2e}, ratio {eq['error_ratio']:.2f} |")
        lines += [
            f"| path time to reach discrad's relMSE | {h['path_time_at_equal_error']:.2f} s |",
            f"| **equal-error time ratio** (path / discrad) | "
            f"**{h['equal_error_time_ratio']:.2f}** |",
            f"| crossover: path beats the lowest-error discrad run (`{h['lowest_error_run']}`, "
            f"relMSE {h['lowest_error']:.2e}) after | {h['crossover_time']:.2f} s |",
            ""]
        if h.get("extrapolated"):
            lines += ["(path's curve was extrapolated as a power law for these figures.)", ""]
    lines += ["| run | time (s) | relMSE | RMSE | SSIM | FLIP | mean / ref |",
              "|---|---|---|---|---|---|---|"]
    for r in sorted(cmp["runs"], key=lambda r: (r["spec"]["method"], r["time"])):
        m = r["metrics"]
        lines.append(f"| `{r['name']}` | {r['time']:.2f} | {m['relmse_vs_truth']:.2e} | "
                     f"{m['rmse']:.4f} | {m['ssim']:.3f} | {m['flip']:.3f} | "
                     f"{m['brightness_ratio']:.3f} |")
    lines.append("")
    for png, alt in (("error_vs_time.png", "error versus time"),
                     ("equal_time_equal_error.png", "equal-time and equal-error summary"),
                     ("metrics_vs_time.png", "all metrics versus time"),
                     ("stills.png", "stills and error maps")):
        if (d / png).is_file():
            lines.append(f"![{alt}]({rel}/{png})")
    lines.append("")
    return lines


def estimate_preset(cmp: dict, stability_seconds: float, preset: str = "full") -> dict:
    """Run time of ``preset`` estimated from a (quick) comparison's measured rates.

    path/ptracer/reference: samples / the measured samples per second; bake: rays / the
    measured rays per second (vertices scaling with the mesh resolution squared); discrad: a
    power law ``time ~ (elements x directions)^k`` fitted to the measured runs (elements
    ~ resolution^2, directions counted exactly); the stability suite: 4-16x the measured one
    (images with 4x the pixels, references with 4x the samples per pixel; the solves do not
    grow with the pixels).
    """
    from ..transport.directions import discrete_sphere

    cfg = PRESETS[preset]
    runs = [r for r in cmp["runs"] if r["name"] != "path-equal-time"]
    W, H = cmp["res"]

    def rate(method, work):
        rs = [r for r in runs if r["spec"]["method"] == method]
        return sum(work(r) for r in rs) / max(sum(r["time"] for r in rs), 1e-9) if rs else None

    px = W * H
    path_rate = rate("path", lambda r: r["spec"]["spp"] * px)
    pt_rate = rate("ptracer", lambda r: r["spec"]["spp"] * px) or path_rate
    bakes = [r for r in runs if r["spec"]["method"] == "bake"]
    bake_rate = (sum(r["stats"]["rays"] for r in bakes)
                 / max(sum(r["seconds"]["bake"] for r in bakes), 1e-9)) if bakes else None
    fw, fh = cfg["res"]
    fpx = fw * fh
    est = {"reference": cfg["ref_spp"] * fpx / path_rate,
           "path": sum(cfg["path"]) * fpx / path_rate,
           "ptracer": sum(cfg["ptracer"]) * fpx / pt_rate}
    if bakes:
        v = bakes[0]["stats"]["vertices"] * (cfg["bake_mesh_resolution"]
                                             / bakes[0]["spec"]["mesh_resolution"]) ** 2
        est["bake"] = sum(2 * v * s for s in cfg["bake"]) / bake_rate
    ds = [r for r in runs if r["spec"]["method"] == "discrad"]
    if len(ds) >= 2:
        work = np.log([r["stats"]["elements"] * r["stats"]["directions"] for r in ds])
        k, a = np.polyfit(work, np.log([r["time"] for r in ds]), 1)
        if k < 1.0:  # extrapolate at least linearly in elements x directions (conservative)
            a += (k - 1.0) * float(np.max(work))
            k = 1.0
        per_res = np.mean([r["stats"]["elements"] / r["stats"]["resolution"] ** 2 for r in ds])
        total = 0.0
        for d in cfg["discrad"]:
            n_dir = len(discrete_sphere(d["sphere_radius"], half=True, nodes="surfel")[0])
            total += float(np.exp(a + k * np.log(per_res * d["resolution"] ** 2 * n_dir)))
        est["discrad"] = total
        est["equal_time_path_run"] = total / len(cfg["discrad"])
    compare_s = sum(est.values())
    return {"preset": preset, "compare_seconds": compare_s, "parts": est,
            "stability_seconds": [4 * stability_seconds, 16 * stability_seconds],
            "total_seconds": [compare_s + 4 * stability_seconds,
                              compare_s + 16 * stability_seconds],
            "rates": {"path_samples_per_second": path_rate,
                      "bake_rays_per_second": bake_rate}}


def record_timings(out_dir, preset: str, timings: dict) -> dict:
    """Merge the compute steps' wall times into ``out_dir/timings.json``."""
    path = Path(out_dir) / "timings.json"
    old = json.loads(path.read_text()) if path.is_file() else {}
    if old.get("preset") != preset:
        old = {}
    merged = {"preset": preset, "timings": {**old.get("timings", {}), **timings},
              "cpu_count": os.cpu_count(), "updated": time.strftime("%Y-%m-%d %H:%M:%S")}
    merged["total"] = sum(merged["timings"].values())
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    _dump(merged, path)
    return merged


def write_index(out_dir) -> Path:
    """Regenerate ``README.md`` from every ``*/compare.json`` and ``stability-*/data.json``
    under ``out_dir`` (verdicts from the plot step) and ``timings.json``."""
    from . import stability as ST

    out = Path(out_dir)
    tpath = out / "timings.json"
    tinfo = json.loads(tpath.read_text()) if tpath.is_file() else {}
    timings, total, preset = tinfo.get("timings"), tinfo.get("total", 0.0), tinfo.get("preset")
    lines = ["# Reports: discrad versus Mitsuba's path tracer", "",
             "Generated by `discrad report` (do not edit: rerun it). Every folder has a compute "
             "step (JSON, EXR, PNG stills) and a plot step (the charts); `discrad report "
             "--plot-only` redraws the charts from the JSON alone.", "",
             "Timing: every method is timed warm (kernels compiled by an untimed tiny run "
             "first), one run at a time on one Dask worker, each run repeated (2x in the quick "
             "preset, 3x in the full one, the repeats a whole ladder apart) and its fastest "
             "time kept. The machine is shared (2 cores): single wall times vary by up to 2x "
             "from run to run when other jobs run, so ratios between runs made minutes apart "
             "carry that uncertainty. discrad's time is "
             "everything from the loaded scene to the image: solve (voxelise, transport, direct "
             "light, sweeps), display meshes, the solution directory, the hybrid render.", ""]
    if timings:
        lines += [f"Compute steps of the last run (preset `{preset}`, {tinfo['cpu_count']} "
                  f"cores, {tinfo['updated']}): {total:.0f} s in all ({total / 60:.1f} min), "
                  f"of which:", ""]
        lines += [f"- {k}: {v:.0f} s" for k, v in timings.items()]
        lines.append("")
    lines += PRESET_NOTES
    cb = out / "cornell-box" / "compare.json"
    if cb.is_file() and timings and preset == "quick":
        stab = sum(v for k, v in timings.items() if k.startswith("stability"))
        e = estimate_preset(json.loads(cb.read_text()), stab, "full")
        parts = ", ".join(f"{k.replace('_', ' ')} {v / 60:.0f} min" for k, v in
                          e["parts"].items())
        lines += [f"Estimated run time of the full preset on this machine (from the quick "
                  f"run's measured rates: path {e['rates']['path_samples_per_second'] / 1e6:.2f}"
                  f" Msamples/s; not measured): the Cornell box comparison about "
                  f"{e['compare_seconds'] / 60:.0f} min ({parts}), the stability suite "
                  f"{e['stability_seconds'][0] / 60:.0f}-{e['stability_seconds'][1] / 60:.0f} "
                  f"min: {e['total_seconds'][0] / 3600:.1f}-{e['total_seconds'][1] / 3600:.1f} "
                  f"hours in all on 2 cores.", ""]
    for d in sorted(p.parent for p in out.glob("*/compare.json")):
        lines += scene_section(out, d)
    for p in sorted(out.glob("figure-*/data.json")):
        data = json.loads(p.read_text())
        rel = p.parent.relative_to(out).as_posix()
        lines += [f"## [{ST.TITLES[data['item']]}]({rel}/)", "",
                  ST._entry(data["item"])[2](data), ""]
        plotted = p.parent / "plot.json"
        pngs = json.loads(plotted.read_text())["charts"] if plotted.is_file() else []
        lines += [f"![{data['item']}]({rel}/{png})" for png in pngs] + [""]
    items = sorted(out.glob("stability-*/data.json"))
    if items:
        lines += ["## Stability suite: where each method fails", ""]
        for p in items:
            data = json.loads(p.read_text())
            item = data["item"]
            rel = p.parent.relative_to(out).as_posix()
            verdict = ST.ITEMS[item][2](data)
            lines += [f"### [{ST.TITLES[item]}]({rel}/)", "", verdict, ""]
            plotted = p.parent / "plot.json"
            pngs = json.loads(plotted.read_text())["charts"] if plotted.is_file() else []
            lines += [f"![{item}]({rel}/{png})" for png in pngs]
            lines.append("")
    mine = {p.parent for p in out.glob("*/compare.json")}
    mine |= {p.parent for p in out.glob("stability-*/data.json")}
    mine |= {p.parent for p in out.glob("figure-*/data.json")}
    others = sorted(d for d in out.iterdir() if d.is_dir() and d not in mine
                    and (d / "README.md").is_file()) if out.is_dir() else []
    if others:
        lines += ["## Other reports in this folder (not generated by `discrad report`)", ""]
        for d in others:
            head = next((x.lstrip("# ").strip() for x in (d / "README.md").read_text()
                         .splitlines() if x.strip()), d.name)
            lines.append(f"- [{d.name}/]({d.name}/): {head}")
        lines.append("")
    lines += METRIC_NOTES
    path = out / "README.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


PRESET_NOTES = [
    "Presets (`discrad report --preset quick|full`, `discrad compare --preset ...`):", "",
    "| preset | Cornell box | ladders | stability suite |", "|---|---|---|---|",
    "| quick | 256x256, reference 1024 spp | discrad 6 configurations (voxel resolution 24-64, "
    "sphere radius 3-6), path 4-256 spp, vertex bake 4-64 samples, ptracer 16-64 spp | "
    "128x128, reference 1024 spp, small ladders |",
    "| full | 512x512, reference 8192 spp | discrad 10 configurations (24-128, R 3-8), path "
    "4-4096 spp, bake 4-1024 samples (mesh 64), ptracer 16-1024 spp | 256x256, reference "
    "4096 spp, longer ladders |", "",
    "Run the full preset with `discrad report --preset full -o reports-full/` (add `--scheduler "
    "tcp://HOST:8786` to spread the runs over a cluster: each run is one Dask task that writes "
    "its own EXR and JSON; output and cache directories must then be shared).", "",
]

METRIC_NOTES = [
    "## Metrics", "",
    "- relMSE = mean((x - ref)^2 / (ref^2 + 0.01)) over pixels and channels, linear radiance; "
    "\"relMSE\" in the tables and charts is that minus the reference's own noise "
    "(mean(var_ref / (ref^2 + 0.01)), var_ref the variance of the reference mean estimated from "
    "its passes), i.e. an estimate of the error against the noise-free image.",
    "- RMSE: linear radiance. SSIM: scikit-image, on the tone-mapped sRGB images "
    "(`channel_axis=2`, `data_range=1`). FLIP: NVIDIA's `flip-evaluator`, LDR-FLIP of the same "
    "tone-mapped images (mean). mean / ref: mean-brightness ratio.",
    "- Equal time: path's relMSE at the method's wall time, interpolated on path's "
    "error-versus-time curve in log-log (power-law extrapolation outside the ladder, flagged "
    "with *); equal error: path's time to the method's relMSE. The crossover: the time after "
    "which path's error is below the lowest discrad error of the ladder (discrad's bias).",
    "- Vertex bake: the scene's diffuse shapes uniformly subdivided (edges <= bbox / mesh "
    "resolution), vertices split at creases, each vertex's incident radiance estimated by "
    "Mitsuba's `path` (next-event estimation + one cosine ray per sample), shown by the same "
    "hybrid integrator as discrad.", "",
]
