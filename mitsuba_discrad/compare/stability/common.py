"""Helpers shared by the stability items: a solve, the hybrid render of a fresh solve (bound in
memory, nothing written), path-traced images and cached references, PNG stills, AOVs."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def solve(model, **params):
    """``solve_scene(model, Params(**params))``."""
    from ...solve.pipeline import Params, solve_scene

    return solve_scene(model, Params(**params))


def hybrid(model, result, res, spp, mesh_params=None, seed=7):
    """Display meshes + the in-memory solution + the hybrid render; ``(image, seconds)``."""
    from ...display import meshes as display
    from ...render.images import render_solution
    from ...solution.format import Solution

    mp = mesh_params or display.MeshParams()
    t0 = time.perf_counter()
    meshes = display.display_meshes(result, mp)
    sol = Solution.from_result(result, meshes, mp)
    r = render_solution(model, sol, "discrad", spp, tuple(res), seed=seed)
    return r["image"], time.perf_counter() - t0


def path_image(model, res, spp, seed=11, integrator=None):
    """Mitsuba's ``path`` (unbounded depth; or ``integrator``) from the scene's first sensor:
    ``(image, seconds)``."""
    from ...render import images as R

    sensor = R.make_sensor(model.mi_scene, tuple(res), spp, seed)
    return R.render_image(model.mi_scene, integrator or R.integrator_dict("path"), sensor, spp,
                          seed)


def reference(model, res, spp):
    """The cached path-traced reference (:func:`..references.reference_image`)."""
    from ..references import reference_image

    return reference_image(model, spp, tuple(res))


def png(img, path: Path, exposure: float = 1.0) -> str:
    """Write a tone-mapped still; returns its file name."""
    from PIL import Image

    from ...render.images import tonemap

    Image.fromarray(tonemap(img, exposure)).save(path)
    return path.name


def aov(model, res, kind: str, spp: int = 4):
    """An AOV image (``geo_normal``, ``position``, ...) of the scene's first sensor."""
    img, _ = path_image(model, res, spp, 3, {"type": "aov", "aovs": f"a:{kind}"})
    return np.asarray(img)[..., :3]


def mean_rgb(x) -> float:
    """The mean over pixels and channels."""
    return float(np.mean(np.asarray(x)))
