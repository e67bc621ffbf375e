"""The final gather's ray count chosen from the solution (``discrad render --gather auto``).

:func:`auto_gather` takes the indirect share of the light the solution's surfaces reflect
(:func:`indirect_share`) and gives the rays the splitting rule asks for, capped.
"""

from __future__ import annotations

import numpy as np

#: the ``gather`` value that asks for :func:`auto_gather`
GATHER_AUTO = "auto"


def indirect_share(solution) -> float:
    """The indirect share ``s`` of the light the solution's surfaces reflect: ``1 - sum A
    lum(D) / sum A lum(L - E)`` over its elements (``D``: the shot direct light, caustics
    included; luminance, area-weighted); 1 where the direct light is not apart (``--direct
    discrete``, no ``D``)."""
    from ..solution.format import as_solution

    els = as_solution(solution).element_arrays()
    lum = np.array([0.2126, 0.7152, 0.0722])
    A = np.asarray(els["area"], np.float64)
    refl = float(A @ ((np.asarray(els["L"], np.float64) - els["E"]) @ lum))
    D = els.get("D")
    if D is None or not np.any(D) or refl <= 0:
        return 1.0
    return float(np.clip(1.0 - (A @ (np.asarray(D, np.float64) @ lum)) / refl, 0.0, 1.0))


def auto_gather(solution, n_max: int = 4) -> int:
    """Final-gather rays for a scene: ``round(n_max s / (1 - s))`` in ``1 .. n_max``, ``s`` the
    :func:`indirect_share` of its light.

    The splitting rule: per camera sample the gather's variance goes like the indirect light
    squared over the rays, the rest of the pixel's (the direct light, by emitter sampling) like
    the direct part squared, each ray costing about what the rest of the sample costs; the
    variance per unit time is least with rays in proportion to ``s / (1 - s)``, ``n_max`` where
    half the light is indirect.  Measured (benchmarks, 256x256, equal time): with four rays the
    Cornell box (``s`` = 0.50) and the room (0.65) gain over one (1.41x and 2.02x path + OIDN at
    128 spp, against 0.98x and 1.71x with one ray at 64 spp), where on glossy plates lit
    directly (0.10) four rays lost to path (0.84x at 128 spp) and one won (1.12x at 64 spp).
    """
    s = indirect_share(solution)
    x = n_max * s / max(1.0 - s, 1e-9)
    return int(min(max(round(x), 1), n_max))


def resolve_gather(gather, solution):
    """``gather`` as an int: :func:`auto_gather` of the solution for :data:`GATHER_AUTO`."""
    return auto_gather(solution) if gather == GATHER_AUTO else gather
