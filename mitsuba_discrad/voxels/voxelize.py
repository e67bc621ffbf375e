"""Facets -> surface elements on a voxel grid (the seed's scan-conversion voxelisation).

For every triangle the seed's algorithm is applied: project the facet onto the coordinate plane on
which it is least foreshortened (the axis ``k`` of the largest normal component), scan-convert the
projected triangle on a grid of sample points (``supersample`` points per voxel side), and lift
each sample to the facet plane (``x_k = (d - n_a x_a - n_b x_b) / n_k``); the sample's voxel is
``floor((x - origin) / h)``.  Because ``|n_k| >= |n_a|, |n_b|``, neighbouring samples never jump
more than one voxel along ``k``: each facet gives a *naive* digital plane, which 6-separates.
Samples on the facet edges are added too, so that adjacent facets leave no 6-gap between them.
Each sample carries the facet area it stands for (``delta^2 / |n_k|``, renormalised so that a
facet's samples sum to its exact area).

Samples are then grouped into **surface elements**: one per (voxel, shape, orientation bin, side).
Facets of different shapes or of different orientation (the nearest of 98 lattice directions)
that fall in one voxel are *not* averaged into one element, which is what would make light leak
through thin walls and darken corners.  A two-sided shape gets a back element (flipped normal, no
emission) for each front element.  An element keeps what the solver needs: centroid ``p``, unit
normal ``n``, area ``A``, reflectance ``rho``, emitted radiance ``E``, shape, side, and the box of
its samples (its extent inside the voxel, used by the transport to decide which rays meet it).

Storage is sparse by construction: only elements exist, sorted by the linear key of their voxel,
so "is this voxel occupied" is a binary search (:meth:`Elements.lookup`); see :mod:`.grid` for the
brick map used by the ray-marching transport.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import DiscradError, ParameterError
from ..scene.materials import eval_emission, eval_reflectance
from ..scene.model import SceneModel
from . import rims, texture_means, voxel_kernels

#: The orientation bins of facets: the directions to the 98 voxels of the shell of radius 2
#: around a voxel (unit; lexicographic, so the bins ``b`` and ``NBINS - 1 - b`` are antipodal).
#: Issue 14: 98 in place of the 26 neighbours' directions.  An element merges the facets of one
#: bin in its voxel onto their mean plane, and across a shallow crease a grazing line's hit on
#: that plane falls outside the element's box: with 26 bins (about 45 degrees apart) two
#: facets of a 16-sided lampshade 22.5 degrees apart shared elements, and the room's table under
#: it was 1.8% / 2.7% too dark at draft / default (largest shape errors against 2^21-sample
#: path references), with 98 bins 0.97% / 1.86%; a one-sided 16-facet shade's table -1.98% ->
#: -0.17% at 64 voxels.  Elsewhere (draft / default): the Cornell boxes unchanged, the textured
#: room 0.92 / 0.49% -> 0.85 / 0.50%, the spot stage 6.59 / 3.87% -> 5.97 / 3.91%, a window-lit
#: room 4.24 / 4.82% -> 4.44 / 4.74%, a projector room 3.28 / 0.72% -> 4.09 / 0.78%.
LATTICE_RADIUS = 2
LATTICE_DIRS = np.array([(i, j, k) for i in range(-LATTICE_RADIUS, LATTICE_RADIUS + 1)
                         for j in range(-LATTICE_RADIUS, LATTICE_RADIUS + 1)
                         for k in range(-LATTICE_RADIUS, LATTICE_RADIUS + 1)
                         if max(abs(i), abs(j), abs(k)) == LATTICE_RADIUS], dtype=np.float64)
LATTICE_DIRS /= np.linalg.norm(LATTICE_DIRS, axis=1, keepdims=True)
NBINS = len(LATTICE_DIRS)

DEFAULT_RESOLUTION = 64  # the knee of the error/time curve on the Cornell box (README)
DEFAULT_SUPERSAMPLE = 2
SAMPLE_BATCH = 4_000_000
SAMPLE_OFFSET = 0.5 - 0.0381966011250105  # 1/2 shifted by an irrational amount
#: how far (in voxels, along the dominant axis) a crossing sample sits from the voxel face
CROSSING_NUDGE = 1e-4


@dataclass
class Grid:
    """A regular voxel grid: voxel ``(i, j, k)`` is the cube ``origin + h * [ijk, ijk + 1]``."""

    origin: np.ndarray  # (3,) float64
    h: float
    dims: np.ndarray  # (3,) int64

    @classmethod
    def around(cls, bbox: np.ndarray, resolution: int | None = None,
               voxel_size: float | None = None) -> Grid:
        """Grid covering ``bbox`` (2, 3) with one voxel of padding on every side.

        ``resolution`` = voxels along the box's longest side; ``voxel_size`` overrides it.
        """
        extent = bbox[1] - bbox[0]
        longest = float(extent.max())
        if not np.isfinite(longest) or longest <= 0:
            raise DiscradError(f"scene bounding box is degenerate: {bbox.tolist()}")
        if voxel_size is not None:
            if voxel_size <= 0:
                raise ParameterError("voxel_size", voxel_size, f"must be > 0, got {voxel_size}")
            h = float(voxel_size)
        else:
            resolution = DEFAULT_RESOLUTION if resolution is None else int(resolution)
            if resolution < 2:
                raise ParameterError("resolution", resolution, f"must be >= 2, got {resolution}")
            h = longest / resolution
        dims = np.ceil(extent / h).astype(np.int64) + 2
        origin = bbox[0] - h * (0.5 * (dims * h - extent) / h)
        return cls(np.asarray(origin, np.float64), h, dims)

    @property
    def resolution(self) -> int:
        return int(self.dims.max() - 2)

    def key(self, ijk: np.ndarray) -> np.ndarray:
        """Linear voxel keys, (n,) int64, of integer coordinates (n, 3)."""
        ijk = np.asarray(ijk, np.int64)
        return (ijk[..., 0] * self.dims[1] + ijk[..., 1]) * self.dims[2] + ijk[..., 2]

    def unkey(self, key: np.ndarray) -> np.ndarray:
        key = np.asarray(key, np.int64)
        k = key % self.dims[2]
        j = (key // self.dims[2]) % self.dims[1]
        i = key // (self.dims[1] * self.dims[2])
        return np.stack([i, j, k], axis=-1)

    def voxel_of(self, p: np.ndarray) -> np.ndarray:
        return np.floor((p - self.origin) / self.h).astype(np.int64)


@dataclass
class Elements:
    """Voxelised surface elements, sorted by voxel key (arrays of length ``n``)."""

    grid: Grid
    key: np.ndarray  # (n,) int64 voxel key
    ijk: np.ndarray  # (n, 3) int64
    p: np.ndarray  # (n, 3) float64 centroid
    n: np.ndarray  # (n, 3) float64 unit normal (of this side)
    area: np.ndarray  # (n,) float64
    rho: np.ndarray  # (n, 3) float64 diffuse reflectance
    E: np.ndarray  # (n, 3) float64 emitted radiance
    shape: np.ndarray  # (n,) int32 index into shape_ids
    side: np.ndarray  # (n,) int8: 0 front, 1 back
    group: np.ndarray  # (n,) int64 surface id: (shape, orientation bin, side)
    box_min: np.ndarray  # (n, 3) float64 extent of the element's samples (inside its voxel)
    box_max: np.ndarray  # (n, 3) float64
    shape_ids: list[str]
    seconds: float = 0.0
    stats: dict = field(default_factory=dict)
    #: (n + 1,) int64: element ``i``'s rim facets are ``rim[rim_start[i]:rim_start[i + 1]]``
    #: (:mod:`.rims`; None: no element has any)
    rim_start: np.ndarray | None = None
    #: (r, 3, 4) float64: per rim facet, its three in-plane edge functions ``(m, o - tau)``
    rim: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.key)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Occupancy: index of the first element in each voxel key, or -1 when empty."""
        i = np.searchsorted(self.key, keys)
        i = np.minimum(i, len(self.key) - 1)
        return np.where(self.key[i] == keys, i, -1)

    def shape_mean(self, values: np.ndarray, side: int = 0) -> np.ndarray:
        """Area-weighted mean of per-element values (n, c) per shape (one side), (S, c)."""
        S = len(self.shape_ids)
        m = self.side == side
        w = self.area[m]
        out = np.zeros((S, values.shape[1]))
        for c in range(values.shape[1]):
            out[:, c] = np.bincount(self.shape[m], w * values[m, c], minlength=S)
        tot = np.bincount(self.shape[m], w, minlength=S)
        return out / np.maximum(tot, 1e-300)[:, None]

    def shape_area(self, side: int = 0) -> np.ndarray:
        m = self.side == side
        return np.bincount(self.shape[m], self.area[m], minlength=len(self.shape_ids))

    def memory_bytes(self) -> int:
        rim = () if self.rim is None else (self.rim_start, self.rim)
        return int(sum(a.nbytes for a in (self.key, self.ijk, self.p, self.n, self.area, self.rho,
                                          self.E, self.shape, self.side, self.group,
                                          self.box_min, self.box_max, *rim)))


def estimate_memory(scene: SceneModel, grid: Grid, supersample: int = DEFAULT_SUPERSAMPLE) -> int:
    """Bytes the voxelisation will need (samples in flight + elements), a cheap upper estimate."""
    delta = grid.h / supersample
    area = sum(s.area for s in scene.shapes)
    two = sum(s.area for s in scene.shapes if s.two_sided)
    n_samples = 2.0 * area / delta**2
    n_elem = 1.5 * (area + two) / grid.h**2 * 1.5
    return int(min(n_samples, SAMPLE_BATCH) * 120 + n_elem * 200)


def _faces(scene: SceneModel):
    V, F, N, A, shape, face = [], [], [], [], [], []
    offset = 0
    for si, s in enumerate(scene.shapes):
        if s.material == "none":
            continue
        V.append(s.V)
        F.append(s.F + offset)
        N.append(s.N)
        A.append(s.face_area)
        shape.append(np.full(len(s.F), si, np.int32))
        face.append(np.arange(len(s.F)))
        offset += len(s.V)
    if not V:
        raise DiscradError("no shape takes part in light transport (all are 'null')")
    return (np.concatenate(V), np.concatenate(F), np.concatenate(N), np.concatenate(A),
            np.concatenate(shape), np.concatenate(face))


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)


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
    if m == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3))
    # sample centres at (i + o) delta with an irrational offset o (not 1/2): a facet edge that
    # lies on the lattice (the diagonal of an axis-aligned square) then never passes exactly
    # through samples, which both triangles would count (extra area along the diagonal)
    tri, bary = voxel_kernels.face_samples(np.ascontiguousarray(T, np.float64),
                                           np.ascontiguousarray(N, np.float64),
                                           np.asarray(origin, np.float64), float(delta),
                                           SAMPLE_OFFSET, min(SAMPLE_BATCH, 4 * m))
    P = np.einsum("sj,sjd->sd", bary, T[tri])
    return tri, P, bary


def sample_edges(T: np.ndarray, delta: float):
    """Points along every triangle edge at spacing <= delta: (tri, P, bary), edge 0 of every
    triangle first, then edges 1 and 2."""
    T = np.ascontiguousarray(T, np.float64)
    return voxel_kernels.edge_samples(T, voxel_kernels.edge_counts(T, float(delta)))


def voxelize(scene: SceneModel, resolution: int | None = None, voxel_size: float | None = None,
             supersample: int = DEFAULT_SUPERSAMPLE, progress=None) -> Elements:
    """Voxelise every facet of the scene into surface elements.

    Parameters
    ----------
    scene : SceneModel
    resolution : int, optional
        Voxels along the longest side of the scene's bounding box (default 64).
    voxel_size : float, optional
        Voxel edge length; overrides ``resolution``.
    supersample : int
        Scan-conversion samples per voxel side (>= 1).
    progress : callable(str, float), optional
        Called with a stage name and a fraction in [0, 1].

    Returns
    -------
    Elements
    """
    t0 = time.perf_counter()
    grid = Grid.around(scene.bbox, resolution, voxel_size)
    if supersample < 1:
        raise DiscradError(f"supersample must be >= 1, got {supersample}")
    delta = grid.h / supersample
    V, F, N, A, fshape, fface = _faces(scene)
    T = V[F]
    tri, P, bary, w = _weighted_samples(T, N, A, grid.origin + 0.0, delta, progress, grid.h)
    S = len(scene.shapes)
    uniq, inv = _element_keys(grid, T, N, fshape, tri, P, S)
    ne = len(uniq)
    # reflectance and emission at the samples
    rho_s, E_s = _sample_values(scene, fshape, fface, tri, bary)
    # area-weighted sums per element (np.bincount(inv, weights=w * x) of each column, fused)
    area, pw, nsum, rw, Ew = voxel_kernels.element_sums(inv, tri, w, P, N, rho_s, E_s, ne)
    p, rho, E = pw / area[:, None], rw / area[:, None], Ew / area[:, None]
    # a textured shape's elements: the texture's mean over the element, not at its samples
    if any(s.textured for s in scene.shapes):
        bins = _face_bins(N)

        def key_of(f, X):
            return voxel_kernels.sample_keys(
                T, f, X, np.asarray(grid.origin, np.float64), float(grid.h),
                np.asarray(grid.dims, np.int64), fshape.astype(np.int64), bins, S, NBINS)

        ti, t_rho, t_area = texture_means.element_means(scene, fshape, fface, T, A, tri, key_of,
                                                         uniq, area)
        rho[ti], area[ti] = t_rho, t_area
    n = nsum / np.maximum(np.linalg.norm(nsum, axis=1, keepdims=True), 1e-300)
    vox = grid.unkey(uniq // (S * NBINS))
    bmin, bmax = _element_boxes(grid, T, tri, P, inv, ne, vox, delta)
    shape = ((uniq // NBINS) % S).astype(np.int32)
    rim_start, rim = rims.rim_facets(V, F, N, fshape, tri, inv, n, bmin, bmax, grid.h, vox,
                                     shape)
    obin = uniq % NBINS
    side = np.zeros(ne, np.int8)
    arrays = {"vox": vox, "uniq": uniq, "p": p, "n": n, "area": area, "rho": rho, "E": E,
              "shape": shape, "obin": obin, "side": side, "bmin": bmin, "bmax": bmax,
              "rim_lo": rim_start[:-1], "rim_n": np.diff(rim_start)}
    two = np.array([s.two_sided for s in scene.shapes])[shape]
    if two.any():
        arrays = _with_back_sides(arrays, np.nonzero(two)[0])
    els = _sorted_elements(grid, arrays, S, [s.id for s in scene.shapes], rim)
    els.seconds = time.perf_counter() - t0
    els.stats = {"samples": int(len(tri)), "voxels": int(len(np.unique(els.key))),
                 "resolution": grid.resolution, "voxel_size": grid.h,
                 "dims": grid.dims.tolist()}
    if progress:
        progress("voxelise", 1.0)
    return els


def _weighted_samples(T, N, A, origin, delta, progress=None, h=None):
    """Face, edge and crossing samples of every facet with the area each stands for:
    (tri, P, bary, w).

    A scan-conversion sample covers ``delta^2 / |n_k|`` of its facet; edge samples are there for
    occupancy (no 6-gaps between facets) and so are the crossing samples on either side of each
    voxel face of the dominant axis that a slanted facet crosses (``h``: the voxel size;
    :func:`.voxel_kernels.crossing_samples`: the sliver beyond such a face may hold no face
    sample, and a surface with no element there let lines through it: 0.3-0.8% of each wall's
    light in Mitsuba's Cornell box, whose boxes are turned, went through a box's near face to
    the back of its far one, at every resolution); both carry a token weight; a facet too small
    to get any sample is represented by its centroid.  The weights are renormalised so that
    each facet's samples sum to its exact area.
    """
    tri, P, bary = sample_faces(T, N, origin, delta)
    if progress:
        progress("voxelise", 0.5)
    etri, eP, ebary = sample_edges(T, delta)
    if h is not None and len(T):
        ctri, cP, cbary = voxel_kernels.crossing_samples(
            np.ascontiguousarray(T, np.float64), np.ascontiguousarray(N, np.float64),
            np.asarray(origin, np.float64), float(h), float(delta), CROSSING_NUDGE * float(h))
        etri = np.concatenate([etri, ctri])
        eP = np.concatenate([eP, cP])
        ebary = np.concatenate([ebary, cbary])
    cos_k = np.abs(N).max(1)
    w = np.concatenate([delta**2 / cos_k[tri], 1e-3 * delta**2 / cos_k[etri]])
    tri = np.concatenate([tri, etri])
    P = np.concatenate([P, eP])
    bary = np.concatenate([bary, ebary])
    sampled = np.zeros(len(T), bool)
    sampled[tri] = True
    missing = np.flatnonzero(~sampled)
    if len(missing):
        tri = np.concatenate([tri, missing])
        P = np.concatenate([P, T[missing].mean(1)])
        bary = np.concatenate([bary, np.full((len(missing), 3), 1 / 3)])
        w = np.concatenate([w, A[missing]])
    w *= (A / np.bincount(tri, weights=w, minlength=len(T)))[tri]
    return tri, P, bary, w


def _element_keys(grid: Grid, T, N, fshape, tri, P, S: int):
    """Element key of every sample, ``(voxel key * S + shape) * NBINS + orientation bin``:
    the sorted distinct keys and each sample's index into them."""
    # voxel of each sample; a sample exactly on a voxel face (a facet edge on a grid plane) goes
    # to the side of its own facet: nudge it a hair towards the facet's centroid
    ekey = voxel_kernels.sample_keys(T, tri, P, np.asarray(grid.origin, np.float64),
                                     float(grid.h), np.asarray(grid.dims, np.int64),
                                     fshape.astype(np.int64), _face_bins(N), S, NBINS)
    # np.unique(ekey, return_inverse=True), by hashing: few distinct keys, many samples
    first, idx = voxel_kernels.dedup(ekey)
    order = np.argsort(first)
    rank = np.empty(len(first), np.int64)
    rank[order] = np.arange(len(first))
    return first[order], rank[idx]


def _face_bins(N: np.ndarray) -> np.ndarray:
    """Orientation bin of every face, (m,) int64: the nearest of :data:`LATTICE_DIRS` (in
    blocks of faces: no (m, NBINS) temporary)."""
    return np.concatenate([np.argmax(N[i:i + 65536] @ LATTICE_DIRS.T, axis=1)
                           for i in range(0, len(N), 65536)]
                          or [np.zeros(0, np.int64)]).astype(np.int64)


def _sample_values(scene: SceneModel, fshape, fface, tri, bary):
    """Reflectance and emitted radiance at every sample (its face ``tri`` into the faces of
    :func:`_faces`, of shape ``fshape`` and index ``fface`` in it; barycentric ``bary``), (s, 3)
    each: textured reflectance and textured area emitters are evaluated at the sample's ``uv``,
    other shapes take their face values (one gather for all of them)."""
    shapes = [s for s in scene.shapes if s.material != "none"]
    rho_s = np.concatenate([s.rho for s in shapes]).astype(np.float64)[tri]
    E_s = np.zeros((len(tri), 3))
    for si, s in enumerate(scene.shapes):
        if not (s.textured or s.emitting) or s.material == "none":
            continue
        m = fshape[tri] == si
        if not m.any():
            continue
        sface, sbary = fface[tri[m]], bary[m]
        if s.textured:
            rho_s[m] = eval_reflectance(s, sface, sbary)
        if s.emitting:
            E_s[m] = eval_emission(s, sface, sbary)
    return rho_s, E_s


def _element_boxes(grid: Grid, T, tri, P, inv, ne: int, vox, delta: float):
    """The box of each element's samples, grown by half a sample cell, (ne, 3) min and max.

    A sample stands for a delta-sized patch; the box stays within the voxel and within the
    bounding boxes of the element's facets (an element must not poke past the edge of its
    facet, e.g. through the corner of a room).
    """
    bmin, bmax, cmin, cmax = voxel_kernels.sample_boxes(T, tri, P, inv, ne)
    lo = grid.origin + vox * grid.h
    grow = (0.5 + abs(SAMPLE_OFFSET - 0.5)) * delta  # reach the voxel faces from any sample
    bmin = np.maximum(np.maximum(bmin - grow, lo), cmin)
    bmax = np.minimum(np.minimum(bmax + grow, lo + grid.h), cmax)
    return bmin, bmax


def _with_back_sides(a: dict, b: np.ndarray) -> dict:
    """Append a back element (flipped normal and orientation bin, no emission, side 1) for each
    front element ``b`` of a two-sided shape."""
    out = {k: np.concatenate([v, v[b]]) for k, v in a.items()}
    out["n"] = np.concatenate([a["n"], -a["n"][b]])
    out["E"] = np.concatenate([a["E"], np.zeros((len(b), 3))])
    out["obin"] = np.concatenate([a["obin"], NBINS - 1 - a["obin"][b]])
    out["side"] = np.concatenate([a["side"], np.ones(len(b), np.int8)])
    return out


def _sorted_elements(grid: Grid, a: dict, S: int, shape_ids: list[str],
                     rim: np.ndarray) -> Elements:
    """:class:`Elements` sorted by (voxel key, shape, orientation bin, side), with their rim
    facets (rows ``rim``, :func:`_sorted_rims`)."""
    vkey = a["uniq"] // (S * NBINS)
    shape, obin, side = a["shape"], a["obin"], a["side"]
    order = np.lexsort((side, obin, shape, vkey))
    group = (shape.astype(np.int64) * NBINS + obin) * 2 + side
    return Elements(
        grid=grid, key=vkey[order], ijk=a["vox"][order], p=a["p"][order], n=a["n"][order],
        area=a["area"][order], rho=a["rho"][order], E=a["E"][order], shape=shape[order],
        side=side[order], group=group[order], box_min=a["bmin"][order],
        box_max=a["bmax"][order], shape_ids=shape_ids, **_sorted_rims(a, rim, order),
    )


def _sorted_rims(a: dict, rim: np.ndarray, order: np.ndarray):
    """The rim facets (:mod:`.rims`) of the sorted elements: ``rim_start`` (n + 1,) and their
    rows, from each unsorted element's first row ``a["rim_lo"]`` and count ``a["rim_n"]`` (a
    back element shares its front's rows) and the sort ``order``; ``None`` for both without
    any."""
    count = a["rim_n"][order]
    if not count.any():
        return {"rim_start": None, "rim": None}
    start = np.zeros(len(order) + 1, np.int64)
    np.cumsum(count, out=start[1:])
    idx = np.repeat(a["rim_lo"][order] - start[:-1], count) + np.arange(start[-1])
    return {"rim_start": start, "rim": np.ascontiguousarray(rim[idx])}
