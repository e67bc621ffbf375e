"""Element radiance -> radiance at surface points and facet vertices (method section 6)."""

import time

import numpy as np
import pytest

from mitsuba_discrad.display.point_radiance import (
    DEFAULT_RADIUS,
    ElementIndex,
    element_index,
    radiance_at,
)
from mitsuba_discrad.display.subdivide import adaptive_subdivide, mesh_edges, uniform_subdivide
from mitsuba_discrad.display.transfer import (
    corner_radiance,
    face_radiance_fn,
    vertex_normals,
    vertex_radiance,
)

LUM = np.array([0.2126, 0.7152, 0.0722])


def _ramp_ripple(radius):
    """Largest deviation (in voxel sizes) of the reconstruction of L = x over a regular grid of
    elements (one per voxel, unit voxels) from x itself, along a line between element rows."""
    g = np.arange(-10, 11) + 0.5
    X, Y = np.meshgrid(g, g)
    P = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    z = np.zeros(len(P), int)
    idx = ElementIndex(P, np.tile([0.0, 0.0, 1.0], (len(P), 1)), np.ones(len(P)), z, z, 1.0)
    x = np.linspace(-3, 3, 601)
    Q = np.column_stack([x, np.full_like(x, 0.3), np.zeros_like(x)])
    return float(np.abs(idx.radiance_at(Q, [0.0, 0.0, 1.0], 0, 0, P[:, 0], radius=radius)
                        - x).max())


def test_default_kernel_reproduces_a_ramp_without_voxel_ripple():
    # a kernel of one voxel holds a few centroids: flat spots around each, steps between
    # (0.10 voxel off a linear ramp); the default two voxels stay within 0.03 of it
    assert _ramp_ripple(1.0) > 0.08
    assert _ramp_ripple(DEFAULT_RADIUS) < 0.03


# -- synthetic elements ----------------------------------------------------------------------------


def plane_elements(h=0.1, n=20):
    """Two perpendicular one-sided planes meeting at x = 0: shape 0 (z = 0, normal +z, x > 0) and
    shape 1 (x = 0, normal +x, z > 0)."""
    c = (np.arange(n) + 0.5) * h
    X, Y = np.meshgrid(c, c, indexing="ij")
    p0 = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    p1 = np.column_stack([np.zeros(X.size), Y.ravel(), X.ravel()])
    p = np.concatenate([p0, p1])
    nrm = np.concatenate([np.tile([0, 0, 1.0], (len(p0), 1)), np.tile([1.0, 0, 0], (len(p1), 1))])
    area = np.full(len(p), h * h)
    shape = np.repeat([0, 1], len(p0))
    side = np.zeros(len(p), np.int8)
    # shape 0 radiance linear in x; shape 1 constant and dark
    L = np.concatenate([np.outer(1.0 + p0[:, 0], [1, 0.5, 0.25]),
                        np.tile([0.1, 0.1, 0.1], (len(p1), 1))])
    return p, nrm, area, shape, side, L, h


def test_linear_field_reproduced_inside_a_plane():
    p, nrm, area, shape, side, L, h = plane_elements()
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(0.5, 1.5, 50), rng.uniform(0.5, 1.5, 50), np.zeros(50)])
    for mode in ("restricted", "plain"):
        v = radiance_at(q, [0, 0, 1], 0, 0, p, nrm, area, shape, side, L, h, mode=mode)
        np.testing.assert_allclose(v[:, 0], 1 + q[:, 0], rtol=0.02)
        np.testing.assert_allclose(v[:, 1] / v[:, 0], 0.5)


def test_restricted_ignores_the_other_wall_at_a_corner():
    p, nrm, area, shape, side, L, h = plane_elements()
    q = np.array([[0.0, 1.0, 0.0], [0.02, 1.0, 0.0]])  # on the corner edge / next to it
    r = radiance_at(q, [0, 0, 1], 0, 0, p, nrm, area, shape, side, L, h)
    pl = radiance_at(q, [0, 0, 1], 0, 0, p, nrm, area, shape, side, L, h, mode="plain")
    assert (r[:, 0] > 1.0).all()  # only the lit floor (values 1 + x)
    assert (pl[:, 0] < 0.8).all()  # the dark wall pulls the plain average down
    # one-dimensional L works too
    r1 = radiance_at(q, [0, 0, 1], 0, 0, p, nrm, area, shape, side, L[:, 0], h)
    np.testing.assert_allclose(r1, r[:, 0])


def test_two_sided_wall_keeps_its_sides_apart():
    p, nrm, area, shape, side, L, h = plane_elements()
    f = shape == 0
    # a thin two-sided floor: back elements at the same places, flipped normals, dark
    P = np.concatenate([p[f], p[f]])
    N = np.concatenate([nrm[f], -nrm[f]])
    S = np.zeros(len(P), int)
    D = np.repeat([0, 1], f.sum())
    Lv = np.concatenate([np.ones((f.sum(), 3)), np.full((f.sum(), 3), 0.2)])
    A = np.full(len(P), h * h)
    q = np.array([[1.0, 1.0, 0.0]])
    front = radiance_at(q, [0, 0, 1], 0, 0, P, N, A, S, D, Lv, h)
    back = radiance_at(q, [0, 0, -1], 0, 1, P, N, A, S, D, Lv, h)
    plain = radiance_at(q, [0, 0, 1], 0, 0, P, N, A, S, D, Lv, h, mode="plain")
    np.testing.assert_allclose(front, 1.0)
    np.testing.assert_allclose(back, 0.2)
    np.testing.assert_allclose(plain, 0.6)


def test_fallbacks_never_nan():
    p, nrm, area, shape, side, L, h = plane_elements()
    # far above the floor: nothing within 4 h -> nearest floor element with a compatible normal
    q = np.array([[0.55, 0.55, 1.5], [5.0, 5.0, 0.0]])
    v = radiance_at(q, [0, 0, 1], 0, 0, p, nrm, area, shape, side, L, h)
    floor = np.flatnonzero(shape == 0)
    for k in range(2):
        near = floor[np.argmin(np.linalg.norm(p[floor] - q[k], axis=1))]
        np.testing.assert_allclose(v[k], L[near])
    # incompatible normal: nearest element of the shape and side anyway
    v = radiance_at(q[:1], [0, 0, -1], 0, 0, p, nrm, area, shape, side, L, h)
    assert np.isfinite(v).all()
    # a side with no element at all (back side of a one-sided shape): nearest of any shape
    v = radiance_at(np.array([[0.0, 0.55, 1.5]]), [0, 0, 1], 0, 1, p, nrm, area, shape, side, L,
                    h)
    near = np.argmin(np.linalg.norm(p - [0.0, 0.55, 1.5], axis=1))
    np.testing.assert_allclose(v[0], L[near])
    # the radius grows before falling back: 1.5 h off the plane still averages several elements
    v = radiance_at(np.array([[1.0, 1.0, 1.5 * h]]), [0, 0, 1], 0, 0, p, nrm, area, shape, side,
                    L, h)
    np.testing.assert_allclose(v[0, 0], 2.0, rtol=0.02)
    # no points, no elements
    assert radiance_at(np.zeros((0, 3)), [0, 0, 1], 0, 0, p, nrm, area, shape, side, L, h).shape \
        == (0, 3)
    idx = ElementIndex(np.zeros((0, 3)), np.zeros((0, 3)), [], [], [], h)
    np.testing.assert_array_equal(idx.radiance_at(q, [0, 0, 1], 0, 0, np.zeros((0, 3))), 0.0)


def test_index_is_cached_and_validated():
    p, nrm, area, shape, side, L, h = plane_elements()
    a = element_index(p, nrm, area, shape, side, h)
    assert element_index(p, nrm, area, shape, side, h) is a
    assert element_index(p.copy(), nrm, area, shape, side, h) is not a
    with pytest.raises(ValueError):
        a.radiance_at(p[:2], [0, 0, 1], 0, 0, L[:5])
    with pytest.raises(ValueError):
        a.radiance_at(p[:2], [0, 0, 1], 0, 0, L, mode="nope")


def test_cube_corner_does_not_average_across_edges():
    # a closed unit cube as one mesh, elements on each face with a per-face constant radiance
    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    h = 0.1
    c = (np.arange(10) + 0.5) * h
    P, N, Lv = [], [], []
    axes = [(0, 0.0, -1), (0, 1.0, 1), (1, 0.0, -1), (1, 1.0, 1), (2, 0.0, -1), (2, 1.0, 1)]
    for k, (ax, pos, sgn) in enumerate(axes):
        U, W = np.meshgrid(c, c, indexing="ij")
        pts = np.zeros((U.size, 3))
        others = [i for i in range(3) if i != ax]
        pts[:, others[0]], pts[:, others[1]], pts[:, ax] = U.ravel(), W.ravel(), pos
        n = np.zeros(3)
        n[ax] = sgn
        P.append(pts)
        N.append(np.tile(n, (len(pts), 1)))
        Lv.append(np.full((len(pts), 3), float(k + 1)))
    P, N, Lv = map(np.concatenate, (P, N, Lv))
    zero = np.zeros(len(P), int)
    idx = ElementIndex(P, N, np.full(len(P), h * h), zero, zero, h)
    C = corner_radiance(V, F, 0, idx, Lv)
    T = V[F]
    FN = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    for f in range(len(F)):
        ax = int(np.argmax(np.abs(FN[f])))
        k = [i for i, (a, pos, s) in enumerate(axes) if a == ax and np.sign(FN[f, ax]) == s][0]
        np.testing.assert_allclose(C[f], k + 1.0)  # each face keeps its own value at every corner

    class S:
        pass

    s = S()
    s.V, s.F, s.N = V, F, FN / np.linalg.norm(FN, axis=1, keepdims=True)
    vr = vertex_radiance(s, 0, idx, Lv)
    assert set(np.unique(np.round(vr, 9))) <= {1.0, 2.0, 3.0, 4.0, 5.0, 6.0}  # no blend
    vp = vertex_radiance(s, 0, idx, Lv, mode="plain")
    assert not set(np.unique(np.round(vp, 6))) <= {1.0, 2.0, 3.0, 4.0, 5.0, 6.0}
    vn = vertex_normals(V, F)  # area-weighted: points outwards, into the corner's octant
    np.testing.assert_allclose(np.linalg.norm(vn, axis=1), 1.0)
    assert (np.sign(vn) == np.sign(V - 0.5)).all()


# -- the Cornell box -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cornell():
    from mitsuba_discrad.solve.pipeline import Params, solve_scene

    r = solve_scene("cornell-box", Params(resolution=32))
    return r, ElementIndex.from_elements(r.elements)


def _shape(r, name):
    i = r.elements.shape_ids.index(name)
    return i, r.scene.shapes[i]


def test_vertex_radiance_matches_nearby_elements(cornell):
    r, idx = cornell
    e, h = r.elements, r.elements.grid.h
    from scipy.spatial import cKDTree

    for name in ("back", "red-wall"):
        si, s = _shape(r, name)
        V, F, _ = uniform_subdivide(s.V, s.F, h / 2)
        vr = vertex_radiance(s, si, idx, r.L, V=V, F=F)
        m = (e.shape == si) & (e.side == 0)
        lo, hi = s.V.min(0), s.V.max(0)
        thin = (hi - lo) < 0.02
        inside = np.all(thin | ((V > lo + 2 * h) & (V < hi - 2 * h)), axis=1)
        nb = cKDTree(e.p[m]).query_ball_point(V[inside], 1.5 * h)
        ref = np.array([np.average(r.L[m][j], axis=0, weights=e.area[m][j]) for j in nb])
        y, yr = vr[inside] @ LUM, ref @ LUM
        ok = yr > 1e-3
        rel = np.abs(y[ok] - yr[ok]) / yr[ok]
        print(f"{name}: {inside.sum()} interior vertices, relative difference to the 1.5 h "
              f"element mean: median {np.median(rel):.3f}, p95 {np.percentile(rel, 95):.3f}, "
              f"max {rel.max():.3f}; mean ratio {np.mean(y[ok] / yr[ok]):.4f}")
        assert np.median(rel) < 0.03
        assert np.percentile(rel, 95) < 0.08
        assert abs(np.mean(y[ok] / yr[ok]) - 1) < 0.02


def _corner_ratios(r, idx, si, s, mode):
    """Luminance of vertices on the floor/back-wall corner edge over those 2.5 h away."""
    h = r.elements.grid.h
    V, F, _ = uniform_subdivide(s.V, s.F, h / 2)
    vr = vertex_radiance(s, si, idx, r.L, mode=mode, V=V, F=F)
    if s.id == "floor":
        dist = np.abs(V[:, 2] - s.V[:, 2].max())
    else:
        dist = np.abs(V[:, 1] - s.V[:, 1].min())
    mid = (V[:, 0] > 0.15) & (V[:, 0] < 0.4)
    near = mid & (dist < 1e-9)
    far = mid & (np.abs(dist - 2.5 * h) < 0.3 * h)
    assert near.sum() > 10 and far.sum() > 10
    return (vr[near] @ LUM).mean() / (vr[far] @ LUM).mean()


def _element_ratio(r, si, s):
    e, h = r.elements, r.elements.grid.h
    m = (e.shape == si) & (e.side == 0) & (e.p[:, 0] > 0.15) & (e.p[:, 0] < 0.4)
    p, y = e.p[m], r.L[m] @ LUM
    d = np.abs(p[:, 2] - s.V[:, 2].max()) if s.id == "floor" else np.abs(p[:, 1] - s.V[:, 1].min())
    return y[d < h].mean() / y[(d >= 2 * h) & (d < 3 * h)].mean()


def test_no_seam_at_the_floor_back_wall_corner(cornell):
    r, idx = cornell
    for name in ("floor", "back"):
        si, s = _shape(r, name)
        rr = _corner_ratios(r, idx, si, s, "restricted")
        rp = _corner_ratios(r, idx, si, s, "plain")
        re = _element_ratio(r, si, s)
        print(f"{name} at the floor/back corner, corner/2.5h luminance: restricted {rr:.3f}, "
              f"plain {rp:.3f}, elements themselves (band 0 / band 2) {re:.3f}")
        assert rr > 0.9
        # follows the elements' own fall-off (within 7%: the band-0 elements' centroids move
        # with the sample lattice) far better than the plain average, which draws a seam
        assert abs(rr - re) < 0.07 and abs(rr - re) < abs(rp - re)
        assert abs(rp - rr) > 0.05


def test_no_nan_anywhere(cornell):
    r, idx = cornell
    h = r.elements.grid.h
    for i, s in enumerate(r.scene.shapes):
        for mode in ("restricted", "plain"):
            V, F, _ = uniform_subdivide(s.V, s.F, 2 * h)
            v = vertex_radiance(s, i, idx, r.L, mode=mode, V=V, F=F)
            assert np.isfinite(v).all() and (v >= 0).all()
            v = vertex_radiance(s, i, r.elements, r.L, mode=mode)  # Elements accepted too
            assert np.isfinite(v).all()
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.1, 0.7, (2000, 3))
    n = rng.normal(size=(2000, 3))
    v = idx.radiance_at(q, n, rng.integers(0, len(r.scene.shapes), 2000),
                        rng.integers(0, 2, 2000), r.L)
    assert np.isfinite(v).all()


def test_fallback_to_nearest_element_of_the_shape(cornell):
    r, idx = cornell
    e = r.elements
    si, s = _shape(r, "floor")
    q = np.array([[0.28, 0.27, 0.28]])  # mid-air, far from the floor
    v = idx.radiance_at(q, [0, 1, 0], si, 0, r.L)
    floor = np.flatnonzero((e.shape == si) & (e.side == 0) & (e.n @ [0, 1, 0] > 0.5))
    near = floor[np.argmin(np.linalg.norm(e.p[floor] - q, axis=1))]
    np.testing.assert_allclose(v[0], r.L[near])


def test_block_top_keeps_its_light_at_the_edges(cornell):
    """The tall block is one mesh (a box): its top corners must not average the dark sides."""
    r, idx = cornell
    si, s = _shape(r, "tall-block")
    C = corner_radiance(s.V, s.F, si, idx, r.L, N=s.N)
    top = s.N[:, 1] > 0.9
    sides = np.abs(s.N[:, 1]) < 0.1
    ytop = (C[top] @ LUM).mean()
    yside = (C[sides] @ LUM).mean()
    m = (r.elements.shape == si) & (r.elements.n[:, 1] > 0.9)
    yel = (r.L[m] @ LUM).mean()
    print(f"tall block corners: top {ytop:.3f} (top elements {yel:.3f}), sides {yside:.3f}")
    assert ytop > 0.8 * yel and ytop > 3 * yside


def test_adaptive_subdivision_of_a_cornell_wall(cornell):
    r, idx = cornell
    h = r.elements.grid.h
    si, s = _shape(r, "floor")
    fn = face_radiance_fn(si, s.N, idx, r.L)
    t = time.perf_counter()
    V, F, st = adaptive_subdivide(s.V, s.F, fn, min_size=h / 4, size_limit=h, sensitivity=2000,
                                  ids="original")
    dt = time.perf_counter() - t
    _, c = mesh_edges(F)
    assert set(np.unique(c)) <= {1, 2} and (c == 1).sum() < 0.05 * len(c)
    assert len(F) > 100 and not st["truncated"]
    v = vertex_radiance(s, si, idx, r.L, V=V, F=F)
    assert np.isfinite(v).all()
    # the refinement concentrates where the colour varies: under-block contact lines and
    # shadows get small faces, the open floor keeps big ones
    T = V[F]
    e = np.linalg.norm(T[:, 1] - T[:, 0], axis=1)
    print(f"floor: {len(F)} faces, {st['passes']} passes, {st['evaluations']} control points, "
          f"{dt:.2f} s; edge range {e.min():.4f}..{e.max():.4f} (h = {h:.4f})")
    assert e.max() > 8 * e.min()
    assert dt < 20


def _reference_radiance(Q, Nq, S, D, p, nrm, area, shape, side, L, h, mode, radius, min_cos):
    """The module docstring's rule by brute force over every element (ball sums at R, 2 R,
    4 R, then the nearest qualifying element): the reference of the compiled grid kernel."""
    Nq = Nq / np.maximum(np.linalg.norm(Nq, axis=1, keepdims=True), 1e-300)
    out = np.zeros((len(Q), L.shape[1]))
    for i, x in enumerate(Q):
        d2 = np.sum((p - x) ** 2, axis=1)
        own = (shape == S[i]) & (side == D[i])
        ok = own & (nrm @ Nq[i] > min_cos) if mode == "restricted" else np.ones(len(p), bool)
        for g in (1.0, 2.0, 4.0):
            R = radius * g * h
            w = np.where(ok & (d2 < R * R), area * (1.0 - d2 / R**2) ** 2, 0.0)
            if w.sum() > 0:
                out[i] = w @ L / w.sum()
                break
        else:
            pool = ok if mode == "plain" or ok.any() else own if own.any() else np.ones_like(own)
            out[i] = L[np.flatnonzero(pool)[np.argmin(d2[pool])]]
    return out


@pytest.mark.parametrize("mode", ["restricted", "plain"])
def test_grid_kernel_matches_the_brute_force_sums(mode):
    """The compiled grid walk (display/ball_kernels.py) gives the exact ball average: 2000
    elements of 4 shapes (shape 3 has no back side) with random normals, areas and 4-channel
    values around three planes, 1000 random points near and far, at radii 0.7, 2 and 5 voxels
    (counted once: each outcome, found at R, 2 R, 4 R or the nearest element, is taken by 280
    to 1700 of the 3000 point queries of a mode): equal to the brute-force sums within 1e-12
    relative (measured ~1e-15, the order of the sums)."""
    rng = np.random.default_rng(7)
    n, k, h = 2000, 1000, 0.05
    p = rng.random((n, 3))
    plane = rng.integers(0, 3, n)
    p[np.arange(n), plane] = 0.5 + 0.01 * rng.random(n)
    nrm = np.eye(3)[plane] * rng.choice([-1.0, 1.0], (n, 1)) + 0.7 * rng.normal(size=(n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    area = rng.random(n) * h * h
    shape = rng.integers(0, 4, n)
    side = np.where(shape == 3, 0, rng.integers(0, 2, n))
    L = rng.random((n, 4))
    Q = rng.random((k, 3)) * 1.2 - 0.1
    Q[np.arange(k // 2), rng.integers(0, 3, k // 2)] = 0.5 + 0.05 * rng.normal(size=k // 2)
    Nq = np.eye(3)[rng.integers(0, 3, k)] + 0.7 * rng.normal(size=(k, 3))
    S = rng.integers(0, 5, k)  # shape 4 has no element
    D = rng.integers(0, 2, k)
    idx = ElementIndex(p, nrm, area, shape, side, h)
    for radius in (0.7, 2.0, 5.0):
        got = idx.radiance_at(Q, Nq, S, D, L, mode, radius)
        want = _reference_radiance(Q, Nq, S, D, p, nrm, area, shape, side, L, h, mode, radius,
                                   0.5)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
