"""The on-disk solution: a directory with ``solution.json`` (manifest) and ``elements.npz``.

Only this module knows the format.  Writes are atomic: everything is written into a temporary
sibling directory which then replaces the target in one rename, so an interrupted solve leaves
either the old solution or none, never half of one.  Reading checks the format version, the
files' SHA-256 and (when a scene is given) the scene hash, and raises :class:`SolutionError`
otherwise: a mismatched solution gives a clear error, never a wrong picture.

``shapes/NNN-<id>.ply``: one display mesh per shape (Mitsuba's PLY: float positions, faces,
``vertex_Lin`` and ``vertex_color``; see :mod:`.binding`).

``solution.json``::

    {"format": "mitsuba-discrad-solution", "version": 1, "scene_hash": "...", "scene": "...",
     "params": {...}, "statistics": {...}, "shapes": [{"id", "area", "mean_radiance"}],
     "meshes": [{"id", "file", "vertices", "faces", "stats"}], "mesh_params": {...},
     "files": {"elements.npz": "<sha256>", "shapes/000-floor.ply": "<sha256>", ...}}
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import SolutionError

FORMAT = "mitsuba-discrad-solution"
VERSION = 1
MANIFEST = "solution.json"
ELEMENTS = "elements.npz"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write(result, out_dir, meshes=None, mesh_params=None, extra_files: dict | None = None
          ) -> Path:
    """Write a :class:`~mitsuba_discrad.pipeline.Result` to ``out_dir`` atomically.

    ``meshes`` are the display meshes (:func:`.display.display_meshes`), written as
    ``shapes/<id>.ply``; ``extra_files`` maps file names to callables ``f(path)`` that write them.
    Every file is hashed into the manifest.
    """
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    os.chmod(tmp, 0o755)
    try:
        els = result.elements
        np.savez_compressed(
            tmp / ELEMENTS, L=result.L.astype(np.float32), p=els.p.astype(np.float32),
            n=els.n.astype(np.float32), area=els.area, shape=els.shape, side=els.side,
            ijk=els.ijk.astype(np.int32), rho=els.rho.astype(np.float32),
            E=els.E.astype(np.float32),
            D=(result.D if result.D is not None else np.zeros_like(result.L)).astype(np.float32),
            origin=els.grid.origin, h=np.array(els.grid.h), dims=els.grid.dims)
        mesh_entries = []
        if meshes:
            from ..display.meshes import write_ply

            (tmp / "shapes").mkdir()
            for i, m in enumerate(meshes):
                name = f"shapes/{i:03d}-{_safe(m.id)}.ply"
                write_ply(m, tmp / name)
                mesh_entries.append({"id": m.id, "file": name, "vertices": int(len(m.V)),
                                     "faces": int(len(m.F)), "stats": m.stats})
        for name, writer in (extra_files or {}).items():
            writer(tmp / name)
        files = {p.relative_to(tmp).as_posix(): _sha256(p) for p in sorted(tmp.rglob("*"))
                 if p.is_file()}
        summary = result.summary()
        manifest = {
            "format": FORMAT, "version": VERSION, "scene": result.scene.source,
            "scene_hash": result.scene.hash(), "params": asdict(result.params),
            "statistics": {k: v for k, v in summary.items() if k not in ("shapes",)},
            "shape_ids": els.shape_ids, "shapes": summary["shapes"], "meshes": mesh_entries,
            "mesh_params": asdict(mesh_params) if mesh_params is not None else None,
            "files": files,
        }
        with open(tmp / MANIFEST, "w") as f:
            json.dump(manifest, f, indent=1, default=jsonable)
        # swap in one rename (keeping the old one aside until the new one is in place)
        old = None
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:60] or "shape"


def jsonable(x):
    """``json.dumps(default=...)`` for numpy scalars and arrays (anything else: its str)."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def read_manifest(sol_dir, scene=None, check_files: bool = True) -> dict:
    """Load and check ``solution.json``; with ``scene`` (a SceneModel) also the scene hash."""
    d = Path(sol_dir)
    mpath = d / MANIFEST
    if not mpath.is_file():
        raise SolutionError(f"not a solution directory (no {MANIFEST}): {d}")
    try:
        manifest = json.loads(mpath.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as ex:
        raise SolutionError(f"corrupt {mpath}: {ex}") from None
    if manifest.get("format") != FORMAT:
        raise SolutionError(f"{mpath} is not a mitsuba-discrad solution")
    if manifest.get("version") != VERSION:
        raise SolutionError(f"{mpath} has format version {manifest.get('version')}; this "
                            f"mitsuba-discrad reads version {VERSION}: solve again")
    if check_files:
        for name, digest in manifest.get("files", {}).items():
            p = d / name
            if not p.is_file():
                raise SolutionError(f"solution file missing: {p}")
            if _sha256(p) != digest:
                raise SolutionError(f"solution file corrupt (checksum mismatch): {p}")
    if scene is not None and manifest.get("scene_hash") != scene.hash():
        raise SolutionError(f"the solution in {d} was computed for another scene (or another "
                            f"version of it: {manifest.get('scene')}); solve this scene again")
    return manifest


def read_elements(sol_dir) -> dict:
    """The element arrays of a checked solution (``L``, ``p``, ``n``, ``area``, ...)."""
    read_manifest(sol_dir)
    with np.load(Path(sol_dir) / ELEMENTS) as z:
        return {k: z[k] for k in z.files}
