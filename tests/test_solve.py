"""The solver on analytic answers: closed furnace, known view factors, guards."""

import numpy as np
import pytest

from mitsuba_discrad import SolverError, load_scene
from mitsuba_discrad.solve.pipeline import Params, solve_scene
from mitsuba_discrad.solve.sweeps import solve
from mitsuba_discrad.transport import lines
from mitsuba_discrad.transport.directions import discrete_sphere
from mitsuba_discrad.voxels.voxelize import voxelize


@pytest.fixture(scope="module")
def furnace_transport():
    scene = load_scene("furnace")
    els = voxelize(scene, resolution=24)
    return els, lines.build(els, *discrete_sphere(4, half=True, nodes="surfel"))


def test_furnace_rows_conserve_energy(furnace_transport):
    els, T = furnace_transport
    rows = np.asarray(T.A.sum(1)).ravel() + T.env
    np.testing.assert_allclose(rows, 1.0, atol=1e-9)
    assert T.env.max() == 0.0  # closed: no line leaves the box


@pytest.mark.parametrize("solver", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("rho", [0.3, 0.7, 0.9])
def test_furnace_exact_answer(furnace_transport, solver, rho):
    """Uniform rho and Le on every wall of a closed box: L = Le / (1 - rho) everywhere."""
    els, T = furnace_transport
    Le = 1.5
    E = np.where(els.E > 0, Le, 0.0)
    S = solve(T, np.full_like(els.rho, rho), E, solver=solver, tol=1e-7)
    exact = Le / (1 - rho)
    means = els.shape_mean(S.L)[:, 0]
    assert np.all(np.abs(means / exact - 1) < 5e-3), means
    assert S.converged and S.residuals[-1] < 1e-7


def test_iterations_grow_like_one_over_one_minus_rho(furnace_transport):
    els, T = furnace_transport
    E = els.E
    its = [solve(T, np.full_like(els.rho, rho), E, tol=1e-6).iterations for rho in (0.5, 0.9)]
    # geometric rate rho: iterations ~ log(tol) / log(rho) -> ratio ~ log(0.5)/log(0.9) = 6.6
    assert 4 < its[1] / its[0] < 9, its


def test_gauss_seidel_converges_faster(furnace_transport):
    els, T = furnace_transport
    rho = np.full_like(els.rho, 0.9)
    j = solve(T, rho, els.E, solver="jacobi", tol=1e-6)
    g = solve(T, rho, els.E, solver="gauss-seidel", tol=1e-6)
    assert g.iterations < j.iterations
    np.testing.assert_allclose(g.L, j.L, rtol=2e-5)
    assert len(j.residuals) == j.iterations and j.residuals[-1] < 1e-6


@pytest.mark.parametrize("scene, F", [("plates", 0.19982), ("plates-perpendicular", 0.20004)])
def test_plates_view_factor(scene, F):
    """Receiver (rho 0.5) under a unit emitter: L = 0.5 * F within 1%."""
    r = solve_scene(scene, Params(resolution=40, sphere_radius=12, direct="discrete"))
    got = {s["id"]: s["mean_radiance"][0] for s in r.shape_means()}["receiver"]
    assert abs(got / (0.5 * F) - 1) < 0.01, got


@pytest.mark.parametrize("scene, F", [("plates", 0.19982), ("plates-perpendicular", 0.20004)])
def test_plates_view_factor_direct_shoot(scene, F):
    r = solve_scene(scene, Params(resolution=24, sphere_radius=4, direct_samples=256))
    got = {s["id"]: s["mean_radiance"][0] for s in r.shape_means()}["receiver"]
    assert abs(got / (0.5 * F) - 1) < 0.01, got


@pytest.mark.parametrize("solver", ["jacobi", "gauss-seidel"])
def test_residual_is_the_relative_change_between_sweeps(furnace_transport, solver):
    """The residual of sweep k (taken on the host from the sweep's read-back) is, as defined,
    ``max |L_k - L_{k-1}| / max(L_k, 1e-6 max L_k)`` in float32, one per sweep; to 1e-5
    relative (the sweeps' float atomics may sum in another order from one solve to the next)."""
    els, T = furnace_transport
    rho = np.full_like(els.rho, 0.7)
    Ls = [np.zeros_like(els.rho)] + [solve(T, rho, els.E, solver=solver, max_iterations=k).L
                                     for k in (1, 2, 3)]
    S = solve(T, rho, els.E, solver=solver, max_iterations=3)
    assert len(S.residuals) == 3 and S.residual == S.residuals[-1]
    for k in (1, 2, 3):
        a, b = Ls[k].astype(np.float32), Ls[k - 1].astype(np.float32)
        floor = np.float32(max(a.max() * 1e-6, 1e-30))
        want = float((np.abs(a - b) / np.maximum(a, floor)).max())
        assert abs(S.residuals[k - 1] / want - 1) < 1e-5, (k, S.residuals, want)
    np.testing.assert_allclose(S.L, Ls[3], rtol=1e-6)


def test_bench_command_vs_path():
    """``bench.command_vs_path``: the command timed cold then warm (solve stages and those
    after the solve), over the path image's seconds; the line set-up over the sweeps."""
    from mitsuba_discrad.solve import bench as B

    seen = []

    def after(r):
        seen.append(len(r.elements))
        return {"meshes": 0.5, "write": 0.25}

    v = B.command_vs_path("furnace", after, lambda model: 4.0,
                          params=Params(resolution=12, sphere_radius=3))
    assert len(seen) == 2 and seen[0] == seen[1] == v["elements"] > 0
    for k in ("cold", "warm"):
        c = v[k]
        assert c["meshes"] == 0.5 and c["write"] == 0.25
        assert c["command"] >= c["voxelise"] + c["transport"] + c["solve"]
        assert v["command_to_path"][k] == c["command"] / 4.0
        assert v["setup_to_sweeps"][k] == c["transport"] / c["solve"]
    assert v["path_seconds"] == 4.0 and v["targets"] == B.TARGETS


def test_reflectance_one_is_an_error(furnace_transport):
    els, T = furnace_transport
    with pytest.raises(SolverError, match="reflectance must be < 1"):
        solve(T, np.full_like(els.rho, 1.0), els.E)


def test_nan_is_an_error(furnace_transport):
    els, T = furnace_transport
    E = els.E.copy()
    E[0, 0] = np.nan
    with pytest.raises(SolverError, match="NaN"):
        solve(T, els.rho, E)


def test_bad_solver_name(furnace_transport):
    els, T = furnace_transport
    with pytest.raises(SolverError, match="allowed: jacobi, gauss-seidel"):
        solve(T, els.rho, els.E, solver="sor")


def test_max_iterations_reports_unconverged(furnace_transport):
    els, T = furnace_transport
    S = solve(T, np.full_like(els.rho, 0.9), els.E, max_iterations=3)
    assert S.iterations == 3 and not S.converged and S.residual > 1e-2


def test_memory_guard_refuses_at_once():
    from mitsuba_discrad import DiscradError

    with pytest.raises(DiscradError, match="GiB"):
        solve_scene("cornell-box", Params(resolution=2000, max_memory=1 << 30))


@pytest.mark.parametrize("thickness", [0.05, 0.01, 0.002])
def test_thin_wall_does_not_leak(thickness):
    """Light in one room, none may reach the other: down to a wall of 0.04 voxel."""
    scene = load_scene("thin-wall", wall_thickness=thickness)
    r = solve_scene(scene, Params(resolution=40, sphere_radius=4, direct="discrete"))
    m = {s["id"]: s["mean_radiance"] for s in r.shape_means()}
    assert thickness / r.elements.grid.h <= 1.05  # at most one voxel thick
    assert max(m["dark-floor"]) == 0.0 and max(m["dark-room"]) == 0.0
    assert min(m["lit-room"]) > 0.05


def test_cornell_box_matches_path_tracer():
    """Per-shape mean radiance within 3% of Mitsuba's path tracer (0.3-0.6% standard error)."""
    from mitsuba_discrad.compare.references import shape_radiance

    r = solve_scene("cornell-box", Params(resolution=48))
    ref = shape_radiance(r.scene.mi_scene, 1 << 18)
    for s in r.shape_means():
        if s["id"] == "light":
            continue
        got, want = np.array(s["mean_radiance"]), ref[s["id"]]["mean"]
        c = int(np.argmax(want))  # the channel that carries the light (green wall: G)
        assert abs(got[c] / want[c] - 1) < 0.03, (s["id"], got, want)


@pytest.mark.parametrize("method", ["lines", "sphere"])
@pytest.mark.parametrize("resolution", [24, 48])
def test_closed_two_sided_shell_does_not_leak(resolution, method):
    """A lamp inside a closed two-sided sphere shell in a black world: nothing can light the
    shell's outside.  Neighbouring facets of a curved shell share voxels; the inside of one
    must not pass for a neighbour of the outside of the next (it did: the room's lampshade
    was 3.4x too bright outside)."""
    d = {"type": "scene",
         "shell": {"type": "sphere", "radius": 0.5,
                   "bsdf": {"type": "twosided", "material": {"type": "diffuse"}}},
         "lamp": {"type": "sphere", "radius": 0.1,
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 10.0}}}}
    r = solve_scene(load_scene(d), Params(resolution=resolution, sphere_radius=4,
                                          method=method))
    els = r.elements
    shell = els.shape == els.shape_ids.index("shell")
    outside, inside = shell & (els.side == 0), shell & (els.side == 1)
    assert np.all(np.einsum("ij,ij->i", els.n[outside], els.p[outside]) > 0)  # faces out
    assert r.L[inside].mean() > 0.1
    # lines: exactly nothing; sphere (rays from jittered centroids): below 1e-4 of the inside
    # (before the fix: 0.5 of it at the worst element)
    assert r.L[outside].max() <= (0.0 if method == "lines" else 1e-4 * r.L[inside].mean())


def test_shape_radiance_keeps_an_emitters_own_radiance():
    """The room's lamp (a horizontal disc emitting 150, 125, 95 downwards) seen from just in
    front: its emission plus a little reflected light.  Looking exactly along its normal,
    Mitsuba's coherent first hit missed 97% of the rays and the lamp came out at 5.7."""
    from mitsuba_discrad.compare.references import shape_radiance

    ref = shape_radiance(load_scene("room").mi_scene, 1 << 14)
    L = ref["lamp"]["mean"]
    assert np.all(L >= np.array([150.0, 125.0, 95.0]) - 3 * ref["lamp"]["stderr"])
    assert np.all(L < np.array([150.0, 125.0, 95.0]) * 1.15)


@pytest.mark.parametrize("resolution", [8, 16])
def test_direct_light_inside_a_curved_shell(resolution):
    """A lamp of radius a and radiance Le at the centre of a two-sided sphere shell of radius R:
    the inside receives E = pi Le (a / R)^2 everywhere, so D = rho Le (a / R)^2 (0.2 here).
    Direct-light samples spread over a curved element can fall behind the shell, where the
    shell itself hides the lamp (here 21% dark at 8 voxels and 3% at 16 before they were left
    out; the room's lampshade read 20% dark inside): within 1%."""
    a, R, Le, rho = 0.1, 0.5, 10.0, 0.5
    d = {"type": "scene",
         "shell": {"type": "sphere", "radius": R,
                   "bsdf": {"type": "twosided", "material": {"type": "diffuse"}}},
         "lamp": {"type": "sphere", "radius": a,
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": Le}}}}
    r = solve_scene(load_scene(d), Params(resolution=resolution, sphere_radius=3))
    els = r.elements
    inside = (els.shape == els.shape_ids.index("shell")) & (els.side == 1)
    D = np.average(r.D[inside], axis=0, weights=els.area[inside])
    np.testing.assert_allclose(D, rho * Le * (a / R) ** 2, rtol=0.01)


def test_bench_reports_every_stage_against_the_sweeps():
    """``discrad bench`` (solve.bench.run): each stage's time, its ratio to the sweeps' time,
    and a growth exponent per stage, on a two-step ladder."""
    from mitsuba_discrad.solve.bench import STAGES, run

    out = run("plates", ladder=((12, 2.0), (20, 2.0)))
    assert len(out["runs"]) == 2
    for row in out["runs"]:
        st = row["stages"]
        assert set(STAGES) == st.keys() and all(v > 0 for v in st.values())
        for k in STAGES:
            assert row["ratio_to_sweeps"][k] == pytest.approx(st[k] / st["solve"])
        assert row["transport_seconds"] == st["transport"]
    assert out["runs"][1]["elements"] > out["runs"][0]["elements"]
    assert all(isinstance(out["growth_exponent"][f"stage_{k}"], float) for k in STAGES)


def _faceted_cavity(path, K=16):
    """A closed truncated cone (radii 0.10 / 0.22 m, 0.3 m tall) of ``K`` side quads and two
    fan caps, every face turned inwards: an OBJ at ``path``."""
    V = []
    for k in range(K):
        a = 2 * np.pi * k / K
        V += [(0.10 * np.cos(a), 0.15, 0.10 * np.sin(a)),
              (0.22 * np.cos(a), -0.15, 0.22 * np.sin(a))]
    V += [(0.0, 0.15, 0.0), (0.0, -0.15, 0.0)]
    V = np.array(V)
    F = []
    for k in range(K):
        i0, i1, j0, j1 = 2 * k, 2 * k + 1, (2 * k + 2) % (2 * K), (2 * k + 3) % (2 * K)
        for q in ([i0, j0, j1, i1], [i0, j0, 2 * K], [i1, j1, 2 * K + 1]):
            n = np.cross(V[q[1]] - V[q[0]], V[q[2]] - V[q[0]])
            F.append(q[::-1] if np.dot(n, V[q].mean(0)) > 0 else q)  # the front faces in
    with open(path, "w") as f:
        f.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in V)
        f.writelines("f " + " ".join(str(i + 1) for i in q) + "\n" for q in F)


@pytest.mark.parametrize("resolution", [24, 48])
def test_closed_one_sided_faceted_cavity_keeps_its_light(tmp_path, resolution):
    """A furnace inside a closed one-sided cavity of 16 facets and two caps, its inside
    emitting Le and reflecting rho: L = Le / (1 - rho) everywhere.  A line that meets a
    neighbouring facet's plane beside that facet, past a shallow crease, met it from behind and
    was blocked: 10% / 6.5% too dark at 24 / 48 voxels; such an entry of the receiver's own
    shape in a touching voxel is now looked past: 3.8% / 3.6% (what is left: lines that pass
    between the facets' element boxes, about 3% of the cavity's gathers reach the world
    outside it).  Tolerance 5%."""
    obj = tmp_path / "cavity.obj"
    _faceted_cavity(obj)
    rho, Le = 0.8, 1.0
    d = {"type": "scene",
         "cavity": {"type": "obj", "filename": str(obj), "face_normals": True,
                    "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rho}},
                    "emitter": {"type": "area", "radiance": {"type": "rgb", "value": Le}}}}
    r = solve_scene(load_scene(d), Params(resolution=resolution, sphere_radius=4))
    els = r.elements
    got = np.average(r.L[:, 0], weights=els.area)
    assert abs(got / (Le / (1 - rho)) - 1) < 0.05, got
