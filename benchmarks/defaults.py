#!/usr/bin/env python
"""Which defaults should ``discrad solve`` + ``discrad render`` have?  Issue 13's choice by
measurement.  A script, not a test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/defaults.py                          # cornell-box and room
    .venv/bin/python benchmarks/defaults.py --scenes cornell-box --resolutions 32 48

What it computes, per scene, at 256x256 (the metrics, the references and the path / path + OIDN
ladders are those of :mod:`render_modes`, imported from it):

* for each solve resolution (``--resolutions``; the rest of ``Params()`` / ``MeshParams()`` are
  the defaults): the solve + display meshes, timed (wall, scene loading excluded);
* for each render configuration of :data:`CONFIGS` (the hybrid's ``direct``, ``gather``, spp,
  OIDN or not) on that solution: the warm render (+ AOVs + denoiser) seconds and its relMSE less
  the reference noise, blurred relMSE, brightness;
* ``discrad render``'s own pipeline on each solution (the ``blend`` rows: the defaults as two
  halves, OIDN, the per-pixel blend of :func:`~mitsuba_discrad.render.denoise.blend`), timed
  whole;
* path and path + OIDN at the same total wall time (solve + render), interpolated on their spp
  ladders (log-log): the ratios ``peer / hybrid`` (> 1: the hybrid wins).

Results: ``benchmarks/results/defaults.json`` and a markdown table on stdout.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import render_modes as rm  # noqa: E402

from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.display.meshes import MeshParams, display_meshes  # noqa: E402
from mitsuba_discrad.files import write_json  # noqa: E402
from mitsuba_discrad.render.denoise import denoise_still  # noqa: E402
from mitsuba_discrad.render.images import (  # noqa: E402
    DEFAULT_DIRECT,
    DEFAULT_SPP,
    GATHER_AUTO,
    make_sensor,
    render_solution,
)
from mitsuba_discrad.solution.binding import substitute  # noqa: E402
from mitsuba_discrad.solution.format import Solution  # noqa: E402
from mitsuba_discrad.solve.pipeline import Params, solve_scene  # noqa: E402

#: (direct, gather, spp, denoise)
CONFIGS = [("radiosity", 0, 16, False), ("radiosity", 0, 64, True), ("render", 0, 64, True),
           ("render", 1, 64, True), ("render", 4, 16, True), ("render", 4, 64, True)]
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "defaults.json"


def solve_at(model, resolution: int):
    t0 = time.perf_counter()
    result = solve_scene(model, Params(resolution=resolution))
    meshes = display_meshes(result, MeshParams())
    sol = Solution.from_result(result, meshes, MeshParams())
    return sol, time.perf_counter() - t0


def run_scene(name: str, args) -> dict:
    model = load_scene(name)
    ref = rm.load_reference(model, rm.RES, args.ref_samples)
    rm.log(f"[{name}] path ladder")
    ladders = rm.path_ladder(model, ref, None, rm.PATH_SPP)
    out = {"reference_noise": ref["noise"], "path": ladders["path"],
           "path-oidn": ladders["path-oidn"], "runs": []}
    for res in args.resolutions:
        solve_at(model, res)  # warm-up: kernels compiled once per process
        sol, solve_s = solve_at(model, res)
        scene = substitute(model, sol)
        for direct, gather, spp, dn in ([] if args.blend_only else CONFIGS):
            img, secs = rm.hybrid_run(model, scene, sol, direct, gather, spp, dn)
            rec = dict(rm.metrics(img, ref, None), seconds=secs)
            rec.update(rm.equal_time(rec, ladders, solve_s))
            rec.update(resolution=res, solve_seconds=solve_s, direct=direct, gather=gather,
                       spp=spp, denoise=dn)
            out["runs"].append(rec)
            _log(rec, res, direct, gather, spp, dn, solve_s, secs)
        # discrad render's own pipeline: two halves, OIDN, the blend (render/denoise.py)
        for spp in args.blend_spp:
            img, secs, gather = cli_render(model, sol, spp)
            rec = dict(rm.metrics(img, ref, None), seconds=secs)
            rec.update(rm.equal_time(rec, ladders, solve_s))
            rec.update(resolution=res, solve_seconds=solve_s, direct=DEFAULT_DIRECT,
                       gather=gather, spp=spp, denoise="blend")
            out["runs"].append(rec)
            _log(rec, res, DEFAULT_DIRECT, gather, spp, "blend", solve_s, secs)
    return out


def cli_render(model, sol, spp: int = DEFAULT_SPP):
    """``discrad render``'s defaults in process, warm (``spp``: its default, or another count
    for the ``--blend-spp`` rows): the still as two halves, OIDN with the AOVs, the blend;
    (image, seconds of all of it, the gather rays ``auto`` chose)."""
    kw = dict(direct=DEFAULT_DIRECT, gather=GATHER_AUTO, halves=True)
    render_solution(model, sol, "discrad", spp, rm.RES, seed=rm.SEED + 7, **kw)
    t0 = time.perf_counter()
    r = render_solution(model, sol, "discrad", spp, rm.RES, seed=rm.SEED, **kw)
    sensor = make_sensor(model.mi_scene, rm.RES, spp, rm.SEED)
    d = denoise_still(r["scene"], sensor, r["image"], spp, rm.SEED, halves=r["halves"])
    return d["image"], time.perf_counter() - t0, r["gather"]


def _log(rec, res, direct, gather, spp, dn, solve_s, secs):
    rm.log(f"  r{res} {direct} g{gather} {spp}spp dn={dn}: solve {solve_s:.2f}s "
                   f"render {secs:.2f}s relMSE {rec['relmse_vs_truth']:.2e} "
                   f"x path {rec['ratio_path_relmse_vs_truth']:.2f} "
                   f"x path+OIDN {rec['ratio_path-oidn_relmse_vs_truth']:.2f} "
                   f"blurred x path {rec['ratio_path_blurred_relmse']:.2f}")


def _dn(d) -> str:
    return d if isinstance(d, str) else ("yes" if d else "no")


def table(scenes: dict) -> str:
    rows = ["| scene | res | direct | gather | spp | OIDN | solve s | render s | relMSE | "
            "brightness | x path | x path+OIDN | blurred x path |", "|" + "---|" * 13]
    for name, s in scenes.items():
        for r in s["runs"]:
            rows.append(f"| {name} | {r['resolution']} | {r['direct']} | {r['gather']} | "
                        f"{r['spp']} | {_dn(r['denoise'])} | "
                        f"{r['solve_seconds']:.2f} | {r['seconds']:.2f} | "
                        f"{r['relmse_vs_truth']:.2e} | {r['brightness']:.3f} | "
                        f"{r['ratio_path_relmse_vs_truth']:.2f} | "
                        f"{r['ratio_path-oidn_relmse_vs_truth']:.2f} | "
                        f"{r['ratio_path_blurred_relmse']:.2f} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=["cornell-box", "room"])
    ap.add_argument("--resolutions", nargs="*", type=int, default=[24, 32, 48, 64])
    ap.add_argument("--ref-samples", type=float, default=2.0**27)
    ap.add_argument("--blend-spp", nargs="*", type=int, default=[DEFAULT_SPP],
                    help="spp of the discrad render pipeline rows (default: its default spp)")
    ap.add_argument("--blend-only", action="store_true",
                    help="only the discrad render pipeline rows, not CONFIGS")
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    args = ap.parse_args(argv)
    scenes = {name: run_scene(name, args) for name in args.scenes}
    machine = {"cpus": os.cpu_count(), "platform": platform.platform(),
               "load_average": os.getloadavg()}
    write_json({"machine": machine, "configs": CONFIGS, "scenes": scenes}, args.out)
    print(table(scenes))


if __name__ == "__main__":
    main()
