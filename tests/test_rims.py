"""Rim facets (:mod:`mitsuba_discrad.voxels.rims`): lines meet a turned surface only inside it.

A plate turned about its normal (edges oblique to the voxels) above a floor: the floor's view
factor to it against Lambert's formula (point to polygon), and every line entry of the plate
inside the plate.  Without the rim test the plate's element boxes reached past its edges and
the floor saw it 13% / 9% / 6% too large at resolution 16 / 24 / 48 (R 4 surfel directions,
no footprint); with it +1.4% / +1.4% / +1.9% (the plate not turned: -2.5% / +4.3%, the
lines' aliasing on an axis-aligned plate).
"""

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.transport import lines
from mitsuba_discrad.transport.directions import discrete_sphere
from mitsuba_discrad.voxels import rims
from mitsuba_discrad.voxels.voxelize import voxelize


def _lambert(x: np.ndarray, n: np.ndarray, V: np.ndarray) -> np.ndarray:
    """View factor from points ``x`` (k, 3) of normal ``n`` to the polygon ``V`` (m, 3):
    ``|sum_k gamma_k n . (a_k x a_k+1) / |a_k x a_k+1|| / 2 pi`` (Lambert)."""
    F = np.zeros(len(x))
    for k in range(len(V)):
        a = V[k] - x
        b = V[(k + 1) % len(V)] - x
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        c = np.cross(a, b)
        s = np.linalg.norm(c, axis=1)
        F += np.arctan2(s, (a * b).sum(1)) * (c @ n) / s
    return np.abs(F) / (2 * np.pi)


@pytest.fixture(scope="module")
def plate_scene(mi):
    to_world = (mi.ScalarTransform4f().translate([0.1, 0, 0.5]).rotate([0, 0, 1], 30)
                .rotate([1, 0, 0], 180).scale(0.3))  # facing down, turned 30 degrees
    scene = load_scene({"type": "scene",
                        "floor": {"type": "rectangle", "bsdf": {"type": "diffuse"}},
                        "plate": {"type": "rectangle", "bsdf": {"type": "diffuse"},
                                  "to_world": to_world},
                        "light": {"type": "point", "position": [0.5, 0.7, 0.5]}})
    M = np.array(to_world.matrix)
    corners = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    return scene, corners @ M[:3, :3].T + M[:3, 3]


def test_view_factor_to_a_turned_plate(plate_scene):
    scene, poly = plate_scene
    els = voxelize(scene, resolution=24)
    ids = [s.id for s in scene.shapes]
    floor = (els.shape == ids.index("floor")) & (els.side == 0)
    plate = els.shape == ids.index("plate")
    assert els.rim_start is not None and np.diff(els.rim_start)[plate].any()
    omega, dOmega = discrete_sphere(4.0, half=True, nodes="surfel")
    T = lines.build(els, omega, dOmega, threads=1)
    got = np.average(np.asarray(T.A[floor][:, plate].sum(1)).ravel(), weights=els.area[floor])
    ref = np.average(_lambert(els.p[floor], np.array([0.0, 0.0, 1.0]), poly),
                     weights=els.area[floor])
    assert abs(got / ref - 1) < 0.03, got / ref  # measured +1.4% (without the rims +9.1%)


def test_plate_entries_lie_on_the_plate(plate_scene):
    """Every centre ray that a plate element is inserted into meets the plate's plane inside
    the plate (to 1e-5 voxel)."""
    scene, poly = plate_scene
    els = voxelize(scene, resolution=16)
    plate = els.shape == [s.id for s in scene.shapes].index("plate")
    omega, _ = discrete_sphere(3.0, half=True, nodes="surfel")
    h = els.grid.h
    c = poly.mean(0)
    met = 0
    for w in omega[::3]:
        e, line, t = lines.line_entries(els, w, 1.0)
        on = plate[e]
        s = h  # spacing 1: the lattice point of each line key
        qu = ((line[on] >> 32) & 0xFFFFFFFF) - (1 << 31)  # the key wraps for qu >= 0
        qv = (line[on] & 0xFFFFFFFF) - (1 << 31)
        u, v = lines.orthonormal_basis(w)
        x = ((s * qu + lines.LATTICE_SHIFT[0] * s)[:, None] * u
             + (s * qv + lines.LATTICE_SHIFT[1] * s)[:, None] * v + t[on, None] * w)
        for k in range(4):  # the convex plate: inside every edge's half-plane
            a, b = poly[k], poly[(k + 1) % 4]
            m = np.cross(np.cross(b - a, c - a), b - a)
            m /= np.linalg.norm(m)
            assert np.all((x - a) @ m > -1e-5 * h)
        met += len(x)
    assert met > 200


def test_rim_edges_of_a_cube(mi):
    """A cube's 12 edges are creases (90 degrees: rims, in both of their triangles), the face
    diagonals are not; a lone square's 4 outer edges are boundaries."""
    light = {"type": "point", "position": [0.5, 0.7, 3.0]}
    cube = load_scene({"type": "scene", "c": {"type": "cube"}, "light": light}).shapes[0]
    T = cube.V[cube.F]
    rim = rims.rim_edges(cube.V, cube.F, cube.N, np.zeros(len(T), np.int64), 0.1)
    assert rim.shape == (12, 3) and rim.sum() == 24
    sq = load_scene({"type": "scene", "r": {"type": "rectangle"}, "light": light}).shapes[0]
    rim = rims.rim_edges(sq.V, sq.F, sq.N, np.zeros(len(sq.F), np.int64), 0.1)
    assert rim.sum() == 4


def test_no_rims_beside_another_shape():
    """A gap narrower than a voxel stays closed: an element with another shape in its voxel or
    a neighbouring one keeps its box.  The room's lamp (a 16-gon 1 cm inside the top of its
    shade) gets no rim facets at resolution 64; cut to its facets it opened that ring to the
    lines and the ceiling came out +4.4 / +5.8 / +6.9% against path (+1.1 / +1.6 / +2.1%
    without)."""
    vox = np.array([[0, 0, 0], [0, 0, 1], [5, 5, 5], [5, 5, 5], [9, 9, 9]])
    eshape = np.array([0, 1, 0, 0, 2])
    near = rims.near_other_shapes(vox, eshape, np.arange(5))
    assert near.tolist() == [True, True, False, False, False]
    room = load_scene("room")
    els = voxelize(room, resolution=64)
    lamp = els.shape == els.shape_ids.index("lamp")
    assert not np.diff(els.rim_start)[lamp].any()
    assert np.diff(els.rim_start).any()  # others keep theirs (the table's edges, ...)
