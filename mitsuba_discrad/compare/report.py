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

from ..files import read_exr, write_exr, write_json
from .presets import METHOD_CHOICES, PRESETS, build_specs, spec_name


def get_reference(model, spp, res, out_dir: Path | None = None, progress=None) -> dict:
    """The cached reference, copied as ``reference.exr`` (+ ``.var.exr``, ``.png``) into
    ``out_dir``; returns ``{"image", "variance", "meta", "cached", "files"}`` with ``files``
    pointing at the copies when ``out_dir`` is given."""
    from .references import reference_image, write_reference

    ref = reference_image(model, spp, res, progress=progress)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        ref = dict(ref, files=write_reference(ref, out_dir / "reference.exr"))
    return ref


def compute_compare(scene: str, out_dir, *, defines=None, preset: str = "quick", res=None,
                    ref_spp=None, methods=METHOD_CHOICES, cfg_override=None, workers: int = 1,
                    scheduler=None, keep_exr: bool = False, equal_time_run: bool = True,
                    log=None, ref_progress=None) -> dict:
    """The compute step of one scene's comparison: reference, every run (as Dask tasks), an
    extra path run at discrad's equal time, aggregation, error maps; writes ``compare.json``
    (``headline``: discrad versus path; ``headline_path_oidn``: versus path + OIDN,
    :func:`summarize_peer`).

    Returns the ``compare.json`` dict.
    """
    from .. import load_scene
    from . import metrics as M
    from .sweep import aggregate

    t_start = time.perf_counter()
    cfg = dict(PRESETS[preset], **(cfg_override or {}))
    res = tuple(res or cfg["res"])
    out = Path(out_dir)
    run_dir = clean_run_dir(out)
    model = load_scene(scene, **(defines or {}))
    ref = get_reference(model, int(ref_spp or cfg["ref_spp"]), res, out, progress=ref_progress)
    make_task = task_maker(scene, defines, res, ref, run_dir)
    repeats = max(1, int(cfg.get("repeats", 1)))

    def run(tasks):
        return run_repeated(tasks, repeats, run_dir, workers, scheduler, log)

    records = run([make_task(s, 1000 + 17 * i)
                   for i, s in enumerate(build_specs(cfg, methods))])
    agg = aggregate(records)
    eq = run_equal_time(records, agg, make_task, run) if equal_time_run else None
    if eq is not None:
        records.append(eq)
    featured = feature_runs(records, agg, eq)
    maps = error_maps(featured, out, run_dir, ref["image"])
    shrink_exrs(ref, run_dir, {r["name"] for r in featured.values()}, keep_exr)
    relative_files(records, out)
    cmp = {"scene": scene, "defines": defines or {}, "res": list(res), "preset": preset,
           "reference": {k: v for k, v in ref["meta"].items()},
           "reference_noise_relmse": M.reference_noise(ref["image"], ref["variance"]),
           "reference_cached": ref["cached"], "runs": records, "aggregate": agg,
           "headline": summarize(agg, eq), "headline_path_oidn": summarize_peer(records),
           "featured": maps,
           "workers": workers, "scheduler": scheduler, "repeats": repeats,
           "seconds": time.perf_counter() - t_start,
           "cpu_count": os.cpu_count(), "created": time.strftime("%Y-%m-%d %H:%M:%S")}
    write_json(cmp, out / "compare.json")
    return cmp


def clean_run_dir(out: Path) -> Path:
    """``out/runs``, created, with the files of an earlier comparison removed."""
    run_dir = out / "runs"
    run_dir.mkdir(parents=True, exist_ok=True)
    for p in run_dir.glob("*"):
        if p.is_file():
            p.unlink()
    return run_dir


def task_maker(scene, defines, res, ref: dict, run_dir: Path):
    """``make_task(spec, seed)``: the task dict of one run (see :mod:`.methods`)."""
    reference = {"exr": str(Path(ref["files"]["exr"]).resolve()),
                 "var": str(Path(ref["files"]["var"]).resolve())}

    def make_task(spec, seed):
        return {"name": spec_name(spec), "scene": scene, "defines": defines or {},
                "res": list(res), "spec": spec, "seed": seed, "reference": reference,
                "out_dir": str(run_dir.resolve())}

    return make_task


def run_repeated(tasks, repeats: int, run_dir: Path, workers: int = 1, scheduler=None,
                 log=None) -> list[dict]:
    """Every task ``repeats`` times (the repeats a whole ladder apart), the fastest kept
    (:func:`best_of`)."""
    from .sweep import run_tasks

    return best_of(run_tasks(tasks * repeats, workers, scheduler, progress=log), run_dir)


def run_equal_time(records, agg, make_task, run) -> dict | None:
    """A path run at the best discrad run's wall time: the equal-time still, and a direct check
    of the interpolated equal-time ratio (None without a headline or two path runs)."""
    from .methods import spec_time

    h = agg.get("headline")
    paths = sorted((r for r in records if r["spec"]["method"] == "path"), key=spec_time)
    if not h or len(paths) < 2:
        return None
    t_target = h["best_equal_time"]["time"]
    # path's cost is linear in spp: the ladder's mean rate (robust to noisy small runs)
    rate = sum(r["spec"]["spp"] for r in paths) / max(sum(r["time"] for r in paths), 1e-9)
    top = max(r["spec"]["spp"] for r in paths)
    spp = int(min(max(1, round(rate * t_target)), 4 * top))
    spec = {"method": "path", "spp": spp, "equal_time_of": h["best_equal_time"]["name"]}
    t = make_task(spec, 99991)
    t["name"] = "path-equal-time"
    return run([t])[0]


def error_maps(featured: dict, out: Path, run_dir: Path, ref_img) -> dict:
    """FLIP, relative-error and signed-error maps (PNG, in ``out/maps``) of the featured runs;
    returns ``{label: {run, flip, relerr, signed, png}}`` (paths relative to ``out``)."""
    from PIL import Image

    from . import metrics as M

    (out / "maps").mkdir(exist_ok=True)
    maps = {}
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
    return maps


def shrink_exrs(ref: dict, run_dir: Path, keep: set, keep_exr: bool = False) -> None:
    """The report's copies of the reference in half precision; of the runs' EXRs, only the
    featured ones (``keep``), in half precision (``keep_exr``: every run's, as written)."""
    for k in ("exr", "var"):
        write_exr(read_exr(ref["files"][k]), ref["files"][k], half=True)
    for p in run_dir.glob("*.exr"):
        if keep_exr:
            continue
        if p.stem in keep:
            img = read_exr(p)
            p.unlink()
            write_exr(img, p, half=True)
        else:
            p.unlink()


def relative_files(records: list[dict], out: Path) -> None:
    """Each record's ``files``: those that still exist, relative to ``out``."""
    for r in records:
        for k, v in list(r.get("files", {}).items()):
            if not Path(v).exists():
                r["files"].pop(k)
            else:
                r["files"][k] = str(Path(v).resolve().relative_to(out.resolve()))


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
            write_json(best, run_dir / f"{name}.json")
        out.append(best)
    return out


def feature_runs(records, agg, eq) -> dict:
    """The runs shown as stills: best discrad (equal time), path at equal time, and the bake,
    ptracer and path + OIDN runs closest to discrad's time."""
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
    for m in ("path", "bake", "ptracer", "path-oidn"):
        rs = [r for r in records if r["spec"]["method"] == m and r["name"] != "path-equal-time"]
        if not rs:
            continue
        label = "path + OIDN" if m == "path-oidn" else m
        if t is None:
            out[label] = rs[-1]
        elif m != "path" or eq is None:
            out[label] = min(rs, key=lambda r: abs(np.log(r["time"] / t)))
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


def summarize_peer(records: list[dict], baseline: str = "path-oidn") -> dict | None:
    """discrad against another baseline than path (default: path + OIDN): the discrad run with
    the best equal-time error ratio against ``baseline``'s curve (interpolated in log-log as
    for path, power-law extrapolation flagged), that ratio, and the equal-error time ratio
    (None without two ``baseline`` runs or a discrad run)."""
    from .sweep import aggregate

    agg = aggregate(records, baseline=baseline)
    h = agg.get("headline")
    if not h:
        return None
    b = h["best_equal_time"]
    return {"baseline": baseline, "discrad_run": b["name"], "discrad_time": b["time"],
            "discrad_error": b["error"],
            "baseline_error_at_equal_time": b["baseline_error_at_equal_time"],
            "equal_time_error_ratio": b["equal_time_error_ratio"],
            "baseline_time_at_equal_error": b["baseline_time_at_equal_error"],
            "equal_error_time_ratio": b["equal_error_time_ratio"],
            "extrapolated": b["extrapolated"], "metric": agg["metric"]}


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
