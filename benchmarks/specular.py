#!/usr/bin/env python
"""Issue 15's equal-time check on the bundled specular Cornell box.  A script, not a test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/specular.py

What it computes, at the scene's own film size (128 x 128), with the metrics, reference and
ladders of :mod:`render_modes` (imported from it): the reference (2^27 samples, 8192 spp, its own
noise subtracted from every relMSE); path and path + OIDN on a spp ladder (64 .. 4096); the
default solve (warm: a first solve compiles the kernels) with ``--specular on`` and ``off``; the
hybrid with ``discrad render``'s defaults and with the radiosity's light alone (64 spp); each
one's relMSE, brightness, and the ratios path / hybrid and path + OIDN / hybrid at the same total
wall time (solve + render, interpolated log-log on the ladders).

Results: ``benchmarks/results/specular.json`` and lines on stdout.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import render_modes as rm  # noqa: E402

from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.display.meshes import MeshParams, display_meshes  # noqa: E402
from mitsuba_discrad.files import write_json  # noqa: E402
from mitsuba_discrad.render.images import DEFAULT_DIRECT, GATHER_AUTO, resolve_gather  # noqa: E402
from mitsuba_discrad.solution.binding import substitute  # noqa: E402
from mitsuba_discrad.solution.format import Solution  # noqa: E402
from mitsuba_discrad.solve.pipeline import Params, solve_scene  # noqa: E402

SCENE = "cornell-box-specular"
RES = (128, 128)
PATH_SPP = (64, 256, 1024, 4096)
#: (label, direct, gather, spp, denoise)
CONFIGS = [("defaults", DEFAULT_DIRECT, GATHER_AUTO, 64, True),
           ("radiosity light", "radiosity", 0, 64, False)]


def solve(model, specular: str):
    import time

    t0 = time.perf_counter()
    result = solve_scene(model, Params(specular=specular))
    meshes = display_meshes(result, MeshParams())
    return Solution.from_result(result, meshes, MeshParams()), time.perf_counter() - t0


def main():
    rm.RES_NOW[0] = RES
    model = load_scene(SCENE)
    ref = rm.load_reference(model, RES, 2**27)
    ladders = rm.path_ladder(model, ref, None, PATH_SPP)
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "load_average": os.getloadavg()},
           "scene": SCENE, "resolution": RES, "reference_noise": ref["noise"],
           "path": ladders["path"], "path-oidn": ladders["path-oidn"], "runs": []}
    solve(model, "on")  # warm-up: kernels compiled once per process
    for specular in ("on", "off"):
        sol, solve_s = solve(model, specular)
        scene = substitute(model, sol)
        for label, direct, gather, spp, dn in CONFIGS:
            gather = resolve_gather(gather, sol)
            img, secs = rm.hybrid_run(model, scene, sol, direct, gather, spp, dn)
            rec = dict(rm.metrics(img, ref, None), seconds=secs)
            rec.update(rm.equal_time(rec, ladders, solve_s))
            rec.update(specular=specular, hybrid=label, solve_seconds=solve_s)
            out["runs"].append(rec)
            print(f"specular {specular}, {label}: solve {solve_s:.2f} s, render {secs:.2f} s, "
                  f"relMSE {rec['relmse_vs_truth']:.2e}, brightness {rec['brightness']:.4f}, "
                  f"x path {rec['ratio_path_relmse_vs_truth']:.2f}, "
                  f"x path+OIDN {rec['ratio_path-oidn_relmse_vs_truth']:.2f}")
    write_json(out, ROOT / "benchmarks" / "results" / "specular.json")


if __name__ == "__main__":
    main()
