"""A textured shape's elements average the texture over each sample's patch
(:func:`mitsuba_discrad.voxels.texture_means.patch_means`), not at one point per sample."""

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.voxels import texture_means as tm
from mitsuba_discrad.voxels import voxelize as vx


@pytest.fixture(scope="module")
def room():
    return load_scene("textured-room")


def _floor_means(model):
    els = vx.voxelize(model, 32)
    i = els.shape_ids.index("floor")
    return els.shape_mean(els.rho, side=0)[i], model.shapes[i].mean_rho()


def test_textured_floor_mean_reflectance(room):
    # the wood floor (a 128 x 128 bitmap tiled 4 x 3 times) at 32 voxels: the point values of
    # the 2 x 2 samples per voxel were +2.8 / +2.9 / +3.3% off the texture's mean, measured
    got, want = _floor_means(room)
    assert np.all(np.abs(got / want - 1) < 0.003)


def test_point_values_alias(room, monkeypatch):
    # without the patch means (K = 1) the same floor is > 2% off: the test above tests something
    monkeypatch.setattr(tm, "TEXTURE_MAX_SUB", 1)
    got, want = _floor_means(room)
    assert np.all(got / want - 1 > 0.02)
