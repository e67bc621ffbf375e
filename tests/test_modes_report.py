"""The render-modes figure (compare/modes.py): Pareto fronts per mode and the crossover check.

The analysis is checked on hand-made runs with known answers; one tiny real ladder (cornell-box
32x32, reference 1024 spp, solves at voxel resolution 12 and 16) checks that the stored numbers
are real and that the fronts and the crossover check follow from them alone.  Tolerances from
measured values: path's relMSE at 32x32 fell 56x from 4 to 256 spp (ideal 64x), so 4 -> 1024
spp must fall at least 50x; every hybrid run's brightness was 0.98-1.01x the reference's as it
is and 0.92-1.01x denoised (OIDN darkens a 32 px image), so within 15%.
"""

import json

import numpy as np
import pytest

from mitsuba_discrad.compare import modes
from mitsuba_discrad.compare.presets import MODE_LADDERS


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("DISCRAD_CACHE", str(d))
    return d


def _run(label, t, e, kind="hybrid", spp=1):
    return {"label": label, "time": t, "error": e, "kind": kind, "spp": spp}


def _path(times_errors):
    out = []
    for spp, (t, e) in times_errors.items():
        out.append(_run("path", t, e, "peer", spp))
        out.append(_run("path + OIDN", t * 1.2, e / 8, "peer", spp))
    return out


def test_fronts_keep_only_runs_no_faster_run_beats():
    runs = [_run("a", 1.0, 1e-2), _run("a", 2.0, 2e-2), _run("a", 3.0, 5e-3),
            _run("b", 0.5, 1e-1), _run("a", 4.0, 5e-3)]
    f = modes.fronts(runs)
    assert f == {"a": [0, 2], "b": [3]}


def test_crossover_check_on_known_numbers():
    # path: error 1 / t (t = spp / 100); hybrid: 2e-3 from 1 s on (bias), 1e-3 from 5 s on
    runs = _path({s: (s / 100, 100 / s) for s in (4, 16, 64, 256, 1024, 4096)})
    runs += [_run("radiosity g0", 1.0, 2e-3), _run("render g4", 5.0, 1e-3)]
    c = modes.crossover_check(runs)
    by = {r["spp"]: r for r in c["rungs"]}
    assert by[4]["vs_path"] == "no run" and by[64]["vs_path"] == "no run"
    assert by[256]["hybrid_error"] == 2e-3 and by[256]["vs_path"] == "wins"
    assert by[256]["ratio_path"] == pytest.approx((100 / 256) / 2e-3)
    assert by[1024]["hybrid_error"] == 1e-3 and by[1024]["vs_path"] == "wins"
    assert by[4096]["vs_path"] == "wins"  # path 100 / 4096 = 2.4e-2 > 1e-3
    assert c["crossover_vs_path"] is None and c["no_crossover"] is True
    # path + OIDN (8x lower error at 1.2x the time: 0.15 / t) stays above 1e-3 up to 41 s
    assert c["crossover_vs_path_oidn"] is None
    # path's error 10 / t^2 drops below a hybrid bias of 1e-2 at t = sqrt(1000) = 31.6 s (the
    # grid: 96 log-spaced times from 1 s to 41 s, 4% apart); path + OIDN's 1.8 / t^2 at 13.4 s
    runs2 = _path({s: (s / 100, 1e5 / s ** 2) for s in (4, 16, 64, 256, 1024, 4096)})
    runs2 += [_run("render g4", 1.0, 1e-2)]
    c2 = modes.crossover_check(runs2)
    assert c2["no_crossover"] is False
    assert c2["crossover_vs_path"] == pytest.approx(np.sqrt(1000), rel=0.05)
    assert c2["crossover_vs_path_oidn"] == pytest.approx(np.sqrt(180), rel=0.05)
    verdicts = {r["spp"]: r["vs_path"] for r in c2["rungs"]}
    assert verdicts[1024] == "wins" and verdicts[4096] == "loses"


def test_a_hybrid_that_starts_above_path_is_not_a_pass():
    # path 1 / t; the hybrid 2 at 1 s (above path's 1), 1e-3 from 3 s on: it catches up at 3 s
    runs = _path({s: (s / 100, 100 / s) for s in (4, 16, 64, 256, 1024)})
    runs += [_run("radiosity g0", 1.0, 2.0), _run("render g4", 3.0, 1e-3)]
    c = modes.crossover_check(runs)
    d = c["dense_vs_path"]
    assert c["no_crossover"] is False and c["crossover_vs_path"] is None
    assert d["catch_up"] == pytest.approx(3.0, rel=0.05) and not d["never_below"]
    assert d["losing"][0][0] == pytest.approx(1.0)
    assert {r["spp"]: r["vs_path"] for r in c["rungs"]}[256] == "loses"  # 2.56 s: 2 > 0.39
    assert "from 3" in modes._dense_words(d)


def test_no_hybrid_run_within_path_ladder_is_not_a_pass():
    runs = _path({4: (0.04, 1.0), 16: (0.16, 0.25)}) + [_run("render g1", 1.0, 1e-3)]
    c = modes.crossover_check(runs)
    assert c["no_crossover"] is None
    assert "Not tested" in modes.verdict_modes({
        "runs": runs, "crossover": c, "reference": {"spp": 8, "relmse_noise": 0.0},
        "cpu_count": 2, "load_average": [1.0, 1.0]})


def test_tiny_ladder_real_values(tmp_path, cache):
    cfg = dict(MODE_LADDERS["tiny"], path=[4, 16, 64, 1024])
    d = modes.compute_modes("modes-cornell-box", tmp_path / "fig", "tiny", cfg, log=lambda s: 0)
    runs = d["runs"]
    path = sorted((r for r in runs if r["label"] == "path"), key=lambda r: r["spp"])
    assert path[0]["error"] / path[-1]["error"] > 50  # ~1 / spp
    hyb = [r for r in runs if r["kind"] == "hybrid"]
    # 2 solves x 2 spp radiosity g0 + 1 solve x 2 spp render g1, each noisy and denoised
    assert len(hyb) == 12
    assert {r["label"] for r in hyb} == {"radiosity g0", "radiosity g0 + OIDN", "render g1",
                                          "render g1 + OIDN"}
    for r in hyb:
        assert 0.85 < r["brightness"] < 1.15
        assert r["time"] > r["seconds"]["solve"] > 0
        if r["denoise"]:
            assert r["time"] > r["seconds"]["render"] + r["seconds"]["aovs"]
    assert d["reference"]["relmse_noise"] > 0
    # every run is timed twice (the peers before and after the hybrid, the hybrid's ladder
    # twice), the fastest kept
    for r in runs:
        assert len(r["times"]) == 2 and r["time"] == min(r["times"])
    # the stored data re-derive the same fronts and check; every front is monotone
    data = json.loads((tmp_path / "fig" / "data.json").read_text())
    again = modes.analyse(data["runs"])
    assert again["fronts"] == data["fronts"]
    assert again["crossover"] == data["crossover"]
    for idx in data["fronts"].values():
        t = [data["runs"][i]["time"] for i in idx]
        e = [data["runs"][i]["error"] for i in idx]
        assert np.all(np.diff(t) >= 0) and np.all(np.diff(e) < 0)
    # each rung's verdict follows from the stored errors
    for r in data["crossover"]["rungs"]:
        if r["hybrid_run"] is not None:
            h = data["runs"][r["hybrid_run"]]
            assert h["time"] <= r["time"]
            assert r["vs_path"] == ("wins" if h["error"] < r["path_error"] else "loses")
    info = modes.plot("modes-cornell-box", tmp_path / "fig")
    assert (tmp_path / "fig" / "modes.png").stat().st_size > 10000
    assert info["charts"] == ["modes.png"]


def test_report_knows_the_modes_items():
    from click.testing import CliRunner

    from mitsuba_discrad.cli.app import main

    r = CliRunner().invoke(main, ["report", "--only", "modes-nowhere", "-o", "unused"])
    assert r.exit_code == 2
    assert "modes-cornell-box" in r.output and "modes-room" in r.output
