r"""Discrete-sphere transport (the seed's method): march a ray per element and direction.

For every surface element ``i`` and every direction ``omega_d`` of the *full* discrete sphere with
``n_i . omega_d > 0``, a ray leaves the element (from its centroid ``p_i``, or from
``rays_per_element`` jittered points of its box) and marches the sparse voxel grid until it meets
the first acceptable surface element ``j``; the sample has the weight
``dOmega_d (n_i . omega_d) / pi`` (divided by ``rays_per_element``) and gathers from ``j``.  The
result is the same :class:`~mitsuba_discrad.transport.Transport` as the discrete-lines method,
built with :class:`~mitsuba_discrad.transport.PairAccumulator` (rows normalised to one).

Hit rules (the same as :mod:`.lines`, so that both methods agree):

* ``j`` is met if the ray crosses ``j``'s plane (through ``p_j``, normal ``n_j``) at ``t > 0``
  inside ``j``'s box (half-open ``[box_min, box_max)``, flat axes closed) and, where ``j`` has
  rim facets (:mod:`..voxels.rims`), inside one of them, as in :mod:`.lines`;
* ``j`` is skipped if it belongs to the receiver's own surface (``group``), if it is the other
  side of the receiver's own shape in the receiver's voxel or one touching it (neighbouring facets
  of a thin curved shell: the ray meets the plane of the next facet's back inside that facet's
  box but beside the facet, behind the surface), if its centroid is not
  in front of the receiver's tangent plane (``(p_j - p_i) . n_i <= 0``), if it is parallel to the
  ray, or if it touches the receiver (``t <= eps``) without facing it;
* the smallest ``t`` wins; two candidates within ``eps = 1e-4 h`` prefer the one facing the ray
  (``n_j . omega < 0``) — the two sides of a two-sided wall, a shared edge;
* the winner facing the ray is the source; facing away, the ray is blocked (``src = -2``); a ray
  leaving the grid gathers the environment (``src = -1``).

The march is a Dr.Jit kernel (one symbolic ``while`` loop over voxel steps, a nested one over the
elements of an occupied voxel) over batches of rays, with a two-level 3D DDA on the
:class:`~mitsuba_discrad.grid.BrickMap`: in an empty brick the ray jumps to the brick's exit in
one step, in an occupied brick it steps voxel by voxel.  Each step recomputes the next boundary
from the integer voxel (no accumulated ``tMax``), and a ray stops after the voxel holding its best
candidate unless that candidate faces away and lies within ``eps`` of the voxel's exit (a facing
element just across the boundary would win the tie).  All geometry is float64.  Ray origins get a
tangential offset of ``1e-6 h`` in a fixed irrational direction, so that rays of rational
directions from voxel-aligned centroids do not run exactly along voxel edges, where the visited
voxels and the half-open boxes could disagree.
"""

from __future__ import annotations

import time

import drjit as dr
import mitsuba as mi
import numpy as np

from ..voxels.bricks import BRICK, BRICK_CELLS, BRICK_LOG2, BrickMap
from ..voxels.voxelize import Elements
from . import PairAccumulator, Transport

#: Rays per Dr.Jit launch.
DEFAULT_BATCH = 4_000_000
#: Generic tangent direction for the origin offset (plastic-number powers).
_JITTER_DIR = np.array([0.7548776662466927, 0.5698402909980532, 0.3247179572447460])


def ray_origins(els: Elements, rays_per_element: int = 1, seed: int = 0) -> np.ndarray:
    """Ray origins, (rays_per_element * n, 3) float64; row ``r * n + i`` is ray ``r`` of ``i``.

    One ray per element starts at the centroid; more are uniform in the element's box, projected
    onto its plane.  All get a ``1e-6 h`` tangential offset (see the module docstring).
    """
    n = len(els)
    if rays_per_element == 1:
        O = els.p[None].copy()
    else:
        rng = np.random.default_rng(seed)
        u = rng.random((rays_per_element, n, 3))
        X = els.box_min + u * (els.box_max - els.box_min)
        O = X - np.einsum("rij,ij->ri", X - els.p, els.n)[..., None] * els.n
    g = _JITTER_DIR - (els.n @ _JITTER_DIR)[:, None] * els.n
    O += 1e-6 * els.grid.h * g
    return O.reshape(-1, 3)


class _Device:
    """Element and brick-map arrays on the Dr.Jit device, and the marching kernel."""

    def __init__(self, els: Elements, bm: BrickMap, origins: np.ndarray, omega: np.ndarray):
        g = els.grid
        self.h = float(g.h)
        self.origin = [float(x) for x in g.origin]
        self.dims = [int(x) for x in g.dims]
        self.bdims = [int(x) for x in bm.bdims]
        self.eps = 1e-4 * self.h
        tol = 1e-9 * self.h
        lo, hi = els.box_min, els.box_max
        flat = hi - lo <= 2 * tol
        F = mi.Float64
        self.P = F(np.ascontiguousarray(els.p).ravel())
        self.N = F(np.ascontiguousarray(els.n).ravel())
        self.LO = F((lo - tol).ravel())
        self.HI = F(np.where(flat, hi + tol, hi - tol).ravel())
        self.G = mi.UInt32(np.unique(els.group, return_inverse=True)[1].astype(np.uint32))
        # (shape, side) of each element and its voxel: the other side of the receiver's own
        # shape in a voxel touching the receiver's is skipped (see the hit rules)
        self.SS = mi.UInt32((els.shape.astype(np.int64) * 2 + els.side).astype(np.uint32))
        self.IJK = mi.Int32(np.ascontiguousarray(els.ijk, np.int32).ravel())
        self.O = F(np.ascontiguousarray(origins).ravel())
        self.W = F(np.ascontiguousarray(omega, np.float64).ravel())
        self.coarse = mi.Int32(bm.coarse)
        self.start = mi.UInt32(np.maximum(bm.start, 0).astype(np.uint32))
        self.count = mi.UInt32(bm.count.astype(np.uint32))
        # rim facets (voxels.rims): element j's rows rim_start[j] .. rim_start[j + 1], each
        # three edge functions (m_x, m_y, m_z, o - tau), 12 float64
        self.has_rims = els.rim_start is not None
        if self.has_rims:
            self.RS = mi.UInt32(els.rim_start.astype(np.uint32))
            self.RIM = F(np.ascontiguousarray(els.rim, np.float64).ravel())

    def march(self, recv: np.ndarray, oidx: np.ndarray, didx: np.ndarray):
        """Source of each ray: (k,) int32 (element, -1 escaped, -2 blocked), and its steps."""
        U = mi.UInt32
        src, steps = _march(self, U(recv.astype(np.uint32)), U(oidx.astype(np.uint32)),
                            U(didx.astype(np.uint32)))
        dr.eval(src, steps)
        return src.numpy(), steps.numpy()


@dr.syntax
def _march(dev, recv, oidx, didx):
    """Kernel: march rays ``(recv, origin index, direction index)``; -> (src Int32, steps)."""
    V3d, V3i, F, I, U, B = mi.Vector3d, mi.Vector3i, mi.Float64, mi.Int32, mi.UInt32, mi.Bool
    h, eps = dev.h, dev.eps
    ox, oy, oz = dev.origin
    o = dr.gather(V3d, dev.O, oidx)
    d = dr.gather(V3d, dev.W, didx)
    gi = dr.gather(U, dev.G, recv)
    ssi = dr.gather(U, dev.SS, recv)
    ijk_i = dr.gather(V3i, dev.IJK, recv)
    pi_ = dr.gather(V3d, dev.P, recv)
    ni = dr.gather(V3d, dev.N, recv)
    org = V3d(ox, oy, oz)
    dims = V3i(*dev.dims)
    by, bz = dev.bdims[1], dev.bdims[2]
    # start in the voxel the ray enters right after leaving its origin
    ijk = V3i(dr.floor((o + 1e-6 * h * d - org) / h))
    ijk = dr.clip(ijk, V3i(0), dims - 1)
    pos_dir = d > 0
    zero_dir = d == 0
    found = B(False)
    facing_b = B(False)
    t_b = F(dr.inf)
    j_b = U(0)
    steps = U(0)
    active = B(True)
    while dr.hint(active, max_iterations=-1):
        steps += 1
        bijk = ijk >> BRICK_LOG2
        slot = dr.gather(I, dev.coarse, U((bijk.x * by + bijk.y) * bz + bijk.z), active)
        occ = active & (slot >= 0)
        loc = ijk & (BRICK - 1)
        cell = U(dr.maximum(slot, 0)) * BRICK_CELLS + U((loc.x * BRICK + loc.y) * BRICK + loc.z)
        cnt = dr.gather(U, dev.count, cell, occ)
        first = dr.gather(U, dev.start, cell, occ)
        k = U(0)
        while dr.hint(k < cnt, max_iterations=-1):
            j = first + k
            gj = dr.gather(U, dev.G, j)
            pj = dr.gather(V3d, dev.P, j)
            nj = dr.gather(V3d, dev.N, j)
            lo = dr.gather(V3d, dev.LO, j)
            hi = dr.gather(V3d, dev.HI, j)
            ssj = dr.gather(U, dev.SS, j)
            near = dr.all(dr.abs(dr.gather(V3i, dev.IJK, j) - ijk_i) <= 1)
            other_side = ((ssj >> 1) == (ssi >> 1)) & ((ssj & 1) != (ssi & 1)) & near
            dn = dr.dot(nj, d)
            t = dr.dot(nj, pj - o) / dn
            X = dr.fma(d, t, o)
            fac = dn < 0
            ok = ((gj != gi) & ~other_side & (dr.dot(pj - pi_, ni) > 0) & (dr.abs(dn) > 1e-7)
                  & (t > 0) & ((t > eps) | fac) & dr.all((X >= lo) & (X < hi)))
            if dev.has_rims:  # a hit in the box of an element with rim facets: inside one
                q = dr.gather(U, dev.RS, j, ok)
                q1 = dr.gather(U, dev.RS, j + 1, ok)
                inside = q1 <= q
                while dr.hint(ok & ~inside & (q < q1), max_iterations=-1):
                    r = q * 12
                    e0 = (X.x * dr.gather(F, dev.RIM, r) + X.y * dr.gather(F, dev.RIM, r + 1)
                          + X.z * dr.gather(F, dev.RIM, r + 2) >= dr.gather(F, dev.RIM, r + 3))
                    e1 = (X.x * dr.gather(F, dev.RIM, r + 4) + X.y * dr.gather(F, dev.RIM, r + 5)
                          + X.z * dr.gather(F, dev.RIM, r + 6) >= dr.gather(F, dev.RIM, r + 7))
                    e2 = (X.x * dr.gather(F, dev.RIM, r + 8) + X.y * dr.gather(F, dev.RIM, r + 9)
                          + X.z * dr.gather(F, dev.RIM, r + 10)
                          >= dr.gather(F, dev.RIM, r + 11))
                    inside |= e0 & e1 & e2
                    q += 1
                ok &= inside
            close = dr.abs(t - t_b) <= eps
            better = ok & (~found | (t < t_b - eps) | (close & (
                (fac & ~facing_b) | (~(fac ^ facing_b) & (t < t_b)))))
            t_b = dr.select(better, t, t_b)
            j_b = dr.select(better, j, j_b)
            facing_b = dr.select(better, fac, facing_b)
            found |= better
            k += 1
            steps += 1
        # exit of the current cell: the voxel if its brick is occupied, else the whole brick
        lo_i = dr.select(occ, ijk, bijk * BRICK)
        hi_i = dr.select(occ, ijk + 1, bijk * BRICK + BRICK)
        bound = org + h * V3d(dr.select(pos_dir, hi_i, lo_i))
        tb = dr.select(zero_dir, dr.inf, (bound - o) / d)
        t_exit = dr.minimum(dr.minimum(tb.x, tb.y), tb.z)
        ex = tb.x <= dr.minimum(tb.y, tb.z)
        ey = ~ex & (tb.y <= tb.z)
        ez = ~ex & ~ey
        axis = type(zero_dir)(ex, ey, ez)
        done = found & (t_b <= t_exit + eps) & (facing_b | (t_b + eps < t_exit))
        inner = dr.clip(V3i(dr.floor((dr.fma(d, t_exit, o) - org) / h)), lo_i, hi_i - 1)
        across = dr.select(pos_dir, hi_i, lo_i - 1)
        ijk = dr.select(axis, across, inner)
        out = dr.any((ijk < 0) | (ijk >= dims))
        active &= ~done & ~out
    src = dr.select(found, dr.select(facing_b, I(j_b), -2), -1)
    return src, steps


def build(els: Elements, omega: np.ndarray, dOmega: np.ndarray, *, rays_per_element: int = 1,
          progress=None, batch: int = DEFAULT_BATCH, seed: int = 0, env=None) -> Transport:
    """Discrete-sphere transport over the full direction set.

    Parameters
    ----------
    els : Elements
        Surface elements (sorted by voxel key).
    omega : (D, 3) float64
        Unit directions of the *full* discrete sphere (``discrete_sphere(R)``).
    dOmega : (D,) float64
        Their solid angles (summing to ``4 pi``).
    rays_per_element : int
        Rays per element and direction: 1 from the centroid, more from jittered points of the
        element's box (each with the weight divided by ``rays_per_element``).
    progress : callable(int), optional
        Called with the number of directions done, once per direction (after its batch).
    batch : int
        Rays per Dr.Jit launch (memory ~ 50 bytes per ray).
    seed : int
        Seed of the jittered origins.
    env : callable((k, 3) directions) -> (k, 3) radiance, optional
        The environment's radiance looking along each direction; evaluated once per direction,
        it fills ``Transport.env_L`` (the escaping rays gather it).

    Returns
    -------
    Transport
        ``method == "sphere"``, ``directions == D``; ``stats`` holds ``rays``, ``escaped``,
        ``mean_steps`` (voxel/brick steps plus candidate tests per ray) and the brick map's counts.
    """
    t0 = time.perf_counter()
    omega = np.asarray(omega, np.float64)
    dOmega = np.asarray(dOmega, np.float64)
    if omega.ndim != 2 or omega.shape[1] != 3 or dOmega.shape != (len(omega),):
        raise ValueError(f"omega must be (D, 3) and dOmega (D,), got {omega.shape}, "
                         f"{dOmega.shape}")
    rpe = int(rays_per_element)
    if rpe < 1:
        raise ValueError(f"rays_per_element must be >= 1, got {rays_per_element}")
    n, D = len(els), len(omega)
    Le = None if env is None else np.asarray(env(omega), dtype=np.float64)
    bm = BrickMap.build(els)
    dev = _Device(els, bm, ray_origins(els, rpe, seed), omega)
    acc = PairAccumulator(n)
    per_dir = max(1, n * rpe // 2)
    step = max(1, int(batch) // per_dir)
    rays = escaped = steps_total = 0
    for d0 in range(0, D, step):
        d1 = min(D, d0 + step)
        cos = omega[d0:d1] @ els.n.T  # (k, n)
        dd, ii = np.nonzero(cos > 0)  # direction-major: neighbouring lanes march together
        c = cos[dd, ii]
        w = dOmega[d0 + dd] * c / (np.pi * rpe)
        acc.covered += np.bincount(ii, weights=w, minlength=n) * rpe
        for r in range(rpe):
            src, steps = dev.march(ii, r * n + ii, d0 + dd)
            acc.add(ii, src.astype(np.int64), w, None if Le is None else Le[d0 + dd])
            rays += len(src)
            escaped += int((src == -1).sum())
            steps_total += int(steps.sum(dtype=np.int64))
        if progress:  # once per direction, like lines.build
            for k in range(d0 + 1, d1 + 1):
                progress(k)
    stats = dict(bm.stats(), rays=rays, escaped=escaped, rays_per_element=rpe,
                 mean_steps=steps_total / max(rays, 1))
    return acc.finish("sphere", D, time.perf_counter() - t0, stats)
