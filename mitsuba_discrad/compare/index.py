"""The reports' index: ``README.md`` from the compute steps' JSON, the timings, and the run-time
estimate of the full preset.

:func:`write_index` reads every ``*/compare.json``, ``stability-*/data.json`` and
``figure-*/data.json`` under the reports folder (verdicts from the items' plot step) and
``timings.json`` (:func:`record_timings`); :func:`estimate_preset` extrapolates the quick
comparison's measured rates to the full preset.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ..files import write_json
from .presets import PRESET_NOTES, PRESETS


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
    lines += peer_headline(cmp.get("headline_path_oidn"))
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


def peer_headline(p: dict | None) -> list[str]:
    """The second headline: discrad versus path + OIDN at equal time and equal error
    (:func:`~mitsuba_discrad.compare.report.summarize_peer`); nothing without it."""
    if not p:
        return []
    lines = [
        f"**discrad versus path + OIDN, from this run** (Mitsuba `path` at low spp denoised by "
        f"Intel Open Image Denoise with albedo and normal AOVs, render + AOVs + denoise timed; "
        f"best discrad run at equal time: `{p['discrad_run']}`, {p['discrad_time']:.2f} s):", "",
        "| figure | value |", "|---|---|",
        f"| discrad relMSE | {p['discrad_error']:.2e} |",
        f"| path + OIDN relMSE at the same wall time (interpolated) | "
        f"{p['baseline_error_at_equal_time']:.2e} |",
        f"| **equal-time error ratio vs path + OIDN** (path + OIDN / discrad) | "
        f"**{p['equal_time_error_ratio']:.2f}** |",
        f"| path + OIDN time to reach discrad's relMSE | "
        f"{p['baseline_time_at_equal_error']:.2f} s |",
        f"| **equal-error time ratio vs path + OIDN** | **{p['equal_error_time_ratio']:.2f}** |",
        ""]
    if p.get("extrapolated"):
        lines += ["(path + OIDN's curve was extrapolated as a power law for these figures.)", ""]
    return lines


def estimate_preset(cmp: dict, stability_seconds: float, preset: str = "full") -> dict:
    """Run time of ``preset`` estimated from a (quick) comparison's measured rates.

    path/ptracer/reference: samples / the measured samples per second; path + OIDN: path's
    samples at path's rate, the AOV samples at their measured rate, and the denoiser's measured
    time per pixel and image; bake: rays / the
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
    oidn = [r for r in runs if r["spec"]["method"] == "path-oidn"]
    if oidn and cfg.get("path_oidn"):
        aov_rate = (sum(r["spec"]["spp"] * px for r in oidn)
                    / max(sum(r["seconds"]["aovs"] for r in oidn), 1e-9))
        per_px = float(np.mean([r["seconds"]["denoise"] for r in oidn])) / px
        est["path_oidn"] = (sum(cfg["path_oidn"]) * fpx * (1 / path_rate + 1 / aov_rate)
                            + len(cfg["path_oidn"]) * per_px * fpx)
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
    write_json(merged, path)
    return merged


def write_index(out_dir) -> Path:
    """Regenerate ``README.md`` from every ``*/compare.json`` and ``stability-*/data.json``
    under ``out_dir`` (verdicts from the plot step) and ``timings.json``."""
    out = Path(out_dir)
    tpath = out / "timings.json"
    tinfo = json.loads(tpath.read_text()) if tpath.is_file() else {}
    lines = intro_lines(tinfo) + PRESET_NOTES + estimate_lines(out, tinfo)
    for d in sorted(p.parent for p in out.glob("*/compare.json")):
        lines += scene_section(out, d)
    lines += item_sections(out) + other_reports(out) + METRIC_NOTES
    path = out / "README.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def intro_lines(tinfo: dict) -> list[str]:
    """The index's head: what it is, how runs are timed, the last run's compute steps."""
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
             "light, sweeps), display meshes, the solution (bound in memory), the hybrid "
             "render.", ""]
    if timings:
        lines += [f"Compute steps of the last run (preset `{preset}`, {tinfo['cpu_count']} "
                  f"cores, {tinfo['updated']}): {total:.0f} s in all ({total / 60:.1f} min), "
                  f"of which:", ""]
        lines += [f"- {k}: {v:.0f} s" for k, v in timings.items()]
        lines.append("")
    return lines


def estimate_lines(out: Path, tinfo: dict) -> list[str]:
    """The full preset's estimated run time (:func:`estimate_preset`), after a quick run."""
    timings = tinfo.get("timings")
    cb = out / "cornell-box" / "compare.json"
    if not (cb.is_file() and timings and tinfo.get("preset") == "quick"):
        return []
    stab = sum(v for k, v in timings.items() if k.startswith("stability"))
    e = estimate_preset(json.loads(cb.read_text()), stab, "full")
    parts = ", ".join(f"{k.replace('_', ' ')} {v / 60:.0f} min" for k, v in
                      e["parts"].items())
    return [f"Estimated run time of the full preset on this machine (from the quick "
            f"run's measured rates: path {e['rates']['path_samples_per_second'] / 1e6:.2f}"
            f" Msamples/s; not measured): the Cornell box comparison about "
            f"{e['compare_seconds'] / 60:.0f} min ({parts}), the stability suite "
            f"{e['stability_seconds'][0] / 60:.0f}-{e['stability_seconds'][1] / 60:.0f} "
            f"min: {e['total_seconds'][0] / 3600:.1f}-{e['total_seconds'][1] / 3600:.1f} "
            f"hours in all on 2 cores.", ""]


def _charts(folder: Path) -> list[str]:
    """The chart files the plot step of an item drew (its ``plot.json``)."""
    plotted = folder / "plot.json"
    return json.loads(plotted.read_text())["charts"] if plotted.is_file() else []


def item_sections(out: Path) -> list[str]:
    """The figures (``figure-*``) and the stability suite (``stability-*``): title, verdict,
    charts."""
    from . import modes as MD
    from . import stability as ST

    lines = []
    for p in sorted(out.glob("figure-*/data.json")):
        data = json.loads(p.read_text())
        rel = p.parent.relative_to(out).as_posix()
        item = data["item"]
        if item in MD.ITEMS:  # the render-modes figures (compare/modes.py)
            lines += [f"## [{MD.title(item, data)}]({rel}/)", "", MD.verdict_modes(data), ""]
        else:
            lines += [f"## [{ST.TITLES[item]}]({rel}/)", "", ST.entry(item)[2](data), ""]
        lines += [f"![{data['item']}]({rel}/{png})" for png in _charts(p.parent)] + [""]
    items = sorted(out.glob("stability-*/data.json"))
    if items:
        lines += ["## Stability suite: where each method fails", ""]
        for p in items:
            data = json.loads(p.read_text())
            item = data["item"]
            rel = p.parent.relative_to(out).as_posix()
            verdict = ST.ITEMS[item][2](data)
            lines += [f"### [{ST.TITLES[item]}]({rel}/)", "", verdict, ""]
            lines += [f"![{item}]({rel}/{png})" for png in _charts(p.parent)]
            lines.append("")
    return lines


def other_reports(out: Path) -> list[str]:
    """Links to the folders with a README.md that ``discrad report`` did not generate."""
    mine = {p.parent for p in out.glob("*/compare.json")}
    mine |= {p.parent for p in out.glob("stability-*/data.json")}
    mine |= {p.parent for p in out.glob("figure-*/data.json")}
    others = sorted(d for d in out.iterdir() if d.is_dir() and d not in mine
                    and (d / "README.md").is_file()) if out.is_dir() else []
    if not others:
        return []
    lines = ["## Other reports in this folder (not generated by `discrad report`)", ""]
    for d in others:
        head = next((x.lstrip("# ").strip() for x in (d / "README.md").read_text()
                     .splitlines() if x.strip()), d.name)
        lines.append(f"- [{d.name}/]({d.name}/): {head}")
    lines.append("")
    return lines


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
    "hybrid integrator as discrad.",
    "- path + OIDN: Mitsuba's `path` (the same images as the path runs of the same seed), "
    "albedo and shading-normal AOVs from Mitsuba's `aov` integrator at the same spp, and Intel "
    "Open Image Denoise's `RT` filter (`pyoidn`, CPU, HDR, high quality, the AOVs prefiltered); "
    "its time is render + AOVs + denoise. The second headline is discrad's equal-time ratio "
    "against its curve.", "",
]
