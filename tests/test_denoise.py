"""The denoised path tracer (Mitsuba ``path`` + albedo/normal AOVs + Intel Open Image Denoise):
the library (``render/denoise.py``), the ``path-oidn`` comparison method, ``discrad render
--denoise`` and its errors."""

import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from mitsuba_discrad import load_scene
from mitsuba_discrad.cli.app import main
from mitsuba_discrad.compare import metrics as M
from mitsuba_discrad.compare import references as REF
from mitsuba_discrad.errors import DiscradError
from mitsuba_discrad.render import denoise as D
from mitsuba_discrad.render import images as R


@pytest.fixture(scope="module")
def box():
    return load_scene("cornell-box")


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("DISCRAD_CACHE", str(d))
    return d


@pytest.fixture()
def no_pyoidn(monkeypatch):
    """``import pyoidn`` raises ImportError (as when it is not installed)."""
    monkeypatch.setitem(sys.modules, "pyoidn", None)


def test_aov_images_are_albedo_and_unit_normals(box):
    sensor = R.make_sensor(box.mi_scene, (24, 16), 4, 0)
    albedo, normal, seconds = D.aov_images(box.mi_scene, sensor, 4, 0)
    assert albedo.shape == normal.shape == (16, 24, 3) and seconds > 0
    assert albedo.dtype == np.float32 and 0 <= albedo.min() and albedo.max() <= 1
    # the box fills the view: every pixel has a surface, its normal (pixel mean) near unit
    length = np.linalg.norm(normal, axis=2)
    assert np.median(length) == pytest.approx(1.0, abs=1e-3)


def test_denoising_lowers_the_error_of_a_noisy_path_image(box):
    """Cornell box 64x64, path at 4 spp against a 512-spp path reference (its own noise
    subtracted): relMSE 4.3e-2 noisy, denoised 3.8-6.4x lower over seeds 0-11 (mean 4.8; seed 0:
    4.6).  At 32x32 OIDN gains nothing (0.5-1.6x): too few pixels per feature.  (256x256, 2048
    spp reference: 36x at 4 spp, 30x at 16, 17x at 64, 9x at 256.)"""
    res = (64, 64)
    ref = REF.reference_image(box, 512, res, cache=False)
    noise = M.reference_noise(ref["image"], ref["variance"])
    r = D.denoised_path(box.mi_scene, res, 4, seed=0)
    assert set(r["seconds"]) == {"render", "aovs", "denoise", "total"}
    assert r["seconds"]["total"] == pytest.approx(
        r["seconds"]["render"] + r["seconds"]["aovs"] + r["seconds"]["denoise"])
    plain, _ = R.render_image(box.mi_scene, R.integrator_dict("path"),
                              R.make_sensor(box.mi_scene, res, 4, 0), 4, 0)
    np.testing.assert_array_equal(r["noisy"], plain)  # the colour is path's own image
    noisy = M.relmse(r["noisy"], ref["image"]) - noise
    denoised = M.relmse(r["image"], ref["image"]) - noise
    assert noisy / denoised > 2.5, (noisy, denoised)
    assert abs(M.brightness_ratio(r["image"], ref["image"]) - 1) < 0.05


def test_path_oidn_method_runs_and_records_its_time_breakdown(tmp_path, cache, box):
    from mitsuba_discrad.compare.methods import METHODS, run_spec, run_task
    from mitsuba_discrad.compare.presets import PRESETS, build_specs, spec_name

    assert "path-oidn" in METHODS
    out = run_spec(box, {"method": "path-oidn", "spp": 2}, (16, 16), seed=1)
    assert out["image"].shape == (16, 16, 3) and out["stats"]["samples"] == 2 * 16 * 16
    ref = REF.write_reference(REF.reference_image(box, 16, (16, 16), passes=4),
                              tmp_path / "ref.exr")
    spec = {"method": "path-oidn", "spp": 4}
    rec = run_task({"name": spec_name(spec), "scene": "cornell-box", "res": [16, 16],
                    "spec": spec, "seed": 3, "reference": {"exr": ref["exr"], "var": ref["var"]},
                    "out_dir": str(tmp_path / "runs")})
    s = rec["seconds"]
    assert set(s) == {"render", "aovs", "denoise", "total"} and min(s.values()) > 0
    assert rec["time"] == pytest.approx(s["render"] + s["aovs"] + s["denoise"])
    assert rec["metrics"]["relmse"] > 0
    saved = json.loads((tmp_path / "runs" / "path-oidn-00004.json").read_text())
    assert saved["seconds"] == s
    specs = build_specs(PRESETS["quick"], ("path-oidn",))
    assert [x["spp"] for x in specs] == [4, 16, 64, 256]


def test_the_second_headline_is_discrad_against_path_oidn():
    from mitsuba_discrad.compare.index import peer_headline
    from mitsuba_discrad.compare.report import summarize_peer

    def rec(name, method, t, e, **spec):
        return {"name": name, "time": t, "spec": {"method": method, **spec},
                "metrics": {"relmse_vs_truth": e}}

    records = [rec("path-oidn-00004", "path-oidn", 1.0, 4e-3, spp=4),
               rec("path-oidn-00016", "path-oidn", 4.0, 1e-3, spp=16),
               rec("path-00004", "path", 1.0, 4e-2, spp=4),
               rec("path-00016", "path", 4.0, 1e-2, spp=16),
               rec("d", "discrad", 2.0, 1e-3, resolution=8, sphere_radius=2.0)]
    p = summarize_peer(records)
    # path + OIDN at 2 s on its power law (error ~ 1/t): 2e-3, twice discrad's
    assert p["discrad_run"] == "d" and p["baseline"] == "path-oidn"
    assert p["equal_time_error_ratio"] == pytest.approx(2.0)
    assert p["equal_error_time_ratio"] == pytest.approx(2.0)
    lines = "\n".join(peer_headline(p))
    assert "equal-time error ratio vs path + OIDN" in lines and "**2.00**" in lines
    assert summarize_peer(records[2:]) is None and peer_headline(None) == []


def test_render_denoise_writes_the_denoised_image(tmp_path):
    """``--denoise`` (the default where pyoidn is installed) and ``--no-denoise``."""
    sol = tmp_path / "sol"
    r = CliRunner().invoke(main, ["solve", "cornell-box", "-o", str(sol), "--resolution", "12",
                                  "--sphere-radius", "2", "--quiet"])
    assert r.exit_code == 0, r.output
    # the radiosity's light (nearly noise-free at 4 spp): denoising keeps the image's mean
    args = ["render", "cornell-box", "--solution", str(sol), "--res", "32x32", "--spp", "4",
            "--direct", "radiosity", "--gather", "0"]
    plain = CliRunner().invoke(main, [*args, "--no-denoise", "-o", str(tmp_path / "plain.exr"),
                                      "--json"])
    assert plain.exit_code == 0, plain.output
    r = CliRunner().invoke(main, [*args, "--denoise", "-o", str(tmp_path / "d.exr"), "--json"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    assert info["denoised"] and info["seconds"]["aovs"] > 0 and info["seconds"]["denoise"] > 0
    assert not json.loads(plain.stdout)["denoised"]
    img, noisy = R.read_exr(tmp_path / "d.exr"), R.read_exr(tmp_path / "plain.exr")
    assert img.shape == noisy.shape == (32, 32, 3) and (tmp_path / "d.png").is_file()
    assert not np.array_equal(img, noisy)
    assert abs(img.mean() / noisy.mean() - 1) < 0.05  # denoising keeps the brightness


def test_missing_pyoidn_is_one_error_line(tmp_path, no_pyoidn):
    with pytest.raises(DiscradError, match="pip install pyoidn"):
        D.denoise(np.ones((4, 4, 3), np.float32))
    sol = tmp_path / "sol"
    r = CliRunner().invoke(main, ["solve", "cornell-box", "-o", str(sol), "--resolution", "8",
                                  "--sphere-radius", "2", "--quiet"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["render", "cornell-box", "--solution", str(sol), "--res",
                                  "8x8", "--spp", "1", "--denoise", "-o", str(tmp_path / "d.exr")])
    assert r.exit_code == 2 and "Traceback" not in r.output and r.stdout == ""
    errors = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(errors) == 1 and errors[0].startswith("error: denoising needs the pyoidn"), errors
    assert not (tmp_path / "d.exr").exists()


def test_oidn_errors_become_one_discrad_error():
    color = np.ones((8, 8, 3), np.float32)
    with pytest.raises(DiscradError) as ex:
        D.denoise(color, np.ones((4, 4, 3), np.float32), np.ones((4, 4, 3), np.float32))
    assert str(ex.value).startswith("OIDN denoising failed: ") and "\n" not in str(ex.value)
    with pytest.raises(DiscradError, match="needs the albedo"):
        D.denoise(color, None, color)
    out = D.denoise(np.full((8, 8, 3), np.nan, np.float32))  # NaN is set to 0 first
    assert np.isfinite(out).all()


def test_split_spp_gives_two_halves_of_the_samples():
    assert R.split_spp(64) == (32, 32) and R.split_spp(5) == (3, 2) and R.split_spp(2) == (1, 1)
    assert R.split_spp(1) is None


def _noisy_halves(I, sigma_half, seed=0):
    rng = np.random.default_rng(seed)
    A = I + rng.normal(0.0, sigma_half, I.shape)
    B = I + rng.normal(0.0, sigma_half, I.shape)
    return ((A.astype(np.float32), 8), (B.astype(np.float32), 8)), 0.5 * (A + B)


def test_blend_weight_is_the_mse_optimum_for_a_biased_denoiser():
    """A flat image, Gaussian noise (variance sigma^2 of N), a "denoiser" that returns the truth
    plus a bias b, b^2 = 3 sigma^2: the best mix has w = sigma^2 / (sigma^2 + b^2) = 1/4 and
    the error 0.75 sigma^2 (measured, 96x96, seed 0: mean w 0.249, error 0.757 sigma^2).  A
    perfect denoiser gets w near 1 (measured 0.952) and the mix's error 0.4% of N's."""
    I = np.full((96, 96, 3), 0.5)
    sigma_half = 0.05
    sigma2 = sigma_half**2 / 2
    halves, N = _noisy_halves(I, sigma_half)
    b = np.sqrt(3 * sigma2)
    img, w = D.blend(halves, (I + b).astype(np.float32))
    assert img.shape == I.shape and img.dtype == np.float32 and w.shape == (96, 96)
    assert w.mean() == pytest.approx(0.25, abs=0.03)
    assert ((img - I) ** 2).mean() == pytest.approx(0.75 * sigma2, rel=0.1)
    assert ((N - I) ** 2).mean() == pytest.approx(sigma2, rel=0.05)
    img, w = D.blend(halves, I.astype(np.float32))
    assert w.mean() > 0.9 and ((img - I) ** 2).mean() < 0.01 * sigma2
    # the denoised image equal to the noisy one: nothing to choose, the image is kept
    img, w = D.blend(halves, N.astype(np.float32))
    np.testing.assert_allclose(img, N, atol=1e-6)


def test_blend_keeps_the_noisy_pixels_where_the_denoiser_blurs_an_edge():
    """A step edge with little noise and a "denoiser" that blurs it over 9 pixels: the mix
    takes the noisy image at the edge and the denoised one away from it; its error is below
    both (measured, seed 1: 0.22 of the noise's, 0.004 of the blur's; mean w 0.003 on the two
    edge columns, 0.97 away from it)."""
    from scipy.ndimage import uniform_filter1d

    I = np.zeros((64, 64, 3))
    I[:, 32:] = 1.0
    halves, N = _noisy_halves(I + 0.2, 0.02, seed=1)
    blur = uniform_filter1d(I + 0.2, 9, axis=1, mode="nearest").astype(np.float32)
    img, w = D.blend(halves, blur)
    err = {k: ((x - I - 0.2) ** 2).mean() for k, x in (("mix", img), ("noisy", N),
                                                           ("blur", blur))}
    assert err["mix"] < 0.35 * err["noisy"] and err["mix"] < 0.05 * err["blur"], err
    assert w[:, 31:33].mean() < 0.05 and w[:, :16].mean() > 0.9


def _halves_blend(scene, res, spp_half, seed, ref, noise):
    parts = []
    for s in (seed, seed + R.HALF_SEED_OFFSET):
        img, _ = R.render_image(scene.mi_scene, R.integrator_dict("path"),
                                R.make_sensor(scene.mi_scene, res, spp_half, s), spp_half, s)
        parts.append((img, spp_half))
    N = 0.5 * (parts[0][0] + parts[1][0])
    sensor = R.make_sensor(scene.mi_scene, res, 2 * spp_half, seed)
    d = D.denoise_still(scene.mi_scene, sensor, N, 2 * spp_half, seed)
    b = D.denoise_still(scene.mi_scene, sensor, N, 2 * spp_half, seed, halves=tuple(parts))
    assert set(b["seconds"]) == {"aovs", "denoise"} and 0 <= b["weight"] <= 1
    return [M.relmse(x, ref["image"]) - noise for x in (N, d["image"], b["image"])], b


@pytest.mark.parametrize("name, spp_half, bounds", [
    # relMSE (reference noise subtracted) noisy, denoised, blended; seeds 0-3 at 64x64 against
    # a 1024-spp reference: plates (path 2 x 32 spp, OIDN blurs the plates' edges):
    # 4.8/14.0/4.2, 8.3/13.4/7.1, 8.0/16.4/7.2, 4.7/13.2/4.0 e-4; cornell-box (2 x 8 spp):
    # 133/26.2/25.4, 114/22.3/21.9, 107/23.2/20.7, 123/26.6/29.4 e-4
    ("plates", 32, {"noisy": 1.0, "denoised": 0.5}),
    ("cornell-box", 8, {"noisy": 0.3, "denoised": 1.15}),
])
def test_the_blend_is_never_much_worse_than_noisy_or_denoised(name, spp_half, bounds):
    scene = load_scene(name)
    res = (64, 64)
    ref = REF.reference_image(scene, 512, res, cache=False)
    noise = M.reference_noise(ref["image"], ref["variance"])
    (noisy, denoised, mixed), b = _halves_blend(scene, res, spp_half, 0, ref, noise)
    assert mixed < bounds["noisy"] * noisy and mixed < bounds["denoised"] * denoised, \
        (noisy, denoised, mixed)
    assert abs(M.brightness_ratio(b["image"], ref["image"]) - 1) < 0.02
