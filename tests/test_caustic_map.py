"""The caustic map (display/caustic_map.py): a kernel estimate of caustic irradiance over photons.

Analytic cases on synthetic photons (a uniform deposit, a sharp disc, sides and normals), the
value layout of :class:`CausticIndex`, then a solve whose caustic (a ceiling mirror's image of a
point light) the display meshes take from the map instead of the elements.
"""

from __future__ import annotations

import numpy as np
import pytest

from mitsuba_discrad.display.caustic_map import CausticIndex, CausticMap
from mitsuba_discrad.display.point_radiance import ElementIndex
from mitsuba_discrad.solve.caustics import CausticPhotons


def _plane_photons(xy, flux, shape=0, side=0, normal=(0.0, 0.0, 1.0)):
    """Photons at ``(x, y, 0)`` with the given per-photon flux (one value, grey)."""
    k = len(xy)
    p = np.column_stack([xy, np.zeros(k)])
    return CausticPhotons(p, np.tile(normal, (k, 1)), np.full(k, shape), np.full(k, side),
                          np.full((k, 3), flux))


def _grid_points(lo, hi, n=15):
    g = np.linspace(lo, hi, n)
    X, Y = np.meshgrid(g, g)
    return np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])


def test_uniform_deposit_gives_uniform_irradiance():
    """200k photons uniform on the unit square, irradiance E = 2 (total flux 2): the map gives
    E / pi in the interior (more than one kernel radius from the edge) without bias: the mean
    of 225 points within 1%, their spread as predicted, sqrt(1.8 / 127) = 12% (within 10 to
    15%; measured: mean 0.5%, spread 12%); the kernel radius is the 128th neighbour's, about
    sqrt(128 / (pi 200k)) = 0.014, below the voxel size 0.05."""
    rng = np.random.default_rng(0)
    n = 200_000
    cmap = CausticMap(_plane_photons(rng.random((n, 2)), 2.0 / n), h=0.05, neighbours=128)
    H, R = cmap.incident_at(_grid_points(0.1, 0.9), [0, 0, 1], 0, 0, with_radius=True)
    want = 2.0 / np.pi
    assert H.mean() == pytest.approx(want, rel=0.01)
    assert 0.10 < np.std(H[:, 0] / want) < 0.15
    assert np.allclose(R, np.sqrt(128 / (np.pi * n)), rtol=0.3) and R.max() < 0.05


def test_sparse_photons_keep_the_voxel_radius():
    """Few photons (2000 on the unit square, ~16 per kernel disc of one voxel 0.05): the radius
    stays at the voxel size and the estimate is the fixed-kernel one, unbiased (mean of 225
    points within 5%: 225 correlated estimates of 30% noise; measured 1%)."""
    rng = np.random.default_rng(1)
    n = 2000
    cmap = CausticMap(_plane_photons(rng.random((n, 2)), 1.0 / n), h=0.05, neighbours=128)
    H, R = cmap.incident_at(_grid_points(0.1, 0.9), [0, 0, 1], 0, 0, with_radius=True)
    assert np.all(R == 0.05)
    assert H.mean() == pytest.approx(1.0 / np.pi, rel=0.05)


def test_sharp_disc_is_resolved_below_the_voxel():
    """A bright disc (radius 0.2, irradiance 20) on a dim floor (irradiance 1), voxel size
    0.1: a quarter voxel inside the edge the map gives > 85% of the disc's value, a quarter
    voxel outside < 15% of it (measured 95% and 6%), the voxel-scale average (an element
    across the edge) would give about half on both."""
    rng = np.random.default_rng(2)
    n_bg = 100_000
    bg = rng.random((n_bg, 2)) * 2 - 1  # area 4, flux 4: irradiance 1
    r0, n_disc = 0.2, 200_000
    a = rng.random(n_disc) * 2 * np.pi
    r = r0 * np.sqrt(rng.random(n_disc))
    disc = np.column_stack([r * np.cos(a), r * np.sin(a)])  # flux 19 pi r0^2: 19 more
    ph = _plane_photons(np.concatenate([bg, disc]), 0.0)
    ph.flux[:n_bg] = 4.0 / n_bg
    ph.flux[n_bg:] = 19.0 * np.pi * r0**2 / n_disc
    cmap = CausticMap(ph, h=0.1, neighbours=128)
    t = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)])
    inside = cmap.incident_at((r0 - 0.025) * ring, [0, 0, 1], 0, 0) * np.pi
    outside = cmap.incident_at((r0 + 0.025) * ring, [0, 0, 1], 0, 0) * np.pi
    assert inside.mean() > 0.85 * 20 and inside.min() > 0.7 * 20
    assert outside.mean() < 0.15 * 20 and outside.max() < 0.25 * 20


def test_sides_shapes_and_normals_are_kept_apart():
    """Photons of the back side, of another shape or with an incompatible normal add nothing;
    a point with no photon of its group gets 0."""
    rng = np.random.default_rng(3)
    xy = rng.random((5000, 2))
    front = _plane_photons(xy, 1e-3)
    parts = [front, _plane_photons(xy, 5e-3, side=1), _plane_photons(xy, 7e-3, shape=1),
             _plane_photons(xy, 9e-3, normal=(1.0, 0.0, 0.0))]
    both = CausticPhotons(*[np.concatenate([getattr(q, f) for q in parts])
                            for f in ("p", "n", "shape", "side", "flux")])
    pts = _grid_points(0.3, 0.7, 5)
    ref = CausticMap(front, h=0.1, neighbours=64).incident_at(pts, [0, 0, 1], 0, 0)
    got = CausticMap(both, h=0.1, neighbours=64)
    H = got.incident_at(pts, [0, 0, 1], 0, 0)
    # the other groups' photons shrink no radius (their own trees); the tilted ones share
    # the front's tree (same shape and side), so the radius differs: same mean within noise
    assert H.mean() == pytest.approx(ref.mean(), rel=0.1) and H.mean() < 1.5e-3 * 5000 / np.pi
    back = got.incident_at(pts, [0, 0, -1], 0, 1)
    assert back.mean() == pytest.approx(5 * ref.mean(), rel=0.1)
    assert np.all(got.incident_at(pts, [0, 0, 1], 2, 0) == 0)


def _reference_map(cmap, ph, P, Nq, S, D):
    """The module docstring's estimate by brute force over every photon: ``R`` the distance to
    the ``K``-th nearest photon of the point's shape and side when below ``R_max`` (else
    ``R_max``), the biweight sum of the compatible photons within ``R``."""
    Nq = Nq / np.linalg.norm(Nq, axis=1, keepdims=True)
    nside = np.where(ph.side[:, None] == 1, -ph.n, ph.n)
    H, R = np.zeros((len(P), 3)), np.full(len(P), cmap.R_max)
    groups = {key: np.flatnonzero((ph.shape == key[0]) & (ph.side == key[1]))
              for key in set(zip(S.tolist(), D.tolist(), strict=True))}
    for i, x in enumerate(P):
        own = groups[(S[i], D[i])]
        d = np.sqrt(np.sum((ph.p[own] - x) ** 2, axis=1))
        inside = np.sort(d[d < cmap.R_max])
        r = max(inside[cmap.K - 1] if len(inside) >= cmap.K else cmap.R_max, 1e-12 * cmap.R_max)
        w = 3 / (np.pi * r * r) * np.clip(1 - (d / r) ** 2, 0, None) ** 2
        w *= (d < cmap.R_max) & (nside[own] @ Nq[i] > cmap.min_cos)
        H[i], R[i] = w @ ph.flux[own] / np.pi, r
    return H, R


def test_grid_search_matches_the_brute_force_estimate():
    """The compiled shell search (display/ball_kernels.py) finds the exact K-th nearest
    photon: 30k photons of 3 shapes and both sides on a plane, a third of them in a focus
    (radius 0.02), a sixth in a sharper one (0.004) and tilted normals, at 400 points in and
    out of the foci and off the plane, K 128 with R_max 0.05 and K 16 with R_max 0.01 (kernel
    radii down to 0.0038 and 0.0016; 54 and 32 points search the fine grid of the dense
    cells): radii equal to the brute-force ones within 1e-15 relative, the estimate within
    1e-12 relative (measured: exactly equal radii, estimates ~1e-15)."""
    rng = np.random.default_rng(5)
    n, k = 30_000, 400
    p = np.column_stack([rng.random((n, 2)), 0.01 * rng.random(n)])
    p[: n // 3, :2] = 0.5 + 0.02 * rng.normal(size=(n // 3, 2))
    p[n // 3:n // 2, :2] = 0.3 + 0.004 * rng.normal(size=(n // 2 - n // 3, 2))
    nrm = rng.normal(size=(n, 3)) * 0.5 + [0, 0, 1]
    ph = CausticPhotons(p, nrm / np.linalg.norm(nrm, axis=1, keepdims=True),
                        rng.integers(0, 3, n), rng.integers(0, 2, n), rng.random((n, 3)))
    P = np.column_stack([rng.random((k, 2)) * 1.2 - 0.1, 0.04 * rng.random(k)])
    P[: k // 2, :2] = 0.5 + 0.03 * rng.normal(size=(k // 2, 2))
    P[k // 2:3 * k // 4, :2] = 0.3 + 0.006 * rng.normal(size=(k // 4, 2))
    Nq = rng.normal(size=(k, 3)) * 0.5 + [0, 0, np.pi / 3]
    S, D = rng.integers(0, 4, k), rng.integers(0, 2, k)
    for K, h, sharp in ((128, 0.05, 0.5), (16, 0.01, 1.0)):
        cmap = CausticMap(ph, h=h, neighbours=K)
        H, R = cmap.incident_at(P, Nq, S, D, with_radius=True)
        H0, R0 = _reference_map(cmap, ph, P, Nq, S, D)
        np.testing.assert_allclose(R, R0, rtol=1e-15, atol=0)
        np.testing.assert_allclose(H, H0, rtol=1e-12, atol=1e-12 * np.abs(H0).max())
        # both regimes are taken (measured: 118 and 62 points below, 185 and 338 at R_max)
        assert (R < sharp * cmap.R_max).sum() > 50 and (R == cmap.R_max).sum() > 150


def test_caustic_index_adds_the_map_to_the_values():
    """``CausticIndex`` adds ``H`` to the ``Lin`` groups and ``rho H`` to the ``L`` group, and
    drops ``rho``: on constant element values the vertex values are exact."""
    rng = np.random.default_rng(4)
    g = np.linspace(0.05, 0.95, 10)
    X, Y = np.meshgrid(g, g)
    p = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    index = ElementIndex(p, np.tile([0, 0, 1.0], (len(p), 1)), np.full(len(p), 0.01),
                         np.zeros(len(p)), np.zeros(len(p)), 0.1)
    cmap = CausticMap(_plane_photons(rng.random((50_000, 2)), 3.0 / 50_000), h=0.1)
    ci = CausticIndex(index, cmap, ("L", "Lin", "rho"))
    vals = np.tile([0.1, 0.2, 0.3, 1.0, 1.0, 1.0, 0.5, 0.5, 0.25], (len(p), 1))
    q = _grid_points(0.3, 0.7, 4)
    H = cmap.incident_at(q, [0, 0, 1], 0, 0)
    out = ci.radiance_at(q, [0, 0, 1], 0, 0, vals)
    assert out.shape == (len(q), 6)
    assert np.allclose(out[:, :3], [0.1, 0.2, 0.3] + np.array([0.5, 0.5, 0.25]) * H)
    assert np.allclose(out[:, 3:], 1.0 + H)
    with pytest.raises(ValueError):
        CausticIndex(index, cmap, ("L", "Lin"))


def _gouraud_mean(m, values, half=0.7):
    """Area mean of Gouraud-shaded vertex ``values`` over the faces of display mesh ``m``
    whose centroid lies within ``|x|, |z| < half`` (away from the floor's edges)."""
    T = m.V[m.F]
    c = T.mean(1)
    inner = np.all(np.abs(c[:, [0, 2]]) < half, axis=1)
    A = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    v = values[m.F].mean(axis=(1, 2))
    return float(np.sum((A * v)[inner]) / np.sum(A[inner]))


def test_display_meshes_take_the_caustic_from_the_map(mi):
    """A point light under a ceiling mirror (the image-source case of test_caustics), solved
    at resolution 16: the photons are kept in the result with the elements' flux; on the same
    display mesh the floor, away from its edges, gets the same light from the map as from the
    elements where the caustic is smooth (Gouraud area means of ``Lin`` and ``Lin_ind`` within
    2%); the adaptive mesh splits where the map's caustic varies."""
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.display.meshes import MeshParams, display_meshes
    from mitsuba_discrad.solve.pipeline import Params, solve_scene

    T = mi.ScalarTransform4f
    scene = {"type": "scene",
             "floor": {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": 0.5},
                       "to_world": T().rotate([1, 0, 0], -90)},
             "mirror": {"type": "rectangle",
                        "to_world": T().translate([0, 2, 0]).rotate([1, 0, 0], 90).scale(0.6),
                        "bsdf": {"type": "conductor", "material": "none"}},
             "light": {"type": "point", "position": [0, 1, 0], "intensity": 10.0}}
    r = solve_scene(load_scene(scene), Params(resolution=16, photons=1 << 19))
    assert r.caustic_photons is not None and len(r.caustic_photons) > 10_000
    assert r.caustic_photons.flux.astype(np.float64).sum(0) == pytest.approx(
        (np.pi * r.elements.area[:, None] * r.H_caustic).sum(0), rel=1e-4)
    out = {}
    for mode in ("map", "elements"):  # the same mesh for both (uniform: no caustic splits)
        mp = MeshParams(caustics=mode, mesh="uniform", max_edge=0.5)
        m = [d for d in display_meshes(r, mp) if d.id == "floor"][0]
        out[mode] = _gouraud_mean(m, m.Lin_ind), _gouraud_mean(m, m.Lin), len(m.F)
    assert out["map"][2] == out["elements"][2]
    assert out["map"][0] == pytest.approx(out["elements"][0], rel=0.02)
    assert out["map"][1] == pytest.approx(out["elements"][1], rel=0.02)
    ad = [d for d in display_meshes(r, MeshParams()) if d.id == "floor"][0]
    assert ad.stats["caustic_splits"] > 0 and np.all(np.isfinite(ad.Lin_ind))
