"""Every light Mitsuba ships: area (textured too), point, spot (textured), directional, projector,
constant, envmap, sunsky; the environment along the discrete directions; unsupported ones.

The hybrid-vs-path tests solve a small scene per emitter type (a 2x2 floor and a box, 24 voxels,
sphere radius 4) and compare the mean brightness of a 32x32 image (hybrid 64 spp, path 1024 spp);
the tolerance is stated from the measured ratios (see :data:`MEASURED`).
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mitsuba_discrad import DiscradError, load_scene
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.errors import ParameterError
from mitsuba_discrad.render.images import make_sensor, render_image, render_solution
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.direct import direct_irradiance, environment_radiance
from mitsuba_discrad.solve.pipeline import Params, solve_scene


def _plane(rho=0.5):
    return {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb",
                                                                             "value": rho}}}


def test_point_light_inverse_square():
    """A point light of intensity I at height z over a diffuse plane: L = rho I cos^3 / (pi z^2);
    each element's value is its mean over the element (64 jittered origins)."""
    I, z, rho = 10.0, 0.5, 0.5
    scene = load_scene({"type": "scene", "floor": _plane(rho),
                        "lamp": {"type": "point", "position": [0, 0, z],
                                 "intensity": {"type": "rgb", "value": I}}})
    r = solve_scene(scene, Params(resolution=32, sphere_radius=3, direct_samples=64))
    els = r.elements
    x, y = els.p[:, 0], els.p[:, 1]
    exact = rho * I * (z / np.sqrt(x**2 + y**2 + z**2)) ** 3 / (np.pi * z**2)
    np.testing.assert_allclose(r.L[:, 0], exact, rtol=3e-2)  # centroid value vs element mean
    # the plane's mean against the integral of the exact field (fine midpoint rule)
    g = (np.arange(400) + 0.5) / 200 - 1
    X, Y = np.meshgrid(g, g)
    mean = np.mean(rho * I * (z / np.sqrt(X**2 + Y**2 + z**2)) ** 3 / (np.pi * z**2))
    assert abs(np.average(r.L[:, 0], weights=els.area) / mean - 1) < 2e-3


def test_spot_light_is_shot_too():
    import mitsuba as mi

    look = mi.ScalarTransform4f().look_at(origin=[0, 0, 1], target=[0, 0, 0], up=[0, 1, 0])
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "spot": {"type": "spot", "cutoff_angle": 20.0, "beam_width": 15.0,
                                 "intensity": {"type": "rgb", "value": 5.0}, "to_world": look}})
    r = solve_scene(scene, Params(resolution=32, sphere_radius=3, direct_samples=4))
    rad = np.hypot(r.elements.p[:, 0], r.elements.p[:, 1])
    inside, outside = r.L[rad < 0.2, 0], r.L[rad > 0.5, 0]
    assert inside.min() > 0.3 and outside.max() == 0.0  # cone: lit inside, dark outside


def test_constant_environment():
    """An open plane under a constant sky of radiance Le: L = rho Le."""
    scene = load_scene({"type": "scene", "floor": _plane(0.4),
                        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 2.0}}})
    for direct in ("shoot", "discrete"):
        r = solve_scene(scene, Params(resolution=16, sphere_radius=4, direct=direct,
                                      direct_samples=64))
        if direct == "discrete":  # every line that leaves the scene gathers the sky: exact
            np.testing.assert_allclose(r.L[:, 0], 0.8, rtol=1e-6)
            np.testing.assert_allclose(r.Lin, 2.0, rtol=1e-6)  # irradiance pi Le: Lin = Le
            assert r.transport.env_L is not None
        else:  # sampled (64 samples per element): unbiased, a few % noise per element
            assert abs(np.average(r.L[:, 0], weights=r.elements.area) / 0.8 - 1) < 0.01
            np.testing.assert_allclose(r.L[:, 0], 0.8, rtol=0.15)


def test_unsupported_emitter_is_named():
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "lamp": {"type": "rectangle", "emitter": {"type": "directionalarea"}}})
    with pytest.raises(DiscradError, match="'DirectionalArea' is not supported.*point, spot"):
        solve_scene(scene, Params(resolution=8, sphere_radius=2))


def test_point_light_needs_shooting():
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "lamp": {"type": "point", "position": [0, 0, 1]}})
    with pytest.raises(DiscradError, match="need direct shoot"):
        solve_scene(scene, Params(resolution=8, sphere_radius=2, direct="discrete"))


def test_direct_light_error_is_small_across_elements():
    """A spherical lamp (radius a, centre at height h) over a diffuse plane: every point of the
    plane sees the whole sphere, H = Le a^2 h / d^3 exactly.  At the default samples (256,
    a first pass of 64) the elements' relative errors against it (each element's box mean
    against its centroid's value) have an rms under 0.5% (measured 0.33%) and neighbouring
    elements differ by under 0.15% rms (measured 0.077%: each element's pattern is under its
    own digital shift; one shared rule: 0.041%)."""
    from mitsuba_discrad.solve.direct import direct_incident
    from mitsuba_discrad.voxels.voxelize import voxelize

    a, h, Le = 0.1, 0.5, 5.0
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "lamp": {"type": "sphere", "center": [0, 0, h], "radius": a,
                                 "emitter": {"type": "area",
                                             "radiance": {"type": "rgb", "value": Le}}}})
    els = voxelize(scene, 32)
    m = (els.shape == els.shape_ids.index("floor")) & (els.side == 0)
    H = direct_incident(scene.mi_scene, els, 256, shapes=[s.mi_shape for s in scene.shapes])
    p = els.p[m]
    exact = Le * a**2 * h / np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2 + (h - p[:, 2]) ** 2) ** 3
    e = H[m, 0] / exact - 1
    ij = els.ijk[m][:, :2]
    at = {tuple(k): i for i, k in enumerate(ij.tolist())}
    pairs = np.array([(i, at[(x + 1, y)]) for i, (x, y) in enumerate(ij.tolist())
                      if (x + 1, y) in at])
    assert len(pairs) > 900
    assert np.sqrt(np.mean(e**2)) < 0.005
    assert np.sqrt(np.mean((e[pairs[:, 0]] - e[pairs[:, 1]]) ** 2)) < 0.0015


def test_direct_light_is_unbiased_over_a_surface_near_its_lamp():
    """A disc lamp (radius 0.1, facing down) 2 cm over a plane: the mean of the direct light
    at 4096 random points of the plane against cosine-sampled rays that meet the lamp (2048
    per point), at 16 and 64 samples and two seeds, within 0.5%.  One quadrature rule shared
    by all points made its error a bias of the whole surface: measured +1.4 / +3.1 / +4.3 /
    -4.0% at 16 samples over four seeds, +1.1 / +1.2 / +1.2 / 0.0% at 64; each point (element)
    under its own digital shift of the pattern: at most 0.21% (the room's lampshade, 1 cm from
    its lamp, read +2.2% at 64 samples with one rule)."""
    import drjit as dr
    import mitsuba as mi

    from mitsuba_discrad.solve.direct import direct_irradiance

    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene", "floor": {"type": "rectangle", "to_world": T().scale(0.5)},
        "lamp": {"type": "disk",
                 "to_world": T().translate([0, 0, 0.02]).rotate([1, 0, 0], 180).scale(0.1),
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 5.0}}}})
    rng = np.random.default_rng(1)
    k, m = 1 << 12, 1 << 11
    P = np.c_[rng.uniform(-0.25, 0.25, (k, 2)), np.zeros(k)]
    N = np.tile([0.0, 0.0, 1.0], (k, 1))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(9, k * m)
    rep = np.repeat(P, m, 0)
    o = mi.Point3f(*(mi.Float(rep[:, c]) for c in range(3))) + mi.Vector3f(0, 0, 1e-6)
    hit = scene.ray_intersect(
        mi.Ray3f(o, mi.Vector3f(mi.warp.square_to_cosine_hemisphere(sampler.next_2d()))))
    Le = dr.select(hit.is_valid(), hit.emitter(scene).eval(hit), mi.Color3f(0.0))
    ref = float(np.mean(np.array(Le.x)))
    for samples in (16, 64):
        for seed in (0, 1):
            H = direct_irradiance(scene, P, N, samples, seed=seed, first=samples, offset=1e-6)
            assert abs(H[:, 0].mean() / ref - 1) < 0.005, (samples, seed)


# --------------------------------------------------------------------------------------------
# one small scene per emitter type, hybrid against path


def _diffuse(v):
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": v}}


def _checker(a, b, s=4):
    import mitsuba as mi

    return {"type": "checkerboard", "color0": {"type": "rgb", "value": a},
            "color1": {"type": "rgb", "value": b}, "to_uv": mi.ScalarTransform3f().scale([s, s])}


def _bitmap(img, **kw):
    import mitsuba as mi

    return {"type": "bitmap", "bitmap": mi.Bitmap(np.asarray(img, np.float32)),
            "filter_type": "nearest", **kw}


def _sky_bitmap():
    """A smooth sky, brighter at the zenith (Mitsuba's envmaps are Y-up: rotated to Z-up)."""
    th = (np.arange(16) + 0.5) / 16 * np.pi
    ph = (np.arange(32) + 0.5) / 32 * 2 * np.pi
    img = np.zeros((16, 32, 3))
    img[..., 0] = (1.0 + 0.5 * np.cos(th))[:, None] * (1 + 0.3 * np.cos(ph))[None, :]
    img[..., 1] = 0.8 * (1.0 + 0.5 * np.cos(th))[:, None]
    img[..., 2] = 0.6 + 0.4 * np.cos(th)[:, None] ** 2
    return img


def _lights(kind: str) -> dict:
    import mitsuba as mi

    T = mi.ScalarTransform4f
    down = T().translate([0, 0, 1.5]).rotate([1, 0, 0], 180).scale(0.4)
    aim = T().look_at(origin=[0.2, -0.6, 1.8], target=[0, 0, 0], up=[0, 0, 1])
    lamp_tex = np.ones((4, 4, 3))
    lamp_tex[::2, ::2] = lamp_tex[1::2, 1::2] = [10, 8, 6]
    return {
        "area": {"lamp": {"type": "rectangle", "to_world": down, "bsdf": _diffuse(0.0),
                          "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 5.0}}}},
        "area-textured": {"lamp": {"type": "rectangle", "to_world": down, "bsdf": _diffuse(0.0),
                                   "emitter": {"type": "area", "radiance": _bitmap(lamp_tex)}}},
        "point": {"lamp": {"type": "point", "position": [0.4, -0.4, 1.5],
                           "intensity": {"type": "rgb", "value": 3.0}}},
        "spot-textured": {"lamp": {"type": "spot", "to_world": aim, "cutoff_angle": 35,
                                   "beam_width": 25, "intensity": {"type": "rgb", "value": 8.0},
                                   "texture": _checker([1, 1, 1], [0.2, 0.4, 0.8])}},
        "directional": {"sun": {"type": "directional", "direction": [-0.3, 0.4, -1.0],
                                "irradiance": {"type": "rgb", "value": 2.0}}},
        "projector": {"lamp": {"type": "projector", "to_world": aim, "fov": 45, "scale": 6.0,
                               "irradiance": _checker([1, 1, 1], [0.1, 0.3, 0.9])}},
        "constant": {"sky": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}},
        "envmap": {"sky": {"type": "envmap", "bitmap": mi.Bitmap(_sky_bitmap().astype(np.float32)),
                           "to_world": T().rotate([1, 0, 0], 90)}},
        "sunsky": {"sky": {"type": "sunsky", "sun_direction": [0.3, -0.5, 0.8]}},
    }[kind]


def _emitter_scene(kind: str) -> dict:
    import mitsuba as mi

    T = mi.ScalarTransform4f
    return {"type": "scene",
            "floor": {"type": "rectangle", "bsdf": _diffuse([0.5, 0.5, 0.5])},
            "box": {"type": "cube", "to_world": T().translate([0.1, 0.1, 0.3]).scale(0.3),
                    "bsdf": _diffuse([0.7, 0.5, 0.3])},
            "sensor": {"type": "perspective", "fov": 50, "to_world": T().look_at(
                origin=[0, -2.6, 2.4], target=[0, 0, 0.1], up=[0, 0, 1]),
                "film": {"type": "hdrfilm", "width": 32, "height": 32}},
            **_lights(kind)}


def _has_plugin(name: str) -> bool:
    import mitsuba as mi

    try:
        mi.load_dict({"type": name})
    except Exception:
        return False
    return True


#: hybrid / path mean brightness measured with these settings (24 voxels, R 4, hybrid 64 spp,
#: path 1024 spp, 32x32; over path seeds 0-2 the ratios move by < 0.2%; at 16 voxels:
#: 0.967-0.999, the projector lowest): the hybrid is 0.1-1.7% dark, as on the Cornell box at
#: this resolution (0.993 at 32 voxels).
MEASURED = {"area": 0.991, "area-textured": 0.990, "point": 0.988, "spot-textured": 0.986,
            "directional": 0.990, "projector": 0.984, "constant": 0.999, "envmap": 0.998,
            "sunsky": 0.983}


@pytest.mark.parametrize("kind", list(MEASURED))
def test_hybrid_matches_path_per_emitter_type(kind):
    """Mean brightness of the hybrid against Mitsuba's path tracer, within 3% (measured
    :data:`MEASURED`; path's own noise at 1024 spp on 32x32 is ~0.2%)."""
    if kind == "sunsky" and not _has_plugin("sunsky"):
        pytest.skip("this Mitsuba has no sunsky emitter")
    model = load_scene(_emitter_scene(kind))
    r = solve_scene(model, Params(resolution=24, sphere_radius=4))
    mp = MeshParams(mesh="uniform", max_edge=2.0)
    sol = Solution.from_result(r, display_meshes(r, mp), mp)
    h = render_solution(model, sol, "discrad", 64, (32, 32))["image"]
    sensor = make_sensor(model.mi_scene, (32, 32), 1024, 0)
    p = render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, 1024, 0)[0]
    ratio = h.mean() / p.mean()
    assert abs(ratio - 1) < 0.03, ratio


def test_textured_spot_and_projector_keep_their_texture_transform():
    """A texture's ``to_uv`` is a 3x3 transform (it crashed the model: reshaped to 4x4)."""
    for kind, key in (("spot-textured", "texture.to_uv"), ("projector", "irradiance.to_uv")):
        m = load_scene(_emitter_scene(kind))
        (e,) = m.emitters
        assert e.params[key].shape == (3, 3) and e.params["to_world"].shape == (4, 4)
        assert e.delta and not e.infinite
        json.dumps(m.summary())


def test_envmap_texture_is_hashed_not_listed():
    """An envmap's texture goes into the scene hash by digest, into ``scene-info`` by shape."""
    import mitsuba as mi

    m = load_scene(_emitter_scene("envmap"))
    (e,) = m.emitters
    assert "data" not in e.params and e.digests["data"]["shape"][2] == 3
    assert e.infinite and not e.delta
    info = json.dumps(m.summary())
    assert len(info) < 4000
    other = _emitter_scene("envmap")
    other["sky"]["bitmap"] = mi.Bitmap((0.5 * _sky_bitmap()).astype(np.float32))
    assert load_scene(other).hash() != m.hash()
    assert load_scene(_emitter_scene("envmap")).hash() == m.hash()


def test_textured_area_light_direct_light_sees_its_texture():
    """A 2x2 lamp at height 0.05 over a floor, its radiance texture two halves (u < 1/2: 10,
    else 2): a point under the middle of each half sees almost only that half (the rest of the
    hemisphere: < 1% of the cosine weight), so its incident radiance is that half's Le."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    tex = np.array([[[10.0] * 3, [2.0] * 3]])
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "lamp": {"type": "rectangle", "bsdf": _diffuse(0.0),
                                 "to_world": T().translate([0, 0, 0.05]).rotate([1, 0, 0], 180),
                                 "emitter": {"type": "area", "radiance": _bitmap(tex)}}})
    p = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    n = np.array([[0.0, 0.0, 1.0]] * 2)
    H = direct_irradiance(scene.mi_scene, p, n, 256)
    np.testing.assert_allclose(H[:, 0], [10.0, 2.0], rtol=0.03)


def test_environment_radiance_is_mitsubas_miss():
    """``environment_radiance`` returns what a ray that leaves the scene gathers in Mitsuba."""
    import drjit as dr
    import mitsuba as mi

    rng = np.random.default_rng(1)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    for kind in ("envmap", "constant", "sunsky"):
        if kind == "sunsky" and not _has_plugin("sunsky"):
            continue
        sc = mi.load_dict({"type": "scene", **_lights(kind)})
        ray = mi.Ray3f(mi.Point3f(0, 0, 0), mi.Vector3f(*(d[:, c].astype(np.float32)
                                                          for c in range(3))))
        si = sc.ray_intersect(ray)
        v = si.emitter(sc).eval(si)
        dr.eval(v)
        ref = np.stack([np.broadcast_to(np.array(v[c]), len(d)) for c in range(3)], 1)
        np.testing.assert_allclose(environment_radiance(sc, d), ref, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("method", ["lines", "sphere"])
def test_discrete_lines_see_the_envmap(method):
    """An open plate under the envmap: the environment gathered along the discrete directions
    (``--direct discrete``) against Mitsuba's emitter sampling (``shoot``, 256 samples).
    Measured: discrete / shoot 1.007, 1.002, 1.004 (lines), 1.006, 1.001, 1.002 (sphere)."""
    scene = load_scene({"type": "scene", "floor": _plane(0.4), **_lights("envmap")})
    res = {}
    for direct in ("discrete", "shoot"):
        r = solve_scene(scene, Params(method=method, resolution=16, sphere_radius=4,
                                      direct=direct, direct_samples=256))
        res[direct] = np.average(r.Lin, axis=0, weights=r.elements.area)
        if direct == "discrete":
            assert r.transport.env_L is not None
            np.testing.assert_allclose(r.L, 0.4 * r.Lin, rtol=1e-5)  # open: no interreflection
    np.testing.assert_allclose(res["discrete"], res["shoot"], rtol=0.015)


def test_discrete_matches_path_under_environments():
    """With ``--direct discrete`` the environment reaches the box and floor along the discrete
    directions and bounces: hybrid against path, within 3% (measured at 16 voxels: constant
    0.997, envmap 0.997; the sky of sunsky alone, ``sun_scale`` 0: 0.980)."""
    for kind in ("constant", "envmap"):
        model = load_scene(_emitter_scene(kind))
        r = solve_scene(model, Params(resolution=16, sphere_radius=4, direct="discrete"))
        mp = MeshParams(mesh="uniform", max_edge=2.0)
        sol = Solution.from_result(r, display_meshes(r, mp), mp)
        h = render_solution(model, sol, "discrad", 32, (32, 32))["image"]
        sensor = make_sensor(model.mi_scene, (32, 32), 512, 0)
        p = render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, 512, 0)[0]
        assert abs(h.mean() / p.mean() - 1) < 0.03, (kind, h.mean() / p.mean())


@pytest.mark.parametrize("kind", ["point", "spot-textured", "directional", "projector", "sunsky"])
def test_delta_lights_need_shooting(kind):
    if kind == "sunsky" and not _has_plugin("sunsky"):
        pytest.skip("this Mitsuba has no sunsky emitter")
    scene = load_scene(_emitter_scene(kind))
    with pytest.raises(ParameterError, match="needs? direct shoot") as ex:
        solve_scene(scene, Params(resolution=8, sphere_radius=2, direct="discrete"))
    assert ex.value.param == "direct"


_XML = """<scene version="3.0.0">
  <shape type="rectangle"><bsdf type="diffuse"/></shape>
  {light}
</scene>"""


@pytest.mark.parametrize("light, fragment", [
    ('<emitter type="point"><point name="position" x="0" y="0" z="1"/></emitter>',
     "point lights need --direct shoot"),
    ('<emitter type="directional"><vector name="direction" x="0" y="0" z="-1"/></emitter>',
     "directional lights need --direct shoot"),
    ('<shape type="rectangle"><emitter type="directionalarea"/></shape>',
     "'DirectionalArea' is not supported"),
])
def test_cli_refuses_with_one_error_line(tmp_path, light, fragment):
    """Delta lights with ``--direct discrete``, an unsupported emitter: exit 2, one line."""
    xml = tmp_path / "scene.xml"
    xml.write_text(_XML.format(light=light))
    res = CliRunner().invoke(main, ["solve", str(xml), "-o", str(tmp_path / "s"), "--quiet",
                                    "--resolution", "8", "--sphere-radius", "2",
                                    "--direct", "discrete"])
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0], lines
