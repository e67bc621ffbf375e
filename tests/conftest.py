"""Shared fixtures, and the list of heavy tests that get the ``slow`` marker.

``./dev test`` (CI) runs everything; ``-m "not slow"`` is the quick run.  The variant is the
package's choice: no test module sets one.
"""

import pytest

import mitsuba_discrad  # noqa: F401  (chooses the variant before any test imports mitsuba)

# Tests over ~2 s, as ``file::function`` (every parametrisation) or ``file::function[id]``.
# Seconds from ``pytest --durations=0`` on 2 cores, llvm_ad_rgb, warm kernel cache (a cold cache
# adds several seconds to the first test that compiles a kernel).
SLOW = {
    "test_gather.py::test_sky_light_through_a_masks_holes": 2.0,
    "test_caustic_map.py::test_display_meshes_take_the_caustic_from_the_map": 5.1,
    "test_quality.py::test_estimate_within_a_factor_2_of_the_true_error": 10.0,  # cold: +25 s
    "test_sphere_transport.py::test_plates_view_factor[48-4-plates-perpendicular-0.20004]": 11.0,
    "test_sphere_transport.py::test_plates_view_factor[48-4-plates-0.19982]": 5.9,
    "test_sphere_transport.py::test_agrees_with_lines_on_cornell_box": 4.3,
    "test_solve.py::test_cornell_box_matches_path_tracer": 6.1,
    "test_solve.py::test_shape_radiance_keeps_an_emitters_own_radiance": 7.5,  # cold; warm 0.6
    "test_solve.py::test_closed_two_sided_shell_does_not_leak[48-lines]": 2.9,
    "test_solve.py::test_closed_two_sided_shell_does_not_leak[48-sphere]": 2.1,
    "test_solve.py::test_plates_view_factor": 2.7,  # each of the two
    "test_solution.py::test_solve_user_errors_exit_2[args4-transfer-radius]": 4.6,
    "test_compare.py::test_cli_report_plot_only_redraws_from_json": 4.1,
    "test_compare.py::test_sweep_on_a_two_worker_local_cluster": 2.1,
    "test_compare.py::test_in_process_comparison_writes_no_ply": 3.6,
    "test_plastic.py::test_plastic_cornell_box_matches_path_tracer": 3.3,
    "test_integrators.py::test_mirror_sphere_shows_reflections": 2.2,
    "test_robustness.py::test_scene_solves_and_renders": 4.0,  # each: two CLI processes
    "test_caustics.py::test_window_pane_transmits_the_sun": 6.2,
    "test_caustics.py::test_specular_cornell_box_brightness": 30.0,  # cold reference: +60 s
    "test_bundled_scenes.py::test_new_scene_like_path_low_res": 3.8,  # each of the five
    "test_denoise.py::test_denoising_lowers_the_error_of_a_noisy_path_image": 3.2,
    "test_denoise.py::test_render_denoise_writes_the_denoised_image": 2.3,
    "test_denoise.py::test_the_blend_is_never_much_worse_than_noisy_or_denoised": 5.8,  # loaded
    "test_gather_glossy.py::test_gather_sees_a_spot_on_rough_metal": 12.2,  # under load
    "test_gather.py::test_cornell_box_gather_brightness_like_path": 3.5,
    "test_walkthrough.py::test_plot_step_writes_the_chart_and_the_verdict": 3.5,  # matplotlib
    "test_modes_report.py::test_tiny_ladder_real_values": 4.1,  # 15 s under load
    "test_outside_batch2.py::test_outside_scene_like_path[instances]": 2.3,
    "test_principled.py::test_metallic_principled_sphere_like_path": 1.8,
}


def pytest_collection_modifyitems(config, items):
    """Mark the tests in :data:`SLOW`; an entry naming no test of a collected module fails."""
    seen, modules = set(), {}
    for item in items:
        modules[item.path.name] = getattr(item, "module", None)
        fn = getattr(item, "originalname", item.name)
        for key in (f"{item.path.name}::{item.name}", f"{item.path.name}::{fn}"):
            if key in SLOW:
                item.add_marker(pytest.mark.slow)
                seen.add(key)
    picked = any("::" in str(a) for a in config.args)  # single tests named on the command line
    for key in sorted(set(SLOW) - seen):
        file, name = key.split("::")
        if file in modules and (not hasattr(modules[file], name.split("[")[0])
                                or ("[" in name and not picked)):
            raise pytest.UsageError(f"conftest.SLOW names no test: {key}")


@pytest.fixture(scope="session")
def mi():
    import mitsuba

    return mitsuba
