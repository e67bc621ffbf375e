"""The comparison package: metrics on analytic images, the reference cache, the Dask sweep, the
aggregation, and ``discrad reference`` / ``discrad compare`` on tiny configurations."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mitsuba_discrad.cli.app import main
from mitsuba_discrad.compare import metrics as M
from mitsuba_discrad.compare import references as REF
from mitsuba_discrad.compare import sweep as S


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("DISCRAD_CACHE", str(d))
    return d


def _img(seed=0, shape=(24, 32, 3), lo=0.05, hi=1.0):
    return np.random.default_rng(seed).uniform(lo, hi, shape).astype(np.float32)


# ----------------------------------------------------------------------------------------------
# metrics


def test_identical_images_have_no_error():
    x = _img()
    m = M.all_metrics(x, x)
    assert m["rmse"] == 0 and m["relmse"] == 0 and m["relmse_vs_truth"] == 0
    assert m["flip"] == pytest.approx(0.0, abs=1e-7)
    assert m["ssim"] == pytest.approx(1.0)
    assert m["brightness_ratio"] == pytest.approx(1.0)


def test_known_scaling_gives_known_errors():
    c = 0.3
    ref = np.full((16, 16, 3), c, np.float32)
    x = 2 * ref
    assert M.rmse(x, ref) == pytest.approx(c, rel=1e-6)
    assert M.relmse(x, ref) == pytest.approx(c * c / (c * c + 0.01), rel=1e-6)
    assert M.brightness_ratio(x, ref) == pytest.approx(2.0, rel=1e-6)
    y = ref * 1.1
    assert M.relmse(y, ref, eps=0.0) == pytest.approx(0.01, rel=1e-5)
    assert M.ssim(y, ref) < 1.0 and M.flip(y, ref) > 0.0


def test_reference_noise_is_subtracted():
    ref = np.full((8, 8, 3), 1.0, np.float32)
    var = np.full_like(ref, 0.0101)  # var / (ref^2 + 0.01) = 0.01
    x = ref + 0.2
    m = M.all_metrics(x, ref, var)
    assert m["reference_noise"] == pytest.approx(0.01, rel=1e-5)
    assert m["relmse_vs_truth"] == pytest.approx(m["relmse"] - 0.01, rel=1e-5)


def test_masked_metrics_and_maps():
    ref = _img(1)
    x = ref.copy()
    mask = np.zeros(ref.shape[:2], bool)
    mask[:4] = True
    x[:4] *= 0.5
    inside = M.masked_metrics(x, ref, mask)
    outside = M.masked_metrics(x, ref, ~mask)
    assert inside["brightness_ratio"] == pytest.approx(0.5, rel=1e-5)
    assert outside["relmse"] == 0 and outside["brightness_ratio"] == pytest.approx(1.0)
    assert M.masked_metrics(x, ref, np.zeros_like(mask))["pixels"] == 0
    e = M.relative_error_map(x, ref)
    assert e.shape == mask.shape and e[~mask].max() == 0 and e[mask].min() > 0
    assert M.error_map_rgb(e).dtype == np.uint8
    _, fmap = M.flip(x, ref, error_map=True)
    assert fmap.shape == ref.shape


# ----------------------------------------------------------------------------------------------
# aggregation


def test_loglog_interpolation_is_exact_on_power_laws():
    t = np.array([1.0, 2.0, 4.0, 8.0])
    e = 0.5 / t
    v, extra = S.interp_loglog(t, e, 3.0)
    assert v == pytest.approx(0.5 / 3) and not extra
    v, extra = S.interp_loglog(t, e, 32.0)  # extrapolated with the fitted slope -1
    assert v == pytest.approx(0.5 / 32) and extra
    tt, extra = S.time_for_error(t, e, 0.1)
    assert tt == pytest.approx(5.0) and not extra
    tt, extra = S.time_for_error(t, e, 0.01)
    assert tt == pytest.approx(50.0) and extra


def _rec(name, method, time, err, **spec):
    return {"name": name, "spec": {"method": method, **spec}, "time": time,
            "metrics": {"relmse_vs_truth": err}}


def test_aggregate_equal_time_and_equal_error():
    recs = [_rec(f"path-{s}", "path", 0.01 * s, 1.0 / s, spp=s) for s in (4, 16, 64, 256)]
    recs.append(_rec("discrad-a", "discrad", 0.64, 1.0 / 256, resolution=32, sphere_radius=4))
    recs.append(_rec("discrad-b", "discrad", 1.28, 1.0 / 1024, resolution=64, sphere_radius=6))
    agg = S.aggregate(recs)
    runs = {r["name"]: r for r in agg["runs"]}
    # path reaches 1/64 at 0.64 s: discrad-a is 4x better at equal time, 4x faster at equal error
    assert runs["discrad-a"]["equal_time_error_ratio"] == pytest.approx(4.0)
    assert runs["discrad-a"]["equal_error_time_ratio"] == pytest.approx(4.0)
    assert runs["discrad-b"]["equal_time_error_ratio"] == pytest.approx(8.0)
    h = agg["headline"]
    assert h["best_equal_time"]["name"] == "discrad-b"
    assert h["crossover_time"] == pytest.approx(10.24)  # path reaches 1/1024 at 10.24 s
    assert agg["pareto"]["discrad"] == ["discrad-a", "discrad-b"]


def test_crease_split_of_a_cube_not_of_a_plane():
    """The display's crease classes, and the bake's vertices (the same split, in the bake's
    order: by vertex, then first corner; each copy's normal the mean of its faces')."""
    from mitsuba_discrad.compare.methods import bake_vertices
    from mitsuba_discrad.display.subdivide import uniform_subdivide
    from mitsuba_discrad.display.transfer import crease_classes

    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    cls_v, cls_n, inv = crease_classes(V, F)
    assert len(cls_v) == 24 and np.allclose(cls_n[inv], np.repeat(N, 3, axis=0))
    V2, F2, N2 = bake_vertices(V, F)
    assert len(V2) == 24 and np.allclose(np.linalg.norm(N2, axis=1), 1)
    assert np.allclose(V2[F2], V[F]) and np.allclose(N2[F2.ravel()], np.repeat(N, 3, axis=0))
    assert np.all(np.diff(V2 @ [4, 2, 1]) >= 0)  # by vertex (the cube's index 4x + 2y + z)
    Vp, Fp = uniform_subdivide(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]),
                               np.array([[0, 1, 2]]), 0.3)[:2]
    assert len(crease_classes(Vp, Fp)[0]) == len(np.unique(Fp))
    assert len(bake_vertices(Vp, Fp)[0]) == len(np.unique(Fp))


def test_crease_mask_marks_normal_discontinuities():
    from mitsuba_discrad.compare.stability.corners import crease_mask

    n = np.zeros((6, 8, 3))
    n[:, :4, 0] = 1
    n[:, 4:, 1] = 1
    m = crease_mask(n, grow=0)
    assert m[:, 3:5].all() and not m[:, :3].any() and not m[:, 5:].any()


def test_verdicts_come_from_the_numbers():
    from mitsuba_discrad.compare.stability.thin_wall import verdict_thin_wall

    row = {"thickness_voxels": 1, "dark_max_radiance": 0.0, "lit_mean_radiance": 0.5,
           "dark_view_max": 0.0}
    d = {"rows": [dict(row), dict(row, thickness_voxels=0.04)],
         "path_thinnest": {"mean": 0.0, "max": 0.0}}
    assert verdict_thin_wall(d).startswith("No leak")
    d["rows"][1]["dark_max_radiance"] = 0.05
    assert "0.1 of the lit room" in verdict_thin_wall(d)


# ----------------------------------------------------------------------------------------------
# references, runs, sweeps


def test_reference_is_cached(cache, monkeypatch):
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.render import images

    renders = []
    render_image = images.render_image

    def counted(*args, **kw):
        renders.append(1)
        return render_image(*args, **kw)

    monkeypatch.setattr(images, "render_image", counted)
    model = load_scene("cornell-box")
    a = REF.reference_image(model, 8, (12, 10), passes=4)
    assert not a["cached"] and len(renders) == 4
    assert a["image"].shape == (10, 12, 3) and a["variance"].shape == (10, 12, 3)
    assert (a["variance"] >= 0).all() and a["variance"].max() > 0
    b = REF.reference_image(model, 8, (12, 10), passes=4)
    assert b["cached"] and len(renders) == 4  # nothing rendered the second time
    assert np.array_equal(a["image"], b["image"])
    c = REF.reference_image(model, 8, (12, 12), passes=4)  # another resolution: another key
    assert not c["cached"] and len(renders) == 8
    assert len(list((cache / "references").glob("*.json"))) == 2


def _tiny_reference(tmp_path, res=(16, 16)):
    from mitsuba_discrad import load_scene
    from mitsuba_discrad.compare.references import write_reference

    model = load_scene("cornell-box")
    ref = REF.reference_image(model, 16, res, passes=4)
    return write_reference(ref, tmp_path / "ref.exr")


def test_sweep_on_a_two_worker_local_cluster(tmp_path, cache):
    ref = _tiny_reference(tmp_path)
    tasks = [{"name": f"path-{spp}", "scene": "cornell-box", "res": [16, 16],
              "spec": {"method": "path", "spp": spp}, "seed": 100 + spp,
              "reference": {"exr": ref["exr"], "var": ref["var"]},
              "out_dir": str(tmp_path / "runs")} for spp in (1, 4)]
    recs = S.run_tasks(tasks, workers=2)
    assert [r["name"] for r in recs] == ["path-1", "path-4"]
    for r in recs:
        assert (tmp_path / "runs" / f"{r['name']}.exr").is_file()
        assert r["metrics"]["relmse"] > 0 and r["time"] > 0
    on_disk = S.read_records(tmp_path / "runs")  # aggregation reads what the tasks wrote
    assert [r["name"] for r in on_disk] == ["path-1", "path-4"]
    assert on_disk[0]["metrics"]["relmse"] > on_disk[1]["metrics"]["relmse"]
    curve = S.aggregate(on_disk)["curves"]["path"]  # sorted by time (tiny runs: any order)
    assert sorted(p["name"] for p in curve) == ["path-1", "path-4"]


def test_every_method_runs_in_process(tmp_path, cache):
    """Each method's brightness against a 16 spp reference (its mean has 5% noise).  Measured
    with the test's seeds 0, 1, 2: discrad 1.014, bake 0.812, ptracer 1.005; over 16 other
    render seeds discrad 1.01 +- 0.21, bake 0.98 +- 0.22 (2 spp on 16x16: direct light is
    noisy), ptracer 1.02 +- 0.022.  Allowed: 3x that spread (in discrad and bake it catches a
    factor 2 too bright and a factor pi either way; in ptracer a 7% error)."""
    from mitsuba_discrad.compare.methods import run_task

    ref = _tiny_reference(tmp_path)
    specs = [{"method": "discrad", "resolution": 10, "sphere_radius": 2.0, "spp": 2,
              "mesh": "uniform", "max_edge": 4.0},
             {"method": "bake", "samples": 2, "mesh_resolution": 6, "spp": 2},
             {"method": "ptracer", "spp": 2}]
    allowed = [0.65, 0.65, 0.07]  # |brightness ratio - 1|
    for i, spec in enumerate(specs):
        rec = run_task({"name": f"run-{i}", "scene": "cornell-box", "res": [16, 16],
                        "spec": spec, "seed": i, "warm_up": False,
                        "reference": {"exr": ref["exr"], "var": ref["var"]},
                        "out_dir": str(tmp_path / "runs")})
        assert rec["time"] == pytest.approx(rec["seconds"]["total"])
        assert abs(rec["metrics"]["brightness_ratio"] - 1) < allowed[i], (spec, rec["metrics"])
        assert json.loads((tmp_path / "runs" / f"run-{i}.json").read_text())["name"] == \
            f"run-{i}"
    assert rec["spec"]["method"] == "ptracer"


def test_spec_solve_and_mesh_parameters_reach_the_solve(monkeypatch):
    """Every field of Params and MeshParams is settable in a comparison spec."""
    import dataclasses

    from mitsuba_discrad.compare import methods
    from mitsuba_discrad.display import meshes
    from mitsuba_discrad.solve import pipeline

    assert {f.name for f in dataclasses.fields(pipeline.Params)} == set(methods.SOLVE_KEYS)
    assert {f.name for f in dataclasses.fields(meshes.MeshParams)} == set(methods.MESH_KEYS)
    seen = {}

    class Stop(Exception):
        pass

    def solve_scene(model, params):
        seen["params"] = params
        raise Stop

    monkeypatch.setattr(pipeline, "solve_scene", solve_scene)
    spec = {"method": "discrad", "resolution": 10, "footprint": 0, "line_spacing": 0.5,
            "seed": 3, "max_memory": 1 << 30, "transport": "sphere", "spp": 2}
    with pytest.raises(Stop):
        methods.solve_discrad(None, spec)
    p = seen["params"]
    assert (p.footprint, p.line_spacing, p.seed, p.max_memory) == (0, 0.5, 3, 1 << 30)
    assert p.method == "sphere" and p.resolution == 10


def test_in_process_comparison_writes_no_ply(tmp_path, cache, monkeypatch):
    """discrad's and the bake's meshes are bound in memory: no PLY file is written."""
    import tempfile

    from mitsuba_discrad.solution import format as solution_format

    def no_ply(*args, **kw):
        raise AssertionError("a PLY file was written")

    monkeypatch.setattr(solution_format, "write_ply", no_ply)
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))  # temporary files: here
    out = tmp_path / "cmp"
    r = CliRunner().invoke(main, [
        "compare", "cornell-box", "--res", "12x12", "--ref-spp", "4", "--discrad", "8x2u",
        "--discrad-spp", "1", "--path-spp", "1,2", "--bake-samples", "1",
        "--bake-mesh-resolution", "4", "--methods", "discrad,path,bake", "--workers", "0",
        "--no-plots", "-o", str(out), "--json", "--quiet"])
    assert r.exit_code == 0, r.output
    names = {x["name"] for x in json.loads(r.stdout)["runs"]}
    assert {"discrad-r8-R2-uniform", "bake-00001"} <= names
    assert not list(tmp_path.rglob("*.ply"))


def test_cli_reference_writes_and_caches(tmp_path, cache):
    out = tmp_path / "r.exr"
    args = ["reference", "cornell-box", "--spp", "4", "--res", "8x8", "-o", str(out), "--json",
            "--quiet"]
    r1 = CliRunner().invoke(main, args)
    assert r1.exit_code == 0, r1.output
    a = json.loads(r1.stdout)
    assert not a["cached"] and out.is_file() and (tmp_path / "r.var.exr").is_file()
    r2 = CliRunner().invoke(main, args)
    b = json.loads(r2.stdout)
    assert b["cached"] and b["mean"] == a["mean"]
    bad = CliRunner().invoke(main, ["reference", "cornell-box", "--spp", "0", "-o", str(out)])
    assert bad.exit_code == 2


def test_cli_compare_json_on_a_tiny_configuration(tmp_path, cache):
    out = tmp_path / "cmp"
    r = CliRunner().invoke(main, [
        "compare", "cornell-box", "--res", "16x16", "--ref-spp", "16", "--discrad", "8x2u,10x2u",
        "--discrad-spp", "2", "--path-spp", "1,4", "--methods", "discrad,path",
        "--workers", "0", "--no-plots", "-o", str(out), "--json", "--quiet"])
    assert r.exit_code == 0, r.output
    o = json.loads(r.stdout)
    names = [x["name"] for x in o["runs"]]
    assert {"discrad-r8-R2-uniform", "discrad-r10-R2-uniform", "path-00001", "path-00004",
            "path-equal-time"} == set(names)
    for x in o["runs"]:
        assert x["time"] > 0 and x["relmse"] is not None and 0 <= x["flip"] <= 1
    h = o["headline"]
    assert h["equal_time_error_ratio"] > 0 and h["equal_error_time_ratio"] > 0
    saved = json.loads((out / "compare.json").read_text())
    assert len(saved["runs"]) == len(names)
    bad = CliRunner().invoke(main, ["compare", "cornell-box", "--methods", "nope"])
    assert bad.exit_code == 2 and "unknown" in bad.output


def test_cli_report_plot_only_redraws_from_json(tmp_path, cache):
    out = tmp_path / "reports"
    r = CliRunner().invoke(main, [
        "compare", "cornell-box", "--res", "12x12", "--ref-spp", "8", "--discrad", "8x2u",
        "--discrad-spp", "1", "--path-spp", "1,2,4", "--methods", "discrad,path",
        "--workers", "0", "-o", str(out / "cornell-box"), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "equal time" in r.stdout and (out / "cornell-box" / "error_vs_time.png").is_file()
    (out / "cornell-box" / "error_vs_time.png").unlink()
    r = CliRunner().invoke(main, ["report", "cornell-box", "-o", str(out), "--plot-only",
                                  "--no-stability", "--json", "--quiet"])
    assert r.exit_code == 0, r.output
    assert (out / "cornell-box" / "error_vs_time.png").is_file()
    index = (out / "README.md").read_text()
    assert "equal-time error ratio" in index and "cornell-box" in index
    bad = CliRunner().invoke(main, ["report", "-o", str(out), "--only", "nope"])
    assert bad.exit_code == 2
