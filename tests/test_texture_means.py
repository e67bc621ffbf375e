"""A textured shape's elements take the texture's area mean over their own part of the surface
(:func:`mitsuba_discrad.voxels.texture_means.element_means`), not its value at the samples."""

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.voxels import texture_means as tm
from mitsuba_discrad.voxels import voxelize as vx


@pytest.fixture(scope="module")
def room():
    return load_scene("textured-room")


def _means(model, res, sid):
    els = vx.voxelize(model, res)
    i = els.shape_ids.index(sid)
    s = model.shapes[[x.id for x in model.shapes].index(sid)]
    return els.shape_mean(els.rho, side=0)[i], s.mean_rho(), els.shape_area(0)[i], s.area


@pytest.mark.parametrize("res", [32, 48])
def test_textured_means_over_the_elements(room, res):
    """The wood floor (a bitmap tiled 4 x 3 times) and the framed picture (a 128 x 96 bitmap
    with a border): the elements' area-weighted mean reflectance against the texture's mean
    over the surface, measured within 0.1% at 32 to 96 voxels (tolerance 0.3%); with the
    samples' point values the picture was +5.2 / +5.2 / +6.5% off at 32 and -4.0 / -3.0 /
    -4.8% at 48; the shapes' element areas still sum to their area."""
    for sid in ("floor", "picture"):
        got, want, a, A = _means(room, res, sid)
        assert np.all(np.abs(got / want - 1) < 0.003), (sid, got / want - 1)
        assert a == pytest.approx(A, rel=1e-9)


def test_point_values_alias(room, monkeypatch):
    """Without the element means (the samples' values, weighed by their areas) the picture is
    more than 2% off at 48 voxels: the test above tests something."""
    monkeypatch.setattr(tm, "element_means", lambda *a, **k: (np.zeros(0, np.int64),
                                                              np.zeros((0, 3)), np.zeros(0)))
    got, want, _, _ = _means(room, 48, "picture")
    assert np.all(np.abs(got / want - 1) > 0.02), got / want - 1
