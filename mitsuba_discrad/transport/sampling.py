"""Sample points that every element shares: one scrambled Sobol' set per estimate.

The direct light (:mod:`..solve.direct`) and the specular links (:mod:`.specular`) estimate an
integral per element with the *same* points for every element, so that the estimate is one fixed
quadrature rule whose error varies smoothly from element to element instead of independent noise
per element (which the display would show as voxel-sized speckle and the adaptive subdivision
would chase).
"""

from __future__ import annotations

import warnings

import numpy as np


def sobol_pattern(m: int, dims: int, seed: int = 0) -> np.ndarray:
    """The first ``m`` points of a scrambled (Owen) Sobol' sequence in ``dims`` dimensions,
    (m, dims) float64 in [0, 1), below 1 in float32 too."""
    from scipy.stats import qmc

    sob = qmc.Sobol(dims, scramble=True, seed=seed)
    with warnings.catch_warnings():  # balance is best at powers of two; any m is allowed
        warnings.simplefilter("ignore", UserWarning)
        U = sob.random(m)
    return np.minimum(U, 1.0 - 2.0**-24)  # float32 must stay below 1
