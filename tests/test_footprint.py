"""Receiver footprint (transport/footprint.py): an averaging operator on the gathered light."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import cKDTree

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


def _ref_footprint_matrix(els, radius):
    """The scipy code the compiled kernels replaced (transport/footprint.py before them)."""
    n = len(els)
    R = float(radius) * els.grid.h
    rows, cols, rad = [np.arange(n)], [np.arange(n)], [np.full(n, R)]
    key = els.shape.astype(np.int64) * 2 + els.side
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    for idx in np.split(order, bounds):
        if len(idx) < 2:
            continue
        Rs = min(R, footprint.SURFACE_FRACTION * np.sqrt(els.area[idx].sum() / np.pi))
        pairs = cKDTree(els.p[idx]).query_pairs(Rs, output_type="ndarray")
        if not len(pairs):
            continue
        i, j = idx[pairs[:, 0]], idx[pairs[:, 1]]
        off = np.maximum(np.abs(np.einsum("ij,ij->i", els.p[j] - els.p[i], els.n[i])),
                         np.abs(np.einsum("ij,ij->i", els.p[i] - els.p[j], els.n[j])))
        ok = (np.einsum("ij,ij->i", els.n[i], els.n[j]) > footprint.MIN_COS) & \
            (off <= footprint.PLANE_TOL * els.grid.h)
        i, j = i[ok], j[ok]
        rows += [i, j]
        cols += [j, i]
        rad += [np.full(len(i), Rs)] * 2
    r, c = np.concatenate(rows), np.concatenate(cols)
    Rr = np.concatenate(rad)
    d2 = np.sum((els.p[r] - els.p[c]) ** 2, axis=1) / (Rr * Rr)
    w = els.area[c] * np.clip(1.0 - d2, 0.0, 1.0) ** 2
    F = sp.csr_matrix((w, (r, c)), shape=(n, n))
    s = np.asarray(F.sum(axis=1)).ravel()
    return (sp.diags(1.0 / np.maximum(s, 1e-300)) @ F).tocsr()


class _Points(SimpleNamespace):
    def __len__(self):
        return len(self.area)


def _synthetic(seed):
    """Elements on a few planes (shapes, sides): some dense, voxel-like (centroids on a
    lattice, pairs exactly at the disc's rim), some sparse (few small elements over a large
    extent: the kernels' binary-search path), with jittered normals."""
    rng = np.random.default_rng(seed)
    P, N, shp, sde, A = [], [], [], [], []
    for s in range(6):
        m = 400 if s % 2 else 60
        ext = 8.0 if s % 2 else 200.0
        p = np.zeros((m, 3))
        ax = s % 3
        uv = [a for a in range(3) if a != ax]
        if s % 2:
            p[:, uv] = (rng.integers(0, 16, (m, 2)) + 0.5) * 0.5
        else:
            p[:, uv] = rng.uniform(0, ext, (m, 2))
        p[:, ax] = rng.normal(0, 0.05, m)
        nrm = np.zeros((m, 3))
        nrm[:, ax] = 1.0
        nrm += rng.normal(0, 0.2 if s == 5 else 0.0, (m, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        P.append(p)
        N.append(nrm)
        shp.append(np.full(m, s // 2, np.int32))
        sde.append(rng.integers(0, 2, m).astype(np.int8))
        A.append(rng.uniform(0.05, 0.25, m) if s % 2 else rng.uniform(0.0, 0.01, m))
    return _Points(p=np.concatenate(P), n=np.concatenate(N), shape=np.concatenate(shp),
                   side=np.concatenate(sde), area=np.concatenate(A),
                   grid=SimpleNamespace(h=0.5))


@pytest.mark.parametrize("case", ["cornell", "synthetic"])
def test_matrix_matches_the_scipy_code(cornell, case):
    """The compiled footprint (grid neighbour search, CSR written directly) gives the scipy
    code's ``F`` bit for bit: the same values, columns and column order (decreasing, as the
    sparse product wrote them), at several radii."""
    cases = [cornell[1].elements] if case == "cornell" else [_synthetic(k) for k in range(3)]
    for els in cases:
        for radius in (1.0, 2.0, 3.5, 40.0):
            F0, F1 = _ref_footprint_matrix(els, radius), footprint.footprint_matrix(els, radius)
            for a in ("indptr", "indices", "data"):
                assert np.array_equal(getattr(F0, a), getattr(F1, a)), (radius, a)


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
    The cap by the surface's size keeps its inside from being averaged rim to rim: the
    shapes' means stay close to the solve without a footprint (without the cap the whole room
    came out 4-9% brighter).  Measured with the surfel directions: at most 2.7%; with the
    Fibonacci directions (the default since issue 14): median 0.6%, at most 3.9% (the
    lampshade, +8.2% against path without the footprint, +12.4% with it; with the surfel
    directions +16.8% and +19.6%).  Tolerances: median 1.5%, at most 4.5%."""
    model = load_scene("room")
    m0 = np.array([s["mean_radiance"][1] for s in solve_scene(
        model, Params(resolution=16, footprint=0)).shape_means()])
    m2 = np.array([s["mean_radiance"][1] for s in solve_scene(
        model, Params(resolution=16, footprint=2)).shape_means()])
    d = np.abs(m2 / m0 - 1)
    assert np.median(d) < 0.015 and d.max() < 0.045, d


def test_negative_footprint_is_refused():
    with pytest.raises(DiscradError, match="footprint"):
        Params(footprint=-1.0).check()
