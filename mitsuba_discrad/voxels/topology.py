"""Removal of non-visible 26-simple voxels (Bertrand--Malandain topology).

This module implements the local characterisation of 3D simple points by
Bertrand and Malandain ("A new characterization of three-dimensional simple
points", Pattern Recognition Letters 15, 1994) for the (26, 6) digital
topology (26-adjacency for the object ``X``, 6-adjacency for its complement),
and uses it to drop voxels that can be removed without changing the topology
of a voxelised surface, as the discrete-radiosity seed does before building
its visibility structures.

Definitions (``x`` itself is always excluded from its neighbourhoods):

* ``N_n^1(x, X)`` is the set of ``n``-neighbours of ``x`` that lie in ``X``;
  ``N_n^k(x, X)`` is ``N_n^{k-1}(x, X)`` plus the 26-neighbours ``y`` of ``x``
  in ``X`` that are ``n``-adjacent to some point of ``N_n^{k-1}(x, X)``.
* The geodesic neighbourhoods are ``G_6 = N_6^2``, ``G_18 = N_18^2`` and
  ``G_26 = N_26^1``.
* The topological number ``T_n(x, X)`` is the number of ``n``-connected
  components of ``G_n(x, X)``.
* ``x`` in ``X`` is 26-simple iff ``T_26(x, X) == 1`` and
  ``T_6(x, complement(X)) == 1``.

Neighbourhood encoding
----------------------
A ``(3, 3, 3)`` neighbourhood ``nbhd[di + 1, dj + 1, dk + 1]`` is encoded as a
26-bit integer: bit ``b`` is set iff the neighbour at offset ``OFFSETS[b]``
belongs to ``X``, where ``OFFSETS`` lists ``{-1, 0, 1}^3 \\ {0}`` in C order
(so the bits follow ``nbhd.ravel()`` with the centre, index 13, skipped).
Topological numbers are evaluated for many codes at once with a vectorised
connected-component labelling (min-label propagation) over the 26 positions,
so a voxel set is processed by computing every voxel's code, evaluating each
distinct code once and mapping the result back.

Visibility and removal
----------------------
The seed's visibility rule: with ``N`` the voxel normal oriented towards the
camera side and ``M`` the barycentre of the voxel's 26-neighbours that belong
to the object, voxel ``v`` is visible iff ``N . (M - v) < 0`` (its object
neighbours lie behind it).  Removal of simple points is done by subfields:
the 8 classes ``(i % 2, j % 2, k % 2)`` are processed in turn, and inside one
class all candidate simple points are removed in parallel.  Two distinct
voxels of one class differ by at least 2 along some axis, so they are never
26-adjacent; removing one therefore does not change the 3x3x3 neighbourhood
(hence the simplicity) of the others, and the parallel removal equals a
sequential removal of simple points, which preserves topology.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "OFFSETS",
    "MODES",
    "encode_neighbourhood",
    "decode_codes",
    "topological_numbers",
    "topological_numbers_codes",
    "is_simple_26",
    "simple_table",
    "neighbour_codes",
    "simple_points",
    "visible",
    "remove_simple_points",
]

#: (26, 3) int offsets of the 26-neighbourhood, C order, centre excluded.
OFFSETS = np.array(
    [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
     if (a, b, c) != (0, 0, 0)],
    dtype=np.int64,
)

#: Accepted values of ``remove_simple_points(..., mode=...)``.
MODES = ("keep", "remove-hidden", "remove-all")

_L1 = np.abs(OFFSETS).sum(axis=1)
#: (26,) bool: offset is an n-neighbour of the centre, for n = 6, 18, 26.
_IS_NEIGHBOUR = {6: _L1 == 1, 18: _L1 <= 2, 26: np.ones(26, dtype=bool)}

_DIFF = np.abs(OFFSETS[:, None, :] - OFFSETS[None, :, :])
_DL1 = _DIFF.sum(axis=2)
_DLINF = _DIFF.max(axis=2)
#: (26, 26) bool: n-adjacency between two positions of the neighbourhood.
_ADJ = {
    6: _DL1 == 1,
    18: (_DLINF == 1) & (_DL1 <= 2),
    26: _DLINF == 1,
}
_GEODESIC_K = {6: 2, 18: 2, 26: 1}
_BITS = np.left_shift(np.int64(1), np.arange(26, dtype=np.int64))


def _padded_neighbour_lists(adj):
    """(26, D) int neighbour lists of ``adj``, padded with the sentinel 26."""
    deg = adj.sum(axis=1)
    out = np.full((26, int(deg.max())), 26, dtype=np.intp)
    for p in range(26):
        nb = np.flatnonzero(adj[p])
        out[p, : nb.size] = nb
    return out


_NBR_LISTS = {n: _padded_neighbour_lists(a) for n, a in _ADJ.items()}


# --------------------------------------------------------------------------
# Encoding
# --------------------------------------------------------------------------
def encode_neighbourhood(nbhd):
    """Encode a (3, 3, 3) neighbourhood (or a stack of them) as 26-bit codes.

    Parameters
    ----------
    nbhd : (..., 3, 3, 3) array_like of bool
        Occupancy; the centre entry is ignored.

    Returns
    -------
    codes : (...) int64 array
        Bit ``b`` set iff ``nbhd`` is occupied at offset ``OFFSETS[b]``.
    """
    a = np.asarray(nbhd, dtype=bool)
    if a.shape[-3:] != (3, 3, 3):
        raise ValueError(f"neighbourhood must have shape (..., 3, 3, 3), got {a.shape}")
    flat = a.reshape(a.shape[:-3] + (27,))
    flat = np.concatenate([flat[..., :13], flat[..., 14:]], axis=-1)
    return flat.astype(np.int64) @ _BITS


def decode_codes(codes):
    """Decode 26-bit codes to occupancy of the 26 neighbour positions.

    Parameters
    ----------
    codes : (m,) array_like of int

    Returns
    -------
    present : (m, 26) bool array
        ``present[i, b]`` iff bit ``b`` of ``codes[i]`` is set.
    """
    c = np.asarray(codes, dtype=np.int64).reshape(-1)
    if c.size and (c.min() < 0 or c.max() >= (1 << 26)):
        raise ValueError("codes must lie in [0, 2**26)")
    return (c[:, None] & _BITS[None, :]) != 0


# --------------------------------------------------------------------------
# Topological numbers
# --------------------------------------------------------------------------
def _geodesic(present, n):
    """Geodesic neighbourhood ``G_n`` for stacked configurations.

    present : (m, 26) bool -> (m, 26) bool
    """
    adj = _ADJ[n].astype(np.uint8)
    g = present & _IS_NEIGHBOUR[n][None, :]
    for _ in range(_GEODESIC_K[n] - 1):
        touched = (g.astype(np.uint8) @ adj) > 0
        g = g | (present & touched)
    return g


def _count_components(mask, n):
    """Number of n-connected components of each row of ``mask``.

    mask : (m, 26) bool -> (m,) int64.  Min-label propagation: every occupied
    position starts with its own index as label and repeatedly takes the
    minimum over its occupied n-neighbours until nothing changes.
    """
    m = mask.shape[0]
    nbr = _NBR_LISTS[n]
    own = np.arange(26, dtype=np.uint8)
    lab = np.where(mask, own[None, :], np.uint8(255))
    ext = np.empty((m, 27), dtype=np.uint8)
    ext[:, 26] = 255
    active = np.arange(m)
    while active.size:
        cur = lab[active]
        e = ext[: active.size]
        e[:, :26] = cur
        new = cur.copy()
        for d in range(nbr.shape[1]):
            np.minimum(new, e[:, nbr[:, d]], out=new)
        new[~mask[active]] = 255
        changed = (new != cur).any(axis=1)
        lab[active] = new
        active = active[changed]
    return (mask & (lab == own[None, :])).sum(axis=1)


def topological_numbers_codes(codes):
    """Topological numbers ``(T_26(x, X), T_6(x, complement X))`` of codes.

    Parameters
    ----------
    codes : (m,) array_like of int
        26-bit neighbourhood codes (see module docstring).

    Returns
    -------
    t26 : (m,) int64 array
        Number of 26-components of ``G_26(x, X)``.
    t6bar : (m,) int64 array
        Number of 6-components of ``G_6(x, complement X)``.
    """
    present = decode_codes(codes)
    t26 = _count_components(_geodesic(present, 26), 26)
    t6bar = _count_components(_geodesic(~present, 6), 6)
    return t26, t6bar


def topological_numbers(nbhd):
    """Topological numbers of the centre of one (3, 3, 3) neighbourhood.

    Parameters
    ----------
    nbhd : (3, 3, 3) array_like of bool
        Occupancy around ``x`` (centre assumed in ``X``; its value is ignored).

    Returns
    -------
    (T26, T6bar) : tuple of int
        ``T_26(x, X)`` and ``T_6(x, complement X)``.
    """
    code = encode_neighbourhood(nbhd)
    if np.ndim(code) != 0:
        raise ValueError("topological_numbers expects a single (3, 3, 3) neighbourhood")
    t26, t6 = topological_numbers_codes([int(code)])
    return int(t26[0]), int(t6[0])


def simple_table(codes):
    """Vectorised 26-simplicity test of neighbourhood codes.

    Parameters
    ----------
    codes : (m,) array_like of int
        26-bit codes; duplicates are evaluated once.

    Returns
    -------
    simple : (m,) bool array
        ``T_26 == 1 and T_6bar == 1``.
    """
    c = np.asarray(codes, dtype=np.int64).reshape(-1)
    if c.size == 0:
        return np.zeros(0, dtype=bool)
    uniq, inv = np.unique(c, return_inverse=True)
    t26, t6 = topological_numbers_codes(uniq)
    return ((t26 == 1) & (t6 == 1))[inv.reshape(-1)]


def is_simple_26(nbhd):
    """Whether the centre of a (3, 3, 3) neighbourhood is 26-simple.

    Parameters
    ----------
    nbhd : (3, 3, 3) array_like of bool
        Occupancy around ``x`` (centre assumed in ``X``).

    Returns
    -------
    bool
    """
    t26, t6 = topological_numbers(nbhd)
    return t26 == 1 and t6 == 1


# --------------------------------------------------------------------------
# Voxel sets
# --------------------------------------------------------------------------
def _as_ijk(occ_ijk):
    a = np.asarray(occ_ijk)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"occ_ijk must have shape (n, 3), got {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        if a.size and not (np.all(np.isfinite(a)) and np.all(a == np.round(a))):
            raise ValueError("occ_ijk must hold integer voxel coordinates")
    return a.astype(np.int64)


def _neighbour_index(ijk):
    """Index of each voxel's 26 neighbours in ``ijk`` (-1 when absent).

    ijk : (n, 3) int64 -> (n, 26) int64.  Coordinates are linearised in a
    padded bounding box and looked up with ``searchsorted``.
    """
    n = ijk.shape[0]
    if n == 0:
        return np.zeros((0, 26), dtype=np.int64)
    lo = ijk.min(axis=0) - 1
    dims = ijk.max(axis=0) - lo + 2
    if float(dims[0]) * float(dims[1]) * float(dims[2]) >= 2.0**62:
        raise ValueError("voxel coordinates span too large a box to linearise")
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    keys = (ijk - lo) @ strides
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    if n > 1 and np.any(sk[1:] == sk[:-1]):
        raise ValueError("occ_ijk contains duplicate voxels")
    out = np.full((n, 26), -1, dtype=np.int64)
    for b, off in enumerate(OFFSETS @ strides):
        q = keys + off
        pos = np.minimum(np.searchsorted(sk, q), n - 1)
        hit = sk[pos] == q
        out[hit, b] = order[pos[hit]]
    return out


def _codes_from_index(nbr_idx, alive):
    present = (nbr_idx >= 0) & alive[np.maximum(nbr_idx, 0)]
    return present.astype(np.int64) @ _BITS


def neighbour_codes(occ_ijk):
    """26-bit neighbourhood code of every voxel of a voxel set.

    Parameters
    ----------
    occ_ijk : (n, 3) array_like of int
        Distinct integer voxel coordinates.

    Returns
    -------
    codes : (n,) int64 array
    """
    ijk = _as_ijk(occ_ijk)
    return _codes_from_index(_neighbour_index(ijk), np.ones(ijk.shape[0], dtype=bool))


def simple_points(occ_ijk):
    """26-simple voxels of a voxel set.

    Parameters
    ----------
    occ_ijk : (n, 3) array_like of int
        Distinct integer voxel coordinates of the object ``X``.

    Returns
    -------
    simple : (n,) bool array
    """
    return simple_table(neighbour_codes(occ_ijk))


def visible(occ_ijk, normals, return_undefined=False):
    """The seed's visibility rule ``N . (M - v) < 0``.

    Parameters
    ----------
    occ_ijk : (n, 3) array_like of int
        Distinct integer voxel coordinates.
    normals : (n, 3) array_like of float
        Voxel normals, oriented towards the camera side.
    return_undefined : bool, optional
        Also return the mask of voxels whose rule is undefined.

    Returns
    -------
    vis : (n,) bool array
        Visible voxels; ``False`` where the rule is undefined.
    undefined : (n,) bool array, only if ``return_undefined``
        Voxels whose normal is zero or not finite, or that have no object
        26-neighbour (barycentre ``M`` undefined).
    """
    ijk = _as_ijk(occ_ijk)
    nrm = np.asarray(normals, dtype=np.float64)
    if nrm.shape != ijk.shape:
        raise ValueError(f"normals must have shape {ijk.shape}, got {nrm.shape}")
    present = _neighbour_index(ijk) >= 0
    # M - v = (sum of present offsets) / count; only the sign of the dot matters.
    s = present.astype(np.float64) @ OFFSETS.astype(np.float64)
    bad = ~np.all(np.isfinite(nrm), axis=1) | np.all(nrm == 0.0, axis=1)
    bad |= ~present.any(axis=1)
    with np.errstate(invalid="ignore"):
        vis = (np.einsum("ij,ij->i", np.where(bad[:, None], 0.0, nrm), s) < 0.0) & ~bad
    return (vis, bad) if return_undefined else vis


def remove_simple_points(occ_ijk, normals=None, mode="remove-hidden", sweeps=1):
    """Keep-mask after removing simple voxels, by 8 parity subfields.

    Parameters
    ----------
    occ_ijk : (n, 3) array_like of int
        Distinct integer voxel coordinates.
    normals : (n, 3) array_like of float, optional
        Voxel normals (camera side); required for ``"remove-hidden"``.
    mode : {"keep", "remove-hidden", "remove-all"}
        ``"keep"`` removes nothing; ``"remove-hidden"`` removes simple voxels
        that are not visible (the seed's behaviour); ``"remove-all"`` removes
        any simple voxel.  Visibility is evaluated once on the input set;
        voxels whose visibility is undefined are never removed.
    sweeps : int or None, optional
        Number of sweeps over the 8 subfields (default 1, as in the seed,
        which removes non-visible simple points once); ``None`` repeats
        until a sweep removes nothing.

    Returns
    -------
    keep : (n,) bool array

    Notes
    -----
    Within a sweep the subfields ``(i%2, j%2, k%2)`` are visited in
    lexicographic order and simplicity is re-evaluated against the current
    set before each subfield, so every removal preserves the numbers of
    26-components of the object and 6-components (cavities, tunnels) of
    its complement.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; allowed values are {', '.join(map(repr, MODES))}")
    if sweeps is not None and (int(sweeps) != sweeps or sweeps < 0):
        raise ValueError(f"sweeps must be a non-negative integer or None, got {sweeps!r}")
    ijk = _as_ijk(occ_ijk)
    n = ijk.shape[0]
    alive = np.ones(n, dtype=bool)
    if mode == "keep" or n == 0:
        if n:
            _neighbour_index(ijk)  # validates duplicates consistently
        return alive
    nbr_idx = _neighbour_index(ijk)
    if mode == "remove-hidden":
        if normals is None:
            raise ValueError("mode 'remove-hidden' requires normals")
        vis, undef = visible(ijk, normals, return_undefined=True)
        candidate = ~vis & ~undef
    else:
        candidate = np.ones(n, dtype=bool)
    parity = ((ijk & 1) @ np.array([4, 2, 1], dtype=np.int64))
    fields = [np.flatnonzero(candidate & (parity == s)) for s in range(8)]
    done = 0
    while sweeps is None or done < sweeps:
        removed = 0
        for f in fields:
            idx = f[alive[f]]
            if idx.size == 0:
                continue
            simple = simple_table(_codes_from_index(nbr_idx[idx], alive))
            alive[idx[simple]] = False
            removed += int(simple.sum())
        done += 1
        if removed == 0:
            break
    return alive
