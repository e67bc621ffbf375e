r"""Jacobi and Gauss-Seidel sweeps of the discretised radiosity equation, as Dr.Jit kernels.

Solved in *outgoing radiance* (the unit convention of the whole package outside this docstring's
maths: Mitsuba shows radiance, ``B = pi L`` for a Lambertian surface):

.. math::  L_i = E_i + \rho_i \Big( \sum_j A_{ij} L_j + \mathrm{env}_i L_\mathrm{env} \Big)

(with a receiver footprint ``T.F``, :mod:`.transport.footprint`, ``A`` stands for ``F A`` and
``env`` for ``F env``; ``F A`` is never formed, each sweep applies ``A`` then ``F``; ``env_i
L_env`` stands for the environment's radiance gathered along ``i``'s escaping directions,
``Transport.env_L``, where the environment is not constant: an envmap, a sky; with extended
form factors through specular chains, :mod:`.transport.specular`, ``A L`` stands for
``A L + S L``, ``S`` colour-weighted)

with ``A`` and ``env`` from a :class:`~mitsuba_discrad.transport.Transport` (rows summing with
``env`` to one) and ``E`` the emitted radiance (the shot direct light ``D`` of :func:`solve`
aside).
The map is a contraction of rate ``max(rho)`` in the infinity norm, so the iteration converges
geometrically from ``L_0 = 0``; the number of sweeps grows like ``1 / (1 - rho)``.

* ``jacobi``: ``L_{k+1} = E + rho (A L_k + ...)``, two arrays.
* ``gauss-seidel``: one array updated in place, block by block in element order (elements are
  sorted by voxel, so blocks are compact regions of space); new values are used by the next block
  within the same sweep.  With one element per block this is the textbook Gauss-Seidel; blocks
  keep each update a data-parallel kernel.

Stopping: the max relative change between two sweeps (``max_i |L_{k+1} - L_k| / max(L_{k+1},
floor)``, the floor being 1e-6 of the largest radiance) falls below ``tol``, or ``max_iterations``.
It is computed on the host (float32, as on the device) from each sweep's read-back, which is
also the solution's: no device reduction, one wait per sweep.  Dr.Jit launches a sweep's kernels
asynchronously, so a profile that times the residual alone shows it waiting for the sweep.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, SolverError
from ..transport import Transport

SOLVERS = ("jacobi", "gauss-seidel")
DEFAULT_TOL = 1e-4
DEFAULT_MAX_ITERATIONS = 1000
GS_BLOCKS = 16


@dataclass
class Solve:
    """Result of :func:`solve`."""

    L: np.ndarray  # (n, 3) float64 outgoing radiance per element
    iterations: int
    residual: float
    residuals: list[float]
    seconds: float
    solver: str
    converged: bool
    sweep_seconds: list[float] = field(default_factory=list)


def check_inputs(rho: np.ndarray, E: np.ndarray) -> None:
    if not np.all(np.isfinite(rho)) or not np.all(np.isfinite(E)):
        raise SolverError("reflectance or emission contains NaN or inf")
    if rho.size and rho.max() >= 1.0:
        i = int(np.argmax(rho.max(1)))
        raise SolverError(f"reflectance must be < 1 for the iteration to converge; found "
                          f"{rho.max():.6g} (element {i}); lower it below 1")
    if rho.size and rho.min() < 0:
        raise SolverError(f"reflectance must be >= 0; found {rho.min():.6g}")
    if E.size and E.min() < 0:
        raise SolverError(f"emission must be >= 0; found {E.min():.6g}")


class _Kernel:
    """The transport matrix on the Dr.Jit device, and the gather of one sweep."""

    def __init__(self, T: Transport, rho: np.ndarray, E: np.ndarray, L_env: np.ndarray,
                 D: np.ndarray | None):
        import drjit as dr
        import mitsuba as mi

        self.dr, self.mi = dr, mi
        A = T.A.tocsr()
        F = T.F
        self.n = A.shape[0]
        self.indptr = A.indptr
        rows = np.repeat(np.arange(self.n, dtype=np.uint32), np.diff(A.indptr))
        self.rows = mi.UInt32(rows)
        self.cols = mi.UInt32(A.indices.astype(np.uint32))
        self.vals = mi.Float(A.data.astype(np.float32))
        self.rho = self._color(rho)
        if D is None:
            # pure gathering: L = E + rho (A L + env L_env), env L_env: T.environment
            self.E = self._color(E + rho * T.environment(L_env))
            self.Eg = None
        else:
            # first-shot direct light D (environment included): L = E + D + rho A (L - E)
            self.E = self._color(E + D)
            self.Eg = self._color(E)
        dr.eval(self.rows, self.cols, self.vals, self.rho, self.E, self.Eg)
        self.A = A
        self.F = None if F is None else F.tocsr()
        self._plans: dict = {}
        # extended form factors (colour weights, one sparsity pattern for the three channels)
        self.S = T.S
        self.s_all = None if T.S is None else self._links(np.arange(self.n))

    def _links(self, need: np.ndarray):
        """Device arrays ``(rows, cols, Color3f weights)`` of the rows ``need`` of ``S``, rows
        numbered ``0 .. len(need)`` (None when those rows have no link)."""
        mi = self.mi
        ip = self.S[0].indptr
        cnt = ip[need + 1] - ip[need]
        if cnt.sum() == 0:
            return None
        start = np.repeat(ip[need] - np.cumsum(cnt) + cnt, cnt)
        ent = start + np.arange(int(cnt.sum()))
        out = (mi.UInt32(np.repeat(np.arange(len(need)), cnt).astype(np.uint32)),
               mi.UInt32(self.S[0].indices[ent].astype(np.uint32)),
               mi.Color3f(*(mi.Float(S_c.data[ent].astype(np.float32)) for S_c in self.S)))
        self.dr.eval(*out)
        return out

    def _add_links(self, acc, L, links) -> None:
        """``acc += S L`` (``S (L - E)`` with first-shot direct light, as ``A``) over a row
        set given by :meth:`_links`."""
        if links is not None:
            rows, cols, vals = links
            self.dr.scatter_reduce(self.dr.ReduceOp.Add, acc, self._source(L, cols) * vals,
                                   rows)

    def _color(self, x: np.ndarray):
        x = np.ascontiguousarray(x, dtype=np.float32)
        return self.mi.Color3f(*(self.mi.Float(x[:, c]) for c in range(3)))

    def _plan(self, lo: int, hi: int):
        """Device arrays for ``F[lo:hi] (A L)``: the rows of ``A`` that ``F[lo:hi]`` reads."""
        if (lo, hi) in self._plans:
            return self._plans[(lo, hi)]
        dr, mi = self.dr, self.mi
        Fb = self.F[lo:hi]
        need = np.unique(Fb.indices)  # rows of A L the block averages
        local = np.full(self.n, -1, np.int64)
        local[need] = np.arange(len(need))
        if len(need) == self.n:  # every row (Jacobi): A's device arrays as they are
            a_part = (self.rows, self.cols, self.vals)
        else:
            ip = self.A.indptr
            cnt = ip[need + 1] - ip[need]
            start = np.repeat(ip[need] - np.cumsum(cnt) + cnt, cnt)
            ent = start + np.arange(int(cnt.sum()))
            a_part = (mi.UInt32(np.repeat(np.arange(len(need)), cnt).astype(np.uint32)),
                      mi.UInt32(self.A.indices[ent].astype(np.uint32)),
                      mi.Float(self.A.data[ent].astype(np.float32)))
        plan = (len(need), *a_part,
                mi.UInt32(np.repeat(np.arange(hi - lo), np.diff(Fb.indptr)).astype(np.uint32)),
                mi.UInt32(local[Fb.indices].astype(np.uint32)),
                mi.Float(Fb.data.astype(np.float32)))
        dr.eval(*plan[1:])
        links = None if self.S is None else (
            self.s_all if len(need) == self.n else self._links(need))
        plan = plan + (links,)
        self._plans[(lo, hi)] = plan
        return plan

    def _source(self, L, cols):
        src = self.dr.gather(self.mi.Color3f, L, cols)
        if self.Eg is not None:
            src = src - self.dr.gather(self.mi.Color3f, self.Eg, cols)
        return src

    def gather(self, L, lo: int = 0, hi: int | None = None):
        """``E + rho (A L)`` for rows ``lo:hi`` (all rows by default); ``E + rho (F A L)``
        with a receiver footprint ``F``."""
        dr, mi = self.dr, self.mi
        hi = self.n if hi is None else hi
        if self.F is not None:
            m, rows, cols, vals, frows, fcols, fvals, links = self._plan(lo, hi)
            ridx = dr.arange(mi.UInt32, lo, hi)
            E = dr.gather(mi.Color3f, self.E, ridx)
            rho = dr.gather(mi.Color3f, self.rho, ridx)
            AL = dr.zeros(mi.Color3f, m)
            if dr.width(cols):
                dr.scatter_reduce(dr.ReduceOp.Add, AL, self._source(L, cols) * vals, rows)
            self._add_links(AL, L, links)
            acc = dr.zeros(mi.Color3f, hi - lo)
            dr.scatter_reduce(dr.ReduceOp.Add, acc, dr.gather(mi.Color3f, AL, fcols) * fvals,
                              frows)
            return E + rho * acc
        a, b = int(self.indptr[lo]), int(self.indptr[hi])
        if lo == 0 and hi == self.n:
            rows, cols, vals = self.rows, self.cols, self.vals
            E, rho = self.E, self.rho
        else:
            sl = dr.arange(mi.UInt32, a, b)
            rows = dr.gather(mi.UInt32, self.rows, sl) - lo
            cols = dr.gather(mi.UInt32, self.cols, sl)
            vals = dr.gather(mi.Float, self.vals, sl)
            ridx = dr.arange(mi.UInt32, lo, hi)
            E = dr.gather(mi.Color3f, self.E, ridx)
            rho = dr.gather(mi.Color3f, self.rho, ridx)
        acc = dr.zeros(mi.Color3f, hi - lo)
        if b > a:
            dr.scatter_reduce(dr.ReduceOp.Add, acc, self._source(L, cols) * vals, rows)
        if self.S is not None:
            whole = lo == 0 and hi == self.n
            if not whole and (lo, hi) not in self._plans:
                self._plans[(lo, hi)] = self._links(np.arange(lo, hi))
            self._add_links(acc, L, self.s_all if whole else self._plans[(lo, hi)])
        return E + rho * acc


def _host(L) -> np.ndarray:
    """``L`` (Color3f) on the host, (3, n) float32: one readback per sweep (it waits for the
    sweep's kernels; Dr.Jit runs them asynchronously, so the time of a sweep shows up here)."""
    return np.stack([np.array(L.x), np.array(L.y), np.array(L.z)])


def _residual(L_new: np.ndarray, L: np.ndarray) -> tuple[float, float]:
    """Max relative change between two sweeps (host copies, :func:`_host`), and the largest
    radiance: ``max |L_new - L| / max(L_new, floor)``, ``floor = 1e-6 max L_new``, in float32
    (as the device computed it: bit-identical, without its two reductions and their waits)."""
    top = float(L_new.max()) if L_new.size else 0.0
    floor = np.float32(max(top * 1e-6, 1e-30))
    if not L_new.size:
        return 0.0, top
    rel = np.abs(L_new - L)
    rel /= np.maximum(L_new, floor)
    return float(rel.max()), top


def solve(T: Transport, rho: np.ndarray, E: np.ndarray, *, solver: str = "jacobi",
          tol: float = DEFAULT_TOL, max_iterations: int = DEFAULT_MAX_ITERATIONS,
          L_env=(0.0, 0.0, 0.0), D: np.ndarray | None = None, blocks: int = GS_BLOCKS,
          progress=None) -> Solve:
    """Iterate the discrete radiosity equation to convergence.

    Parameters
    ----------
    T : Transport
    rho : (n, 3) float
        Diffuse reflectance per element (each channel < 1).
    E : (n, 3) float
        Emitted (plus direct) radiance per element.
    solver : {"jacobi", "gauss-seidel"}
    tol : float
        Stop when the max relative change between sweeps falls below it.
    max_iterations : int
    L_env : (3,) float
        Radiance of a constant environment (gathered by rays that leave the scene), added to
        the transport's own ``env_L`` (an environment evaluated per direction) if it has one.
    D : (n, 3) float, optional
        First-shot direct reflected radiance (:mod:`.direct`); then emission is not gathered
        again (``L = E + D + rho A (L - E)``) and the environment (``L_env``, ``T.env_L``)
        is ignored (it is in ``D``).
    blocks : int
        Gauss-Seidel blocks.
    progress : callable(int, float), optional
        Called after every sweep with the iteration count and the residual.

    Raises
    ------
    SolverError
        Reflectance >= 1, NaN inputs, bad solver name, or divergence/NaN during the sweeps.
    """
    _check_options(solver, tol, max_iterations)
    check_inputs(rho, E)
    import drjit as dr
    import mitsuba as mi

    t0 = time.perf_counter()
    if D is not None:
        D = np.asarray(D, dtype=np.float64)
        if D.shape != E.shape or not np.all(np.isfinite(D)):
            raise SolverError("direct light D must be finite and shaped like E")
    K = _Kernel(T, rho, E, np.asarray(L_env, dtype=np.float64), D)
    n = K.n
    L = dr.zeros(mi.Color3f, n)
    L_host = np.zeros((3, n), np.float32)
    residuals: list[float] = []
    sweep_seconds: list[float] = []
    bounds = np.linspace(0, n, min(max(blocks, 1), max(n, 1)) + 1).astype(np.int64)
    converged = False
    it = 0
    for it in range(1, max_iterations + 1):
        ts = time.perf_counter()
        L_new = _jacobi_sweep(K, L) if solver == "jacobi" else _gauss_seidel_sweep(K, L, bounds)
        L_new_host = _host(L_new)
        r, mx = _residual(L_new_host, L_host)
        sweep_seconds.append(time.perf_counter() - ts)
        L, L_host = L_new, L_new_host
        if not (np.isfinite(r) and np.isfinite(mx)):
            raise SolverError(f"the iteration produced NaN/inf at sweep {it}; check the "
                              f"scene's reflectance and emission")
        residuals.append(r)
        if progress:
            progress(it, r)
        if it > 1 and r < tol:
            converged = True
            break
        if it > 20 and r > 10 * residuals[max(0, it - 11)] and r > 1.0:
            raise SolverError(f"the iteration diverges (relative change {r:.3g} at sweep {it})")
    L_np = np.ascontiguousarray(L_host.T, dtype=np.float64)
    if not np.all(np.isfinite(L_np)):
        raise SolverError("the solution contains NaN/inf")
    return Solve(L_np, it, residuals[-1], residuals, time.perf_counter() - t0, solver,
                 converged, sweep_seconds)


def _check_options(solver: str, tol: float, max_iterations: int) -> None:
    if solver not in SOLVERS:
        raise SolverError(f"unknown solver {solver!r}; allowed: {', '.join(SOLVERS)}")
    if tol <= 0:
        raise ParameterError("tol", tol, f"must be > 0, got {tol}")
    if max_iterations < 1:
        raise ParameterError("max_iterations", max_iterations,
                             f"must be >= 1, got {max_iterations}")


def _jacobi_sweep(K: _Kernel, L):
    """``E + rho (A L)`` from the previous sweep's ``L``, a new array."""
    import drjit as dr

    L_new = K.gather(L)
    dr.eval(L_new)
    return L_new


def _gauss_seidel_sweep(K: _Kernel, L, bounds: np.ndarray):
    """One Gauss-Seidel sweep: blocks ``bounds[i]:bounds[i+1]`` updated in order, each reading
    the values the blocks before it wrote; a copy of ``L``."""
    import drjit as dr
    import mitsuba as mi

    L_new = mi.Color3f(L)  # copy; blocks are written into it in place
    dr.make_opaque(L_new)
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if hi <= lo:
            continue
        part = K.gather(L_new, int(lo), int(hi))
        dr.scatter(L_new, part, dr.arange(mi.UInt32, int(lo), int(hi)))
        dr.eval(L_new)
    return L_new
