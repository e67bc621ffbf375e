"""The walkthrough figure (``compare/stability/walkthrough.py``): the camera path, the
equal-time interpolation on a synthetic ladder, the plot step on a synthetic ``data.json``, and
its hybrid settings kept equal to ``discrad render``'s defaults."""

import json

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.compare import stability as ST
from mitsuba_discrad.compare.stability import walkthrough as W
from mitsuba_discrad.compare.stability.config import CONFIG
from mitsuba_discrad.render import images as R


@pytest.fixture(scope="module")
def box():
    return load_scene("cornell-box")


def test_walk_poses_swing_and_dolly_about_the_centre():
    """A camera 2 units in front of the origin looking at it: the ends are turned by -/+ 15
    degrees at the full distance, the middle is straight ahead at (1 - dolly) of it."""
    M = np.eye(4)
    M[:3, 3] = [0.0, 0.0, -2.0]  # looks along +z at the origin, +y up
    P = W.walk_poses(M, [0.0, 0.0, 0.0], 5, degrees=30.0, dolly=0.25)
    assert len(P) == 5
    o = np.array([p[:3, 3] for p in P])
    d = np.linalg.norm(o, axis=1)
    assert d == pytest.approx([2.0, 2 * (1 - 0.25 * np.sin(np.pi / 4)), 1.5,
                               2 * (1 - 0.25 * np.sin(np.pi / 4)), 2.0], abs=1e-9)
    # the camera keeps looking at the centre (it did) and turns by 30 degrees in all
    for p in P:
        f = p[:3, 2]
        assert f @ (-p[:3, 3] / np.linalg.norm(p[:3, 3])) == pytest.approx(1.0, abs=1e-9)
        assert p[:3, 1] == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    assert np.degrees(np.arccos(P[0][:3, 2] @ P[-1][:3, 2])) == pytest.approx(30.0, abs=1e-6)
    one = W.walk_poses(M, [0.0, 0.0, 0.0], 1, degrees=30.0, dolly=0.25)[0]
    assert one[:3, 3] == pytest.approx([0.0, 0.0, -1.5], abs=1e-9)


def test_camera_path_sees_the_inside_of_the_box(box):
    """8 views of the quick preset's path: distinct, in front of the open side (z < 0), and
    every pixel of an 8x8 position AOV hits the box (inside it: 0 < x, y, z < 0.56)."""
    cfg = CONFIG["quick"]["walkthrough"]
    views = W.camera_path(box, 8, cfg)
    o = np.array([v[:3, 3] for v in views])
    assert len({tuple(np.round(x, 6)) for x in o}) == 8
    assert (o[:, 2] < 0).all()
    hits = []
    for M in views:
        s = R.make_sensor(box.mi_scene, (8, 8), 1, 0, to_world=M)
        img, _ = R.render_image(box.mi_scene, {"type": "aov", "aovs": "p:position"}, s, 1, 0)
        p = img.reshape(-1, 3)
        hits.append(np.mean((p > -1e-3).all(1) & (p < 0.56).all(1) & (np.abs(p).sum(1) > 0)))
    assert min(hits) >= 0.8, hits


def _ladder():
    # relMSE = 8e-4 / seconds per frame: a power law of slope -1
    return [{"spp": s, "seconds_per_frame": 0.1 * s / 4, "relmse_vs_truth": 8e-4 / (0.1 * s / 4)}
            for s in (4, 8, 16, 32)]


def test_equal_time_rows_interpolate_log_log_and_flag_extrapolation():
    lad = _ladder()
    rows = W.equal_time_rows([1, 10], [3.0, 3.0], 1e-4, {"path": lad, "path-oidn": lad})
    # N = 10: the ladder spans 1 .. 8 s in total, 3 s inside it: 8e-4 / 0.3 = 2.67e-3
    assert rows[1]["path_relmse"] == pytest.approx(8e-4 / 0.3, rel=1e-9)
    assert rows[1]["ratio_path"] == pytest.approx(8e-4 / 0.3 / 1e-4, rel=1e-9)
    assert not rows[1]["path_extrapolated"]
    # N = 1: 0.1 .. 0.8 s, 3 s beyond it: the power law carries on
    assert rows[0]["path-oidn_relmse"] == pytest.approx(8e-4 / 3.0, rel=1e-6)
    assert rows[0]["path-oidn_extrapolated"]
    assert rows[0]["path_spp_range"] == [4, 32]


def _synthetic(out):
    lad = _ladder()
    frames, totals = [1, 10, 30, 100], [2.0, 2.5, 3.5, 7.0]
    data = {"item": "walkthrough", "title": ST.TITLES["walkthrough"], "preset": "quick",
            "config": dict(CONFIG["quick"]["walkthrough"]), "seconds": 1.0,
            "created": "2000-01-01 00:00:00", "scene": "cornell-box", "resolution": [32, 32],
            "hybrid": W.render_defaults(), "solve_seconds": 1.9,
            "views": [np.eye(4).tolist()] * 3, "ladders": {"path": lad, "path-oidn": lad},
            "rows": W.equal_time_rows(frames, totals, 2e-4, {"path": lad, "path-oidn": lad}),
            "machine": {"cpus": 2, "load_average": [1.0, 1.0, 1.0]}}
    (out / "data.json").write_text(json.dumps(data))
    return data


def test_plot_step_writes_the_chart_and_the_verdict(tmp_path):
    data = _synthetic(tmp_path)
    info = ST.plot("walkthrough", tmp_path)
    assert info["charts"] == ["walkthrough.png"]
    assert (tmp_path / "walkthrough.png").stat().st_size > 10_000
    readme = (tmp_path / "README.md").read_text()
    r30 = data["rows"][2]
    assert f"{r30['ratio_path-oidn']:.2f}x" in readme
    assert ("NOT met" in readme) == (r30["ratio_path-oidn"] < 4)
    table = [x for x in readme.splitlines() if x.startswith("| ")]
    assert len(table) == 1 + 4  # the header, one row per N
    assert ST.folder("walkthrough") == "figure-walkthrough"


def test_hybrid_settings_are_discrad_renders_defaults():
    import click

    from mitsuba_discrad.cli.render import render
    from mitsuba_discrad.render.denoise import denoiser_available

    ctx = click.Context(render)
    d = {p.name: p.get_default(ctx) for p in render.params}
    # the command's None defaults, as it resolves them for the hybrid
    spp = R.DEFAULT_SPP if d["spp"] is None else d["spp"]
    denoise = denoiser_available() if d["denoise"] is None else bool(d["denoise"])
    assert W.render_defaults() == {"spp": spp, "direct": d["direct"], "gather": d["gather"],
                                   "denoise": denoise}
    assert all(p["walkthrough"]["hybrid"] == "defaults" for p in CONFIG.values())
