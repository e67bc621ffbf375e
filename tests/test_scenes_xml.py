"""The bundled scenes (scenes/*.xml) load, have the documented shape ids, and the areas and
orientations their geometry says."""

import math
from pathlib import Path

import mitsuba as mi
import numpy as np
import pytest

SCENES = Path(__file__).resolve().parent.parent / "scenes"

# Cornell box (published data, m^2; blocks include the added bottom face)
CBOX_WALLS = {
    "floor": (0.5592 * (0.5528 + 0.5496) / 2, 2),
    "ceiling": (0.556 * 0.5592, 2),
    "back": (0.5488 * (0.5496 + 0.556) / 2, 2),
    "red-wall": (0.3069045, 2),  # slightly non-planar quad: sum of its two fan triangles
    "green-wall": (0.5488 * 0.5592, 2),
    "light": (0.13 * 0.105, 2),
}
CBOX_BLOCKS = {"short-block": (0.1649819, 12), "tall-block": (0.2746569, 12)}
SPHERE = (4 * math.pi * 0.1**2, None)


def _room_lamp():
    n, rt, rb, h, rl = 16, 0.10, 0.22, 0.30, 0.09
    s = math.sin(math.pi / n)
    slant = math.hypot((rb - rt) * math.cos(math.pi / n), h)
    shade = n * (rt + rb) * s * slant  # n isosceles trapezoids
    lamp = n / 2 * rl**2 * math.sin(2 * math.pi / n)
    return {"lampshade": (shade, 32), "lamp": (lamp, 14)}


def _box(a, b, c):
    return (2 * (a * b + b * c + a * c), 12)


def _thin_wall(t):
    return {
        "wall": _box(t, 1, 1),
        "lit-room": (5.0, 10),
        "light": (0.04, 2),
        "dark-room": (4.0, 8),
        "dark-floor": (1.0, 2),
    }


# (xml, parameters, {shape id: (area in m^2, triangle count or None for analytic shapes)})
CASES = [
    ("cornell-box", {}, {**CBOX_WALLS, **CBOX_BLOCKS}),
    ("cornell-box-specular", {}, {**CBOX_WALLS, "mirror-sphere": SPHERE, "glass-sphere": SPHERE}),
    ("furnace", {}, {f"wall-{i}": (1.0, 2) for i in range(6)}),
    ("plates", {}, {"emitter": (1.0, 2), "receiver": (1.0, 2)}),
    ("plates-perpendicular", {}, {"emitter": (1.0, 2), "receiver": (1.0, 2)}),
    ("thin-wall", {}, _thin_wall(0.05)),
    ("thin-wall", {"wall_thickness": 0.01}, _thin_wall(0.01)),
    (
        "room",
        {},
        {
            "floor": (12.0, 2),
            "ceiling": (12.0, 2),
            "wall-0": (7.5, 2),
            "wall-1": (7.5, 2),
            "wall-2": (10.0, 2),
            "wall-3": (10.0, 2),
            "table-top": _box(1.25, 0.0625, 0.75),
            **{f"table-leg-{i}": _box(0.0625, 0.6875, 0.0625) for i in range(4)},
            **_room_lamp(),
        },
    ),
]


def load(name, **params):
    return mi.load_file(str(SCENES / f"{name}.xml"), optimize=False, **params)


def shapes_of(scene):
    return {sh.id(): sh for sh in scene.shapes()}


def triangles(shape):
    p = mi.traverse(shape)
    v = np.array(p["vertex_positions"], dtype=np.float64).reshape(-1, 3)
    f = np.array(p["faces"]).reshape(-1, 3)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return v, f, n / np.linalg.norm(n, axis=1, keepdims=True), v[f].mean(axis=1)


@pytest.mark.parametrize("name,params,expected", CASES, ids=[f"{c[0]}{c[1]}" for c in CASES])
def test_ids_areas_triangles(name, params, expected):
    scene = load(name, **params)
    ids = [sh.id() for sh in scene.shapes()]
    assert len(ids) == len(set(ids))
    assert set(ids) == set(expected)
    for sid, sh in shapes_of(scene).items():
        area, ntri = expected[sid]
        assert sh.surface_area()[0] == pytest.approx(area, rel=1e-5), sid
        if ntri is not None:
            assert sh.face_count() == ntri, sid


def test_parameters_and_emitters():
    scene = load("furnace", rho=0.25, le=3.0)
    for sh in scene.shapes():
        assert sh.is_emitter()
        p = mi.traverse(sh.bsdf())
        assert np.allclose(np.array(p["reflectance.value"]), 0.25)
    assert [sh.id() for sh in load("cornell-box").shapes() if sh.is_emitter()] == ["light"]
    assert [sh.id() for sh in load("room").shapes() if sh.is_emitter()] == ["lamp"]
    for res in (16, 32):
        film = load("plates", res=res, spp=4).sensors()[0].film()
        assert tuple(film.size()) == (res, res)


# Inward-facing walls: every triangle's normal points towards a point inside its room.
INWARD = [
    ("cornell-box", (0.278, 0.274, 0.28), CBOX_WALLS),
    ("furnace", (0.0, 0.0, 0.0), [f"wall-{i}" for i in range(6)]),
    ("room", (0.0, 1.25, 0.0), ["floor", "ceiling", "wall-0", "wall-1", "wall-2", "wall-3"]),
    ("thin-wall", (-0.5, 0.5, 0.0), ["lit-room", "light"]),
    ("thin-wall", (0.5, 0.5, 0.0), ["dark-room", "dark-floor"]),
]


@pytest.mark.parametrize("name,inside,ids", INWARD)
def test_walls_face_inward(name, inside, ids):
    shapes = shapes_of(load(name))
    for sid in ids:
        _, _, n, c = triangles(shapes[sid])
        assert (((np.array(inside) - c) * n).sum(axis=1) > 0).all(), sid


@pytest.mark.parametrize(
    "name,sid",
    [("cornell-box", "short-block"), ("cornell-box", "tall-block"), ("thin-wall", "wall"),
     ("room", "table-top"), ("room", "table-leg-0")],
)
def test_closed_boxes_outward_and_watertight(name, sid):
    v, f, n, c = triangles(shapes_of(load(name))[sid])
    assert (((c - v.mean(axis=0)) * n).sum(axis=1) > 0).all()
    edges = {tuple(e) for e in np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])}
    assert len(edges) == 3 * len(f) and edges == {(b, a) for a, b in edges}


@pytest.mark.parametrize("name", ["plates", "plates-perpendicular"])
def test_plates_face_each_other(name):
    s = shapes_of(load(name))
    ve, _, ne, ce = triangles(s["emitter"])
    vr, _, nr, cr = triangles(s["receiver"])
    assert (((vr.mean(axis=0) - ce) * ne).sum(axis=1) > 0).all()
    assert (((ve.mean(axis=0) - cr) * nr).sum(axis=1) > 0).all()


def test_room_lamp_faces_down():
    _, _, n, _ = triangles(shapes_of(load("room"))["lamp"])
    assert np.allclose(n, [0, -1, 0])


@pytest.mark.parametrize("t", [0.05, 0.01, 0.2])
def test_thin_wall_is_sealed(t):
    """The rooms' open sides coincide exactly (bit for bit) with the wall's faces."""
    s = shapes_of(load("thin-wall", wall_thickness=t))
    x = {sid: triangles(s[sid])[0][:, 0] for sid in ("wall", "lit-room", "dark-room", "dark-floor")}
    assert x["wall"].max() == pytest.approx(t / 2, rel=1e-6)
    assert x["wall"].min() == x["lit-room"].max()
    assert x["wall"].max() == x["dark-room"].min() == x["dark-floor"].min()
