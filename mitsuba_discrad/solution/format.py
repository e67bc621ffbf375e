"""The solution: an in-memory :class:`Solution`, and its on-disk form, a directory.

Only this module knows the files.  A :class:`Solution` is what a solve produced (the manifest,
the element arrays, the display meshes); rendering binds it to a Mitsuba scene in memory
(:mod:`.binding`), and it is written to disk only when asked (:meth:`Solution.write`).

Writes are atomic: everything is written into a temporary sibling directory which then replaces
the target in one rename, so an interrupted solve leaves either the old solution or none, never
half of one.  Reading checks the format version, the files' SHA-256 and (when a scene is given)
the scene hash, and raises :class:`SolutionError` otherwise: a mismatched solution gives a clear
error, never a wrong picture.

``shapes/NNN-<id>.ply``: one display mesh per shape (Mitsuba's PLY: float positions, faces,
texture coordinates and vertex normals when the shape has them, and the float vertex attributes
:data:`ATTR_LIN`, :data:`ATTR_LIN_BACK`, :data:`ATTR_L` and, since the hybrid's ``direct=render``,
:data:`ATTR_LIN_IND`, :data:`ATTR_LIN_IND_BACK`).  A solution written before those two reads as it
did (its meshes' ``Lin_ind`` is None); only ``direct=render`` refuses it (solve again).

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
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..display.meshes import DisplayMesh
from ..errors import SolutionError
from ..files import jsonable

FORMAT = "mitsuba-discrad-solution"
VERSION = 1
MANIFEST = "solution.json"
ELEMENTS = "elements.npz"

# per-vertex attributes of a display mesh, in files and on bound Mitsuba meshes alike
ATTR_LIN = "vertex_Lin"  # cosine-weighted mean incident radiance (irradiance / pi), front side
ATTR_LIN_BACK = "vertex_LinBack"  # the same on the back side (zero for one-sided shapes)
ATTR_L = "vertex_color"  # outgoing radiance L (emission included), for viewers and exports
ATTR_LIN_IND = "vertex_LinInd"  # the indirect part of vertex_Lin (no emitters), front side
ATTR_LIN_IND_BACK = "vertex_LinIndBack"  # the same on the back side (zero for one-sided shapes)
ATTR_LIN_SPEC = "vertex_LinSpec"  # the part of vertex_LinInd through specular chains, front
ATTR_LIN_SPEC_BACK = "vertex_LinSpecBack"  # the same on the back side


@dataclass
class Solution:
    """A solved scene as the renderers need it, in memory.

    Attributes
    ----------
    manifest : dict
        What ``solution.json`` holds (``files`` only once written or read).
    meshes : list of DisplayMesh
        One display mesh per solved shape, in the shapes' order.
    elements : dict of str -> ndarray, or None
        The element arrays (``L``, ``p``, ``n``, ``area``, ...); read lazily from disk.
    path : Path or None
        The directory it was read from or last written to.
    """

    manifest: dict
    meshes: list = field(default_factory=list)
    elements: dict | None = None
    path: Path | None = None

    @classmethod
    def from_result(cls, result, meshes=None, mesh_params=None) -> Solution:
        """A solution of a :class:`~mitsuba_discrad.solve.pipeline.Result` and its display
        meshes (:func:`~mitsuba_discrad.display.meshes.display_meshes`); nothing is written."""
        els = result.elements
        summary = result.summary()
        elements = {
            "L": result.L.astype(np.float32), "p": els.p.astype(np.float32),
            "n": els.n.astype(np.float32), "area": els.area, "shape": els.shape,
            "side": els.side, "ijk": els.ijk.astype(np.int32), "rho": els.rho.astype(np.float32),
            "E": els.E.astype(np.float32),
            "D": (result.D if result.D is not None else np.zeros_like(result.L)
                  ).astype(np.float32),
            "origin": els.grid.origin, "h": np.array(els.grid.h), "dims": els.grid.dims}
        meshes = list(meshes or [])
        manifest = {
            "format": FORMAT, "version": VERSION, "scene": result.scene.source,
            "scene_hash": result.scene.hash(), "params": asdict(result.params),
            "statistics": {k: v for k, v in summary.items() if k not in ("shapes",)},
            "shape_ids": els.shape_ids, "shapes": summary["shapes"],
            "meshes": [{"id": m.id, "file": f"shapes/{i:03d}-{_safe(m.id)}.ply",
                        "vertices": int(len(m.V)), "faces": int(len(m.F)), "stats": m.stats}
                       for i, m in enumerate(meshes)],
            "mesh_params": asdict(mesh_params) if mesh_params is not None else None,
        }
        return cls(manifest, meshes, elements)

    @classmethod
    def read(cls, sol_dir, scene=None) -> Solution:
        """Read and check a solution directory (with ``scene``, a SceneModel, its hash too)."""
        d = Path(sol_dir)
        manifest = read_manifest(d, scene=scene)
        meshes = [read_ply(d / e["file"], e["id"], e.get("stats", {}))
                  for e in manifest.get("meshes", [])]
        return cls(manifest, meshes, None, d)

    def check_scene(self, scene) -> None:
        """Refuse a SceneModel that is not the solved one (scene hash)."""
        if self.manifest.get("scene_hash") != scene.hash():
            where = f"in {self.path} " if self.path is not None else ""
            raise SolutionError(f"the solution {where}was computed for another scene (or "
                                f"another version of it: {self.manifest.get('scene')}); solve "
                                f"this scene again")

    def mesh_by_id(self) -> dict:
        """``{shape id: DisplayMesh}``; a solution without meshes is an error."""
        out = {m.id: m for m in self.meshes}
        if not out:
            where = f"in {self.path} " if self.path is not None else ""
            raise SolutionError(f"the solution {where}has no display meshes (solve again with "
                                f"this version of mitsuba-discrad)")
        return out

    def element_arrays(self) -> dict:
        """The element arrays (read from disk on first use for a solution read from disk)."""
        if self.elements is None:
            with np.load(Path(self.path) / ELEMENTS) as z:
                self.elements = {k: z[k] for k in z.files}
        return self.elements

    def write(self, out_dir, extra_files: dict | None = None) -> Path:
        """Write the solution to ``out_dir`` atomically; returns the directory.

        ``extra_files`` maps file names to callables ``f(path)`` that write them.  Every file is
        hashed into the manifest.
        """
        els = self.element_arrays()
        out = Path(out_dir)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
        os.chmod(tmp, 0o755)
        try:
            _savez_fast(tmp / ELEMENTS, els)
            if self.meshes:
                (tmp / "shapes").mkdir()
            for m, entry in zip(self.meshes, self.manifest["meshes"], strict=True):
                write_ply(m, tmp / entry["file"])
            for name, writer in (extra_files or {}).items():
                writer(tmp / name)
            files = {p.relative_to(tmp).as_posix(): _sha256(p) for p in sorted(tmp.rglob("*"))
                     if p.is_file()}
            manifest = dict(self.manifest, files=files)
            with open(tmp / MANIFEST, "w") as f:
                json.dump(manifest, f, indent=1, default=jsonable)
            _swap_in(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        self.manifest, self.path = manifest, out
        return out


def _savez_fast(path, arrays: dict) -> None:
    """``np.savez_compressed(path, **arrays)`` at zlib level 1 instead of 6 (what numpy's
    ``_savez`` does, with ``compresslevel``): measured on the Cornell box's elements (27k,
    2.7 MB raw) 0.058 s -> 0.023 s, 661 kB -> 692 kB; ``np.load`` reads it the same."""
    import zipfile

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for key, value in arrays.items():
            with z.open(f"{key}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)


def as_solution(solution, scene=None) -> Solution:
    """A :class:`Solution` given either one or a solution directory (read and checked).

    With ``scene`` (a SceneModel) the scene hash is checked in both cases.
    """
    if isinstance(solution, Solution):
        if scene is not None:
            solution.check_scene(scene)
        return solution
    return Solution.read(solution, scene=scene)


def write(result, out_dir, meshes=None, mesh_params=None, extra_files: dict | None = None
          ) -> Path:
    """Write a :class:`~mitsuba_discrad.solve.pipeline.Result` (and its display meshes) to
    ``out_dir`` atomically: ``Solution.from_result(...).write(...)``."""
    return Solution.from_result(result, meshes, mesh_params).write(out_dir, extra_files)


def _swap_in(tmp: Path, out: Path) -> None:
    """Replace ``out`` by ``tmp`` in one rename (the old one kept aside until then)."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:60] or "shape"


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
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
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


def write_ply(mesh: DisplayMesh, path) -> None:
    """Mitsuba's PLY writer: float positions, faces, texture coordinates and normals (when the
    mesh has them) and the three vertex attributes."""
    mesh_shape(mesh).write_ply(str(path))


def read_ply(path, mesh_id: str, stats: dict | None = None) -> DisplayMesh:
    """A display mesh back from its PLY file (float64 positions of the stored float32)."""
    import mitsuba as mi

    try:
        # Mitsuba computes smooth vertex normals for a PLY without them: keep the file's own
        m = mi.load_dict({"type": "ply", "filename": str(path),
                          "face_normals": not _ply_has_normals(path)})
    except Exception as ex:  # noqa: BLE001  (Mitsuba raises RuntimeError with its own text)
        raise SolutionError(f"cannot read the display mesh {path}: {ex}") from None
    V = np.array(m.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
    F = np.array(m.faces_buffer(), dtype=np.int64).reshape(-1, 3)

    def attr(name, optional=False):
        if not m.has_attribute(name):
            if optional:
                return None
            raise SolutionError(f"the display mesh {path} has no {name} attribute")
        return np.array(m.attribute_buffer(name), dtype=np.float64).reshape(-1, 3)

    back = attr(ATTR_LIN_BACK)
    ind, ind_back = attr(ATTR_LIN_IND, True), attr(ATTR_LIN_IND_BACK, True)
    spec, spec_back = attr(ATTR_LIN_SPEC, True), attr(ATTR_LIN_SPEC_BACK, True)
    uv = (np.array(m.vertex_texcoords_buffer(), dtype=np.float64).reshape(-1, 2)
          if m.has_vertex_texcoords() else None)
    normals = (np.array(m.vertex_normals_buffer(), dtype=np.float64).reshape(-1, 3)
               if m.has_vertex_normals() else None)
    two_sided = bool(np.any(back))  # Lin_ind <= Lin: a zero back has a zero indirect part
    return DisplayMesh(mesh_id, V, F, attr(ATTR_L), attr(ATTR_LIN), dict(stats or {}),
                       back if two_sided else None, uv, normals, ind,
                       ind_back if two_sided else None, spec,
                       spec_back if two_sided else None)


def _ply_has_normals(path) -> bool:
    """Whether a PLY file's header declares vertex normals (``property ... nx``)."""
    try:
        with open(path, "rb") as f:
            header = f.read(4096).split(b"end_header")[0]
    except OSError:
        return False
    return any(line.split()[-1:] == [b"nx"] for line in header.splitlines()
               if line.startswith(b"property"))


def mesh_shape(mesh, bsdf=None, emitter=None):
    """A Mitsuba mesh of a display mesh, with its radiance attributes (:func:`radiance_attributes`).

    Parameters
    ----------
    mesh : DisplayMesh
        Positions ``V (n, 3)``, faces ``F (m, 3)``, ``L``, ``Lin`` (and ``Lin_back``, ``Lin_ind``,
        ``Lin_ind_back``) ``(n, 3)``,
        texture coordinates ``uv (n, 2)`` and shading ``normals (n, 3)`` when it has them.
    bsdf, emitter : Mitsuba objects, optional
        Attached to the mesh as they would be in a scene file.
    """
    import mitsuba as mi

    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    uv, normals = getattr(mesh, "uv", None), getattr(mesh, "normals", None)
    m = mi.Mesh(mesh.id, len(mesh.V), len(mesh.F), props, has_vertex_normals=normals is not None,
                has_vertex_texcoords=uv is not None)
    # the attributes are declared with a placeholder and set through the parameters: Mitsuba's
    # add_attribute takes ~1.4 s per million vertices with the full buffer, setting it ~1 ms
    attrs = radiance_attributes(mesh)
    for name, _ in attrs:
        m.add_attribute(name, 3, [0.0, 0.0, 0.0])
    p = mi.traverse(m)
    p["vertex_positions"] = mi.Float(np.asarray(mesh.V, np.float32).ravel())
    p["faces"] = mi.UInt32(np.asarray(mesh.F, np.uint32).ravel())
    if uv is not None:  # the BSDF's textures are then read at the true uv
        p["vertex_texcoords"] = mi.Float(np.asarray(uv, np.float32).ravel())
    if normals is not None:  # shading normals, as the scene's shape has them
        p["vertex_normals"] = mi.Float(np.asarray(normals, np.float32).ravel())
    for name, values in attrs:
        p[name] = mi.Float(np.asarray(values, np.float32).ravel())
    p.update()
    return m


def radiance_attributes(mesh) -> list:
    """``[(attribute name, (n, 3) values)]`` of a display mesh, as files and bound meshes carry
    them: ``Lin``, ``L``, ``Lin_back`` (zero for a one-sided shape) and, when the mesh has it,
    ``Lin_ind`` and ``Lin_ind_back`` (zero for a one-sided shape), ``Lin_spec`` and
    ``Lin_spec_back``."""
    back = mesh.Lin_back if mesh.Lin_back is not None else np.zeros_like(mesh.Lin)
    out = [(ATTR_LIN, mesh.Lin), (ATTR_L, mesh.L), (ATTR_LIN_BACK, back)]
    ind = getattr(mesh, "Lin_ind", None)
    if ind is not None:
        ind_back = getattr(mesh, "Lin_ind_back", None)
        out += [(ATTR_LIN_IND, ind),
                (ATTR_LIN_IND_BACK, ind_back if ind_back is not None else np.zeros_like(ind))]
    spec = getattr(mesh, "Lin_spec", None)
    if spec is not None:
        spec_back = getattr(mesh, "Lin_spec_back", None)
        out += [(ATTR_LIN_SPEC, spec),
                (ATTR_LIN_SPEC_BACK, spec_back if spec_back is not None else
                 np.zeros_like(spec))]
    return out
