"""From the element solution to display meshes: per-vertex radiance on (subdivided) facets.

For every shape that takes part in the light transport, the seed's display stage:

1. start from the shape's triangles (polygons were triangulated at import);
2. ``mesh="adaptive"`` (default): split triangles where the radiance varies (seed 3.2,
   :func:`.subdivide.adaptive_subdivide`, conforming longest-edge bisection);
   ``mesh="uniform"``: split until no edge is longer than ``max_edge``; ``mesh="original"``: keep
   the scene's vertices and triangles (needed to attach a solution to a scene loaded from XML;
   vertices are then not split at creases);
3. give each vertex the radiance of the elements around it (:func:`.transfer.vertex_radiance`,
   restricted to the same shape/side/orientation by default, the seed's plain average optionally);
4. rescale each shape's side to its elements' mean (:mod:`.conserve`: the kernel is one-sided
   at rims, where the displayed field would otherwise gain light).

Texture coordinates and shading normals (where the shape has them) are interpolated at the
display mesh's corners from the scene's faces, vertices split at texture seams
(:func:`with_vertex_attributes`), so that the hybrid evaluates textures at the true ``uv``.

Three per-vertex quantities are transferred: the outgoing radiance ``L`` (emission included),
the cosine-weighted mean incident radiance ``Lin`` (irradiance / pi), which the integrators
multiply by the BSDF's diffuse weight at the hit point, and its indirect part ``Lin_ind``
(:attr:`~mitsuba_discrad.solve.pipeline.Result.Lin_ind`), which the hybrid's ``direct=render``
uses instead, adding the direct light by emitter sampling.

Where the solve kept caustic photons (``Result.caustic_photons``), ``caustics="map"`` (default)
takes the caustic part of all three from the photon map at the vertices instead of the elements'
``H_caustic`` (:mod:`.caustic_map`: sharper than the voxels), and splits the adaptive meshes
where the caustic alone varies down to ``caustic_min_size``; ``caustics="elements"`` keeps the
elements' values.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import attributes, subdivide, transfer
from .caustic_map import (
    CAUSTIC_MODES,
    DEFAULT_CAUSTIC_MIN_SIZE,
    DEFAULT_NEIGHBOURS,
    CausticIndex,
    caustic_map,
    refine_caustic,
)
from .conserve import conserve_means
from .mesh_kernels import distinct_points, normals_areas
from .point_radiance import DEFAULT_MIN_COS, DEFAULT_RADIUS, ElementIndex

MESH_MODES = ("adaptive", "uniform", "original")


@dataclass
class MeshParams:
    """Display-mesh parameters (stored in the solution manifest)."""

    mesh: str = "adaptive"
    transfer: str = "restricted"
    transfer_radius: float = DEFAULT_RADIUS  # kernel radius R, in voxel sizes
    simple_points: str = "keep"
    min_size: float = 1.0  # in voxel sizes
    # sigma, in voxel sizes; 0: every triangle is "large" and the criterion is s d l, which
    # equidistributes the squared interpolation error (reports/subdivision: fewer facets for
    # the same image error than the seed-like sigma = 4)
    size_limit: float = 0.0
    sensitivity: float = 8.0  # s, per (radiance unit x voxel size), relative to the mean
    control_density: int = 3
    criterion: str = "interpolation"  # or "seed" (see subdivide.split_decision)
    max_edge: float = 2.0  # uniform mode, in voxel sizes
    max_faces: int = 2_000_000
    caustics: str = "map"  # or "elements" (see caustic_map.CAUSTIC_MODES)
    caustic_neighbours: int = DEFAULT_NEIGHBOURS  # K of the caustic map's kernel radius
    caustic_min_size: float = DEFAULT_CAUSTIC_MIN_SIZE  # in voxel sizes


@dataclass
class DisplayMesh:
    id: str
    V: np.ndarray  # (n, 3) float64
    F: np.ndarray  # (m, 3) int64
    L: np.ndarray  # (n, 3) outgoing radiance
    Lin: np.ndarray  # (n, 3) incident radiance (irradiance / pi)
    stats: dict = field(default_factory=dict)
    Lin_back: np.ndarray | None = None  # (n, 3) same, on the back side (two-sided shapes)
    uv: np.ndarray | None = None  # (n, 2) texture coordinates (when the shape has them)
    normals: np.ndarray | None = None  # (n, 3) unit shading normals (when the shape has them)
    Lin_ind: np.ndarray | None = None  # (n, 3) indirect part of Lin (None: not computed)
    Lin_ind_back: np.ndarray | None = None  # (n, 3) same, on the back side (two-sided shapes)
    Lin_spec: np.ndarray | None = None  # (n, 3) part of Lin_ind through specular chains
    Lin_spec_back: np.ndarray | None = None  # (n, 3) same, on the back side


def display_meshes(result, params: MeshParams | None = None, progress=None) -> list[DisplayMesh]:
    """Display meshes of every shape of a solved :class:`~.pipeline.Result`."""
    params = params or MeshParams()
    if params.mesh not in MESH_MODES:
        from ..errors import ParameterError

        raise ParameterError("mesh", params.mesh, f"{params.mesh!r} is not allowed; allowed: "
                             f"{', '.join(MESH_MODES)}")
    if not params.transfer_radius > 0:
        from ..errors import ParameterError

        raise ParameterError("transfer_radius", params.transfer_radius, f"must be > 0 (voxel "
                             f"sizes), got {params.transfer_radius}")
    els = result.elements
    h = els.grid.h
    keep = simple_point_mask(els, params.simple_points)
    index = ElementIndex(els.p[keep], els.n[keep], els.area[keep], els.shape[keep],
                         els.side[keep], h)
    L = result.L[keep]
    cmap, vindex, both = _values(result, keep, index, params)
    # sensitivity is relative to the scene's typical radiance (so that the same s works for
    # scenes lit at any scale): s_abs = s / (mean reflected radiance * voxel size)
    refl = result.L - els.E
    scale = float(np.average(refl.mean(1), weights=els.area)) or 1.0
    out, pairs = [], []
    shapes = [(si, s) for si, s in enumerate(result.scene.shapes) if s.material != "none"]
    adaptive = (_adaptive_meshes(shapes, index, L, params, scale, h)
                if params.mesh == "adaptive" else {})
    for si, shape in shapes:
        t0 = time.perf_counter()
        V, F = shape.V, shape.F
        stats = {"input_faces": int(len(F))}
        origin = np.arange(len(F))
        if params.mesh == "uniform":
            Vw, Fw, _ = subdivide.weld_vertices(V, F)
            V, F, st = subdivide.uniform_subdivide(Vw, Fw, params.max_edge * h, params.max_faces)
            origin = st["origin"]
        elif params.mesh == "adaptive":
            V, F, st, share = adaptive[si]
            stats.update({k: v for k, v in st.items() if np.isscalar(v)})
            t0 -= share  # this shape's share of the batched subdivision's time
            origin = st["origin"]
            V, F, origin = _refine_caustic(V, F, origin, si, shape, cmap, params, scale, stats)
        if params.mesh == "original":
            # keep the scene's own vertices (so that the solution can be attached to the
            # scene's meshes from XML): one value per vertex, no crease split
            vals = transfer.vertex_radiance(shape, si, vindex, both, 0, params.transfer,
                                            params.transfer_radius)
            back = (transfer.vertex_radiance(shape, si, vindex, both, 1, params.transfer,
                                             params.transfer_radius)
                    if shape.two_sided else None)
        else:
            V, F, vals, back = crease_split(V, F, si, vindex, both, params.transfer,
                                            two_sided=shape.two_sided,
                                            radius=params.transfer_radius)
        uv, normals = shape.uv, getattr(shape, "vertex_normals", None)
        if params.mesh != "original":
            V, F, vals, back, uv, normals = with_vertex_attributes(shape, V, F, vals, back,
                                                                   origin)
        stats["faces"] = int(len(F))
        stats["seconds"] = time.perf_counter() - t0
        out.append(DisplayMesh(shape.id, np.asarray(V, np.float64), np.asarray(F, np.int64),
                               vals[:, :3], vals[:, 3:6], stats,
                               back[:, 3:6] if back is not None else None, uv, normals,
                               vals[:, 6:9], back[:, 6:9] if back is not None else None,
                               vals[:, 9:12], back[:, 9:12] if back is not None else None))
        pairs.append((out[-1], si))
        if progress:
            progress(shape.id)
    conserve_means(pairs, result)
    return out


def _adaptive_meshes(shapes, index, L, params: MeshParams, scale: float, h: float):
    """The adaptive subdivision of every ``(si, shape)`` of ``shapes``, all in one
    :func:`.subdivide.adaptive_subdivide_many` call (each mesh as on its own; one radiance query
    and one compiled bisection per pass for all shapes, not one per shape).  The radiance is
    :func:`.transfer.face_radiance_fn`'s on the front side, relative to the mean ``scale``
    (a display scale).  Returns ``{si: (V, F, stats, seconds)}``, ``seconds`` the shape's
    share of the call's time (by control points evaluated)."""
    if not shapes:
        return {}
    t0 = time.perf_counter()
    welded = [subdivide.weld_vertices(s.V, s.F)[:2] for _, s in shapes]
    N = np.concatenate([np.asarray(s.N, np.float64).reshape(-1, 3) for _, s in shapes])
    foff = np.cumsum([0] + [len(s.F) for _, s in shapes])[:-1]
    S = np.array([si for si, _ in shapes], np.int64)

    def fn(p, f, m):
        # neighbouring triangles share control points: evaluate each distinct one once
        Nq = N[foff[m] + f]
        first, inv = distinct_points(p, Nq, m)
        return (index.radiance_at(p[first], Nq[first], S[m[first]], 0, L, params.transfer,
                                  params.transfer_radius, DEFAULT_MIN_COS) / scale)[inv]

    res = subdivide.adaptive_subdivide_many(
        welded, fn, min_size=params.min_size * h, size_limit=params.size_limit * h,
        sensitivity=params.sensitivity / h, control_density=params.control_density,
        max_faces=params.max_faces, ids="original", criterion=params.criterion)
    dt = time.perf_counter() - t0
    ev = np.array([st["evaluations"] for _, _, st in res], np.float64)
    w = ev / ev.sum() if ev.sum() > 0 else np.full(len(ev), 1.0 / len(ev))
    return {si: (V, F, st, dt * wi) for (si, _), (V, F, st), wi in zip(shapes, res, w,
                                                                     strict=True)}


def _values(result, keep, index, params: MeshParams):
    """The caustic map (None: none, or ``caustics="elements"``), the vertex index and the
    vertex values ``[L, Lin, Lin_ind, Lin_spec]`` (with a map: without the elements' caustic, plus
    ``rho``; the map's :class:`.caustic_map.CausticIndex` adds it back at the query points).

    The subdivision's first stage sees the elements' values (caustic included, at the voxel
    scale); :func:`_refine_caustic` then splits where the map's caustic varies: the kernel
    queries cost about 30 us a point, ten per candidate triangle and pass."""
    if params.caustics not in CAUSTIC_MODES:
        from ..errors import ParameterError

        raise ParameterError("caustics", params.caustics, f"{params.caustics!r} is not "
                             f"allowed; allowed: {', '.join(CAUSTIC_MODES)}")
    L, Lin, Lin_ind = result.L[keep], result.Lin[keep], result.Lin_ind[keep]
    Lin_spec = result.Lin_spec[keep]
    cmap = (caustic_map(result, params.caustic_neighbours) if params.caustics == "map"
            else None)
    if cmap is None:
        return None, index, np.concatenate([L, Lin, Lin_ind, Lin_spec], axis=1)
    Hc, rho = result.H_caustic[keep], result.elements.rho[keep]
    both = np.concatenate([L - rho * Hc, Lin - Hc, Lin_ind - Hc, Lin_spec - Hc, rho], axis=1)
    return cmap, CausticIndex(index, cmap, ("L", "Lin", "Lin", "Lin", "rho")), both


def _refine_caustic(V, F, origin, si, shape, cmap, params: MeshParams, scale, stats):
    """:func:`.caustic_map.refine_caustic` on each side of shape ``si`` that has caustic
    photons (none: unchanged); ``stats["caustic_splits"]`` counts the bisections."""
    if cmap is None:
        return V, F, origin
    for side in (0, 1):
        if (si, side) not in cmap.groups or len(F) >= params.max_faces:
            continue
        V, F, origin, st = refine_caustic(
            V, F, origin, si, shape.N, cmap, side, scale=scale,
            sensitivity=params.sensitivity / cmap.h, min_size=params.caustic_min_size * cmap.h,
            max_faces=params.max_faces,
            control_density=params.control_density, criterion=params.criterion)
        stats["caustic_splits"] = stats.get("caustic_splits", 0) + int(st["splits"])
    return V, F, origin


def with_vertex_attributes(shape, V, F, vals, back, origin):
    """The display mesh with the shape's texture coordinates and shading normals: each
    corner's ``uv`` (normal) is its barycentric interpolation in the scene's face it descends
    from (``origin``), and vertices are split where faces disagree (texture seams, which welding
    merged; normals at creases).

    Returns ``V``, ``F``, ``vals``, ``back`` (None stays None), ``uv (n2, 2)`` and
    ``normals (n2, 3)`` (each None when the shape has none).
    """
    uv, normals = shape.uv, getattr(shape, "vertex_normals", None)
    attrs = [a for a in (uv, normals) if a is not None]
    if not attrs:
        return V, F, vals, back, None, None
    B = attributes.corner_barycentrics(shape.V, shape.F, V, F, origin)
    corners = attributes.corner_values(np.concatenate(attrs, axis=1), shape.F, origin, B)
    vid, F, out = attributes.split_by_corner_values(F, corners)
    if uv is not None:
        uv, out = out[:, :2], out[:, 2:]
    if normals is not None:
        normals = out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)
    V = np.asarray(V)[vid]
    return V, F, vals[vid], back[vid] if back is not None else None, uv, normals


def with_texcoords(shape, V, F, vals, back, origin):
    """:func:`with_vertex_attributes` for the texture coordinates alone (normals not carried).

    Returns ``V``, ``F``, ``vals``, ``back`` and ``uv``.
    """
    from types import SimpleNamespace

    only_uv = SimpleNamespace(V=shape.V, F=shape.F, uv=shape.uv, vertex_normals=None)
    return with_vertex_attributes(only_uv, V, F, vals, back, origin)[:5]


def simple_point_mask(els, mode: str = "keep") -> np.ndarray:
    """Elements kept for the vertex transfer after removing non-visible simple points (seed 4).

    The object is the set of occupied voxels; a voxel's normal is the area-weighted mean of its
    elements' normals (they face the visible side: into a room, out of an object), undefined
    where they cancel (two-sided walls, corners).  ``remove-hidden`` removes the 26-simple voxels
    that the seed's rule finds not visible, ``remove-all`` every simple voxel
    (:func:`.topology.remove_simple_points`); the elements of removed voxels take no part in the
    averages.  The solve itself is not changed.

    Returns
    -------
    (n,) bool
    """
    from ..voxels.topology import MODES, remove_simple_points

    if mode not in MODES:
        from ..errors import ParameterError

        raise ParameterError("simple_points", mode, f"{mode!r} is not allowed; allowed: "
                             f"{', '.join(MODES)}")
    if mode == "keep":
        return np.ones(len(els), bool)
    keys, inv = np.unique(els.key, return_inverse=True)
    nsum = np.stack([np.bincount(inv, els.area * els.n[:, c], minlength=len(keys))
                     for c in range(3)], 1)
    asum = np.bincount(inv, els.area, minlength=len(keys))
    normal = nsum / np.maximum(asum, 1e-300)[:, None]
    # a voxel whose elements disagree (mean normal much shorter than 1) has no defined normal
    normal[np.linalg.norm(normal, axis=1) < 0.5] = 0.0
    keep_voxel = remove_simple_points(els.grid.unkey(keys), normal, mode)
    return keep_voxel[inv.ravel()]


def crease_split(V, F, shape_index, index, values, mode="restricted", two_sided=False,
                 radius: float = DEFAULT_RADIUS):
    """Vertex values for Gouraud shading, with vertices split where the surface creases.

    A vertex shared by faces of very different orientation (a box's edge) cannot carry one
    radiance for both: the top of a lit block would bleed into its shaded side.  In
    ``restricted`` mode each vertex is split into one copy per crease class of its corners
    (faces within :data:`.transfer.DEFAULT_CREASE_ANGLE` of each other share a copy); ``plain``
    mode is the seed's: one value per vertex, the plain average around it.

    Returns ``V2 (n2, 3)``, ``F2 (m, 3)``, ``values (n2, c)`` and, for a two-sided shape, the
    values of its back side ``(n2, c)`` (else None).
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    if mode == "plain" or len(F) == 0:
        vals = transfer.vertex_radiance(None, shape_index, index, values, 0, mode, radius,
                                        V=V, F=F)
        back = (transfer.vertex_radiance(None, shape_index, index, values, 1, mode, radius,
                                         V=V, F=F)
                if two_sided else None)
        return V, F, vals, back
    N, A = _normals_areas(V, F)
    cls_v, CN, vals, inv = transfer.corner_classes(
        index, V, F, N, A, shape_index, values, 0, mode, radius,
        transfer.DEFAULT_CREASE_ANGLE, DEFAULT_MIN_COS)
    back = None
    if two_sided:
        back = np.asarray(index.radiance_at(V[cls_v], -CN, shape_index, 1, values, mode,
                                            radius, DEFAULT_MIN_COS))
        back = back.reshape(len(cls_v), -1)
    return V[cls_v], inv.reshape(-1, 3), vals, back


def _normals_areas(V, F):
    """Unit normals (m, 3) and areas (m,) of triangles ``V[F]``: :func:`.transfer.face_geometry`
    without its corner angles (three ``arccos`` per face, not needed here), compiled."""
    return normals_areas(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64))
