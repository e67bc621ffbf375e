r"""Extended form factors: light that reaches an element off mirrors and through glass.

The discrete directions link an element to the first element they meet; a specular surface
(``conductor``, ``dielectric``, ``thindielectric``: material class ``delta``) has no diffuse
reflectance, so a line that meets one gathers nothing, and the light the mirror or the glass
would bring from further on is lost (a room with a mirror ball read 2-6% dark on the walls and
the box under the ball).  Following Wallace, Cohen & Greenberg (1987) and Sillion & Puech (1989),
the part of each receiver's hemisphere covered by specular surfaces is gathered through them:

.. math::  L_{in}^{spec}(i) = \int_{\Omega_s} \beta(\omega)\, L(j(\omega))\,
           \frac{\cos\theta_i}{\pi}\, d\omega
           \approx \frac{1}{K} \sum_k \beta_k\, L_{j_k} \frac{\cos\theta_{i,k}}{\pi\, p_k}

where a ray from ``i`` in direction ``omega`` first meets a specular surface, is followed through
the specular chain by Mitsuba's own BSDF sampling (Fresnel weights, ``beta`` the chain's
throughput, at most ``max_depth`` bounces; ``null`` surfaces are passed straight through) up to
the first surface with a diffuse or glossy lobe, whose element ``j`` (:func:`..voxels.locate`)
gives the radiance.  ``K`` directions per receiver and specular shape are drawn by Mitsuba's
``Shape.sample_direction`` towards that shape (density ``p`` in solid angle), and count only when
the shape is the first surface met; specular shapes placed by instances (no world-space sampling)
get ``K`` cosine-distributed directions instead.  The sums are sparse colour-weighted links
``S`` (receiver x source, one matrix per channel): the sweeps gather ``A L + S L`` (``F (A L + S
L)`` with a receiver footprint), where ``L`` is the radiance the discrete directions gather
(``L - E`` with first-shot direct light, whose light through specular chains is the caustic
photons' part, :mod:`..solve.caustics`).  Chains that leave the scene gather nothing here.

The estimate is Monte Carlo: its noise per element falls as ``1 / sqrt(K)`` and is averaged by
the receiver footprint; on a closed diffuse box with one perfect-mirror wall (all radiance
``E / (1 - rho)`` by the image method) the walls come within ~1% of it at ``K = 16``.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np
import scipy.sparse as sp

from ..voxels.locate import locate
from ..voxels.voxelize import Elements
from .sampling import sobol_pattern

#: Directions per receiver and specular shape (``--specular-samples``).
DEFAULT_SAMPLES = 32
#: Longest specular chain followed.
DEFAULT_MAX_DEPTH = 8
#: Rays per Dr.Jit launch.
BATCH = 1 << 22


def registry_ids(ptrs) -> np.ndarray:
    """Dr.Jit registry ids of a ``ShapePtr`` array (0 for null), (k,) int64."""
    return dr.reinterpret_array(mi.UInt32, ptrs).numpy().astype(np.int64)


def shape_table(shapes) -> dict:
    """``{(shape registry id, instance registry id or 0): index}`` of model shapes (a Mitsuba
    hit reports the child shape and, inside an instance, the instance)."""
    table = {}
    for k, s in enumerate(shapes):
        if s.mi_shape is None:
            continue
        sid = int(registry_ids(mi.ShapePtr(s.mi_shape))[0])
        iid = 0 if s.instance is None else int(registry_ids(mi.ShapePtr(s.instance))[0])
        table[(sid, iid)] = k
    return table


def hit_shapes(table: dict, shape_ids: np.ndarray, instance_ids: np.ndarray) -> np.ndarray:
    """Model shape index of each hit (``-1`` for a shape the model does not have), (k,)."""
    out = np.full(len(shape_ids), -1, np.int64)
    for (sid, iid), k in table.items():
        out[(shape_ids == sid) & (instance_ids == iid)] = k
    return out


def specular_shapes(shapes) -> list[int]:
    """Indices of the shapes whose BSDF is purely specular (material class ``delta``)."""
    return [k for k, s in enumerate(shapes) if s.material == "delta" and s.mi_shape is not None]


def _origins(dev: dict, start: int, count: int, samples: int, offset: float):
    """Ray origins of samples ``start .. start + count`` (sample ``s`` of receiver row
    ``s // samples``, pattern row ``s % samples``) on the device: spread over the receiver's box,
    projected on its plane, lifted along its normal; returns (receiver rows, Interaction3f, U)."""
    idx = dr.arange(mi.UInt32, start, start + count)
    row = idx // samples
    q = idx % samples
    p, n = dr.gather(mi.Point3f, dev["p"], row), dr.gather(mi.Vector3f, dev["n"], row)
    lo, hi = dr.gather(mi.Point3f, dev["lo"], row), dr.gather(mi.Point3f, dev["hi"], row)
    U = [dr.gather(mi.Float, dev["U"][c], q) for c in range(5)]
    x = lo + mi.Vector3f(U[0], U[1], U[2]) * (hi - lo)
    x = x - dr.dot(x - p, n) * n + offset * n
    it = dr.zeros(mi.Interaction3f, count)
    it.p = mi.Point3f(x)
    it.n = mi.Normal3f(n)
    return row, it, mi.Point2f(U[3], U[4])


def _device(els: Elements, recv: np.ndarray, pattern: np.ndarray) -> dict:
    """The receivers' centroids, normals, boxes and the shared pattern as Dr.Jit arrays."""
    def v3(a, kind):
        a = np.ascontiguousarray(a, np.float32)
        return kind(*(mi.Float(a[:, c]) for c in range(3)))

    out = {"p": v3(els.p[recv], mi.Point3f), "n": v3(els.n[recv], mi.Vector3f),
           "lo": v3(els.box_min[recv], mi.Point3f), "hi": v3(els.box_max[recv], mi.Point3f),
           "U": [mi.Float(pattern[:, c].astype(np.float32)) for c in range(5)]}
    dr.eval(out)
    return out


def _first_rays(mi_scene, target, tops, it, U):
    """First rays, their first hits and weights ``cos / (pi p) x MIS``: towards ``target``'s
    surface by its own direction sampling, or cosine-distributed when ``target`` is None; the
    two strategies are combined by the power heuristic for the shapes ``tops`` (Mitsuba shapes
    that can be sampled; a shape an instance placed has the cosine strategy alone)."""
    if target is None:
        d = mi.Frame3f(it.n).to_world(mi.warp.square_to_cosine_hemisphere(U))
    else:
        ds = target.sample_direction(it, U)
        d = ds.d
    ray = it.spawn_ray(d)
    si = mi_scene.ray_intersect(ray)
    cos = dr.dot(it.n, d)
    p_cos = dr.maximum(cos, 0.0) / dr.pi
    if target is None:
        p_shape = mi.Float(0.0)
        top_level = dr.reinterpret_array(mi.UInt32, si.instance) == 0
        for shape in tops:
            on = si.is_valid() & (si.shape == mi.ShapePtr(shape)) & top_level
            p = shape.pdf_direction(it, mi.DirectionSample3f(mi_scene, si, it), on)
            p_shape = dr.select(on, p, p_shape)
        w = dr.select(p_cos > 0, dr.square(p_cos) / (dr.square(p_cos) + dr.square(p_shape)), 0.0)
    else:
        p_shape = ds.pdf
        w = dr.select((p_shape > 0) & (cos > 0),
                      p_cos * p_shape / (dr.square(p_shape) + dr.square(p_cos)), 0.0)
    return ray, si, w


@dr.syntax
def _chain(mi_scene, ray, si, w, max_depth: int, seed: int):
    """Follow each ray through its specular chain; returns a dict of evaluated arrays: the end
    hit's point ``p``, geometric normal ``n``, ray direction ``d``, shape and instance registry
    ids (``shape``, ``instance``), the throughput ``beta``, the first hit's ids (``first``,
    ``first_instance``) and ``ended``: the chain ended on a surface with a diffuse or glossy
    lobe after at least one specular bounce.  (Everything is evaluated in one launch: a loop
    output read later on its own would run the loop again.)"""
    ctx = mi.BSDFContext(mi.TransportMode.Radiance)
    n = dr.width(ray.o)
    rng = mi.PCG32(n, initstate=mi.UInt64(seed), initseq=dr.arange(mi.UInt64, n))
    si = mi.SurfaceInteraction3f(si)
    first_shape, first_instance = si.shape, si.instance
    beta = mi.Color3f(w)
    depth = mi.UInt32(0)
    ended = mi.Bool(False)
    active = si.is_valid() & (w > 0)
    while dr.hint(active, max_iterations=-1, label="specular chain"):
        bsdf = si.bsdf(ray)
        smooth = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        ended |= active & smooth & (depth > 0)
        go = active & ~smooth
        bs, bw = bsdf.sample(ctx, si, rng.next_float32(),
                             mi.Point2f(rng.next_float32(), rng.next_float32()), go)
        beta = dr.select(go, beta * bw, beta)
        ray = dr.select(go, si.spawn_ray(si.to_world(bs.wo)), ray)
        depth += 1
        si_next = mi_scene.ray_intersect(ray, go)
        si = dr.select(go, si_next, si)
        active = go & si.is_valid() & (bs.pdf > 0) & (dr.max(beta) > 0) & (depth <= max_depth)
    out = {"p": si.p, "n": mi.Vector3f(si.n), "d": ray.d,
           "shape": dr.reinterpret_array(mi.UInt32, si.shape),
           "instance": dr.reinterpret_array(mi.UInt32, si.instance), "beta": beta,
           "first": dr.reinterpret_array(mi.UInt32, first_shape),
           "first_instance": dr.reinterpret_array(mi.UInt32, first_instance), "ended": ended}
    dr.eval(out)
    return out


def _np(x, dtype=np.float64) -> np.ndarray:
    """A Dr.Jit array on the host (``.numpy()``: ``np.array`` with a dtype converts element by
    element); (k,) or (k, 3) for a 3-vector."""
    if dr.size_v(x) == 3:
        return np.stack([x[c].numpy() for c in range(3)], 1).astype(dtype)
    return x.numpy().astype(dtype)


def _ends(table, spec_ids, target_id, c: dict):
    """The chains a strategy keeps (ended on a diffuse/glossy surface, first surface its own
    shape: registry id ``target_id``, or any specular shape for the cosine strategy: None),
    compacted on the device and read back: (sample index, point, normal of the side met, side,
    model shape, beta)."""
    if target_id is None:
        own = mi.Bool(False)
        for sid in spec_ids:
            own |= c["first"] == sid
    else:
        own = (c["first"] == target_id) & (c["first_instance"] == 0)
    keep = dr.compress(c["ended"] & own)
    got = [dr.gather(type(c[k]), c[k], keep) for k in ("p", "n", "d", "beta", "shape",
                                                        "instance")]
    dr.eval(got)
    p, ng, d, b = (_np(x) for x in got[:4])
    shape = hit_shapes(table, _np(got[4], np.int64), _np(got[5], np.int64))
    back = np.einsum("ij,ij->i", d, ng) > 0
    return _np(keep, np.int64), p, np.where(back[:, None], -ng, ng), back.astype(np.int64), \
        shape, b


def specular_links(model, els: Elements, samples: int = DEFAULT_SAMPLES, *, seed: int = 0,
                   max_depth: int = DEFAULT_MAX_DEPTH, batch: int = BATCH):
    """The extended form factors ``S`` of the module docstring.

    Parameters
    ----------
    model : SceneModel
        The scene (its shapes in the order of ``els.shape_ids``, each with its Mitsuba shape).
    els : Elements
    samples : int
        Directions per receiver and specular shape (``K``).
    seed : int
    max_depth : int
        Longest specular chain.

    Returns
    -------
    tuple of 3 scipy.sparse.csr_matrix (n, n) or None
        Per colour channel; None when the scene has no specular shape (or ``samples == 0``).
    dict
        Counts: ``specular_shapes``, ``rays``, ``links`` (chains that reached an element).
    """
    spec = specular_shapes(model.shapes)
    stats = {"specular_shapes": len(spec), "rays": 0, "links": 0}
    if not spec or samples <= 0 or len(els) == 0:
        return None, stats
    table = shape_table(model.shapes)
    direct_targets = [k for k in spec if model.shapes[k].instance is None]
    tops = [model.shapes[k].mi_shape for k in direct_targets]
    strategies = tops + [None]
    recv = np.flatnonzero(els.rho.max(1) > 0)
    pattern = sobol_pattern(samples, 5, seed)  # origin in the box (3), direction (2)
    dev = _device(els, recv, pattern)
    spec_ids = [int(registry_ids(mi.ShapePtr(model.shapes[k].mi_shape))[0]) for k in spec]
    rows, cols, vals = [], [], []
    per_batch = max(samples, batch // samples * samples)
    offset = 1e-3 * els.grid.h
    total = len(recv) * samples
    for s_index, target in enumerate(strategies):
        for start in range(0, total, per_batch):
            count = min(per_batch, total - start)
            row, it, U = _origins(dev, start, count, samples, offset)
            ray, si, w = _first_rays(model.mi_scene, target, tops, it, U)
            chain = _chain(model.mi_scene, ray, si, w, max_depth,
                           seed * 7919 + s_index * 104729 + start)
            target_id = None if target is None else \
                int(registry_ids(mi.ShapePtr(target))[0])
            idx, p, n, side, shape, b = _ends(table, spec_ids, target_id, chain)
            j = np.full(len(idx), -1, np.int64)
            ok = shape >= 0
            j[ok] = locate(els, p[ok], n[ok], shape[ok], side[ok])
            ok &= j >= 0
            stats["rays"] += count
            rows.append(recv[(start + idx[ok]) // samples])
            cols.append(j[ok])
            vals.append(b[ok] / samples)
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    stats["links"] = int(len(rows))
    return _csr3(rows, cols, vals, len(els)), stats


def _csr3(rows, cols, vals, n: int) -> tuple:
    """Three CSR matrices (one per channel of ``vals`` (k, 3)) with one sparsity pattern:
    duplicates summed, explicit zeros kept, so that index arrays are shared."""
    key = rows.astype(np.int64) * n + cols
    uniq, inv = np.unique(key, return_inverse=True)
    data = np.zeros((len(uniq), 3))
    np.add.at(data, inv, vals)
    r, c = uniq // n, uniq % n
    indptr = np.zeros(n + 1, np.int64)
    np.add.at(indptr, r + 1, 1)
    indptr = np.cumsum(indptr)
    return tuple(sp.csr_matrix((data[:, ch], c, indptr), shape=(n, n)) for ch in range(3))
