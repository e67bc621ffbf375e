"""Quality levels and the solve's error estimate (:mod:`mitsuba_discrad.solve.quality`)."""

import pytest
from click.testing import CliRunner

from mitsuba_discrad import load_scene
from mitsuba_discrad.cli import main
from mitsuba_discrad.solve import quality as Q
from mitsuba_discrad.solve.pipeline import Params


@pytest.fixture(scope="module")
def cbox():
    return load_scene("cornell-box")


def test_levels_map_to_params_monotonically(cbox):
    """draft <= default <= high in voxels and direct samples, and in the work of the line
    set-up (elements x directions: resolution^2 x the direction count); R itself need not
    grow (``high`` takes R 4 at 192 voxels, where the voxel bounds the error: see
    :data:`~mitsuba_discrad.solve.quality.LEVELS`).  ``default`` on the Cornell box (light 13
    voxels wide at 64) is today's default solve."""
    from mitsuba_discrad.transport.directions import direction_count

    ps = [Q.choose_params(cbox, q) for q in Q.QUALITIES]
    keys = ("resolution", "direct_samples")
    for a, b in zip(ps, ps[1:], strict=False):
        assert all(getattr(a, k) <= getattr(b, k) for k in keys)
        assert a.resolution < b.resolution
        assert (a.resolution ** 2 * direction_count(a.sphere_radius)
                < b.resolution ** 2 * direction_count(b.sphere_radius))
    d, today = ps[1], Params()
    assert (d.resolution, d.sphere_radius, d.direct_samples) == \
        (today.resolution, today.sphere_radius, today.direct_samples)


def test_small_light_refines_the_voxel():
    """The room's lamp (sqrt(area) 0.157 m in a 4 m room) is 2.5 voxels wide at 64: the level
    refines to 4 voxels across it (102), never past 2x the level."""
    room = load_scene("room")
    p = Q.choose_params(room, "default")
    f = Q.scene_features(room)
    assert p.resolution == 102
    assert f["smallest_emitter"] / (f["longest_side"] / p.resolution) >= Q.EMITTER_VOXELS
    assert Q.choose_params(room, "high").resolution == Q.LEVELS["high"].resolution  # 192 > 102


def test_unknown_level_names_the_parameter(cbox):
    from mitsuba_discrad.errors import ParameterError

    with pytest.raises(ParameterError, match="ultra"):
        Q.choose_params(cbox, "ultra")


def test_estimate_within_a_factor_2_of_the_true_error(cbox):
    """Cornell box at resolution 24, R 3 (estimate from a solve at 12 with rotated directions)
    against path's per-shape means (2^18 samples per shape, cached; its standard error is at
    most 0.39% of the mean, left-out channels above 1%).  Measured: true largest error 1.82%
    (back wall R), estimate 1.84% (short block G): x1.01; the factor 2 the issue asks for is
    the tolerance (``reports/figure-error-estimate/``)."""
    from mitsuba_discrad.compare.stability.error_estimate import (
        cached_shape_radiance,
        true_errors,
    )
    from mitsuba_discrad.solve.pipeline import solve_scene

    ref = cached_shape_radiance(cbox, 1 << 18)
    r = solve_scene(cbox, Params(resolution=24, sphere_radius=3.0, direct_samples=64))
    e = Q.error_estimate(cbox, r)
    true = Q.largest(true_errors(r, ref, 0.01))
    assert e["coarse_resolution"] == 12 and e["cost"] > 0
    assert 0.5 <= e["max"] / true["value"] <= 2.0, (e["max"], true)
    assert set(e["per_shape"]) == {s.id for s in cbox.shapes}


@pytest.mark.parametrize("args, msg", [
    (["--quality", "ultra"], "ultra"),
    (["--target-error", "0"], "--target-error"),
    (["--target-error", "1.5"], "--target-error"),
    (["--target-error", "lots"], "lots"),
    (["--quality", "high", "--resolution", "32"], "--resolution"),
    (["--quality", "draft", "--target-error", "0.01"], "exclude"),
])
def test_quality_flags_bad_values_exit_2(tmp_path, args, msg):
    res = CliRunner().invoke(main, ["solve", "furnace", "-o", str(tmp_path / "s"), "--quiet",
                                    *args])
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and msg in lines[0], res.output
    assert not (tmp_path / "s").exists()
