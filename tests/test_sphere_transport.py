"""Discrete-sphere transport (``--method sphere``): brick map, hit rules, analytic answers, lines.

Measured at the time of writing (R = surfel-node sphere radius):

* furnace, resolution 24, R 4: rows + env = 1 to 1e-15, env = 0, shape means 1.99988 (-0.006%);
* plates, resolution 32, R 12, one ray per element: +0.39% (parallel), -0.18% (perpendicular);
  resolution 48 needs jittered origins (one centroid ray: +1.39%, aliasing between the centroid
  lattice and the structured direction set; 4 jittered rays: +0.65%, 16: +0.66%, i.e. converged
  to the R = 12 direction-discretisation error, which lines shows too: +0.66%);
* cornell-box, resolution 32, R 6, first-shot direct light: per-shape means within 0.40% of
  lines (0.05-0.17% at resolution 64).
"""

import numpy as np
import pytest

import mitsuba_discrad  # noqa: F401  (variant first)
from mitsuba_discrad import load_scene
from mitsuba_discrad.solve.sweeps import solve
from mitsuba_discrad.transport import lines, sphere
from mitsuba_discrad.transport.directions import discrete_sphere
from mitsuba_discrad.voxels.bricks import BrickMap
from mitsuba_discrad.voxels.voxelize import Elements, Grid, voxelize


def synthetic(dims, items, h=1.0):
    """Elements by hand: ``items`` = [(voxel ijk, normal, group)], full-voxel flat boxes.

    Each element lies in the plane through its voxel's centre orthogonal to its (axis) normal.
    """
    grid = Grid(np.zeros(3), h, np.asarray(dims, np.int64))
    ijk = np.array([it[0] for it in items], np.int64)
    n = np.array([it[1] for it in items], np.float64)
    lo = ijk * h
    hi = lo + h
    p = lo + 0.5 * h
    axis = np.argmax(np.abs(n), axis=1)
    r = np.arange(len(items))
    lo[r, axis] = hi[r, axis] = p[r, axis]
    key = grid.key(ijk)
    o = np.argsort(key, kind="stable")
    m = len(items)
    return Elements(grid=grid, key=key[o], ijk=ijk[o], p=p[o], n=n[o], area=np.full(m, h * h),
                    rho=np.full((m, 3), 0.5), E=np.zeros((m, 3)),
                    shape=np.zeros(m, np.int32), side=np.zeros(m, np.int8),
                    group=np.array([it[2] for it in items], np.int64)[o], box_min=lo[o],
                    box_max=hi[o], shape_ids=["s"]), o


UP = (0.0, 0.0, 1.0)
DOWN = (0.0, 0.0, -1.0)


def single(omega):
    return np.array([omega], np.float64), np.array([np.pi])


# -- brick map ---------------------------------------------------------------------------------

def test_brick_map_lookup_matches_elements():
    els = voxelize(load_scene("cornell-box"), 24)
    bm = BrickMap.build(els)
    ijk = np.stack(np.meshgrid(*[np.arange(d) for d in els.grid.dims], indexing="ij"),
                   -1).reshape(-1, 3)
    start, count = bm.lookup(ijk)
    ref = els.lookup(els.grid.key(ijk))
    np.testing.assert_array_equal(start, ref)
    keys, cnt = np.unique(els.key, return_counts=True)
    np.testing.assert_array_equal(count[ref >= 0], cnt[np.searchsorted(keys, els.grid.key(
        ijk[ref >= 0]))])
    assert count.sum() == len(els)
    assert np.all(count[ref < 0] == 0)
    # outside the grid: empty
    s, c = bm.lookup(np.array([[-1, 0, 0], els.grid.dims]))
    assert list(s) == [-1, -1] and list(c) == [0, 0]
    assert 0 < bm.bricks < len(bm.coarse) and bm.memory_bytes() == (
        bm.coarse.nbytes + bm.bricks * 512 * 8)


# -- hit rules on hand-made elements ----------------------------------------------------------

@pytest.mark.parametrize("far", [3, 30])  # 30: the ray crosses empty bricks
def test_facing_source_back_face_blocks_and_escape(far):
    els, _ = synthetic((4, 4, 40), [((1, 1, 1), UP, 0), ((1, 1, 1 + far), DOWN, 1)])
    T = sphere.build(els, *single(UP))
    i, j = 0, 1  # sorted by key: the lower element first
    assert T.A[i, j] == pytest.approx(1.0) and T.env[i] == 0
    assert T.A[j].nnz == 0 and T.env[j] == 0  # looks down, away from the only direction
    # the upper element turned away: the lower one's ray is blocked by its back
    els, _ = synthetic((4, 4, 40), [((1, 1, 1), UP, 0), ((1, 1, 1 + far), UP, 1)])
    T = sphere.build(els, *single(UP))
    assert T.A[0].nnz == 0 and T.env[0] == 0 and T.stats["blocked"] == 1
    assert T.env[1] == pytest.approx(1.0)  # the upper one escapes


@pytest.mark.parametrize("order", [0, 1])
def test_two_sided_wall_gathers_the_facing_side(order):
    """Both sides of a wall at the same place (equal t): the side facing the ray wins."""
    sides = [((1, 1, 5), UP, 1), ((1, 1, 5), DOWN, 2)]
    if order:
        sides = sides[::-1]
    els, o = synthetic((4, 4, 12), [((1, 1, 1), UP, 0)] + sides)
    T = sphere.build(els, *single(UP))
    facing = int(np.nonzero(els.n[:, 2] < 0)[0][0])
    assert T.A[0, facing] == pytest.approx(1.0) and T.stats["blocked"] == 0


def test_own_surface_and_behind_are_skipped():
    # an element of the receiver's own surface (same group) in the way is transparent
    els, _ = synthetic((4, 4, 12), [((1, 1, 1), UP, 0), ((1, 1, 3), DOWN, 0),
                                    ((1, 1, 6), DOWN, 1)])
    T = sphere.build(els, *single(UP))
    assert T.A[0, 2] == pytest.approx(1.0)


def test_diagonal_ray_through_empty_bricks():
    """A ray along (1, 1, 1)/sqrt 3 from one corner region to the other, 24 voxels away."""
    d = np.array([[1.0, 1.0, 1.0]]) / np.sqrt(3)
    els, _ = synthetic((32, 32, 32), [((2, 2, 2), UP, 0), ((26, 26, 26), DOWN, 1)])
    T = sphere.build(els, d, np.array([1.0]))
    assert T.A[0, 1] == pytest.approx(1.0) and T.stats["escaped"] == 0


# -- analytic scenes ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def furnace():
    els = voxelize(load_scene("furnace"), 24)
    return els, sphere.build(els, *discrete_sphere(4, nodes="surfel"))


def test_furnace_rows_conserve_energy_and_nothing_escapes(furnace):
    els, T = furnace
    rows = np.asarray(T.A.sum(1)).ravel() + T.env
    np.testing.assert_allclose(rows, 1.0, atol=1e-9)
    assert T.env.max() == 0.0
    assert T.stats["escaped"] == 0 and T.stats["uncovered"] == 0
    assert T.method == "sphere" and T.directions == len(discrete_sphere(4, nodes="surfel")[0])


@pytest.mark.parametrize("solver", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_furnace_exact_answer(furnace, solver, rho):
    els, T = furnace
    S = solve(T, np.full_like(els.rho, rho), els.E, solver=solver, tol=1e-7)
    means = els.shape_mean(S.L)
    exact = 1.0 / (1 - rho)  # Le / (1 - rho), Le = 1
    assert np.all(np.abs(means / exact - 1) < 5e-3), means


def test_furnace_rational_directions_do_not_leak():
    """Seed (voxel) nodes are rational directions: rays from voxel-aligned centroids run along
    voxel edges and corners without slipping out of the closed box."""
    els = voxelize(load_scene("furnace"), 16)
    T = sphere.build(els, *discrete_sphere(3))
    assert T.env.max() == 0.0 and T.stats["uncovered"] == 0


@pytest.mark.parametrize("scene, F", [("plates", 0.19982), ("plates-perpendicular", 0.20004)])
@pytest.mark.parametrize("res, rays", [(32, 1), (48, 4)])
def test_plates_view_factor(scene, F, res, rays):
    """Receiver (rho 0.5) under a unit emitter: L = 0.5 F within 1% (measured: +0.39%/-0.18%
    at 32 with one ray, +0.65%/-0.13% at 48 with 4 jittered rays)."""
    els = voxelize(load_scene(scene), res)
    T = sphere.build(els, *discrete_sphere(12, nodes="surfel"), rays_per_element=rays)
    got = els.shape_mean(solve(T, els.rho, els.E).L)[els.shape_ids.index("receiver"), 0]
    assert abs(got / (0.5 * F) - 1) < 0.01, got


def test_thin_wall_does_not_leak():
    els = voxelize(load_scene("thin-wall", wall_thickness=0.002), 40)
    T = sphere.build(els, *discrete_sphere(4))
    m = dict(zip(els.shape_ids, els.shape_mean(solve(T, els.rho, els.E).L).max(1), strict=True))
    assert m["dark-floor"] == 0.0 and m["dark-room"] == 0.0 and m["lit-room"] > 0.05


def test_agrees_with_lines_on_cornell_box():
    """Same elements and directions: per-shape means within 1% (measured: at most 0.40%;
    with both testing the rim facets of :mod:`mitsuba_discrad.voxels.rims`: 0.42%)."""
    from mitsuba_discrad.solve.direct import direct_radiance

    scene = load_scene("cornell-box")
    els = voxelize(scene, 32)
    D = direct_radiance(scene.mi_scene, els, 16)
    Tl = lines.build(els, *discrete_sphere(6, half=True, nodes="surfel"))
    Ts = sphere.build(els, *discrete_sphere(6, nodes="surfel"))
    Ll = els.shape_mean(solve(Tl, els.rho, els.E, D=D).L)
    Ls = els.shape_mean(solve(Ts, els.rho, els.E, D=D).L)
    rel = np.abs(Ls / Ll - 1)
    assert rel.max() < 0.01, dict(zip(els.shape_ids, rel.max(1), strict=True))


# -- API -----------------------------------------------------------------------------------------

def test_progress_batches_and_jitter_weights():
    els = voxelize(load_scene("furnace"), 12)
    omega, dOmega = discrete_sphere(3, nodes="surfel")
    seen = []
    T1 = sphere.build(els, omega, dOmega, batch=1000, progress=seen.append)
    assert seen == list(range(1, len(omega) + 1))
    T2 = sphere.build(els, omega, dOmega)  # one batch
    assert abs(T1.A - T2.A).max() < 1e-12
    T4 = sphere.build(els, omega, dOmega, rays_per_element=3)
    assert T4.stats["rays"] == 3 * T2.stats["rays"]
    np.testing.assert_allclose(np.asarray(T4.A.sum(1)).ravel() + T4.env, 1.0, atol=1e-9)


def test_bad_arguments():
    els = voxelize(load_scene("furnace"), 8)
    omega, dOmega = discrete_sphere(2)
    with pytest.raises(ValueError, match="rays_per_element"):
        sphere.build(els, omega, dOmega, rays_per_element=0)
    with pytest.raises(ValueError, match="omega"):
        sphere.build(els, omega, dOmega[:-1])
