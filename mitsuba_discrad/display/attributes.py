"""Vertex attributes of a subdivided mesh (texture coordinates, shading normals).

Subdivision (:mod:`.subdivide`) records, per display face, the original face it lies in
(``origin``).  Each display corner's attribute is the barycentric interpolation of the original
face's corner values at that corner's position, and vertices are split where corners that share
a vertex disagree (texture seams, creases of the shading normals).
"""

from __future__ import annotations

import numpy as np


def corner_barycentrics(V0, F0, V, F, origin) -> np.ndarray:
    """Barycentric coordinates of every corner of a subdivided mesh in the input face it
    descends from, (m, 3 corners, 3 weights).

    ``V0 (n0, 3)``, ``F0 (m0, 3)``: the input mesh; ``V (n, 3)``, ``F (m, 3)``: the subdivided
    one, ``origin (m,)`` the input face of each face (the subdivisions' ``stats["origin"]``).
    The corners lie in the plane of their input face; they are projected on it.
    """
    T = np.asarray(V0, np.float64)[np.asarray(F0, np.int64)[origin]]  # (m, 3, 3)
    P = np.asarray(V, np.float64)[np.asarray(F, np.int64)]  # (m, 3 corners, 3)
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
    den = np.maximum(d11 * d22 - d12**2, 1e-300)[:, None]
    r = P - T[:, None, 0]
    a, b = np.einsum("mkc,mc->mk", r, e1), np.einsum("mkc,mc->mk", r, e2)
    b1 = (d22[:, None] * a - d12[:, None] * b) / den
    b2 = (d11[:, None] * b - d12[:, None] * a) / den
    return np.stack([1 - b1 - b2, b1, b2], -1)


def corner_values(values0, F0, origin, B) -> np.ndarray:
    """Per-vertex values of the input mesh ``values0 (n0, c)`` interpolated at the corners of
    the subdivided mesh (barycentrics ``B`` from :func:`corner_barycentrics`), (m, 3, c)."""
    return np.einsum("mkj,mjc->mkc", B, np.asarray(values0, np.float64)[
        np.asarray(F0, np.int64)[origin]])


def split_by_corner_values(F, values, decimals: int = 20):
    """One vertex per (vertex, corner value) pair: vertices where the values jump (a texture
    seam) are split, so that each face keeps its own.

    ``F (m, 3)``, ``values (m, 3, c)`` per corner, compared rounded to ``2**-decimals``.
    Returns ``vid (n2,)`` (the old vertex of each new one), ``F2 (m, 3)`` and the new vertices'
    values ``(n2, c)``.
    """
    F = np.asarray(F, np.int64)
    flat = values.reshape(-1, values.shape[-1])
    q = np.round(flat * 2.0**decimals).astype(np.int64)
    key = np.column_stack([F.ravel(), q])
    uk, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return uk[:, 0], inv.reshape(-1, 3), flat[first]
