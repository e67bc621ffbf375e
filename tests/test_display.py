"""Display meshes, solution PLYs, simple-point removal and exports on a small Cornell box."""

import numpy as np
import pytest

from mitsuba_discrad.display.meshes import MeshParams, display_meshes, simple_point_mask
from mitsuba_discrad.display.subdivide import mesh_edges
from mitsuba_discrad.solution import format as solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    r = solve_scene("cornell-box", Params(resolution=24, sphere_radius=4, direct_samples=16))
    meshes = display_meshes(r, MeshParams())
    out = tmp_path_factory.mktemp("sol") / "cbox"
    solution.write(r, out, meshes, MeshParams())
    return r, meshes, out


def test_display_meshes_cover_the_shapes(solved):
    r, meshes, _ = solved
    for m, s in zip(meshes, r.scene.shapes, strict=True):
        a = 0.5 * np.linalg.norm(np.cross(m.V[m.F[:, 1]] - m.V[m.F[:, 0]],
                                          m.V[m.F[:, 2]] - m.V[m.F[:, 0]]), axis=1).sum()
        assert abs(a / s.area - 1) < 1e-9, m.id  # subdivision preserves area
        assert np.all(np.isfinite(m.L)) and np.all(np.isfinite(m.Lin))
    floor = next(m for m in meshes if m.id == "floor")
    assert len(floor.F) > 20  # the 2-triangle floor was refined where radiance varies


def test_vertex_radiance_consistent_with_elements(solved):
    """Area-weighted vertex radiance of each wall ~ the elements' mean (within 5%)."""
    r, meshes, _ = solved
    means = {s["id"]: np.array(s["mean_radiance"]) for s in r.shape_means()}
    for m in meshes:
        if m.id in ("light", "short-block", "tall-block", "floor"):
            continue
        c = np.argmax(means[m.id])
        a = 0.5 * np.linalg.norm(np.cross(m.V[m.F[:, 1]] - m.V[m.F[:, 0]],
                                          m.V[m.F[:, 2]] - m.V[m.F[:, 0]]), axis=1)
        # integral of the Gouraud (linear) interpolant over the mesh / area
        mean = (a[:, None] * m.L[m.F, c]).sum() / 3 / a.sum()
        assert abs(mean / means[m.id][c] - 1) < 0.05, (m.id, mean, means[m.id][c])


def test_diffuse_radiance_is_rho_times_incident(solved):
    r, meshes, _ = solved
    back = next(m for m in meshes if m.id == "back")
    rho = r.scene.shape("back").mean_rho()
    np.testing.assert_allclose(back.L, rho * back.Lin, rtol=1e-3, atol=1e-6)


def test_adaptive_mesh_is_conforming(solved):
    _, meshes, _ = solved
    floor = next(m for m in meshes if m.id == "floor")
    # crease-split vertices are per (vertex, normal class): weld by position to check edges
    _, inv = np.unique(np.round(floor.V, 9), axis=0, return_inverse=True)
    F = inv.ravel()[floor.F]
    _, count = mesh_edges(F)
    assert count.max() <= 2  # no edge shared by 3 faces, no T-junction splits


def test_solution_has_mitsuba_readable_plys(solved, mi):
    _, meshes, out = solved
    manifest = solution.read_manifest(out)
    assert [e["id"] for e in manifest["meshes"]] == [m.id for m in meshes]
    e = manifest["meshes"][0]
    ply = mi.load_dict({"type": "ply", "filename": str(out / e["file"])})
    assert ply.has_attribute("vertex_Lin") and ply.has_attribute("vertex_color")
    Lin = np.array(ply.attribute_buffer("vertex_Lin")).reshape(-1, 3)
    np.testing.assert_allclose(Lin, meshes[0].Lin, rtol=1e-6, atol=1e-7)
    import trimesh  # and by trimesh, with the float radiance properties

    tm = trimesh.load(out / e["file"], process=False)
    assert len(tm.vertices) == len(meshes[0].V) and len(tm.faces) == len(meshes[0].F)
    raw = tm.metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_allclose(raw["color_0"], meshes[0].L[:, 0], rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("mode", ["remove-hidden", "remove-all"])
def test_simple_point_modes(solved, mode):
    """Both modes remove some voxels (measured at resolution 24: remove-hidden 596 of 4095
    elements, remove-all 949), whole voxels at a time; remove-hidden only hidden ones."""
    from mitsuba_discrad.voxels.topology import visible

    r, _, _ = solved
    els = r.elements
    keep = simple_point_mask(els, mode)
    assert keep.dtype == bool and len(keep) == len(els)
    assert 0 < (~keep).sum() < len(keep) / 2
    keys, inv = np.unique(els.key, return_inverse=True)
    inv = inv.ravel()
    kept_voxel = np.bincount(inv, keep, minlength=len(keys))
    count = np.bincount(inv, minlength=len(keys))
    assert np.all((kept_voxel == 0) | (kept_voxel == count))  # a voxel is kept or removed whole
    if mode == "remove-hidden":
        assert (~keep).sum() < (~simple_point_mask(els, "remove-all")).sum()
        # the voxel normal simple_point_mask uses: area-weighted mean, undefined if they cancel
        n = np.stack([np.bincount(inv, els.area * els.n[:, c], minlength=len(keys))
                      for c in range(3)], 1) / np.bincount(inv, els.area)[:, None]
        n[np.linalg.norm(n, axis=1) < 0.5] = 0.0
        vis, undefined = visible(els.grid.unkey(keys), n, return_undefined=True)
        removed = kept_voxel == 0
        assert removed.any() and not np.any(removed & (vis | undefined))
    assert simple_point_mask(els, "keep").all()


def test_export_ply_and_gltf(solved, tmp_path):
    import trimesh

    from mitsuba_discrad.render.export import export

    _, meshes, out = solved
    info = export(out, tmp_path / "c.ply")
    assert info["vertices"] == sum(len(m.V) for m in meshes)
    m = trimesh.load(tmp_path / "c.ply", process=False)
    assert len(m.vertices) == info["vertices"] and m.visual.vertex_colors.shape[1] == 4
    assert b"radiance_r" in (tmp_path / "c.ply").read_bytes()[:1000]
    export(out, tmp_path / "c.glb", "gltf")
    scene = trimesh.load(tmp_path / "c.glb")
    assert sum(len(g.vertices) for g in scene.geometry.values()) == info["vertices"]
