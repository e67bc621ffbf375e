"""mitsuba_discrad.scene: importing Mitsuba scenes as world-space arrays (SceneModel).

Every bundled scene is checked against values computed here independently (published Cornell
box vertex numbers, the thin wall's dimensions as a function of its thickness, analytic areas),
analytic shapes against their exact polygonal areas and Mitsuba's own normals, and every bad
input against a SceneError with a clear message.
"""

import json
import math
from itertools import pairwise

import numpy as np
import pytest

import mitsuba_discrad
from mitsuba_discrad import SceneError, load_scene

SCENES = {
    "cornell-box": ["floor", "ceiling", "back", "red-wall", "green-wall", "short-block",
                    "tall-block", "light"],
    "cornell-box-specular": ["floor", "ceiling", "back", "red-wall", "green-wall",
                             "mirror-sphere", "glass-sphere", "light"],
    "furnace": [f"wall-{i}" for i in range(6)],
    "plates": ["emitter", "receiver"],
    "plates-perpendicular": ["emitter", "receiver"],
    "thin-wall": ["wall", "lit-room", "light", "dark-room", "dark-floor"],
    "room": ["floor", "ceiling", "wall-0", "wall-1", "wall-2", "wall-3", "table-top",
             "table-leg-0", "table-leg-1", "table-leg-2", "table-leg-3", "lampshade", "lamp"],
}

# ---- Cornell box, published data (mm), Cornell University Program of Computer Graphics ----
CBOX_QUADS_MM = {
    "floor": [(552.8, 0, 0), (0, 0, 0), (0, 0, 559.2), (549.6, 0, 559.2)],
    "ceiling": [(556, 548.8, 0), (556, 548.8, 559.2), (0, 548.8, 559.2), (0, 548.8, 0)],
    "back": [(549.6, 0, 559.2), (0, 0, 559.2), (0, 548.8, 559.2), (556, 548.8, 559.2)],
    "green-wall": [(0, 0, 559.2), (0, 0, 0), (0, 548.8, 0), (0, 548.8, 559.2)],
    "red-wall": [(552.8, 0, 0), (549.6, 0, 559.2), (556, 548.8, 559.2), (556, 548.8, 0)],
    # published at y = 548.8; the scene lowers it by 1 mm (see scenes/README.md)
    "light": [(343, 547.8, 227), (343, 547.8, 332), (213, 547.8, 332), (213, 547.8, 227)],
}
# blocks: the published top face (x, z) and height; the sides are vertical
CBOX_BLOCKS_MM = {
    "short-block": ([(130, 65), (82, 225), (240, 272), (290, 114)], 165.0),
    "tall-block": ([(423, 247), (265, 296), (314, 456), (472, 406)], 330.0),
}
CBOX_CENTRE = np.array([0.278, 0.2744, 0.2796])


def _fan_area(quad):
    """Area of a quad fanned from its first vertex (as Mitsuba's OBJ loader triangulates)."""
    q = np.asarray(quad, float)
    return 0.5 * (np.linalg.norm(np.cross(q[1] - q[0], q[2] - q[0]))
                  + np.linalg.norm(np.cross(q[2] - q[0], q[3] - q[0])))


def _shoelace(pts):
    p = np.asarray(pts, float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _block_area_mm2(top, h):
    top = np.asarray(top, float)
    perimeter = np.linalg.norm(top - np.roll(top, -1, axis=0), axis=1).sum()
    return 2 * _shoelace(top) + perimeter * h


def _centroids(s):
    return s.V[s.F].mean(axis=1)


@pytest.fixture(scope="module")
def scenes():
    return {name: load_scene(name) for name in SCENES}


# --------------------------------------------------------------------------------------------
# bundled scenes


@pytest.mark.parametrize("name", sorted(SCENES))
def test_bundled_scene_ids_and_arrays(scenes, name):
    m = scenes[name]
    assert [s.id for s in m.shapes] == SCENES[name]
    assert m.source.endswith(f"{name}.xml")
    assert m.emitters == []  # only area emitters in the bundled scenes
    assert any(s.emitting for s in m.shapes)
    for s in m.shapes:
        assert s.V.dtype == np.float64 and s.V.shape[1] == 3
        assert s.F.dtype == np.int64 and s.F.shape[1] == 3
        assert s.F.min() >= 0 and s.F.max() < len(s.V)
        assert s.N.shape == s.F.shape and s.face_area.shape == (len(s.F),)
        np.testing.assert_allclose(np.linalg.norm(s.N, axis=1), 1.0, atol=1e-12)
        assert np.all(s.face_area > 0)
        assert s.rho.shape == (len(s.F), 3) and s.Le.shape == (len(s.F), 3)
        assert np.all((s.rho >= 0) & (s.rho < 1))
    V = np.concatenate([s.V for s in m.shapes])
    np.testing.assert_array_equal(m.bbox, np.stack([V.min(0), V.max(0)]))
    with pytest.raises(KeyError, match="no shape with id"):
        m.shape("no-such-shape")


def test_cornell_box_areas_from_published_geometry(scenes):
    m = scenes["cornell-box"]
    for sid, quad in CBOX_QUADS_MM.items():
        s = m.shape(sid)
        assert len(s.F) == 2
        assert s.area == pytest.approx(_fan_area(quad) * 1e-6, rel=1e-5), sid
    # the planar quads: independent of the diagonal
    assert m.shape("ceiling").area == pytest.approx(0.556 * 0.5592, rel=1e-6)
    assert m.shape("green-wall").area == pytest.approx(0.5488 * 0.5592, rel=1e-6)
    assert m.shape("light").area == pytest.approx(0.130 * 0.105, rel=1e-5)
    assert m.shape("floor").area == pytest.approx(0.5592 * (0.5528 + 0.5496) / 2, rel=1e-6)
    for sid, (top, h) in CBOX_BLOCKS_MM.items():
        s = m.shape(sid)
        assert len(s.F) == 12 and len(s.V) == 8  # closed, 8 shared vertices
        assert s.area == pytest.approx(_block_area_mm2(top, h) * 1e-6, rel=1e-5), sid
    np.testing.assert_allclose(m.bbox, [[0, 0, 0], [0.556, 0.5488, 0.5592]], atol=1e-7)
    # the specular variant shares the walls and the light
    sp = scenes["cornell-box-specular"]
    for sid in CBOX_QUADS_MM:
        assert sp.shape(sid).area == m.shape(sid).area


def test_cornell_box_orientation(scenes):
    m = scenes["cornell-box"]
    for sid in ("floor", "ceiling", "back", "red-wall", "green-wall"):
        s = m.shape(sid)
        assert np.all(np.einsum("ij,ij->i", s.N, CBOX_CENTRE - _centroids(s)) > 0), sid
    np.testing.assert_allclose(m.shape("floor").N, [[0, 1, 0]] * 2, atol=1e-6)
    np.testing.assert_allclose(m.shape("ceiling").N, [[0, -1, 0]] * 2, atol=1e-6)
    np.testing.assert_allclose(m.shape("green-wall").N, [[1, 0, 0]] * 2, atol=1e-6)
    np.testing.assert_allclose(m.shape("light").N, [[0, -1, 0]] * 2, atol=1e-6)
    for sid in CBOX_BLOCKS_MM:  # closed blocks: outward normals
        s = m.shape(sid)
        centre = s.V.mean(0)
        assert np.all(np.einsum("ij,ij->i", s.N, _centroids(s) - centre) > 0), sid


def test_cornell_box_materials_and_emission(scenes):
    m = scenes["cornell-box"]
    white, red, green = (0.725, 0.71, 0.68), (0.63, 0.065, 0.05), (0.14, 0.45, 0.091)
    expect = {"floor": white, "ceiling": white, "back": white, "short-block": white,
              "tall-block": white, "red-wall": red, "green-wall": green, "light": (0, 0, 0)}
    for sid, rho in expect.items():
        s = m.shape(sid)
        assert (s.material, s.bsdf, s.two_sided, s.textured) == \
            ("diffuse", "SmoothDiffuse", False, False), sid
        np.testing.assert_allclose(s.rho, np.broadcast_to(rho, s.rho.shape), atol=1e-6)
        if sid != "light":
            assert not s.emitting and np.all(s.Le == 0)
    light = m.shape("light")
    assert light.emitting
    np.testing.assert_allclose(light.Le, [[17, 12, 4]] * 2, rtol=1e-6)
    np.testing.assert_allclose(light.mean_Le(), [17, 12, 4], rtol=1e-6)
    assert [s.id for s in m.shapes if s.emitting] == ["light"]


@pytest.mark.parametrize("sid,centre,bsdf", [
    ("mirror-sphere", (0.39, 0.1, 0.37), "SmoothConductor"),
    ("glass-sphere", (0.17, 0.1, 0.19), "SmoothDielectric"),
])
def test_cornell_specular_spheres(scenes, sid, centre, bsdf):
    r, exact = 0.1, 4 * math.pi * 0.1**2
    s = scenes["cornell-box-specular"].shape(sid)
    assert s.kind == "Sphere"
    assert (s.material, s.bsdf) == ("delta", bsdf)
    assert np.all(s.rho == 0) and not s.emitting
    assert len(s.F) == 20 * 4**3  # default tessellation: icosphere, 3 subdivisions
    np.testing.assert_allclose(np.linalg.norm(s.V - centre, axis=1), r, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", s.N, _centroids(s) - centre) > 0)  # outward
    assert s.V[:, 1].min() == pytest.approx(0.0, abs=1e-6)  # resting on the floor

    errors = []
    for level in range(5):
        sph = load_scene("cornell-box-specular", tessellation=level).shape(sid)
        assert len(sph.F) == 20 * 4**level
        err = 1 - sph.area / exact
        # an inscribed triangle whose circumcircle has radius c lies at distance >=
        # sqrt(r^2 - c^2) from the centre, so 0 < err <= max(c)^2 / r^2
        a, b, c = (np.linalg.norm(sph.V[sph.F[:, i]] - sph.V[sph.F[:, (i + 1) % 3]], axis=1)
                   for i in range(3))
        circ = a * b * c / (4 * sph.face_area)
        assert 0 < err <= circ.max() ** 2 / r**2
        errors.append(err)
    assert all(e1 < e0 / 3 for e0, e1 in pairwise(errors))  # O(h^2): ~/4 per level
    assert errors[-1] < 2e-3


def test_furnace(scenes):
    m = scenes["furnace"]
    axes = [(0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1)]  # wall-0..5: x=-0.5, x=+0.5, ...
    for i, (axis, sign) in enumerate(axes):
        s = m.shape(f"wall-{i}")
        assert len(s.F) == 2 and s.area == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(s.V[:, axis], 0.5 * sign)
        normal = np.zeros(3)
        normal[axis] = -sign  # into the cube
        np.testing.assert_allclose(s.N, [normal, normal], atol=1e-12)
        assert np.all(np.einsum("ij,ij->i", s.N, -_centroids(s)) > 0)
        assert s.material == "diffuse"
        np.testing.assert_allclose(s.rho, 0.5, rtol=1e-6)
        np.testing.assert_allclose(s.Le, 1.0, rtol=1e-6)
    np.testing.assert_allclose(m.bbox, [[-0.5] * 3, [0.5] * 3])
    assert sum(s.area for s in m.shapes) == pytest.approx(6.0)


def test_furnace_parameters():
    m = load_scene("furnace", rho=0.8, le=2.0)
    for s in m.shapes:
        np.testing.assert_allclose(s.mean_rho(), 0.8, rtol=1e-6)
        np.testing.assert_allclose(s.mean_Le(), 2.0, rtol=1e-6)
    assert m.hash() != load_scene("furnace").hash()


@pytest.mark.parametrize("name,receiver_normal", [("plates", (0, -1, 0)),
                                                  ("plates-perpendicular", (1, 0, 0))])
def test_plates(scenes, name, receiver_normal):
    m = scenes[name]
    e, r = m.shape("emitter"), m.shape("receiver")
    for s in (e, r):
        assert len(s.F) == 2 and s.area == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(e.N, [[0, 1, 0]] * 2, atol=1e-12)
    np.testing.assert_allclose(r.N, [receiver_normal] * 2, atol=1e-12)
    ce, cr = e.V.mean(0), r.V.mean(0)
    assert np.all(e.N @ (cr - ce) > 0) and np.all(r.N @ (ce - cr) > 0)  # face each other
    np.testing.assert_allclose(e.Le, 1.0)
    np.testing.assert_allclose(e.rho, 0.0)
    np.testing.assert_allclose(r.Le, 0.0)
    np.testing.assert_allclose(r.rho, 0.5, rtol=1e-6)
    if name == "plates":
        assert cr[1] - ce[1] == pytest.approx(1.0)
    else:  # the common edge x = y = -0.5
        shared = {tuple(v) for v in e.V} & {tuple(v) for v in r.V}
        assert shared == {(-0.5, -0.5, -0.5), (-0.5, -0.5, 0.5)}


@pytest.mark.parametrize("t", [None, 0.01, 0.2])
def test_thin_wall_areas_follow_thickness(t):
    m = load_scene("thin-wall") if t is None else load_scene("thin-wall", wall_thickness=t)
    t = 0.05 if t is None else t
    expect = {"wall": 2 * (t * 1 + 1 * 1 + t * 1), "lit-room": 5.0, "light": 0.04,
              "dark-room": 4.0, "dark-floor": 1.0}
    for sid, area in expect.items():
        assert m.shape(sid).area == pytest.approx(area, rel=1e-6), sid
    wall = m.shape("wall")
    np.testing.assert_allclose([wall.V[:, 0].min(), wall.V[:, 0].max()], [-t / 2, t / 2],
                               rtol=1e-6)
    lit, dark = m.shape("lit-room"), m.shape("dark-room")
    np.testing.assert_allclose([lit.V[:, 0].min(), lit.V[:, 0].max()], [-1 - t / 2, -t / 2],
                               rtol=1e-6)
    np.testing.assert_allclose([dark.V[:, 0].min(), dark.V[:, 0].max()], [t / 2, 1 + t / 2],
                               rtol=1e-6)
    np.testing.assert_allclose(m.bbox, [[-1 - t / 2, 0, -0.5], [1 + t / 2, 1, 0.5]], rtol=1e-6)
    # rooms face in, the solid wall faces out
    for s, centre in ((lit, (-0.5 - t / 2, 0.5, 0)), (dark, (0.5 + t / 2, 0.5, 0)),
                      (m.shape("dark-floor"), (0.5 + t / 2, 0.5, 0))):
        assert np.all(np.einsum("ij,ij->i", s.N, np.asarray(centre) - _centroids(s)) > 0)
    assert np.all(np.einsum("ij,ij->i", wall.N, _centroids(wall) - (0, 0.5, 0)) > 0)
    light = m.shape("light")
    np.testing.assert_allclose(light.N, [[0, -1, 0]] * 2, atol=1e-12)
    np.testing.assert_allclose(light.Le, 30.0)
    assert [s.id for s in m.shapes if s.emitting] == ["light"]


def test_room(scenes):
    m = scenes["room"]
    areas = {"floor": 12.0, "ceiling": 12.0, "wall-0": 7.5, "wall-1": 7.5, "wall-2": 10.0,
             "wall-3": 10.0, "table-top": 2 * (1.25 * 0.0625 + 0.0625 * 0.75 + 1.25 * 0.75)}
    for i in range(4):
        areas[f"table-leg-{i}"] = 2 * (0.0625 * 0.6875 * 2 + 0.0625**2)
    for sid, area in areas.items():
        assert m.shape(sid).area == pytest.approx(area, rel=1e-6), sid
    np.testing.assert_allclose(m.bbox, [[-2, 0, -1.5], [2, 2.5, 1.5]])
    for sid in ("floor", "ceiling", "wall-0", "wall-1", "wall-2", "wall-3"):
        s = m.shape(sid)
        assert np.all(np.einsum("ij,ij->i", s.N, (0, 1.25, 0) - _centroids(s)) > 0), sid
    shade = m.shape("lampshade")
    assert (shade.material, shade.bsdf, shade.two_sided) == ("diffuse", "TwoSidedBRDF", True)
    np.testing.assert_allclose(shade.mean_rho(), [0.8, 0.7, 0.5], rtol=1e-6)
    n, rt, rb, h = 16, 0.10, 0.22, 0.30  # 16 isosceles trapezoids
    slant = math.hypot((rb - rt) * math.cos(math.pi / n), h)
    assert shade.area == pytest.approx(n * (rt + rb) * math.sin(math.pi / n) * slant, rel=1e-4)
    lamp = m.shape("lamp")
    assert lamp.area == pytest.approx(n / 2 * 0.09**2 * math.sin(2 * math.pi / n), rel=1e-4)
    np.testing.assert_allclose(lamp.N, np.broadcast_to([0, -1, 0], lamp.N.shape), atol=1e-6)
    np.testing.assert_allclose(lamp.mean_Le(), [150, 125, 95], rtol=1e-6)
    assert [s.id for s in m.shapes if s.emitting] == ["lamp"]
    assert all(not s.two_sided for s in m.shapes if s.id != "lampshade")
    np.testing.assert_allclose(m.shape("wall-1").mean_rho(), [0.2, 0.35, 0.7], rtol=1e-6)


def test_summary_schema(scenes):
    m = scenes["cornell-box"]
    info = json.loads(json.dumps(m.summary()))  # plain JSON values only
    assert {"shapes", "emitters", "bbox"} <= set(info)
    assert [s["id"] for s in info["shapes"]] == SCENES["cornell-box"]
    for s, model in zip(info["shapes"], m.shapes, strict=True):
        assert {"id", "triangles", "area", "material", "reflectance", "emission"} <= set(s)
        assert s["triangles"] == len(model.F)
        assert s["area"] == pytest.approx(model.area)
        assert s["material"] == "diffuse"
        assert len(s["reflectance"]) == 3 and len(s["emission"]) == 3
    light = info["shapes"][SCENES["cornell-box"].index("light")]
    assert light["emission"] == pytest.approx([17, 12, 4])
    assert info["emitters"] == [{"type": "area", "shape": "light",
                                 "radiance": pytest.approx([17, 12, 4])}]
    assert np.array(info["bbox"]).shape == (2, 3)
    sp = load_scene("cornell-box-specular").summary()
    assert {s["id"]: s["material"] for s in sp["shapes"]}["glass-sphere"] == "delta"


def test_hash_is_stable_and_depends_on_geometry():
    assert load_scene("plates").hash() == load_scene("plates").hash()
    assert load_scene("thin-wall").hash() != load_scene("thin-wall", wall_thickness=0.01).hash()


# --------------------------------------------------------------------------------------------
# dict scenes, ids, optimize=False


def _quad_obj(path, z=0.0):
    path.write_text(f"v 0 0 {z}\nv 1 0 {z}\nv 1 1 {z}\nv 0 1 {z}\nf 1 2 3 4\n")
    return str(path)


def test_dict_scene_generated_ids_are_stable(mi):
    def scene():
        return {"type": "scene",
                "a": {"type": "rectangle", "id": ""},
                "b": {"type": "rectangle", "emitter": {"type": "area"},
                      "to_world": mi.ScalarTransform4f().translate([0, 0, 1])}}

    m1, m2 = load_scene(scene()), load_scene(scene())
    assert [s.id for s in m1.shapes] == ["shape-0", "b"] == [s.id for s in m2.shapes]
    assert m1.source == "<dict>"
    assert m1.hash() == m2.hash()
    assert m1.shape("shape-0").area == pytest.approx(4.0)  # rectangle: [-1, 1]^2


def test_xml_without_ids_gets_generated_ids(tmp_path):
    path = tmp_path / "noid.xml"
    path.write_text('<scene version="3.0.0"><shape type="rectangle"/>'
                    '<shape type="rectangle"><emitter type="area"/></shape></scene>')
    ids = [[s.id for s in load_scene(str(path)).shapes] for _ in range(2)]
    assert ids == [["shape-0", "shape-1"]] * 2


def test_optimize_false_keeps_meshes_apart(mi, tmp_path):
    a, b = _quad_obj(tmp_path / "a.obj"), _quad_obj(tmp_path / "b.obj", z=1.0)
    c = _quad_obj(tmp_path / "c.obj", z=2.0)
    ref = {"type": "ref", "id": "mat"}
    d = {"type": "scene", "mat": {"type": "diffuse"},
         "a": {"type": "obj", "filename": a, "bsdf": ref},
         "b": {"type": "obj", "filename": b, "bsdf": ref},
         "c": {"type": "obj", "filename": c, "bsdf": ref, "emitter": {"type": "area"}}}
    # Mitsuba's default optimize=True merges the two plain meshes with the same BSDF (a + b);
    # the emitter stays apart.  So the 3 shapes below are there only because of optimize=False.
    assert len(mi.load_dict(d).shapes()) == 2
    m = load_scene(d)
    assert [s.id for s in m.shapes] == ["a", "b", "c"]
    assert [s.area for s in m.shapes] == pytest.approx([1.0, 1.0, 1.0])
    assert [s.emitting for s in m.shapes] == [False, False, True]


def test_mitsuba_scene_object_is_accepted(mi):
    sc = mi.load_file(str(mitsuba_discrad.scene.model.resolve_scene("plates")), optimize=False)
    m = load_scene(sc)
    assert [s.id for s in m.shapes] == ["emitter", "receiver"]
    assert m.source == "<mitsuba.Scene>"


def test_point_and_spot_emitters(mi):
    m = load_scene({"type": "scene", "a": {"type": "rectangle"},
                    "p": {"type": "point", "position": [0, 0, 1],
                          "intensity": {"type": "rgb", "value": [1, 2, 3]}},
                    "s": {"type": "spot", "to_world": mi.ScalarTransform4f().look_at(
                        [0, 0, 2], [0, 0, 0], [0, 1, 0])}})
    assert [e.type for e in m.emitters] == ["PointLight", "SpotLight"]
    np.testing.assert_allclose(m.emitters[0].params["position"], [0, 0, 1])
    np.testing.assert_allclose(m.emitters[0].params["intensity.value"], [1, 2, 3])
    T = m.emitters[1].params["to_world"]
    assert T.shape == (4, 4)
    np.testing.assert_allclose(T[:3, 3], [0, 0, 2], atol=1e-6)
    info = json.loads(json.dumps(m.summary()))
    assert [e["type"] for e in info["emitters"]] == ["PointLight", "SpotLight"]
    assert info["emitters"][0]["position"] == [0, 0, 1]


# --------------------------------------------------------------------------------------------
# analytic shapes


def _mitsuba_normals(mi, scene, origins, directions):
    ray = mi.Ray3f(mi.Point3f(*[mi.Float(origins[:, k]) for k in range(3)]),
                   mi.Vector3f(*[mi.Float(directions[:, k]) for k in range(3)]))
    si = scene.ray_intersect(ray)
    assert np.all(np.array(si.is_valid()))
    return np.array(si.n).reshape(3, -1).T


def _check_against_mitsuba(mi, m, sid, outward_dir):
    """Our face normals agree with Mitsuba's geometric normals (flip_normals included)."""
    s = m.shape(sid)
    c = _centroids(s)
    u = outward_dir(c)
    n_mi = _mitsuba_normals(mi, m.mi_scene, c + 0.05 * u, -u)
    assert np.all(np.einsum("ij,ij->i", n_mi, s.N) > 0.9)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("flip", [False, True])
def test_sphere(mi, flip):
    centre, r = np.array([1.0, 2.0, 3.0]), 0.5
    d = {"type": "scene", "e": {"type": "constant"},
         "s": {"type": "sphere", "center": centre.tolist(), "radius": r, "flip_normals": flip}}
    errors = []
    for level in range(6):
        m = load_scene(d, tessellation=level)
        s = m.shape("s")
        assert s.kind == "Sphere" and len(s.F) == 20 * 4**level
        np.testing.assert_allclose(np.linalg.norm(s.V - centre, axis=1), r, rtol=1e-6)
        outward = np.einsum("ij,ij->i", s.N, _centroids(s) - centre) > 0
        assert np.all(outward != flip)
        errors.append(1 - s.area / (4 * math.pi * r**2))
    assert all(0 < e1 < e0 / 3 for e0, e1 in pairwise(errors))
    assert errors[-1] < 5e-4
    _check_against_mitsuba(mi, m, "s", lambda c: _unit(c - centre))


@pytest.mark.parametrize("mirror", [False, True])
def test_disk(mi, mirror):
    r, centre = 0.5, np.array([1.0, 2.0, 3.0])
    T = mi.ScalarTransform4f().translate(centre.tolist()).rotate([1, 0, 0], 90) \
        .scale([r, r, -r if mirror else r])
    M = np.array(T.matrix, dtype=float)
    normal = _unit(np.linalg.inv(M[:3, :3]).T @ [0, 0, 1])  # Mitsuba: n' = M^-T n
    np.testing.assert_allclose(normal, [0, 1 if mirror else -1, 0], atol=1e-6)
    d = {"type": "scene", "e": {"type": "constant"}, "d": {"type": "disk", "to_world": T}}
    for level in range(5):
        m = load_scene(d, tessellation=level)
        s = m.shape("d")
        seg = 16 * 2**level
        assert s.kind == "Disk" and len(s.F) == seg
        dist = np.linalg.norm(s.V - centre, axis=1)
        assert dist.min() == pytest.approx(0, abs=1e-6)
        np.testing.assert_allclose(dist[dist > 1e-9], r, rtol=1e-6)  # the ring (the centre
        # is one vertex per triangle: Mitsuba's uv = (r, phi / 2 pi) has no single centre value)
        np.testing.assert_allclose((s.V - centre) @ normal, 0, atol=1e-6)  # in the plane
        np.testing.assert_allclose(s.N, np.broadcast_to(normal, s.N.shape), atol=1e-6)
        assert s.area == pytest.approx(seg / 2 * r**2 * math.sin(2 * math.pi / seg), rel=1e-6)
    assert s.area == pytest.approx(math.pi * r**2, rel=1e-3)
    _check_against_mitsuba(mi, m, "d", lambda c: np.broadcast_to(normal, c.shape))


@pytest.mark.parametrize("flip", [False, True])
def test_cylinder(mi, flip):
    p0, p1, r = np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.0]), 0.25
    d = {"type": "scene", "e": {"type": "constant"},
         "c": {"type": "cylinder", "p0": p0.tolist(), "p1": p1.tolist(), "radius": r,
               "flip_normals": flip}}
    axis = _unit(p1 - p0)

    def radial(x):
        rel = x - p0
        return rel - np.outer(rel @ axis, axis)

    for level in range(5):
        m = load_scene(d, tessellation=level)
        s = m.shape("c")
        seg = 16 * 2**level
        assert s.kind == "Cylinder" and len(s.F) == 2 * seg
        np.testing.assert_allclose(np.linalg.norm(radial(s.V), axis=1), r, rtol=1e-6)
        h = (s.V - p0) @ axis
        np.testing.assert_allclose(np.unique(np.round(h, 6)), [0, 2], atol=1e-6)
        np.testing.assert_allclose(s.N @ axis, 0, atol=1e-6)
        outward = np.einsum("ij,ij->i", s.N, radial(_centroids(s))) > 0
        assert np.all(outward != flip)
        # open prism: seg rectangles of width 2 r sin(pi / seg) and height |p1 - p0|
        assert s.area == pytest.approx(seg * 2 * r * math.sin(math.pi / seg) * 2.0, rel=1e-6)
    assert s.area == pytest.approx(2 * math.pi * r * 2.0, rel=1e-3)
    _check_against_mitsuba(mi, m, "c", lambda c: _unit(radial(c)))


def test_flipped_mesh_normals(tmp_path):
    path = _quad_obj(tmp_path / "q.obj")
    m = load_scene({"type": "scene", "e": {"type": "constant"},
                    "a": {"type": "obj", "filename": path},
                    "b": {"type": "obj", "filename": path, "flip_normals": True}})
    np.testing.assert_allclose(m.shape("a").N, [[0, 0, 1]] * 2)
    np.testing.assert_allclose(m.shape("b").N, [[0, 0, -1]] * 2)


def test_negative_tessellation_is_an_error():
    with pytest.raises(SceneError, match="tessellation must be >= 0"):
        load_scene({"type": "scene", "e": {"type": "constant"}, "s": {"type": "sphere"}},
                   tessellation=-1)


# --------------------------------------------------------------------------------------------
# bad input


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="scene file not found: .*nothere.xml"):
        load_scene(str(tmp_path / "nothere.xml"))


def test_unknown_scene_name():
    with pytest.raises(SceneError, match=r"unknown scene 'no-such-scene'.*cornell-box"):
        load_scene("no-such-scene")


def test_directory_is_not_a_scene(tmp_path):
    with pytest.raises(SceneError, match="is a directory"):
        load_scene(tmp_path)


def test_malformed_xml(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text('<scene version="3.0.0"><shape type="obj">\n')
    with pytest.raises(SceneError, match="Mitsuba could not load the scene.*broken.xml"):
        load_scene(str(path))


def test_unknown_plugin(tmp_path):
    path = tmp_path / "unknown.xml"
    path.write_text('<scene version="3.0.0"><shape type="nosuchplugin"/></scene>')
    with pytest.raises(SceneError, match="Mitsuba could not load.*nosuchplugin"):
        load_scene(str(path))
    with pytest.raises(SceneError, match="Mitsuba could not load.*nosuchplugin"):
        load_scene({"type": "scene", "x": {"type": "nosuchplugin"}})


def test_missing_mesh_file(tmp_path):
    path = tmp_path / "missing-mesh.xml"
    path.write_text('<scene version="3.0.0"><shape type="obj">'
                    '<string name="filename" value="meshes/absent.obj"/></shape></scene>')
    with pytest.raises(SceneError, match="Mitsuba could not load.*absent.obj"):
        load_scene(str(path))


def test_unknown_xml_parameter():
    with pytest.raises(SceneError, match="no_such_parameter"):
        load_scene("furnace", no_such_parameter=1)


def test_error_message_is_one_line(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<scene")
    with pytest.raises(SceneError) as info:
        load_scene(str(path))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("bad", ["nan", "inf"])
def test_nonfinite_vertices_in_obj(tmp_path, bad):
    path = tmp_path / "bad.obj"
    path.write_text(f"v 0 0 0\nv 1 0 0\nv {bad} 1 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(SceneError, match="invalid vertex position"):
        load_scene({"type": "scene", "a": {"type": "obj", "filename": str(path),
                                           "emitter": {"type": "area"}}})


def test_nonfinite_vertices_in_mesh(mi):
    mesh = mi.Mesh("bad-mesh", 4, 2)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(
        np.array([0, 0, 0, 1, 0, 0, np.nan, 1, 0, 0, np.inf, 0], dtype=np.float32))
    params["faces"] = mi.UInt32([0, 1, 2, 0, 2, 3])
    params.update()
    with pytest.raises(SceneError, match="'m' has 2 vertices with NaN or infinite"):
        load_scene({"type": "scene", "m": mesh, "e": {"type": "constant"}})


def test_no_emitter(tmp_path):
    with pytest.raises(SceneError, match="no emitter"):
        load_scene({"type": "scene", "a": {"type": "rectangle"}})
    path = tmp_path / "dark.xml"
    path.write_text('<scene version="3.0.0"><shape type="obj" id="q">'
                    f'<string name="filename" value="{_quad_obj(tmp_path / "q.obj")}"/>'
                    '</shape></scene>')
    with pytest.raises(SceneError, match="no emitter.*dark.xml"):
        load_scene(str(path))


def test_no_shapes(tmp_path):
    with pytest.raises(SceneError, match="no shapes"):
        load_scene({"type": "scene"})
    with pytest.raises(SceneError, match="no shapes"):
        load_scene({"type": "scene", "e": {"type": "constant"}})
    path = tmp_path / "empty.xml"
    path.write_text('<scene version="3.0.0"></scene>')
    with pytest.raises(SceneError, match="no shapes.*empty.xml"):
        load_scene(str(path))


def test_zero_area_faces_are_dropped_with_a_warning(tmp_path):
    path = tmp_path / "degenerate.obj"
    # two good triangles (the unit square), three degenerate ones (collinear, repeated index)
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\n"
                    "f 1 2 3\nf 1 3 4\nf 1 2 5\nf 2 2 3\nf 4 4 4\n")
    with pytest.warns(UserWarning, match=r"shape 'deg': dropped 3 zero-area faces"):
        m = load_scene({"type": "scene", "deg": {"type": "obj", "filename": str(path),
                                                 "face_normals": True,
                                                 "emitter": {"type": "area"}}})
    s = m.shape("deg")
    assert len(s.F) == 2 and s.area == pytest.approx(1.0)
    np.testing.assert_allclose(s.N, [[0, 0, 1]] * 2)


def test_only_zero_area_faces(tmp_path):
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    d = {"type": "scene", "e": {"type": "constant"},
         "ok": {"type": "rectangle"},
         "flat": {"type": "obj", "filename": str(path), "face_normals": True}}
    with pytest.warns(UserWarning, match="dropped 1 zero-area faces"):
        with pytest.raises(SceneError, match="'flat' has only zero-area faces"):
            load_scene(d)
