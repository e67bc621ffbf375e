"""Writing result files safely: JSON and EXR written whole or not at all.

Every writer goes through a temporary sibling file that replaces the target in one rename, so an
interrupted run leaves the old file or none, never half of one.  One implementation for the whole
package (solution manifests have their own directory-level swap in :mod:`.solution.format`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def jsonable(x):
    """``json.dumps(default=...)`` for numpy scalars and arrays (anything else: its str)."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _tmp_name(path: Path) -> Path:
    # the suffix is kept last: Mitsuba's Bitmap.write picks the format from it
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def write_json(obj, path, indent: int | None = 1) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (numpy values allowed); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    try:
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=indent, default=jsonable)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_exr(img: np.ndarray, path, half: bool = False) -> Path:
    """Write a linear image ``(h, w, c)`` as OpenEXR atomically (``half``: 16-bit floats).

    Parameters
    ----------
    img : (h, w, c) array
        Linear radiance (or any float data: variances, AOVs).
    path : str or Path
        Target ``.exr`` file.
    half : bool
        Store 16-bit floats (a third of the size; ~3 significant digits, enough for pictures).
    """
    import mitsuba as mi

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    bmp = mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32))
    if half:
        bmp = bmp.convert(component_format=mi.Struct.Type.Float16)
    tmp = _tmp_name(path)
    try:
        bmp.write(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_exr(path) -> np.ndarray:
    """The first three channels of an EXR file, ``(h, w, 3) float32``."""
    import mitsuba as mi

    return np.array(mi.Bitmap(str(path)), dtype=np.float32)[..., :3]
