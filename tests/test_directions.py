"""Tests of the discrete-sphere direction set (mitsuba_discrad.directions).

Reference values
----------------
Hand counts (ball B_R = {v : |v|^2 <= R^2}, Sigma_R = its voxels with a
6-neighbour outside):

* R = 1   : B = origin + 6 axis voxels; the origin is interior, so D = 6
            (the axis voxels), each with 5 outer surfels -> F = 30, each
            direction weighs 4*pi/6.
* R = 1.5 : B = 1 + 6 + 12 voxels (|v|^2 in {0, 1, 2}); all but the origin
            touch the outside ((2,0,0) resp. (1,1,1) are out) -> D = 6 + 12 = 18.
            An axis voxel (1,0,0) owns only its +x face (its 4 side neighbours
            (1,+-1,0), (1,0,+-1) are in B), a unit square at distance 1.5 on
            the axis: 4*asin(1/(1+4*1.5^2)) = 4*asin(0.1) sr.  An edge voxel
            (1,1,0) owns 4 faces (+x, +y, +-z) -> F = 6*1 + 12*4 = 54.
* R = 2   : B = 1 + 6 + 12 + 8 + 6 = 33 voxels; the axis voxels (1,0,0) are
            now interior -> D = 12 (1,1,0) + 8 (1,1,1) + 6 (2,0,0) = 26,
            F = 12*2 + 8*3 + 6*5 = 78.

Measured direction counts D (full set): R=1:6, 1.5:18, 2:26, 3:90, 4:134,
4.5:186, 5:222, 6:354, 8:606, 10:978, 12:1410, 16:2546, 20:4026, 32:10470;
D/R^2 tends to ~10.3 (D ~ 10 R^2).

Measured worst-case |hemisphere_cos_sum - 1| over 2000 random unit normals
(numpy default_rng(20240601)) together with 13 axis/diagonal normals:
R=2: 7.15e-2, R=4: 1.47e-2, R=8: 5.24e-3, R=12: 3.21e-3 (about 0.04/R).
"""

from __future__ import annotations

import ast
import math
import time
from pathlib import Path

import numpy as np
import pytest

from mitsuba_discrad.transport import directions as dirmod
from mitsuba_discrad.transport.directions import (
    direction_count,
    discrete_sphere,
    hemisphere_cos_sum,
    outer_surfels,
    radius_for_count,
    sphere_voxels,
)
from mitsuba_discrad.transport.solid_angles import surfel_solid_angle, triangle_solid_angle

FOUR_PI = 4.0 * math.pi
RADII = (1, 1.5, 2, math.sqrt(3), 2.5, 3, 4, 4.5, 6, 7.3, 10, 12, 16)


# ---------------------------------------------------------------------------
# Solid angle formula
# ---------------------------------------------------------------------------


def test_triangle_octant():
    # The octant triangle (e_x, e_y, e_z) subtends 1/8 of the sphere.
    octant = pytest.approx(math.pi / 2, rel=1e-14)
    assert triangle_solid_angle([1, 0, 0], [0, 1, 0], [0, 0, 1]) == octant
    # Scaling the vertices does not change the solid angle.
    assert triangle_solid_angle([3, 0, 0], [0, 0.5, 0], [0, 0, 7]) == octant


def _girard(a, b, c):
    """Spherical excess (Girard) of the triangle projected on the unit sphere."""
    a, b, c = (np.asarray(p, float) / np.linalg.norm(p) for p in (a, b, c))

    def angle(p, q, r):  # angle at vertex p
        t1 = q - np.dot(q, p) * p
        t2 = r - np.dot(r, p) * p
        return math.acos(np.clip(np.dot(t1, t2) / (np.linalg.norm(t1) * np.linalg.norm(t2)), -1, 1))

    return angle(a, b, c) + angle(b, c, a) + angle(c, a, b) - math.pi


def test_triangle_matches_girard_excess():
    rng = np.random.default_rng(7)
    a, b, c = rng.normal(size=(3, 200, 3))
    got = triangle_solid_angle(a, b, c)
    assert got.shape == (200,)
    want = np.array([_girard(a[i], b[i], c[i]) for i in range(200)])
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-10)


def test_unit_cube_face_from_centre():
    # Each face of the unit cube centred on the origin subtends 4*pi/6.
    for axis in range(3):
        for sign in (1, -1):
            got = surfel_solid_angle((0, 0, 0), axis, sign)
            assert float(got) == pytest.approx(FOUR_PI / 6, rel=1e-14)


def test_cube_face_from_vertex():
    # Seen from one of its corners, each of the 3 far faces of a cube subtends pi/6.
    got = surfel_solid_angle((0.5, 0.5, 0.5), 0, 1)
    assert float(got) == pytest.approx(math.pi / 6, rel=1e-14)


def test_square_on_axis_closed_form():
    # Unit square centred on the axis at distance d: 4*asin(1 / (1 + 4 d^2)).
    for k in range(1, 6):
        d = k + 0.5
        got = float(surfel_solid_angle((k, 0, 0), 0, 1))
        assert got == pytest.approx(4 * math.asin(1 / (1 + 4 * d * d)), rel=1e-13)


# ---------------------------------------------------------------------------
# Structure of the direction set
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("R", (1.5, 2, 3, 4.5, 6, 10, 16, 24))
def test_weights_sum_to_four_pi(R):
    omega, dOmega = discrete_sphere(R)
    assert abs(dOmega.sum() - FOUR_PI) <= 1e-6 * FOUR_PI
    # In fact exact to rounding.
    assert math.fsum(dOmega) == pytest.approx(FOUR_PI, rel=1e-13)
    _, _, a = outer_surfels(R)
    assert math.fsum(a) == pytest.approx(FOUR_PI, rel=1e-13)
    assert np.all(dOmega > 0) and np.all(a > 0)


@pytest.mark.parametrize("R", RADII)
def test_shapes_units_order(R):
    omega, dOmega = discrete_sphere(R)
    D = len(omega)
    assert omega.shape == (D, 3) and dOmega.shape == (D,)
    assert omega.dtype == np.float64 and dOmega.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(omega, axis=1), 1.0, rtol=0, atol=1e-15)
    v = sphere_voxels(R)
    assert v.shape == (D, 3) and v.dtype == np.int64
    # omega = v / |v|, lexicographically sorted, no duplicates.
    np.testing.assert_allclose(omega, v / np.linalg.norm(v, axis=1)[:, None], rtol=0, atol=1e-15)
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    np.testing.assert_array_equal(order, np.arange(D))
    assert len(np.unique(v, axis=0)) == D
    # Sigma_R definition: inside the ball, with a 6-neighbour outside.
    R2 = math.floor(R * R * (1 + 1e-12))
    s = (v * v).sum(1)
    assert np.all(s <= R2)
    assert np.all(s + 2 * np.abs(v).max(1) + 1 > R2)
    assert D == direction_count(R)


def test_sigma_brute_force():
    # Independent brute-force Sigma_R (and outer surfel count) for a few radii.
    nbrs = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    for R in (1, 2.2, 3.7, 5):
        r = int(R) + 1
        g = np.stack(np.meshgrid(*[np.arange(-r, r + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
        g = g[(g * g).sum(-1) <= R * R]
        nb = g[:, None, :] + nbrs[None]
        out = (nb * nb).sum(-1) > R * R  # (n, 6): neighbour outside the ball
        sigma = g[out.any(1)]
        order = np.lexsort((sigma[:, 2], sigma[:, 1], sigma[:, 0]))
        np.testing.assert_array_equal(sphere_voxels(R), sigma[order])
        assert len(outer_surfels(R)[0]) == int(out.sum())


def test_hand_counts():
    # R = 1: the 6 axis voxels, 5 outer faces each, 4*pi/6 each.
    omega, dOmega = discrete_sphere(1)
    assert len(omega) == 6 and direction_count(1) == 6
    assert len(outer_surfels(1)[2]) == 30
    np.testing.assert_allclose(dOmega, FOUR_PI / 6, rtol=1e-14)
    np.testing.assert_array_equal(np.abs(omega).sum(1), 1.0)

    # R = 1.5: 6 axis + 12 edge-diagonal voxels, F = 54.
    v = sphere_voxels(1.5)
    omega, dOmega = discrete_sphere(1.5)
    assert len(v) == 18 and direction_count(1.5) == 18
    assert len(outer_surfels(1.5)[2]) == 54
    nz = (v != 0).sum(1)
    assert (nz == 1).sum() == 6 and (nz == 2).sum() == 12
    axis_w = 4 * math.asin(0.1)
    np.testing.assert_allclose(dOmega[nz == 1], axis_w, rtol=1e-13)
    np.testing.assert_allclose(dOmega[nz == 2], (FOUR_PI - 6 * axis_w) / 12, rtol=1e-13)

    # R = 2: 12 (1,1,0) + 8 (1,1,1) + 6 (2,0,0) = 26 directions, F = 78.
    v = sphere_voxels(2)
    assert len(v) == 26 and direction_count(2) == 26
    assert len(outer_surfels(2)[2]) == 78
    a = np.sort(np.abs(v), axis=1)
    kind, cnt = np.unique(a, axis=0, return_counts=True)
    kinds = {tuple(int(i) for i in x): int(c) for x, c in zip(kind, cnt, strict=True)}
    assert kinds == {(0, 1, 1): 12, (1, 1, 1): 8, (0, 0, 2): 6}


def test_measured_counts():
    table = {1: 6, 1.5: 18, 2: 26, 3: 90, 4: 134, 4.5: 186, 5: 222, 6: 354,
             8: 606, 10: 978, 12: 1410, 16: 2546, 20: 4026, 32: 10470}
    for R, D in table.items():
        assert direction_count(R) == D, R
    assert len(discrete_sphere(16)[0]) == 2546


def test_count_grows_like_r_squared():
    Rs = np.array([4, 6, 8, 12, 16, 24, 32, 48])
    ratios = np.array([direction_count(R) for R in Rs]) / Rs**2
    # D / R^2 stays in a narrow band and tends to ~10.3 (D ~ 10 R^2).
    assert np.all((ratios > 8.0) & (ratios < 10.6)), ratios
    assert abs(ratios[-1] - 10.3) < 0.2
    # Only floor(R^2) matters.
    assert direction_count(2.0) == direction_count(2.2) == direction_count(math.sqrt(5) - 1e-9)
    assert direction_count(math.sqrt(5)) != direction_count(2.0)


# ---------------------------------------------------------------------------
# Antipodal symmetry and the half set
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("R", RADII)
def test_antipodal_symmetry(R):
    omega, dOmega = discrete_sphere(R)
    # Lexicographic order + central symmetry: the antipode of row i is row D-1-i.
    np.testing.assert_array_equal(omega[::-1], -omega)
    np.testing.assert_array_equal(dOmega[::-1], dOmega)
    # And the unsymmetrised per-surfel sums agree with the weights.
    vox, nrm, a = outer_surfels(R)
    v = sphere_voxels(R)
    idx = {tuple(x): i for i, x in enumerate(v)}
    w = np.zeros(len(v))
    np.add.at(w, [idx[tuple(x)] for x in vox], a)
    np.testing.assert_allclose(w, dOmega, rtol=1e-13)
    # Each surfel separates its voxel from an outside voxel.
    R2 = math.floor(R * R * (1 + 1e-12))
    assert np.all(((vox + nrm) ** 2).sum(1) > R2)


@pytest.mark.parametrize("R", RADII)
def test_half_set(R):
    omega, dOmega = discrete_sphere(R)
    h_omega, h_dOmega = discrete_sphere(R, half=True)
    D = len(omega)
    assert D % 2 == 0 and len(h_omega) == D // 2 and h_dOmega.shape == (D // 2,)
    assert math.fsum(h_dOmega) == pytest.approx(2 * math.pi, rel=1e-13)
    hv = sphere_voxels(R, half=True)
    first = hv[np.arange(len(hv)), np.argmax(hv != 0, axis=1)]
    assert np.all(first > 0)
    # The full set is omega U -omega with equal weights.
    full_o = np.concatenate([h_omega, -h_omega])
    full_w = np.concatenate([h_dOmega, h_dOmega])
    fv = np.concatenate([hv, -hv])
    order = np.lexsort((fv[:, 2], fv[:, 1], fv[:, 0]))
    np.testing.assert_array_equal(full_o[order], omega)
    np.testing.assert_array_equal(full_w[order], dOmega)


# ---------------------------------------------------------------------------
# Cosine-weighted hemisphere sum
# ---------------------------------------------------------------------------

_SPECIAL_NORMALS = np.array(
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1],
     [1, 1, 0], [1, 0, 1], [0, 1, 1], [1, 1, 1], [-1, 1, 1], [1, -1, -1], [1, 2, 3]],
    dtype=float,
)


def _normals():
    rng = np.random.default_rng(20240601)
    n = rng.normal(size=(2000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    return np.concatenate([n, _SPECIAL_NORMALS / np.linalg.norm(_SPECIAL_NORMALS, axis=1)[:, None]])


# Measured worst-case |sum - 1| (2000 random + 13 axis/diagonal normals):
#   R=2: 7.15e-2, R=4: 1.47e-2, R=8: 5.24e-3, R=12: 3.21e-3
# The bounds below leave ~15% headroom.
_HEMI_BOUNDS = {2: 0.082, 4: 0.017, 8: 0.006, 12: 0.0037}


def test_hemisphere_cos_sum_bounds():
    normals = _normals()
    worst = {}
    for R, bound in _HEMI_BOUNDS.items():
        omega, dOmega = discrete_sphere(R)
        h = hemisphere_cos_sum(omega, dOmega, normals)
        assert h.shape == (len(normals),) and h.dtype == np.float64
        worst[R] = float(np.abs(h - 1).max())
        assert worst[R] < bound, (R, worst[R])
        # Mean error is much smaller than the worst case.
        assert float(np.abs(h - 1).mean()) < bound / 2
    # The error shrinks with R.
    ws = [worst[R] for R in sorted(worst)]
    assert all(a > b for a, b in zip(ws[:-1], ws[1:], strict=True)), worst


def test_hemisphere_cos_sum_exact_cases():
    # R = 1: for n = e_z only the +z voxel counts: (4*pi/6) * 1 / pi = 2/3.
    omega, dOmega = discrete_sphere(1)
    assert float(hemisphere_cos_sum(omega, dOmega, [0, 0, 1])[0]) == pytest.approx(2 / 3, rel=1e-14)
    # Before dividing by pi the sum approaches pi; it is unchanged by normal scaling,
    # and h(n) = h(-n) by antipodal symmetry.
    omega, dOmega = discrete_sphere(12)
    n = _normals()[:50]
    h = hemisphere_cos_sum(omega, dOmega, n)
    np.testing.assert_allclose(h * math.pi, math.pi, rtol=4e-3)
    np.testing.assert_allclose(hemisphere_cos_sum(omega, dOmega, 3.5 * n), h, rtol=1e-13)
    np.testing.assert_allclose(hemisphere_cos_sum(omega, dOmega, -n), h, rtol=1e-12)
    with pytest.raises(ValueError):
        hemisphere_cos_sum(omega, dOmega, [0, 0, 0])
    with pytest.raises(ValueError):
        hemisphere_cos_sum(omega, dOmega[:-1], [0, 0, 1])


# ---------------------------------------------------------------------------
# Count <-> radius, caching, validation, speed, dependencies
# ---------------------------------------------------------------------------


def test_radius_for_count():
    assert radius_for_count(1) == 1.0
    assert radius_for_count(6) == 1.0
    assert radius_for_count(7) == pytest.approx(math.sqrt(2))
    assert radius_for_count(26) == pytest.approx(math.sqrt(3))
    assert radius_for_count(1000) == pytest.approx(math.sqrt(101))
    for target in (7, 19, 50, 100, 333, 1000, 2500, 5000):
        R = radius_for_count(target)
        n = round(R * R)
        assert R == pytest.approx(math.sqrt(n))
        assert direction_count(R) >= target
        assert len(discrete_sphere(R)[0]) >= target
        if n > 1:  # minimal over all radii: the previous candidate is too small
            assert direction_count(math.sqrt(n - 1)) < target
            assert direction_count(R * (1 - 1e-9)) < target


def test_caching_and_read_only():
    o1, w1 = discrete_sphere(5)
    o2, w2 = discrete_sphere(5.3)  # floor(5.3^2) = 28: a different set
    o3, w3 = discrete_sphere(5)
    assert o1 is o3 and w1 is w3
    assert len(o2) == direction_count(5.3)
    o4, _ = discrete_sphere(math.sqrt(25.5))  # floor = 25 -> same key as R = 5
    assert o4 is o1
    for a in (o1, w1, sphere_voxels(5), *outer_surfels(5), *discrete_sphere(5, half=True)):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 0


def test_invalid_inputs():
    for bad in (0, 0.99, -2, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            discrete_sphere(bad)
        with pytest.raises(ValueError):
            direction_count(bad)
    with pytest.raises(ValueError):
        radius_for_count(0)
    with pytest.raises(TypeError):
        radius_for_count(2.5)
    with pytest.raises(ValueError):
        surfel_solid_angle((0, 0, 0), 3, 1)


def test_fast():
    dirmod._discrete_sphere_cached.cache_clear()
    dirmod._sigma_voxels.cache_clear()
    dirmod._outer_surfels_cached.cache_clear()
    t = time.perf_counter()
    omega, dOmega = discrete_sphere(16)
    discrete_sphere(16, half=True)
    hemisphere_cos_sum(omega, dOmega, _normals())
    radius_for_count(5000)
    assert time.perf_counter() - t < 0.5


def test_module_imports_only_numpy():
    mods = set()
    for path in (Path(dirmod.__file__), Path(dirmod.__file__).with_name("solid_angles.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                mods.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                mods.add("." * node.level + (node.module or "").split(".")[0])
    assert mods <= {"__future__", "functools", "math", "numpy", ".solid_angles"}, mods


# ---------------------------------------------------------------------------
# Fibonacci nodes
# ---------------------------------------------------------------------------


def _cap_share(omega, dOmega, n, deg):
    """Cosine-weighted share of the hemisphere of ``n`` within ``deg`` of it, over its exact
    value ``sin^2(deg)``, minus one: the quadrature's bias on that cap."""
    c = omega @ n
    up = c > 0
    inside = up & (c > math.cos(math.radians(deg)))
    share = (dOmega * c)[inside].sum() / (dOmega * c)[up].sum()
    return share / math.sin(math.radians(deg)) ** 2 - 1


@pytest.mark.parametrize("R", [4, 6, 9])
def test_fibonacci_set(R):
    """Same count as the surfel set, antipodal halves with equal weights summing to 2 pi."""
    om, dO = discrete_sphere(R, nodes="fibonacci")
    ho, hd = discrete_sphere(R, half=True, nodes="fibonacci")
    assert len(om) == len(discrete_sphere(R, nodes="surfel")[0]) == 2 * len(ho)
    assert math.fsum(hd) == pytest.approx(2 * math.pi, rel=1e-13)
    np.testing.assert_allclose(np.linalg.norm(ho, axis=1), 1.0, rtol=1e-15)
    assert np.all(ho[:, 2] > 0)
    np.testing.assert_array_equal(om, np.concatenate([ho, -ho]))


def test_fibonacci_has_no_axis_bias():
    """The cosine-weighted cap within 45 degrees of an axis normal (measured: surfel +4.57% at
    R 4, +4.60% at R 6, +1.77% at R 9 on all six axes; Fibonacci at most 1.8%, 0.7%, 0.7% on
    any axis, mean -0.65%, +0.35%, +0.28%); over 200 random normals both are unbiased (mean
    under 0.15%)."""
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    for R, surfel_bias, fib_max in ((4, 0.045, 0.02), (6, 0.045, 0.008), (9, 0.017, 0.008)):
        s = [_cap_share(*discrete_sphere(R, nodes="surfel"), n, 45) for n in axes]
        f = [_cap_share(*discrete_sphere(R, nodes="fibonacci"), n, 45) for n in axes]
        assert min(s) > surfel_bias, (R, s)  # the bias the Fibonacci set removes
        assert max(abs(x) for x in f) < fib_max, (R, f)
    rng = np.random.default_rng(7)
    N = rng.normal(size=(200, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    om, dO = discrete_sphere(6, nodes="fibonacci")
    assert abs(np.mean([_cap_share(om, dO, n, 45) for n in N])) < 0.0015
