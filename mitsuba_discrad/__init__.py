"""mitsuba-discrad: discrete radiosity over voxels and discrete directions, for Mitsuba 3.

Importing the package chooses the Dr.Jit variant (see :mod:`mitsuba_discrad.runtime`) before
drjit loads, then registers the ``discrad`` integrators with Mitsuba.
"""

import os as _os
import sys as _sys

from .runtime import BackendError, init_backend

__version__ = "0.1.0"

try:
    backend = init_backend()
except BackendError as _ex:
    # the `discrad` command reports it as a user error: one line, exit code 2, no traceback
    if _os.path.basename(_sys.argv[0] if _sys.argv else "") == "discrad":
        print(f"error: {_ex}", file=_sys.stderr)
        raise SystemExit(2) from None
    raise

from . import integrators as _integrators  # noqa: E402,F401  (registers the plugins)
from .errors import DiscradError, SceneError, SolutionError, SolverError  # noqa: E402
from .scene.model import SceneModel, ShapeModel, load_scene  # noqa: E402

__all__ = [
    "BackendError", "DiscradError", "SceneError", "SolutionError", "SolverError",
    "SceneModel", "ShapeModel", "load_scene", "backend", "__version__",
]
