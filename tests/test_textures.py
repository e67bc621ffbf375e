"""Textures in the hybrid: uv through tessellation, subdivision and substitution.

Analytic cases first (a split midpoint's uv, seam splitting, the tessellations' uv against
Mitsuba's own, the facet overlay's edge distances), then scenes compared pixel-wise with
Mitsuba's path tracer: a textured floor, a textured area emitter, bump and normal maps.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.compare.metrics import relmse
from mitsuba_discrad.display import attributes, subdivide
from mitsuba_discrad.display.meshes import MeshParams, display_meshes, with_texcoords
from mitsuba_discrad.errors import SceneError
from mitsuba_discrad.render.images import (
    integrator_dict,
    make_sensor,
    render_image,
    render_solution,
)
from mitsuba_discrad.scene.tessellate import tessellate
from mitsuba_discrad.solution.format import Solution, read_ply, write_ply
from mitsuba_discrad.solve.pipeline import Params, solve_scene

# -- analytic: uv through subdivision ------------------------------------------------------------


def test_split_midpoint_uv_is_the_mean_of_its_edge():
    V = np.array([[0.0, 0, 0], [4, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    uv = np.array([[0.1, 0.2], [0.9, 0.3], [0.2, 0.8]])
    V2, F2, st = subdivide.uniform_subdivide(V, F, max_edge=3.0)
    assert len(V2) > 3
    B = attributes.corner_barycentrics(V, F, V2, F2, st["origin"])
    cuv = attributes.corner_values(uv, F, st["origin"], B)
    # the first split is the longest edge (1, 2): its midpoint is vertex 3
    np.testing.assert_allclose(V2[3], V[[1, 2]].mean(0))
    corners = F2 == 3
    np.testing.assert_allclose(cuv[corners], np.broadcast_to(uv[[1, 2]].mean(0),
                                                             (corners.sum(), 2)), atol=1e-12)
    # the input corners keep their uv
    for v in range(3):
        np.testing.assert_allclose(cuv[F2 == v], np.broadcast_to(uv[v], ((F2 == v).sum(), 2)),
                                   atol=1e-12)


def test_seam_vertices_are_split_after_welding():
    """Two triangles of a quad whose shared edge has different uv on each side (a seam): welding
    merges the edge's vertices, subdivision splits the edge; each face keeps its own uv."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2], [3, 4, 5]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [5, 5], [6, 6], [5, 6]], float)
    shape = SimpleNamespace(V=V, F=F, uv=uv)
    Vw, Fw, _ = subdivide.weld_vertices(V, F)
    V2, F2, st = subdivide.uniform_subdivide(Vw, Fw, max_edge=0.5)
    vals = np.arange(len(V2), dtype=float)[:, None].repeat(6, 1)
    V3, F3, vals3, back, uv3 = with_texcoords(shape, V2, F2, vals, None, st["origin"])
    assert back is None and len(V3) == len(uv3) == len(vals3)
    np.testing.assert_array_equal(V3, V2[vals3[:, 0].astype(int)])  # values follow vertices
    # on every face uv is the affine map of its input face: (x, y) or (x, y) + 5
    side = st["origin"]
    P = V3[F3][..., :2]
    expect = P + 5.0 * side[:, None, None]
    np.testing.assert_allclose(uv3[F3], expect, atol=1e-9)
    # the diagonal's vertices exist twice (once per side), the others once
    on_diag = np.isclose(V3[:, 0], V3[:, 1])
    assert on_diag.sum() == 2 * len(np.unique(np.round(V3[on_diag], 9), axis=0))


@pytest.mark.parametrize("kind, d, tol", [("Cylinder", {"type": "cylinder"}, 1e-5),
                                          ("Disk", {"type": "disk"}, 5e-3),
                                          ("Sphere", {"type": "sphere"}, 0.05)])
def test_tessellation_uv_is_mitsubas(mi, kind, d, tol):
    """Interpolated uv of the tessellated shapes against Mitsuba's uv at the same points (the
    sphere's triangles are chords: a few percent near the poles); no triangle wraps around."""
    V, F, uv = tessellate(kind, 3)
    periodic = 1 if kind == "Disk" else 0  # phi / 2 pi, which wraps around
    assert np.ptp(uv[F][..., periodic], axis=1).max() < 0.5
    rng = np.random.default_rng(0)
    b = rng.dirichlet([1, 1, 1], len(F))
    P = np.einsum("kj,kjd->kd", b, V[F])
    UV = np.einsum("kj,kjd->kd", b, uv[F])
    if kind == "Disk":
        out = np.tile([0.0, 0, 1], (len(P), 1))
    else:
        out = P * [1, 1, kind == "Sphere"]
        out /= np.linalg.norm(out, axis=1, keepdims=True)
    o = (P + out).T.astype(np.float32)
    scene = mi.load_dict({"type": "scene", "s": d})
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*o), mi.Vector3f(*(-out).T.astype(np.float32))))
    got = np.array(si.uv).T
    diff = np.abs(got - UV)
    diff[:, periodic] = np.abs(diff[:, periodic] - np.round(diff[:, periodic]))
    assert diff.max() < tol, diff.max(0)


def test_ply_keeps_texcoords(tmp_path):
    from mitsuba_discrad.display.meshes import DisplayMesh

    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    uv = np.array([[0.25, 0.5], [0.75, 0.5], [0.25, 1.0]])
    m = DisplayMesh("t", V, np.array([[0, 1, 2]]), np.ones((3, 3)), np.ones((3, 3)), uv=uv)
    write_ply(m, tmp_path / "t.ply")
    back = read_ply(tmp_path / "t.ply", "t")
    np.testing.assert_allclose(back.uv, uv, atol=1e-7)
    m.uv = None
    write_ply(m, tmp_path / "n.ply")
    back = read_ply(tmp_path / "n.ply", "n")
    assert back.uv is None and back.normals is None  # not Mitsuba's computed smooth normals
    m.normals = np.array([[0.6, 0, 0.8], [0, 0.6, 0.8], [0, 0, 1]])
    write_ply(m, tmp_path / "v.ply")
    np.testing.assert_allclose(read_ply(tmp_path / "v.ply", "v").normals, m.normals, atol=1e-6)


def test_sphere_display_mesh_carries_smooth_normals_and_uv(mi):
    """A tessellated sphere keeps Mitsuba's smooth shading: the display mesh's vertex normals
    are radial (the normalised interpolation of the exact ones), its uv Mitsuba's."""
    d = {"type": "scene", "e": {"type": "constant"},
         "s": {"type": "sphere", "center": [0, 0, 1], "radius": 0.5,
               "bsdf": {"type": "diffuse"}}}
    model = load_scene(d, tessellation=2)
    s = model.shape("s")
    np.testing.assert_allclose(s.vertex_normals, (s.V - [0, 0, 1]) / 0.5, atol=1e-9)
    r = solve_scene(model, Params(resolution=16, sphere_radius=2, direct_samples=4))
    m = display_meshes(r, MeshParams(mesh="uniform", max_edge=1.0))[0]
    radial = (m.V - [0, 0, 1]) / np.linalg.norm(m.V - [0, 0, 1], axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", m.normals, radial).min() > 0.99
    theta = np.arccos(np.clip(radial[:, 2], -1, 1)) / np.pi
    np.testing.assert_allclose(m.uv[:, 1], theta, atol=0.02)


# -- the facet overlay on meshes with texture coordinates -----------------------------------------


def test_facet_mask_uses_the_triangle_not_uv(mi):
    """Edge distances from the hit triangle's vertices: the same with texture coordinates far
    from barycentric ones as the analytic distance to the nearest edge."""
    from mitsuba_discrad.integrators.common import facet_mask

    props = mi.Properties()
    m = mi.Mesh("q", 4, 2, props, has_vertex_normals=False, has_vertex_texcoords=True)
    p = mi.traverse(m)
    Vq = np.array([[-1.0, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    p["vertex_positions"] = mi.Float(Vq.astype(np.float32).ravel())
    p["faces"] = mi.UInt32(np.array([0, 1, 2, 0, 2, 3], np.uint32))
    p["vertex_texcoords"] = mi.Float(np.array([0, 0, 6, 0, 6, 6, 0, 6], np.float32) + 3)
    p.update()
    scene = mi.load_dict({"type": "scene", "q": m})
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.99, 0.99, (4000, 2)).astype(np.float32)
    ray = mi.Ray3f(mi.Point3f(xy[:, 0], xy[:, 1], 1), mi.Vector3f(0, 0, -1))
    width = 0.1
    got = np.array(facet_mask(scene.ray_intersect(ray), width))
    # nearest edge: the square's border or the diagonal x = y
    d = np.minimum(1 - np.abs(xy).max(1), np.abs(xy[:, 0] - xy[:, 1]) / np.sqrt(2))
    sure = np.abs(d - width) > 1e-4
    assert np.array_equal(got[sure], (d < width)[sure])


# -- scenes against Mitsuba's path tracer ---------------------------------------------------------

LAMP = """
    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/>
            <translate y="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    </shape>"""


def _scene(tmp_path, floor_bsdf, lamp=LAMP, origin="0, 2.5, 4", target="0, 0.4, 0",
           name="scene"):
    xml = tmp_path / f"{name}.xml"
    xml.write_text(f"""<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="{origin}" target="{target}" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height"
            value="32"/><rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        {floor_bsdf}
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world"><scale value="0.4"/><translate y="0.4"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.3, 0.3"/></bsdf>
    </shape>{lamp}
</scene>""")
    return str(xml)


def _bitmap(mi, path, shape=(4, 4, 3), lo=0.1, hi=0.9, seed=3):
    a = np.random.default_rng(seed).uniform(lo, hi, shape).astype(np.float32)
    mi.Bitmap(a).write(str(path))
    return path


def _solve_render(xml, res=48, spp=64, image=(48, 48), ref_spp=2048):
    model = load_scene(xml)
    r = solve_scene(model, Params(resolution=res, sphere_radius=4, direct_samples=16))
    mp = MeshParams()
    sol = Solution.from_result(r, display_meshes(r, mp), mp)
    hybrid = render_solution(model, sol, "discrad", spp, image)["image"]
    path, _ = render_image(model.mi_scene, integrator_dict("path"),
                           make_sensor(model.mi_scene, image, spp, seed=1), spp, 1)
    ref, _ = render_image(model.mi_scene, integrator_dict("path"),
                          make_sensor(model.mi_scene, image, ref_spp, seed=7), ref_spp, 7)
    return model, r, sol, hybrid, path, ref


def test_textured_floor_matches_path(mi, tmp_path):
    """A floor with a 4x4 bitmap reflectance: per-pixel texture detail as path shows it.
    Measured (48x48 image, solve resolution 48, 2048 spp path reference): hybrid at 64 spp
    relMSE 1.2e-4, path at 64 spp 2.7e-4; brightness 0.999 (before: no uv on the display
    meshes, the texture read at barycentric uv)."""
    tex = _bitmap(mi, tmp_path / "tex.exr")
    bsdf = (f'<bsdf type="diffuse"><texture name="reflectance" type="bitmap"><string '
            f'name="filename" value="{tex}"/><boolean name="raw" value="true"/></texture></bsdf>')
    model, r, sol, hybrid, path, ref = _solve_render(_scene(tmp_path, bsdf))
    floor = model.shape("floor")
    assert floor.textured and len(floor.F) == 2
    assert sol.meshes[0].uv is not None
    e_h, e_p = relmse(hybrid, ref), relmse(path, ref)
    assert e_h < e_p, (e_h, e_p)
    assert abs(hybrid.mean() / ref.mean() - 1) < 0.02
    # the facet overlay draws the display mesh's edges on a mesh with texture coordinates
    lined = render_solution(model, sol, "discrad", 4, (48, 48), facets=True)["image"]
    plain = render_solution(model, sol, "discrad", 4, (48, 48))["image"]
    dark = lined.mean(2) < 0.5 * plain.mean(2)
    assert 0.02 < dark[plain.mean(2) > 0.01].mean() < 0.6


def test_checkerboard_on_two_triangles_is_textured(mi, tmp_path):
    """The checkerboard's values at the two centroids are equal (0.8): whether a surface is
    textured comes from its BSDF's textures, and the elements take the texture's values."""
    bsdf = ('<bsdf type="diffuse"><texture name="reflectance" type="checkerboard"><rgb '
            'name="color0" value="0.8"/><rgb name="color1" value="0.1"/><transform '
            'name="to_uv"><scale x="6" y="6"/></transform></texture></bsdf>')
    model = load_scene(_scene(tmp_path, bsdf))
    floor = model.shape("floor")
    assert floor.textured and not model.shape("box").textured
    from mitsuba_discrad.voxels.voxelize import voxelize

    els = voxelize(model, resolution=48)
    rho = els.rho[els.shape == els.shape_ids.index("floor"), 0]
    assert rho.min() < 0.2 and rho.max() > 0.7
    assert abs(els.shape_mean(els.rho)[els.shape_ids.index("floor"), 0] - 0.45) < 0.03


def test_textured_emitter_keeps_its_texture(mi, tmp_path):
    """A lamp whose radiance is a bitmap, seen by the camera: its elements carry the texture,
    and the substituted display mesh emits the texture itself (pixel-wise as path)."""
    tex = _bitmap(mi, tmp_path / "rad.exr", (3, 3, 3), 2.0, 20.0, seed=5)
    lamp = f"""
    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.6"/><rotate x="1" angle="-60"/>
            <translate y="1.5" z="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><texture name="radiance" type="bitmap"><string name="filename"
            value="{tex}"/><boolean name="raw" value="true"/></texture></emitter>
    </shape>"""
    model, r, sol, hybrid, path, ref = _solve_render(
        _scene(tmp_path, '<bsdf type="diffuse"/>', lamp, origin="0, 1.5, 3", target="0, 1.2, -1"),
        res=32, spp=16, image=(32, 32), ref_spp=512)
    els = r.elements
    E = els.E[els.shape == els.shape_ids.index("lamp"), 0]
    assert E.max() > 2 * E.min() > 0
    model_lamp = model.shape("lamp")
    lamp_px = ref.mean(2) > 0.5 * float(np.median(E))  # pixels seeing the lamp
    assert lamp_px.sum() > 30
    h, p = hybrid[lamp_px], ref[lamp_px]
    assert np.std(p.mean(1)) > 0.2 * p.mean()  # the texture shows
    assert relmse(h, p) < 0.01, relmse(h, p)
    assert model_lamp.emitting


def _bump_bsdf(tex, kind="bumpmap", inner='<bsdf type="roughplastic"/>'):
    if kind == "bumpmap":
        return (f'<bsdf type="bumpmap"><texture type="bitmap"><string name="filename" '
                f'value="{tex}"/><boolean name="raw" value="true"/></texture>'
                f'<float name="scale" value="0.5"/>{inner}</bsdf>')
    return (f'<bsdf type="normalmap"><texture name="normalmap" type="bitmap"><string '
            f'name="filename" value="{tex}"/><boolean name="raw" value="true"/></texture>'
            f'{inner}</bsdf>')


@pytest.mark.parametrize("kind", ["bumpmap", "normalmap"])
def test_bump_and_normal_maps_solve_deterministically_and_render(mi, tmp_path, kind):
    """The radiosity takes the nested BSDF (same albedo, same hash on every import: no BSDF
    sees an uninitialised frame); the hybrid renders the bump at the true uv, finite, and as
    bright as path."""
    if kind == "bumpmap":
        tex = _bitmap(mi, tmp_path / "h.exr", (16, 16, 1), 0.0, 1.0)
    else:
        n = np.random.default_rng(2).normal([0, 0, 4], 1.0, (16, 16, 3))
        n /= np.linalg.norm(n, axis=2, keepdims=True)
        tex = tmp_path / "n.exr"
        mi.Bitmap((0.5 * n + 0.5).astype(np.float32)).write(str(tex))
    xml = _scene(tmp_path, _bump_bsdf(tex, kind))
    a, b = load_scene(xml), load_scene(xml)
    assert a.hash() == b.hash()
    floor = a.shape("floor")
    assert floor.bsdf in ("BumpMap", "NormalMap") and floor.material == "glossy"
    nested = load_scene(_scene(tmp_path, '<bsdf type="roughplastic"/>', name="nested"))
    np.testing.assert_allclose(floor.rho, nested.shape("floor").rho, rtol=1e-6)
    assert np.all(np.isfinite(floor.rho)) and np.all((floor.rho > 0) & (floor.rho < 1))
    model, r, sol, hybrid, path, ref = _solve_render(xml, res=32, spp=16, image=(32, 32),
                                                      ref_spp=256)
    assert np.all(np.isfinite(hybrid))
    assert abs(hybrid.mean() / ref.mean() - 1) < 0.05


def test_undifferentiable_bump_texture_is_one_error_line(mi, tmp_path):
    bsdf = ('<bsdf type="bumpmap"><texture type="checkerboard"/><bsdf type="diffuse"/></bsdf>')
    with pytest.raises(SceneError, match="eval_1_grad") as ex:
        load_scene(_scene(tmp_path, bsdf))
    assert "\n" not in str(ex.value) and "'floor'" in str(ex.value)
    # while the error is kept, the refused scene's plugins are gone: another scene renders
    # (its traceback held the refused bump map alive, and every later render failed on it)
    other = mi.load_file(str(_scene(tmp_path, '<bsdf type="diffuse"/>', name="other")))
    img = mi.render(other, integrator=mi.load_dict({"type": "path"}), spp=1)
    assert np.isfinite(np.array(img)).all()
