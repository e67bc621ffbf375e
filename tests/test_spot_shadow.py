"""The spot-shadow stability item (:mod:`mitsuba_discrad.compare.stability.spot_shadow`): the
shadow mask and contrast on synthetic images (exact answers), the verdict and the plot step on a
tiny synthetic ``data.json`` (no render); well under a second."""

from __future__ import annotations

import json

import numpy as np

from mitsuba_discrad.compare.stability import ITEMS, folder, plot
from mitsuba_discrad.compare.stability.spot_shadow import (
    contrast,
    first_within,
    shadow_mask,
    verdict_spot_shadow,
)


def _synthetic():
    """A 32x32 floor lit to 1 (unoccluded), a disk of radius 5 px at 0.2 (the umbra), a
    one-pixel penumbra ring at 0.7, the top 4 rows off the floor."""
    h = w = 32
    yy, xx = np.mgrid[:h, :w]
    r = np.hypot(yy - 16, xx - 16)
    U = np.ones((h, w, 3))
    D = U.copy()
    D[r < 6] = 0.7
    D[r < 5] = 0.2
    floor = yy >= 4
    return D, U, floor, r


def test_shadow_mask_and_contrast_exact():
    D, U, floor, r = _synthetic()
    shadow, ring = shadow_mask(D, U, floor, 0.5, ring_px=3)
    assert np.array_equal(shadow, floor & (r < 5))
    assert not (ring & shadow).any() and not (ring & (r < 6)).any()
    assert ring.any() and (r[ring] < 5 + 3 + 1.5).all()  # within the dilation (max norm)
    img = np.where(shadow[..., None], 0.3, 1.2)
    assert abs(contrast(img, shadow, ring) - 0.25) < 1e-12
    # outside the spot's cone (U below 5% of its maximum) nothing is masked
    U2 = U.copy()
    U2[:, :16] = 0.01
    D2 = np.minimum(D, U2)
    s2, r2 = shadow_mask(D2, U2, floor, 0.5, 3)
    assert not s2[:, :16].any() and not r2[:, :16].any()


def _data(c_modes):
    rows = [{"resolution": r, "solve_seconds": 0.1,
             **{m: {"contrast": c, "relmse_mask": 0.1 / r, "relmse": 0.01,
                    "render_seconds": 0.2}
                for m, c in zip(("radiosity", "defaults"), cs, strict=True)}}
            for r, cs in zip((16, 32, 64), zip(*c_modes, strict=True), strict=True)]
    return {"reference_contrast": 0.2, "mask_pixels": 100, "ring_pixels": 80,
            "path": {"spp": 64, "contrast": 0.21, "relmse_mask": 1e-3, "seconds": 1.0},
            "rows": rows, "modes": ["radiosity", "defaults"], "created": "now",
            "preset": "quick", "seconds": 1.0}


def test_first_within_and_verdict():
    d = _data([(0.9, 0.25, 0.21), (0.19, 0.5, 0.2)])
    assert first_within(d, "radiosity") == 64  # 0.25 is 25% off, 0.21 5%
    assert first_within(d, "defaults") == 64  # r16 within, r32 not: "from r on" means stays
    d2 = _data([(0.9, 0.8, 0.7), (0.2, 0.2, 0.2)])
    assert first_within(d2, "radiosity") is None and first_within(d2, "defaults") == 16
    v = verdict_spot_shadow(d2)
    assert "radiosity" in v and "never within 10%" in v and "from resolution 16 on" in v


def test_plot_step_writes_chart_and_readme(tmp_path):
    assert "spot-shadow" in ITEMS and folder("spot-shadow") == "stability-spot-shadow"
    (tmp_path / "data.json").write_text(json.dumps(_data([(0.9, 0.25, 0.21),
                                                          (0.19, 0.5, 0.2)])))
    info = plot("spot-shadow", tmp_path)
    assert info["charts"] == ["spot_shadow.png"]  # no stills in the synthetic folder
    assert (tmp_path / "spot_shadow.png").stat().st_size > 1000
    readme = (tmp_path / "README.md").read_text()
    assert "spot_shadow.png" in readme and "contrast" in readme
