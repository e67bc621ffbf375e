"""The display meshes keep each surface's mean radiance: the elements' area mean, per side.

The per-vertex values are kernel averages of the elements around each vertex
(:mod:`.point_radiance`), and the Gouraud interpolation between them integrates over a triangle
to its area times the mean of its three vertex values.  Near a surface's rims the kernel is
one-sided: a vertex there takes the value of the elements inside, and where the light falls off
towards the rim (the inside of a lampshade, bright at the bulb and dark at its openings) the
displayed field holds more light than the elements do.  On the bundled ``room``, at the default
solve, the lampshade's inner side came out 8.5-11% brighter than its elements (the other shapes
within 0.7%), and the final gather, whose rays see that inside through the shade's openings,
made the whole image 2.2% too bright (``direct=render``, 1024 spp: 1.0236 of path's brightness
with ``gather 1``, 1.0023 without).

:func:`conserve_means` rescales, per shape, side and colour channel, the displayed direct and
indirect light (not the part through specular chains, see its docstring) so that the exact
integral of each one's Gouraud field over the mesh equals the elements' area mean times the mesh
area: a correction of the mean only (the field's shape is kept), bounded to
:data:`MAX_SCALE` either way so that a surface with hardly any elements is not blown up.
"""

from __future__ import annotations

import numpy as np

#: the largest correction factor (and its inverse the smallest)
MAX_SCALE = 1.25
#: the sides' attribute names of a :class:`.meshes.DisplayMesh`: (Lin, Lin_ind, Lin_spec)
SIDES = ((0, ("Lin", "Lin_ind", "Lin_spec")), (1, ("Lin_back", "Lin_ind_back", "Lin_spec_back")))


def vertex_weights(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Weight of each vertex in the integral of a Gouraud field: a third of the areas of the
    triangles around it, (n,).  ``sum_v w_v f_v`` is the exact integral of the linearly
    interpolated ``f`` over the mesh ``V`` (n, 3), ``F`` (m, 3)."""
    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    if not len(F):
        return np.zeros(len(V))
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]),
                                axis=1)
    return np.bincount(F.ravel(), np.repeat(area / 3.0, 3), minlength=len(V))


def scale_factors(w: np.ndarray, shown: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Per channel ``want / (sum_v w_v shown_v / sum_v w_v)``, clipped to
    ``[1 / MAX_SCALE, MAX_SCALE]``; 1 where either mean is not positive.

    Parameters
    ----------
    w : (n,) vertex weights, shown : (n, c) vertex values, want : (c,) the elements' mean
    """
    mean = (w[:, None] * shown).sum(0) / max(float(w.sum()), 1e-300)
    ok = (mean > 0) & (want > 0)
    s = np.where(ok, want / np.where(ok, mean, 1.0), 1.0)
    return np.clip(s, 1.0 / MAX_SCALE, MAX_SCALE)


def conserve_means(pairs: list, result) -> None:
    """Rescale each display mesh's fields in place to its elements' area means (the module
    docstring).  ``pairs``: ``(display mesh, index of its shape in result.scene.shapes)``, the
    index the elements carry in ``result.elements.shape``.

    ``Lin`` is split into three parts that are each non-negative, the direct ``Lin - Lin_ind``,
    the indirect ``Lin_ind - Lin_spec`` and the specular chains' ``Lin_spec``; the first two are
    scaled to their own means and the three summed again, so that ``Lin_spec <= Lin_ind <= Lin``
    still holds at every vertex.  ``Lin_spec`` is kept as it is: it holds the caustic photon
    map's estimate (:mod:`.caustic_map`), whose own falloff at a surface's edges (a kernel
    half outside it) a mean correction would spread over the whole surface.  ``L`` follows
    ``Lin`` vertex by vertex (``L = rho Lin`` holds as before), except an
    emitter's (its emission included), which is kept."""
    els = result.elements
    parts_el = (result.Lin - result.Lin_ind, result.Lin_ind - result.Lin_spec, result.Lin_spec)
    for mesh, si in pairs:
        w = vertex_weights(mesh.V, mesh.F)
        for side, names in SIDES:
            sel = (els.shape == si) & (els.side == side)
            fields = [getattr(mesh, n, None) for n in names]
            if not sel.any() or any(f is None for f in fields):
                continue
            A = els.area[sel]

            def mean(x, sel=sel, A=A):
                return (np.asarray(x)[sel] * A[:, None]).sum(0) / A.sum()

            Lin, Lin_ind, Lin_spec = fields
            shown = (np.maximum(Lin - Lin_ind, 0.0), np.maximum(Lin_ind - Lin_spec, 0.0),
                     np.maximum(Lin_spec, 0.0))
            scaled = [x * scale_factors(w, x, mean(e))[None, :]
                      for x, e in zip(shown[:2], parts_el[:2], strict=True)] + [shown[2]]
            new = scaled[0] + scaled[1] + scaled[2]
            if side == 0 and not result.scene.shapes[si].emitting:
                # the outgoing radiance follows its incident radiance (L = rho Lin stays)
                mesh.L[:] = np.where(Lin > 0, mesh.L * new / np.where(Lin > 0, Lin, 1.0),
                                     mesh.L)
            Lin_spec[:] = scaled[2]
            Lin_ind[:] = scaled[1] + scaled[2]
            Lin[:] = new
