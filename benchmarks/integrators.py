#!/usr/bin/env python
"""Benchmark of the ``discrad`` (hybrid) and ``discrad_preview`` integrators against Mitsuba's
``path`` tracer, side by side in one run.  A script, not a test.

Usage (from the repository root)::

    .venv/bin/python benchmarks/integrators.py            # the full run (~10 min on 2 cores)
    .venv/bin/python benchmarks/integrators.py --quick    # a smoke run (small, ~1 min)

What it measures (Cornell box unless stated; every timing is of a warm render: a first render
with the same scene, integrator, resolution and spp pays the JIT compilation, then the median of
``--repeats`` renders; ``render_image`` ends with ``dr.eval`` + ``dr.sync_thread``):

a. hybrid vs ``path`` at equal spp (16 and 64) at ``--res`` (256x256): seconds, speed ratio.
   ``path`` renders the scene's own geometry (what one would otherwise use); it is also timed on
   the hybrid's scene (the solution's display meshes) to separate the integrator's cost from the
   triangle count;
b. the preview: milliseconds per 512x512 frame at 1 and 4 spp;
c. a ``path`` reference at ``--ref-spp`` (4096) x ``--ref-res`` (256x256), rendered in chunks
   of 256 spp with distinct seeds and averaged (kept beside the solutions; ``--reuse-reference``
   loads it instead of rendering it again); mean brightness of the hybrid against it, and the
   relMSE (epsilon 0.01: mean over pixels and channels of ``(x - ref)^2 / (ref^2 + 0.01)``) of
   the hybrid at 16/64/256 spp, the preview, and ``path`` at 16/64 spp;
d. cornell-box-specular: the same reference; relMSE of the hybrid inside and outside a *caustic
   mask*, defined as: pixels of diffuse surfaces seen directly (the preview is > 0 there and 0 on
   the two delta-BSDF spheres) where, after a 3x3 box blur of both images (to keep the
   reference's noise out), ``ref - hybrid > 0.3 * ref``: the regions where light arriving through
   or off the spheres (caustics, the lit glass shadow, light reflected off the spheres) is
   missing from the hybrid, which by design leaves it out.  The spheres' own pixels (not
   diffuse, not a miss) are reported apart.

The solutions are solved once with default ``Params`` (R = 6; ``--resolution`` overrides the
default voxel resolution; the published results use 96) and default display meshes (adaptive),
rendered bound in memory and kept in ``--solutions`` (``out/bench``) as a cache between runs
(read back when their scene hash and parameters match).  Results:
``benchmarks/results/integrators.json`` and a table on stdout; images (EXR/PNG) beside the
solutions.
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

# importing the package chooses the variant and registers the integrators
from mitsuba_discrad import load_scene  # noqa: E402
from mitsuba_discrad.display.meshes import MeshParams, display_meshes  # noqa: E402
from mitsuba_discrad.errors import SolutionError  # noqa: E402
from mitsuba_discrad.files import write_json  # noqa: E402
from mitsuba_discrad.render.images import (  # noqa: E402
    integrator_dict,
    make_sensor,
    render_image,
    write_images,
)
from mitsuba_discrad.solution import format as solution  # noqa: E402
from mitsuba_discrad.solution.binding import substitute  # noqa: E402
from mitsuba_discrad.solution.format import Solution  # noqa: E402
from mitsuba_discrad.solve.pipeline import Params, solve_scene  # noqa: E402

EPS = 0.01
LUMA = np.array([0.2126, 0.7152, 0.0722])


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def relmse(x, ref, mask=None, eps=EPS) -> float:
    """Mean over pixels (in ``mask``) and channels of ``(x - ref)^2 / (ref^2 + eps)``."""
    e = (np.asarray(x, np.float64) - ref) ** 2 / (np.asarray(ref, np.float64) ** 2 + eps)
    if mask is not None:
        e = e[mask]
    return float(e.mean())


def box3(img):
    """3x3 box blur (edge pixels averaged over the neighbours that exist)."""
    x = np.asarray(img, np.float64)
    pad = np.pad(x, ((1, 1), (1, 1), (0, 0)))
    ones = np.pad(np.ones(x.shape[:2] + (1,)), ((1, 1), (1, 1), (0, 0)))
    s = sum(pad[i:i + x.shape[0], j:j + x.shape[1]] for i in range(3) for j in range(3))
    n = sum(ones[i:i + x.shape[0], j:j + x.shape[1]] for i in range(3) for j in range(3))
    return s / n


def get_solution(name: str, root: Path, params: Params, mesh_params: MeshParams):
    """(SceneModel, Solution, solve summary): solved, and written to ``root / name`` (the cache
    between runs), unless a matching solution is there (then read back from it)."""
    model = load_scene(name)
    out = root / name
    try:
        manifest = solution.read_manifest(out, scene=model)
        if manifest["params"] == json.loads(json.dumps(asdict(params))) and \
                manifest["mesh_params"] == json.loads(json.dumps(asdict(mesh_params))):
            log(f"[{name}] reusing the solution in {out}")
            st = manifest["statistics"]
            return model, Solution.read(out, scene=model), {
                "reused": True, "elements": st["elements"], "directions": st["directions"],
                "seconds": st["seconds"], "resolution": st["resolution"]}
    except SolutionError:
        pass
    log(f"[{name}] solving (default Params: resolution {params.resolution}, R "
        f"{params.sphere_radius}) ...")
    t0 = time.perf_counter()
    result = solve_scene(model, params)
    meshes = display_meshes(result, mesh_params)
    sol = Solution.from_result(result, meshes, mesh_params)
    sol.write(out)  # the cache; the renders bind ``sol`` in memory
    s = result.summary()
    log(f"[{name}] solved in {time.perf_counter() - t0:.1f}s: {s['elements']} elements, "
        f"{s['directions']} directions")
    return model, sol, {"reused": False, "elements": s["elements"],
                        "directions": s["directions"], "seconds": s["seconds"],
                        "resolution": s["resolution"],
                        "display_faces": int(sum(len(m.F) for m in meshes))}


class Renderer:
    """Renders of one solved scene: the hybrid/preview on the substituted scene (the solution
    bound in memory), ``path`` on the scene's own geometry (or on the substituted one)."""

    def __init__(self, model, sol):
        self.model = model
        self.orig = model.mi_scene
        self.sub = substitute(model, sol)
        self._warm: set = set()

    def render(self, kind, spp, res, seed=0, on_display_meshes=False):
        scene = self.sub if (kind != "path" or on_display_meshes) else self.orig
        sensor = make_sensor(self.orig, res, spp, seed)
        return render_image(scene, integrator_dict(kind), sensor, spp, seed)

    def timed(self, kind, spp, res, repeats, on_display_meshes=False):
        """(image of the first timed run, median seconds, all seconds), after a warm-up."""
        key = (kind, spp, tuple(res), on_display_meshes)
        if key not in self._warm:
            self.render(kind, spp, res, seed=99, on_display_meshes=on_display_meshes)
            self._warm.add(key)
        img, secs = None, []
        for r in range(repeats):
            im, s = self.render(kind, spp, res, seed=r, on_display_meshes=on_display_meshes)
            img = im if img is None else img
            secs.append(s)
        return img, float(np.median(secs)), secs

    def cached_reference(self, name, spp, res, cache_dir: Path, reuse: bool):
        """:meth:`reference`, kept in ``cache_dir`` (``--reuse-reference`` loads it)."""
        path = cache_dir / f"{name}-path-ref-{res[0]}x{res[1]}-{spp}spp.npz"
        if reuse and path.is_file():
            with np.load(path) as z:
                log(f"    reusing {path}")
                return z["img"], float(z["seconds"]), int(z["spp"])
        img, secs, n = self.reference(spp, res)
        np.savez_compressed(path, img=img, seconds=secs, spp=n)
        return img, secs, n

    def reference(self, spp, res, chunk=256, seed0=1_000_003):
        """``path`` at ``spp`` (chunks of ``chunk`` spp, distinct seeds, averaged)."""
        chunk = min(chunk, spp)
        n = max(1, spp // chunk)
        acc = None
        t0 = time.perf_counter()
        for k in range(n):
            img, _ = self.render("path", chunk, res, seed=seed0 + k)
            acc = img.astype(np.float64) if acc is None else acc + img
            if (k + 1) % max(1, n // 8) == 0 or k + 1 == n:
                el = time.perf_counter() - t0
                log(f"    reference {(k + 1) * chunk}/{n * chunk} spp, {el:.0f}s "
                    f"(~{el / (k + 1) * (n - k - 1):.0f}s left)")
        return acc / n, time.perf_counter() - t0, n * chunk


def parse_args(argv=None):
    """The command line, with ``--quick``'s sizes applied; returns ``(args, params,
    mesh_params)``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="Small smoke run.")
    ap.add_argument("--res", type=int, default=256, help="Side of the equal-spp images.")
    ap.add_argument("--preview-res", type=int, default=512)
    ap.add_argument("--ref-res", type=int, default=256, help="Side of the reference images.")
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=3, help="Timed renders per configuration.")
    ap.add_argument("--preview-frames", type=int, default=10)
    ap.add_argument("--solutions", default=str(ROOT / "out" / "bench"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "integrators.json"))
    ap.add_argument("--resolution", type=int, default=None,
                    help="Solve resolution (default: Params' default).")
    ap.add_argument("--reuse-reference", action="store_true",
                    help="Load the path references of an earlier run (same res and spp).")
    a = ap.parse_args(argv)
    params, mesh_params = Params(), MeshParams()
    if a.resolution:
        params.resolution = a.resolution
    if a.quick:
        a.res, a.preview_res, a.ref_res, a.ref_spp, a.repeats, a.preview_frames = \
            64, 128, 64, 256, 2, 3
        params = Params(resolution=32, sphere_radius=4)
        if a.out == str(ROOT / "benchmarks" / "results" / "integrators.json"):
            a.out = str(ROOT / "out" / "bench-quick" / "integrators.json")
        if a.solutions == str(ROOT / "out" / "bench"):
            a.solutions = str(ROOT / "out" / "bench-quick")
    return a, params, mesh_params


def main(argv=None):
    a, params, mesh_params = parse_args(argv)
    sol_root = Path(a.solutions)
    img_dir = sol_root / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    import mitsuba as mi

    out = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "processor": platform.processor(), "variant": mi.variant(),
                    "mitsuba": mi.__version__, "python": platform.python_version()},
        "settings": {"res": a.res, "preview_res": a.preview_res, "ref_res": a.ref_res,
                     "ref_spp": a.ref_spp, "repeats": a.repeats, "epsilon": EPS,
                     "params": asdict(params), "mesh_params": asdict(mesh_params),
                     "quick": a.quick},
        "solutions": {},
    }
    t_start = time.perf_counter()

    # ---------------------------------------------------------------- Cornell box
    model, sol, info = get_solution("cornell-box", sol_root, params, mesh_params)
    out["solutions"]["cornell-box"] = info
    R = Renderer(model, sol)
    log("(a) hybrid vs path at equal spp ...")
    out["equal_spp"] = equal_spp(R, (a.res, a.res), a.repeats)
    log("(b) preview frames ...")
    out["preview"] = preview(R, (a.preview_res, a.preview_res), a.preview_frames, a.repeats)
    log(f"(c) path reference {a.ref_spp} spp at {a.ref_res}x{a.ref_res} ...")
    rres = (a.ref_res, a.ref_res)
    out.update(against_reference(R, a.ref_spp, rres, img_dir, a.reuse_reference))

    # ---------------------------------------------------------------- specular
    log("(d) cornell-box-specular ...")
    smodel, ssol, sinfo = get_solution("cornell-box-specular", sol_root, params, mesh_params)
    out["solutions"]["cornell-box-specular"] = sinfo
    out["specular"] = specular(Renderer(smodel, ssol), a.ref_spp, rres, img_dir,
                               a.reuse_reference)
    out["seconds_total"] = time.perf_counter() - t_start
    write_json(out, a.out)
    print_table(out)
    log(f"written {a.out}; images in {img_dir}")
    return out


def equal_spp(R: Renderer, res, repeats: int) -> list[dict]:
    """(a) the hybrid and ``path`` at 16 and 64 spp: seconds and speed ratios."""
    rows = []
    for spp in (16, 64):
        _, th, th_all = R.timed("discrad", spp, res, repeats)
        _, tp, tp_all = R.timed("path", spp, res, repeats)
        _, tpd, _ = R.timed("path", spp, res, repeats, on_display_meshes=True)
        rows.append({"spp": spp, "res": list(res), "hybrid_s": th, "path_s": tp,
                     "path_on_display_meshes_s": tpd, "speed_ratio": tp / th,
                     "speed_ratio_same_meshes": tpd / th, "hybrid_s_all": th_all,
                     "path_s_all": tp_all, "hybrid_s_min": min(th_all),
                     "path_s_min": min(tp_all), "speed_ratio_min": min(tp_all) / min(th_all),
                     "ns_per_sample": {"hybrid": 1e9 * min(th_all) / (res[0] * res[1] * spp),
                                       "path": 1e9 * min(tp_all) / (res[0] * res[1] * spp)}})
        log(f"    {spp} spp: hybrid {th:.3f}s, path {tp:.3f}s ({tpd:.3f}s on the display "
            f"meshes): path / hybrid {tp / th:.2f} (best of {repeats}: "
            f"{min(tp_all) / min(th_all):.2f})")
    return rows


def preview(R: Renderer, pres, frames: int, repeats: int) -> list[dict]:
    """(b) milliseconds per preview frame at 1 and 4 spp (and the hybrid's, for scale)."""
    prev = []
    for spp in (1, 4):
        _, tmed, tall = R.timed("preview", spp, pres, frames)
        _, thyb, _ = R.timed("discrad", spp, pres, repeats)
        prev.append({"spp": spp, "res": list(pres), "ms_median": 1e3 * tmed,
                     "ms_mean": 1e3 * float(np.mean(tall)), "ms_min": 1e3 * float(np.min(tall)),
                     "hybrid_ms_median": 1e3 * thyb})
        log(f"    {spp} spp: preview {1e3 * tmed:.1f} ms/frame (hybrid {1e3 * thyb:.1f} ms)")
    return prev


def against_reference(R: Renderer, ref_spp: int, rres, img_dir: Path, reuse: bool) -> dict:
    """(c) the Cornell box's path reference; relMSE of every renderer against it, and the
    hybrid's brightness: ``{"reference", "relmse", "brightness"}``."""
    ref, tref, nref = R.cached_reference("cornell-box", ref_spp, rres, img_dir, reuse)
    write_images(ref.astype(np.float32), img_dir / "cbox-path-ref.exr")
    reference = {"scene": "cornell-box", "res": list(rres), "spp": nref, "seconds": tref}
    table = []
    imgs = {}
    for kind, spp in (("discrad", 16), ("discrad", 64), ("discrad", 256), ("preview", 4),
                      ("path", 16), ("path", 64)):
        img, secs, _ = R.timed(kind, spp, rres, 1)
        imgs[(kind, spp)] = img
        table.append({"renderer": kind, "spp": spp, "relmse": relmse(img, ref),
                      "seconds": secs, "mean": img.reshape(-1, 3).mean(0).tolist()})
    write_images(imgs[("discrad", 64)], img_dir / "cbox-hybrid-64.exr")
    write_images(imgs[("path", 64)], img_dir / "cbox-path-64.exr")
    # the reference's own noise, as an estimate of its share in the numbers above
    noisy, _, _ = R.reference(max(ref_spp // 16, 1), rres, seed0=7_000_001)
    reference["relmse_of_ref_spp_over_16_vs_ref"] = relmse(noisy, ref)
    hm = imgs[("discrad", 64)].reshape(-1, 3).mean(0)
    rm = ref.reshape(-1, 3).mean(0)
    log(f"    brightness hybrid / reference: {float(hm @ LUMA / (rm @ LUMA)):.4f}")
    return {"reference": reference, "relmse": table,
            "brightness": {"hybrid_64spp_mean": hm.tolist(), "reference_mean": rm.tolist(),
                           "ratio_rgb": (hm / rm).tolist(),
                           "ratio_luminance": float(hm @ LUMA / (rm @ LUMA))}}


def specular(S: Renderer, ref_spp: int, rres, img_dir: Path, reuse: bool) -> dict:
    """(d) cornell-box-specular: the hybrid against the reference inside and outside the
    caustic mask (see the module docstring)."""
    sref, tsref, nsref = S.cached_reference("cornell-box-specular", ref_spp, rres, img_dir,
                                            reuse)
    hyb, _, _ = S.timed("discrad", 64, rres, 1)
    prv, _, _ = S.timed("preview", 4, rres, 1)
    pth, _, _ = S.timed("path", 64, rres, 1)
    write_images(sref.astype(np.float32), img_dir / "spec-path-ref.exr")
    write_images(hyb, img_dir / "spec-hybrid-64.exr")
    diffuse = prv.max(-1) > 0
    # black in all three: misses (the frame around the open box) and the sphere pixels that
    # see the outside through the open front (the middle of the mirror sphere)
    miss = (prv.max(-1) == 0) & (hyb.max(-1) == 0) & (sref.max(-1) == 0)
    rb, hb = box3(sref) @ LUMA, box3(hyb) @ LUMA
    caustic = diffuse & (rb - hb > 0.3 * rb)
    spheres = ~diffuse & ~miss
    rest = diffuse & ~caustic
    from PIL import Image

    vis = np.zeros(rres + (3,), np.uint8)
    vis[caustic] = (255, 255, 0)
    vis[spheres] = (0, 80, 255)
    vis[rest] = (60, 60, 60)
    Image.fromarray(vis).save(img_dir / "spec-caustic-mask.png")

    def region(m):
        return {"pixels": int(m.sum()), "fraction": float(m.mean()),
                "hybrid_relmse": relmse(hyb, sref, m), "path64_relmse": relmse(pth, sref, m),
                "hybrid_mean_ratio": float((hyb[m] @ LUMA).mean() / (sref[m] @ LUMA).mean())}

    return {
        "reference": {"res": list(rres), "spp": nsref, "seconds": tsref},
        "mask_definition": "diffuse = preview > 0 (the spheres are 0); caustic = diffuse & "
                           "box3(ref) - box3(hybrid) > 0.3 box3(ref) in luminance; spheres = "
                           "not diffuse and not black in all of preview, hybrid and reference "
                           "(misses; sphere pixels seeing the outside)",
        "black_everywhere_pixels": int(miss.sum()),
        "whole_image": region(np.ones(rres, bool)),
        "caustic": region(caustic), "diffuse_outside_caustic": region(rest),
        "spheres": region(spheres),
    }


def print_table(o):
    print(f"machine: {o['machine']['cpus']} CPUs, {o['machine']['variant']}, Mitsuba "
          f"{o['machine']['mitsuba']}")
    for k, v in o["solutions"].items():
        print(f"solution {k}: {v['elements']} elements, {v['directions']} directions, "
              f"resolution {v['resolution']}{' (reused)' if v['reused'] else ''}")
    print("\n(a) equal spp, Cornell box")
    print(f"{'spp':>4} {'res':>9} {'hybrid s':>9} {'path s':>9} {'path/hyb':>9} "
          f"{'best-of ratio':>14} {'path s (disp. meshes)':>22}")
    for r in o["equal_spp"]:
        print(f"{r['spp']:4d} {r['res'][0]:4d}x{r['res'][1]:<4d} {r['hybrid_s']:9.3f} "
              f"{r['path_s']:9.3f} {r['speed_ratio']:9.2f} {r['speed_ratio_min']:14.2f} "
              f"{r['path_on_display_meshes_s']:22.3f}")
    print("  (median of the repeats; best-of: ratio of the fastest runs)")
    print("\n(b) preview, warm")
    for r in o["preview"]:
        print(f"  {r['res'][0]}x{r['res'][1]} {r['spp']} spp: {r['ms_median']:.1f} ms/frame "
              f"(median; min {r['ms_min']:.1f}); hybrid {r['hybrid_ms_median']:.1f} ms")
    ref = o["reference"]
    print(f"\n(c) against path {ref['spp']} spp at {ref['res'][0]}x{ref['res'][1]} "
          f"({ref['seconds']:.0f}s); relMSE eps {o['settings']['epsilon']}")
    b = o["brightness"]
    print("  brightness hybrid(64 spp) / reference: luminance "
          f"{b['ratio_luminance']:.4f}, RGB " + ", ".join(f"{x:.4f}" for x in b["ratio_rgb"]))
    print(f"  {'renderer':10s} {'spp':>5} {'relMSE':>10} {'seconds':>8}")
    for r in o["relmse"]:
        print(f"  {r['renderer']:10s} {r['spp']:5d} {r['relmse']:10.5f} {r['seconds']:8.3f}")
    print(f"  (reference noise: path {ref['spp'] // 16} spp vs the reference: relMSE "
          f"{ref['relmse_of_ref_spp_over_16_vs_ref']:.5f})")
    s = o["specular"]
    print(f"\n(d) cornell-box-specular, hybrid 64 spp vs path {s['reference']['spp']} spp")
    print(f"  {'region':24s} {'pixels':>7} {'frac':>6} {'hyb relMSE':>11} {'path64 relMSE':>14} "
          f"{'hyb/ref mean':>13}")
    for k in ("whole_image", "caustic", "diffuse_outside_caustic", "spheres"):
        r = s[k]
        print(f"  {k:24s} {r['pixels']:7d} {r['fraction']:6.3f} {r['hybrid_relmse']:11.5f} "
              f"{r['path64_relmse']:14.5f} {r['hybrid_mean_ratio']:13.4f}")
    print(f"\ntotal {o['seconds_total']:.0f}s")


if __name__ == "__main__":
    main()
