"""Compiled conforming longest-edge bisection (the rounds of :meth:`.subdivide._Mesh.bisect`).

The mesh keeps an edge table that the bisection updates in place instead of rebuilding it every
round: each undirected edge ``e`` has its sorted end points ``(lo[e], hi[e])``, its squared length
``len2[e]`` and a ring of the face sides on it (side ``s = 3 f + j`` joins corners ``j`` and
``j + 1`` of face ``f``; ``se[s]`` its edge, ``nxt[s]`` the next side of the ring, ``head[e]`` one
of them; a ring holds any number of sides, so non-manifold edges are fine), and each face the side
``best[f]`` of its longest edge (largest ``(len2, lo, hi)``, a strict total order; the first side
among equals).  A round (:func:`bisect_rounds`) then touches only the faces that ask for a split
and their propagation paths:

1. the closure: from every face still asking, mark its longest edge and every face on that edge,
   and so on (a breadth-first walk over the rings);
2. the marked edges that are the longest edge of every face on them (*terminal*) are bisected,
   all at once: new vertices numbered in ``(lo, hi)`` order of their edges, at ``0.5 (V[lo] +
   V[hi])``; the faces on them split in increasing face order, face ``f = (a, b, c)`` (``a b``
   its longest side) into ``(a, m, c)`` in place and ``(m, b, c)`` appended;
3. the rings are updated locally: the two halves and each face's new interior edge get fresh
   rings, the sides ``b c`` and ``c a`` move to their new side numbers.

This is what the vectorised rounds it replaces computed (one ``np.unique`` edge table of the whole
mesh per round, the closure by repeated passes over every face), vertex for vertex and face for
face (``tests/test_subdivide.py`` compares the two on meshes with non-manifold edges); squared
lengths are summed ``(d0^2 + d2^2) + d1^2``, as numpy's ``einsum("ij,ij->i")`` sums them on this
build (:func:`.mesh_kernels.longest_edges`).  A round costs the faces it marks, not the whole
mesh: a 100k-face sphere split to 300k faces in 122 rounds took 24-25 s in the numpy rounds,
0.7-0.9 s with these (the whole :func:`.subdivide.adaptive_subdivide`, 2 shared cores).  Compiled
on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(nogil=True, cache=True)
def _len2(V, i, j):
    d0, d1, d2 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    return (d0 * d0 + d2 * d2) + d1 * d1


@njit(nogil=True, cache=True)
def _best_side(f, se, lo, hi, len2):
    """The side of face ``f`` with the largest ``(len2, lo, hi)`` (the first among equals)."""
    b = 0
    eb = se[3 * f]
    for j in (1, 2):
        e = se[3 * f + j]
        if len2[e] > len2[eb] or (len2[e] == len2[eb] and (
                lo[e] > lo[eb] or (lo[e] == lo[eb] and hi[e] > hi[eb]))):
            b, eb = j, e
    return b


@njit(nogil=True, cache=True)
def _insert(s, e, se, nxt, head):
    """Put side ``s`` on the ring of edge ``e``."""
    se[s] = e
    if head[e] < 0:
        head[e] = s
        nxt[s] = s
    else:
        nxt[s] = nxt[head[e]]
        nxt[head[e]] = s


@njit(nogil=True, cache=True)
def _relabel(old, new, se, nxt, head):
    """Side ``old`` of a ring becomes side ``new`` (same edge, same place)."""
    if old == new:
        return
    e = se[old]
    n_old = nxt[old]
    if n_old == old:
        nxt[new] = new
    else:
        p = n_old
        while nxt[p] != old:
            p = nxt[p]
        nxt[p] = new
        nxt[new] = n_old
    if head[e] == old:
        head[e] = new
    se[new] = e


@njit(nogil=True, cache=True)
def _new_edge(e, a, b, V, lo, hi, len2, head):
    lo[e], hi[e] = min(a, b), max(a, b)
    len2[e] = _len2(V, lo[e], hi[e])
    head[e] = -1


@njit(nogil=True, cache=True)
def _closure(W, nw, se, nxt, best, fmark, emark, queue, elist):
    """Mark the faces asking (``W[:nw]``), their longest edges and every face on a marked edge,
    until closed; returns the number of marked edges (listed in ``elist``) and of marked faces
    (listed in ``queue``)."""
    nq = 0
    for i in range(nw):
        f = W[i]
        if not fmark[f]:
            fmark[f] = True
            queue[nq] = f
            nq += 1
    ne_m = 0
    i = 0
    while i < nq:
        f = queue[i]
        i += 1
        e = se[3 * f + best[f]]
        if emark[e]:
            continue
        emark[e] = True
        elist[ne_m] = e
        ne_m += 1
        s = nxt[3 * f + best[f]]
        while True:
            g = s // 3
            if not fmark[g]:
                fmark[g] = True
                queue[nq] = g
                nq += 1
            if s == 3 * f + best[f]:
                break
            s = nxt[s]
    return ne_m, nq


@njit(nogil=True, cache=True)
def bisect_rounds(V, F, origin, se, nxt, best, lo, hi, len2, head, counts, want, fresh, omesh,
                  rounds_m, splits_m, min_split_m):
    """Bisection rounds until no face asks (``want``), in place (see the module docstring).

    ``counts = [nv, nf, ne]`` (updated); ``V, F, origin`` (vertex and face capacity),
    ``se, nxt`` (3 x face capacity), ``best`` (face capacity) and ``lo, hi, len2, head`` (edge
    capacity) the mesh and its edge table; ``fresh`` is set for every face split or created;
    ``omesh[origin[f]]`` is the mesh of face ``f`` (several meshes in one: per mesh, the rounds
    it took part in, its bisected edges and the shortest of them are counted in ``rounds_m``,
    ``splits_m``, ``min_split_m``).  Returns 0 when done, 1 when the next round needs more
    room (nothing of it done: grow the arrays and call again).
    """
    nv, nf, ne = counts[0], counts[1], counts[2]
    capv, capf, cape = V.shape[0], F.shape[0], lo.shape[0]
    W = np.empty(nf, np.int64)
    nw = 0
    for f in range(nf):
        if want[f]:
            W[nw] = f
            nw += 1
    fmark = np.zeros(capf, np.bool_)
    emark = np.zeros(cape, np.bool_)
    queue = np.empty(capf, np.int64)
    elist = np.empty(cape, np.int64)
    seen = np.full(len(rounds_m), -1, np.int64)
    n_round = 0
    while nw > 0:
        ne_m, nq = _closure(W, nw, se, nxt, best, fmark, emark, queue, elist)
        # the terminal ones among the marked edges, and the faces on them
        split = np.empty(ne_m, np.int64)
        n_split = 0
        n_faces = 0
        for i in range(ne_m):
            e = elist[i]
            s = head[e]
            ok = True
            k = 0
            while True:
                if best[s // 3] != s % 3:
                    ok = False
                    break
                k += 1
                s = nxt[s]
                if s == head[e]:
                    break
            if ok:
                split[n_split] = e
                n_split += 1
                n_faces += k
        for i in range(nq):
            fmark[queue[i]] = False
        for i in range(ne_m):
            emark[elist[i]] = False
        if n_split == 0:  # cannot happen with a strict order: a path ends at a terminal edge
            break
        if nv + n_split > capv or nf + n_faces > capf or ne + n_split + n_faces > cape:
            counts[0], counts[1], counts[2] = nv, nf, ne
            return 1
        for i in range(nw):
            m = omesh[origin[W[i]]]
            if seen[m] != n_round:
                seen[m] = n_round
                rounds_m[m] += 1
        n_round += 1
        split = split[:n_split]
        order = np.argsort(lo[split] * np.int64(capv) + hi[split])
        vid = np.empty(n_split, np.int64)
        faces = np.empty(n_faces, np.int64)
        fe = np.empty(n_faces, np.int64)  # the split-edge rank of each face
        k = 0
        for r in range(n_split):
            e = split[order[r]]
            vid[r] = nv + r
            for c in range(3):
                V[nv + r, c] = 0.5 * (V[lo[e], c] + V[hi[e], c])
            m = omesh[origin[head[e] // 3]]
            splits_m[m] += 1
            min_split_m[m] = min(min_split_m[m], np.sqrt(len2[e]))
            s = head[e]
            while True:
                faces[k] = s // 3
                fe[k] = r
                k += 1
                s = nxt[s]
                if s == head[e]:
                    break
        fo = np.argsort(faces)
        faces, fe = faces[fo], fe[fo]
        # move the sides b c and c a of every split face to their new numbers
        for i in range(n_faces):
            f, g = faces[i], nf + i
            j = best[f]
            _relabel(3 * f + (j + 1) % 3, 3 * g + 1, se, nxt, head)
            _relabel(3 * f + (j + 2) % 3, 3 * f + 2, se, nxt, head)
        # the halves (edge e keeps (lo, m), a new one takes (m, hi)) and the faces
        half = np.empty(n_split, np.int64)
        for r in range(n_split):
            e = split[order[r]]
            half[r] = ne
            _new_edge(ne, hi[e], vid[r], V, lo, hi, len2, head)
            ne += 1
            _new_edge(e, lo[e], vid[r], V, lo, hi, len2, head)
        for i in range(n_faces):
            f, g, r = faces[i], nf + i, fe[i]
            j = best[f]
            e = split[order[r]]
            a, b, c, mid = F[f, j], F[f, (j + 1) % 3], F[f, (j + 2) % 3], vid[r]
            F[f, 0], F[f, 1], F[f, 2] = a, mid, c
            F[g, 0], F[g, 1], F[g, 2] = mid, b, c
            origin[g] = origin[f]
            if a == lo[e]:
                _insert(3 * f, e, se, nxt, head)
                _insert(3 * g, half[r], se, nxt, head)
            else:
                _insert(3 * f, half[r], se, nxt, head)
                _insert(3 * g, e, se, nxt, head)
            _new_edge(ne, mid, c, V, lo, hi, len2, head)
            _insert(3 * f + 1, ne, se, nxt, head)
            _insert(3 * g + 2, ne, se, nxt, head)
            ne += 1
            want[f] = False
            want[g] = False
            fresh[f] = True
            fresh[g] = True
        for i in range(n_faces):
            best[faces[i]] = _best_side(faces[i], se, lo, hi, len2)
            best[nf + i] = _best_side(nf + i, se, lo, hi, len2)
        nv += n_split
        nf += n_faces
        k = 0
        for i in range(nw):
            if want[W[i]]:
                W[k] = W[i]
                k += 1
        nw = k
    counts[0], counts[1], counts[2] = nv, nf, ne
    return 0


@njit(nogil=True, cache=True)
def _all_best(nf, se, lo, hi, len2, best):
    for f in range(nf):
        best[f] = _best_side(f, se, lo, hi, len2)


def _grown(a, n, fill=None):
    """``a`` with room for ``n`` rows (at least doubled), its contents kept."""
    if n <= len(a):
        return a
    out = np.empty((max(n, 2 * len(a)),) + a.shape[1:], a.dtype)
    if fill is not None:
        out[len(a):] = fill
    out[: len(a)] = a
    return out


class BisectMesh:
    """Growable triangle mesh with its edge table (module docstring), per-face origin (index of
    the input face it descends from) and per-mesh counters (several disjoint meshes may be held
    as one: ``omesh[origin]`` is each face's mesh).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int
    omesh : (m,) int, optional
        Mesh of each input face (default: all in mesh 0).
    """

    def __init__(self, V, F, omesh=None):
        self.V = np.array(V, np.float64).reshape(-1, 3)
        self.F = np.array(F, np.int64).reshape(-1, 3)
        self.nv, self.nf = len(self.V), len(self.F)
        self.origin = np.arange(self.nf, dtype=np.int64)
        self.omesh = (np.zeros(self.nf, np.int64) if omesh is None
                      else np.ascontiguousarray(omesh, np.int64))
        k = int(self.omesh.max()) + 1 if len(self.omesh) else 1
        self.rounds_m = np.zeros(k, np.int64)
        self.splits_m = np.zeros(k, np.int64)
        self.min_split_m = np.full(k, np.inf)
        self._edge_table()

    def _edge_table(self):
        F = self.F
        a, b = F, np.roll(F, -1, axis=1)
        lo, hi = np.minimum(a, b).ravel(), np.maximum(a, b).ravel()
        _, first, inv = np.unique(lo * np.int64(max(self.nv, 1)) + hi, return_index=True,
                                  return_inverse=True)
        self.ne = len(first)
        self.lo, self.hi = lo[first].copy(), hi[first].copy()
        d = self.V[self.hi] - self.V[self.lo]
        self.len2 = np.einsum("ij,ij->i", d, d)
        self.se = inv.ravel().astype(np.int64)
        # the rings: the sides of each edge in side order, the last pointing to the first
        order = np.argsort(self.se, kind="stable")
        self.nxt = np.empty(len(order), np.int64)
        self.nxt[order[:-1]] = order[1:]
        last = np.ones(len(order), bool)
        last[:-1] = self.se[order[1:]] != self.se[order[:-1]]
        self.head = np.empty(self.ne, np.int64)
        self.head[self.se[order[::-1]]] = order[::-1]  # the last write wins: the first side
        self.nxt[order[last]] = self.head[self.se[order[last]]]
        self.best = np.empty(self.nf, np.int64)
        _all_best(self.nf, self.se, self.lo, self.hi, self.len2, self.best)

    @property
    def rounds(self) -> int:
        return int(self.rounds_m.sum())

    @property
    def splits(self) -> int:
        return int(self.splits_m.sum())

    @property
    def min_split_edge(self) -> float:
        return float(self.min_split_m.min())

    def bisect(self, want: np.ndarray) -> np.ndarray:
        """Bisect every face with ``want`` once (with the LEPP closure); returns the fresh faces.

        ``want`` (nf,) bool.  Returns a bool mask over the faces after the call: faces created or
        changed (both children of every bisected face).
        """
        w = np.zeros(len(self.F), bool)
        w[: self.nf] = want
        fresh = np.zeros(len(self.F), bool)
        counts = np.array([self.nv, self.nf, self.ne], np.int64)
        while bisect_rounds(self.V, self.F, self.origin, self.se, self.nxt, self.best,
                            self.lo, self.hi, self.len2, self.head, counts, w, fresh,
                            self.omesh, self.rounds_m, self.splits_m, self.min_split_m):
            # a round adds n faces, at most n vertices and 2 n edges: room for as many faces
            # again gives room for the rest
            nv, nf, ne = (int(c) for c in counts)
            self.F, self.origin, self.best = (_grown(x, 2 * nf + 16) for x in
                                              (self.F, self.origin, self.best))
            more = len(self.F) - nf
            self.V = _grown(self.V, nv + more)
            w, fresh = _grown(w, len(self.F), False), _grown(fresh, len(self.F), False)
            self.se, self.nxt = _grown(self.se, 3 * len(self.F)), _grown(self.nxt, 3 * len(self.F))
            self.lo, self.hi, self.len2, self.head = (_grown(x, ne + 2 * more) for x in
                                                      (self.lo, self.hi, self.len2, self.head))
        self.nv, self.nf, self.ne = (int(c) for c in counts)
        return fresh[: self.nf].copy()

    def arrays(self):
        return self.V[: self.nv].copy(), self.F[: self.nf].copy(), self.origin[: self.nf].copy()
