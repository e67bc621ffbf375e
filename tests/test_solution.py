"""discrad solve: JSON contract, solution directory, atomic writes, checks on read."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mitsuba_discrad import SolutionError, load_scene
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.solution import format as solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

KEYS = {"method", "solver", "resolution", "elements", "directions", "iterations", "residual",
        "residuals", "seconds", "memory_bytes", "shapes"}


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("sol") / "furnace"
    res = CliRunner().invoke(main, ["solve", "furnace", "-o", str(out), "--resolution", "16",
                                    "--sphere-radius", "3", "--json", "--quiet",
                                    "--tol", "1e-6", "--direct", "discrete"])
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_solve_json_contract(solved):
    out, info = solved
    assert KEYS <= info.keys()
    assert {"voxelise", "solve"} <= info["seconds"].keys()
    assert len(info["residuals"]) == info["iterations"] and info["residual"] < 1e-6
    assert [s["id"] for s in info["shapes"]] == [f"wall-{i}" for i in range(6)]
    for s in info["shapes"]:
        np.testing.assert_allclose(s["mean_radiance"], 2.0, rtol=5e-3)
        assert abs(s["area"] - 1.0) < 1e-9


def test_solve_seconds_cover_every_stage(solved):
    """``seconds`` accounts for the whole command: the solve's stages, the display meshes and
    the solution files add up to ``total``, which the command's wall time bounds."""
    _, info = solved
    sec = info["seconds"]
    assert {"load", "voxelise", "transport", "solve", "meshes", "write"} <= sec.keys()
    parts = [v for k, v in sec.items() if k not in ("total", "solve_total", "command",
                                                     "startup")]
    assert sec["total"] == pytest.approx(sum(parts), rel=1e-9)
    assert sec["total"] > sec["solve_total"]
    assert sec["total"] <= sec["command"] < sec["total"] + 0.5
    assert sec["startup"] is None or sec["startup"] >= 0


def test_render_seconds_cover_every_stage(solved, tmp_path):
    """``render --json`` ``seconds`` likewise: the scene, the solution bound to it, the render,
    AOVs + denoiser and the files add up to ``total``, which the command's wall time bounds."""
    out, _ = solved
    res = CliRunner().invoke(main, ["render", "furnace", "--solution", str(out), "--res",
                                    "16x16", "--spp", "2", "-o", str(tmp_path / "f.exr"),
                                    "--json"])
    assert res.exit_code == 0, res.output
    sec = json.loads(res.stdout)["seconds"]
    assert {"load", "bind", "render", "write"} <= sec.keys()
    parts = [v for k, v in sec.items() if k not in ("total", "command", "startup")]
    assert sec["total"] == pytest.approx(sum(parts), rel=1e-9)
    assert sec["total"] <= sec["command"] < sec["total"] + 0.5
    assert sec["startup"] is None or sec["startup"] >= 0


def test_solution_directory(solved):
    out, info = solved
    manifest = solution.read_manifest(out, scene=load_scene("furnace"))
    assert manifest["params"]["resolution"] == 16
    el = solution.read_elements(out)
    assert el["L"].shape == (info["elements"], 3)
    assert not any(p.name.startswith(".") for p in out.parent.iterdir())  # no temp left


def test_mismatched_scene_is_refused(solved):
    out, _ = solved
    with pytest.raises(SolutionError, match="another scene"):
        solution.read_manifest(out, scene=load_scene("furnace", rho=0.7))


def test_corrupt_solution_is_refused(solved, tmp_path):
    import shutil

    out, _ = solved
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    with open(bad / "elements.npz", "r+b") as f:
        f.seek(100)
        f.write(b"garbage")
    with pytest.raises(SolutionError, match="corrupt"):
        solution.read_manifest(bad)
    (bad / "solution.json").write_text("{not json")
    with pytest.raises(SolutionError, match="corrupt"):
        solution.read_manifest(bad)
    with pytest.raises(SolutionError, match="not a solution"):
        solution.read_manifest(tmp_path)


def test_interrupted_write_leaves_old_solution(solved, tmp_path, monkeypatch):
    import shutil

    out, _ = solved
    target = tmp_path / "sol"
    shutil.copytree(out, target)
    before = (target / "solution.json").read_text()
    r = solve_scene("furnace", Params(resolution=8, sphere_radius=2))

    def boom(path):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        solution.write(r, target, extra_files={"late.bin": boom})
    assert (target / "solution.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sol"]


@pytest.mark.parametrize("args, msg", [
    (["--method", "marching"], "marching"),
    (["--resolution", "1"], "resolution"),
    (["--sphere-radius", "0.5"], "sphere-radius"),
    (["--max-memory", "0.0001"], "GiB"),
    (["--transfer-radius", "0"], "transfer-radius"),
    (["--footprint", "-1"], "footprint"),
])
def test_solve_user_errors_exit_2(tmp_path, args, msg):
    res = CliRunner().invoke(main, ["solve", "furnace", "-o", str(tmp_path / "s"), "--quiet",
                                    *args])
    assert res.exit_code == 2, res.output
    assert msg in res.output
