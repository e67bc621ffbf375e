"""Facets versus image error: adaptive subdivision (seed 3.2) against uniform subdivision.

One solve per scene; display meshes built from the same solution with uniform subdivision at a
ladder of edge lengths and with adaptive subdivision at a ladder of sensitivities; each rendered
with the preview integrator (primary visibility, Gouraud radiance: exactly the display error).
Errors: relMSE against Mitsuba's path tracer (``REF_SPP`` spp, the truth the display should
approach) and against the finest uniform mesh's image (the converged display of this solution,
which also contains the solution's own per-element noise).
Writes ``results.json`` beside this file.  Run: ``.venv/bin/python reports/subdivision/compute.py``
(about 2-4 minutes on 2 cores).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mitsuba_discrad import load_scene, solution
from mitsuba_discrad.display import MeshParams, display_meshes
from mitsuba_discrad.pipeline import Params, solve_scene
from mitsuba_discrad.render import (
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
    write_images,
)

HERE = Path(__file__).parent
RES = (160, 160)
SPP = 4
REF_SPP = 2048


def relmse(x, ref):
    return float(np.mean((x - ref) ** 2 / (ref**2 + 0.01)))


def run(scene: str, resolution: int, uniform_edges, sensitivities, finest_edge: float) -> dict:
    model = load_scene(scene)
    result = solve_scene(model, Params(resolution=resolution))
    tmp = Path(tempfile.mkdtemp(prefix="discrad-subdiv-"))

    def image(mp: MeshParams, tag: str):
        t0 = time.perf_counter()
        meshes = display_meshes(result, mp)
        secs = time.perf_counter() - t0
        d = tmp / tag
        solution.write(result, d, meshes, mp)
        r = render_solution(model, d, "preview", SPP, RES)
        return r["image"], int(sum(len(m.F) for m in meshes)), secs

    ref, ref_faces, _ = image(MeshParams(mesh="uniform", max_edge=finest_edge), "finest")
    write_images(ref, HERE / f"{scene}-finest.exr")
    sensor = make_sensor(model.mi_scene, RES, REF_SPP, seed=7)
    path, path_secs = render_image(model.mi_scene, integrator_dict("path"), sensor, REF_SPP, 7)
    write_images(path, HERE / f"{scene}-path-{REF_SPP}spp.exr")
    rows = []
    for e in uniform_edges:
        img, faces, secs = image(MeshParams(mesh="uniform", max_edge=e), f"u{e}")
        rows.append({"mesh": "uniform", "max_edge": e, "faces": faces,
                     "relmse": relmse(img, path), "relmse_vs_finest": relmse(img, ref),
                     "seconds": secs})
        print(scene, rows[-1], file=sys.stderr)
    for criterion, ladder in sensitivities.items():
        for s in ladder:
            mp = MeshParams(mesh="adaptive", sensitivity=s, min_size=finest_edge,
                            max_faces=400_000, criterion=criterion)
            img, faces, secs = image(mp, f"a{criterion}{s}")
            rows.append({"mesh": f"adaptive-{criterion}", "sensitivity": s, "faces": faces,
                         "relmse": relmse(img, path), "relmse_vs_finest": relmse(img, ref),
                         "seconds": secs})
            print(scene, rows[-1], file=sys.stderr)
            if criterion == "interpolation" and s == ladder[len(ladder) // 2]:
                write_images(img, HERE / f"{scene}-adaptive.exr")
                r = render_solution(model, tmp / f"a{criterion}{s}", "preview", SPP, RES,
                                    facets=True)
                write_images(r["image"], HERE / f"{scene}-adaptive-facets.exr")
    return {"scene": scene, "resolution": resolution, "image": list(RES), "spp": SPP,
            "reference_spp": REF_SPP, "reference_seconds": path_secs,
            "finest_edge": finest_edge, "finest_faces": ref_faces, "runs": rows,
            "elements": len(result.elements)}


def facet_ratio(runs, key: str, adaptive: str) -> list[dict]:
    """For each uniform mesh: the adaptive facet count reaching its error ``key``
    (log-log interpolation between the two adaptive runs around it)."""
    ad = sorted((r for r in runs if r["mesh"] == adaptive), key=lambda r: r["faces"])
    errs = np.array([r[key] for r in ad])
    faces = np.array([r["faces"] for r in ad], float)
    out = []
    for u in (r for r in runs if r["mesh"] == "uniform"):
        ok = np.nonzero(errs <= u[key])[0]
        f = None
        if len(ok):
            j = ok[0]
            if j == 0:
                f = faces[0]
            else:
                x0, x1 = np.log(errs[j - 1]), np.log(errs[j])
                y0, y1 = np.log(faces[j - 1]), np.log(faces[j])
                f = float(np.exp(y0 + (np.log(u[key]) - x0) * (y1 - y0) / (x1 - x0)))
        out.append({"uniform_faces": u["faces"], "uniform_error": u[key],
                    "adaptive_faces": f, "ratio": None if f is None else f / u["faces"]})
    return out


def main():
    ladders = {"interpolation": [0.5, 1, 2, 4, 8], "seed": [0.25, 0.5, 1]}
    studies = [run("cornell-box", 64, [8, 4, 2, 1, 0.5], ladders, 0.25),
               run("room", 64, [8, 4, 2, 1, 0.5], ladders, 0.25)]
    for st in studies:
        st["equal_error"] = {f"{a}/{k}": facet_ratio(st["runs"], k, a)
                             for a in ("adaptive-interpolation", "adaptive-seed")
                             for k in ("relmse", "relmse_vs_finest")}
    (HERE / "results.json").write_text(json.dumps(studies, indent=1))


if __name__ == "__main__":
    main()
