r"""The caustic map: caustic irradiance at display vertices from the photons, sharper than voxels.

The solve deposits the caustic photons (:mod:`..solve.caustics`: light through or off specular
surfaces) on its voxel elements, ``H_caustic``; Gouraud shading of element values then shows a
caustic blurred to the voxel scale and the transfer's kernel (two voxels).  The solve keeps the
photons too (:class:`~..solve.caustics.CausticPhotons`), and the display estimates the caustic at
its vertices directly from them, a *photon map with a kernel*:

.. math::  H^c(x) = \frac{1}{\pi} \sum_k K_R(|x - p_k|)\, \Phi_k, \qquad
           K_R(r) = \frac{3}{\pi R^2} \Bigl(1 - \frac{r^2}{R^2}\Bigr)^2 \ (r < R),

over the photons ``k`` of the vertex's shape and side whose normal is compatible with the
vertex's (``n_k . n_x > min_cos``), with ``R`` the distance to the ``neighbours``-th nearest
photon, at most ``max_radius`` voxel sizes.  With ``R`` from the nearest neighbours the
estimate is unbiased where the photon density is even (given ``R``, the ``K - 1`` photons
inside are uniform in the disc and the biweight's mean over a disc is ``1 / (pi R^2)``; with
``R`` clamped the fixed-radius estimate is; the two regimes add up exactly, a Poisson/Gamma
identity), and its relative noise is about ``sqrt(1.8 / (K - 1))`` (the biweight's variance
over the uniform kernel's).  A bright focus holds many photons and gets a small ``R`` (sharp);
a dim region keeps the voxel scale.  The vertex values are then

    ``Lin(v) = transfer(Lin - H_caustic)(v) + H^c(v)`` (same for ``Lin_ind``),
    ``L(v) = transfer(L - rho H_caustic)(v) + transfer(rho)(v) H^c(v)``

(:class:`CausticIndex` does that inside the transfer's element queries, so that the crease
split, the ``original`` meshes and the adaptive subdivision's criterion all see it), and
:func:`refine_caustic` splits the display triangles where the caustic alone is not linear
across them, down to ``caustic_min_size`` (a quarter voxel by default), within the face budget.

Why a photon map and not a finer grid: it needs no integrator change (the hybrid interpolates
vertex values as before, and a written solution keeps working: only the values change), its
resolution follows the photon density (no grid size to choose, no memory where there is no
caustic), and it is measured better on ``cornell-box-specular`` (resolution 48, 64-spp hybrid
against path): relMSE in the caustic mask 0.035 -> 0.0017 at 128x128 and 0.054 -> 0.0030 at
256x256, whole image 0.0020 -> 0.00073 and 0.0026 -> 0.00069 (README, caustics).  Its limit:
a kernel disc cut by the surface's edge (a caustic running into a room's corner) loses the part
outside, within ``R`` (at most a voxel) of the edge.

The photons are binned per shape and side in a coarse and a fine uniform grid (:func:`_grids`),
and a compiled kernel finds each point's ``K``-th nearest photon and sums the kernel over the
photons inside (:func:`.ball_kernels.photon_kernel`: exact, the same values as a k-d tree's
``K`` nearest to rounding, about 5x faster on ``cornell-box-specular``).
"""

from __future__ import annotations

import numpy as np

from .ball_kernels import BallGrid, photon_kernel, run_chunks
from .point_radiance import DEFAULT_MIN_COS, ElementIndex

#: ``MeshParams.caustics``: the photon map at the vertices (``map``) or the elements' values
CAUSTIC_MODES = ("map", "elements")
DEFAULT_NEIGHBOURS = 128
DEFAULT_MAX_RADIUS = 1.0  # voxel sizes
DEFAULT_CAUSTIC_MIN_SIZE = 0.25  # voxel sizes
_CELL = 0.25  # the photon grid's cell size, in max radii


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-300)


class CausticMap:
    """A kernel density estimate of caustic irradiance over the deposited photons.

    Parameters
    ----------
    photons : CausticPhotons
        ``p``, ``n`` (front normals), ``shape``, ``side``, ``flux`` (:mod:`..solve.caustics`).
    h : float
        Voxel size.
    neighbours : int
        ``K``: the kernel radius is the distance to the ``K``-th nearest photon (>= 2).
    max_radius : float
        Largest kernel radius, in voxel sizes (> 0).
    min_cos : float
        Smallest accepted ``n_k . n_x``.
    """

    def __init__(self, photons, h: float, neighbours: int = DEFAULT_NEIGHBOURS,
                 max_radius: float = DEFAULT_MAX_RADIUS, min_cos: float = DEFAULT_MIN_COS):
        if not (int(neighbours) >= 2 and max_radius > 0 and h > 0):
            raise ValueError("neighbours must be >= 2, max_radius and h > 0")
        self.K = int(neighbours)
        self.h = float(h)
        self.R_max = float(max_radius) * float(h)
        self.min_cos = float(min_cos)
        p = np.asarray(photons.p, np.float64).reshape(-1, 3)
        side = np.asarray(photons.side).astype(np.int64).ravel()
        shape = np.asarray(photons.shape).astype(np.int64).ravel()
        n = _unit(np.asarray(photons.n, np.float64).reshape(-1, 3))
        self.n_side = np.where(side[:, None] == 1, -n, n)
        self.p = p
        self.flux = np.asarray(photons.flux, np.float64).reshape(-1, 3)
        self.groups: dict[tuple[int, int], int] = {}  # (shape, side) -> group of the grid
        key = shape * 2 + side
        keys, G = np.unique(key, return_inverse=True)
        for j, kk in enumerate(keys):
            self.groups[(int(kk) // 2, int(kk) % 2)] = j
        self._keys = keys
        self._cap = int(np.bincount(G.ravel()).max()) if len(p) else 0
        self._coarse, self._fine = _grids(p, G.ravel(), len(keys), self.n_side, self.flux,
                                          self.R_max, self.K)

    def __len__(self) -> int:
        return len(self.p)

    def incident_at(self, points, normals, shape_index, side, with_radius: bool = False):
        """Caustic irradiance / pi at surface points, (k, 3) float64 (the units of ``Lin``).

        Parameters
        ----------
        points : (k, 3) float
        normals : (k, 3) or (3,) float
            Normals of the side asked for.
        shape_index, side : (k,) int or int
        with_radius : bool
            Also return the kernel radius of each point, (k,).
        """
        P = np.asarray(points, np.float64).reshape(-1, 3)
        k = len(P)
        Nq = _unit(np.broadcast_to(np.asarray(normals, np.float64), (k, 3)).copy())
        S = np.broadcast_to(np.asarray(shape_index).astype(np.int64), (k,))
        D = np.broadcast_to(np.asarray(side).astype(np.int64), (k,))
        out = np.zeros((k, 3))
        R = np.full(k, self.R_max)
        if k and len(self.p):
            qkey = S * 2 + D
            pos = np.minimum(np.searchsorted(self._keys, qkey), len(self._keys) - 1)
            G = np.where((self._keys[pos] == qkey) & ((D == 0) | (D == 1)), pos, -1)
            run_chunks(photon_kernel, k, np.ascontiguousarray(P), Nq, G.astype(np.int64),
                       self.K, self.R_max, self._coarse, self._fine, self.K // 4, self.min_cos,
                       out, R, self._cap)
        return (out, R) if with_radius else out


def _kernel_grid(p, G, n_groups, n, flux, cell):
    """A :class:`.ball_kernels.BallGrid` of the photons and its tuple for the kernel,
    ``(origin, dims, base, start, cell, p, n, flux)`` (sorted)."""
    g = BallGrid(p, G, n_groups, cell)
    return g, (g.origin, g.dims, g.base, g.start, g.cell, g.p, g.sorted(n), g.sorted(flux))


def _grids(p, G, n_groups, n, flux, R_max, K):
    """The photon grids of :func:`.ball_kernels.photon_kernel`: a coarse one (cells of
    ``R_max / 4``: the search walks out shell by shell until the ``K`` nearest are found) and a
    fine one (``R_max / 32``) of the photons around the coarse cells holding more than ``K / 4``
    (a bright focus: the ``K``-th neighbour within about a coarse cell, where the coarse walk
    would collect ``~8 K`` photons and the fine one ``~2 K``).

    Per group, the fine grid takes every photon within ``R_max + 2 c`` (``c`` the coarse cell)
    per axis of the box of those cells' photons, so it holds every photon within ``R_max`` of
    any point of such a cell: the fine search is as exact there as the coarse one.
    """
    g, coarse = _kernel_grid(p, G, n_groups, n, flux, R_max * _CELL)
    count = np.diff(g.start)
    dense = np.repeat(count > K // 4, count)
    Gs, ps = G[g.order], g.p
    lo = np.full((max(n_groups, 1), 3), np.inf)
    hi = np.full((max(n_groups, 1), 3), -np.inf)
    np.minimum.at(lo, Gs[dense], ps[dense])
    np.maximum.at(hi, Gs[dense], ps[dense])
    pad = R_max + 2 * g.cell
    near = np.all((ps >= lo[Gs] - pad) & (ps <= hi[Gs] + pad), axis=1)
    _, fine = _kernel_grid(ps[near], Gs[near], n_groups, coarse[6][near], coarse[7][near],
                           R_max * _CELL / 8)
    return coarse, fine


class CausticIndex(ElementIndex):
    """An :class:`ElementIndex` whose queries add the caustic map to element values that
    exclude the caustic.

    The values ``L`` passed to :meth:`radiance_at` are groups of three columns described by
    ``kinds``: ``"L"`` (an outgoing radiance without the caustic's reflection: the map times
    the ``"rho"`` group is added), ``"Lin"`` (an incident radiance without the caustic: the map
    is added), ``"rho"`` (the reflectance, last; dropped from the result).
    """

    def __init__(self, index: ElementIndex, cmap: CausticMap, kinds: tuple[str, ...]):
        self.__dict__.update(index.__dict__)
        self.cmap = cmap
        self.kinds = tuple(kinds)
        if self.kinds.count("rho") != ("L" in self.kinds) or (
                "rho" in self.kinds and self.kinds[-1] != "rho"):
            raise ValueError(f"kinds {kinds!r}: an 'L' group needs 'rho' as the last group")

    def radiance_at(self, points, normals, shape_index, side, L, mode="restricted",
                    radius=None, min_cos=DEFAULT_MIN_COS):
        from .point_radiance import DEFAULT_RADIUS

        base = super().radiance_at(points, normals, shape_index, side, L, mode,
                                   DEFAULT_RADIUS if radius is None else radius, min_cos)
        base = np.asarray(base).reshape(len(base), -1)
        if base.shape[1] != 3 * len(self.kinds):
            raise ValueError(f"values have {base.shape[1]} columns, kinds {self.kinds}")
        H = self.cmap.incident_at(points, normals, shape_index, side)
        rho = base[:, -3:] if "rho" in self.kinds else None
        out = []
        for g, kind in enumerate(self.kinds):
            b = base[:, 3 * g:3 * g + 3]
            if kind == "L":
                out.append(b + rho * H)
            elif kind == "Lin":
                out.append(b + H)
        return np.concatenate(out, axis=1)


def caustic_map(result, neighbours: int = DEFAULT_NEIGHBOURS,
                max_radius: float = DEFAULT_MAX_RADIUS) -> CausticMap | None:
    """The :class:`CausticMap` of a solved result, None where it has no caustic photons."""
    ph = getattr(result, "caustic_photons", None)
    if ph is None or result.H_caustic is None:
        return None
    return CausticMap(ph, result.elements.grid.h, neighbours, max_radius)


def refine_caustic(V, F, origin, shape_index, face_normals, cmap: CausticMap, side: int,
                   *, scale: float, sensitivity: float, min_size: float, max_faces: int,
                   control_density: int, criterion: str):
    """Split the display triangles where the caustic alone is badly interpolated, below the
    voxel scale (:func:`.subdivide.adaptive_subdivide` on :meth:`CausticMap.incident_at`,
    divided by ``scale``).

    ``origin`` (m,) is the input face of each face of ``V, F``, ``face_normals`` the input
    faces' front normals.  Returns ``V2``, ``F2``, ``origin2`` (input face of each new face)
    and the subdivision's stats.  Only triangles where the map's kernel radius is below the
    voxel scale somewhere (a caustic sharper than the voxels) take part.
    """
    from . import subdivide

    Nf = np.asarray(face_normals, np.float64)[np.asarray(origin)] * (-1.0 if side else 1.0)
    P = (control_density + 1) * (control_density + 2) // 2

    def fn(p, f):
        H, R = cmap.incident_at(p, Nf[np.asarray(f)], shape_index, side, with_radius=True)
        # the points come P per triangle (subdivide._control_colors): a triangle where the
        # map keeps the voxel radius everywhere (too few photons to be sharper than the
        # elements) gets its mean, so that noise there splits nothing
        H, R = H.reshape(-1, P, 3), R.reshape(-1, P)
        coarse = np.all(R >= cmap.R_max, axis=1)
        H[coarse] = H[coarse].mean(axis=1, keepdims=True)
        return H.reshape(-1, 3) / scale

    V2, F2, st = subdivide.adaptive_subdivide(
        V, F, fn, min_size=min_size, size_limit=0.0, sensitivity=sensitivity,
        control_density=control_density, max_faces=max_faces, ids="original",
        criterion=criterion)
    return V2, F2, np.asarray(origin)[st["origin"]], st
