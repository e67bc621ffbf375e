r"""Exact solid angles of triangles and voxel faces (surfels) seen from the origin.

The weights of the discrete-sphere direction set (:mod:`.directions`) are solid angles of the
outer surfels of a voxelised ball.  They are computed exactly here:

* a triangle ``(a, b, c)`` subtends (Van Oosterom & Strackee)
  ``tan(Omega / 2) = |a . (b x c)| / (|a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)``;
* a unit square face of a voxel (unit cube centred on an integer point) is split into two such
  triangles along a diagonal (valid because the face is convex and its plane does not contain
  the origin);
* the first moment ``integral of omega d omega`` of a face's projection on the unit sphere
  (:func:`surfel_moment`) gives its solid-angle centroid, the direction of the ``"surfel"``
  nodes of :func:`.directions.discrete_sphere`.

The module depends on numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "triangle_solid_angle",
    "surfel_solid_angle",
    "surfel_moment",
]

def triangle_solid_angle(a, b, c) -> np.ndarray:
    """Solid angle of triangles seen from the origin (Van Oosterom & Strackee).

    ``tan(Omega / 2) = |a . (b x c)| / (|a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)``,
    evaluated with ``atan2`` so that solid angles above ``pi`` are correct.

    Parameters
    ----------
    a, b, c : array_like, shape (..., 3)
        Triangle vertices (broadcastable against each other).

    Returns
    -------
    numpy.ndarray, shape (...)
        Unsigned solid angles in steradians, in ``[0, 2*pi]``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    la = np.linalg.norm(a, axis=-1)
    lb = np.linalg.norm(b, axis=-1)
    lc = np.linalg.norm(c, axis=-1)
    num = np.abs(np.einsum("...i,...i->...", a, np.cross(b, c)))
    den = (
        la * lb * lc
        + np.einsum("...i,...i->...", a, b) * lc
        + np.einsum("...i,...i->...", a, c) * lb
        + np.einsum("...i,...i->...", b, c) * la
    )
    return 2.0 * np.arctan2(num, den)


_OTHER_AXES = ((1, 2), (2, 0), (0, 1))


def _face_corners(voxels: np.ndarray, axis: int, sign: int) -> tuple[np.ndarray, ...]:
    """Corners (4 x (n, 3)) of the face ``sign * e_axis`` of each voxel, in cyclic order."""
    j, k = _OTHER_AXES[axis]
    centre = np.asarray(voxels, dtype=np.float64).copy()
    centre[..., axis] += 0.5 * sign
    corners = []
    for sj, sk in ((0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)):
        p = centre.copy()
        p[..., j] += sj
        p[..., k] += sk
        corners.append(p)
    return tuple(corners)


def surfel_solid_angle(voxel, axis: int, sign: int) -> np.ndarray:
    """Exact solid angle, seen from the origin, of one face of voxel(s).

    The unit square face is split into two triangles along a diagonal and the
    two Van Oosterom & Strackee solid angles are added (valid because the
    face is convex and its plane does not contain the origin).

    Parameters
    ----------
    voxel : array_like of int, shape (..., 3)
        Integer centres of the voxels (unit cubes).
    axis : {0, 1, 2}
        Axis of the face normal.
    sign : {+1, -1}
        Side of the voxel: the face is the one with outward normal
        ``sign * e_axis``.

    Returns
    -------
    numpy.ndarray, shape (...)
        Solid angles in steradians.  E.g. a face of the unit cube centred on
        the origin subtends ``4*pi/6``.
    """
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    c0, c1, c2, c3 = _face_corners(np.asarray(voxel), axis, sign)
    return triangle_solid_angle(c0, c1, c2) + triangle_solid_angle(c0, c2, c3)


def surfel_moment(voxel: np.ndarray, axis: int, sign: int) -> np.ndarray:
    """First moment ``integral of omega d omega`` over the projection of voxel faces, (n, 3).

    For a spherical polygon with unit corners ``a_i`` the moment is
    ``1/2 sum_i theta_i m_i`` (``theta_i`` the arc ``a_i a_{i+1}``, ``m_i`` the unit normal
    of its great circle, oriented towards the polygon); its direction is the polygon's
    solid-angle centroid.
    """
    corners = [c / np.linalg.norm(c, axis=-1, keepdims=True)
               for c in _face_corners(np.asarray(voxel), axis, sign)]
    centre = sum(corners)
    out = np.zeros_like(centre)
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        m = np.cross(a, b)
        m /= np.linalg.norm(m, axis=-1, keepdims=True)
        theta = np.arccos(np.clip(np.einsum("...j,...j->...", a, b), -1.0, 1.0))
        out += theta[..., None] * m
    # orientation: the moment points into the polygon
    flip = np.einsum("...j,...j->...", out, centre) < 0
    out[flip] *= -1
    return 0.5 * out
