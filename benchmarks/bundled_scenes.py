#!/usr/bin/env python
"""Issue 12's "Done when" on every bundled scene: the hybrid with the defaults against a path
reference.  A script, not a test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/bundled_scenes.py                  # every bundled scene
    .venv/bin/python benchmarks/bundled_scenes.py --scenes courtyard spot-stage
    .venv/bin/python benchmarks/bundled_scenes.py --quick          # a smoke run (small refs)

What it computes, per scene (sorted by name), at the scene's own film size (what
``discrad render`` gives without ``--res``):

* the reference: :func:`mitsuba_discrad.compare.references.reference_image` (Mitsuba's
  ``path``, unbounded depth, 16 seeded passes, cached), ``--ref-samples`` samples in all
  (2^27: 2048 spp at 256 x 256, 8192 spp at 128 x 128, rounded to a multiple of 16);
* the solve with the defaults (what ``discrad solve`` does without flags): ``solve_scene`` with
  ``Params()``, then ``display_meshes`` with ``MeshParams()``; solve seconds are the wall time of
  both (scene loading excluded), with ``Result.seconds`` beside them;
* the hybrid (``discrad``), bound in memory, with ``discrad render``'s defaults (``--direct``,
  ``--gather``, denoised when pyoidn is installed: ``--denoise``/``--no-denoise``) at 16 and at
  64 spp (the command's default), and Mitsuba's ``path`` at 64 spp, all with seed 1000 (the
  reference uses seeds 0-15);
  each render is timed after a warm-up render with another seed (the JIT compilation is not
  counted);
* against the reference: ``brightness_ratio`` (mean over pixels and channels, hybrid / path),
  ``relmse`` (epsilon 0.01) of the hybrid and of path, and the reference's own share of the
  relMSE (``reference_noise``: the variance of the reference's mean, which every relMSE
  measured against it contains);
* the criteria of the issue: ``|brightness_ratio(hybrid 64 spp) - 1| <= 0.02`` and
  ``relmse(hybrid 64) < relmse(path 64)``.  A scene whose reference is black (``thin-wall``:
  its camera looks into the dark room) has no brightness ratio; it passes when the hybrid is
  black too (mean below 1e-5, relMSE below 1e-10: the denoiser's float noise).

Results: ``benchmarks/results/bundled_scenes.json`` (``--out``) and a markdown table on stdout;
the images (EXR + PNG) in ``--images`` (``out/bundled_scenes``).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# importing the package chooses the variant and registers the integrators
from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.cli.render import MIN_DENOISE_SIZE  # noqa: E402
from mitsuba_discrad.compare.metrics import brightness_ratio, reference_noise, relmse  # noqa: E402
from mitsuba_discrad.compare.references import reference_image  # noqa: E402
from mitsuba_discrad.display.meshes import MeshParams, display_meshes  # noqa: E402
from mitsuba_discrad.files import write_json  # noqa: E402
from mitsuba_discrad.render.denoise import denoiser_available  # noqa: E402
from mitsuba_discrad.render.images import (  # noqa: E402
    DEFAULT_DIRECT,
    GATHER_AUTO,
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
    write_images,
)
from mitsuba_discrad.scene.model import bundled_scenes  # noqa: E402
from mitsuba_discrad.solution.format import Solution  # noqa: E402
from mitsuba_discrad.solve.pipeline import Params, solve_scene  # noqa: E402

DEFAULT_SPP = 16  # the old ``discrad render --spp`` default, kept as a cheap second point
EQUAL_SPP = 64
SEED = 1000
PASSES = 16
BRIGHTNESS_TOL = 0.02
BLACK = 1e-5  # a mean radiance below this is black (the reference's light is ~1)
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "bundled_scenes.json"


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def film_size(model) -> tuple[int, int]:
    w, h = model.mi_scene.sensors()[0].film().size()
    return int(w), int(h)


def reference_spp(res, samples: int) -> int:
    """``samples / pixels`` spp, a multiple of :data:`PASSES` (at least one per pass)."""
    return max(PASSES, int(round(samples / (res[0] * res[1]) / PASSES)) * PASSES)


def solve_defaults(model):
    """(Solution, solve record): ``Params()`` and ``MeshParams()``, as ``discrad solve``."""
    params, mesh_params = Params(), MeshParams()
    t0 = time.perf_counter()
    result = solve_scene(model, params)
    meshes = display_meshes(result, mesh_params)
    seconds = time.perf_counter() - t0
    s = result.summary()
    return Solution.from_result(result, meshes, mesh_params), {
        "seconds": seconds, "seconds_parts": s["seconds"], "elements": s["elements"],
        "directions": s["directions"], "iterations": s["iterations"],
        "display_faces": int(sum(len(m.F) for m in meshes))}


def hybrid(model, sol, spp: int, args) -> tuple[np.ndarray, float]:
    """The hybrid at the scene's film size with ``discrad render``'s settings (``args``: direct,
    gather, denoise): (image, seconds of a warm render, AOVs and denoiser included)."""
    denoise = args.denoise and min(film_size(model)) >= MIN_DENOISE_SIZE
    # as discrad render: a denoised still is two halves, blended (render/denoise.py: blend)
    kw = {"direct": args.direct, "gather": args.gather, "halves": denoise}
    render_solution(model, sol, "discrad", spp, None, seed=SEED + 1, **kw)  # warm-up (JIT)
    r = render_solution(model, sol, "discrad", spp, None, seed=SEED, **kw)
    img, secs = r["image"], r["seconds"]["render"]
    if denoise:
        from mitsuba_discrad.render.denoise import denoise_still

        sensor = make_sensor(model.mi_scene, None, spp, SEED)
        denoise_still(r["scene"], sensor, img, spp, SEED)  # warm-up (AOV kernel, OIDN)
        d = denoise_still(r["scene"], sensor, img, spp, SEED, halves=r.get("halves"))
        img, secs = d["image"], secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
    return img, secs


def path(model, spp: int) -> tuple[np.ndarray, float]:
    """Mitsuba's path tracer on the scene's own geometry: (image, seconds of a warm render)."""
    integ = integrator_dict("path")
    render_image(model.mi_scene, integ, make_sensor(model.mi_scene, None, spp, SEED + 1), spp,
                 SEED + 1)
    return render_image(model.mi_scene, integ, make_sensor(model.mi_scene, None, spp, SEED),
                        spp, SEED)


def compare(img, ref) -> dict:
    return {"brightness_ratio": brightness_ratio(img, ref["image"]),
            "relmse": relmse(img, ref["image"]), "mean": img.reshape(-1, 3).mean(0).tolist()}


def verdict(rec: dict) -> dict:
    """The issue's two criteria on one scene's record."""
    h, p = rec["hybrid"][str(EQUAL_SPP)], rec["path"][str(EQUAL_SPP)]
    black = rec["reference"]["mean"] == [0.0, 0.0, 0.0]
    # black: the denoiser's output of a black image is black to float precision (~1e-6)
    bright = (max(h["mean"]) < BLACK) if black else \
        abs(h["brightness_ratio"] - 1) <= BRIGHTNESS_TOL
    noise = h["relmse"] < p["relmse"] or (black and h["relmse"] < BLACK**2)
    return {"brightness_within_2pct": bool(bright), "relmse_below_path": bool(noise),
            "pass": bool(bright and noise), "black_reference": black}


def run_scene(name: str, args, images: Path) -> dict:
    log(f"[{name}] loading")
    model = load_scene(name)
    res = film_size(model)
    spp_ref = reference_spp(res, args.ref_samples)
    log(f"[{name}] reference: path {spp_ref} spp at {res[0]}x{res[1]} (cached if done before)")
    ref = reference_image(model, spp_ref, res, passes=PASSES,
                          progress=lambda k, n: log(f"    pass {k}/{n}") if k % 4 == 0 else None)
    log(f"[{name}] solving with the defaults")
    sol, solve = solve_defaults(model)
    log(f"[{name}] solved in {solve['seconds']:.1f}s ({solve['elements']} elements)")
    rec = {"film": list(res), "solve": solve,
           "reference": {"spp": spp_ref, "passes": PASSES, "cached": ref["cached"],
                         "seconds": ref["meta"]["seconds"],
                         "mean": [float(x) for x in ref["image"].reshape(-1, 3).mean(0)],
                         "relmse_noise": reference_noise(ref["image"], ref["variance"])},
           "hybrid": {}, "path": {}}
    for spp in (DEFAULT_SPP, EQUAL_SPP):
        img, secs = hybrid(model, sol, spp, args)
        rec["hybrid"][str(spp)] = dict(compare(img, ref), seconds=secs)
        write_images(img, images / f"{name}-discrad-{spp:03d}.exr")
    img, secs = path(model, EQUAL_SPP)
    rec["path"][str(EQUAL_SPP)] = dict(compare(img, ref), seconds=secs)
    write_images(img, images / f"{name}-path-{EQUAL_SPP:03d}.exr")
    write_images(ref["image"], images / f"{name}-reference.exr")
    rec["verdict"] = verdict(rec)
    log(f"[{name}] {rec['verdict']}")
    return rec


def fmt(x, spec):
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else \
        format(x, spec)


def table(scenes: dict) -> str:
    """The markdown table of the results."""
    rows = ["| scene | film | ref spp | solve s | render s (16 / 64 spp) | brightness 16 / 64 spp "
            "| relMSE hybrid 64 | relMSE path 64 | ref noise | pass |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in scenes.items():
        h16, h64, p64 = r["hybrid"]["16"], r["hybrid"]["64"], r["path"]["64"]
        v = r["verdict"]
        ok = "yes" if v["pass"] else ("no: " + ", ".join(
            k for k, good in (("brightness", v["brightness_within_2pct"]),
                              ("relMSE", v["relmse_below_path"])) if not good))
        rows.append(
            f"| {name} | {r['film'][0]}x{r['film'][1]} | {r['reference']['spp']} | "
            f"{r['solve']['seconds']:.1f} | {h16['seconds']:.2f} / {h64['seconds']:.2f} | "
            f"{fmt(h16['brightness_ratio'], '.4f')} / {fmt(h64['brightness_ratio'], '.4f')} | "
            f"{h64['relmse']:.2e} | {p64['relmse']:.2e} | {r['reference']['relmse_noise']:.1e} "
            f"| {ok} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="*", default=None, help="Default: every bundled scene.")
    ap.add_argument("--ref-samples", type=float, default=2.0**27,
                    help="Reference samples in all (spp x pixels).")
    ap.add_argument("--quick", action="store_true", help="Smoke run: 2^22 reference samples, "
                    "results not written unless --out is given.")
    ap.add_argument("--direct", default=DEFAULT_DIRECT, help="The hybrid's direct light "
                    f"(radiosity | render; default: discrad render's, {DEFAULT_DIRECT}).")
    ap.add_argument("--gather", type=lambda x: x if x == GATHER_AUTO else int(x),
                    default=GATHER_AUTO,
                    help="Final-gather rays (default: discrad render's, auto: chosen from "
                    "each solution).")
    ap.add_argument("--denoise", action=argparse.BooleanOptionalAction, default=None,
                    help="Denoise the hybrid's still (default: as discrad render, when pyoidn "
                    "is installed).")
    ap.add_argument("--out", default=None, help=f"Results JSON (default {DEFAULT_OUT}).")
    ap.add_argument("--images", default=str(ROOT / "out" / "bundled_scenes"))
    args = ap.parse_args(argv)
    if args.denoise is None:
        args.denoise = denoiser_available()
    if args.quick:
        args.ref_samples = 2.0**22
    out = Path(args.out) if args.out else (None if args.quick else DEFAULT_OUT)
    images = Path(args.images)
    images.mkdir(parents=True, exist_ok=True)
    names = args.scenes or sorted(bundled_scenes())
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    scenes = {name: run_scene(name, args, images) for name in names}
    import mitsuba as mi

    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "variant": mi.variant(), "mitsuba": mi.__version__,
                       "python": platform.python_version(), "load_before": load0,
                       "load_after": os.getloadavg()},
           "settings": {"params": asdict(Params()), "mesh_params": asdict(MeshParams()),
                        "default_spp": DEFAULT_SPP, "equal_spp": EQUAL_SPP, "seed": SEED,
                        "direct": args.direct, "gather": args.gather, "denoise": args.denoise,
                        "ref_samples": args.ref_samples, "epsilon": 0.01,
                        "brightness_tolerance": BRIGHTNESS_TOL},
           "scenes": scenes, "passed": [n for n, r in scenes.items() if r["verdict"]["pass"]],
           "failed": [n for n, r in scenes.items() if not r["verdict"]["pass"]],
           "seconds_total": time.perf_counter() - t0}
    if out is not None:
        write_json(res, out)
        log(f"results -> {out}")
    print(table(scenes))


if __name__ == "__main__":
    main()
