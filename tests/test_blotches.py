"""The blotches item's blurred relMSE and its plot step, on synthetic images (no render).

Tolerances from measured values: pixel noise of sigma 0.1 on a uniform image of 0.5 has
relMSE 0.1^2 / (0.25 + 0.01) = 3.8e-2; after the sigma-3 px blur its variance falls by
``4 pi sigma^2`` = 113 (the Gaussian's sum of squared weights), so the blurred relMSE is
~3.4e-4 (asserted < 1e-3, and the analytic noise estimate :func:`blurred_noise` within 30%).
A smooth 10% bias (a wide bump) keeps its relMSE through the blur (within 20%).
"""

from __future__ import annotations

import json

import numpy as np

from mitsuba_discrad.compare.metrics import relmse
from mitsuba_discrad.compare.stability import ITEMS, folder, plot
from mitsuba_discrad.compare.stability.blotches import (
    blur,
    blurred_error_map,
    blurred_noise,
    blurred_relmse,
)

N = 96


def _images():
    rng = np.random.default_rng(3)
    ref = np.full((N, N, 3), 0.5)
    noisy = ref + rng.normal(0.0, 0.1, ref.shape)
    y, x = np.mgrid[0:N, 0:N] / N
    bump = np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) / 0.08)[..., None]
    biased = ref * (1.0 + 0.1 * bump)
    return ref, noisy, biased


def test_blur_removes_noise_keeps_bias():
    ref, noisy, biased = _images()
    assert relmse(noisy, ref) > 3e-2
    assert blurred_relmse(noisy, ref) < 1e-3
    est = blurred_noise(ref, np.full(ref.shape, 0.01))
    assert abs(est / blurred_relmse(noisy, ref) - 1) < 0.3
    assert abs(blurred_relmse(biased, ref) / relmse(biased, ref) - 1) < 0.2
    assert blur(ref).shape == ref.shape and np.allclose(blur(ref), 0.5)
    m = blurred_error_map(biased, ref)
    assert m.shape == (N, N) and m.max() > 0.05 and m[0, 0] < m[N // 2, N // 2]


def _run(label, kind, b, default=False, denoise=False):
    return {"label": label, "kind": kind, "blurred_relmse": b, "relmse": 2 * b,
            "relmse_vs_truth": 2 * b, "brightness": 1.0, "seconds": 0.5, "spp": 64,
            "denoise": denoise, "default": default}


def test_plot_step_on_synthetic_data(tmp_path):
    assert "blotches" in ITEMS and folder("blotches") == "stability-blotches"
    d = {"scene": "room", "res_used": [32, 32], "solve_seconds": 1.0, "sigma": 3.0,
         "map_vmax": 0.25, "preset": "quick", "seconds": 1.0, "created": "now",
         "reference": {"spp": 64, "relmse_noise": 1e-4, "blurred_relmse_noise": 1e-6},
         "runs": [_run("radiosity g0", "hybrid", 3e-3), _run("defaults", "hybrid", 1e-3, True),
                  _run("path 64 spp", "peer", 2e-3),
                  _run("path + OIDN 64 spp", "peer", 1.5e-3, denoise=True)]}
    (tmp_path / "data.json").write_text(json.dumps(d))
    info = plot("blotches", tmp_path)
    assert info["charts"] == ["blotches.png"]
    assert "ratio path / hybrid 2.00" in info["verdict"]
    assert "path + OIDN / hybrid 1.50" in info["verdict"] and "meets" in info["verdict"]
    assert (tmp_path / "README.md").read_text().startswith("# Blotches")
