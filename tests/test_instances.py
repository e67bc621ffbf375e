"""Scenes built from ``shapegroup`` / ``instance``: expanded to world-space shapes for the solve
(one shape model per instance and group shape, id ``<instance>/<shape>``) and to real meshes in
the display, so that each instance has its own radiance.

Scene: a floor, one group (a cube and a sphere) placed twice, the second instance mirrored
(``scale x=-1``, det < 0) and under the lamp, the first off to the side (lit differently).
Measured (16 voxels, sphere radius 2, 32x32, hybrid 64 spp, path 512 spp): brightness ratio
hybrid / path 0.976; image halves (instance 1 left, 2 right) hybrid 0.0206 / 0.0406, path
0.0208 / 0.0419 (ratio of halves 1.97 against 2.01); the tolerance is 6%.
"""

import numpy as np
import pytest

import mitsuba_discrad  # noqa: F401  (variant + plugin registration)
from mitsuba_discrad import load_scene
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render.images import (
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
)
from mitsuba_discrad.solution import format as solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

SCENE = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 2.5, 4" target="0, 0.4, 0"
            up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="shapegroup" id="grp">
        <shape type="cube"><transform name="to_world"><scale value="0.3"/><translate y="0.3"/>
            </transform><bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.3, 0.3"/>
            </bsdf></shape>
        <shape type="sphere"><point name="center" x="0.1" y="0.8" z="0"/>
            <float name="radius" value="0.2"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.3"/></bsdf></shape>
    </shape>
    <shape type="instance" id="inst1"><ref id="grp"/>
        <transform name="to_world"><translate x="-0.9"/></transform></shape>
    <shape type="instance" id="inst2"><ref id="grp"/>
        <transform name="to_world"><scale x="-1"/><translate x="0.8"/></transform></shape>
    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/>
            <translate x="0.8" y="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    </shape>
</scene>
"""
TOLERANCE = 0.06


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    root = tmp_path_factory.mktemp("instances")
    xml = root / "instances.xml"
    xml.write_text(SCENE)
    model = load_scene(str(xml))
    result = solve_scene(model, Params(resolution=16, sphere_radius=2))
    mp = MeshParams()
    sol = solution.write(result, root / "sol", display_meshes(result, mp), mp)
    return model, sol if sol is not None else root / "sol"


def test_instances_expanded(solved):
    model, _ = solved
    ids = [s.id for s in model.shapes]
    assert ids == ["floor", "inst1/shape-0", "inst1/shape-1", "inst2/shape-0", "inst2/shape-1",
                   "lamp"]
    a, b = model.shape("inst1/shape-1"), model.shape("inst2/shape-1")
    # the sphere at x = 0.1 in the group: -0.8 in inst1, 0.7 in the mirrored inst2
    assert np.allclose(a.V.mean(0)[0], -0.8, atol=0.02)
    assert np.allclose(b.V.mean(0)[0], 0.7, atol=0.02)
    # front sides stay outside (mirrored winding flipped): normals point away from the centre
    for s in (a, b):
        c = s.V[s.F].mean(1)
        assert np.mean(np.sum((c - s.V.mean(0)) * s.N, 1) > 0) > 0.99
    assert a.mi_shape is b.mi_shape and a.instance is not b.instance


def test_instances_render_like_path(solved):
    model, sol = solved
    h = render_solution(model, sol, "discrad", spp=64, seed=1)["image"]
    p, _ = render_image(model.mi_scene, integrator_dict("path"),
                        make_sensor(model.mi_scene, None, 512, 3), 512, 3)
    assert h.shape == p.shape == (32, 32, 3)
    assert abs(h.mean() / p.mean() - 1) < TOLERANCE
    # per instance (left and right half of the image): their radiance differs as path's does
    hl, hr, pl, pr = h[:, :16].mean(), h[:, 16:].mean(), p[:, :16].mean(), p[:, 16:].mean()
    assert (hr - hl) * (pr - pl) > 0
    assert abs((hr / hl) / (pr / pl) - 1) < TOLERANCE
    assert abs(pr / pl - 1) > 0.1


def test_instance_radiance_per_instance(solved):
    """The instance under the lamp is brighter (in the solve) than the other."""
    model, sol = solved
    sol = solution.as_solution(sol, scene=model)
    meshes = sol.mesh_by_id()
    near, far = meshes["inst2/shape-0"].L.mean(), meshes["inst1/shape-0"].L.mean()
    assert near > 1.2 * far
