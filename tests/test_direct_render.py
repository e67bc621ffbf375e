"""The hybrid's ``direct`` parameter: ``radiosity`` (the direct light from the solution's
``vertex_Lin``) against ``render`` (Mitsuba's emitter sampling + MIS with BSDF sampling per
hit, the solution's indirect ``vertex_LinInd`` for the diffuse lobe).

Small solves (16-24 voxels, sphere radius 4) and tiny images (32-48 px) on the llvm variant;
every tolerance is stated next to the numbers it was set from.
"""

import numpy as np
import pytest
from click.testing import CliRunner
from test_emitters import MEASURED, _emitter_scene, _has_plugin

import mitsuba_discrad  # noqa: F401  (variant + plugin registration)
from mitsuba_discrad import SolutionError, load_scene
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.compare.metrics import relmse
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.errors import ParameterError
from mitsuba_discrad.files import read_exr
from mitsuba_discrad.render.images import (
    DIRECT_LIGHT,
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
)
from mitsuba_discrad.solution.format import ATTR_LIN_IND, Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

SMALL = dict(sphere_radius=4)
UNIFORM = MeshParams(mesh="uniform", max_edge=2.0)


def _solution(model, resolution, mp=UNIFORM, **params):
    r = solve_scene(model, Params(resolution=resolution, **SMALL, **params))
    return r, Solution.from_result(r, display_meshes(r, mp), mp)


def _path(model, res, spp, seed=0):
    sensor = make_sensor(model.mi_scene, res, spp, seed)
    return render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, spp, seed)[0]


def _both(model, sol, spp, res, seed=1):
    return {d: render_solution(model, sol, "discrad", spp, res, seed=seed, direct=d)["image"]
            for d in DIRECT_LIGHT}


# --------------------------------------------------------------------------------------------
# the indirect incident radiance: solve, display meshes, files


def test_indirect_part_of_the_incident_radiance():
    """``Lin_ind = gather(L - E)``: ``Lin - H`` when shooting, ``Lin`` less the gathered
    emission and environment with ``direct="discrete"``; on the display meshes it is below
    ``Lin`` and, written and read back, the same (float32)."""
    model = load_scene("cornell-box")
    for direct in ("shoot", "discrete"):
        r = solve_scene(model, Params(resolution=16, direct=direct, **SMALL))
        T, E = r.transport, r.elements.E
        direct_part = r.H if direct == "shoot" else T.gather(E) + T.environment(r.L_env)
        np.testing.assert_allclose(r.Lin_ind, r.Lin - direct_part, rtol=1e-9, atol=1e-12)
        assert np.all(r.Lin_ind >= -1e-12) and r.Lin_ind.mean() < 0.7 * r.Lin.mean()
    meshes = display_meshes(r, UNIFORM)
    for m in meshes:
        assert m.Lin_ind.shape == m.Lin.shape and np.all(m.Lin_ind <= m.Lin + 1e-9)
        assert (m.Lin_ind_back is None) == (m.Lin_back is None)


def test_indirect_attributes_round_trip(tmp_path):
    model = load_scene("cornell-box")
    r, sol = _solution(model, 16)
    sol.write(tmp_path / "sol")
    back = Solution.read(tmp_path / "sol", scene=model)
    for a, b in zip(sol.meshes, back.meshes, strict=True):
        np.testing.assert_allclose(b.Lin_ind, a.Lin_ind.astype(np.float32), rtol=1e-6)


def test_old_solutions_read_but_refuse_direct_render(tmp_path):
    """A solution written without the indirect part (before ``direct=render``) still renders
    with ``direct=radiosity``; ``render`` is refused, by name, in the library, the CLI and the
    integrator given it in XML."""
    model = load_scene("cornell-box")
    r, sol = _solution(model, 16)
    for m in sol.meshes:
        m.Lin_ind = m.Lin_ind_back = None
    out = sol.write(tmp_path / "old")
    old = Solution.read(out, scene=model)
    assert all(m.Lin_ind is None for m in old.meshes)
    img = render_solution(model, old, "discrad", 2, (16, 16), direct="radiosity")["image"]
    assert np.isfinite(img).all() and img.mean() > 0
    with pytest.raises(ParameterError, match="direct render needs the indirect") as ex:
        render_solution(model, old, "discrad", 2, (16, 16), direct="render")
    assert ex.value.param == "direct"
    res = CliRunner().invoke(main, ["render", "cornell-box", "--solution", str(out), "--res",
                                    "16x16", "--spp", "2", "--direct", "render", "-o",
                                    str(tmp_path / "x.exr")])
    assert res.exit_code != 0 and "--direct render needs the indirect" in res.output
    from mitsuba_discrad.integrators.common import check_indirect

    from mitsuba_discrad.solution.binding import substitute

    scene = substitute(model, old)
    with pytest.raises(SolutionError, match=ATTR_LIN_IND):
        check_indirect(scene)


def test_direct_parameter_is_checked(tmp_path):
    import mitsuba as mi

    with pytest.raises(ParameterError, match="direct"):
        integrator_dict("discrad", direct="bogus")
    with pytest.raises(Exception, match="direct='bogus' is not allowed"):
        mi.load_dict({"type": "discrad", "direct": "bogus"})
    assert "direct='render'" in str(mi.load_dict({"type": "discrad", "direct": "render"}))
    assert integrator_dict("path", direct="render") == {"type": "path", "max_depth": -1}


def test_cli_direct_flag(tmp_path):
    model = load_scene("cornell-box")
    r, sol = _solution(model, 16)
    out = sol.write(tmp_path / "sol")
    means = {}
    for d in DIRECT_LIGHT:
        res = CliRunner().invoke(main, ["render", "cornell-box", "--solution", str(out), "--res",
                                        "24x24", "--spp", "16", "--direct", d, "-o",
                                        str(tmp_path / f"{d}.exr")])
        assert res.exit_code == 0, res.output
        means[d] = read_exr(tmp_path / f"{d}.exr").mean()
    assert abs(means["render"] / means["radiosity"] - 1) < 0.05, means
    res = CliRunner().invoke(main, ["render", "cornell-box", "--solution", str(out),
                                    "--direct", "bogus", "-o", str(tmp_path / "y.exr")])
    assert res.exit_code != 0 and "bogus" in res.output


# --------------------------------------------------------------------------------------------
# images


def test_furnace_both_modes():
    """Closed furnace (rho 0.5, Le 1): radiance Le / (1 - rho) = 2 everywhere in both modes.
    Measured (16 voxels, 32x32, 32 spp): mean 1.9985 (radiosity), 2.0005 (render); pixel rms
    error 0.3%, 1.5% (the emitter sampling's noise)."""
    model = load_scene("furnace")
    r, sol = _solution(model, 16, MeshParams())
    imgs = _both(model, sol, 32, (32, 32))
    for d, img in imgs.items():
        assert abs(img.mean() / 2.0 - 1) < 2e-3, (d, img.mean())
        assert np.sqrt(np.mean((img / 2.0 - 1) ** 2)) < 0.03, d


def test_cornell_box_render_mode_against_path():
    """Cornell box at 24 voxels (coarse: the radiosity's direct light is blurred at the
    shadows).  ``render`` is within 2% of path's brightness and its error is below
    ``radiosity``'s at equal spp, with noise and once it is blurred away (sigma 2 px).
    Measured (48x48, 64 spp, path 2048 spp; path's own mean moves by 0.5% between 512-spp
    seeds): brightness 1.018 (render), 1.016 (radiosity), path 64 spp 1.017; relMSE 7.8e-4
    against 1.0e-3 (path 64 spp: 2.9e-3); blurred 2.2e-4 against 2.9e-4 (path: 8.4e-5)."""
    from scipy.ndimage import gaussian_filter

    model = load_scene("cornell-box")
    r, sol = _solution(model, 24)
    res = (48, 48)
    imgs = _both(model, sol, 64, res)
    ref = _path(model, res, 2048, seed=3)

    def blur(x):
        return gaussian_filter(np.asarray(x, np.float64), sigma=(2, 2, 0))

    b = {d: relmse(blur(img), blur(ref)) for d, img in imgs.items()}
    e = {d: relmse(img, ref) for d, img in imgs.items()}
    ratio = imgs["render"].mean() / ref.mean()
    assert abs(ratio - 1) < 0.025, ratio
    assert e["render"] < 0.9 * e["radiosity"], e
    assert b["render"] < 0.9 * b["radiosity"], b


def _glossy_scene(res=32):
    """A rough-plastic plate (GGX alpha 0.08) under a small square light (0.1 m, facing down),
    a diffuse back wall, seen at an angle that puts the highlight in view."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    return {"type": "scene",
            "plate": {"type": "rectangle", "bsdf": {
                "type": "roughplastic", "distribution": "ggx", "alpha": 0.08,
                "diffuse_reflectance": {"type": "rgb", "value": [0.3, 0.3, 0.4]}}},
            "wall": {"type": "rectangle", "to_world": T().translate([0, 1, 1]).rotate(
                [1, 0, 0], 90), "bsdf": {"type": "diffuse", "reflectance": {
                    "type": "rgb", "value": [0.7, 0.6, 0.5]}}},
            "lamp": {"type": "rectangle", "to_world": T().translate([0, 0.4, 0.6]).rotate(
                [1, 0, 0], 180).scale(0.05), "bsdf": {"type": "diffuse", "reflectance": {
                    "type": "rgb", "value": 0.0}},
                     "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 200.0}}},
            "sensor": {"type": "perspective", "fov": 45, "to_world": T().look_at(
                origin=[0, -2.2, 1.0], target=[0, 0.2, 0.1], up=[0, 0, 1]),
                "film": {"type": "hdrfilm", "width": res, "height": res}}}


def test_glossy_plate_under_small_light():
    """The traced glossy lobe without light sampling meets the small lamp by chance
    (fireflies); ``render`` samples it.  Measured (20 voxels, 32x32, 16 spp, path 4096 spp
    reference): relMSE render 3.9e-4, radiosity 7.6e-2, path (16 spp) 1.8e-3."""
    model = load_scene(_glossy_scene())
    r, sol = _solution(model, 20)
    spp = 16
    imgs = _both(model, sol, spp, (32, 32))
    ref = _path(model, (32, 32), 4096, seed=5)
    path = _path(model, (32, 32), spp, seed=1)
    e = {d: relmse(img, ref) for d, img in imgs.items()}
    e["path"] = relmse(path, ref)
    assert e["render"] < 0.5 * e["radiosity"], e
    assert e["render"] < 0.7 * e["path"], e


#: render / path mean brightness per emitter type, measured with these settings: within 1%
#: (``direct=radiosity`` at 24 voxels: :data:`test_emitters.MEASURED`, 0.983-0.999); what is
#: left is the solution's indirect light at 16 voxels
RENDER_MEASURED = {"area": 0.991, "area-textured": 0.990, "point": 0.995, "spot-textured": 0.996,
                   "directional": 0.997, "projector": 0.997, "constant": 0.999, "envmap": 0.999,
                   "sunsky": 0.993}


@pytest.mark.parametrize("kind", list(MEASURED))
def test_every_emitter_type_in_render_mode(kind):
    """Mean brightness of ``direct=render`` against path, within 1.5% (the direct light is
    path's own estimate; measured at 16 voxels, hybrid 64 spp, path 1024 spp, 32x32: see
    :data:`RENDER_MEASURED`)."""
    if kind == "sunsky" and not _has_plugin("sunsky"):
        pytest.skip("this Mitsuba has no sunsky emitter")
    model = load_scene(_emitter_scene(kind))
    r, sol = _solution(model, 16)
    h = render_solution(model, sol, "discrad", 64, (32, 32), direct="render")["image"]
    p = _path(model, (32, 32), 1024)
    ratio = h.mean() / p.mean()
    assert np.isfinite(h).all() and abs(ratio - 1) < 0.015, ratio


def test_emitter_samples_stay_unbiased_and_lower_the_noise():
    """``emitter_samples=k``: k shadow rays per hit, MIS with the sample counts (Veach's
    multi-sample power heuristic).  On the glossy plate (both a diffuse and a traced glossy lobe
    take emitter samples), with and without a gather, the mean is the one of k = 1 (the same
    estimator's expectation) and the noise, measured against the hybrid's own 1024-spp image
    (k 1), drops a little (most of this image's noise is the traced highlight's and the edges').
    Measured (20 voxels, 32x32, 16 spp): mean / own 1.0023 (k 1), 1.0018 (k 4), 1.0044 (k 1,
    gather 2), 1.0013 (k 3, gather 2); noise relMSE 2.43e-4 (k 1) against 1.88e-4 (k 4).  (The
    double count of a wrong MIS weight shows as +21% on the Cornell box.)"""
    from mitsuba_discrad.solution.binding import substitute

    model = load_scene(_glossy_scene())
    r, sol = _solution(model, 20)
    scene = substitute(model, sol)

    def render(k, gather, spp, seed):
        integ = {"type": "discrad", "direct": "render", "emitter_samples": k, "gather": gather,
                 "gather_min_distance": 0.0}
        sensor = make_sensor(model.mi_scene, (32, 32), spp, seed)
        return render_image(scene, integ, sensor, spp, seed)[0]

    own = {g: render(1, g, 1024, 9) for g in (0, 2)}
    out = {}
    for k, g in ((1, 0), (4, 0), (1, 2), (3, 2)):
        img = render(k, g, 16, 1)
        out[(k, g)] = (float(img.mean() / own[g].mean()), relmse(img, own[g]))
    for key, (ratio, _) in out.items():
        assert abs(ratio - 1) < 0.01, (key, out)
    assert out[(4, 0)][1] < 0.9 * out[(1, 0)][1], out


def test_emitter_samples_are_checked(tmp_path):
    import mitsuba as mi

    for bad in (0, 17):
        with pytest.raises((ValueError, RuntimeError), match="emitter_samples"):
            mi.load_dict({"type": "discrad", "direct": "render", "emitter_samples": bad})


def test_sphere_lights_stay_analytic():
    """An emitting sphere keeps its own shape in the substituted scene (Mitsuba samples it by
    the solid angle of its visible cap; a display mesh only by area), carrying the solution's
    area-mean radiance as constant texture attributes; the hybrid's direct light is then as
    noisy as path's.  Measured (a wall 0.25 m from a 2 cm sphere light beside a diffuse
    ball, 16 voxels, 32x32, 16 spp, against each one's own 1024 spp): noise relMSE hybrid
    1.87e-3, path 2.23e-3 (with tessellated lights the hybrid's direct light was 4x path's
    noise on ``benchmarks/glossy_plates.py``)."""
    import mitsuba as mi

    from mitsuba_discrad.solution.binding import substitute
    from mitsuba_discrad.solution.format import ATTR_LIN

    T = mi.ScalarTransform4f
    d = {"type": "scene",
         "wall": {"type": "rectangle", "bsdf": {"type": "diffuse"}},
         "ball": {"type": "sphere", "center": [0.4, 0.3, 0.3], "radius": 0.2,
                  "bsdf": {"type": "diffuse"}},
         "lamp": {"type": "sphere", "center": [-0.2, 0, 0.25], "radius": 0.02,
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 500.0}}},
         "sensor": {"type": "perspective", "fov": 60, "to_world": T().look_at(
             origin=[0, -0.6, 1.6], target=[0, 0, 0], up=[0, 1, 0]),
             "film": {"type": "hdrfilm", "width": 32, "height": 32}}}
    model = load_scene(d)
    r, sol = _solution(model, 16)
    scene = substitute(model, sol)
    lamp = [sh for sh in scene.shapes() if sh.id() == "lamp"][0]
    assert lamp.class_name() == "Sphere" and lamp.has_attribute(ATTR_LIN)
    ball = [sh for sh in scene.shapes() if sh.id() == "ball"][0]
    assert ball.is_mesh()  # a diffuse sphere takes its display mesh (radiance per vertex)
    want = sol.mesh_by_id()["lamp"].Lin.mean(0)
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(-0.2, 0, 1.0), mi.Vector3f(0, 0, -1)))
    got = np.array(lamp.eval_attribute_3(ATTR_LIN, si)).ravel()
    assert np.allclose(got, want, rtol=0.2, atol=1e-6), (got, want)

    def noise(sc, integ):
        imgs = [render_image(sc, integ, make_sensor(model.mi_scene, (32, 32), spp, seed), spp,
                             seed)[0] for spp, seed in ((16, 1), (1024, 2))]
        return relmse(imgs[0], imgs[1])

    hyb = noise(scene, {"type": "discrad", "direct": "render"})
    path = noise(model.mi_scene, {"type": "path", "max_depth": -1})
    assert hyb < 1.3 * path, (hyb, path)
