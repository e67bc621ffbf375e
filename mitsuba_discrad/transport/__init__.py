"""Transport: who each surface element sees along each discrete direction, and with what weight.

Both methods produce the same object, a :class:`Transport`: a sparse matrix ``A`` (receiver x
source) with ``A[i, j] = sum_d dOmega_d * cos(theta_i,d) / pi`` over the directions ``d`` along
which element ``i`` sees element ``j`` (normalised per receiver so that each row plus its escaping
weight sums to one), and ``env[i]``, the weight of the directions along which ``i`` sees nothing
(they gather the environment).  The gathering step of the discretised radiosity equation is then
``L_in(i) = (A L)(i) + env(i) * L_env`` for a constant environment, and
``L_in(i) = (A L)(i) + env_L(i)`` in general, where ``env_L(i) = sum_d w_id Le(omega_d)`` (same
normalisation) gathers the environment's radiance in each escaping direction (an envmap, a sky).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

METHODS = ("lines", "sphere")


@dataclass
class Transport:
    """Sparse exchange weights between elements.

    Attributes
    ----------
    A : scipy.sparse.csr_matrix, (n, n) float64
        Gathering weights, row = receiver, column = source.
    env : (n,) float64
        Weight of the directions that leave the scene (gather the environment's radiance).
    method : str
        ``"lines"`` or ``"sphere"``.
    directions : int
        Number of discrete directions (full sphere).
    seconds : float
        Build time.
    stats : dict
        Method-specific counts (entries, lines, blocked, ...).
    """

    A: sp.csr_matrix
    env: np.ndarray
    method: str
    directions: int
    seconds: float = 0.0
    stats: dict = field(default_factory=dict)
    #: Optional receiver footprint (n, n), row-stochastic (:mod:`.footprint`): the gathered
    #: light is then ``F (A L)``.
    F: sp.csr_matrix | None = None
    #: Optional (n, 3) environment radiance gathered by the escaping directions,
    #: ``sum_d w_id Le(omega_d)`` (rows normalised like ``A`` and ``env``); built when the
    #: transport is given the environment (``env=`` of the builders).
    env_L: np.ndarray | None = None
    #: Optional extended form factors through specular chains (:mod:`.specular`): one (n, n)
    #: matrix per colour channel; the gathered light is then ``A L + S L`` (per channel), ``S``
    #: applied to what ``A`` is applied to (``L - E`` with first-shot direct light, whose
    #: emitters seen through specular chains are the caustic photons' part).
    S: tuple | None = None

    def gather(self, L: np.ndarray) -> np.ndarray:
        """Gathered radiance ``A L + S L`` (``F (A L + S L)`` with a footprint) for (n,) or
        (n, 3) ``L`` (an (n,) ``L`` takes the channels' mean of ``S``)."""
        x = self.A @ L
        if self.S is not None:
            if np.ndim(L) == 1:
                x = x + sum(S_c @ L for S_c in self.S) / 3.0
            else:
                x = x + np.stack([S_c @ L[:, c] for c, S_c in enumerate(self.S)], 1)
        return x if self.F is None else self.F @ x

    def gather_links(self, L: np.ndarray) -> np.ndarray:
        """The part of :meth:`gather` that comes through specular chains, ``S L`` (``F (S
        L)`` with a footprint), (n, 3) for (n, 3) ``L``; zero without links."""
        if self.S is None:
            return np.zeros((self.A.shape[0], 3))
        x = np.stack([S_c @ L[:, c] for c, S_c in enumerate(self.S)], 1)
        return x if self.F is None else self.F @ x

    @property
    def env_seen(self) -> np.ndarray:
        """Weight of the environment per receiver, (n,): ``env`` (``F env`` with a footprint)."""
        return self.env if self.F is None else self.F @ self.env

    def environment(self, L_env=None) -> np.ndarray:
        """Gathered environment radiance per receiver, (n, 3): ``env_L`` (``F env_L`` with a
        footprint) when the transport has it, plus ``env_seen * L_env`` for a constant
        radiance ``L_env`` (3,) (zero when omitted)."""
        n = self.A.shape[0]
        out = np.zeros((n, 3))
        if self.env_L is not None:
            out += self.env_L if self.F is None else self.F @ self.env_L
        if L_env is not None:
            out += self.env_seen[:, None] * np.asarray(L_env, dtype=np.float64)[None, :]
        return out

    @property
    def pairs(self) -> int:
        """Element-direction pairs per sweep: each element gathers along the ``D / 2``
        directions of its hemisphere (the work a sweep stands for; the coalesced matrix has
        fewer non-zeros, since neighbouring directions often meet the same source)."""
        return int(self.A.shape[0]) * int(self.directions) // 2

    def memory_bytes(self) -> int:
        F = 0 if self.F is None else self.F.data.nbytes + self.F.indices.nbytes + \
            self.F.indptr.nbytes
        envL = 0 if self.env_L is None else self.env_L.nbytes
        S = 0 if self.S is None else sum(M.data.nbytes + M.indices.nbytes + M.indptr.nbytes
                                         for M in self.S)
        return int(self.A.data.nbytes + self.A.indices.nbytes + self.A.indptr.nbytes
                   + self.env.nbytes + F + envL + S)


class PairAccumulator:
    """Sums gathered samples ``(receiver, source, weight)`` into a sparse matrix, batch by batch.

    ``src == -1`` marks a ray that left the scene (environment), ``src == -2`` one blocked by the
    back of a one-sided surface (it gathers nothing).  ``covered[i]`` sums all the weights of
    receiver ``i`` (hits, escapes and blocked rays): rows are divided by it at the end, so that
    every receiver's weights sum to one (energy is conserved exactly in a closed scene).
    ``env_L`` (n, 3) sums ``w * Le`` over the escaping samples given their environment radiance
    ``Le`` (``add(..., Le=)``); it stays None when no sample came with one.
    """

    def __init__(self, n: int):
        self.n = n
        self.A = sp.csr_matrix((n, n))
        self.env = np.zeros(n)
        self.env_L: np.ndarray | None = None
        self.covered = np.zeros(n)
        self._batch: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._size = 0
        self.samples = 0
        self.blocked = 0

    def add(self, recv: np.ndarray, src: np.ndarray, w: np.ndarray,
            Le: np.ndarray | None = None) -> None:
        """Add samples; ``Le`` (k, 3) or (3,): the environment's radiance in each sample's
        direction (only the escaping samples' values are used)."""
        self.samples += len(recv)
        self.blocked += int((src == -2).sum())
        esc = src == -1
        self.env += np.bincount(recv[esc], weights=w[esc], minlength=self.n)
        if Le is not None:
            Le = np.broadcast_to(np.asarray(Le, dtype=np.float64), (len(recv), 3))[esc]
            if self.env_L is None:
                self.env_L = np.zeros((self.n, 3))
            for c in range(3):
                self.env_L[:, c] += np.bincount(recv[esc], weights=w[esc] * Le[:, c],
                                                minlength=self.n)
        hit = src >= 0
        self._batch.append((recv[hit], src[hit], w[hit]))
        self._size += int(hit.sum())
        if self._size > 20_000_000:
            self.flush()

    def flush(self) -> None:
        if not self._batch:
            return
        r, s, w = (np.concatenate(x) for x in zip(*self._batch, strict=True))
        self._batch, self._size = [], 0
        part = sp.csr_matrix((w, (r, s)), shape=(self.n, self.n))
        part.sum_duplicates()
        self.A = self.A + part

    def finish(self, method: str, directions: int, seconds: float, stats: dict) -> Transport:
        self.flush()
        scale = np.where(self.covered > 0, 1.0 / np.maximum(self.covered, 1e-300), 0.0)
        A = sp.diags(scale) @ self.A
        A = sp.csr_matrix(A)
        A.sum_duplicates()
        A.sort_indices()
        stats = dict(stats, samples=self.samples, blocked=self.blocked, nnz=int(A.nnz),
                     uncovered=int((self.covered == 0).sum()))
        env_L = None if self.env_L is None else self.env_L * scale[:, None]
        return Transport(A, self.env * scale, method, directions, seconds, stats, env_L=env_L)
