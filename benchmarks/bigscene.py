#!/usr/bin/env python
"""A large test scene for issue 14's large-scene targets, and Mitsuba ``path``'s time on it.

The bundled Cornell box's walls and light (``scenes/cornell-box.xml``, its blocks left out) with
a bumpy sphere of about ``--faces`` triangles (a latitude-longitude sphere of radius 0.16 m
whose radius is displaced by ``1 + 0.06 sin(7 theta) sin(9 phi)``), standing on the floor;
written as a binary PLY beside the scene's XML (in ``--out``, default ``/tmp/bigscene``, not in
the repository).  The scene is the same for the same arguments (no randomness).

Usage (from the repository root)::

    .venv/bin/python benchmarks/bigscene.py                 # /tmp/bigscene/scene.xml, ~1.1M faces
    .venv/bin/python benchmarks/bigscene.py --faces 30000 --out /tmp/bigscene-30k
    .venv/bin/python benchmarks/bigscene.py --path-time     # also time path 256 spp, 256x256

``--path-time`` renders the scene with ``path`` (max_depth -1), 256 spp at 256x256, in this
process: once to compile, then timed (``mi.render`` + ``dr.eval`` + ``dr.sync_thread``).
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WALLS = ("floor", "ceiling", "back", "red-wall", "green-wall")


def bumpy_sphere(faces: int, centre=(0.278, 0.17, 0.28), radius=0.16):
    """Vertices (n, 3) float32 and faces (m, 3) int32 of a displaced lat-long sphere with about
    ``faces`` triangles (outward winding)."""
    nv = max(int(round(np.sqrt(faces / 4.0))), 3)  # rings; 2 nu (nv - 1) ~ faces with nu = 2 nv
    nu = 2 * nv
    theta = np.linspace(0, np.pi, nv + 1)[1:-1]  # interior rings
    phi = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    r = radius * (1 + 0.06 * np.sin(7 * th) * np.sin(9 * ph))
    ring = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1)
    V = np.concatenate([[[0, radius, 0]], (r[..., None] * ring).reshape(-1, 3),
                        [[0, -radius, 0]]]) + np.asarray(centre)
    n_ring = nv - 1
    i = np.arange(nu)
    j = (i + 1) % nu
    F = [np.stack([np.zeros(nu, int), 1 + j, 1 + i], 1)]  # north cap
    for t in range(n_ring - 1):
        a, b = 1 + t * nu, 1 + (t + 1) * nu
        F.append(np.stack([a + i, a + j, b + j], 1))
        F.append(np.stack([a + i, b + j, b + i], 1))
    last, south = 1 + (n_ring - 1) * nu, len(V) - 1
    F.append(np.stack([np.full(nu, south), last + i, last + j], 1))  # south cap
    F = np.concatenate(F)
    # orient outward: flip every face whose normal points to the centre
    T = V[F]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    inward = np.einsum("ij,ij->i", n, T.mean(1) - centre) < 0
    F[inward] = F[inward][:, ::-1]
    return V.astype(np.float32), F.astype(np.int32)


def write_ply(path: Path, V: np.ndarray, F: np.ndarray) -> None:
    """Binary little-endian PLY of vertices (n, 3) float32 and triangles (m, 3) int32."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(V)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    rows = np.zeros(len(F), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    rows["n"] = 3
    rows["v"] = F
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(np.ascontiguousarray(V, "<f4").tobytes())
        f.write(rows.tobytes())


def scene_xml(res: int, spp: int) -> str:
    mat = {"red-wall": "red", "green-wall": "green"}
    walls = "\n".join(
        f'    <shape type="obj" id="{w}"><string name="filename" value="meshes/cbox-{w}.obj"/>'
        f'<boolean name="face_normals" value="true"/><ref id="mat-{mat.get(w, "white")}"/>'
        f'</shape>' for w in WALLS)
    return f"""<?xml version="1.0" encoding="utf-8"?>
<!-- benchmarks/bigscene.py: the Cornell box's walls and light with a bumpy sphere (PLY). -->
<scene version="3.0.0">
    <default name="spp" value="{spp}"/>
    <default name="res" value="{res}"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="39.3077"/><string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="0.278, 0.273, -0.8" target="0.278, 0.273, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/>
            <integer name="height" value="$res"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="diffuse" id="mat-white"><rgb name="reflectance" value="0.725, 0.71, 0.68"/></bsdf>
    <bsdf type="diffuse" id="mat-red"><rgb name="reflectance" value="0.63, 0.065, 0.05"/></bsdf>
    <bsdf type="diffuse" id="mat-green"><rgb name="reflectance" value="0.14, 0.45, 0.091"/></bsdf>
    <bsdf type="diffuse" id="mat-light"><rgb name="reflectance" value="0, 0, 0"/></bsdf>
{walls}
    <shape type="obj" id="light"><string name="filename" value="meshes/cbox-light.obj"/>
        <boolean name="face_normals" value="true"/><ref id="mat-light"/>
        <emitter type="area"><rgb name="radiance" value="17, 12, 4"/></emitter></shape>
    <shape type="ply" id="bumpy-sphere"><string name="filename" value="meshes/bumpy-sphere.ply"/>
        <boolean name="face_normals" value="true"/><ref id="mat-white"/></shape>
</scene>
"""


def build(out: Path, faces: int) -> Path:
    """Write ``out/scene.xml`` and its meshes; returns the XML's path."""
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    for w in (*WALLS, "light"):
        shutil.copy(ROOT / "scenes" / "meshes" / f"cbox-{w}.obj", out / "meshes")
    V, F = bumpy_sphere(faces)
    write_ply(out / "meshes" / "bumpy-sphere.ply", V, F)
    xml = out / "scene.xml"
    xml.write_text(scene_xml(256, 256))
    print(f"{xml}: bumpy sphere {len(F)} faces, {len(V)} vertices")
    return xml


def path_time(xml: Path, spp: int = 256, res: int = 256) -> float:
    from mitsuba_discrad import runtime

    runtime.init_backend()  # the variant and the LLVM path, before Mitsuba is imported
    import drjit as dr
    import mitsuba as mi

    scene = mi.load_file(str(xml), spp=spp, res=res)
    img = mi.render(scene, spp=spp)
    dr.eval(img)
    dr.sync_thread()
    t0 = time.perf_counter()
    img = mi.render(scene, spp=spp, seed=1)
    dr.eval(img)
    dr.sync_thread()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=1_100_000)
    ap.add_argument("--out", type=Path, default=Path("/tmp/bigscene"))
    ap.add_argument("--path-time", action="store_true")
    args = ap.parse_args()
    xml = build(args.out, args.faces)
    if args.path_time:
        print(f"path 256 spp 256x256 (warm, in process): {path_time(xml):.2f} s")


if __name__ == "__main__":
    main()
