"""``principled``: the hybrid renders Mitsuba's own BSDF with its lobes apart (diffuse lobe from
the radiosity, specular/clearcoat/transmission traced), :mod:`mitsuba_discrad.scene.principled`.
"""

import warnings

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.compare.metrics import brightness_ratio, relmse
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render.images import (
    DEFAULT_DIRECT,
    DEFAULT_GATHER,
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
)
from mitsuba_discrad.scene.materials import albedo, splits_lobes
from mitsuba_discrad.scene.principled import split_principled
from mitsuba_discrad.solution import format as solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

PARAMS = [{"metallic": 0.6, "roughness": 0.35}, {"roughness": 0.4},
          {"clearcoat": 0.8, "sheen": 0.5, "sheen_tint": 0.5, "roughness": 0.3,
           "flatness": 0.4}, {"spec_trans": 0.5, "roughness": 0.3}]


def _directions(mi, dr, n=4096, seed=1):
    rng = np.random.default_rng(seed)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.dp_du, si.dp_dv = mi.Vector3f(1, 0, 0), mi.Vector3f(0, 1, 0)
    si.wi = mi.warp.square_to_cosine_hemisphere(mi.Point2f(*rng.random((2, n))))
    wo = mi.warp.square_to_cosine_hemisphere(mi.Point2f(*rng.random((2, n))))
    return si, wo


def _ctx(mi, mask):
    ctx = mi.BSDFContext()
    ctx.type_mask = int(mask)
    return ctx


@pytest.mark.parametrize("params", PARAMS)
def test_lobes_add_up_to_mitsubas_principled(mi, params):
    """Diffuse + glossy lobes = Mitsuba's whole BSDF (eval exactly, to 1e-6; the sampled
    albedos to the Monte Carlo noise, :func:`splits_lobes`), which Mitsuba's own principled
    fails (each part is the whole BSDF); a delta-only context gives nothing."""
    import drjit as dr

    P = mi.load_dict({"type": "principled", "base_color": {"type": "rgb",
                                                          "value": [0.8, 0.3, 0.1]}, **params})
    S = split_principled(P)
    F = mi.BSDFFlags
    si, wo = _directions(mi, dr)
    parts = np.array(S.eval(_ctx(mi, F.Diffuse), si, wo)) + \
        np.array(S.eval(_ctx(mi, F.Glossy), si, wo))
    np.testing.assert_allclose(parts, np.array(P.eval(mi.BSDFContext(), si, wo)), atol=1e-6)
    assert not splits_lobes(P) and splits_lobes(S)
    np.testing.assert_allclose(albedo(S), albedo(P), rtol=1e-6)
    assert np.all(albedo(S, "diffuse") < albedo(S))
    _, w = S.sample(_ctx(mi, F.Delta), si, mi.Float(0.5), mi.Point2f(0.3, 0.6))
    assert np.all(np.array(w) == 0)


def test_diffuse_lobe_is_principleds_own(mi):
    """With ``specular = 0`` (eta 1: no Fresnel reflection) Mitsuba's principled is its
    diffuse, retro-reflection, fake-subsurface and sheen terms alone away from the specular
    peak: the transcribed diffuse lobe equals it there (measured: exactly)."""
    import drjit as dr

    P = mi.load_dict({"type": "principled", "specular": 0.0, "roughness": 0.8,
                      "flatness": 0.5, "sheen": 0.7, "sheen_tint": 0.5,
                      "base_color": {"type": "rgb", "value": [0.8, 0.3, 0.1]}})
    S = split_principled(P)
    si, wo = _directions(mi, dr)
    far = np.array(dr.normalize(si.wi + wo).z) < 0.9
    full = np.array(P.eval(mi.BSDFContext(), si, wo))[:, far]
    d = np.array(S.eval(_ctx(mi, mi.BSDFFlags.Diffuse), si, wo))[:, far]
    np.testing.assert_allclose(d, full, atol=1e-6)
    assert full.max() > 0.1


XML = """<scene version="3.0.0">
<sensor type="perspective"><float name="fov" value="35"/>
 <transform name="to_world"><lookat origin="0, 1.6, 3.2" target="0, 0.35, 0" up="0, 1, 0"/>
 </transform><film type="hdrfilm"><integer name="width" value="40"/>
 <integer name="height" value="40"/><rfilter type="box"/></film></sensor>
<emitter type="directional"><vector name="direction" value="0.3, -1, -0.5"/>
 <rgb name="irradiance" value="3"/></emitter>
<emitter type="constant"><rgb name="radiance" value="0.3"/></emitter>
<shape type="rectangle" id="floor"><transform name="to_world"><rotate x="1" angle="-90"/>
 <scale value="3"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.4"/>
 </bsdf></shape>
<shape type="sphere" id="ball"><point name="center" value="0, 0.4, 0"/>
 <float name="radius" value="0.4"/><bsdf type="principled">
 <rgb name="base_color" value="0.8, 0.3, 0.1"/><float name="metallic" value="0.6"/>
 <float name="roughness" value="0.35"/></bsdf></shape>
</scene>"""


def test_metallic_principled_sphere_like_path(tmp_path, mi):
    """A metallic principled sphere (metallic 0.6, roughness 0.35) on a floor, sun + sky,
    40x40, solved at 16 voxels, rendered with ``discrad render``'s defaults at 32 spp against
    path at 2048 spp: no warning, brightness within 2% (measured 0.9998 against a 4096-spp
    reference; the old diffuse stand-in gave 1.0175) and relMSE below path's at 32 spp
    (measured 5.8e-3 against path's 1.0e-2; stand-in 3.0e-2)."""
    xml = tmp_path / "ball.xml"
    xml.write_text(XML)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = load_scene(str(xml))
    assert str(model.shape("ball").render_bsdf).startswith("SplitPrincipled")
    r = solve_scene(model, Params(resolution=16))
    sol = tmp_path / "sol"
    solution.write(r, sol, display_meshes(r, MeshParams()), MeshParams())
    h = render_solution(model, sol, "discrad", 32, (40, 40), direct=DEFAULT_DIRECT,
                        gather=DEFAULT_GATHER)["image"]
    sensor = make_sensor(model.mi_scene, (40, 40), 2048, seed=5)
    ref, _ = render_image(model.mi_scene, integrator_dict("path"), sensor, 2048, 5)
    p32, _ = render_image(model.mi_scene, integrator_dict("path"),
                          make_sensor(model.mi_scene, (40, 40), 32, seed=7), 32, 7)
    assert abs(brightness_ratio(h, ref) - 1) < 0.02, brightness_ratio(h, ref)
    assert relmse(h, ref) < min(relmse(p32, ref), 0.012), (relmse(h, ref), relmse(p32, ref))
