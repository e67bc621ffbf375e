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


def test_display_keeps_each_sides_mean():
    """:mod:`..display.conserve`: on the room (a thin two-sided lampshade whose inside is bright
    at the bulb and dark at its openings), each shape's side shows its elements' area mean of
    ``Lin``, ``Lin_ind`` and (non-emitters) ``L`` to 1e-9 (before: the shade's inside +8.5% to
    +11% at the default solve, which the final gather turned into a room 2.2% too bright), and
    ``Lin_spec <= Lin_ind <= Lin`` still holds at every vertex (the room has no specular
    surface: ``Lin_spec``, which the correction leaves as it is, is zero)."""
    from mitsuba_discrad.display.conserve import MAX_SCALE, vertex_weights

    r = solve_scene("room", Params(resolution=32, sphere_radius=4, direct_samples=16))
    meshes = display_meshes(r, MeshParams())
    els = r.elements
    checked = 0
    for si, m in enumerate(meshes):
        assert r.scene.shapes[si].id == m.id
        w = vertex_weights(m.V, m.F)
        assert abs(w.sum() / r.scene.shapes[si].area - 1) < 1e-9
        for side, names in ((0, ("Lin", "Lin_ind")), (1, ("Lin_back", "Lin_ind_back"))):
            sel = (els.shape == si) & (els.side == side)
            if not sel.any() or getattr(m, names[0]) is None:
                continue
            for name, src in zip(names, (r.Lin, r.Lin_ind), strict=True):
                shown = (w[:, None] * getattr(m, name)).sum(0) / w.sum()
                want = (src[sel] * els.area[sel, None]).sum(0) / els.area[sel].sum()
                lit = want > 1e-6 * max(float(r.Lin.max()), 1e-30)
                ratio = shown[lit] / want[lit]
                clipped = np.isclose(ratio, MAX_SCALE) | np.isclose(ratio, 1 / MAX_SCALE)
                assert np.all(clipped | (np.abs(ratio - 1) < 1e-9)), (m.id, name, ratio)
                checked += 1
        assert np.all(m.Lin_ind <= m.Lin + 1e-12) and np.all(m.Lin_spec <= m.Lin_ind + 1e-12)
    assert checked >= 14


def test_room_gather_agrees_with_the_solution():
    """The final gather looks the radiosity up where its rays land, the inside of the room's
    lampshade among them: with the displayed means kept (:mod:`..display.conserve`) it gives
    the brightness of the solution's own incident light (``gather 0``).  Measured (resolution 64,
    R 4, 48x48, 256 spp, seed 3; 1024 spp, seed 5): gather 1 / gather 0 = 1.011, 1.011; without
    the correction 1.030, 1.029 (at the default solve, 128x128, 1024 spp against an 8192-spp
    path reference: 1.0036 / 1.0010 with it, 1.0236 / 1.0023 without)."""
    import mitsuba_discrad  # noqa: F401
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.render.images import make_sensor, render_image
    from mitsuba_discrad.solution.binding import substitute

    model = load_scene("room")
    r = solve_scene(model, Params(resolution=64, sphere_radius=4))
    sol = solution.Solution.from_result(r, display_meshes(r, MeshParams()), MeshParams())
    scene = substitute(model, sol)
    mean = {}
    for g in (0, 1):
        integ = {"type": "discrad", "direct": "render", "gather": g, "gather_min_distance": 0.0}
        sensor = make_sensor(model.mi_scene, (48, 48), 256, 3)
        mean[g] = float(np.asarray(render_image(scene, integ, sensor, 256, 3)[0]).mean())
    assert abs(mean[1] / mean[0] - 1) < 0.02, mean
