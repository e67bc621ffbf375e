"""The compiled voxelisation and display kernels give bit-identical results to the numpy code
they replaced (:mod:`mitsuba_discrad.voxels.voxel_kernels`, :mod:`.display.mesh_kernels`,
the placeholder attributes of :func:`.solution.format.mesh_shape`).

The numpy code is kept here as the reference (copied from ``voxels/voxelize.py`` and
``display/transfer.py`` before the kernels): every element array of :func:`.voxelize` (keys,
centroids, normals, areas, rho, E, boxes) must be *equal*, not close, on scenes with one- and
two-sided shapes, textures, an analytic sphere and a fine mesh (faces smaller than a sample
cell, the case of 1M-face scenes), as must the crease normals, welding and longest edges.
"""

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.display import subdivide, transfer
from mitsuba_discrad.scene.materials import eval_emission, eval_reflectance
from mitsuba_discrad.voxels import voxelize as vx

FIELDS = ("key", "ijk", "p", "n", "area", "rho", "E", "shape", "side", "group", "box_min",
          "box_max")


# --- the numpy reference (the code before the kernels) ------------------------------------

def sample_faces(T: np.ndarray, N: np.ndarray, origin: np.ndarray, delta: float):
    """Scan-convert triangles in their dominant plane and lift the samples to the facet plane.

    Parameters
    ----------
    T : (m, 3, 3) float64
        Triangle corners.
    N : (m, 3) float64
        Unit normals.
    origin : (3,) float64
        Origin of the sample lattice.
    delta : float
        Sample spacing.

    Returns
    -------
    tri : (s,) int64
        Triangle of each sample.
    P : (s, 3) float64
        Sample positions on the facets.
    bary : (s, 3) float64
        Barycentric coordinates of each sample.
    """
    m = len(T)
    k = np.argmax(np.abs(N), axis=1)
    a = (k + 1) % 3
    b = (k + 2) % 3
    r = np.arange(m)
    U = (T[r[:, None], np.arange(3)[None, :], a[:, None]] - origin[a][:, None]) / delta  # (m,3)
    W = (T[r[:, None], np.arange(3)[None, :], b[:, None]] - origin[b][:, None]) / delta
    # sample centres at (i + o) delta with an irrational offset o (not 1/2): a facet edge that
    # lies on the lattice (the diagonal of an axis-aligned square) then never passes exactly
    # through samples, which both triangles would count (extra area along the diagonal)
    o = vx.SAMPLE_OFFSET
    i0 = np.ceil(U.min(1) - o).astype(np.int64)
    i1 = np.floor(U.max(1) - o).astype(np.int64)
    j0 = np.ceil(W.min(1) - o).astype(np.int64)
    j1 = np.floor(W.max(1) - o).astype(np.int64)
    nu = np.maximum(i1 - i0 + 1, 0)
    nv = np.maximum(j1 - j0 + 1, 0)
    count = nu * nv
    out_tri, out_P, out_bary = [], [], []
    # batch triangles so that candidates in flight stay bounded
    csum = np.cumsum(count)
    start = 0
    while start < m:
        limit = (csum[start - 1] if start > 0 else 0) + vx.SAMPLE_BATCH
        stop = max(int(np.searchsorted(csum, limit, side="right")), start + 1)
        sel = np.arange(start, min(stop, m))
        start = sel[-1] + 1
        c = count[sel]
        if c.sum() == 0:
            continue
        tri = np.repeat(sel, c)
        local = np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)
        uu = i0[tri] + local // nv[tri] + o
        vv = j0[tri] + local % nv[tri] + o
        # barycentric coordinates in the projection
        u0, u1, u2 = U[tri, 0], U[tri, 1], U[tri, 2]
        w0, w1, w2 = W[tri, 0], W[tri, 1], W[tri, 2]
        det = (u1 - u0) * (w2 - w0) - (u2 - u0) * (w1 - w0)
        l1 = ((uu - u0) * (w2 - w0) - (u2 - u0) * (vv - w0)) / det
        l2 = ((u1 - u0) * (vv - w0) - (uu - u0) * (w1 - w0)) / det
        l0 = 1.0 - l1 - l2
        eps = -1e-9
        inside = (l0 >= eps) & (l1 >= eps) & (l2 >= eps)
        tri, l0, l1, l2 = tri[inside], l0[inside], l1[inside], l2[inside]
        bary = np.stack([l0, l1, l2], axis=1)
        out_tri.append(tri)
        out_bary.append(bary)
        out_P.append(np.einsum("sj,sjd->sd", bary, T[tri]))
    if not out_tri:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(out_tri), np.concatenate(out_P), np.concatenate(out_bary)


def sample_edges(T: np.ndarray, delta: float):
    """Points along every triangle edge at spacing <= delta: (tri, P, bary)."""
    tris, Ps, barys = [], [], []
    for e in range(3):
        A, B = T[:, e], T[:, (e + 1) % 3]
        L = np.linalg.norm(B - A, axis=1)
        n = np.maximum(np.ceil(L / delta).astype(np.int64), 1)
        tri = np.repeat(np.arange(len(T)), n)
        local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        t = (local + 0.5) / n[tri]
        bary = np.zeros((len(tri), 3))
        bary[:, e] = 1 - t
        bary[:, (e + 1) % 3] = t
        tris.append(tri)
        barys.append(bary)
        Ps.append(A[tri] + t[:, None] * (B - A)[tri])
    return np.concatenate(tris), np.concatenate(Ps), np.concatenate(barys)


def _crossing_samples(T, N, origin, h, delta, nudge):
    """The crossing samples of :func:`.voxel_kernels.crossing_samples`, one facet, level and
    point at a time in Python (the same operations in the same order)."""
    tri, P, bary = [], [], []
    for f in range(len(T)):
        k = 0
        for c in (1, 2):
            if abs(N[f, c]) > abs(N[f, k]):
                k = c
        g = -N[f, k] * N[f]
        g[k] += 1.0
        gk = 1.0 - N[f, k] * N[f, k]
        if gk <= 1e-12:
            continue
        z = T[f, :, k]
        for j in range(int(np.ceil((z.min() - origin[k]) / h)),
                       int(np.floor((z.max() - origin[k]) / h)) + 1):
            zj = origin[k] + j * h
            ends = []
            for e in range(3):
                e1 = (e + 1) % 3
                if (z[e] - zj) * (z[e1] - zj) < 0 and len(ends) < 2:
                    t = (zj - z[e]) / (z[e1] - z[e])
                    b = np.zeros(3)
                    b[e], b[e1] = 1 - t, t
                    ends.append((T[f, e] + t * (T[f, e1] - T[f, e]), b))
            if len(ends) != 2:
                continue
            (p0, b0), (p1, b1) = ends
            d = p1 - p0
            L = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            ts = [0.0, 1.0]  # cut where it crosses the voxel faces of the other two axes
            for c in range(3):
                if c == k or p0[c] == p1[c]:
                    continue
                lo, hi = min(p0[c], p1[c]), max(p0[c], p1[c])
                for jj in range(int(np.ceil((lo - origin[c]) / h)),
                                int(np.floor((hi - origin[c]) / h)) + 1):
                    t = (origin[c] + jj * h - p0[c]) / (p1[c] - p0[c])
                    if 0.0 < t < 1.0:
                        ts.append(t)
            ts = sorted(ts)
            for q in range(len(ts) - 1):
                n = max(int(np.ceil((ts[q + 1] - ts[q]) * L / delta)), 1)
                for i in range(n):
                    t = ts[q] + (i + 0.5) / n * (ts[q + 1] - ts[q])
                    for sign in (-1.0, 1.0):
                        tri.append(f)
                        P.append(p0 + t * d + (sign * nudge / gk) * g)
                        bary.append(b0 + t * (b1 - b0))
    return (np.array(tri, np.int64), np.array(P).reshape(-1, 3), np.array(bary).reshape(-1, 3))


def _weighted_samples(T, N, A, origin, delta, progress=None, h=None):
    """Face, edge and crossing samples of every facet with the area each stands for:
    (tri, P, bary, w).

    A scan-conversion sample covers ``delta^2 / |n_k|`` of its facet; edge and crossing samples
    are there for occupancy and carry a token weight; a facet too small to get any sample is
    represented by its centroid.  The weights are renormalised so that each facet's samples sum
    to its exact area.
    """
    tri, P, bary = sample_faces(T, N, origin, delta)
    if progress:
        progress("voxelise", 0.5)
    etri, eP, ebary = sample_edges(T, delta)
    if h is not None and len(T):
        ctri, cP, cbary = _crossing_samples(T, N, origin, h, delta, vx.CROSSING_NUDGE * h)
        etri = np.concatenate([etri, ctri])
        eP = np.concatenate([eP, cP])
        ebary = np.concatenate([ebary, cbary])
    cos_k = np.abs(N).max(1)
    w = np.concatenate([delta**2 / cos_k[tri], 1e-3 * delta**2 / cos_k[etri]])
    tri = np.concatenate([tri, etri])
    P = np.concatenate([P, eP])
    bary = np.concatenate([bary, ebary])
    missing = np.setdiff1d(np.arange(len(T)), tri)
    if len(missing):
        tri = np.concatenate([tri, missing])
        P = np.concatenate([P, T[missing].mean(1)])
        bary = np.concatenate([bary, np.full((len(missing), 3), 1 / 3)])
        w = np.concatenate([w, A[missing]])
    w *= (A / np.bincount(tri, weights=w, minlength=len(T)))[tri]
    return tri, P, bary, w


def _element_keys(grid, T, N, fshape, tri, P, S: int):
    """Element key of every sample, ``(voxel key * S + shape) * NBINS + orientation bin``:
    the sorted distinct keys and each sample's index into them."""
    # voxel of each sample; a sample exactly on a voxel face (a facet edge on a grid plane) goes
    # to the side of its own facet: nudge it a hair towards the facet's centroid
    ijk = grid.voxel_of(P + 1e-6 * grid.h * vx._unit(T[tri].mean(1) - P))
    np.clip(ijk, 0, grid.dims - 1, out=ijk)
    vkey = grid.key(ijk)
    bins = np.argmax(N @ vx.LATTICE_DIRS.T, axis=1)  # orientation bin of each face
    ekey = (vkey * S + fshape[tri]) * vx.NBINS + bins[tri]
    return np.unique(ekey, return_inverse=True)


def _sample_values(scene, sshape, sface, bary):
    """Reflectance and emitted radiance at every sample (shape, face, barycentric), (s, 3) each:
    textured reflectance and textured area emitters are evaluated at the sample's ``uv``."""
    rho_s = np.zeros((len(sshape), 3))
    E_s = np.zeros((len(sshape), 3))
    for si, s in enumerate(scene.shapes):
        m = sshape == si
        if not m.any():
            continue
        rho_s[m] = eval_reflectance(s, sface[m], bary[m]) if s.textured else s.rho[sface[m]]
        E_s[m] = eval_emission(s, sface[m], bary[m]) if s.emitting else 0.0
    return rho_s, E_s


def _element_boxes(grid, T, tri, P, inv, ne: int, vox, delta: float):
    """The box of each element's samples, grown by half a sample cell, (ne, 3) min and max.

    A sample stands for a delta-sized patch; the box stays within the voxel and within the
    bounding boxes of the element's facets (an element must not poke past the edge of its
    facet, e.g. through the corner of a room).
    """
    bmin = np.full((ne, 3), np.inf)
    bmax = np.full((ne, 3), -np.inf)
    for c in range(3):
        np.minimum.at(bmin[:, c], inv, P[:, c])
        np.maximum.at(bmax[:, c], inv, P[:, c])
    fmin, fmax = T.min(1)[tri], T.max(1)[tri]
    cmin = np.full((ne, 3), np.inf)
    cmax = np.full((ne, 3), -np.inf)
    for c in range(3):
        np.minimum.at(cmin[:, c], inv, fmin[:, c])
        np.maximum.at(cmax[:, c], inv, fmax[:, c])
    lo = grid.origin + vox * grid.h
    grow = (0.5 + abs(vx.SAMPLE_OFFSET - 0.5)) * delta  # reach the voxel faces from any sample
    bmin = np.maximum(np.maximum(bmin - grow, lo), cmin)
    bmax = np.minimum(np.minimum(bmax + grow, lo + grid.h), cmax)
    return bmin, bmax


def _corner_normals(V, F, N, A, crease_angle):
    """Per face corner, the smoothed normal of the incident faces within ``crease_angle``.

    Returns ``CN`` (3 m, 3) unit normals (corner ``3 f + j``) and ``smooth`` (3 m,) bool: every
    face incident to the corner's vertex is within the angle (then ``CN`` is the vertex normal).
    Vectorised over corners, one step per rank of incident face: O(sum of corner valences).  A
    mesh whose normals all lie within ``crease_angle / 2`` of their mean (a planar wall) is smooth
    everywhere and skips the loop.
    """
    m = len(F)
    v = F.ravel()  # corner c = 3 f + j
    f_of = np.repeat(np.arange(m), 3)
    cos_max = np.cos(np.radians(crease_angle))
    vn = transfer.vertex_normals(V, F, N, A)
    nbar = transfer._unit((N * A[:, None]).sum(0))
    if m == 0 or (N @ nbar >= np.cos(np.radians(crease_angle) / 2)).all():
        return vn[v], np.ones(3 * m, bool)
    order = np.argsort(v, kind="stable")
    val = np.bincount(v, minlength=len(V))
    first = np.concatenate([[0], np.cumsum(val)[:-1]])
    start, count = first[v], val[v]
    wN = N * A[:, None]
    acc = np.zeros((3 * m, 3))
    nclose = np.zeros(3 * m, np.int64)
    act = np.arange(3 * m)
    t = 0
    while len(act):
        act = act[count[act] > t]
        g = f_of[order[start[act] + t]]
        close = np.einsum("ij,ij->i", N[g], N[f_of[act]]) >= cos_max - 1e-12
        acc[act[close]] += wN[g[close]]
        nclose[act[close]] += 1
        t += 1
    nrm = np.linalg.norm(acc, axis=1, keepdims=True)
    CN = np.where(nrm > 1e-300, acc / np.maximum(nrm, 1e-300), N[f_of])
    smooth = nclose == count
    CN[smooth] = vn[v[smooth]]
    return CN, smooth


def _reference_voxelize(monkeypatch, scene, resolution):
    with monkeypatch.context() as m:
        m.setattr(vx, "_weighted_samples", _weighted_samples)
        m.setattr(vx, "_element_keys", _element_keys)
        m.setattr(vx, "_element_boxes", _element_boxes)
        m.setattr(vx, "_sample_values", lambda scene, fshape, fface, tri, bary:
                  _sample_values(scene, fshape[tri], fface[tri], bary))
        return vx.voxelize(scene, resolution)


def _fine_sphere(n_rings=40):
    """A lat-long sphere mesh of 2 n (n - 1) faces, most smaller than a sample cell at the
    resolutions tested, in a box (two-sided walls)."""
    import mitsuba as mi

    th = np.linspace(0, np.pi, n_rings + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, 2 * n_rings, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    r = 0.3 * (1 + 0.05 * np.sin(5 * t) * np.sin(7 * p))
    V = np.concatenate([[[0, 0.3, 0]], np.stack([r * np.sin(t) * np.cos(p), r * np.cos(t),
                                                  r * np.sin(t) * np.sin(p)], -1).reshape(-1, 3),
                        [[0, -0.3, 0]]])
    nu, i = 2 * n_rings, np.arange(2 * n_rings)
    j = (i + 1) % nu
    F = [np.stack([np.zeros(nu, int), 1 + j, 1 + i], 1)]
    for k in range(n_rings - 2):
        a, b = 1 + k * nu, 1 + (k + 1) * nu
        F += [np.stack([a + i, a + j, b + j], 1), np.stack([a + i, b + j, b + i], 1)]
    last = 1 + (n_rings - 2) * nu
    F.append(np.stack([np.full(nu, len(V) - 1), last + i, last + j], 1))
    mesh = mi.Mesh("fine", len(V), sum(len(f) for f in F))
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(V.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(np.concatenate(F).astype(np.uint32).ravel())
    params.update()
    white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.6, 0.5]}}
    return {"type": "scene", "fine": mesh,
            "box": {"type": "cube", "to_world": mi.ScalarTransform4f().scale(0.8),
                    "bsdf": {"type": "twosided", "material": white}},
            "light": {"type": "rectangle", "emitter": {"type": "area"},
                      "to_world": mi.ScalarTransform4f().translate([0, 0.7, 0]).scale(0.2)
                      @ mi.ScalarTransform4f().rotate([1, 0, 0], 90)}}


@pytest.mark.parametrize("scene, resolution", [
    ("cornell-box", 32), ("textured-room", 20), ("cornell-box-specular", 24),
    ("fine-sphere", 24), ("fine-sphere", 13)])
def test_voxelize_is_identical_to_the_numpy_code(monkeypatch, scene, resolution):
    model = load_scene(_fine_sphere() if scene == "fine-sphere" else scene)
    got = vx.voxelize(model, resolution)
    want = _reference_voxelize(monkeypatch, model, resolution)
    assert len(got) > 1000
    for k in FIELDS:
        a, b = getattr(got, k), getattr(want, k)
        assert a.dtype == b.dtype and a.shape == b.shape, k
        assert np.array_equal(a, b), k
    assert got.stats == want.stats


@pytest.mark.parametrize("scene", ["cornell-box", "fine-sphere"])
def test_corner_normals_weld_and_longest_are_identical(scene):
    model = load_scene(_fine_sphere() if scene == "fine-sphere" else scene)
    for s in model.shapes:
        N, A, _ = transfer.face_geometry(s.V, s.F)
        for sign in (1, -1):  # the back side is asked with -N
            CN, smooth = transfer._corner_normals(s.V, s.F, sign * N, A, 30.0)
            CN0, smooth0 = _corner_normals(s.V, s.F, sign * N, A, 30.0)
            assert np.array_equal(CN, CN0) and np.array_equal(smooth, smooth0)
        T = s.V[s.F]
        e = np.stack([T[:, 1] - T[:, 0], T[:, 2] - T[:, 1], T[:, 0] - T[:, 2]], axis=1)
        assert np.array_equal(subdivide._longest(s.V, s.F),
                              np.sqrt(np.einsum("mjc,mjc->mj", e, e).max(axis=1)))
        for V in (s.V, np.round(s.V, 1) * np.where(np.arange(len(s.V)) % 3, 1.0, -1.0)[:, None]):
            _, first, inv = np.unique(V, axis=0, return_index=True, return_inverse=True)
            V2, F2, idx = subdivide.weld_vertices(V, s.F)
            assert np.array_equal(V2, V[first]) and np.array_equal(idx, inv.ravel())
            assert np.array_equal(F2, inv.ravel()[s.F])


def test_display_normals_areas_are_face_geometrys():
    from mitsuba_discrad.display.meshes import _normals_areas

    model = load_scene(_fine_sphere())
    for s in model.shapes:
        N, A = _normals_areas(s.V, s.F)
        N0, A0, _ = transfer.face_geometry(s.V, s.F)
        assert np.array_equal(N, N0) and np.array_equal(A, A0)


def test_longest_edges_and_normals_on_random_triangles():
    """Random positions over six decades (where the order of a sum shows in its last bits)."""
    rng = np.random.default_rng(3)
    V = rng.normal(size=(5000, 3)) * 10 ** rng.uniform(-3, 3, (5000, 1))
    F = rng.integers(0, 5000, (20000, 3))
    T = V[F]
    e = np.stack([T[:, 1] - T[:, 0], T[:, 2] - T[:, 1], T[:, 0] - T[:, 2]], axis=1)
    assert np.array_equal(subdivide._longest(V, F),
                          np.sqrt(np.einsum("mjc,mjc->mj", e, e).max(axis=1)))
    from mitsuba_discrad.display.meshes import _normals_areas

    N, A = _normals_areas(V, F)
    N0, A0, _ = transfer.face_geometry(V, F)
    assert np.array_equal(N, N0) and np.array_equal(A, A0)
    CN, smooth = transfer._corner_normals(V, F, N0, A0, 30.0)
    CN0, smooth0 = _corner_normals(V, F, N0, A0, 30.0)
    assert np.array_equal(CN, CN0) and np.array_equal(smooth, smooth0)


def test_subdivision_kernels_on_random_values():
    """The control points, the ``interpolation`` criterion's ``d`` and the edge lengths of the
    compiled bisection are numpy's ``einsum`` / ``color_distance`` / ``max`` bit for bit (values
    over six decades, constant colours, NaN), and :func:`distinct_points` finds ``np.unique``'s
    rows, bit for bit."""
    from mitsuba_discrad.display import bisect_kernels, mesh_kernels

    rng = np.random.default_rng(5)
    V = rng.normal(size=(3000, 3)) * 10 ** rng.uniform(-3, 3, (3000, 1))
    F = rng.integers(0, 3000, (8000, 3))
    for c in (1, 3, 4):
        B = subdivide.barycentric_lattice(c)
        assert np.array_equal(mesh_kernels.lattice_points(V, F, B),
                              np.einsum("pk,mkc->mpc", B, V[F]))
        corners = [int(np.flatnonzero(np.isclose(B[:, k], 1.0))[0]) for k in range(3)]
        col = rng.normal(size=(4000, len(B), 3)) * 10 ** rng.uniform(-3, 3, (4000, 1, 1))
        col[::7] = col[::7, :1]  # constant colours: d = 0
        col[5, 2, 1] = np.nan
        d0 = subdivide.color_distance(col, np.einsum("pk,mkc->mpc", B, col[:, corners]))
        d = mesh_kernels.interpolation_distance(col, B, np.array(corners))
        assert np.array_equal(d, d0.max(axis=1), equal_nan=True) and np.isnan(d[5])
    d = V[F[:, 1]] - V[F[:, 0]]
    assert np.array_equal([bisect_kernels._len2(V, i, j) for i, j in F[:500, :2]],
                          np.einsum("ij,ij->i", d, d)[:500])
    P = np.round(rng.uniform(size=(20000, 3)), 1)
    N = np.zeros((20000, 3))
    N[:, 2] = 1.0
    N[::3, 1] = -0.0  # differs from 0.0 bit for bit
    G = rng.integers(0, 3, 20000)
    first, inv = mesh_kernels.distinct_points(P, N, G)
    rows = np.column_stack([P.view(np.int64), N.view(np.int64), G])
    assert np.array_equal(rows[first][inv], rows)
    assert len(first) == len(np.unique(rows, axis=0)) and np.all(np.diff(first) > 0)
