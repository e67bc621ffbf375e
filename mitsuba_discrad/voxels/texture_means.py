r"""A textured shape's samples take the texture's mean over their patch, not its value at a point.

Voxelisation (:mod:`.voxelize`) stands each sample for a ``delta x delta`` cell of its facet's
projection plane; a reflectance texture finer than that cell aliases when it is read at one
point per sample.  Here each sample of a textured shape reads ``K x K`` sub-points of its cell
lifted onto its facet (barycentric coordinates from the Gram system of the facet's edges), keeps
those on the facet, and averages them; ``cover``, the share of the cell on the facet, then
weighs the sample in its element's mean reflectance.  ``K`` is chosen per shape from a budget of
texture evaluations (:data:`TEXTURE_BUDGET`, at most :data:`TEXTURE_MAX_SUB` per side).

Measured (issue 14, the bundled ``textured-room``): the wood floor's element-mean reflectance
was +2.8 to +3.5% off the texture's area mean at resolutions 32, 48 and 64 with point values,
under 0.25% with patch means; voxelising that scene took 0.17 s at 32 (0.02 s before) and
0.22 s at 64 (0.04 s).
"""

from __future__ import annotations

import numpy as np

from ..scene.materials import eval_reflectance
from ..scene.model import SceneModel

#: texture evaluations per textured shape for its samples' patch means (:func:`patch_means`)
TEXTURE_BUDGET = 1 << 18
#: at most this many sub-points per side of a sample's patch
TEXTURE_MAX_SUB = 8


def patch_means(scene: SceneModel, fshape, fface, tri, bary, T, N, delta: float, rho_s):
    r"""``(rho_s, cover)``: ``rho_s`` with a textured shape's samples replaced by the texture's
    mean over each sample's patch (the ``delta x delta`` cell of the projection plane it
    stands for, lifted onto its facet), from ``K x K`` sub-points,
    ``K = min(ceil(sqrt(TEXTURE_BUDGET / m)), TEXTURE_MAX_SUB)`` for the shape's ``m``
    samples; sub-points outside the facet are left out, and ``cover`` (None without textures)
    is the share of the patch inside it, by which the element's reflectance weighs its samples
    (a sample on the picture's border stands for its cell's part on the facet, not the whole
    cell).

    A point value per sample aliases a texture finer than the sample cell: with 2 x 2 samples
    per voxel the bundled textured room's picture (a 128 x 96 bitmap on 1.2 m x 0.9 m) had an
    element-mean reflectance +5.2 / +5.2 / +6.5% (R, G, B) off the texture's true mean at
    resolution 32, -4.0 / -3.0 / -4.8% at 48, -1.3 / -2.2 / -2.5% at 64, and its radiance
    versus path followed it (+4.5 / +4.8 / +6.2%, -4.3 / -3.5 / -5.2%, -1.8 / -2.5 / -2.7%).
    """
    out, cover = rho_s, None
    for si, s in enumerate(scene.shapes):
        if not s.textured or s.material == "none":
            continue
        idx = np.flatnonzero(fshape[tri] == si)
        if not len(idx):
            continue
        K = int(min(max(1, np.ceil(np.sqrt(TEXTURE_BUDGET / len(idx)))), TEXTURE_MAX_SUB))
        if K == 1:
            continue
        t, b, n = tri[idx], bary[idx], N[tri[idx]]
        e1, e2 = T[t, 1] - T[t, 0], T[t, 2] - T[t, 0]
        k = np.argmax(np.abs(n), 1)
        a1, a2 = (k + 1) % 3, (k + 2) % 3
        o = ((np.arange(K) + 0.5) / K - 0.5) * delta
        oa, ob = (x.ravel() for x in np.meshgrid(o, o, indexing="ij"))
        # offsets along the two projection axes, lifted onto the facet plane: (m, K*K, 3)
        m_ = np.arange(len(idx))
        na, nb, nk = n[m_, a1], n[m_, a2], n[m_, k]
        lift = -(na[:, None] * oa + nb[:, None] * ob) / nk[:, None]
        d = np.stack([np.where((a1 == ax)[:, None], oa, 0.0)
                      + np.where((a2 == ax)[:, None], ob, 0.0)
                      + np.where((k == ax)[:, None], lift, 0.0) for ax in range(3)], -1)
        # barycentric coordinates of P + d (P = sum bary V): the Gram system of the two edges
        g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
        det = np.where(np.abs(g11 * g22 - g12**2) > 0, g11 * g22 - g12**2, np.inf)
        q1, q2 = np.einsum("msd,md->ms", d, e1), np.einsum("msd,md->ms", d, e2)
        u = b[:, 1:2] + (g22[:, None] * q1 - g12[:, None] * q2) / det[:, None]
        v = b[:, 2:3] + (g11[:, None] * q2 - g12[:, None] * q1) / det[:, None]
        sub = np.stack([1 - u - v, u, v], -1)
        inside = (sub >= -1e-9).all(-1)
        inside[~inside.any(1), K * K // 2] = True  # a facet narrower than a sub-cell: centre
        m_i, s_i = np.nonzero(inside)
        pts = np.where(inside[m_i, s_i, None], sub[m_i, s_i], b[m_i])
        rho = eval_reflectance(s, fface[t[m_i]], np.clip(pts, 0, 1))
        cnt = np.bincount(m_i, minlength=len(idx)).astype(float)
        if cover is None:
            out, cover = rho_s.copy(), np.ones(len(rho_s))
        cover[idx] = cnt / (K * K)
        out[idx] = np.stack([np.bincount(m_i, weights=rho[:, c], minlength=len(idx))
                             for c in range(3)], 1) / cnt[:, None]
    return out, cover
