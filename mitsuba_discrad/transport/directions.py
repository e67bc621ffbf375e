r"""Discrete-sphere direction set of the discrete radiosity method.

Discrete radiosity (Malgouyres et al., LLAIC) replaces the hemispherical
integral of the radiosity equation by a finite sum over *discrete directions*
taken from a digital sphere.  With :math:`\mathcal F` the set of outer surfels
of the voxelised ball of radius ``R``, :math:`A(f)` the solid angle of surfel
``f`` seen from the origin and :math:`v_f` the voxel owning ``f``, the
radiosity of a surface point ``x`` of normal ``n(x)`` is approximated by::

    B(x) ~ E(x) + rho(x) * sum_f A(f) * B(y(x, v_f)) * cos(theta_f) / pi

where ``E`` is the emitted radiosity, ``rho`` the diffuse reflectance,
``y(x, v_f)`` the first surface hit from ``x`` along the direction ``v_f``
(the sum runs over the directions with ``cos(theta_f) = <v_f/|v_f|, n(x)>``
positive) and ``sum_f A(f) = 4*pi`` exactly.

Construction
------------
* ``B_R = {v in Z^3 : |v| <= R}`` is the digital ball (voxels are unit cubes
  centred on integer points).
* The discrete sphere ``Sigma_R`` is the set of voxels of ``B_R`` having a
  6-neighbour outside ``B_R``.  Equivalently ``v`` is in ``Sigma_R`` iff
  ``|v|^2 <= R^2 < |v|^2 + 2*max_i|v_i| + 1``.
* ``F`` is the set of surfels (voxel faces) separating a voxel of ``Sigma_R``
  from a voxel outside ``B_R``: the outer boundary of the voxelised ball, a
  closed surface around the origin.  Because ``B_R`` is star-shaped with
  respect to every axis direction, every surfel of ``F`` faces away from the
  origin, so the (unsigned) solid angles of ``F`` add up to exactly ``4*pi``.
* The solid angle of each surfel is computed exactly: the unit square is split
  into two triangles whose solid angles are given by the Van Oosterom &
  Strackee formula (:mod:`.solid_angles`).
* All the surfels of one voxel give the same direction ``v / |v|``; they are
  merged, so there is one direction per voxel of ``Sigma_R`` with weight
  ``dOmega(v) = sum of the solid angles of its outer surfels``.

What ``R`` controls
-------------------
``R`` is the radius of the digital sphere, i.e. the angular resolution of the
direction set.  Only ``floor(R^2)`` matters (membership in ``B_R`` is decided
by the integer ``|v|^2``), the number of directions grows like ``R^2``
(``D ~ 10 R^2``: ``D = 6, 26, 90, 134, 222, 354, 606, 978, 1410, 2546``
for ``R = 1, 2, 3, 4, 5, 6, 8, 10, 12, 16``; ``D/R^2 -> ~10.3``) and the
angular spacing of neighbouring directions, hence the angular
discretisation error, shrinks like ``1/R`` radians.  ``R >= 1`` is required.

The module depends on numpy only (and its sibling :mod:`.solid_angles`).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .solid_angles import surfel_moment, surfel_solid_angle

__all__ = [
    "sphere_voxels",
    "outer_surfels",
    "discrete_sphere",
    "direction_count",
    "radius_for_count",
    "hemisphere_cos_sum",
]

# Relative tolerance used when turning R into the integer squared radius, so
# that ``R = sqrt(n)`` (as returned by :func:`radius_for_count`) includes the
# shell ``|v|^2 = n`` despite rounding.
_R2_RTOL = 1e-12


def _squared_radius(R: float) -> int:
    """Integer squared radius ``N = floor(R^2)`` (with a tiny tolerance)."""
    try:
        r = float(R)
    except (TypeError, ValueError):
        raise TypeError(f"sphere radius must be a real number, got {R!r}") from None
    if not math.isfinite(r) or r < 1.0:
        raise ValueError(f"sphere radius must be finite and >= 1, got {R!r}")
    return int(math.floor(r * r * (1.0 + _R2_RTOL)))


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# ---------------------------------------------------------------------------
# Discrete sphere
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=64)
def _sigma_voxels(N: int) -> np.ndarray:
    """Voxels of Sigma for squared radius ``N``, int64 (D, 3), lexicographically sorted."""
    r = math.isqrt(N)
    ax = np.arange(-r, r + 1, dtype=np.int64)
    y, z = np.meshgrid(ax, ax, indexing="ij")
    yz2 = y * y + z * z
    yzm = np.maximum(np.abs(y), np.abs(z))
    parts = []
    for x in range(-r, r + 1):
        s = yz2 + x * x
        m = np.maximum(yzm, abs(x))
        mask = (s <= N) & (N < s + 2 * m + 1)
        if mask.any():
            xs = np.full(int(mask.sum()), x, dtype=np.int64)
            parts.append(np.stack([xs, y[mask], z[mask]], axis=1))
    v = np.concatenate(parts, axis=0)
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    return _readonly(v[order])


def sphere_voxels(R: float, half: bool = False) -> np.ndarray:
    """Integer voxels of the discrete sphere ``Sigma_R``.

    Parameters
    ----------
    R : float
        Sphere radius (``>= 1``); only ``floor(R^2)`` matters.
    half : bool, optional
        Keep only the canonical voxel of each antipodal pair ``{v, -v}``
        (first nonzero component positive).

    Returns
    -------
    numpy.ndarray of int64, shape (D, 3) (``(D/2, 3)`` if ``half``)
        Read-only, lexicographically sorted, in the same order as the
        directions of :func:`discrete_sphere` (``omega = v / |v|``).
    """
    return _discrete_sphere_cached(_squared_radius(R), bool(half))[0]


@functools.lru_cache(maxsize=64)
def _outer_surfels_cached(N: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v = _sigma_voxels(N)
    s = np.einsum("ij,ij->i", v, v)
    vox, nrm, ang = [], [], []
    for axis in range(3):
        for sign in (1, -1):
            outer = s + 2 * sign * v[:, axis] + 1 > N
            vo = v[outer]
            n = np.zeros_like(vo)
            n[:, axis] = sign
            vox.append(vo)
            nrm.append(n)
            ang.append(surfel_solid_angle(vo, axis, sign))
    vox = np.concatenate(vox)
    nrm = np.concatenate(nrm)
    ang = np.concatenate(ang)
    order = np.lexsort((nrm[:, 2], nrm[:, 1], nrm[:, 0], vox[:, 2], vox[:, 1], vox[:, 0]))
    return _readonly(vox[order]), _readonly(nrm[order]), _readonly(ang[order])


def outer_surfels(R: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Outer surfels ``F`` of the voxelised ball ``B_R`` and their solid angles.

    Parameters
    ----------
    R : float
        Sphere radius (``>= 1``).

    Returns
    -------
    voxels : numpy.ndarray of int64, shape (F, 3)
        Owning voxel ``v_f`` (in ``Sigma_R``) of each surfel.
    normals : numpy.ndarray of int64, shape (F, 3)
        Outward unit axis normal ``e`` of each surfel (``v_f + e`` lies
        outside ``B_R``).
    solid_angles : numpy.ndarray of float64, shape (F,)
        Exact solid angle ``A(f)`` of each surfel seen from the origin;
        they sum to ``4*pi``.

    All arrays are read-only and sorted by (voxel, normal).
    """
    return _outer_surfels_cached(_squared_radius(R))


@functools.lru_cache(maxsize=64)
def _discrete_sphere_cached(N: int, half: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v = _sigma_voxels(N)
    s = np.einsum("ij,ij->i", v, v)
    w = np.zeros(len(v), dtype=np.float64)
    for axis in range(3):
        for sign in (1, -1):
            outer = s + 2 * sign * v[:, axis] + 1 > N
            w[outer] += surfel_solid_angle(v[outer], axis, sign)
    # Sigma is centrally symmetric and lexicographically sorted, so the
    # antipode of v[i] is v[D-1-i].  Symmetrise the (already equal up to
    # rounding) weights so that antipodes carry bit-identical weights.
    if not np.array_equal(v[::-1], -v):  # pragma: no cover - structural invariant
        raise AssertionError("discrete sphere is not centrally symmetric")
    w_anti = w[::-1]
    if not np.allclose(w, w_anti, rtol=1e-12, atol=0.0):  # pragma: no cover
        raise AssertionError("antipodal solid angles differ")
    w = 0.5 * (w + w_anti)
    omega = v / np.sqrt(s.astype(np.float64))[:, None]
    if half:
        nz = v != 0
        first = np.argmax(nz, axis=1)
        keep = v[np.arange(len(v)), first] > 0
        v, omega, w = v[keep], omega[keep], w[keep]
    return _readonly(np.ascontiguousarray(v)), _readonly(omega), _readonly(w)


@functools.lru_cache(maxsize=64)
def _surfel_directions_cached(N: int, half: bool) -> tuple[np.ndarray, np.ndarray]:
    vox, nrm, ang = _outer_surfels_cached(N)
    mom = np.zeros((len(vox), 3))
    for axis in range(3):
        for sign in (1, -1):
            m = nrm[:, axis] == sign
            mom[m] = surfel_moment(vox[m], axis, sign)
    omega = mom / np.linalg.norm(mom, axis=1, keepdims=True)
    if half:
        key = np.where(vox != 0, vox, 0)
        first = np.argmax(key != 0, axis=1)
        keep = vox[np.arange(len(vox)), first] > 0
        omega, ang = omega[keep], ang[keep]
    return _readonly(np.ascontiguousarray(omega)), _readonly(np.ascontiguousarray(ang))


@functools.lru_cache(maxsize=64)
def _fibonacci_cached(N: int, half: bool) -> tuple[np.ndarray, np.ndarray]:
    H = len(_surfel_directions_cached(N, True)[0])
    i = np.arange(H, dtype=np.float64)
    z = (i + 0.5) / H  # equal-area bands of the upper hemisphere
    phi = i * (math.pi * (3.0 - math.sqrt(5.0)))  # the golden angle
    r = np.sqrt(1.0 - z * z)
    omega = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    if not half:
        omega = np.concatenate([omega, -omega])
    dOmega = np.full(len(omega), 2.0 * math.pi / H)
    return _readonly(np.ascontiguousarray(omega)), _readonly(dOmega)


NODES = ("surfel", "voxel", "fibonacci")


def discrete_sphere(R: float, half: bool = False,
                    nodes: str = "voxel") -> tuple[np.ndarray, np.ndarray]:
    """Discrete directions and their solid-angle weights for sphere radius ``R``.

    Parameters
    ----------
    R : float
        Radius of the digital sphere (``>= 1``).  Only ``floor(R^2)``
        matters; the direction count grows like ``R^2``.
    half : bool, optional
        If True, return one direction of each antipodal pair ``{w, -w}``
        (the canonical one: first nonzero component positive) with its own
        weight.  The full set is then ``omega`` together with ``-omega``,
        with equal weights, and the half weights sum to ``2*pi``.

    Returns
    -------
    omega : numpy.ndarray of float64, shape (D, 3)
        Unit direction vectors ``v / |v|`` for the voxels ``v`` of
        ``Sigma_R`` (``D/2`` rows if ``half``), sorted lexicographically by
        their integer voxel ``v`` (see :func:`sphere_voxels`).
    dOmega : numpy.ndarray of float64, shape (D,)
        Solid angle (steradians) of each direction: the exact total solid
        angle of the outer surfels of its voxel.  Sums to ``4*pi``
        (``2*pi`` if ``half``).

    nodes : {"voxel", "surfel", "fibonacci"}
        ``"voxel"`` (the seed): one direction ``v / |v|`` per voxel of ``Sigma_R``, weighted by
        the solid angle of all its outer surfels.  ``"surfel"``: one direction per outer
        surfel, at the solid-angle centroid of its projection on the sphere (so that the
        quadrature is exact for linear functions of ``omega`` on each surfel, which makes the
        cosine-weighted hemisphere sum exact but for the surfels the horizon cuts), weighted by
        that surfel's solid angle; about 1.7x as many directions for the same ``R``.
        ``"fibonacci"``: as many directions as ``"surfel"`` (the same ``R`` means the same
        count), on a spherical Fibonacci lattice of the upper hemisphere (``z_i = (i + 1/2) / H``,
        ``phi_i = i`` times the golden angle, ``H`` half directions) and its antipodes, each
        weighted ``2 pi / H``: equal-area cells with no preferred axis.  The surfel set's cells
        follow the lattice axes, and its cosine-weighted sums are biased for axis-aligned
        normals (the cap within 45 degrees of an axis over-weighted by 4.6% at ``R = 6``, 1.8%
        at ``R = 9``; a Fibonacci set of the same size: mean -0.2%); on Mitsuba's
        ``cornell_box()`` without its blocks that bias put the ceiling 0.4-1.0% too bright at
        resolutions 64 and 128, and the Fibonacci set brings every shape within 0.5%.

    Notes
    -----
    Results are cached per ``(floor(R^2), half)``; the returned arrays are
    read-only (copy them before modifying).
    """
    if nodes == "surfel":
        return _surfel_directions_cached(_squared_radius(R), bool(half))
    if nodes == "fibonacci":
        return _fibonacci_cached(_squared_radius(R), bool(half))
    if nodes != "voxel":
        raise ValueError(f"nodes must be one of {NODES}, got {nodes!r}")
    _, omega, w = _discrete_sphere_cached(_squared_radius(R), bool(half))
    return omega, w


# ---------------------------------------------------------------------------
# Direction counts
# ---------------------------------------------------------------------------


def _counts_upto(Nmax: int) -> np.ndarray:
    """``D(N)`` for every ``N`` in ``0..Nmax`` (entry 0 is meaningless: 1).

    Voxel ``v`` belongs to ``Sigma_N`` for ``|v|^2 <= N <= |v|^2 + 2*||v||_inf``,
    so the counts are accumulated with a difference array, one x-slice at a time.
    """
    r = math.isqrt(Nmax)
    ax = np.arange(-r, r + 1, dtype=np.int64)
    y, z = np.meshgrid(ax, ax, indexing="ij")
    yz2 = (y * y + z * z).ravel()
    yzm = np.maximum(np.abs(y), np.abs(z)).ravel()
    diff = np.zeros(Nmax + 2, dtype=np.int64)
    for x in range(-r, r + 1):
        s = yz2 + x * x
        keep = s <= Nmax
        s = s[keep]
        end = np.minimum(s + 2 * np.maximum(yzm[keep], abs(x)) + 1, Nmax + 1)
        diff += np.bincount(s, minlength=Nmax + 2)
        diff -= np.bincount(end, minlength=Nmax + 2)
    return np.cumsum(diff)[: Nmax + 1]


@functools.lru_cache(maxsize=256)
def _count(N: int) -> int:
    return int(_counts_upto(N)[N])


def direction_count(R: float) -> int:
    """Number ``D`` of directions of the full discrete sphere of radius ``R``.

    Parameters
    ----------
    R : float
        Sphere radius (``>= 1``).

    Returns
    -------
    int
        ``D = |Sigma_R|`` (the length of ``discrete_sphere(R)[0]``); computed
        without building the direction set.  E.g. 6 for ``R = 1``, 18 for
        ``R = 1.5``, 26 for ``R = 2``.
    """
    return _count(_squared_radius(R))


@functools.lru_cache(maxsize=256)
def _radius_for_count(D_target: int) -> float:
    # D(N) ~ 10 N; start from a generous estimate and grow if needed.
    Nmax = max(4, int(D_target / 8) + 4)
    while True:
        counts = _counts_upto(Nmax)
        hit = np.nonzero(counts[1:] >= D_target)[0]
        if hit.size:
            return math.sqrt(int(hit[0]) + 1)
        Nmax *= 2


def radius_for_count(D_target: int) -> float:
    """Smallest sphere radius giving at least ``D_target`` directions.

    ``D`` only changes when ``R^2`` crosses an integer, so the search runs
    exactly over the candidate radii ``sqrt(n)``, ``n = 1, 2, ...`` (finer
    than any half-integer or fixed-step grid).  ``D(R)`` is non-decreasing
    (checked up to ``R^2 = 2000``) but not strictly (e.g.
    ``D(sqrt 3) = D(2) = 26``).

    Parameters
    ----------
    D_target : int
        Requested minimal number of directions of the full set (``>= 1``).

    Returns
    -------
    float
        ``R = sqrt(n)`` for the smallest integer ``n >= 1`` with
        ``direction_count(sqrt(n)) >= D_target``; passing it back to
        :func:`discrete_sphere` yields that set.
    """
    if isinstance(D_target, bool) or int(D_target) != D_target:
        raise TypeError(f"direction count must be an integer, got {D_target!r}")
    D_target = int(D_target)
    if D_target < 1:
        raise ValueError(f"direction count must be >= 1, got {D_target}")
    return _radius_for_count(D_target)


# ---------------------------------------------------------------------------
# Hemisphere normalisation
# ---------------------------------------------------------------------------


def hemisphere_cos_sum(omega, dOmega, normals) -> np.ndarray:
    """Discrete cosine-weighted hemisphere integral, normalised by ``pi``.

    For each normal ``n`` computes
    ``sum_{i : omega_i . n > 0} dOmega_i * (omega_i . n) / pi``, the discrete
    counterpart of ``(1/pi) * int_{hemisphere} cos(theta) dw = 1``.  The
    solver divides the gathered sum by this value to conserve energy per
    element.

    Parameters
    ----------
    omega : array_like, shape (D, 3)
        Unit directions of the *full* set (``discrete_sphere(R)[0]``).
    dOmega : array_like, shape (D,)
        Their solid angles.
    normals : array_like, shape (k, 3) or (3,)
        Normals (normalised internally; must be nonzero).

    Returns
    -------
    numpy.ndarray of float64, shape (k,)
        One value per normal, ideally 1.
    """
    omega = np.asarray(omega, dtype=np.float64)
    dOmega = np.asarray(dOmega, dtype=np.float64)
    n = np.atleast_2d(np.asarray(normals, dtype=np.float64))
    if omega.ndim != 2 or omega.shape[1] != 3:
        raise ValueError(f"omega must have shape (D, 3), got {omega.shape}")
    if dOmega.shape != (omega.shape[0],):
        raise ValueError(f"dOmega must have shape ({omega.shape[0]},), got {dOmega.shape}")
    if n.ndim != 2 or n.shape[1] != 3:
        raise ValueError(f"normals must have shape (k, 3), got {n.shape}")
    ln = np.linalg.norm(n, axis=1)
    if np.any(ln == 0) or not np.all(np.isfinite(ln)):
        raise ValueError("normals must be finite and nonzero")
    n = n / ln[:, None]
    out = np.empty(len(n), dtype=np.float64)
    chunk = max(1, (1 << 22) // max(1, len(omega)))
    for i in range(0, len(n), chunk):
        c = n[i : i + chunk] @ omega.T  # (chunk, D)
        np.maximum(c, 0.0, out=c)
        out[i : i + chunk] = c @ dOmega
    return out / np.pi
