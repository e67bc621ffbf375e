"""Plastic: diffuse base from the radiosity (at the lobe's true albedo), coat traced."""

import numpy as np

from mitsuba_discrad import load_scene
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render.images import (
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
)
from mitsuba_discrad.scene.model import bundled_scenes
from mitsuba_discrad.solution import format as solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene


def test_plastic_cornell_box_matches_path_tracer(tmp_path, mi):
    """Floor, back and tall block in white smooth plastic: the hybrid's mean brightness within
    3% of Mitsuba's path tracer (32x32; 2048 spp reference); the radiosity takes the plastic's
    whole albedo (base under the coat, plus the coat), 0.75 for a 0.725 base."""
    src = bundled_scenes()["cornell-box"]
    text = src.read_text().replace('value="meshes/', f'value="{src.parent.as_posix()}/meshes/')
    plastic = ('<bsdf type="plastic" id="mat-plastic"><rgb name="diffuse_reflectance" '
               'value="0.725, 0.71, 0.68"/></bsdf>')
    text = text.replace('<bsdf type="diffuse" id="mat-white">', plastic
                        + '\n    <bsdf type="diffuse" id="mat-white">')
    for sid in ("floor", "back", "tall-block"):
        i = text.index(f'id="{sid}"')
        j = text.index('<ref id="mat-white"/>', i)
        text = text[:j] + '<ref id="mat-plastic"/>' + text[j + len('<ref id="mat-white"/>'):]
    xml = tmp_path / "plastic.xml"
    xml.write_text(text)
    model = load_scene(str(xml))
    back = model.shape("back")
    assert back.material == "plastic" and 0.7 < back.mean_rho()[0] < 0.8  # whole albedo
    r = solve_scene(model, Params(resolution=32, sphere_radius=4, direct_samples=16))
    sol = tmp_path / "sol"
    solution.write(r, sol, display_meshes(r, MeshParams()), MeshParams())
    hybrid = render_solution(model, sol, "discrad", 64, (32, 32))["image"]
    sensor = make_sensor(model.mi_scene, (32, 32), 2048, seed=5)
    path, _ = render_image(model.mi_scene, integrator_dict("path"), sensor, 2048, 5)
    ratio = hybrid.mean() / path.mean()
    assert abs(ratio - 1) < 0.03, ratio
    assert np.all(np.isfinite(hybrid))
