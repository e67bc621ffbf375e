"""Adaptive, conforming subdivision of triangle meshes where the radiosity colour varies.

Method section 7, step 2.  A triangle is evaluated at *control points* spread evenly over it (a
barycentric lattice, :func:`control_points`); of all pairs of control points the two whose colours
are farthest apart give ``d`` (their colour distance, :func:`color_distance`) and ``l`` (their
geometric distance).  With the user's parameters

* ``min_size``: a triangle whose longest edge is shorter is never split (termination);
* ``size_limit`` sigma: triangles with ``l >= sigma`` are "large", the others "small";
* ``sensitivity`` s: the higher, the more splitting;
* ``control_density``: lattice intervals per edge (``(c + 1) (c + 2) / 2`` control points),

a triangle is split when ``s d l > 1`` (large) or ``s d sigma > 1`` (small), i.e. when
``s d max(l, sigma) > 1`` (continuous at ``l = sigma``).  ``sigma = 0`` treats all triangles as
large; a huge sigma treats all as small (taken literally, ``sigma = inf`` splits every triangle with
``d > 0`` down to ``min_size``).  Colours are radiance, so ``s`` is in 1 / (radiance x length).

Splitting is always at the midpoint of the longest edge (no slivers) and the mesh stays conforming
(no T-junctions): Rivara's longest-edge bisection with its propagation closure (LEPP).  To bisect a
triangle ``t``, follow the *longest-edge propagation path*: if the neighbour across ``t``'s longest
edge has a different longest edge, that neighbour must be bisected first, recursively; the path ends
at a *terminal edge*, the longest edge of every triangle that contains it (or a boundary edge), and
that edge is bisected in all its triangles at once, at one shared midpoint.  Edge lengths are
compared as (squared length, edge key), a strict total order, so a path strictly climbs and always
ends.  Every bisected edge is at least as long as the longest edge of the triangle that asked for
it, so ``min_size`` is respected by the propagation too.

Implementation.  Each *round* closes the set of triangles that want a split under propagation and
bisects all terminal edges of that set simultaneously, in a compiled loop over an edge table that
it updates in place (:mod:`.bisect_kernels`: each undirected edge once, over sorted vertex pairs;
the vectorised rounds before it rebuilt the table with ``np.unique`` every round and gave the same
meshes, vertex for vertex).  A *pass* evaluates the criterion on every triangle that is new since
the last pass (one ``radiance_fn`` call for all their control points, the control points and the
``interpolation`` criterion compiled too), then runs rounds until every triangle that asked has
been bisected once.  Passes repeat until no triangle asks (or until ``max_faces``).
:func:`adaptive_subdivide_many` runs the passes of several meshes together (one call per pass for
all the shapes of a scene).  Measured (2 shared cores, old and new code alternating in one
process, best of 25, two runs): ``display_meshes`` of the Cornell box 0.21-0.22 s -> 0.10-0.11 s,
of ``room`` 0.25 s -> 0.11 s; a 100k-face sphere split to 300k faces (14 passes, 122 rounds)
24-25 s -> 0.7-0.9 s.

:func:`uniform_subdivide` uses the same machinery to split until every edge is ``<= max_edge`` (the
baseline of the facets-vs-error comparison).
"""

from __future__ import annotations

import time

import numpy as np

from .bisect_kernels import BisectMesh
from .mesh_kernels import interpolation_distance, lattice_points, longest_edges, unique_rows

DEFAULT_CONTROL_DENSITY = 3
DEFAULT_MAX_FACES = 2_000_000
_EVAL_BATCH = 20_000  # faces per block of the pairwise colour distance


# -- colour distance and control points ----------------------------------------------------------


def color_distance(X, Y) -> np.ndarray:
    """Colour distance ``d = |m| + ||D - m (1, 1, 1)||_2`` with ``D = X - Y``, ``m = mean(D)``.

    A change of all three channels by the same amount ``t`` (same hue, brighter or darker) counts
    ``|t|``; the same change ``t`` on one channel alone counts ``|t| / 3 + sqrt(6) / 3 |t|``
    (about ``1.15 |t|``), so it is farther.  It is neither the max-channel distance nor the L1
    distance (which would give ``t`` and ``3 t`` for the uniform change and ``t`` for the single
    one).

    Parameters
    ----------
    X, Y : (..., 3) float64
        Colours (broadcast against each other).

    Returns
    -------
    (...,) float64, >= 0, symmetric, zero iff ``X == Y``.
    """
    D = np.asarray(X, np.float64) - np.asarray(Y, np.float64)
    m = D.mean(axis=-1)
    return np.abs(m) + np.linalg.norm(D - m[..., None], axis=-1)


def barycentric_lattice(density: int) -> np.ndarray:
    """Barycentric coordinates of an even lattice on a triangle, ((c + 1) (c + 2) / 2, 3).

    ``density`` = c intervals per edge (``c + 1`` points on each edge, corners included); c = 3
    gives 10 points.
    """
    c = int(density)
    if c < 1:
        raise ValueError(f"control density must be >= 1, got {density}")
    ij = np.array([(i, j) for i in range(c + 1) for j in range(c + 1 - i)], np.float64)
    return np.column_stack([ij[:, 0], ij[:, 1], c - ij[:, 0] - ij[:, 1]]) / c


def control_points(tri, density: int = DEFAULT_CONTROL_DENSITY) -> np.ndarray:
    """Control points spread evenly on a triangle.

    Parameters
    ----------
    tri : (3, 3) or (m, 3, 3) float64
        Triangle corners.
    density : int
        Lattice intervals per edge (density 3 -> 10 points).

    Returns
    -------
    (P, 3) or (m, P, 3) float64 with ``P = (density + 1) (density + 2) / 2``.
    """
    B = barycentric_lattice(density)
    T = np.asarray(tri, np.float64)
    return np.einsum("pk,...kc->...pc", B, T)


CRITERIA = ("interpolation", "seed")  # the default first


def split_decision(pts, colors, *, min_size, size_limit, sensitivity, longest,
                   criterion: str = "seed"):
    """The split criterion for triangles with given control points and colours.

    Parameters
    ----------
    pts : (m, P, 3) float64
        Control points.
    colors : (m, P, 3) float64
        Colours at the control points.
    min_size, size_limit, sensitivity : float
        See the module docstring.
    longest : (m,) float64
        Longest edge length of each triangle.
    criterion : {"seed", "interpolation"}
        ``seed``: d is the colour distance of the farthest-apart pair of control points and l
        their distance (the report's reading).  ``interpolation``: d is the largest colour
        distance between a control point's colour and the linear (Gouraud) interpolation of
        the triangle's corner colours there, l the longest edge: it refines where Gouraud
        shading is wrong (curvature, shadow edges), not where the colour merely varies
        linearly, which Gouraud already reproduces.

    Returns
    -------
    split : (m,) bool
    score : (m,) float64
        ``s d max(l, sigma)`` (split when > 1), used to rank triangles under ``max_faces``.
    d, l : (m,) float64
        Colour and geometric distance of the farthest-apart pair of control points.
    """
    m, P = colors.shape[:2]
    d = np.zeros(m)
    l = np.zeros(m)
    if criterion == "interpolation":
        c = int(round((np.sqrt(8 * P + 1) - 3) / 2))  # lattice intervals per edge
        B = barycentric_lattice(c)
        corners = [int(np.nonzero(np.isclose(B[:, k], 1.0))[0][0]) for k in range(3)]
        # d = color_distance(colors, einsum("pk,mkc->mpc", B, colors[:, corners])).max(1),
        # compiled (the same operations in the same order)
        d = interpolation_distance(np.ascontiguousarray(colors, np.float64), B,
                                   np.array(corners, np.int64))
        l = np.asarray(longest, np.float64)
    elif criterion != "seed":
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    iu, ju = np.triu_indices(P, 1)
    for a in range(0, m if criterion == "seed" else 0, _EVAL_BATCH):
        b = min(a + _EVAL_BATCH, m)
        C = colors[a:b]
        dd = color_distance(C[:, iu], C[:, ju])  # (mb, pairs)
        k = np.argmax(dd, axis=1)
        r = np.arange(b - a)
        d[a:b] = dd[r, k]
        l[a:b] = np.linalg.norm(pts[a:b][r, iu[k]] - pts[a:b][r, ju[k]], axis=-1)
    sigma = float(size_limit)
    with np.errstate(invalid="ignore"):
        score = sensitivity * d * np.maximum(l, sigma)
    score = np.where(np.isfinite(score), score, np.where(d > 0, np.inf, 0.0))
    split = (score > 1.0) & (longest >= min_size)
    return split, score, d, l


# -- conforming longest-edge bisection ------------------------------------------------------------


_Mesh = BisectMesh  # the growable mesh and its compiled rounds (:mod:`.bisect_kernels`)


def _longest(V, F) -> np.ndarray:
    return longest_edges(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64))


def adaptive_subdivide(V, F, radiance_fn, *, min_size: float, size_limit: float,
                       sensitivity: float, control_density: int = DEFAULT_CONTROL_DENSITY,
                       max_faces: int = DEFAULT_MAX_FACES, ids: str = "current",
                       max_passes: int = 200, criterion: str = "seed"):
    """Split triangles where the colour varies, conforming, at longest-edge midpoints.

    Parameters
    ----------
    V : (n, 3) float64
        Vertices.
    F : (m, 3) int
        Triangles (faces that share an edge must share its vertex indices; see
        :func:`weld_vertices` for meshes with duplicated vertices).
    radiance_fn : callable
        ``radiance_fn(points (k, 3), face_ids (k,)) -> (k, 3)`` colour at points lying on the given
        faces.  ``face_ids`` index the *current* face array (``ids="current"``), or the input ``F``
        (``ids="original"``: the input face each current face descends from; handy for per-face
        normals or shape data).
    min_size : float
        Triangles whose longest edge is shorter than this are never split (> 0).
    size_limit : float
        sigma: "large" when the farthest-apart colour pair is ``l >= sigma`` apart.
    sensitivity : float
        s: split when ``s d l > 1`` (large) or ``s d sigma > 1`` (small).
    control_density : int
        Lattice intervals per edge (3 -> 10 control points per triangle).
    criterion : {"seed", "interpolation"}
        What ``d`` measures, see :func:`split_decision`.
    max_faces : int
        Stop once the mesh has this many faces (the last pass is trimmed to the best-scoring
        triangles so as to stay near the budget).
    ids : {"current", "original"}
        What ``face_ids`` passed to ``radiance_fn`` index.
    max_passes : int
        Safety cap on passes.

    Returns
    -------
    V2 : (n2, 3) float64
        The input vertices first, then the new midpoints.
    F2 : (m2, 3) int64
        Same orientation as the faces they come from.
    stats : dict
        ``passes``, ``rounds``, ``splits`` (edges bisected), ``faces``, ``vertices``,
        ``evaluations`` (control points evaluated), ``min_split_edge``, ``truncated``,
        ``seconds``, ``origin`` ((m2,) input face of each output face), ``per_pass`` (list of
        (faces asked, faces after)).
    """
    [(V2, F2, stats)] = adaptive_subdivide_many(
        [(V, F)], lambda p, f, m: radiance_fn(p, f), min_size=min_size, size_limit=size_limit,
        sensitivity=sensitivity, control_density=control_density, max_faces=max_faces,
        ids=ids, max_passes=max_passes, criterion=criterion)
    return V2, F2, stats


def adaptive_subdivide_many(meshes, radiance_fn, *, min_size: float, size_limit: float,
                            sensitivity: float, control_density: int = DEFAULT_CONTROL_DENSITY,
                            max_faces: int = DEFAULT_MAX_FACES, ids: str = "current",
                            max_passes: int = 200, criterion: str = "seed"):
    """:func:`adaptive_subdivide` of several meshes at once, each exactly as on its own.

    The meshes are held as one (disjoint vertex sets): each pass evaluates the fresh faces of
    all of them in one ``radiance_fn`` call and bisects them in one compiled call, so that many
    small meshes cost a few large calls instead of many small ones.  ``max_faces`` and
    ``max_passes`` apply to each mesh.

    Parameters
    ----------
    meshes : list of (V (n, 3), F (m, 3))
    radiance_fn : callable
        ``radiance_fn(points (k, 3), face_ids (k,), mesh_ids (k,)) -> (k, 3)``: ``face_ids``
        index mesh ``mesh_ids``' current or input faces (``ids``).
    min_size, size_limit, sensitivity, control_density, max_faces, ids, max_passes, criterion
        As in :func:`adaptive_subdivide`.

    Returns
    -------
    list of ``(V2, F2, stats)``, one per mesh, as :func:`adaptive_subdivide` returns them;
    ``stats["seconds"]`` is the time of the whole call.
    """
    _check_adaptive(min_size, size_limit, sensitivity, ids)
    t0 = time.perf_counter()
    n = len(meshes)
    if n == 0:
        return []
    Vs = [np.asarray(V, np.float64).reshape(-1, 3) for V, _ in meshes]
    Fs = [np.asarray(F, np.int64).reshape(-1, 3) for _, F in meshes]
    voff = np.concatenate([[0], np.cumsum([len(V) for V in Vs])]).astype(np.int64)
    foff = np.concatenate([[0], np.cumsum([len(F) for F in Fs])]).astype(np.int64)
    mesh = _Mesh(np.concatenate(Vs), np.concatenate([F + voff[i] for i, F in enumerate(Fs)]),
                 np.repeat(np.arange(n), np.diff(foff)))
    if len(mesh.rounds_m) < n:  # the last meshes have no faces
        mesh.rounds_m, mesh.splits_m = np.zeros(n, np.int64), np.zeros(n, np.int64)
        mesh.min_split_m = np.full(n, np.inf)
    passes, evaluations, truncated, per_pass = _split_passes(
        mesh, radiance_fn, n, foff, min_size=min_size, size_limit=size_limit,
        sensitivity=sensitivity, control_density=control_density, max_faces=max_faces,
        ids=ids, max_passes=max_passes, criterion=criterion)
    seconds = time.perf_counter() - t0
    out = []
    for i, (V2, F2, origin) in enumerate(_per_mesh(mesh, n, voff, foff)):
        splits = int(mesh.splits_m[i])
        out.append((V2, F2, {
            "passes": int(passes[i]), "rounds": int(mesh.rounds_m[i]), "splits": splits,
            "faces": len(F2), "vertices": len(V2), "evaluations": int(evaluations[i]),
            "min_split_edge": float(mesh.min_split_m[i]) if splits else None,
            "truncated": bool(truncated[i]), "seconds": seconds, "origin": origin,
            "per_pass": per_pass[i]}))
    return out


def _split_passes(mesh: _Mesh, radiance_fn, n, foff, *, min_size, size_limit, sensitivity,
                  control_density, max_faces, ids, max_passes, criterion):
    """The passes of :func:`adaptive_subdivide_many` on ``mesh`` (in place, ``n`` meshes):
    evaluate the criterion on the faces new since the last pass, bisect those that ask.
    Returns, per mesh, ``passes``, ``evaluations``, ``truncated`` and ``per_pass``."""
    B = barycentric_lattice(control_density)
    fresh = np.ones(mesh.nf, bool)
    passes = np.zeros(n, np.int64)
    evaluations = np.zeros(n, np.int64)
    truncated = np.zeros(n, bool)
    per_pass = [[] for _ in range(n)]
    while fresh.any() and passes.max() < max_passes:
        fm = mesh.omesh[mesh.origin[: mesh.nf]]
        nf_m = np.bincount(fm, minlength=n)
        full = nf_m >= max_faces
        if full.any():  # those meshes stop here
            truncated |= full & (np.bincount(fm[fresh], minlength=n) > 0)
            fresh &= ~full[fm]
        cand, longest = _candidates(mesh, fresh, min_size)
        if not len(cand):
            break
        cm = fm[cand]
        pts, col = _control_colors(mesh, cand, cm, foff, B, radiance_fn, ids)
        evaluations += np.bincount(cm, minlength=n) * len(B)
        split, score, _, _ = split_decision(pts, col, min_size=min_size, size_limit=size_limit,
                                            sensitivity=sensitivity, longest=longest,
                                            criterion=criterion)
        if not split.any():
            break
        targets, trimmed = _within_budget(cand[split], cm[split], score[split],
                                          max_faces - nf_m)
        truncated |= trimmed
        want = np.zeros(mesh.nf, bool)
        want[targets] = True
        fresh = mesh.bisect(want)
        asked = np.bincount(fm[targets], minlength=n)
        nf_m = np.bincount(mesh.omesh[mesh.origin[: mesh.nf]], minlength=n)
        for i in np.flatnonzero(asked):
            passes[i] += 1
            per_pass[i].append((int(asked[i]), int(nf_m[i])))
    return passes, evaluations, truncated, per_pass


def _per_mesh(mesh: _Mesh, n, voff, foff):
    """``(V, F, origin)`` of each of the ``n`` meshes held in ``mesh`` (input vertices first,
    then the midpoints, faces in their order of creation, as on its own)."""
    V, F, origin = mesh.arrays()
    if n == 1:
        return [(V, F, origin)]
    fm = mesh.omesh[origin]
    vm = np.repeat(np.arange(n), np.diff(voff))
    vm = np.concatenate([vm, np.zeros(len(V) - len(vm), np.int64)])
    vm[F.ravel()] = np.repeat(fm, 3)
    forder = np.argsort(fm, kind="stable")
    vorder = np.argsort(vm, kind="stable")
    fcut = np.searchsorted(fm[forder], np.arange(n + 1))
    vcut = np.searchsorted(vm[vorder], np.arange(n + 1))
    local = np.empty(len(V), np.int64)
    local[vorder] = np.arange(len(V)) - vcut[vm[vorder]]
    out = []
    for i in range(n):
        fs, vs = forder[fcut[i]:fcut[i + 1]], vorder[vcut[i]:vcut[i + 1]]
        out.append((V[vs], local[F[fs]], origin[fs] - foff[i]))
    return out


def _check_adaptive(min_size, size_limit, sensitivity, ids) -> None:
    if not min_size > 0:
        raise ValueError(f"min_size must be > 0 (termination), got {min_size}")
    if size_limit < 0 or sensitivity < 0:
        raise ValueError("size_limit and sensitivity must be >= 0")
    if ids not in ("current", "original"):
        raise ValueError(f"ids must be 'current' or 'original', got {ids!r}")


def _candidates(mesh: _Mesh, fresh: np.ndarray, min_size: float):
    """The fresh faces that may still be split (longest edge >= ``min_size``), and that edge."""
    cand = np.flatnonzero(fresh)
    longest = _longest(mesh.V, mesh.F[cand])
    ok = longest >= min_size
    return cand[ok], longest[ok]


def _control_colors(mesh: _Mesh, cand, cm, foff, B: np.ndarray, radiance_fn, ids: str):
    """Control points (m, P, 3) of faces ``cand`` (of meshes ``cm``) and their colours
    (m, P, 3), one ``radiance_fn`` call for all (a one-channel colour is repeated to three)."""
    P = len(B)
    pts = lattice_points(mesh.V, mesh.F[cand], B)  # einsum("pk,mkc->mpc", B, V[F[cand]])
    if ids == "original":
        fid = mesh.origin[cand] - foff[cm]
    elif len(foff) == 2:
        fid = cand
    else:  # the rank of each face among the current faces of its mesh
        fm = mesh.omesh[mesh.origin[: mesh.nf]]
        order = np.argsort(fm, kind="stable")
        rank = np.empty(mesh.nf, np.int64)
        rank[order] = np.arange(mesh.nf) - np.searchsorted(fm[order], fm[order])
        fid = rank[cand]
    col = np.asarray(radiance_fn(pts.reshape(-1, 3), np.repeat(fid, P), np.repeat(cm, P)),
                     np.float64)
    col = col.reshape(len(cand), P, -1)
    if col.shape[2] == 1:
        col = np.repeat(col, 3, axis=2)
    return pts, col


def _within_budget(targets, tm, score, budget):
    """Per mesh (``tm``, budgets ``budget`` faces), trim ``targets`` to the best-scoring ones
    where splitting all would pass the budget; returns them and which meshes were trimmed."""
    over = np.flatnonzero(2 * np.bincount(tm, minlength=len(budget)) > budget)
    trimmed = np.zeros(len(budget), bool)
    if not len(over):
        return targets, trimmed
    trimmed[over] = True
    keep = ~np.isin(tm, over)
    for i in over:
        rows = np.flatnonzero(tm == i)
        keep[rows[np.argsort(-score[rows], kind="stable")[: max(budget[i] // 2, 1)]]] = True
    return targets[keep], trimmed


def uniform_subdivide(V, F, max_edge: float, max_faces: int = DEFAULT_MAX_FACES):
    """Conforming longest-edge bisection until every edge is ``<= max_edge``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int
    max_edge : float
        Largest allowed edge length (> 0).
    max_faces : int
        Safety cap.

    Returns
    -------
    V2 : (n2, 3) float64
    F2 : (m2, 3) int64
    stats : dict
        ``passes``, ``rounds``, ``splits``, ``faces``, ``vertices``, ``seconds``, ``origin``,
        ``truncated``.
    """
    if not max_edge > 0:
        raise ValueError(f"max_edge must be > 0, got {max_edge}")
    t0 = time.perf_counter()
    mesh = _Mesh(V, F)
    passes = 0
    truncated = False
    while True:
        want = _longest(mesh.V, mesh.F[: mesh.nf]) > max_edge
        if not want.any():
            break
        if mesh.nf >= max_faces:
            truncated = True
            break
        mesh.bisect(want)
        passes += 1
    V2, F2, origin = mesh.arrays()
    return V2, F2, {"passes": passes, "rounds": mesh.rounds, "splits": mesh.splits,
                    "faces": len(F2), "vertices": len(V2), "truncated": truncated,
                    "seconds": time.perf_counter() - t0, "origin": origin}


def weld_vertices(V, F, tol: float = 0.0):
    """Merge coincident vertices (within ``tol``, by grid rounding; exact equality for 0).

    Returns ``V2`` (n2, 3), ``F2`` (m, 3) and ``index`` (n,) the new index of every old vertex.
    Faces that become degenerate (two equal corners) are kept; drop them if needed.
    """
    V = np.asarray(V, np.float64)
    q = np.round(V / tol).astype(np.int64) if tol > 0 else V
    first, inv = unique_rows(q)
    return V[first], inv[np.asarray(F, np.int64)], inv


def mesh_edges(F):
    """Undirected edges of a triangle mesh and their face counts.

    Returns ``E`` (ne, 2) sorted vertex pairs and ``count`` (ne,) faces per edge.
    """
    F = np.asarray(F, np.int64)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e.sort(axis=1)
    E, count = np.unique(e, axis=0, return_counts=True)
    return E, count
