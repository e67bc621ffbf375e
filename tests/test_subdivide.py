"""Adaptive, conforming longest-edge subdivision (method section 7) and the colour distance."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from mitsuba_discrad.display.subdivide import (
    adaptive_subdivide,
    barycentric_lattice,
    color_distance,
    control_points,
    mesh_edges,
    split_decision,
    uniform_subdivide,
    weld_vertices,
)

QUAD_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float64)
QUAD_F = np.array([[0, 1, 2], [0, 2, 3]])


def cube():
    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
    # outward-wound quads (vertex index = 4x + 2y + z)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = []
    for a, b, c, d in quads:
        F += [(a, b, c), (a, c, d)]
    return V, np.array(F)


def jittered_plane(n=9, seed=1):
    rng = np.random.default_rng(seed)
    g = np.linspace(0, 1, n)
    P = np.array([(x, y) for x in g for y in g])
    inner = (P > 0).all(1) & (P < 1).all(1)
    P[inner] += rng.uniform(-0.3, 0.3, (inner.sum(), 2)) / (n - 1)
    tri = Delaunay(P).simplices
    V = np.column_stack([P, np.zeros(len(P))])
    # orient all counter-clockwise (normal +z)
    T = V[tri]
    c = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])[:, 2]
    tri[c < 0] = tri[c < 0][:, [0, 2, 1]]
    return V, tri


def areas(V, F):
    T = V[F]
    return 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)


def normals(V, F):
    T = V[F]
    c = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    return c / np.linalg.norm(c, axis=1, keepdims=True)


def longest(V, F):
    T = V[F]
    e = np.stack([T[:, 1] - T[:, 0], T[:, 2] - T[:, 1], T[:, 0] - T[:, 2]], 1)
    return np.linalg.norm(e, axis=2).max(1)


def t_junctions(V, F, tol=1e-9):
    """Number of (vertex, edge) pairs where the vertex lies inside an edge it is not an end of."""
    E, _ = mesh_edges(F)
    used = np.unique(F)
    P = V[used]
    bad = 0
    for s in range(0, len(E), 256):
        e = E[s:s + 256]
        a, b = V[e[:, 0]], V[e[:, 1]]
        ab = b - a
        L2 = np.einsum("ij,ij->i", ab, ab)
        ap = P[None, :, :] - a[:, None, :]
        t = np.einsum("ejc,ec->ej", ap, ab) / L2[:, None]
        foot = a[:, None, :] + t[..., None] * ab[:, None, :]
        dist = np.linalg.norm(P[None] - foot, axis=2)
        inside = (t > 1e-9) & (t < 1 - 1e-9) & (dist < tol * np.sqrt(L2)[:, None])
        endpoint = (used[None, :] == e[:, :1]) | (used[None, :] == e[:, 1:])
        bad += int((inside & ~endpoint).sum())
    return bad


def check_conforming(V0, F0, V, F, closed=False):
    E0, c0 = mesh_edges(F0)
    E, c = mesh_edges(F)
    assert set(np.unique(c)) <= ({2} if closed else {1, 2})
    # boundary edges lie on the input's boundary edges
    B0 = E0[c0 == 1]
    for u, w in E[c == 1]:
        p, q = V[u], V[w]
        ok = False
        for a, b in B0:
            ab = V0[b] - V0[a]
            n = np.linalg.norm(ab)
            if (np.linalg.norm(np.cross(p - V0[a], ab)) < 1e-12 * n
                    and np.linalg.norm(np.cross(q - V0[a], ab)) < 1e-12 * n):
                ok = True
                break
        assert ok
    assert t_junctions(V, F) == 0
    np.testing.assert_allclose(areas(V, F).sum(), areas(V0, F0).sum(), rtol=1e-12)
    # every face keeps the winding of its parent
    assert len(np.unique(F, axis=0)) == len(F)


def step_fn(x0=0.37):
    def fn(p, f):
        return np.where((p[:, 0] > x0)[:, None], 1.0, 0.1) * np.ones(3)

    return fn


# -- colour distance -------------------------------------------------------------------------------


def test_color_distance_uniform_change_closer_than_single_channel():
    X = np.array([0.3, 0.4, 0.5])
    for t in (0.01, 0.1, 0.3):  # (t, t, t) -> t; (t, 0, 0) -> t / 3 + t sqrt(6) / 3
        uniform = color_distance(X + t, X)
        single = color_distance(X + np.array([t, 0, 0]), X)
        single_b = color_distance(X - np.array([0, 0, t]), X)
        assert uniform < single and uniform < single_b
        np.testing.assert_allclose(uniform, t)
        np.testing.assert_allclose(single, t / 3 + t * np.sqrt(6) / 3)


def test_color_distance_is_not_max_nor_l1():
    X = np.array([0.2, 0.5, 0.7])
    for D in (np.array([0.1, 0.0, 0.0]), np.array([0.1, -0.05, 0.02]),
              np.array([0.0, 0.3, -0.1])):
        d = color_distance(X + D, X)
        assert not np.isclose(d, np.abs(D).max())
        assert not np.isclose(d, np.abs(D).sum())
    # the max-channel distance cannot tell (t,t,t) from (t,0,0); L1 calls (t,t,t) farther
    t = 0.1
    u, s = color_distance(X + t, X), color_distance(X + [t, 0, 0], X)
    assert not np.isclose(u, s)
    assert u < s
    assert not np.isclose(u, 3 * t)


def test_color_distance_metric_basics():
    rng = np.random.default_rng(0)
    X, Y = rng.random((100, 3)), rng.random((100, 3))
    d = color_distance(X, Y)
    assert d.shape == (100,)
    np.testing.assert_allclose(d, color_distance(Y, X))
    assert (d > 0).all()
    np.testing.assert_array_equal(color_distance(X, X), 0.0)
    # broadcasting (pairwise)
    assert color_distance(X[:, None], Y[None]).shape == (100, 100)


# -- control points --------------------------------------------------------------------------------


def test_control_points_lattice():
    tri = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 1]], np.float64)
    P = control_points(tri, 3)
    assert P.shape == (10, 3)
    for c in tri:  # corners included
        assert np.min(np.linalg.norm(P - c, axis=1)) < 1e-15
    np.testing.assert_allclose(P.mean(0), tri.mean(0))
    B = barycentric_lattice(3)
    assert (B >= 0).all() and np.allclose(B.sum(1), 1)
    assert control_points(tri, 1).shape == (3, 3)
    assert control_points(np.stack([tri, tri + 1]), 2).shape == (2, 6, 3)
    with pytest.raises(ValueError):
        barycentric_lattice(0)


def test_split_criterion_large_and_small():
    pts = np.array([[[0, 0, 0], [1, 0, 0]]], np.float64)  # l = 1
    col = np.array([[[0, 0, 0], [0.1, 0.1, 0.1]]])  # d = 0.1
    kw = dict(min_size=0.0, longest=np.array([1.0]))
    # large (l >= sigma): s d l = 20 * 0.1 * 1 = 2 > 1
    assert split_decision(pts, col, size_limit=0.5, sensitivity=20, **kw)[0][0]
    assert not split_decision(pts, col, size_limit=0.5, sensitivity=5, **kw)[0][0]
    # small (l < sigma): s d sigma = 5 * 0.1 * 4 = 2 > 1
    assert split_decision(pts, col, size_limit=4.0, sensitivity=5, **kw)[0][0]
    assert not split_decision(pts, col, size_limit=1.5, sensitivity=5, **kw)[0][0]
    # min_size
    assert not split_decision(pts, col, size_limit=0.5, sensitivity=20, min_size=2.0,
                              longest=np.array([1.0]))[0][0]


# -- conforming bisection --------------------------------------------------------------------------


def test_uniform_subdivide_quad():
    V, F, st = uniform_subdivide(QUAD_V, QUAD_F, 0.1)
    assert longest(V, F).max() <= 0.1
    check_conforming(QUAD_V, QUAD_F, V, F)
    np.testing.assert_allclose(normals(V, F), np.tile([0, 0, 1.0], (len(F), 1)), atol=1e-12)
    assert len(F) == 512  # right isosceles halving: 2 * 2^8
    # the input vertices come first, unchanged
    np.testing.assert_array_equal(V[:4], QUAD_V)


def test_uniform_subdivide_jittered_and_closed():
    V0, F0 = jittered_plane()
    V, F, _ = uniform_subdivide(V0, F0, 0.04)
    assert longest(V, F).max() <= 0.04
    check_conforming(V0, F0, V, F)
    C0, CF = cube()
    V, F, st = uniform_subdivide(C0, CF, 0.3)
    check_conforming(C0, CF, V, F, closed=True)
    # normals still point outwards
    c = V[F].mean(1) - 0.5
    assert (np.einsum("ij,ij->i", normals(V, F), c) > 0).all()


def test_adaptive_uniform_radiance_never_splits():
    V0, F0 = jittered_plane()
    V, F, st = adaptive_subdivide(V0, F0, lambda p, f: np.full((len(p), 3), 0.7),
                                  min_size=1e-4, size_limit=0.01, sensitivity=1e6)
    assert st["splits"] == 0 and len(F) == len(F0)
    np.testing.assert_array_equal(F, F0)
    np.testing.assert_array_equal(V, V0)


def test_adaptive_step_refines_only_near_the_step():
    x0 = 0.37
    V, F, st = adaptive_subdivide(QUAD_V, QUAD_F, step_fn(x0), min_size=0.01, size_limit=0.05,
                                  sensitivity=100)
    check_conforming(QUAD_V, QUAD_F, V, F)
    T = V[F]
    dist = np.abs(T[:, :, 0] - x0).min(1)  # nearest corner's distance to the step
    size = longest(V, F)
    near, far = size[dist < 0.02], size[dist > 0.3]
    assert len(near) and len(far)
    assert near.max() < far.min()
    assert near.max() <= 0.05 and far.min() >= 0.1
    # faces crossing the step are down to min_size (longest edge < 2 * min_size)
    cross = (T[:, :, 0].min(1) < x0) & (T[:, :, 0].max(1) > x0)
    assert cross.any() and size[cross].max() < 2 * 0.01
    assert st["min_split_edge"] >= 0.01
    assert len(F) < 0.2 * (1 / 0.01) ** 2 * 2  # far fewer than a uniform mesh at min_size


def test_adaptive_min_size_respected():
    for ms in (0.05, 0.02):
        V, F, st = adaptive_subdivide(QUAD_V, QUAD_F, step_fn(), min_size=ms, size_limit=0.01,
                                      sensitivity=1e6)
        assert st["min_split_edge"] >= ms
        # a bisected face's children keep a longest edge >= half the parent's
        assert longest(V, F).min() >= ms / 2 - 1e-15


def test_adaptive_closed_mesh_conforming():
    C0, CF = cube()

    def fn(p, f):
        r = np.linalg.norm(p - np.array([0.8, 1.0, 0.3]), axis=1)
        return (np.exp(-8 * r) + 0.1)[:, None] * np.array([1.0, 0.6, 0.3])

    V, F, st = adaptive_subdivide(C0, CF, fn, min_size=0.03, size_limit=0.05, sensitivity=200)
    assert st["splits"] > 50
    check_conforming(C0, CF, V, F, closed=True)


def test_adaptive_jittered_mesh_conforming():
    V0, F0 = jittered_plane(7, seed=3)

    def fn(p, f):
        v = 0.5 + 0.5 * np.sin(9 * p[:, 0]) * np.cos(7 * p[:, 1])
        return np.column_stack([v, v ** 2, 1 - v])

    V, F, st = adaptive_subdivide(V0, F0, fn, min_size=0.02, size_limit=0.05, sensitivity=40)
    assert st["splits"] > 50
    check_conforming(V0, F0, V, F)


def test_adaptive_face_ids():
    seen = {}

    def fn(p, f):
        seen.setdefault("n", []).append(f.max())
        return step_fn()(p, f)

    V, F, st = adaptive_subdivide(QUAD_V, QUAD_F, fn, min_size=0.05, size_limit=0.05,
                                  sensitivity=100, ids="original")
    assert max(seen["n"]) <= 1
    assert st["origin"].shape == (len(F),) and set(np.unique(st["origin"])) <= {0, 1}
    # each output face lies in its origin face (same plane here; check containment via area)
    for k in (0, 1):
        np.testing.assert_allclose(areas(V, F[st["origin"] == k]).sum(), 0.5, rtol=1e-12)

    def fn2(p, f):
        seen.setdefault("c", []).append((f.max(), len(p)))
        return step_fn()(p, f)

    V, F, st = adaptive_subdivide(QUAD_V, QUAD_F, fn2, min_size=0.05, size_limit=0.05,
                                  sensitivity=100, ids="current")
    assert max(m for m, _ in seen["c"]) > 1  # current face ids grow with the mesh


def test_adaptive_max_faces():
    V, F, st = adaptive_subdivide(QUAD_V, QUAD_F, step_fn(), min_size=1e-6, size_limit=0.01,
                                  sensitivity=1e6, max_faces=500)
    assert st["truncated"]
    assert len(F) < 700
    check_conforming(QUAD_V, QUAD_F, V, F)


def test_weld_vertices_connects_duplicates():
    # the quad with its two triangles not sharing vertex indices
    V = np.concatenate([QUAD_V[[0, 1, 2]], QUAD_V[[0, 2, 3]]])
    F = np.array([[0, 1, 2], [3, 4, 5]])
    E, c = mesh_edges(F)
    assert (c == 1).all()
    V2, F2, idx = weld_vertices(V, F)
    assert len(V2) == 4
    _, c2 = mesh_edges(F2)
    assert sorted(c2) == [1, 1, 1, 1, 2]


def test_uniform_subdivide_is_fast_enough():
    import time

    t = time.perf_counter()
    V, F, st = uniform_subdivide(QUAD_V, QUAD_F, 1 / 256)
    assert longest(V, F).max() <= 1 / 256 and len(F) >= 2 * 256 ** 2
    assert time.perf_counter() - t < 10


def test_interpolation_criterion_ignores_linear_gradients():
    """A linear colour ramp is reproduced exactly by Gouraud shading: the interpolation
    criterion leaves it alone while the seed's (farthest colours apart) refines it."""
    from mitsuba_discrad.display.subdivide import adaptive_subdivide

    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])

    def ramp(p, f):
        return np.repeat(0.2 + 0.6 * p[:, :1], 3, axis=1)

    def step(p, f):
        return np.repeat(np.where(p[:, :1] > 0.37, 1.0, 0.1), 3, axis=1)

    kw = dict(min_size=0.05, size_limit=0.2, sensitivity=10.0)
    _, F_lin, _ = adaptive_subdivide(V, F, ramp, criterion="interpolation", **kw)
    _, F_seed, _ = adaptive_subdivide(V, F, ramp, criterion="seed", **kw)
    _, F_step, _ = adaptive_subdivide(V, F, step, criterion="interpolation", **kw)
    assert len(F_lin) == 2 and len(F_seed) > 2 and len(F_step) > 20


# -- the compiled bisection against the vectorised rounds it replaced ----------------------------


def numpy_bisect(V, F, origin, want):
    """One :meth:`_Mesh.bisect` call as the vectorised numpy rounds computed it (the edge table
    rebuilt by ``np.unique`` every round, the closure by passes over every face)."""
    V, F = np.array(V, np.float64), np.array(F, np.int64)
    want = np.array(want, bool)
    while want.any():
        a, b = F, np.roll(F, -1, axis=1)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * len(V) + hi
        ukey, first, inv = np.unique(key.ravel(), return_index=True, return_inverse=True)
        eid = inv.reshape(-1, 3)
        d = V[hi.ravel()[first]] - V[lo.ravel()[first]]
        L2 = np.einsum("ij,ij->i", d, d)[eid]
        r = np.arange(len(F))
        best = np.zeros(len(F), np.int64)
        for j in (1, 2):
            lb, kb = L2[r, best], key[r, best]
            best = np.where((L2[:, j] > lb) | ((L2[:, j] == lb) & (key[:, j] > kb)), j, best)
        is_long = np.zeros((len(F), 3))
        is_long[r, best] = 1
        terminal = (np.bincount(eid.ravel(), is_long.ravel(), len(ukey))
                    == np.bincount(eid.ravel(), minlength=len(ukey)))
        le = eid[r, best]
        marked, edge_mark = want.copy(), np.zeros(len(ukey), bool)
        while True:
            edge_mark[le[marked]] = True
            grown = marked | edge_mark[eid].any(axis=1)
            if (grown == marked).all():
                break
            marked = grown
        faces = np.flatnonzero((edge_mark & terminal)[le])
        edges, one = np.unique(le[faces], return_index=True)
        j = best[faces]
        fa, fb, fc = F[faces, j], F[faces, (j + 1) % 3], F[faces, (j + 2) % 3]
        vid = np.full(len(ukey), -1)
        vid[edges] = len(V) + np.arange(len(edges))
        V = np.concatenate([V, 0.5 * (V[fa[one]] + V[fb[one]])])
        mid = vid[le[faces]]
        F = np.concatenate([F, np.column_stack([mid, fb, fc])])
        F[faces] = np.column_stack([fa, mid, fc])
        origin = np.concatenate([origin, origin[faces]])
        want[faces] = False
        want = np.concatenate([want, np.zeros(len(faces), bool)])
    return V, F, origin


def book():
    """Three quads sharing one edge (non-manifold) and a triangle hanging off one of them."""
    V = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 1], [0, 1, 0], [0, 1, 1],
                  [-1, -1, 0], [-1, -1, 1], [2, 2, 2]], np.float64)
    F = np.array([[0, 2, 3], [0, 3, 1], [0, 4, 5], [0, 5, 1], [0, 1, 7], [0, 7, 6], [2, 3, 8]])
    return V, F


@pytest.mark.parametrize("mesh", [jittered_plane, cube, book])
def test_compiled_bisection_matches_numpy_rounds(mesh):
    """The compiled rounds (``bisect_kernels``) give the vectorised rounds' mesh, vertex for
    vertex and face for face, over successive random requests (non-manifold edges included)."""
    from mitsuba_discrad.display.subdivide import _Mesh

    V, F = mesh()
    m, origin = _Mesh(V, F), np.arange(len(F))
    rng = np.random.default_rng(4)
    for _ in range(5):
        want = rng.random(m.nf) < 0.3
        V, F, origin = numpy_bisect(V, F, origin, want)
        fresh = m.bisect(want)
        V2, F2, o2 = m.arrays()
        np.testing.assert_array_equal(V2, V)
        np.testing.assert_array_equal(F2, F)
        np.testing.assert_array_equal(o2, origin)
        assert len(fresh) == len(F) and fresh[len(want):].all()


def test_subdivide_many_is_each_alone():
    """:func:`adaptive_subdivide_many` gives every mesh exactly what it gets alone (an empty mesh
    and a per-mesh face budget included); ``face_ids`` index each mesh's own faces."""
    from mitsuba_discrad.display.subdivide import adaptive_subdivide_many

    meshes = [cube(), (np.zeros((0, 3)), np.zeros((0, 3), int)), jittered_plane(), book()]
    meshes = [(V + [3.0 * i, 0, 0], F) for i, (V, F) in enumerate(meshes)]

    def fn(p, f, m):
        return np.column_stack([np.cos(1.3 * f + m), np.sin(5 * p[:, 1]), p[:, 2]])

    for ids in ("current", "original"):
        for max_faces in (10**6, 300):
            kw = dict(min_size=0.02, size_limit=0.05, sensitivity=30, ids=ids,
                      max_faces=max_faces, criterion="interpolation")
            many = adaptive_subdivide_many(meshes, fn, **kw)
            for i, (V, F) in enumerate(meshes):
                V1, F1, st1 = adaptive_subdivide(V, F, lambda p, f, i=i: fn(p, f, i), **kw)
                V2, F2, st2 = many[i]
                np.testing.assert_array_equal(V2, V1)
                np.testing.assert_array_equal(F2, F1)
                np.testing.assert_array_equal(st2.pop("origin"), st1.pop("origin"))
                st1.pop("seconds"), st2.pop("seconds")
                assert st2 == st1
            assert any(st["truncated"] for _, _, st in many) == (max_faces == 300)
