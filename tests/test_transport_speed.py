"""The compiled line set-up (:mod:`mitsuba_discrad.transport.line_kernels`) against the numpy
code it replaced (kept here as the reference, verbatim but for names and the rim test,
:func:`_ref_inside_rim`, added with the kernels' rim facets): the same entries, sources
and weights per direction, bit for bit; the same matrix ``A`` (rows, columns; values to 1e-12
relative: only the order in which one pair's samples are summed differs), the same ``env``,
``env_L`` and stats, on the bundled scenes at a small resolution, default and half spacing.
"""

import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.transport import PairAccumulator, lines
from mitsuba_discrad.transport.directions import discrete_sphere
from mitsuba_discrad.voxels.voxelize import Elements, voxelize

# --- the numpy reference (transport/lines.py before the kernels) ---------------------------


def _ref_line_entries(els: Elements, omega: np.ndarray, spacing: float):
    """Insert every element into the lines of direction ``omega`` that meet it.

    Returns
    -------
    e : (k,) int64 element of each entry
    line : (k,) int64 line key
    t : (k,) float64 ray parameter of the hit on the element's plane
    """
    s = spacing * els.grid.h
    u, v = lines.orthonormal_basis(omega)
    # the lattice is shifted by an irrational fraction of a cell so that centre rays of the
    # (rational) discrete directions do not line up with voxel faces
    shift = np.array([0.6180339887498949, 0.4142135623730951]) * s
    ndw = els.n @ omega
    idx = np.nonzero(np.abs(ndw) > 1e-7)[0]
    lo, hi = els.box_min[idx], els.box_max[idx]
    c = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    # candidate lines: lattice points inside the projection of the element's box
    cu, cv = (c @ u - shift[0]) / s, (c @ v - shift[1]) / s
    ru, rv = half @ np.abs(u) / s, half @ np.abs(v) / s
    u0 = np.ceil(cu - ru - 1e-9).astype(np.int64)
    v0 = np.ceil(cv - rv - 1e-9).astype(np.int64)
    nu = np.maximum(np.floor(cu + ru + 1e-9).astype(np.int64) - u0 + 1, 0)
    nv = np.maximum(np.floor(cv + rv + 1e-9).astype(np.int64) - v0 + 1, 0)
    count = nu * nv
    rep = np.repeat(np.arange(len(idx)), count)
    local = np.arange(len(rep)) - np.repeat(np.cumsum(count) - count, count)
    qu = u0[rep] + local // nv[rep]
    qv = v0[rep] + local % nv[rep]
    e = idx[rep]
    # the centre ray q + t omega meets the element's plane n.(x - p) = 0 at t
    a = s * qu + shift[0]
    b = s * qv + shift[1]
    n_e = els.n[e]
    t = (np.einsum("ij,ij->i", n_e, els.p[e]) - a * (n_e @ u) - b * (n_e @ v)) / ndw[e]
    # half-open boxes [min, max) partition space: a ray on a shared face counts once; flat
    # axes (the plane of an axis-aligned facet) are closed
    tol = 1e-9 * els.grid.h
    inside = np.ones(len(e), bool)
    for k in range(3):
        x = a * u[k] + b * v[k] + t * omega[k]
        lk, hk = lo[rep, k], hi[rep, k]
        flat = hk - lk <= 2 * tol
        inside &= (x >= lk - tol) & ((x < hk - tol) | (flat & (x <= hk + tol)))
    inside[inside] = _ref_inside_rim(els, e[inside], a[inside], b[inside], t[inside], u, v,
                                     omega)
    e, qu, qv, t = e[inside], qu[inside], qv[inside], t[inside]
    off = 1 << 31
    line = (qu + off) * (1 << 32) + (qv + off)
    return e, line, t


def _ref_inside_rim(els: Elements, e, a, b, t, u, v, omega):
    """The rim test (added to this reference with the kernels' rim facets,
    :mod:`mitsuba_discrad.voxels.rims`): a hit of an element with rim facets is kept only
    inside one of them (all three edge functions ``m . x >= o - tau``)."""
    keep = np.ones(len(e), bool)
    if els.rim_start is None:
        return keep
    count = np.diff(els.rim_start)[e]
    j = np.flatnonzero(count)
    if not len(j):
        return keep
    x = [a[j] * u[k] + b[j] * v[k] + t[j] * omega[k] for k in range(3)]
    rep = np.repeat(np.arange(len(j)), count[j])
    first = np.cumsum(count[j]) - count[j]
    f = els.rim_start[e[j]][rep] + np.arange(len(rep)) - first[rep]
    rows = els.rim[f]  # (r, 3, 4)
    ok = np.ones(len(rep), bool)
    for k in range(3):
        ok &= (x[0][rep] * rows[:, k, 0] + x[1][rep] * rows[:, k, 1]
               + x[2][rep] * rows[:, k, 2]) >= rows[:, k, 3]
    keep[j] = np.bincount(rep, ok, minlength=len(j)) > 0
    return keep


def _ref_gather_direction(els: Elements, omega: np.ndarray, weight: float, spacing: float,
                     max_skip: int):
    """Gathered samples of one antipodal pair of directions (``omega`` and ``-omega``).

    Returns
    -------
    recv, src : (k,) int64
        Receiver and source element (-1: escaped, -2: blocked by a back face or unresolved).
    w : (k,) float64
        ``weight * |n . omega| / pi / c`` per sample.
    covered : (n,) float64
        ``weight * |n . omega| / pi`` for each element with at least one sample.
    lines : int
        Number of non-empty lines.
    """
    n = len(els)
    e, line, t, d, eps = _ref_sorted_entries(els, omega, spacing)
    k = len(e)
    src = _ref_find_sources(els, e, line, t, d, eps, max_skip)
    is_recv = d != 0
    w = _ref_line_weights(els, e, weight, spacing)
    covered = np.bincount(e[is_recv], weights=w[is_recv], minlength=n)
    lines = int(k > 0) + int(np.count_nonzero(line[1:] != line[:-1]))  # sorted by line
    return e[is_recv], src[is_recv], w[is_recv], covered, lines


def _ref_sorted_entries(els: Elements, omega: np.ndarray, spacing: float):
    """The line entries of ``omega`` sorted by line, then along it (:func:`line_entries`).

    Returns ``e``, ``line``, ``t`` (sorted), ``d = n_e . omega`` of each entry and the tie
    distance ``eps``.
    """
    e, line, t = _ref_line_entries(els, omega, spacing)
    ndw = els.n @ omega
    # at equal t, entries facing +omega come first: a receiver's touching neighbour (a shared
    # edge) then lies on the side it gathers from (see the tie rules in _find_sources)
    # (t is quantised to eps for the tie rule, so that rounding cannot split a tie)
    eps = 1e-4 * els.grid.h  # entries closer than this along the ray touch each other
    order = np.lexsort((-ndw[e], np.rint(t / eps), line))
    e, line, t = e[order], line[order], t[order]
    return e, line, t, ndw[e], eps


def _ref_find_sources(els: Elements, e, line, t, d, eps: float, max_skip: int) -> np.ndarray:
    """Source element of each sorted entry along the direction it faces (``sign d > 0``).

    Each receiver walks along its line, at most ``max_skip`` entries, towards the side its
    normal faces.  Returns ``src`` (k,) int64: the source element, -1 escaped (off the end of
    the line, also for entries with ``d = 0``), -2 blocked (a back face, or unresolved).
    """
    k = len(e)
    grp = els.group[e]
    shp, sde, ijk = els.shape[e], els.side[e], els.ijk[e]
    P = els.p[e]
    Nn = els.n[e]
    src = np.full(k, -1, np.int64)
    same_next = np.zeros(k, bool)
    same_next[:-1] = (line[1:] == line[:-1]) & (np.abs(t[1:] - t[:-1]) <= eps)
    for sign in (1, -1):
        # a back face with a facing entry right behind it (the two sides of a two-sided
        # surface, in either order) does not block: the ray meets the facing side
        if sign == 1:
            masked = np.zeros(k, bool)
            masked[:-1] = same_next[:-1] & (d[:-1] > 0) & (d[1:] < 0)
        else:
            masked = np.zeros(k, bool)
            masked[1:] = same_next[:-1] & (d[1:] < 0) & (d[:-1] > 0)
        recv_idx = np.nonzero(d * sign > 0)[0]
        m = recv_idx + sign
        pending = recv_idx
        for _ in range(max_skip):
            if len(pending) == 0:
                break
            valid = (m >= 0) & (m < k)
            mm = np.clip(m, 0, k - 1)
            same_line = valid & (line[mm] == line[pending])
            # found: facing the receiver -> source; facing away -> blocked; an entry that
            # touches the receiver (a shared edge) counts only if it faces it
            facing = d[mm] * sign < 0
            # the other side of the receiver's own shape in the receiver's voxel or one
            # touching it lies behind the surface (a facet of a thin curved shell whose plane
            # the ray meets inside the facet's box but beside the facet): look past it
            # so does its own side met from behind there (a neighbouring facet's plane met
            # beside that facet, past a crease)
            other_side = (shp[mm] == shp[pending]) & ((sde[mm] != sde[pending]) | ~facing) & (
                np.abs(ijk[mm] - ijk[pending]).max(axis=1) <= 1)
            ok = same_line & ~masked[mm] & ~other_side & (grp[mm] != grp[pending]) & (
                ((t[mm] - t[pending]) * sign > eps) | facing) & (
                np.einsum("ij,ij->i", P[mm] - P[pending], Nn[pending]) > 0)
            found = ok
            src[pending[found & facing]] = e[mm[found & facing]]
            src[pending[found & ~facing]] = -2
            # off the end of the line: escaped (src stays -1)
            keep = ~found & same_line
            pending, m = pending[keep], m[keep] + sign
        src[pending] = -2  # too many own-surface entries in a row: treat as blocked
    return src


def _ref_line_weights(els: Elements, e, weight: float, spacing: float) -> np.ndarray:
    """Weight of one line's sample at each entry: ``weight s^2 / (pi A_e)``."""
    # Each line stands for the s x s bundle of rays around its centre ray.  Element i is met
    # by A_i |n_i . omega| / s^2 lines on average, so one line carries the weight
    # (dOmega |n.omega| / pi) / (A_i |n.omega| / s^2) = dOmega s^2 / (pi A_i): an unbiased
    # estimate even for directions that happen to meet an element with no line at all
    # (dividing by the actual count instead would give grazing directions, which miss small
    # elements most often, too little weight: +23% on the parallel-plates view factor).
    s2 = (spacing * els.grid.h) ** 2
    return (weight * s2 / np.pi) / np.maximum(els.area[e], 1e-300)


def _ref_build(els, omega, dOmega, spacing=1.0, max_skip=24, env=None):
    t0 = time.perf_counter()
    Le = None if env is None else (np.asarray(env(omega), float), np.asarray(env(-omega), float))
    n = len(els)
    acc = PairAccumulator(n)
    nlines = 0
    threads = 2

    def one(d):
        return _ref_gather_direction(els, omega[d], float(dOmega[d]), spacing, max_skip)

    with ThreadPoolExecutor(max_workers=threads) as pool:
        for done, (recv, src, w, covered, nl) in enumerate(pool.map(one, range(len(omega)))):
            acc.add(recv, src, w, None if Le is None else np.where(
                (els.n[recv] @ omega[done] > 0)[:, None], Le[0][done], Le[1][done]))
            acc.covered += covered
            nlines += nl
    stats = {"lines": nlines, "spacing": spacing}
    return acc.finish("lines", 2 * len(omega), time.perf_counter() - t0, stats)


# --- the comparisons -----------------------------------------------------------------------

SCENES = ["cornell-box", "room", "thin-wall", "plates"]


def _env(d):
    """Some environment radiance varying with the direction."""
    return np.stack([1 + d[:, 0], 2 + d[:, 1] ** 2, 0.5 + d[:, 2]], 1)


@pytest.fixture(scope="module", params=SCENES)
def elements(request):
    return voxelize(load_scene(request.param), resolution=16)


def _canonical(A):
    A = A.tocsr().copy()
    A.sum_duplicates()
    A.sort_indices()
    return A


@pytest.mark.parametrize("spacing", [1.0, 0.5])
def test_directions_bit_identical(elements, spacing):
    """Per direction: entries in the same order, the same sources, weights and coverage."""
    omega, dOmega = discrete_sphere(3, half=True, nodes="surfel")
    for d in range(0, len(omega), 3):
        e0, l0, t0 = _ref_line_entries(elements, omega[d], spacing)
        e1, l1, t1 = lines.line_entries(elements, omega[d], spacing)
        assert np.array_equal(e0, e1) and np.array_equal(l0, l1) and np.array_equal(t0, t1)
        ref = _ref_gather_direction(elements, omega[d], float(dOmega[d]), spacing, 24)
        new = lines.gather_direction(elements, omega[d], float(dOmega[d]), spacing, 24)
        for a, b in zip(ref[:4], new[:4], strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        assert ref[4] == new[4]


@pytest.mark.parametrize("spacing", [1.0, 0.5])
def test_build_same_matrix(elements, spacing):
    omega, dOmega = discrete_sphere(4, half=True, nodes="surfel")
    T0 = _ref_build(elements, omega, dOmega, spacing=spacing, env=_env)
    T1 = lines.build(elements, omega, dOmega, spacing=spacing, env=_env)
    A0, A1 = _canonical(T0.A), _canonical(T1.A)
    assert np.array_equal(A0.indptr, A1.indptr) and np.array_equal(A0.indices, A1.indices)
    np.testing.assert_allclose(A1.data, A0.data, rtol=1e-12, atol=0)
    assert np.array_equal(T0.env, T1.env)
    assert np.array_equal(T0.env_L, T1.env_L)
    assert T0.stats == T1.stats
    assert (T1.method, T1.directions) == (T0.method, T0.directions)
    T2 = lines.build(elements, omega, dOmega, spacing=spacing, threads=1)
    assert T2.env_L is None
    assert np.array_equal(T2.env, T1.env) and np.array_equal(T2.A.data, T1.A.data)


def test_max_skip_zero_blocks_everything(elements):
    omega, dOmega = discrete_sphere(3, half=True, nodes="surfel")
    ref = _ref_gather_direction(elements, omega[1], float(dOmega[1]), 1.0, 0)
    new = lines.gather_direction(elements, omega[1], float(dOmega[1]), 1.0, 0)
    assert np.array_equal(ref[1], new[1]) and np.all(new[1] == -2)
