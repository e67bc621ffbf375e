"""Light sources other than area lights: point, spot, constant environment; unsupported ones."""

import numpy as np
import pytest

from mitsuba_discrad import DiscradError, load_scene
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
        else:  # sampled (64 samples per element): unbiased, a few % noise per element
            assert abs(np.average(r.L[:, 0], weights=r.elements.area) / 0.8 - 1) < 0.01
            np.testing.assert_allclose(r.L[:, 0], 0.8, rtol=0.15)


def test_unsupported_emitter_is_named():
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "sun": {"type": "directional", "direction": [0, 0, -1]}})
    with pytest.raises(DiscradError, match="'DirectionalEmitter' is not supported.*point, spot"):
        solve_scene(scene, Params(resolution=8, sphere_radius=2))


def test_point_light_needs_shooting():
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "lamp": {"type": "point", "position": [0, 0, 1]}})
    with pytest.raises(DiscradError, match="need direct shoot"):
        solve_scene(scene, Params(resolution=8, sphere_radius=2, direct="discrete"))


def test_direct_light_error_is_smooth_across_elements():
    """A spherical lamp (radius a, centre at height h) over a diffuse plane: every point of the
    plane sees the whole sphere, H = Le a^2 h / d^3 exactly.  All elements share one set of
    sample points, so the estimate's error is a smooth function of the receiver: neighbouring
    elements' relative errors differ by < 0.3% (independent samples per element: 2.0%), and
    their rms is < 1.2% (independent: 1.5%) at 16 samples per element."""
    from mitsuba_discrad.solve.direct import direct_incident
    from mitsuba_discrad.voxels.voxelize import voxelize

    a, h, Le = 0.1, 0.5, 5.0
    scene = load_scene({"type": "scene", "floor": _plane(),
                        "lamp": {"type": "sphere", "center": [0, 0, h], "radius": a,
                                 "emitter": {"type": "area",
                                             "radiance": {"type": "rgb", "value": Le}}}})
    els = voxelize(scene, 32)
    m = (els.shape == els.shape_ids.index("floor")) & (els.side == 0)
    H = direct_incident(scene.mi_scene, els, 16, shapes=[s.mi_shape for s in scene.shapes])
    p = els.p[m]
    exact = Le * a**2 * h / np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2 + (h - p[:, 2]) ** 2) ** 3
    e = H[m, 0] / exact - 1
    ij = els.ijk[m][:, :2]
    at = {tuple(k): i for i, k in enumerate(ij.tolist())}
    pairs = np.array([(i, at[(x + 1, y)]) for i, (x, y) in enumerate(ij.tolist())
                      if (x + 1, y) in at])
    assert len(pairs) > 900
    assert np.sqrt(np.mean(e**2)) < 0.012
    assert np.sqrt(np.mean((e[pairs[:, 0]] - e[pairs[:, 1]]) ** 2)) < 0.003
