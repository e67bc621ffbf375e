#!/usr/bin/env python
"""Issue 13's render modes against path and path + OIDN at equal wall time.  A script, not a
test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/render_modes.py                      # cornell-box and room
    .venv/bin/python benchmarks/render_modes.py --scenes cornell-box --quick

What it computes, per scene, at 256x256:

* the reference: :func:`mitsuba_discrad.compare.references.reference_image` (Mitsuba's
  ``path``, 16 seeded passes, cached), 2^27 samples (2048 spp); its own share of the relMSE
  (``reference_noise``) is stated and subtracted from every relMSE (``relmse_vs_truth``);
* the default solve (``solve_scene(name, Params())`` + ``display_meshes(MeshParams())``, as
  ``discrad solve``), timed;
* the hybrid, every mode: ``direct`` radiosity | render x ``gather`` 0 | 1 | 4 x spp 16 | 64,
  each plain and denoised (OIDN with albedo and normal AOVs, ``render/denoise.py``); render
  seconds are warm (a 1-spp render of the same integrator first compiles the kernels; spp does
  not recompile) and include the AOVs and the denoiser when denoised;
* metrics: relMSE (epsilon 0.01), relMSE less the reference noise, *blurred* relMSE (both
  images blurred by a Gaussian of sigma 3 px: the low-frequency error, the blotches),
  brightness (mean / reference mean) and relMSE over the *contact* pixels (first hit within
  ``CONTACT_VOXELS`` voxels of another shape: the boxes on the floor, the corners);
* the short-ray rule: ``gather=4, 64 spp``, both ``direct`` modes, with the rule ``t < c h``
  for each ``c`` of ``RULE_C`` (``c = 0``: no rule; ``GATHER_MIN_VOXELS`` is the default);
* path and path + OIDN on a spp ladder (``PATH_SPP``), warm; at each hybrid configuration's
  total wall time (solve + render) their relMSE (and blurred relMSE) is interpolated on the
  ladder, piecewise linear in log(time)-log(relMSE), and the ratios ``path / hybrid`` are
  reported (> 1: the hybrid wins); a time outside the ladder is marked ``extrapolated``.

``--specular`` adds the gather's glossy rule (``gather_glossy`` receiver | diffuse) on
``cornell-box-specular`` (128x128, 2^27 samples reference).

Results: ``benchmarks/results/render_modes.json`` and markdown tables on stdout.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.compare.metrics import brightness_ratio, reference_noise, relmse  # noqa: E402
from mitsuba_discrad.compare.references import reference_image  # noqa: E402
from mitsuba_discrad.display.meshes import MeshParams, display_meshes  # noqa: E402
from mitsuba_discrad.files import write_json  # noqa: E402
from mitsuba_discrad.render.denoise import denoise_still  # noqa: E402
from mitsuba_discrad.render.images import (  # noqa: E402
    GATHER_MIN_VOXELS,
    gather_cutoff,
    integrator_dict,
    make_sensor,
    render_image,
    voxel_size,
    write_images,
)
from mitsuba_discrad.solution.binding import substitute  # noqa: E402
from mitsuba_discrad.solution.format import Solution  # noqa: E402
from mitsuba_discrad.solve.pipeline import Params, solve_scene  # noqa: E402

RES = (256, 256)
SEED = 1000
PASSES = 16
SPPS = (16, 64)
GATHERS = (0, 1, 4)
DIRECTS = ("radiosity", "render")
PATH_SPP = (4, 8, 16, 32, 64, 128, 256, 512, 1024)
BLUR_SIGMA = 3.0
CONTACT_VOXELS = 3.0
RULE_C = (0.0, 0.5, 1.0, 2.0)  # the short-ray rule's c (0: off)
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "render_modes.json"


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def blur(x):
    from scipy.ndimage import gaussian_filter

    return gaussian_filter(np.asarray(x, np.float64), sigma=(BLUR_SIGMA, BLUR_SIGMA, 0))


def contact_mask(model, sol, res) -> np.ndarray:
    """Pixels whose first hit lies within ``CONTACT_VOXELS`` voxels of another shape's
    elements (position AOV; nearest element's shape taken as the hit's)."""
    from scipy.spatial import cKDTree

    sensor = make_sensor(model.mi_scene, res, 4, 0)
    img, _ = render_image(model.mi_scene, {"type": "aov", "aovs": "p:position"}, sensor, 4, 0)
    P = img.reshape(-1, 3).astype(np.float64)
    el = sol.element_arrays()
    tree = cKDTree(np.asarray(el["p"], np.float64))
    h = voxel_size(sol)
    d, idx = tree.query(P, k=64, distance_upper_bound=CONTACT_VOXELS * h * 4)
    shape = np.append(np.asarray(el["shape"]), -1)[idx]
    own = shape[:, :1]
    other = (shape != own) & (shape >= 0) & np.isfinite(d)
    near = np.where(other, d, np.inf).min(1) < CONTACT_VOXELS * h
    valid = np.isfinite(d[:, 0]) & (d[:, 0] < 2 * h)  # a hit on a solved surface
    return (near & valid).reshape(res[1], res[0])


def metrics(img, ref, mask) -> dict:
    r = ref["image"]
    noise = ref["noise"]
    rel = relmse(img, r)
    out = {"relmse": rel, "relmse_vs_truth": rel - noise, "blurred_relmse": relmse(blur(img),
                                                                                  ref["blurred"]),
           "brightness": brightness_ratio(img, r)}
    if mask is not None and mask.any():
        out["relmse_contacts"] = relmse(img[mask], r[mask]) - ref["noise_contacts"]
    return out


def hybrid_run(model, scene, sol, direct, gather, spp, denoise, gmd=None, glossy=None):
    """One warm hybrid render (optionally denoised): (image, render seconds)."""
    integ = integrator_dict("discrad", direct=direct, gather=gather,
                            gather_min_distance=(gather_cutoff(sol) if gmd is None else gmd)
                            if gather else None, gather_glossy=glossy)
    render_image(scene, integ, make_sensor(model.mi_scene, RES_NOW[0], 1, SEED + 7), 1, SEED + 7)
    sensor = make_sensor(model.mi_scene, RES_NOW[0], spp, SEED)
    img, secs = render_image(scene, integ, sensor, spp, SEED)
    if denoise:
        d = denoise_still(scene, sensor, img, spp, SEED)
        img, secs = d["image"], secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
    return img, secs


RES_NOW = [RES]


def path_ladder(model, ref, mask, spps) -> dict:
    """path and path + OIDN at each spp (warm): {"path": [...], "path-oidn": [...]}."""
    integ = integrator_dict("path")
    render_image(model.mi_scene, integ, make_sensor(model.mi_scene, RES_NOW[0], 1, 7), 1, 7)
    out = {"path": [], "path-oidn": []}
    first = True
    for spp in spps:
        sensor = make_sensor(model.mi_scene, RES_NOW[0], spp, SEED)
        img, secs = render_image(model.mi_scene, integ, sensor, spp, SEED)
        out["path"].append(dict(metrics(img, ref, mask), spp=spp, seconds=secs))
        if first:  # compile the AOV kernel and load OIDN
            denoise_still(model.mi_scene, sensor, img, 1, 7)
            first = False
        d = denoise_still(model.mi_scene, sensor, img, spp, SEED)
        t = secs + d["seconds"]["aovs"] + d["seconds"]["denoise"]
        out["path-oidn"].append(dict(metrics(d["image"], ref, mask), spp=spp, seconds=t))
        log(f"    path {spp:5d} spp {secs:6.2f}s relMSE {out['path'][-1]['relmse_vs_truth']:.2e}"
            f"  +OIDN {t:6.2f}s {out['path-oidn'][-1]['relmse_vs_truth']:.2e}")
    return out


def at_time(ladder: list, t: float, key: str) -> dict:
    """``key`` interpolated at wall time ``t`` on a ladder (log-log, piecewise linear)."""
    T = np.log([r["seconds"] for r in ladder])
    Y = np.log([max(r[key], 1e-12) for r in ladder])
    order = np.argsort(T)
    T, Y = T[order], Y[order]
    lt = np.log(t)
    extrap = bool(lt < T[0] or lt > T[-1])
    if lt <= T[0]:
        i = 0
    elif lt >= T[-1]:
        i = len(T) - 2
    else:
        i = int(np.searchsorted(T, lt) - 1)
    y = Y[i] + (Y[i + 1] - Y[i]) * (lt - T[i]) / (T[i + 1] - T[i])
    return {"value": float(np.exp(y)), "extrapolated": extrap}


def equal_time(rec: dict, ladders: dict, solve_s: float) -> dict:
    t = solve_s + rec["seconds"]
    out = {"total_seconds": t}
    for peer in ("path", "path-oidn"):
        for key in ("relmse_vs_truth", "blurred_relmse"):
            p = at_time(ladders[peer], t, key)
            own = max(rec[key], 1e-12)
            out[f"{peer}_{key}"] = p["value"]
            out[f"ratio_{peer}_{key}"] = p["value"] / own
            out[f"{peer}_extrapolated"] = p["extrapolated"]
    return out


def solve_defaults(model):
    params, mesh_params = Params(), MeshParams()
    t0 = time.perf_counter()
    result = solve_scene(model, params)
    meshes = display_meshes(result, mesh_params)
    sol = Solution.from_result(result, meshes, mesh_params)
    return sol, time.perf_counter() - t0, result.summary()


def load_reference(model, res, samples, mask=None):
    spp = max(PASSES, int(round(samples / (res[0] * res[1]) / PASSES)) * PASSES)
    ref = reference_image(model, spp, res, passes=PASSES)
    r = {"image": ref["image"], "variance": ref["variance"], "spp": spp,
         "noise": reference_noise(ref["image"], ref["variance"]),
         "blurred": blur(ref["image"]), "cached": ref["cached"]}
    return r


def run_scene(name, args, images: Path) -> dict:
    RES_NOW[0] = RES
    model = load_scene(name)
    ref = load_reference(model, RES, args.ref_samples)
    log(f"[{name}] reference {ref['spp']} spp (cached: {ref['cached']}), noise {ref['noise']:.2e}")
    sol, solve_s, summary = solve_defaults(model)
    log(f"[{name}] solve {solve_s:.2f}s, {summary['elements']} elements")
    mask = contact_mask(model, sol, RES)
    ref["noise_contacts"] = float(np.mean(ref["variance"][mask] / (ref["image"][mask] ** 2
                                                                     + 0.01)))
    scene = substitute(model, sol)
    rec = {"res": list(RES), "solve_seconds": solve_s, "elements": summary["elements"],
           "voxel_size": voxel_size(sol), "reference": {"spp": ref["spp"],
                                                        "relmse_noise": ref["noise"],
                                                        "relmse_noise_contacts":
                                                            ref["noise_contacts"]},
           "contact_pixels": int(mask.sum()), "hybrid": [], "short_ray_rule": [], }
    spps = PATH_SPP if not args.quick else PATH_SPP[:5]
    rec["ladders"] = path_ladder(model, ref, mask, spps)
    for direct in DIRECTS:
        for gather in GATHERS:
            for spp in SPPS:
                for dn in (False, True):
                    img, secs = hybrid_run(model, scene, sol, direct, gather, spp, dn)
                    r = dict(metrics(img, ref, mask), direct=direct, gather=gather, spp=spp,
                             denoise=dn, seconds=secs)
                    r.update(equal_time(r, rec["ladders"], solve_s))
                    rec["hybrid"].append(r)
                    tag = f"{name}-{direct}-g{gather}-{spp:03d}{'-oidn' if dn else ''}"
                    write_images(img, images / f"{tag}.exr")
                    log(f"  {tag:36s} {secs:5.2f}s relMSE {r['relmse_vs_truth']:.2e} blur "
                        f"{r['blurred_relmse']:.2e} x path {r['ratio_path_relmse_vs_truth']:.2f}"
                        f" x oidn {r['ratio_path-oidn_relmse_vs_truth']:.2f}")
    for direct in DIRECTS:
        for c in RULE_C:
            img, secs = hybrid_run(model, scene, sol, direct, 4, 64, False,
                                   gmd=gather_cutoff(sol, c))
            r = dict(metrics(img, ref, mask), direct=direct, gather=4, spp=64, seconds=secs,
                     c=c, gather_min_distance=gather_cutoff(sol, c))
            rec["short_ray_rule"].append(r)
            log(f"  rule {direct} c={c}: relMSE {r['relmse_vs_truth']:.3e} blurred "
                f"{r['blurred_relmse']:.3e} contacts {r.get('relmse_contacts', 0):.3e}")
    write_images(ref["image"], images / f"{name}-reference.exr")
    return rec


def run_specular(args, images: Path) -> dict:
    """The glossy rule on cornell-box-specular (128x128)."""
    RES_NOW[0] = (128, 128)
    model = load_scene("cornell-box-specular")
    ref = load_reference(model, RES_NOW[0], args.ref_samples)
    sol, solve_s, _ = solve_defaults(model)
    ref["noise_contacts"] = 0.0
    scene = substitute(model, sol)
    out = {"res": [128, 128], "reference_spp": ref["spp"], "relmse_noise": ref["noise"],
           "runs": []}
    for direct in DIRECTS:
        for glossy in ("receiver", "diffuse"):
            img, secs = hybrid_run(model, scene, sol, direct, 4, 64, False, glossy=glossy)
            r = dict(metrics(img, ref, None), direct=direct, gather=4, spp=64,
                     gather_glossy=glossy, seconds=secs)
            out["runs"].append(r)
            write_images(img, images / f"specular-{direct}-{glossy}.exr")
            log(f"  specular {direct} {glossy}: relMSE {r['relmse_vs_truth']:.3e} brightness "
                f"{r['brightness']:.4f}")
        img, secs = hybrid_run(model, scene, sol, direct, 0, 64, False)
        out["runs"].append(dict(metrics(img, ref, None), direct=direct, gather=0, spp=64,
                                seconds=secs))
        log(f"  specular {direct} no gather: relMSE {out['runs'][-1]['relmse_vs_truth']:.3e}")
    return out


def table(scenes: dict) -> str:
    rows = ["| scene | direct | gather | spp | OIDN | render s | total s | relMSE - ref | "
            "blurred | contacts | bright | x path | x path blur | x path+OIDN | "
            "x path+OIDN blur |", "|" + "---|" * 15]
    for name, s in scenes.items():
        for r in s["hybrid"]:
            rows.append(
                f"| {name} | {r['direct']} | {r['gather']} | {r['spp']} | "
                f"{'y' if r['denoise'] else 'n'} | {r['seconds']:.2f} | {r['total_seconds']:.2f}"
                f" | {r['relmse_vs_truth']:.2e} | {r['blurred_relmse']:.2e} | "
                f"{r.get('relmse_contacts', float('nan')):.2e} | {r['brightness']:.4f} | "
                f"{r['ratio_path_relmse_vs_truth']:.2f} | {r['ratio_path_blurred_relmse']:.2f}"
                f" | {r['ratio_path-oidn_relmse_vs_truth']:.2f} | "
                f"{r['ratio_path-oidn_blurred_relmse']:.2f} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="*", default=["cornell-box", "room"])
    ap.add_argument("--ref-samples", type=float, default=2.0**27)
    ap.add_argument("--quick", action="store_true", help="Smoke run: 2^22 reference samples, a "
                    "short path ladder; results not written unless --out is given.")
    ap.add_argument("--specular", action="store_true", help="Also the glossy rule.")
    ap.add_argument("--out", default=None)
    ap.add_argument("--images", default=str(ROOT / "out" / "render_modes"))
    args = ap.parse_args(argv)
    if args.quick:
        args.ref_samples = 2.0**22
    out = Path(args.out) if args.out else (None if args.quick else DEFAULT_OUT)
    images = Path(args.images)
    images.mkdir(parents=True, exist_ok=True)
    import mitsuba as mi

    t0 = time.perf_counter()
    load0 = os.getloadavg()
    scenes = {name: run_scene(name, args, images) for name in args.scenes}
    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "variant": mi.variant(), "mitsuba": mi.__version__,
                       "load_before": load0, "load_after": os.getloadavg()},
           "settings": {"res": list(RES), "seed": SEED, "ref_samples": args.ref_samples,
                        "epsilon": 0.01, "blur_sigma": BLUR_SIGMA, "path_spp": list(PATH_SPP),
                        "contact_voxels": CONTACT_VOXELS, "gather_min_voxels": GATHER_MIN_VOXELS},
           "scenes": scenes}
    if args.specular:
        res["specular"] = run_specular(args, images)
    res["seconds_total"] = time.perf_counter() - t0
    if out is not None:
        write_json(res, out)
        log(f"results -> {out}")
    print(table(scenes))


if __name__ == "__main__":
    main()
