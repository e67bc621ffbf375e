"""The ``discrad`` (hybrid) and ``discrad_preview`` integrators, the binding of a solution to a
scene, and ``discrad flythrough``.

Small solves (24-32 voxels, sphere radius 4) and tiny images (32-64 px) on the llvm variant; the
tolerances are set from measured numbers, stated next to each.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mitsuba_discrad  # noqa: F401  (variant + plugin registration)
from mitsuba_discrad import SolutionError, load_scene
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render import flythrough as FT
from mitsuba_discrad.render.images import make_sensor, render_image, render_solution
from mitsuba_discrad.scene.model import resolve_scene
from mitsuba_discrad.solution import binding
from mitsuba_discrad.solution import format as solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

SMALL = dict(sphere_radius=4)


def _solve(scene, out, resolution, mesh_params, **scene_params):
    model = load_scene(scene, **scene_params)
    result = solve_scene(model, Params(resolution=resolution, **SMALL))
    solution.write(result, out, display_meshes(result, mesh_params), mesh_params)
    return model, out


@pytest.fixture(scope="module")
def cbox(tmp_path_factory):
    """Cornell box, 32 voxels, uniform display meshes: (SceneModel, solution dir)."""
    return _solve("cornell-box", tmp_path_factory.mktemp("sol") / "cbox", 32,
                  MeshParams(mesh="uniform", max_edge=4.0))


@pytest.fixture(scope="module")
def furnace(tmp_path_factory):
    """Furnace (rho 0.5, Le 1: L = 2 everywhere), the scene's own triangles ("original"), so
    that the solution can be attached to the XML scene's meshes."""
    return _solve("furnace", tmp_path_factory.mktemp("sol") / "furnace", 24,
                  MeshParams(mesh="original"))


@pytest.fixture(scope="module")
def specular(tmp_path_factory):
    return _solve("cornell-box-specular", tmp_path_factory.mktemp("sol") / "cbox-specular", 32,
                  MeshParams(mesh="uniform", max_edge=4.0))


def _path(model, res, spp, seed=0):
    sensor = make_sensor(model.mi_scene, res, spp, seed)
    return render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, spp, seed)[0]


def _furnace_xml(sol_dir, integrator="discrad", rho=0.5, res=32):
    """furnace.xml as a string (absolute mesh paths), rendered by a discrad integrator."""
    path = resolve_scene("furnace")
    text = path.read_text()
    text = text.replace('value="meshes/', f'value="{path.parent.as_posix()}/meshes/')
    start, end = text.index("<integrator"), text.index("</integrator>") + len("</integrator>")
    integ = (f'<integrator type="{integrator}">'
             f'<string name="solution" value="{Path(sol_dir).as_posix()}"/></integrator>')
    return text[:start] + integ + text[end:], {"rho": str(rho), "res": str(res), "spp": "4"}


# --------------------------------------------------------------------------------------------
# registration, parameters


def test_registered(mi):
    for name in ("discrad", "discrad_preview"):
        integ = mi.load_dict({"type": name})
        assert isinstance(integ, mi.SamplingIntegrator)
    assert "max_depth=8" in str(mi.load_dict({"type": "discrad"}))


@pytest.mark.parametrize("plugin, params, fragments", [
    ("discrad", {"foo": 1}, ["discrad integrator", "unknown parameter 'foo'",
                             "allowed: solution, max_depth, glossy, facets, facet_width, "
                             "hide_emitters"]),
    ("discrad", {"glossy": "foo"}, ["glossy='foo'", "allowed: trace, radiosity"]),
    ("discrad", {"max_depth": 0}, ["max_depth must be >= 1, got 0"]),
    ("discrad", {"facet_width": -1.0}, ["facet_width must be > 0"]),
    ("discrad_preview", {"max_depth": 3}, ["discrad_preview integrator",
                                           "unknown parameter 'max_depth'",
                                           "allowed: solution, facets, facet_width, "
                                           "hide_emitters"]),
])
def test_parameter_errors(mi, plugin, params, fragments):
    with pytest.raises(Exception) as info:
        mi.load_dict({"type": plugin, **params})
    msg = str(info.value)
    for f in fragments:
        assert f in msg, (f, msg)


# --------------------------------------------------------------------------------------------
# XML use and binding errors


@pytest.mark.parametrize("plugin", ["discrad", "discrad_preview"])
def test_xml_scene_with_solution(mi, furnace, plugin):
    _, sol = furnace
    text, params = _furnace_xml(sol, plugin)
    scene = mi.load_string(text, optimize=False, **params)
    img = np.array(mi.render(scene), dtype=np.float64)
    assert img.shape == (32, 32, 3)
    # exact answer 2.0; the 24-voxel solve's walls are within ~0.5%
    np.testing.assert_allclose(img.mean((0, 1)), 2.0, rtol=0.02)
    assert img.min() > 1.8


def test_attach_returns_the_bound_shapes(mi, furnace):
    _, sol = furnace
    scene = mi.load_file(str(resolve_scene("furnace")), optimize=False)
    assert binding.attach(scene, sol) == [f"wall-{i}" for i in range(6)]
    assert all(sh.has_attribute(binding.ATTR_LIN) for sh in scene.shapes())


def test_attach_other_scene_is_an_error(mi, furnace):
    _, sol = furnace
    scene = mi.load_file(str(resolve_scene("cornell-box")), optimize=False)
    with pytest.raises(SolutionError, match=r"shape 'floor' \(diffuse\) has no radiance in the "
                                            r"solution .*solutions cover: \['wall-0'"):
        binding.attach(scene, sol)


def test_attach_other_materials_is_an_error(mi, furnace):
    # same meshes, other reflectance: attach checks the scene hash once the meshes match
    _, sol = furnace
    scene = mi.load_file(str(resolve_scene("furnace")), optimize=False, rho=0.7)
    with pytest.raises(SolutionError, match="the meshes match but the materials or emitters "
                                            "differ"):
        binding.attach(scene, sol)
    assert not any(sh.has_attribute(binding.ATTR_LIN) for sh in scene.shapes())


def test_attach_other_mesh_is_an_error(mi, cbox):
    # a subdivided solution (uniform display meshes) cannot be attached to the XML's meshes
    # (`discrad render` substitutes them instead)
    _, sol = cbox
    scene = mi.load_file(str(resolve_scene("cornell-box")), optimize=False)
    with pytest.raises(SolutionError, match=r"shape 'floor': the solution's mesh \(\d+ "
                                            r"vertices\) is not the scene's \(4 vertices\)"):
        binding.attach(scene, sol)


@pytest.fixture(scope="module")
def cbox_original(tmp_path_factory):
    return _solve("cornell-box", tmp_path_factory.mktemp("sol") / "cbox-orig", 16,
                  MeshParams(mesh="original"))


def _attached_cbox(mi, sol, res=32, spp=16):
    scene = mi.load_file(str(resolve_scene("cornell-box")), optimize=False, res=res, spp=spp)
    bound = binding.attach(scene, sol)
    return scene, bound


def test_attach_original_meshes_cornell_box(mi, cbox_original):
    """mesh="original" keeps the scene's own vertices: the Cornell box's XML meshes take the
    solution, blocks included, and render as the substituted scene does (same seed: measured
    difference of the means 0.0; another seed moves them 0.4-5%): within 1%, as its sibling."""
    model, sol = cbox_original
    scene, bound = _attached_cbox(mi, sol)
    assert set(bound) == {s.id for s in model.shapes}
    img = np.array(mi.render(scene, integrator=mi.load_dict({"type": "discrad"})))
    ref = render_solution(model, sol, "discrad", 16, (32, 32))["image"]
    assert img.min() >= 0 and abs(img.mean() / ref.mean() - 1) < 0.01, (img.mean(), ref.mean())


# (convex OBJ quads keep Mitsuba's own fan triangles, so the XML scene and the solution
# interpolate the same vertex values over the same triangles)
def test_attached_render_equals_substituted_render(mi, cbox_original):
    model, sol = cbox_original
    scene, _ = _attached_cbox(mi, sol)
    img = np.array(mi.render(scene, integrator=mi.load_dict({"type": "discrad"})))
    ref = render_solution(model, sol, "discrad", 16, (32, 32))["image"]
    assert abs(img.mean() - ref.mean()) < 0.01 * ref.mean(), (img.mean(), ref.mean())


def test_xml_mismatch_fails_at_render(mi, furnace):
    _, sol = furnace
    path = resolve_scene("cornell-box")
    text = path.read_text().replace('value="meshes/', f'value="{path.parent.as_posix()}/meshes/')
    start, end = text.index("<integrator"), text.index("</integrator>") + len("</integrator>")
    text = (text[:start] + f'<integrator type="discrad"><string name="solution" '
            f'value="{Path(sol).as_posix()}"/></integrator>' + text[end:])
    scene = mi.load_string(text, optimize=False, res="16", spp="1")
    with pytest.raises(Exception) as info:
        mi.render(scene)
    # mi.render wraps it ("error while performing a custom differentiable operation"): the
    # SolutionError is the cause, printed in the traceback
    chain, e = [], info.value
    while e is not None:
        chain.append(e)
        e = e.__cause__ or e.__context__
    errors = [e for e in chain if isinstance(e, SolutionError)]
    assert errors and "shape 'floor' (diffuse) has no radiance in the solution" in str(errors[0])


def test_specular_shapes_keep_their_geometry(mi, specular, tmp_path):
    """Mirrors and glass need no radiance: substitute keeps the analytic spheres (not the
    flat-shaded tessellation), and attach skips them, so an XML scene with spheres binds."""
    model, sol = specular
    kinds = {s.id(): s.class_name() for s in binding.substitute(model, sol).shapes()}
    assert kinds["mirror-sphere"] == kinds["glass-sphere"] == "Sphere"
    assert kinds["floor"] == "Mesh"  # the display mesh, built in memory
    smodel, osol = _solve("cornell-box-specular", tmp_path / "orig", 16,
                          MeshParams(mesh="original"))
    path = resolve_scene("cornell-box-specular")
    text = path.read_text().replace('value="meshes/', f'value="{path.parent.as_posix()}/meshes/')
    start, end = text.index("<integrator"), text.index("</integrator>") + len("</integrator>")
    text = (text[:start] + f'<integrator type="discrad"><string name="solution" '
            f'value="{Path(osol).as_posix()}"/></integrator>' + text[end:])
    scene = mi.load_string(text, optimize=False, res="32", spp="16")
    xml = np.array(mi.render(scene), dtype=np.float64)
    # the same solution through `discrad render` (substituted meshes): the same picture
    ref = render_solution(smodel, osol, "discrad", 16, (32, 32))["image"]
    assert xml.mean() > 0.05
    assert abs(xml.mean() - ref.mean()) < 0.01 * ref.mean(), (xml.mean(), ref.mean())


def test_substitute_other_scene_is_an_error(furnace):
    _, sol = furnace
    with pytest.raises(SolutionError, match="computed for another scene"):
        binding.substitute(load_scene("cornell-box"), sol)
    # same geometry, other reflectance: the scene hash tells them apart
    with pytest.raises(SolutionError, match="computed for another scene"):
        binding.substitute(load_scene("furnace", rho=0.7), sol)
    # and the right one binds
    assert binding.substitute(load_scene("furnace"), sol) is not None


# --------------------------------------------------------------------------------------------
# facets


@pytest.mark.parametrize("kind", ["preview", "discrad"])
def test_facet_overlay(furnace, kind):
    """The furnace camera (centre, fov 90) sees exactly wall-5, two triangles: the facet lines
    are the image border and one diagonal; they are darker (0.02 + 0.3 L with L = 2)."""
    model, sol = furnace
    n = 64
    plain = render_solution(model, sol, kind, 4, (n, n))["image"]
    lined = render_solution(model, sol, kind, 4, (n, n), facets=True)["image"]
    changed = np.abs(lined - plain).max(-1) > 1e-3
    frac = changed.mean()
    # measured: 9.0% of the pixels (1 px lines: 4 borders + 1 diagonal of 64 px), mean of the
    # changed pixels 0.64 x the plain image's
    assert 0.04 < frac < 0.25, frac
    # darker wherever changed (pixels partly covered by a line are in between)
    assert (lined.mean(-1)[changed] < plain.mean(-1)[changed]).all()
    assert lined[changed].mean() < 0.7 * plain[changed].mean()
    i, j = np.nonzero(changed)
    near_edge = ((np.minimum(np.minimum(i, j), np.minimum(n - 1 - i, n - 1 - j)) <= 1)
                 | (np.abs(i - j) <= 1) | (np.abs(i + j - (n - 1)) <= 1))
    assert near_edge.mean() > 0.97, near_edge.mean()
    # the diagonal is drawn (not only the border)
    inner = np.minimum(np.minimum(i, j), np.minimum(n - 1 - i, n - 1 - j)) > 3
    assert inner.sum() > n // 2


def test_facet_width_follows_rendered_resolution(furnace):
    """Line width is in pixels of the image rendered (not of the scene's own 128 px sensor)."""
    model, sol = furnace
    fracs = []
    for n in (32, 128):
        plain = render_solution(model, sol, "preview", 4, (n, n))["image"]
        lined = render_solution(model, sol, "preview", 4, (n, n), facets=True)["image"]
        fracs.append((np.abs(lined - plain).max(-1) > 1e-3).mean())
    # about 5 lines of 1 px: the fraction scales like 1 / n (measured 0.169, 0.045)
    assert 2.5 < fracs[0] / fracs[1] < 6, fracs


def test_facet_width_parameter(mi, furnace):
    _, sol = furnace
    fracs = []
    for w in (1.0, 3.0):
        text, params = _furnace_xml(sol, "discrad_preview", res=64)
        text = text.replace('</integrator>', '<boolean name="facets" value="true"/>'
                            f'<float name="facet_width" value="{w}"/></integrator>')
        img = np.array(mi.render(mi.load_string(text, optimize=False, **params)))
        fracs.append((img.mean(-1) < 1.5).mean())
    assert fracs[1] > 2 * fracs[0], fracs


# --------------------------------------------------------------------------------------------
# against each other and against the path tracer


def test_preview_equals_hybrid_on_diffuse_scene(cbox):
    """On a purely diffuse scene the hybrid's diffuse weight is rho exactly, as the preview's:
    only pixel sampling could differ, and with the same spp and seed it does not (measured mean
    absolute difference 0.0, the images bit-identical; the preview with another seed differs by
    7%).  Allowed: float32 rounding, 1e-5 of the mean."""
    model, sol = cbox
    h = render_solution(model, sol, "discrad", 16, (48, 48))["image"]
    p = render_solution(model, sol, "preview", 16, (48, 48))["image"]
    rel = np.abs(h - p).mean() / p.mean()
    assert rel < 1e-5, rel


def test_hybrid_brightness_matches_path(cbox):
    """Mean image brightness on the Cornell box, hybrid (64 spp) vs path (256 spp), 32x32.

    Measured with this 32-voxel R=4 solve: ratio 0.993 (per channel 0.993, 0.994, 0.993) with
    path seed 0, 0.984-0.994 over seeds 0-2 (the path tracer's own noise at 256 spp on 32x32 is
    ~0.5% of the mean); at 48 voxels R=6 and 64x64, 0.9995.
    """
    model, sol = cbox
    h = render_solution(model, sol, "discrad", 64, (32, 32))["image"]
    p = _path(model, (32, 32), 256)
    ratio = h.reshape(-1, 3).mean(0) / p.reshape(-1, 3).mean(0)
    np.testing.assert_allclose(ratio, 1.0, atol=0.03)


def test_mirror_sphere_shows_reflections(specular):
    """cornell-box-specular: the mirror sphere is black in the preview (no diffuse part) and
    shows the room in the hybrid, close to the path tracer there.

    Mask: pixels where the preview is exactly 0 (the two spheres: every diffuse surface has some
    incident light) in the left half of the image (the mirror sphere, x = 0.39, is on the left;
    the glass sphere on the right), eroded by one pixel.  Measured at 64x64 (hybrid 64 spp, path
    1024 spp): median ratio hybrid / path 1.10, clipped (<= 1) mean ratio 1.01 (the whole image
    1.002); no pixel is black in the hybrid where the path tracer sees light.  Before the
    specular links and caustic photons (issue 15) the spheres were black to the radiosity and
    what the mirror reflects lacked their light: 0.80 and 0.76.
    """
    model, sol = specular
    n = 64
    q = render_solution(model, sol, "preview", 16, (n, n))["image"]
    h = render_solution(model, sol, "discrad", 64, (n, n))["image"]
    p = _path(model, (n, n), 1024)
    black = q.max(-1) == 0
    mask = black.copy()
    mask[:, n // 2:] = False
    m = mask.copy()
    m[1:-1, 1:-1] = (mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2]
                     & mask[1:-1, 2:])
    m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = False
    assert m.sum() > 60, m.sum()
    hh, pp = h[m].mean(-1), p[m].mean(-1)
    assert hh.mean() > 0.02 and (hh > 0).mean() > 0.8
    assert not ((hh == 0) & (pp > 0.05)).any()
    ratio = np.median(hh) / np.median(pp)
    assert 0.85 < ratio < 1.2, ratio
    clipped = np.minimum(hh, 1).mean() / np.minimum(pp, 1).mean()
    assert 0.92 < clipped < 1.08, clipped


# --------------------------------------------------------------------------------------------
# flythrough


def test_look_at_matches_mitsuba(mi):
    o, t, up = [0.278, 0.273, -0.8], [0.3, 0.2, 0.1], [0.0, 1.0, 0.0]
    want = np.array(mi.ScalarTransform4f().look_at(o, t, up).matrix).reshape(4, 4)
    np.testing.assert_allclose(FT.look_at(o, t, up), want, atol=1e-6)


def test_orbit_poses():
    M = FT.look_at([0.0, 1.0, -2.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0])
    c = np.array([0.0, 1.0, 0.0])
    poses = FT.orbit_poses(M, c, 4)
    assert len(poses) == 4
    np.testing.assert_allclose(poses[0], M, atol=1e-12)
    for P in poses:
        o = P[:3, 3]
        assert abs(np.linalg.norm(o - c) - 2.0) < 1e-12
        np.testing.assert_allclose(P[:3, 2], (c - o) / 2.0, atol=1e-12)  # looks at the centre
        np.testing.assert_allclose(P[:3, 1], [0, 1, 0], atol=1e-12)  # level
    np.testing.assert_allclose(poses[1][:3, 3], [-2.0, 1.0, 0.0], atol=1e-12)  # +90 deg about y
    np.testing.assert_allclose(poses[2][:3, 3], [0.0, 1.0, 2.0], atol=1e-12)
    closer = FT.orbit_poses(M, c, 4, distance=0.5)
    assert abs(np.linalg.norm(closer[3][:3, 3] - c) - 0.5) < 1e-12
    # a camera at the centre turns on the spot
    spin = FT.orbit_poses(FT.look_at(c, c + [0, 0, 1], [0, 1, 0]), c, 4)
    np.testing.assert_allclose(spin[1][:3, 3], c)
    np.testing.assert_allclose(spin[1][:3, 2], [1.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(mitsuba_discrad.DiscradError, match="^frames must be >= 1"):
        FT.orbit_poses(M, c, 0)


def test_flythrough_cli(cbox, tmp_path):
    _, sol = cbox
    out = tmp_path / "fly"
    r = CliRunner().invoke(main, ["flythrough", "cornell-box", "--solution", str(sol),
                                  "--frames", "3", "-o", str(out), "--res", "32x32", "--spp", "2",
                                  "--distance", "0.25", "--integrator", "discrad", "--json",
                                  "--quiet"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    assert info["frames"] == 3 and info["resolution"] == [32, 32]
    assert len(info["seconds_per_frame"]) == 3
    assert info["mean_seconds_per_frame"] == pytest.approx(np.mean(info["seconds_per_frame"]))
    assert abs(info["orbit"]["distance"] - 0.25) < 1e-6
    files = sorted(out.glob("frame_*.png"))
    assert [f.name for f in files] == ["frame_000.png", "frame_001.png", "frame_002.png"]
    imgs = [np.asarray(Image.open(f), dtype=np.float64) for f in files]
    assert all(im.shape == (32, 32, 3) and im.mean() > 5 for im in imgs)
    for a in range(3):
        for b in range(a + 1, 3):
            assert (np.abs(imgs[a] - imgs[b]).max(-1) > 8).mean() > 0.2, (a, b)


def test_flythrough_errors(cbox, furnace, tmp_path):
    _, sol = cbox
    r = CliRunner().invoke(main, ["flythrough", "cornell-box", "--solution", str(sol),
                                  "--frames", "0", "-o", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--frames must be >= 1" in r.stderr
    _, fsol = furnace
    r = CliRunner().invoke(main, ["flythrough", "cornell-box", "--solution", str(fsol),
                                  "--frames", "2", "-o", str(tmp_path / "y"), "--quiet"])
    assert r.exit_code == 2 and "computed for another scene" in r.stderr, r.output
