"""Rendering with the scene's own sensor (perspective, thin lens, orthographic) and film.

``discrad render`` renders from the scene's first sensor as the scene has it; ``--res`` changes
only the film size.  The hybrid is compared with Mitsuba's path tracer from the same sensor at
the same size.  Small scene (a box on a floor under an area lamp), 16 voxels, 24x32 px.
Measured (16 voxels, sphere radius 2, hybrid 64 spp, path 512 spp): brightness ratio hybrid /
path 0.998 (orthographic, 32x24), 1.000 (orthographic, 48x40), 0.971 / 0.967 (thin lens);
the tolerance is 6%.
"""

import numpy as np
import pytest
from click.testing import CliRunner

import mitsuba_discrad  # noqa: F401  (variant + plugin registration)
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.compare.references import camera_digest
from mitsuba_discrad.files import read_exr
from mitsuba_discrad.render import flythrough as FT
from mitsuba_discrad.render.images import integrator_dict, make_sensor, render_image

SCENE = """<scene version="3.0.0">
    <sensor type="{sensor}">{extra}
        <transform name="to_world">{scale}<lookat origin="0, 3, 3" target="0, 0.4, 0"
            up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world"><scale value="0.4"/><translate y="0.4"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.3, 0.3"/></bsdf>
    </shape>
    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/>
            <translate y="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    </shape>
</scene>
"""
SENSORS = {
    "orthographic": dict(extra="", scale='<scale x="2" y="2"/>'),
    "thinlens": dict(extra='<float name="fov" value="40"/><float name="aperture_radius" '
                           'value="0.05"/><float name="focus_distance" value="4"/>', scale=""),
    "perspective": dict(extra='<float name="fov" value="40"/>', scale=""),
}
TOLERANCE = 0.06


def _write(tmp_path, kind: str):
    path = tmp_path / f"{kind}.xml"
    path.write_text(SCENE.format(sensor=kind, **SENSORS[kind]))
    return path


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """``{kind: (scene path, solution dir)}`` for the orthographic and thin-lens scenes."""
    root = tmp_path_factory.mktemp("sensors")
    out = {}
    for kind in ("orthographic", "thinlens"):
        xml = _write(root, kind)
        sol = root / f"sol-{kind}"
        r = CliRunner().invoke(main, ["solve", str(xml), "-o", str(sol), "--resolution", "16",
                                      "--sphere-radius", "2"])
        assert r.exit_code == 0, r.output
        out[kind] = (xml, sol)
    return out


@pytest.mark.parametrize("kind", ["orthographic", "thinlens"])
@pytest.mark.parametrize("res", [None, (48, 40)])
def test_render_own_sensor(solved, tmp_path, kind, res):
    """``discrad render`` of an orthographic / thin-lens scene, with and without ``--res``:
    the image has the film's (or ``--res``'s) size and path's brightness."""
    import mitsuba as mi

    xml, sol = solved[kind]
    out = tmp_path / "img.exr"
    args = ["render", str(xml), "--solution", str(sol), "-o", str(out), "--spp", "64"]
    if res is not None:
        args += ["--res", f"{res[0]}x{res[1]}"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    img = read_exr(out)
    w, h = res or (32, 24)
    assert img.shape[:2] == (h, w)
    scene = mi.load_file(str(xml), optimize=False)
    path, _ = render_image(scene, integrator_dict("path"), make_sensor(scene, res, 512, 3),
                           512, 3)
    assert path.shape == img.shape
    assert abs(img.mean() / path.mean() - 1) < TOLERANCE
    # the scene's own sensor is not changed by a render at another size
    assert tuple(scene.sensors()[0].film().size()) == (32, 24)


def test_make_sensor_keeps_type_and_parameters(tmp_path):
    import mitsuba as mi

    scene = mi.load_file(str(_write(tmp_path, "thinlens")))
    own = scene.sensors()[0]
    s = make_sensor(scene, (20, 10))
    assert s is not own and s.class_name() == "ThinLensCamera"
    p, q = mi.traverse(own), mi.traverse(s)
    for key in ("x_fov", "aperture_radius", "focus_distance", "near_clip", "far_clip"):
        assert np.allclose(np.array(p[key]), np.array(q[key])), key
    assert tuple(s.film().size()) == (20, 10) and tuple(own.film().size()) == (32, 24)
    assert s.film().rfilter().class_name() == "BoxFilter"


def test_camera_digest_sees_sensor_type(tmp_path):
    """The reference cache key changes when only the sensor type changes."""
    import mitsuba as mi

    digests = {k: camera_digest(mi.load_file(str(_write(tmp_path, k)))) for k in SENSORS}
    assert len(set(digests.values())) == 3
    again = camera_digest(mi.load_file(str(_write(tmp_path, "orthographic"))))
    assert again == digests["orthographic"]


def test_orthographic_orbit_keeps_extent(tmp_path):
    """An orthographic camera's orbit poses carry its to_world scale (its extent)."""
    import mitsuba as mi

    scene = mi.load_file(str(_write(tmp_path, "orthographic")))
    M = np.array(scene.sensors()[0].world_transform().matrix, np.float64).reshape(4, 4)
    S = FT.camera_scale(M)
    assert np.allclose(np.abs(np.diag(S)[:2]), 2.0)
    # the camera looks at (0, 0.4, 0): an orbit about it starts at the camera's own pose
    pose = FT.orbit_poses(M, np.array([0.0, 0.4, 0.0]), 4)[0] @ S
    assert np.allclose(pose, M, atol=1e-5)
    s = FT.make_sensor_at(scene, FT.orbit_poses(M, np.zeros(3), 4)[1] @ S, (16, 12))
    assert s.class_name() == "OrthographicCamera"
    T = np.array(s.world_transform().matrix).reshape(4, 4)
    assert np.allclose(np.linalg.norm(T[:3, :3], axis=0), [2, 2, 1], atol=1e-5)


def test_orthographic_facets(solved, tmp_path):
    """Facet lines show with an orthographic camera (its footprint is a width, not an angle)."""
    xml, sol = solved["orthographic"]
    imgs = []
    for extra in ([], ["--facets"]):
        out = tmp_path / f"f{len(extra)}.exr"
        r = CliRunner().invoke(main, ["render", str(xml), "--solution", str(sol), "-o",
                                      str(out), "--spp", "4", "--integrator", "preview", *extra])
        assert r.exit_code == 0, r.output
        imgs.append(read_exr(out))
    assert np.mean(np.abs(imgs[0] - imgs[1]).max(2) > 1e-3) > 0.05
