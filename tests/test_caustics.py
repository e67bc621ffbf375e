"""Caustics (solve/caustics.py): light through or off specular surfaces, shot as photons.

Analytic cases first (a mirror's image source, a window pane's Fresnel transmittance from
Mitsuba's own BSDF), then ``specular="off"`` against the previous pipeline, then the bundled
specular Cornell box against Mitsuba's path tracer.
"""

from __future__ import annotations

import numpy as np
import pytest

FLOOR = {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": 0.5},
         "to_world": None}


def _floor(mi, half=1.0):
    T = mi.ScalarTransform4f
    return dict(FLOOR, to_world=T().rotate([1, 0, 0], -90).scale(half))  # y = 0, normal +y


def _solve_parts(scene_dict, resolution=16):
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.voxels.voxelize import voxelize

    model = load_scene(scene_dict)
    els = voxelize(model, resolution)
    return model, els, [s.mi_shape for s in model.shapes]


def test_mirror_image_source(mi):
    """A point light under a ceiling mirror: the floor's caustic irradiance is the mirror
    image's, ``I cos / d^2`` from the image at y = 3 (mirror at y = 2, light at y = 1,
    reflectance 1).  2^20 photons, 3% of them meet the mirror: ~130 per floor element
    (9% noise); tolerance 2% on the floor's mean and 35% on any element (measured: 0.1% and
    25%)."""
    from mitsuba_discrad.solve.caustics import caustic_incident

    T = mi.ScalarTransform4f
    scene = {"type": "scene", "floor": _floor(mi),
             "mirror": {"type": "rectangle",
                        "to_world": T().translate([0, 2, 0]).rotate([1, 0, 0], 90).scale(0.6),
                        "bsdf": {"type": "conductor", "material": "none"}},
             "light": {"type": "point", "position": [0, 1, 0], "intensity": 10.0}}
    model, els, shapes = _solve_parts(scene)
    stats = {}
    H_c = caustic_incident(model.mi_scene, els, shapes, 1 << 20, seed=1, indirect=False,
                           stats=stats)
    floor = (els.shape == els.shape_ids.index("floor")) & (els.side == 0)
    p = els.p[floor]
    d2 = p[:, 0] ** 2 + 3.0**2 + p[:, 2] ** 2
    want = 10.0 * (3.0 / np.sqrt(d2)) / d2 / np.pi
    got = H_c[floor, 0]
    assert stats["lost"] == 0 and stats["deposited"] > 30000
    w = els.area[floor]
    assert np.average(got, weights=w) == pytest.approx(np.average(want, weights=w), rel=0.02)
    assert np.max(np.abs(got / want - 1)[w > 0.5 * w.max()]) < 0.35
    assert np.all(H_c[~floor] == 0)  # the mirror and the floor's back take nothing


def _thin_transmittance(mi, samples=1 << 16):
    """Mitsuba's thindielectric (ior 1.5) transmittance at normal incidence, by sampling it."""
    import drjit as dr

    bsdf = mi.load_dict({"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1.0})
    si = dr.zeros(mi.SurfaceInteraction3f, samples)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = mi.Vector3f(0, 0, 1)
    u = dr.linspace(mi.Float, 0, 1, samples, endpoint=False) + 0.5 / samples
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    bs, w = bsdf.sample(ctx, si, u, mi.Point2f(0.5, 0.5))
    through = mi.Frame3f.cos_theta(bs.wo) < 0
    return float(dr.mean(dr.select(through, w[0], 0.0))[0])


def test_window_pane_transmits_the_sun(mi):
    """A thindielectric pane over the floor under a directional light of irradiance 3: the
    floor's caustic irradiance is ``3 T`` (T from Mitsuba's BSDF, 0.923 at ior 1.5), and its
    direct light is 0 (the pane blocks shadow rays).  Tolerance 1.5% on the mean (measured
    0.1%), 20% per element (measured 14%); ``Lin`` measured 1.2-1.5% above ``3 T / pi``."""
    from mitsuba_discrad.solve.caustics import caustic_incident
    from mitsuba_discrad.solve.pipeline import Params, solve_scene

    T = mi.ScalarTransform4f
    scene = {"type": "scene", "floor": _floor(mi),
             "pane": {"type": "rectangle",
                      "to_world": T().translate([0, 1, 0]).rotate([1, 0, 0], 90).scale(1.5),
                      "bsdf": {"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1.0}},
             "sun": {"type": "directional", "direction": [0, -1, 0], "irradiance": 3.0}}
    t = _thin_transmittance(mi)
    assert 0.90 < t < 0.94
    model, els, shapes = _solve_parts(scene)
    H_c = caustic_incident(model.mi_scene, els, shapes, 1 << 19, seed=2, indirect=False)
    floor = (els.shape == els.shape_ids.index("floor")) & (els.side == 0)
    w = els.area[floor]
    want = 3.0 * t / np.pi
    assert np.average(H_c[floor, 0], weights=w) == pytest.approx(want, rel=0.015)
    assert np.max(np.abs(H_c[floor, 0] / want - 1)[w > 0.5 * w.max()]) < 0.2
    r = solve_scene(model, Params(resolution=16, sphere_radius=3, photons=1 << 17))
    fl = (r.elements.shape == r.elements.shape_ids.index("floor")) & (r.elements.side == 0)
    assert np.all(r.H[fl] < 1e-6)  # no direct light under the pane
    # Lin: the pane's light plus what the pane sends back of the floor's (R ~ 0.08): +2-4%
    lin = np.average(r.Lin[fl, 0], weights=r.elements.area[fl])
    assert want < lin < 1.06 * want
    assert r.summary()["caustics"]["photons"] == 1 << 17 and r.seconds["caustics"] > 0


def test_specular_off_is_the_previous_pipeline():
    """``specular="off"``: no photons, ``Lin`` is the old ``gather(L - E) + H`` to the bit and
    ``L`` the solve of ``D = rho H`` alone; a scene without delta or null surfaces gives the
    same numbers with ``on``.  ``L`` is compared to 1e-6: two identical solves in one process
    differ by up to 4e-9 (float32 ulps: the sweeps' parallel sums are not ordered)."""
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.solve.pipeline import Params, solve_scene
    from mitsuba_discrad.solve.sweeps import solve

    model = load_scene("cornell-box-specular")
    r = solve_scene(model, Params(resolution=16, sphere_radius=3, specular="off"))
    assert r.H_caustic is None and "caustics" not in r.seconds
    S = solve(r.transport, r.elements.rho, r.elements.E, tol=r.params.tol,
              max_iterations=r.params.max_iterations, D=r.elements.rho * r.H)
    np.testing.assert_allclose(S.L, r.L, rtol=1e-6, atol=1e-9)
    assert np.array_equal(r.Lin, r.transport.gather(r.L - r.elements.E) + r.H)
    plain = load_scene("cornell-box")
    on = solve_scene(plain, Params(resolution=16, sphere_radius=3))
    off = solve_scene(plain, Params(resolution=16, sphere_radius=3, specular="off"))
    assert on.H_caustic is None and on.caustic_stats is None and np.array_equal(on.H, off.H)
    np.testing.assert_allclose(on.L, off.L, rtol=1e-6, atol=1e-9)


def test_params_check():
    from mitsuba_discrad.errors import ParameterError
    from mitsuba_discrad.solve.pipeline import Params

    for bad in ({"specular": "yes"}, {"photons": -1}, {"photons": 1.5}):
        with pytest.raises(ParameterError):
            Params(**bad).check()


def test_specular_cornell_box_brightness(monkeypatch):
    """The hybrid (radiosity mode, 64 spp, 64x64) on the bundled specular Cornell box against
    a 256-spp path reference: photons alone (the specular links, where the transport has
    them, left out: the photons then carry ``L (D|S)* D S+ D`` too) within 2.5%; the default
    solve (links + emitter photons) brighter than ``specular="off"``, which is below 0.93
    (measured at 128 px, 1024 spp, resolution 48: 0.995 photons alone, 0.956 links + photons,
    0.904 off; here 0.946 links + photons)."""
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.compare.references import reference_image
    from mitsuba_discrad.compare.stability.common import hybrid
    from mitsuba_discrad.solve import pipeline
    from mitsuba_discrad.solve.pipeline import Params, solve_scene

    model = load_scene("cornell-box-specular")
    ref = reference_image(model, 256, (64, 64))["image"]

    def brightness(spec):
        r = solve_scene(model, Params(resolution=48, specular=spec))
        return float(np.mean(hybrid(model, r, (64, 64), 64)[0]) / np.mean(ref))

    off, both = brightness("off"), brightness("on")
    assert off < 0.93 and both > off + 0.02
    if hasattr(pipeline, "_specular_links"):
        monkeypatch.setattr(pipeline, "_specular_links", lambda model, els, T, *a, **k: T)
    assert brightness("on") == pytest.approx(1.0, abs=0.025)


WINDOW_ROOM = """<scene version="3.0.0">
    <bsdf type="twosided" id="plaster"><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/>
        </bsdf></bsdf>
    <!-- a closed room 3 x 2.4 x 3, a thin-glass window in the left wall, daylight outside -->
    <shape type="rectangle" id="floor"><transform name="to_world"><scale x="1.5" y="1.5"/>
        <rotate x="1" angle="-90"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="ceil"><transform name="to_world"><scale x="1.5" y="1.5"/>
        <rotate x="1" angle="90"/><translate y="2.4"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="back"><transform name="to_world"><scale x="1.5" y="1.2"/>
        <translate y="1.2" z="-1.5"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="right"><transform name="to_world"><scale x="1.5" y="1.2"/>
        <rotate y="1" angle="-90"/><translate x="1.5" y="1.2"/></transform><ref id="plaster"/>
        </shape>
    <shape type="rectangle" id="front"><transform name="to_world"><scale x="1.5" y="1.2"/>
        <rotate y="1" angle="180"/><translate y="1.2" z="1.5"/></transform><ref id="plaster"/>
        </shape>
    <shape type="rectangle" id="left-lo"><transform name="to_world"><scale x="1.5" y="0.45"/>
        <rotate y="1" angle="90"/><translate x="-1.5" y="0.45"/></transform><ref id="plaster"/>
        </shape>
    <shape type="rectangle" id="left-hi"><transform name="to_world"><scale x="1.5" y="0.35"/>
        <rotate y="1" angle="90"/><translate x="-1.5" y="2.05"/></transform><ref id="plaster"/>
        </shape>
    <shape type="rectangle" id="left-a"><transform name="to_world"><scale x="0.5" y="0.4"/>
        <rotate y="1" angle="90"/><translate x="-1.5" y="1.3" z="-1.0"/></transform>
        <ref id="plaster"/></shape>
    <shape type="rectangle" id="left-b"><transform name="to_world"><scale x="0.5" y="0.4"/>
        <rotate y="1" angle="90"/><translate x="-1.5" y="1.3" z="1.0"/></transform>
        <ref id="plaster"/></shape>
    <shape type="rectangle" id="glass"><transform name="to_world"><scale x="0.5" y="0.4"/>
        <rotate y="1" angle="90"/><translate x="-1.5" y="1.3"/></transform>
        <bsdf type="thindielectric"><float name="int_ior" value="1.5"/></bsdf></shape>
    <shape type="rectangle" id="sky"><transform name="to_world"><scale x="2" y="2"/>
        <rotate y="1" angle="90"/><translate x="-3" y="1.5"/></transform>
        <emitter type="area"><rgb name="radiance" value="6.5"/></emitter></shape>
</scene>"""


def test_window_room_caustic_is_a_density_over_the_disc(tmp_path):
    """A room lit only through a window pane (all its light is the pane's caustic and its
    bounces; after a scene written outside the project).  At 32 voxels its walls lie a sixth
    of a voxel past voxel faces: the slivers there (550 elements under 1% of a voxel face) hold
    no scan-conversion sample and get the token area of their edge samples, hundreds of times
    too small, while the photons land on their true area.  Per element (``H = Phi / (pi A)``)
    the largest read 1394x the median and the room's shapes came out +114% .. +257% against
    path; over the footprint disc (``F H``) 3.7x and -3.0% .. +1.4% (2^18 samples per shape,
    standard error at most 1.3%).  Tolerance 8% per shape, 10x the median."""
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.compare.stability.error_estimate import cached_shape_radiance
    from mitsuba_discrad.solve import quality as Q
    from mitsuba_discrad.solve.pipeline import Params, solve_scene

    path = tmp_path / "window.xml"
    path.write_text(WINDOW_ROOM)
    model = load_scene(str(path))
    r = solve_scene(model, Params(resolution=32, sphere_radius=4.0))
    els = r.elements
    h2 = els.grid.h ** 2
    assert np.sum(els.area < 1e-2 * h2) > 100  # the slivers are there
    ref = cached_shape_radiance(model, 1 << 18)
    got = Q.shape_means(r)
    room = [k for k in got if k not in ("glass", "sky")]
    for k in room:
        want = np.asarray(ref[k]["mean"])
        assert np.all(np.asarray(ref[k]["stderr"]) < 0.015 * want), k
        assert np.all(np.abs(got[k] / want - 1) < 0.08), (k, got[k] / want)
    # no element of the room reads far more caustic light than its surface does
    inside = np.isin(els.shape, [els.shape_ids.index(k) for k in room]) & (els.side == 0)
    assert r.H_caustic[inside].max() < 10 * np.median(r.H_caustic[inside & (r.H_caustic[:, 0] > 0)])


WINDOW_CAMERA = """<sensor type="perspective"><float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="1.2, 1.3, 1.3" target="-0.3, 0.8, -1" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="48"/><integer name="height" value="36"/>
            </film>
    </sensor>"""


def test_window_room_render_counts_the_pane_once(tmp_path):
    """``discrad render``'s defaults in the window room, from inside: the light through the
    pane is the solve's caustic photons' (``Lin_spec``); the render's shadow rays and gather
    rays stop at a pane with a delta lobe (``integrators/common.py`` ``see_through``) instead of
    passing it by its null transmission, which counted that light a second time.  Measured
    (112x84, 128 spp, against 8192-spp path): the room's pixels 1.33x path's brightness before,
    0.97x after (relMSE 0.074 -> 0.0049).  Here (48x36, 16 spp against 1024-spp path, 32
    voxels, the whole image): 1.10x before, 0.998x after; tolerance 5%."""
    from test_robustness import discrad, path_brightness

    from mitsuba_discrad.files import read_exr

    xml = tmp_path / "window.xml"
    xml.write_text(WINDOW_ROOM.replace("</scene>", WINDOW_CAMERA + "\n</scene>"))
    sol = tmp_path / "sol"
    p = discrad("solve", xml, "-o", sol, "--resolution", 32, "--sphere-radius", 4, "--quiet")
    assert p.returncode == 0, p.stderr[-2000:]
    p = discrad("render", xml, "--solution", sol, "-o", tmp_path / "img.exr", "--spp", 16)
    assert p.returncode == 0, p.stderr[-2000:]
    ratio = float(read_exr(tmp_path / "img.exr").mean()) / path_brightness(xml, None, 1024)
    assert abs(ratio - 1) < 0.05, ratio
