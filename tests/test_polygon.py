"""Tests of mitsuba_discrad.polygon (triangulation of non-convex 3D polygons)."""

import zlib

import numpy as np
import pytest

from mitsuba_discrad.scene.polygon import (
    SIN2_THETA_MIN,
    projection_axis,
    read_obj_polygons,
    triangulate_faces,
    triangulate_polygon,
)


# --------------------------------------------------------------------------
# 2D test polygons (counter-clockwise)
# --------------------------------------------------------------------------
def star(k, r_out=1.0, r_in=0.38):
    t = np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, r_out, r_in)
    return np.c_[r * np.cos(t), r * np.sin(t)]


def comb(teeth=6, width=0.3, gap=0.25, height=2.0, base=0.4):
    pts = [(0.0, 0.0)]
    x_end = teeth * width + (teeth - 1) * gap
    pts.append((x_end, 0.0))
    x = x_end
    for t in range(teeth):
        pts += [(x, base + height), (x - width, base + height)]
        x -= width
        if t < teeth - 1:
            pts += [(x, base), (x - gap, base)]
            x -= gap
    return np.array(pts[:-1] if np.allclose(pts[-1], pts[0]) else pts)


def spiral(turns=3.0, per_turn=40, a=0.6, pitch=1.0, width=0.45):
    t = np.linspace(0.0, 2 * np.pi * turns, int(turns * per_turn) + 1)
    r_in = a + pitch * t / (2 * np.pi)
    inner = np.c_[r_in * np.cos(t), r_in * np.sin(t)]
    outer = np.c_[(r_in + width) * np.cos(t), (r_in + width) * np.sin(t)]
    return np.vstack([outer, inner[::-1]])


def collinear_square():  # straight-angle vertices on every side
    return np.array([(0, 0), (0.5, 0), (1, 0), (1, 0.5), (1, 1), (0.5, 1), (0, 1), (0, 0.5)],
                    dtype=float)


POLYGONS = {
    "star5": star(5),
    "star12": star(12, r_in=0.2),
    "comb": comb(),
    "spiral": spiral(),
    "square": np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=float),
    "trapezoid": np.array([(0, 0), (3, 0), (2, 1), (0.5, 1)], dtype=float),
    "dart": np.array([(0, 0), (2, 1), (0, 2), (0.6, 1)], dtype=float),  # non-convex quad
    "collinear_square": collinear_square(),
    "triangle": np.array([(0, 0), (1, 0), (0.2, 0.7)], dtype=float),
}


def shoelace(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def embeddings(seed=0, count=4):
    """Rotations (incl. axis-aligned planes) and translations."""
    rng = np.random.default_rng(seed)
    out = [(np.eye(3), np.zeros(3)),
           (np.array([[1.0, 0, 0], [0, 0, 1], [0, 1, 0]]), np.array([0, 5.0, 0])),
           (np.array([[0, 0, 1.0], [1, 0, 0], [0, 1, 0]]), np.array([-3.0, 0, 2]))]
    for _ in range(count):
        out.append((random_rotation(rng), rng.normal(scale=10.0, size=3)))
    return out


def embed(p2, rot, shift):
    return np.c_[p2, np.zeros(len(p2))] @ rot.T + shift


def point_in_polygon(pts, poly):
    """Even-odd ray crossing test, vectorised over points. pts (m,2)."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddle = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.sum(straddle & (x < xc), axis=1) % 2) == 1


def cross2(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def proper_crossing(p1, p2, q1, q2):
    d1 = cross2(q2 - q1, p1 - q1)
    d2 = cross2(q2 - q1, p2 - q1)
    d3 = cross2(p2 - p1, q1 - p1)
    d4 = cross2(p2 - p1, q2 - p1)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def check_triangulation(p2, v3, tri, rng):
    n = len(p2)
    assert tri.shape == (n - 2, 3)
    assert tri.dtype.kind == "i"
    assert tri.min() >= 0 and tri.max() < n
    assert np.all((tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2]))
    # Area in 3D equals the planar shoelace area.
    a3 = 0.5 * np.linalg.norm(np.cross(v3[tri[:, 1]] - v3[tri[:, 0]],
                                       v3[tri[:, 2]] - v3[tri[:, 0]]), axis=1)
    area = shoelace(p2)
    assert np.sum(a3) == pytest.approx(abs(area), rel=1e-9)
    assert np.all(a3 > 0)
    # Winding preserved: every triangle has the polygon's orientation.
    t2 = p2[tri]
    signed = 0.5 * cross2(t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0])
    assert np.all(np.sign(signed) == np.sign(area))
    # Centroids inside the polygon.
    assert point_in_polygon(t2.mean(axis=1), p2).all()
    # No triangle edge properly crosses a polygon edge.
    te = np.concatenate([t2[:, [0, 1]], t2[:, [1, 2]], t2[:, [2, 0]]])
    pe = np.stack([p2, np.roll(p2, -1, axis=0)], axis=1)
    assert not proper_crossing(te[:, None, 0], te[:, None, 1],
                               pe[None, :, 0], pe[None, :, 1]).any()
    # Sampled points: covered exactly once inside, never outside.
    lo, hi = p2.min(axis=0), p2.max(axis=0)
    pts = lo + (hi - lo) * rng.random((3000, 2))
    s = np.sign(area)
    c = np.ones((len(pts), len(tri)), dtype=bool)
    for k in range(3):
        a, b = t2[:, k], t2[:, (k + 1) % 3]
        c &= s * cross2(b - a, pts[:, None, :] - a) > 0
    cover = c.sum(axis=1)
    inside = point_in_polygon(pts, p2)
    assert np.all(cover[inside] == 1)
    assert np.all(cover[~inside] == 0)


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("name", sorted(POLYGONS))
def test_triangulation_in_arbitrary_planes(name, reverse):
    p2 = POLYGONS[name][::-1] if reverse else POLYGONS[name]
    rng = np.random.default_rng(zlib.crc32(f"{name}{reverse}".encode()))
    for rot, shift in embeddings(seed=len(name)):
        v3 = embed(p2, rot, shift)
        tri = triangulate_polygon(v3)
        check_triangulation(p2, v3, tri, rng)


def subdivide(p, k):
    """Split every edge into ``k`` collinear pieces (straight-angle vertices)."""
    t = np.arange(k) / k
    q = np.roll(p, -1, axis=0)
    return (p[:, None] * (1 - t)[None, :, None] + q[:, None] * t[None, :, None]).reshape(-1, 2)


@pytest.mark.parametrize("name", ["comb", "star5", "dart"])
def test_many_collinear_vertices(name):
    p2 = subdivide(POLYGONS[name], 3)
    rng = np.random.default_rng(11)
    for rot, shift in embeddings(seed=2, count=3):
        v3 = embed(p2, rot, 10.0 * shift)
        check_triangulation(p2, v3, triangulate_polygon(v3), rng)


@pytest.mark.parametrize("name", ["star5", "comb", "spiral"])
def test_fan_would_be_wrong(name):
    # Motivation: the fan from vertex 0 (Mitsuba's OBJ loader) leaves the polygon.
    v2 = POLYGONS[name]
    fan = np.array([(0, i, i + 1) for i in range(1, len(v2) - 1)])
    t = v2[fan]
    fan_area = np.sum(np.abs(0.5 * cross2(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])))
    assert fan_area > abs(shoelace(v2)) * 1.5
    assert not point_in_polygon(t.mean(axis=1), v2).all()
    v3 = embed(v2, np.eye(3), np.zeros(3))
    check_triangulation(v2, v3, triangulate_polygon(v3), np.random.default_rng(0))


# --------------------------------------------------------------------------
# Projection plane: the sin^2 rule
# --------------------------------------------------------------------------
def test_nearly_collinear_first_edges_use_sin2_rule():
    # Plane z = 0 up to a 1e-7 wobble (within the planarity tolerance).  The
    # first two edges are nearly collinear: their cross product is noise that
    # points along y, which would collapse the projection.
    v = np.array([(0, 0, 0), (1, 0, 0), (2, 1e-9, 1e-7), (2, 1, 0), (0, 1, 0)], dtype=float)
    e = np.roll(v, -1, axis=0) - v
    naive = np.cross(e[0], e[1])
    assert np.argmax(np.abs(naive)) == 1
    assert naive @ naive < SIN2_THETA_MIN * (e[0] @ e[0]) * (e[1] @ e[1])
    assert projection_axis(v) == 2
    tri = triangulate_polygon(v)
    check_triangulation(v[:, :2], v, tri, np.random.default_rng(1))
    rng = np.random.default_rng(3)
    for rot, shift in embeddings(seed=9):
        tri = triangulate_polygon(embed(v[:, :2], rot, shift) + v[:, 2:] * rot[:, 2])
        check_triangulation(v[:, :2], embed(v[:, :2], rot, shift), tri, rng)


def test_no_consecutive_pair_qualifies_uses_best_pair():
    # Fine circle: every consecutive pair is below the sin^2 threshold.
    n = 400
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    p2 = np.c_[np.cos(th), np.sin(th)]
    step = 2 * np.pi / n
    assert np.sin(step) ** 2 < SIN2_THETA_MIN
    rot = random_rotation(np.random.default_rng(5))
    v3 = embed(p2, rot, np.array([1.0, 2.0, 3.0]))
    assert projection_axis(v3) == int(np.argmax(np.abs(rot[:, 2])))
    check_triangulation(p2, v3, triangulate_polygon(v3), np.random.default_rng(2))


# --------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------
@pytest.mark.parametrize("verts, match", [
    ([(0, 0, 0), (1, 0, 0)], "at least 3"),
    ([], "shape|at least 3"),
    ([(0, 0), (1, 0), (0, 1)], "shape"),
    ([(0, 0, 0), (1, 1, 1), (2, 2, 2)], "zero area|collinear"),
    ([(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)], "zero area|collinear"),
    ([(0, 0, 0), (1, 0, 0), (1, 1, 0.1), (0, 1, 0)], "non-planar"),
    ([(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)], "self-intersecting"),  # bow-tie
    ([(0, 0, 0), (2, 0, 0), (2, 2, 0), (1, 0, 0), (0, 2, 0)], "self-intersecting"),  # touch
    ([(0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 1, 0)], "repeated"),
    ([(0, 0, 0), (2, 0, 0), (1, 0, 0), (1, 1, 0)], "self-intersecting"),  # spike
    ([(0, 0, 0), (1, 0, 0), (np.nan, 1, 0)], "finite"),
])
def test_degenerate_polygons_raise(verts, match):
    with pytest.raises(ValueError, match=match):
        triangulate_polygon(np.array(verts, dtype=float).reshape(len(verts), -1))


def test_star_with_figure_eight_raises():
    p2 = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, -1), (0, -1)], dtype=float)
    with pytest.raises(ValueError, match="self-intersecting"):
        triangulate_polygon(embed(p2, np.eye(3), np.zeros(3)))


# --------------------------------------------------------------------------
# Faces and OBJ reading
# --------------------------------------------------------------------------
def test_triangulate_faces_maps_indices():
    p2 = star(5)
    v = np.vstack([embed(p2, np.eye(3), np.zeros(3)),
                   [(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]])
    faces = [list(range(10)), [10, 11, 12], [10, 11, 12, 13]]
    tri = triangulate_faces(v, faces)
    assert tri.shape == (8 + 1 + 2, 3)
    assert set(tri[:8].ravel()) == set(range(10))
    assert np.array_equal(tri[8], [10, 11, 12])
    area = 0.5 * np.linalg.norm(np.cross(v[tri[:, 1]] - v[tri[:, 0]],
                                         v[tri[:, 2]] - v[tri[:, 0]]), axis=1)
    assert area[:8].sum() == pytest.approx(abs(shoelace(p2)), rel=1e-12)
    assert area[9:].sum() == pytest.approx(1.0)
    assert triangulate_faces(v, []).shape == (0, 3)


def test_triangulate_faces_errors_name_face():
    v = np.array([(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0)], dtype=float)
    with pytest.raises(ValueError, match="face 1"):
        triangulate_faces(v, [[0, 1, 3], [0, 1, 2]])
    with pytest.raises(ValueError, match="face 0.*out of range"):
        triangulate_faces(v, [[0, 1, 7]])
    tri = triangulate_faces(v, [[0, 1, 3], [0, 1, 2]], skip_degenerate=True)
    assert np.array_equal(tri, [[0, 1, 3]])


def test_read_obj_polygons(tmp_path):
    text = """# a comment
o thing
v 0 0 0
v 2 0 0
v 2 2 0 1.0
v 1 0.5 0
vt 0 0
vn 0 0 1
g group
usemtl red
v 0 2 0
f 1/1/1 2/1/1 3//1 4 \\
  5
s off
v 0 0 1
v 1 0 1
v 0 1 1
f -3 -2/1 -1//1  # relative indices
"""
    path = tmp_path / "mesh.obj"
    path.write_text(text)
    v, faces = read_obj_polygons(path)
    assert v.shape == (8, 3)
    assert np.allclose(v[3], (1, 0.5, 0))
    assert faces == [[0, 1, 2, 3, 4], [5, 6, 7]]
    tri = triangulate_faces(v, faces)
    assert tri.shape == (4, 3)
    area = 0.5 * np.linalg.norm(np.cross(v[tri[:, 1]] - v[tri[:, 0]],
                                         v[tri[:, 2]] - v[tri[:, 0]]), axis=1)
    # non-convex pentagon: 2x2 square minus the notch (2,2)-(1,0.5)-(0,2)
    assert area[:3].sum() == pytest.approx(4.0 - 1.5)
    assert area[3] == pytest.approx(0.5)


@pytest.mark.parametrize("body, match", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "start at 1"),
    ("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "references vertex 3"),
    ("v 0 0 0\nf -2 -1 1\n", "negative index"),
    ("v 0 0 0\nf 1 a 2\n", "bad face token"),
    ("v 0 0\n", "3 coordinates"),
])
def test_read_obj_errors(tmp_path, body, match):
    path = tmp_path / "bad.obj"
    path.write_text(body)
    with pytest.raises(ValueError, match=match):
        read_obj_polygons(path)
