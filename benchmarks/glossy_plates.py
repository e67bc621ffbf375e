#!/usr/bin/env python
"""Glossy plates under small lights at equal wall time (issue 13's last Done-when).  A script,
not a test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/glossy_plates.py            # 256x256, results/glossy_plates.json
    .venv/bin/python benchmarks/glossy_plates.py --quick    # smoke run, nothing written

The scene (:func:`scene_dict`, written here, not one of the bundled scenes) is Veach's
multiple-importance test in spirit (Veach & Guibas 1995, figure 1): four ``roughplastic`` plates
(GGX, alpha 0.01 to 0.2, a dark diffuse base) turned so that each reflects a row of four
spherical lights of radii 0.01 to 0.3 m towards the camera (equal powers: radiance ~ 1 / r^2),
over a diffuse floor and back wall.  BSDF sampling alone finds the small lights on the rough
plates by chance (fireflies), emitter sampling alone misses the large lights on the sharp plates;
both the hybrid (``direct=render``) and ``path`` combine them by MIS.

What it computes at 256x256 (the metrics, references and ladders are :mod:`render_modes`'s):

* the reference: Mitsuba ``path``, 2^27 samples (2048 spp) by default, its own noise stated and
  subtracted;
* the hybrid with the defaults a user gets (``discrad solve`` + ``discrad render``: ``Params()``,
  ``MeshParams()``, ``render/images.py``'s ``DEFAULT_DIRECT``, ``GATHER_AUTO`` (the rays
  ``auto_gather`` chooses from the solution; four as a second row),
  ``DEFAULT_SPP``, denoised by OIDN), one gather ray with and without the denoiser, and
  ``direct=radiosity`` (the traced glossy lobe with no light sampling: the
  fireflies of issue 12); solve + render wall time (warm);
* path and path + OIDN on an spp ladder, at the hybrid's total wall time (log-log
  interpolation): ``ratio_* > 1``: the hybrid's relMSE is lower.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import render_modes as rm  # noqa: E402

from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.files import write_json  # noqa: E402
from mitsuba_discrad.render.images import (  # noqa: E402
    DEFAULT_DIRECT,
    DEFAULT_SPP,
    GATHER_AUTO,
    resolve_gather,
)
from mitsuba_discrad.solution.binding import substitute  # noqa: E402

DEFAULT_OUT = ROOT / "benchmarks" / "results" / "glossy_plates.json"
ALPHAS = (0.01, 0.03, 0.08, 0.2)
RADII = (0.01, 0.03, 0.1, 0.3)
COLOURS = ((1.0, 0.35, 0.3), (0.35, 1.0, 0.35), (0.35, 0.5, 1.0), (1.0, 0.9, 0.5))
#: (direct, gather, spp, denoise): the defaults first
CONFIGS = [(DEFAULT_DIRECT, GATHER_AUTO, DEFAULT_SPP, True), ("render", 4, DEFAULT_SPP, True),
           ("render", 1, 64, True),
           ("render", 1, 64, False), ("radiosity", 0, 64, False)]


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def scene_dict(res: int = 256) -> dict:
    """The plates scene as a Mitsuba dictionary (y up, metres)."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    cam = np.array([0.0, 2.0, 4.0])
    lights = [np.array([x, 2.3, -1.6]) for x in (-1.2, -0.4, 0.4, 1.2)]
    mid = np.mean(lights, 0)
    d = {"type": "scene",
         "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(4.0),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.4}}},
         "back": {"type": "rectangle", "to_world": T().translate([0, 2, -2.5]).scale(4.0),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}},
         "sensor": {"type": "perspective", "fov": 40,
                    "to_world": T().look_at(origin=cam.tolist(), target=[0, 0.55, 0],
                                            up=[0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": res, "height": res}}}
    for i, alpha in enumerate(ALPHAS):
        c = np.array([0.0, 0.25 + 0.28 * i, 0.9 - 0.55 * i])
        n = _unit(_unit(cam - c) + _unit(mid - c))
        d[f"plate-{i}"] = {
            "type": "rectangle",
            "to_world": T().look_at(origin=c.tolist(), target=(c + n).tolist(),
                                    up=[0, 1, 0]).scale([1.5, 0.2, 1.0]),
            "bsdf": {"type": "roughplastic", "distribution": "ggx", "alpha": alpha,
                     "diffuse_reflectance": {"type": "rgb", "value": 0.05}}}
    for j, (p, r, col) in enumerate(zip(lights, RADII, COLOURS, strict=True)):
        L = 30.0 * (0.1 / r) ** 2
        d[f"light-{j}"] = {"type": "sphere", "center": p.tolist(), "radius": r,
                           "emitter": {"type": "area", "radiance": {
                               "type": "rgb", "value": [L * c for c in col]}},
                           "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb",
                                                                       "value": 0.0}}}
    d["fill"] = {"type": "constant", "radiance": {"type": "rgb", "value": 0.02}}
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref-samples", type=float, default=2.0**27)
    ap.add_argument("--quick", action="store_true", help="2^22 reference samples, short "
                    "ladder, 64x64; nothing written unless --out is given")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    res = 64 if args.quick else 256
    rm.RES_NOW[0] = (res, res)
    samples = 2.0**22 if args.quick else args.ref_samples
    out = Path(args.out) if args.out else (None if args.quick else DEFAULT_OUT)
    model = load_scene(scene_dict(res))
    ref = rm.load_reference(model, (res, res), samples)
    rm.log(f"reference {ref['spp']} spp, noise {ref['noise']:.2e}")
    spps = rm.PATH_SPP[:5] if args.quick else rm.PATH_SPP
    ladders = rm.path_ladder(model, ref, None, spps)
    rm.solve_defaults(model)  # warm-up: the kernels compile once per process
    t0 = time.perf_counter()
    sol, solve_s, summary = rm.solve_defaults(model)
    rm.log(f"solve {solve_s:.2f}s ({time.perf_counter() - t0:.2f}s)")
    scene = substitute(model, sol)
    runs = []
    for direct, gather, spp, dn in CONFIGS:
        gather = resolve_gather(gather, sol)
        img, secs = rm.hybrid_run(model, scene, sol, direct, gather, spp, dn)
        rec = dict(rm.metrics(img, ref, None), seconds=secs)
        rec.update(rm.equal_time(rec, ladders, solve_s))
        rec.update(direct=direct, gather=gather, spp=spp, denoise=dn, solve_seconds=solve_s)
        runs.append(rec)
        rm.log(f"  {direct} g{gather} {spp}spp dn={dn}: total {rec['total_seconds']:.2f}s "
               f"relMSE {rec['relmse_vs_truth']:.2e} brightness {rec['brightness']:.4f} | path "
               f"{rec['path_relmse_vs_truth']:.2e} (x{rec['ratio_path_relmse_vs_truth']:.2f}) "
               f"path+OIDN {rec['path-oidn_relmse_vs_truth']:.2e} "
               f"(x{rec['ratio_path-oidn_relmse_vs_truth']:.2f})")
    if out is not None:
        write_json({"res": res, "reference_spp": ref["spp"], "reference_noise": ref["noise"],
                    "elements": summary.get("elements"), "path": ladders["path"],
                    "path-oidn": ladders["path-oidn"], "runs": runs}, out)
        rm.log(f"results -> {out}")


if __name__ == "__main__":
    main()
