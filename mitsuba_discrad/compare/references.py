"""Path-traced reference images, rendered in seeded passes and cached on disk.

A reference is Mitsuba's ``path`` integrator with unbounded depth (Russian roulette after depth
5, as Mitsuba does), rendered from the scene's first sensor (re-framed to the requested
resolution by :func:`mitsuba_discrad.render.make_sensor`) in ``passes`` independent passes with
seeds ``seed, seed + 1, ...``.  Their mean is the reference; the spread of the pass means gives a
per-pixel estimate of the variance *of that mean*, which :mod:`.metrics` uses to subtract the
reference's own noise from the errors measured against it.

Cache: ``$DISCRAD_CACHE/references`` (default ``$XDG_CACHE_HOME/mitsuba-discrad`` or
``~/.cache/mitsuba-discrad``), one ``<key>.exr`` (mean), ``<key>.var.exr`` (variance of the mean)
and ``<key>.json`` (metadata) per reference.  The key hashes the scene hash (geometry and
materials, :meth:`SceneModel.hash`), the camera (which the scene hash does not cover), spp, the
resolution, passes, seed, the Dr.Jit variant and Mitsuba's version; a second call with the same
key reads the files and renders nothing.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

#: renders done by :func:`reference_image` in this process (the tests check that a cached
#: reference renders nothing)
RENDER_COUNT = 0


def cache_dir() -> Path:
    """The cache root: ``$DISCRAD_CACHE``, else ``$XDG_CACHE_HOME/mitsuba-discrad``, else
    ``~/.cache/mitsuba-discrad``."""
    if os.environ.get("DISCRAD_CACHE"):
        return Path(os.environ["DISCRAD_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mitsuba-discrad"


def default_passes(spp: int, max_passes: int = 16) -> int:
    """The largest divisor of ``spp`` that is at most ``max_passes`` (so all passes are equal)."""
    return max(p for p in range(1, min(spp, max_passes) + 1) if spp % p == 0)


def camera_digest(mi_scene) -> str:
    """Hash of the first sensor's placement and field of view."""
    import mitsuba as mi

    sensors = mi_scene.sensors()
    if not sensors:
        return "no-sensor"
    s = sensors[0]
    params = mi.traverse(s)
    m = np.array(s.world_transform().matrix, dtype=np.float64).reshape(4, 4)
    fov = float(params["x_fov"][0]) if "x_fov" in params else 0.0
    return hashlib.sha256(np.round(m, 9).tobytes() + repr(round(fov, 9)).encode()).hexdigest()


def reference_key(scene_model, spp: int, res, passes: int, seed: int) -> str:
    """The cache key (hex) of a reference."""
    import mitsuba as mi

    parts = {"scene": scene_model.hash(), "camera": camera_digest(scene_model.mi_scene),
             "spp": int(spp), "res": [int(res[0]), int(res[1])], "passes": int(passes),
             "seed": int(seed), "variant": mi.variant(), "mitsuba": mi.__version__,
             "integrator": "path/max_depth=-1"}
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]


def _write_exr(img: np.ndarray, path: Path) -> None:
    import mitsuba as mi

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.exr")
    mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(str(tmp))
    os.replace(tmp, path)


def reference_image(scene_model, spp: int = 4096, res=(128, 128), *, passes: int | None = None,
                    seed: int = 0, cache: bool = True, progress=None) -> dict:
    """The path-traced reference of a scene, from the cache when it is there.

    Parameters
    ----------
    scene_model : SceneModel
        From :func:`mitsuba_discrad.load_scene`.
    spp : int
        Samples per pixel in all (split evenly over the passes).
    res : (int, int)
        Width and height.
    passes : int, optional
        Independent passes (default :func:`default_passes`); at least 2 for a variance estimate.
    seed : int
        Pass ``k`` uses seed ``seed + k``.
    cache : bool
        Read and write the cache (False: always render, write nothing).
    progress : callable, optional
        ``progress(done_passes, passes)`` after each pass.

    Returns
    -------
    dict
        ``image`` (h, w, 3) float32 mean, ``variance`` (h, w, 3) float32 variance of the mean,
        ``meta`` (spp, res, passes, seed, seconds, key, scene hash, variant), ``cached`` (bool),
        ``files`` (``exr``, ``var``, ``json`` in the cache; empty without cache).
    """
    global RENDER_COUNT
    import mitsuba as mi

    from ..render import images as R

    spp = int(spp)
    if spp < 1:
        from ..errors import DiscradError

        raise DiscradError(f"--spp must be >= 1, got {spp}")
    passes = int(passes or default_passes(spp))
    if spp % passes:
        from ..errors import DiscradError

        raise DiscradError(f"spp {spp} is not a multiple of passes {passes}")
    res = (int(res[0]), int(res[1]))
    key = reference_key(scene_model, spp, res, passes, seed)
    root = cache_dir() / "references"
    files = {"exr": root / f"{key}.exr", "var": root / f"{key}.var.exr",
             "json": root / f"{key}.json"}
    if cache and all(p.is_file() for p in files.values()):
        try:
            meta = json.loads(files["json"].read_text())
            img, var = R.read_exr(files["exr"]), R.read_exr(files["var"])
            if img.shape[:2] == (res[1], res[0]):
                if progress:
                    progress(passes, passes)
                return {"image": img, "variance": var, "meta": meta, "cached": True,
                        "files": {k: str(v) for k, v in files.items()}}
        except (OSError, ValueError, RuntimeError):
            pass  # unreadable cache entry: render again and overwrite it
    per = spp // passes
    sensor = R.make_sensor(scene_model.mi_scene, res, per, seed)
    integrator = R.integrator_dict("path")
    total = None
    total_sq = None
    seconds = 0.0
    for k in range(passes):
        img, s = R.render_image(scene_model.mi_scene, integrator, sensor, per, seed + k)
        RENDER_COUNT += 1
        seconds += s
        x = img.astype(np.float64)
        total = x if total is None else total + x
        total_sq = x * x if total_sq is None else total_sq + x * x
        if progress:
            progress(k + 1, passes)
    mean = total / passes
    if passes > 1:
        var = np.maximum(total_sq / passes - mean * mean, 0.0) * passes / (passes - 1) / passes
    else:
        var = np.zeros_like(mean)
    meta = {"scene": scene_model.source, "scene_hash": scene_model.hash(), "spp": spp,
            "res": list(res), "passes": passes, "seed": seed, "seconds": seconds,
            "samples_per_second": spp * res[0] * res[1] / max(seconds, 1e-9),
            "variant": mi.variant(), "mitsuba": mi.__version__, "key": key,
            "integrator": {"type": "path", "max_depth": -1}}
    out = {"image": mean.astype(np.float32), "variance": var.astype(np.float32), "meta": meta,
           "cached": False, "files": {}}
    if cache:
        root.mkdir(parents=True, exist_ok=True)
        _write_exr(out["image"], files["exr"])
        _write_exr(out["variance"], files["var"])
        tmp = files["json"].with_name(f".{key}.json.tmp-{os.getpid()}")
        tmp.write_text(json.dumps(meta, indent=1))
        os.replace(tmp, files["json"])
        out["files"] = {k: str(v) for k, v in files.items()}
    return out


def write_reference(ref: dict, out_exr) -> dict:
    """Write a reference to ``OUT.exr`` (mean), ``OUT.var.exr`` (variance of the mean) and
    ``OUT.png`` (tone-mapped); returns the paths."""
    from ..render import images as R

    out = Path(out_exr)
    files = R.write_images(ref["image"], out)
    files["var"] = str(out.with_name(out.stem + ".var.exr"))
    _write_exr(ref["variance"], Path(files["var"]))
    return files
