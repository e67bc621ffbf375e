"""``discrad export``: one vertex-coloured file of a solution, for any mesh viewer.

All display meshes of a solution are merged into one mesh.  Vertex colours are the outgoing
radiance tone-mapped to 8-bit sRGB (``exposure`` times radiance, clamped; by default the exposure
maps the 95th percentile of the luminance of non-emitting surfaces to 0.8); the linear radiance is
kept in extra float attributes (PLY: ``radiance_r/g/b``; glTF: ``_RADIANCE``, a custom vertex
attribute as the glTF spec allows for application data).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParameterError

FORMATS = ("ply", "gltf")


def merged_mesh(solution):
    """Concatenate the solution's display meshes (a :class:`~..solution.format.Solution` or a
    solution directory): ``V (n, 3)``, ``F (m, 3)``, ``L (n, 3)``, ``emitting (n,) bool``."""
    from ..solution.format import as_solution

    sol = as_solution(solution)
    emitting = set(sol.manifest.get("statistics", {}).get("emitter_ids", []))
    Vs, Fs, Ls, Es = [], [], [], []
    offset = 0
    for sid, m in sol.mesh_by_id().items():
        V = np.asarray(m.V, np.float32).astype(np.float64)
        Vs.append(V)
        Fs.append(np.asarray(m.F, np.int64) + offset)
        Ls.append(np.asarray(m.L, np.float32).astype(np.float64))
        Es.append(np.full(len(V), sid in emitting))
        offset += len(V)
    return np.concatenate(Vs), np.concatenate(Fs), np.concatenate(Ls), np.concatenate(Es)


def auto_exposure(L: np.ndarray, emitting: np.ndarray) -> float:
    lum = (L[~emitting] if (~emitting).any() else L) @ np.array([0.2126, 0.7152, 0.0722])
    p = float(np.percentile(lum, 95)) if len(lum) else 1.0
    return 0.8 / p if p > 0 else 1.0


def export(sol_dir, out, fmt: str = "ply", exposure: float | None = None) -> dict:
    """Write the merged, vertex-coloured mesh; returns a summary."""
    import trimesh

    from .images import tonemap

    if fmt not in FORMATS:
        raise ParameterError("fmt", fmt, f"{fmt!r} is not allowed; allowed: {', '.join(FORMATS)}")
    V, F, L, emitting = merged_mesh(sol_dir)
    exposure = auto_exposure(L, emitting) if exposure is None else float(exposure)
    rgb = tonemap(L[None].astype(np.float32), exposure)[0]
    colors = np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)
    mesh = trimesh.Trimesh(vertices=V, faces=F, process=False)
    mesh.visual.vertex_colors = colors
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "ply":
        for c, name in enumerate("rgb"):
            mesh.vertex_attributes[f"radiance_{name}"] = L[:, c].astype(np.float32)
        out.write_bytes(trimesh.exchange.ply.export_ply(mesh, include_attributes=True))
    else:
        mesh.vertex_attributes["_RADIANCE"] = L.astype(np.float32)
        data = trimesh.exchange.gltf.export_glb(trimesh.Scene(mesh), include_normals=False)
        out.write_bytes(data)
    return {"file": str(out), "format": fmt, "vertices": int(len(V)), "faces": int(len(F)),
            "exposure": exposure}
