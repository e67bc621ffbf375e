"""The hybrid's final gather (``gather=N``): analytic cases, the short-ray rule, brightness
against Mitsuba's ``path``, the parameters and the CLI's ``--gather`` and ``--time``.

Small solves (16-32 voxels, sphere radius 4) and tiny images (32-48 px) on the llvm variant;
every tolerance is stated next to the numbers it was set from.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

import mitsuba_discrad  # noqa: F401  (variant + plugin registration)
from mitsuba_discrad import SolutionError, load_scene
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.errors import ParameterError
from mitsuba_discrad.render.images import (
    DIRECT_LIGHT,
    GATHER_MIN_VOXELS,
    gather_cutoff,
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
    voxel_size,
)
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

SMALL = dict(sphere_radius=4)
UNIFORM = MeshParams(mesh="uniform", max_edge=2.0)


def _solution(model, resolution, mp=UNIFORM, **params):
    r = solve_scene(model, Params(resolution=resolution, **SMALL, **params))
    return Solution.from_result(r, display_meshes(r, mp), mp)


def _path(model, res, spp, seed=0):
    sensor = make_sensor(model.mi_scene, res, spp, seed)
    return render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, spp, seed)[0]


def _closed_box():
    """A closed cube (inward normals, rho 0.3/0.5/0.7 per channel) with a small light (0.2 m,
    radiance 20) under its ceiling; the camera inside looks at a corner."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    return load_scene({
        "type": "scene",
        "box": {"type": "cube", "flip_normals": True, "bsdf": {"type": "diffuse", "reflectance": {
            "type": "rgb", "value": [0.3, 0.5, 0.7]}}},
        "lamp": {"type": "rectangle", "to_world": T().translate([0, 0.9, 0]).rotate(
            [1, 0, 0], 90).scale(0.2), "emitter": {"type": "area", "radiance": {
                "type": "rgb", "value": 20.0}}},
        "sensor": {"type": "perspective", "fov": 70, "to_world": T().look_at(
            origin=[0.6, -0.3, 0.6], target=[-1, 0.2, -1], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": 32, "height": 32}}})


# --------------------------------------------------------------------------------------------
# analytic cases


def test_furnace_gather_both_modes():
    """Closed furnace (rho 0.5, Le 1): radiance 2 everywhere, gather 2 in both modes.
    Measured (16 voxels, 32x32, 16 spp): mean 1.9984 (radiosity), 1.9994 (render); pixel rms
    error 2.7e-3, 1.7e-2."""
    model = load_scene("furnace")
    sol = _solution(model, 16, MeshParams())
    for d in DIRECT_LIGHT:
        img = render_solution(model, sol, "discrad", 16, (32, 32), seed=1, direct=d,
                              gather=2)["image"]
        assert abs(img.mean() / 2.0 - 1) < 3e-3, (d, img.mean())
        assert np.sqrt(np.mean((img / 2.0 - 1) ** 2)) < 0.04, d


def test_open_plane_under_constant_environment():
    """A diffuse square (rho 0.5) alone under a constant environment of radiance 1: every
    point reflects 0.5; gather rays all leave the scene (the environment on a miss), so the
    gather adds nothing to the radiosity's direct part (``direct=radiosity``: the image without
    a gather, exactly; the solve's own quadrature of the sky gives 0.5034) and MIS-weighted sky
    to the emitter sample (``render``).  Measured (24 voxels, 32x32, 16 spp, gather 2): mean
    0.50345 (radiosity, = without a gather), 0.5000 (render)."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    model = load_scene({
        "type": "scene",
        "plane": {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": {
            "type": "rgb", "value": 0.5}}},
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}},
        "sensor": {"type": "perspective", "fov": 30, "to_world": T().look_at(
            origin=[0, 0, 3], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": 32, "height": 32}}})
    sol = _solution(model, 24)
    img = {d: render_solution(model, sol, "discrad", 16, (32, 32), seed=1, direct=d,
                              gather=2)["image"] for d in DIRECT_LIGHT}
    plain = render_solution(model, sol, "discrad", 16, (32, 32), seed=1)["image"]
    np.testing.assert_allclose(img["radiosity"], plain, rtol=1e-5)
    assert abs(img["radiosity"].mean() / 0.5 - 1) < 0.01
    assert abs(img["render"].mean() / 0.5 - 1) < 3e-3, img["render"].mean()


def test_short_ray_rule_takes_the_receivers_own_radiance():
    """In a closed box every gather ray hits; with the short-ray length above the box's size
    every one takes the receiver's own ``Lin_ind`` (x rho, the Lambertian weight), so with
    ``direct=radiosity`` the image is the no-gather image to float precision.  With the rule
    off (0) the gather looks the radiosity up where the rays land: a different, noisier image
    of the same brightness (measured: relative rms difference 0.025, means within 0.3%)."""
    model = _closed_box()
    sol = _solution(model, 16)
    res = (32, 32)
    plain = render_solution(model, sol, "discrad", 8, res, seed=2)["image"]
    every = render_solution(model, sol, "discrad", 8, res, seed=2, gather=2,
                            gather_min_distance=10.0)["image"]
    np.testing.assert_allclose(every, plain, rtol=2e-4, atol=1e-6)
    none = render_solution(model, sol, "discrad", 8, res, seed=2, gather=2,
                           gather_min_distance=0.0)["image"]
    diff = np.sqrt(np.mean((none - plain) ** 2)) / plain.mean()
    assert diff > 0.01, diff
    assert abs(none.mean() / plain.mean() - 1) < 0.02


def test_gather_min_distance_defaults_to_c_voxels(tmp_path):
    """``render_solution`` and the integrator given ``solution=DIR`` take ``c h`` (``c =
    GATHER_MIN_VOXELS``, ``h`` the solution's voxel size); without a solution the integrator
    needs it given."""
    import mitsuba as mi

    model = load_scene("cornell-box")
    sol = _solution(model, 16)
    h = voxel_size(sol)
    assert h == pytest.approx(sol.manifest["statistics"]["voxel_size"])
    assert gather_cutoff(sol) == pytest.approx(GATHER_MIN_VOXELS * h)
    d = sol.write(tmp_path / "sol")
    assert voxel_size(d) == pytest.approx(h)
    from mitsuba_discrad.solution.binding import substitute

    integ = mi.load_dict({"type": "discrad", "solution": str(d), "gather": 2})
    integ.bind(substitute(model, sol))
    assert integ.gather_min_distance == pytest.approx(GATHER_MIN_VOXELS * h)
    bare = mi.load_dict({"type": "discrad", "gather": 2})
    with pytest.raises(SolutionError, match="gather_min_distance"):
        bare.bind(substitute(model, sol))


# --------------------------------------------------------------------------------------------
# against path


def test_cornell_box_gather_brightness_like_path():
    """Cornell box at 32 voxels, 48x48: gather 2 at 32 spp against path at 2048 spp (seed 3).
    Measured: brightness 0.977 (radiosity), 0.979 (render), without a gather 0.980 and 0.980
    (the coarse solve is a little dark); path's own mean moves by 0.1% between seeds (512 spp,
    seed 9)."""
    model = load_scene("cornell-box")
    sol = _solution(model, 32)
    res = (48, 48)
    ref = _path(model, res, 2048, seed=3)
    for d in DIRECT_LIGHT:
        img = render_solution(model, sol, "discrad", 32, res, seed=1, direct=d,
                              gather=2)["image"]
        assert abs(img.mean() / ref.mean() - 1) < 0.025, (d, img.mean() / ref.mean())


# --------------------------------------------------------------------------------------------
# parameters and the CLI


def test_gather_parameters_are_checked():
    import mitsuba as mi

    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ParameterError, match="gather"):
            integrator_dict("discrad", gather=bad)
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(ParameterError, match="gather_min_distance"):
            integrator_dict("discrad", gather=1, gather_min_distance=bad)
    with pytest.raises(ParameterError, match="gather_glossy"):
        integrator_dict("discrad", gather_glossy="mirror")
    assert integrator_dict("path", gather=3) == {"type": "path", "max_depth": -1}
    assert integrator_dict("discrad", gather=3, gather_min_distance=0.01,
                           gather_glossy="diffuse") == {
        "type": "discrad", "gather": 3, "gather_min_distance": 0.01, "gather_glossy": "diffuse"}
    with pytest.raises(Exception, match="gather must be >= 0"):
        mi.load_dict({"type": "discrad", "gather": -2})
    with pytest.raises(Exception, match="gather_min_distance must be"):
        mi.load_dict({"type": "discrad", "gather": 1, "gather_min_distance": -1.0})
    with pytest.raises(Exception, match="gather_glossy='x' is not allowed"):
        mi.load_dict({"type": "discrad", "gather_glossy": "x"})
    s = str(mi.load_dict({"type": "discrad", "gather": 4, "gather_min_distance": 0.02}))
    assert "gather=4" in s and "gather_min_distance=0.02" in s


def test_old_solution_refuses_gather():
    model = load_scene("cornell-box")
    sol = _solution(model, 16)
    for m in sol.meshes:
        m.Lin_ind = m.Lin_ind_back = None
    with pytest.raises(ParameterError, match="gather > 0 needs the indirect") as ex:
        render_solution(model, sol, "discrad", 2, (16, 16), gather=1)
    assert ex.value.param == "gather"


@pytest.fixture(scope="module")
def sol_dir(tmp_path_factory):
    model = load_scene("cornell-box")
    return str(_solution(model, 16).write(tmp_path_factory.mktemp("gather") / "sol"))


@pytest.mark.parametrize("args, message", [
    (["--gather", "-1"], "--gather must be 'auto' or an integer >= 0"),
    (["--gather", "many"], "--gather must be 'auto' or an integer >= 0"),
    (["--gather", "2", "--integrator", "preview"], "--gather needs --integrator discrad"),
    (["--time", "0"], "--time must be a number of seconds > 0"),
    (["--time", "nan"], "--time must be a number of seconds > 0"),
    (["--time", "2", "--spp", "4"], "give --time or --spp, not both"),
])
def test_cli_bad_values_exit_2(sol_dir, tmp_path, args, message):
    res = CliRunner().invoke(main, ["render", "cornell-box", "--solution", sol_dir, "-o",
                                    str(tmp_path / "x.exr"), *args])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert lines == [f"error: {lines[0][7:]}"] and message in lines[0], res.output


def test_cli_gather_and_time_budget(sol_dir, tmp_path):
    """``--gather 2 --direct render --time 1.5`` at 32x32: the spp is chosen (reported in the
    JSON with the seconds per spp) and the time spent stays near the budget (measured 1.1-1.9 s
    on 2 busy cores; asserted below 3 s)."""
    res = CliRunner().invoke(main, ["render", "cornell-box", "--solution", sol_dir, "--res",
                                    "32x32", "--gather", "2", "--direct", "render", "--time",
                                    "1.5", "--json", "-o", str(tmp_path / "t.exr")])
    assert res.exit_code == 0, res.output
    o = json.loads(res.output.strip().splitlines()[-1])
    assert o["gather"] == 2 and o["direct"] == "render" and o["spp"] >= 1
    assert o["time_budget"]["seconds"] == 1.5 and o["time_budget"]["spent"] < 3.0
    assert o["time_budget"]["seconds_per_spp"] > 0 and "probe" in o["seconds"]


def test_compare_method_passes_render_direct_and_gather():
    """A discrad spec's ``render_direct`` and ``gather`` reach the integrator (the spec's
    ``direct`` is the solve's)."""
    from mitsuba_discrad.compare.methods import RENDER_KEYS, SOLVE_KEYS, run_spec

    assert not set(RENDER_KEYS) & set(SOLVE_KEYS)
    model = load_scene("cornell-box")
    spec = {"method": "discrad", "resolution": 12, "sphere_radius": 2.0, "spp": 2,
            "mesh": "uniform", "max_edge": 4.0, "render_direct": "render", "gather": 1}
    out = run_spec(model, spec, (16, 16))
    assert np.isfinite(out["image"]).all() and out["image"].mean() > 0
    spec["render_direct"] = "bogus"
    with pytest.raises(ParameterError, match="direct"):
        run_spec(model, spec, (16, 16))


def test_auto_gather_follows_the_indirect_share(monkeypatch):
    """``--gather auto``: ``round(4 s / (1 - s))`` rays in 1..4 from the indirect share ``s``
    of the solution's reflected light.  Measured ``s`` at resolution 16: Cornell box 0.49 (four
    rays), the plates 0.0 (all their light is direct: one ray)."""
    from mitsuba_discrad.render import gather_rule as G

    box = _solution(load_scene("cornell-box"), 16)
    assert 0.35 < G.indirect_share(box) < 0.65
    assert G.auto_gather(box) == 4
    plates = _solution(load_scene("plates"), 16)
    assert G.indirect_share(plates) < 0.05 and G.auto_gather(plates) == 1
    for s, n in ((0.0, 1), (0.1, 1), (0.3, 2), (0.4, 3), (0.5, 4), (0.95, 4), (1.0, 4)):
        monkeypatch.setattr(G, "indirect_share", lambda sol, s=s: s)
        assert G.auto_gather(box) == n, (s, n)


def test_sky_light_through_a_masks_holes(mi):
    """A floor under a canopy cut out by a ``mask`` (a checkerboard of opacity 0 and 1) under a
    constant sky: the gather rays and the emitter samples pass the holes by their null
    transmission (:func:`.common.intersect_past_null`, :func:`.common.visible_past_null`), as
    Mitsuba's path does by its null bounce.  Measured (resolution 24, 40x32, 256 spp against
    path 2048 spp): brightness 1.009 without a gather, 0.998 with one ray; 0.914 without a
    gather when both stopped at the mask."""
    T = mi.ScalarTransform4f
    opacity = {"type": "checkerboard", "color0": 0.0, "color1": 1.0,
               "to_uv": T().scale([6, 6, 1])}
    leaf = {"type": "twosided", "bsdf": {"type": "diffuse",
                                         "reflectance": {"type": "rgb", "value": [0.2, 0.5, 0.2]}}}
    scene = {"type": "scene",
             "sensor": {"type": "perspective", "fov": 50,
                        "to_world": T().look_at(origin=[0, 2.2, 2.6], target=[0, 0, 0],
                                                up=[0, 1, 0]),
                        "film": {"type": "hdrfilm", "width": 40, "height": 32}},
             "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.8, 0.9, 1.0]}},
             "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(2.0),
                       "bsdf": {"type": "diffuse"}},
             "canopy": {"type": "rectangle",
                        "to_world": T().translate([0, 0.6, 0]).rotate([1, 0, 0], 90).scale(0.9),
                        "bsdf": {"type": "mask", "opacity": opacity, "bsdf": leaf}}}
    model = load_scene(scene)
    sol = _solution(model, 24)
    ref = _path(model, None, 2048, seed=1)
    for g in (0, 1):
        img = render_solution(model, sol, "discrad", 256, None, direct="render", gather=g,
                              seed=3)["image"]
        assert abs(img.mean() / ref.mean() - 1) < 0.025, (g, img.mean() / ref.mean())
