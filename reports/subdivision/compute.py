"""Facets versus image error: adaptive subdivision (seed 3.2) against uniform subdivision.

One solve per scene (default parameters); display meshes built from the same solution with uniform
subdivision at a ladder of edge lengths and with adaptive subdivision at ladders of sensitivities
(the default criterion, the previous seed-like ``sigma = 4``, the seed's reading of the criterion,
and the default criterion with a denser control lattice); each rendered with the preview
integrator (primary visibility, Gouraud radiance: exactly what the display shows), all with the same
pixel samples so that geometric edges alias identically.

Errors (relMSE, eps 0.01):

* ``relmse_vs_finest``: against the finest uniform display (0.25 voxel edges), the converged display
  of this solution: the error the mesh alone adds;
* ``relmse_vs_path``: against Mitsuba's path tracer, the mean of two independent references
  (``relmse_vs_path_a`` / ``_b`` against each alone, to see how much the reference's own noise
  moves the conclusions); ``equal_error_tested``: the equal-error facets against the path tracer
  with a significance test on the references' noise (:func:`tested_ratio`).

Each scene is solved three times: with the default parameters (every ladder), without the
receiver footprint (``Params(footprint=0)``: the voxel-to-voxel noise of the line lattice stays in
the element field), and with a smoother solve (``sphere_radius=12``: 2,646 directions instead of
678, less ray effect; ``footprint=3``); the last two with the uniform and the default adaptive
meshes only, to see how much of the adaptive gain the solution's noise takes away.

Writes ``results.json`` and the stills (default solve) beside this file.
Run: ``.venv/bin/python reports/subdivision/compute.py`` (about 7 minutes on 2 cores; the path
references are cached in ``~/.cache/mitsuba-discrad``).
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from mitsuba_discrad import load_scene
from mitsuba_discrad.compare.metrics import relmse
from mitsuba_discrad.compare.references import reference_image
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.files import write_json
from mitsuba_discrad.render.images import render_solution, write_images
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

HERE = Path(__file__).parent
RES = (160, 160)
SPP = 64
REF_SPP = 1024  # per reference; two independent ones
SEED = 1
FINEST = 0.25  # voxel sizes
UNIFORM = [8, 4, 2, 1, 0.5]
# label -> (MeshParams fields, sensitivities); min_size FINEST so that every ladder can reach the
# finest display's resolution
LADDERS = {
    "adaptive": ({}, [0.125, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 64, 128, 256, 512]),
    "adaptive-sigma4": ({"size_limit": 4.0}, [0.25, 0.5, 1, 2, 4, 8]),
    "adaptive-density6": ({"control_density": 6}, [1, 4, 16]),
    "adaptive-seed": ({"criterion": "seed", "size_limit": 4.0}, [0.25, 0.5, 1]),
}
STILL = ("adaptive", 8)  # the default mesh parameters (with min_size FINEST)
#: the other solves of each scene: no receiver footprint; more directions (2,646) and a wider one
OTHER_SOLVES = [Params(footprint=0.0), Params(sphere_radius=12, footprint=3.0)]
KEYS = ("relmse_vs_finest", "relmse_vs_path", "relmse_vs_path_a", "relmse_vs_path_b")


def run(scene: str, params: Params | None = None, ladders: dict | None = None,
        stills: bool = True) -> dict:
    """One solve of ``scene`` with ``params`` (default parameters), all meshes of ``ladders``."""
    params = params or Params()
    ladders = LADDERS if ladders is None else ladders
    model = load_scene(scene)
    result = solve_scene(model, params)

    def image(mp: MeshParams, facets: bool = False):
        t0 = time.perf_counter()
        meshes = display_meshes(result, mp)
        secs = time.perf_counter() - t0
        sol = Solution.from_result(result, meshes, mp)  # bound in memory: nothing written
        r = render_solution(model, sol, "preview", SPP, RES, seed=SEED, facets=facets)
        return r["image"], int(sum(len(m.F) for m in meshes)), secs

    finest, finest_faces, _ = image(MeshParams(mesh="uniform", max_edge=FINEST))
    if stills:
        write_images(finest, HERE / f"{scene}-finest.exr")
    refs = [reference_image(model, REF_SPP, RES, seed=s) for s in (0, 1000)]
    path = 0.5 * (refs[0]["image"] + refs[1]["image"])
    if stills:
        write_images(path, HERE / f"{scene}-path-{2 * REF_SPP}spp.exr")

    def errors(img):
        return {"relmse_vs_finest": relmse(img, finest), "relmse_vs_path": relmse(img, path),
                "relmse_vs_path_a": relmse(img, refs[0]["image"]),
                "relmse_vs_path_b": relmse(img, refs[1]["image"])}

    # variance of the mean reference, per pixel and channel
    path_var = 0.25 * (refs[0]["variance"] + refs[1]["variance"])
    images = {}  # run index -> image, for the tested equal-error ratios

    rows = []
    for e in UNIFORM:
        img, faces, secs = image(MeshParams(mesh="uniform", max_edge=e))
        images[len(rows)] = img
        rows.append({"mesh": "uniform", "max_edge": e, "faces": faces, "seconds": secs,
                     **errors(img)})
        print(scene, rows[-1], file=sys.stderr)
    for label, (fields, ladder) in ladders.items():
        for s in ladder:
            mp = MeshParams(mesh="adaptive", sensitivity=s, min_size=FINEST, **fields)
            img, faces, secs = image(mp)
            images[len(rows)] = img
            rows.append({"mesh": label, "sensitivity": s, "params": asdict(mp), "faces": faces,
                         "seconds": secs, **errors(img)})
            print(scene, {k: v for k, v in rows[-1].items() if k != "params"}, file=sys.stderr)
            if stills and (label, s) == STILL:
                write_images(img, HERE / f"{scene}-adaptive.exr")
                fimg = image(mp, facets=True)[0]
                write_images(fimg, HERE / f"{scene}-adaptive-facets.exr")
    img, faces, secs = image(MeshParams())
    default = {"mesh": "default", "params": asdict(MeshParams()), "faces": faces,
               "seconds": secs, **errors(img)}
    tested = {label: tested_ratio(rows, images, path, path_var, label) for label in ladders}
    return {"scene": scene, "solve": solve_label(params), "params": asdict(params),
            "resolution": params.resolution, "image": list(RES), "spp": SPP,
            "seed": SEED, "equal_error_tested": tested,
            "reference_spp": [REF_SPP, REF_SPP],
            "reference_noise": [float(np.mean(r["variance"] / (r["image"] ** 2 + 0.01)))
                                for r in refs],
            "finest_edge": FINEST, "finest_faces": finest_faces,
            "finest_vs_path": relmse(finest, path), "runs": rows, "default": default,
            "elements": len(result.elements)}


def tested_ratio(rows, images, path, path_var, adaptive: str, z: float = 2.0) -> list[dict]:
    """Equal error against the path tracer, with the references' noise taken into account.

    An adaptive run *reaches* a uniform mesh's error when the difference of their relMSE
    against the mean reference, ``D = mean((a - r)^2 / w) - mean((u - r)^2 / w)``, is at most
    ``z`` standard errors.  The reference noise ``n`` enters ``D`` as
    ``-2 mean((a - u) n / w)``, whose standard error is
    ``2 sqrt(sum((a - u)^2 var / w^2)) / N`` (``var`` the variance of the mean reference,
    ``w = r^2 + 0.01``, ``N`` the number of values).  The facets needed: where
    ``g = D - z se`` crosses zero between the last run that does not reach it and the first
    that does (linear in log facets; the first run's facets, flagged ``upper_bound``, when
    already the coarsest run reaches it; None when none does).
    """
    r = np.asarray(path, np.float64)[..., :3]
    var = np.asarray(path_var, np.float64)[..., :3]
    w = r * r + 0.01
    ad = sorted((i for i, x in enumerate(rows) if x["mesh"] == adaptive),
                key=lambda i: rows[i]["faces"])
    out = []
    for ui in (i for i, x in enumerate(rows) if x["mesh"] == "uniform"):
        u = np.asarray(images[ui], np.float64)[..., :3]
        hit, g_prev, f_prev = None, None, None
        for ai in ad:
            a = np.asarray(images[ai], np.float64)[..., :3]
            D = rows[ai]["relmse_vs_path"] - rows[ui]["relmse_vs_path"]
            se = 2.0 * np.sqrt(np.sum((a - u) ** 2 * var / w**2)) / a.size
            g, f = D - z * se, float(rows[ai]["faces"])
            if g <= 0:
                bound = g_prev is None
                if not bound:  # log-linear crossing of g between the two runs
                    f = float(np.exp(np.log(f_prev) + (np.log(f) - np.log(f_prev))
                                     * g_prev / (g_prev - g)))
                hit = {"adaptive_faces": f, "upper_bound": bound, "difference": float(D),
                       "stderr": float(se)}
                break
            g_prev, f_prev = g, f
        out.append({"uniform_faces": rows[ui]["faces"], "uniform_edge": rows[ui]["max_edge"],
                    "uniform_error": rows[ui]["relmse_vs_path"],
                    **(hit or {"adaptive_faces": None}),
                    "ratio": None if hit is None else hit["adaptive_faces"] / rows[ui]["faces"]})
    return out


def facet_ratio(runs, key: str, adaptive: str) -> list[dict]:
    """For each uniform mesh: the facets the ``adaptive`` ladder needs to reach its error ``key``.

    Walks the ladder by increasing facets to the first run at or below the uniform mesh's error
    and interpolates (log-log) with the run before it; None when no run of the ladder gets there
    (or when the coarsest run already does: then only an upper bound is known, ``bound``).
    """
    ad = sorted((r for r in runs if r["mesh"] == adaptive), key=lambda r: r["faces"])
    errs = np.array([r[key] for r in ad])
    faces = np.array([r["faces"] for r in ad], float)
    out = []
    for u in (r for r in runs if r["mesh"] == "uniform"):
        ok = np.nonzero(errs <= u[key])[0]
        f, bound = None, False
        if len(ok):
            j = ok[0]
            if j == 0:
                f, bound = float(faces[0]), True
            else:
                x0, x1 = np.log(errs[j - 1]), np.log(errs[j])
                y0, y1 = np.log(faces[j - 1]), np.log(faces[j])
                f = float(np.exp(y0 + (np.log(u[key]) - x0) * (y1 - y0) / (x1 - x0)))
        out.append({"uniform_faces": u["faces"], "uniform_edge": u["max_edge"],
                    "uniform_error": u[key], "adaptive_faces": f, "upper_bound": bound,
                    "ratio": None if f is None else f / u["faces"]})
    return out


def solve_label(params: Params) -> str:
    d = Params()
    parts = [f"{k.replace('_', ' ')} {getattr(params, k):g}" for k in ("sphere_radius", "footprint")
             if getattr(params, k) != getattr(d, k)]
    return ", ".join(parts) or "default solve"


def main():
    # the default solve with every ladder; then, uniform and default adaptive meshes only, the
    # same without the receiver footprint, and a smoother solve (more directions, wider
    # footprint)
    one = {"adaptive": LADDERS["adaptive"]}
    studies = [run("cornell-box"), run("room")]
    for params in OTHER_SOLVES:
        studies += [run(scene, params, one, stills=False) for scene in ("cornell-box", "room")]
    for st in studies:
        st["equal_error"] = {f"{a}/{k}": facet_ratio(st["runs"], k, a)
                             for a in st["equal_error_tested"] for k in KEYS}
    write_json(studies, HERE / "results.json")


if __name__ == "__main__":
    main()
