#!/usr/bin/env python
"""The resolution ladder on the Cornell box: per-shape error against the path tracer and solve
time at voxel resolutions 32, 64, 96 and 128 (the figures of the README's ``--resolution``
option).  A script, not a test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/resolution.py            # the full run (~3 min on 2 cores)
    .venv/bin/python benchmarks/resolution.py --quick    # a smoke run (resolutions 16, 24)

What it computes:

* the reference: :func:`mitsuba_discrad.compare.references.shape_radiance` on the bundled
  ``cornell-box``, ``--samples`` (2^20) path-traced samples per shape (the area-mean outgoing
  radiance of each shape, with its standard error), computed once;
* for each resolution: ``solve_scene("cornell-box", Params(resolution=N))`` with every other
  parameter at its default; the solve seconds are ``Result.seconds["total"]`` (scene load,
  voxelisation, transport, direct light, sweeps; the JIT kernels are compiled by a warm-up
  solve at resolution 16 first), the best of ``--repeats`` solves;
* the relative error ``got / want - 1`` of each shape's mean radiance, and its largest absolute
  value over the shapes, three ways: of the mean over the three channels (``max_rel_error``, the
  README's figure: the shape's brightness), over shapes and channels (``max_rel_error_rgb``), and
  in the channel that carries the light, the non-emitting shapes only, as
  ``tests/test_solve.py::test_cornell_box_matches_path_tracer`` measures it
  (``max_rel_error_main_channel``).  The light is included in the first two (its emission
  dominates: its error is ~0).

Results: ``benchmarks/results/resolution.json`` (``--out``) and a table on stdout.  The machine's
load average is recorded before and after: the solve seconds are wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# importing the package chooses the variant
from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.compare.references import shape_radiance  # noqa: E402
from mitsuba_discrad.solve.pipeline import Params, solve_scene  # noqa: E402

SCENE = "cornell-box"
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "resolution.json"


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def reference(samples: int) -> tuple[dict, float]:
    """Per-shape path-traced means of the bundled scene, and the seconds they took."""
    t = time.perf_counter()
    ref = shape_radiance(load_scene(SCENE).mi_scene, samples)
    return ref, time.perf_counter() - t


def errors(result, ref: dict) -> dict:
    """Per-shape relative errors of a solve against the reference, and their maxima."""
    shapes, emitting = {}, {s.id for s in result.scene.shapes if s.emitting}
    for s in result.shape_means():
        got, want = np.asarray(s["mean_radiance"]), np.asarray(ref[s["id"]]["mean"])
        c = int(np.argmax(want))
        shapes[s["id"]] = {"discrad": got.tolist(), "path": want.tolist(),
                           "path_stderr": np.asarray(ref[s["id"]]["stderr"]).tolist(),
                           "rel_error": (got / want - 1).tolist(),
                           "rel_error_mean_rgb": float(got.mean() / want.mean() - 1),
                           "main_channel": c}

    def worst(cands):
        e, sid, c = max((abs(e), sid, c) for e, sid, c in cands)
        return {"value": e, "shape": sid, "channel": c}

    rgb = [(e, sid, "RGB"[c]) for sid, s in shapes.items() for c, e in enumerate(s["rel_error"])]
    main = [(s["rel_error"][s["main_channel"]], sid, "RGB"[s["main_channel"]])
            for sid, s in shapes.items() if sid not in emitting]
    return {"shapes": shapes,
            "max_rel_error": worst([(s["rel_error_mean_rgb"], sid, "mean")
                                    for sid, s in shapes.items()]),
            "max_rel_error_rgb": worst(rgb), "max_rel_error_main_channel": worst(main)}


def timed_solve(resolution: int, repeats: int):
    """The solve at one resolution: the result of the last solve and the best total seconds."""
    best, result = None, None
    for _ in range(repeats):
        result = solve_scene(SCENE, Params(resolution=resolution))
        t = result.seconds["total"]
        best = t if best is None else min(best, t)
    return result, best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="Small smoke run (written to out/).")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[32, 64, 96, 128])
    ap.add_argument("--samples", type=int, default=1 << 20, help="Reference samples per shape.")
    ap.add_argument("--repeats", type=int, default=1, help="Solves per resolution (best kept).")
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    a = ap.parse_args(argv)
    if a.quick:
        a.resolutions, a.samples = [16, 24], 1 << 14
        if a.out == str(DEFAULT_OUT):
            a.out = str(ROOT / "out" / "bench-quick" / "resolution.json")
    import mitsuba as mi

    out = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "processor": platform.processor(), "variant": mi.variant(),
                    "mitsuba": mi.__version__, "python": platform.python_version(),
                    "load_average_before": list(os.getloadavg())},
        "settings": {"scene": SCENE, "resolutions": a.resolutions,
                     "reference_samples_per_shape": a.samples, "repeats": a.repeats,
                     "params": {k: v for k, v in asdict(Params()).items() if k != "resolution"},
                     "quick": a.quick},
    }
    t_start = time.perf_counter()
    log(f"reference: {a.samples} samples per shape ...")
    ref, ref_secs = reference(a.samples)
    out["reference"] = {"seconds": ref_secs,
                        "shapes": {k: {"mean": np.asarray(v["mean"]).tolist(),
                                       "stderr": np.asarray(v["stderr"]).tolist()}
                                   for k, v in ref.items()}}
    solve_scene(SCENE, Params(resolution=16))  # JIT warm-up
    rows = []
    for n in a.resolutions:
        log(f"resolution {n} ...")
        result, secs = timed_solve(n, a.repeats)
        row = {"resolution": n, "elements": len(result.elements), "solve_seconds": secs,
               "seconds": result.seconds, **errors(result, ref)}
        rows.append(row)
        e = row["max_rel_error"]
        log(f"    {secs:.2f} s, largest error {100 * e['value']:.2f}% ({e['shape']} "
            f"{e['channel']})")
    out["ladder"] = rows
    out["machine"]["load_average_after"] = list(os.getloadavg())
    out["seconds_total"] = time.perf_counter() - t_start
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=1))
    print(f"{'res':>4} {'elements':>9} {'solve s':>8} {'max err':>8} {'RGB':>7} {'main ch.':>9}"
          f"  worst")
    for r in rows:
        e, c, mc = r["max_rel_error"], r["max_rel_error_rgb"], r["max_rel_error_main_channel"]
        print(f"{r['resolution']:>4} {r['elements']:>9} {r['solve_seconds']:>8.2f} "
              f"{100 * e['value']:>7.2f}% {100 * c['value']:>6.2f}% {100 * mc['value']:>8.2f}%"
              f"  {e['shape']}")
    log(f"written {a.out}")


if __name__ == "__main__":
    main()
