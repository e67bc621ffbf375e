"""Tests of mitsuba_discrad.topology (26-simple points, visibility, removal)."""

import time

import numpy as np
import pytest
from scipy import ndimage

from mitsuba_discrad.voxels.topology import (
    MODES,
    OFFSETS,
    decode_codes,
    encode_neighbourhood,
    is_simple_26,
    neighbour_codes,
    remove_simple_points,
    simple_points,
    simple_table,
    topological_numbers,
    topological_numbers_codes,
    visible,
)

S26 = np.ones((3, 3, 3), dtype=bool)
S6 = ndimage.generate_binary_structure(3, 1)
_G = np.indices((3, 3, 3)) - 1
_L1 = np.abs(_G).sum(axis=0)
N18_STAR = (_L1 >= 1) & (_L1 <= 2)
FACE = _L1 == 1


# --------------------------------------------------------------------------
# Independent, definition-based characterisation (Malandain--Bertrand):
#   C26    = number of 26-components of X n N26*(x)
#   C6bar  = number of 6-components of complement(X) n N18*(x) that are
#            6-adjacent to x
#   x is 26-simple iff C26 == 1 and C6bar == 1.
# --------------------------------------------------------------------------
def reference_numbers(nbhd):
    nb = np.array(nbhd, dtype=bool)
    nb[1, 1, 1] = False
    _, c26 = ndimage.label(nb, structure=S26)
    comp = ~np.asarray(nbhd, dtype=bool) & N18_STAR
    lab, _ = ndimage.label(comp, structure=S6)
    c6 = len(set(lab[FACE & comp].tolist()))
    return c26, c6


def reference_simple(nbhd):
    c26, c6 = reference_numbers(nbhd)
    return c26 == 1 and c6 == 1


def cube(fill):
    a = np.zeros((3, 3, 3), dtype=bool)
    for idx in fill:
        a[tuple(np.asarray(idx) + 1)] = True
    a[1, 1, 1] = True
    return a


# --------------------------------------------------------------------------
# Encoding
# --------------------------------------------------------------------------
def test_offsets_and_encoding_roundtrip():
    assert OFFSETS.shape == (26, 3)
    rng = np.random.default_rng(1)
    nb = rng.random((50, 3, 3, 3)) < 0.5
    codes = encode_neighbourhood(nb)
    present = decode_codes(codes)
    for b, off in enumerate(OFFSETS):
        assert np.array_equal(present[:, b], nb[:, off[0] + 1, off[1] + 1, off[2] + 1])
    with pytest.raises(ValueError):
        encode_neighbourhood(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        decode_codes([1 << 26])


# --------------------------------------------------------------------------
# Simple points against the definition
# --------------------------------------------------------------------------
def test_random_configurations_match_definition():
    rng = np.random.default_rng(12345)
    m = 20000
    density = rng.random(m)[:, None, None, None]
    nb = rng.random((m, 3, 3, 3)) < density
    nb[:, 1, 1, 1] = True
    t26, t6 = topological_numbers_codes(encode_neighbourhood(nb))
    fast = simple_table(encode_neighbourhood(nb))
    ref = np.array([reference_numbers(a) for a in nb])
    # The geodesic numbers coincide with the definition-based counts.
    assert np.array_equal(t26, ref[:, 0])
    assert np.array_equal(t6, ref[:, 1])
    assert np.array_equal(fast, (ref[:, 0] == 1) & (ref[:, 1] == 1))
    # The sample exercises both outcomes and several component counts.
    assert 0.05 < fast.mean() < 0.95
    assert set(np.unique(t26)) >= {0, 1, 2, 3}
    assert set(np.unique(t6)) >= {0, 1, 2, 3}


def test_single_config_matches_vectorised():
    rng = np.random.default_rng(7)
    for _ in range(300):
        a = rng.random((3, 3, 3)) < rng.random()
        a[1, 1, 1] = True
        assert is_simple_26(a) == reference_simple(a)
        assert topological_numbers(a) == reference_numbers(a)


HAND_CASES = {
    # name: (configuration, T26, T6bar, simple)
    "isolated": (cube([]), 0, 1, False),
    "interior": (np.ones((3, 3, 3), dtype=bool), 1, 0, False),
    "line_end": (cube([(0, 0, 1)]), 1, 1, True),
    "line_middle": (cube([(0, 0, 1), (0, 0, -1)]), 2, 1, False),
    "plane": (cube([(a, b, 0) for a in (-1, 0, 1) for b in (-1, 0, 1)]), 1, 2, False),
    "cube_corner": (
        cube([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]), 1, 1, True),
    # Hexagonal 26-loop of edge neighbours on i+j+k = 0: removing x opens a
    # tunnel through the loop.
    "tunnel": (cube([(1, -1, 0), (1, 0, -1), (0, 1, -1),
                     (-1, 1, 0), (-1, 0, 1), (0, -1, 1)]), 1, 2, False),
    "two_diagonal_corners": (cube([(1, 1, 1), (-1, -1, -1)]), 2, 1, False),
    "face_of_solid": (
        cube([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0)]), 1, 1, True),
    "edge_of_solid": (
        cube([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0) for c in (-1, 0)]), 1, 1, True),
}


@pytest.mark.parametrize("name", sorted(HAND_CASES))
def test_hand_cases(name):
    nb, t26, t6, simple = HAND_CASES[name]
    assert topological_numbers(nb) == (t26, t6)
    assert is_simple_26(nb) is simple
    assert reference_simple(nb) is simple


def test_one_missing_face_is_simple():
    a = np.ones((3, 3, 3), dtype=bool)
    a[2, 1, 1] = False  # x becomes a face point of a solid
    assert topological_numbers(a) == (1, 1)
    assert is_simple_26(a)


# --------------------------------------------------------------------------
# Voxel sets
# --------------------------------------------------------------------------
def random_blob(shape=(14, 14, 14), seed=0, density=0.55, smooth=1.0):
    rng = np.random.default_rng(seed)
    f = ndimage.gaussian_filter(rng.random(shape), smooth)
    grid = f > np.quantile(f, 1.0 - density)
    grid[0, :, :] = grid[-1, :, :] = False
    grid[:, 0, :] = grid[:, -1, :] = False
    grid[:, :, 0] = grid[:, :, -1] = False
    return grid


def test_simple_points_matches_dense_neighbourhoods():
    grid = random_blob(seed=3)
    ijk = np.argwhere(grid)
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(ijk))  # order must not matter
    got = simple_points(ijk[perm])
    expect = np.array([reference_simple(grid[i - 1:i + 2, j - 1:j + 2, k - 1:k + 2])
                       for i, j, k in ijk[perm]])
    assert np.array_equal(got, expect)
    codes = neighbour_codes(ijk[perm])
    dense = encode_neighbourhood(np.stack(
        [grid[i - 1:i + 2, j - 1:j + 2, k - 1:k + 2] for i, j, k in ijk[perm]]))
    assert np.array_equal(codes, dense)


def test_simple_points_input_validation():
    assert simple_points(np.zeros((0, 3), dtype=int)).shape == (0,)
    with pytest.raises(ValueError, match="duplicate"):
        simple_points([[0, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="shape"):
        simple_points([[0, 0]])
    with pytest.raises(ValueError, match="integer"):
        simple_points([[0.5, 0, 0]])
    # Negative coordinates are fine.
    assert simple_points([[-5, -5, -5], [-5, -5, -4]]).all()


def test_simple_points_performance_1e5():
    r = 60
    g = np.indices((2 * r + 3,) * 3).reshape(3, -1).T - r - 1
    d = np.sqrt((g.astype(float) ** 2).sum(axis=1))
    shell = g[(d <= r) & (d > r - 2.5)]
    assert len(shell) > 100_000
    t0 = time.perf_counter()
    s = simple_points(shell)
    elapsed = time.perf_counter() - t0
    assert s.shape == (len(shell),)
    assert elapsed < 10.0


# --------------------------------------------------------------------------
# Visibility
# --------------------------------------------------------------------------
def box_with_normals(n=4):
    ijk = np.argwhere(np.ones((n, n, n), dtype=bool))
    normals = np.zeros(ijk.shape)
    normals -= (ijk == 0)
    normals += (ijk == n - 1)
    return ijk, normals


def test_visible_box_outward_normals():
    ijk, normals = box_with_normals(4)
    on_surface = np.any((ijk == 0) | (ijk == 3), axis=1)
    interior_normal = np.where(on_surface[:, None], normals, [0.3, -0.2, 0.9])
    vis, undef = visible(ijk, interior_normal, return_undefined=True)
    assert not undef.any()
    # Outward normals: object neighbours lie behind every surface voxel.
    assert np.array_equal(vis, on_surface)
    # Interior voxels: M == v, so N . (M - v) == 0 is not < 0.
    assert not vis[~on_surface].any()
    # Normals facing into the object: nothing is visible.
    assert not visible(ijk, -interior_normal).any()


def test_visible_undefined_normals():
    ijk, normals = box_with_normals(3)
    normals = normals.astype(float)
    normals[0] = 0.0
    normals[1] = [np.nan, 1.0, 0.0]
    ijk = np.vstack([ijk, [[10, 10, 10]]])  # isolated voxel: M undefined
    normals = np.vstack([normals, [[1.0, 0.0, 0.0]]])
    vis, undef = visible(ijk, normals, return_undefined=True)
    assert undef[0] and undef[1] and undef[-1]
    assert undef.sum() == 3 + int(np.all(normals[2:-1] == 0, axis=1).sum())
    assert not vis[undef].any()
    with pytest.raises(ValueError):
        visible(ijk, normals[:-1])


# --------------------------------------------------------------------------
# Removal
# --------------------------------------------------------------------------
def topology_signature(grid):
    """(26-components of X, 6-components of complement, Euler characteristic)."""
    g = np.pad(grid, 1)
    _, c26 = ndimage.label(g, structure=S26)
    _, c6 = ndimage.label(~g, structure=S6)
    # Euler characteristic of the union of closed unit cubes: cells of the
    # cubical complex are the points 2v + {0,1,2}^3, dimension = #odd coords.
    ijk = np.argwhere(g)
    cells = (2 * ijk[:, None, :] + np.indices((3, 3, 3)).reshape(3, -1).T[None]).reshape(-1, 3)
    cells = np.unique(cells, axis=0)
    dim = (cells % 2).sum(axis=1)
    chi = int(np.sum((-1) ** dim))
    return c26, c6, chi


def to_grid(ijk, shape):
    g = np.zeros(shape, dtype=bool)
    g[tuple(ijk.T)] = True
    return g


def shell_with_normals(r=7.0, thick=2.5):
    n = int(2 * r + 5)
    g = np.indices((n, n, n)).reshape(3, -1).T
    c = (n - 1) / 2
    d = np.sqrt(((g - c) ** 2).sum(axis=1))
    ijk = g[(d <= r) & (d > r - thick)]
    normals = ijk - c  # outward, radial
    return ijk, normals.astype(float), (n, n, n)


def torus(R=6.0, r=2.2):
    n = int(2 * (R + r) + 5)
    g = np.indices((n, n, n)).reshape(3, -1).T
    c = (n - 1) / 2
    x, y, z = (g - c).T
    q = np.sqrt(x ** 2 + y ** 2) - R
    return g[q ** 2 + z ** 2 <= r ** 2], (n, n, n)


def test_mode_validation():
    ijk, normals = box_with_normals(3)
    with pytest.raises(ValueError) as err:
        remove_simple_points(ijk, normals, mode="remove-visible")
    msg = str(err.value)
    assert "remove-visible" in msg
    for m in MODES:
        assert m in msg
    with pytest.raises(ValueError, match="normals"):
        remove_simple_points(ijk, None, mode="remove-hidden")
    assert remove_simple_points(ijk, normals, mode="keep").all()


@pytest.mark.parametrize("sweeps", [1, 2, None])
def test_remove_hidden_shell_preserves_topology(sweeps):
    ijk, normals, shape = shell_with_normals()
    before = topology_signature(to_grid(ijk, shape))
    assert before == (1, 2, 2)  # one object, inside cavity + outside, sphere
    keep = remove_simple_points(ijk, normals, mode="remove-hidden", sweeps=sweeps)
    assert (~keep).sum() > 0
    vis, undef = visible(ijk, normals, return_undefined=True)
    assert keep[vis | undef].all()  # only hidden voxels are removed
    assert topology_signature(to_grid(ijk[keep], shape)) == before


@pytest.mark.parametrize("sweeps", [1, None])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_remove_all_preserves_topology(seed, sweeps):
    grid = random_blob(shape=(16, 16, 16), seed=seed, density=0.5)
    ijk = np.argwhere(grid)
    before = topology_signature(grid)
    keep = remove_simple_points(ijk, mode="remove-all", sweeps=sweeps)
    assert (~keep).sum() > 0
    assert topology_signature(to_grid(ijk[keep], grid.shape)) == before
    if sweeps is None:  # converged: no simple point is left
        assert not simple_points(ijk[keep]).any()


def test_remove_all_torus_keeps_tunnel():
    ijk, shape = torus()
    before = topology_signature(to_grid(ijk, shape))
    assert before == (1, 1, 0)
    keep = remove_simple_points(ijk, mode="remove-all", sweeps=None)
    assert keep.sum() < len(ijk) // 4
    assert topology_signature(to_grid(ijk[keep], shape)) == before


def test_remove_all_solid_box_collapses_to_point():
    ijk = np.argwhere(np.ones((5, 4, 3), dtype=bool))
    keep = remove_simple_points(ijk, mode="remove-all", sweeps=None)
    assert keep.sum() == 1


def test_removal_order_independent_of_input_order():
    grid = random_blob(seed=5)
    ijk = np.argwhere(grid)
    perm = np.random.default_rng(0).permutation(len(ijk))
    k1 = remove_simple_points(ijk, mode="remove-all")
    k2 = remove_simple_points(ijk[perm], mode="remove-all")
    assert np.array_equal(k1[perm], k2)
