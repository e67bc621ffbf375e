"""Dark corner lines: vertex radiance with the seed's plain average, with simple-point removal,
and with the restricted average, against the path tracer, on a profile across a room corner.

The room (``scenes/room.xml``) is solved once; display meshes are built from the same solution
with each transfer setting and rendered with the preview integrator; one image row crossing the
vertical corner where ``wall-1`` meets ``wall-3`` is compared with Mitsuba's path tracer: the
profile is the mean over a band of rows, each row shifted so that the corner (found by tracing
the row and noting where the hit shape changes) is at 0; averaging the band tames the path
tracer's fireflies (the room's light is a small lamp inside a shade).
Writes ``results.json`` beside this file.  Run: ``.venv/bin/python reports/corners/compute.py``
(about 1-2 minutes on 2 cores).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mitsuba_discrad import load_scene
from mitsuba_discrad.display.meshes import MeshParams, display_meshes, simple_point_mask
from mitsuba_discrad.files import write_json
from mitsuba_discrad.render.images import (
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
    write_images,
)
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

HERE = Path(__file__).parent
RES = (240, 180)
ROWS = (0.30, 0.55)  # band of image rows (fractions of the height), aligned on the corner
HALF = 40  # profile half-width in pixels
REF_SPP = 1024
SETTINGS = {
    "plain": MeshParams(transfer="plain"),
    "plain + remove-hidden": MeshParams(transfer="plain", simple_points="remove-hidden"),
    "plain + remove-all": MeshParams(transfer="plain", simple_points="remove-all"),
    "restricted (default)": MeshParams(),
}


def corner_column(model, row: int) -> int:
    """Image column where the hit shape changes from wall-1 to wall-3 along ``row`` (or None)."""
    import mitsuba as mi

    sensor = make_sensor(model.mi_scene, RES, 1)
    W = RES[0]
    u = (np.arange(W) + 0.5) / W
    pos = mi.Point2f(u.astype(np.float32), np.full(W, (row + 0.5) / RES[1], np.float32))
    ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5, 0.5))
    si = model.mi_scene.ray_intersect(ray)
    valid = np.array(si.is_valid())
    hit = np.full(W, "", dtype=object)
    for shape in model.mi_scene.shapes():
        mask = np.array(si.shape == mi.ShapePtr(shape)) & valid
        hit[mask] = shape.id()
    change = [x for x in range(1, W) if {hit[x - 1], hit[x]} == {"wall-1", "wall-3"}]
    return change[0] if change else None  # None: something (the lampshade) hides the corner


def main():
    model = load_scene("room")
    result = solve_scene(model, Params(resolution=64))
    found = [(r, corner_column(model, r)) for r in range(int(ROWS[0] * RES[1]),
                                                         int(ROWS[1] * RES[1]))]
    rows = [r for r, c in found if c is not None and HALF <= c <= RES[0] - HALF]
    cols = [c for r, c in found if c is not None and HALF <= c <= RES[0] - HALF]
    sensor = make_sensor(model.mi_scene, RES, REF_SPP, seed=3)
    ref, _ = render_image(model.mi_scene, integrator_dict("path"), sensor, REF_SPP, 3)
    write_images(ref, HERE / "path.exr")

    def profile(img):
        lum = img.mean(2)
        return np.mean([lum[r, c - HALF:c + HALF] for r, c in zip(rows, cols, strict=True)],
                       axis=0).tolist()

    out = {"scene": "room", "resolution": list(RES), "rows": [rows[0], rows[-1]],
           "corner_columns": [min(cols), max(cols)], "half_width": HALF,
           "reference_spp": REF_SPP, "elements": len(result.elements),
           "removed_elements": {}, "profiles": {"path": profile(ref)}, "corner_ratio": {}}

    def corner_ratio(prof):
        p = np.asarray(prof)
        near = p[HALF - 2:HALF + 3].mean()
        away = np.r_[p[HALF - 14:HALF - 7], p[HALF + 8:HALF + 15]].mean()
        return float(near / away)

    out["corner_ratio"]["path"] = corner_ratio(out["profiles"]["path"])
    for name, mp in SETTINGS.items():
        sol = Solution.from_result(result, display_meshes(result, mp), mp)  # in memory
        img = render_solution(model, sol, "preview", 8, RES)["image"]
        tag = name.split(" ")[0] + ("-" + name.split(" ")[-1] if "+" in name else "")
        write_images(img, HERE / f"preview-{tag}.exr")
        out["profiles"][name] = profile(img)
        out["corner_ratio"][name] = corner_ratio(out["profiles"][name])
        out["removed_elements"][name] = int(
            (~simple_point_mask(result.elements, mp.simple_points)).sum())
    write_json(out, HERE / "results.json")
    print(json.dumps(out["corner_ratio"], indent=1))


if __name__ == "__main__":
    main()
