"""Receiver footprint (transport/footprint.py): an averaging operator on the gathered light."""

from dataclasses import replace

import numpy as np
import pytest

from mitsuba_discrad import DiscradError, load_scene
from mitsuba_discrad.solve.pipeline import Params, solve_scene
from mitsuba_discrad.solve.sweeps import solve
from mitsuba_discrad.transport import footprint, lines
from mitsuba_discrad.transport.directions import discrete_sphere
from mitsuba_discrad.voxels.voxelize import voxelize


@pytest.fixture(scope="module")
def cornell():
    model = load_scene("cornell-box")
    return model, solve_scene(model, Params(resolution=32, footprint=0.0)), \
        solve_scene(model, Params(resolution=32, footprint=2.0))


def test_matrix_rows_and_support(cornell):
    _, r, _ = cornell
    els = r.elements
    F = footprint.footprint_matrix(els, 2.0).tocoo()
    np.testing.assert_allclose(np.bincount(F.row, F.data, minlength=len(els)), 1.0, atol=1e-12)
    assert np.all(els.shape[F.row] == els.shape[F.col])  # never across shapes ...
    assert np.all(els.side[F.row] == els.side[F.col])  # ... or sides
    assert np.all(np.einsum("ij,ij->i", els.n[F.row], els.n[F.col]) > footprint.MIN_COS)
    off = np.abs(np.einsum("ij,ij->i", els.p[F.col] - els.p[F.row], els.n[F.row]))
    assert off.max() <= footprint.PLANE_TOL * els.grid.h  # a disc of the receiver's plane
    d = np.linalg.norm(els.p[F.row] - els.p[F.col], axis=1)
    assert d.max() < 2.0 * els.grid.h
    for s in np.unique(els.shape[F.row]):  # the disc stays small against its surface
        m = els.shape[F.row] == s
        cap = footprint.SURFACE_FRACTION * np.sqrt(els.shape_area(0)[s] / np.pi)
        assert d[m].max() <= cap + 1e-12
    assert np.mean(np.diff(F.tocsr().indptr)) > 8  # a disc of 2 voxels holds ~12 elements
    with pytest.raises(ValueError, match="radius"):
        footprint.footprint_matrix(els, 0.0)


@pytest.mark.parametrize("solver", ["jacobi", "gauss-seidel"])
def test_closed_furnace_stays_exact(solver):
    """Row-stochastic F keeps a closed furnace exact: L = Le / (1 - rho) everywhere."""
    els = voxelize(load_scene("furnace"), resolution=16)
    T = footprint.widen(lines.build(els, *discrete_sphere(4, half=True, nodes="surfel")), els,
                        2.0)
    E = np.where(els.E > 0, 1.5, 0.0)
    S = solve(T, np.full_like(els.rho, 0.8), E, solver=solver, tol=1e-8)
    np.testing.assert_allclose(S.L, 1.5 / 0.2, rtol=2e-6)


@pytest.mark.parametrize("solver", ["jacobi", "gauss-seidel"])
def test_sweeps_apply_F_after_A(cornell, solver):
    """The sweeps (A then F, per Gauss-Seidel block) give the solution of the formed F A."""
    r = solve_scene(cornell[0], Params(resolution=16, sphere_radius=4, footprint=2.0))
    T = r.transport
    Tx = replace(T, A=(T.F @ T.A).tocsr(), env=T.F @ T.env, F=None)
    els = r.elements
    L1 = solve(T, els.rho, els.E, D=r.D, solver=solver, tol=1e-7).L
    L2 = solve(Tx, els.rho, els.E, D=r.D, solver=solver, tol=1e-7).L
    assert np.abs(L1 - L2).max() < 1e-5 * L1.max()
    np.testing.assert_allclose(r.Lin, Tx.A @ (r.L - els.E) + r.H, atol=1e-12)


def _roughness(r, shape):
    """rms of the indirect light's difference between elements one voxel apart on a wall,
    over its mean."""
    els = r.elements
    m = np.flatnonzero((els.shape == els.shape_ids.index(shape)) & (els.side == 0))
    ind = (r.L - els.E - r.D)[m, 1]
    ax = np.argsort(np.abs(els.n[m]).mean(0))[:2]
    at = {tuple(k): i for i, k in enumerate(els.ijk[m][:, ax].tolist())}
    pairs = np.array([(i, at[(a + 1, b)]) for (a, b), i in at.items() if (a + 1, b) in at])
    return np.sqrt(np.mean((ind[pairs[:, 0]] - ind[pairs[:, 1]]) ** 2)) / ind.mean()


def test_less_voxel_noise_same_light(cornell):
    """On the Cornell box at resolution 32: the indirect light's voxel-to-voxel noise on the
    walls falls by 40% or more (back wall 0.089 -> 0.047), while every shape's mean moves by
    less than 1%."""
    _, r0, r2 = cornell
    for wall in ("back", "red-wall", "green-wall"):
        assert _roughness(r2, wall) < 0.6 * _roughness(r0, wall), wall
    m0 = np.array([s["mean_radiance"] for s in r0.shape_means()])
    m2 = np.array([s["mean_radiance"] for s in r2.shape_means()])
    np.testing.assert_allclose(m2, m0, rtol=1e-2, atol=1e-4)
    assert r2.transport.stats["footprint_radius"] == 2.0


def test_small_cavity_is_not_averaged_rim_to_rim():
    """The room at resolution 16 (25 cm voxels): the lampshade, 0.3 m^2, is a few voxels tall.
    The cap by the surface's size keeps its inside from being averaged rim to rim: every
    shape's mean stays within 3% of the solve without a footprint (without the cap the
    whole room came out 4-9% brighter; measured max 2.7% with the adaptive direct light, 2.5%
    before it: tolerance 3%)."""
    model = load_scene("room")
    m0 = [s["mean_radiance"][1] for s in solve_scene(model, Params(resolution=16,
                                                                   footprint=0)).shape_means()]
    m2 = [s["mean_radiance"][1] for s in solve_scene(model, Params(resolution=16,
                                                                   footprint=2)).shape_means()]
    np.testing.assert_allclose(m2, m0, rtol=0.03)


def test_negative_footprint_is_refused():
    with pytest.raises(DiscradError, match="footprint"):
        Params(footprint=-1.0).check()
