"""Voxelisation: 6-separation of closed meshes, exact areas, elements kept apart."""

import numpy as np
import pytest
from scipy import ndimage

from mitsuba_discrad import load_scene
from mitsuba_discrad.voxels.voxelize import voxelize

SIX = ndimage.generate_binary_structure(3, 1)  # 6-connectivity


def _outside_reaches_inside(els, inside_points) -> bool:
    """Flood fill (6-connected) from the grid's border through empty voxels."""
    occ = np.zeros(tuple(els.grid.dims), bool)
    occ[tuple(els.ijk.T)] = True
    labels, _ = ndimage.label(~occ, structure=SIX)
    border = np.unique(np.concatenate([labels[0].ravel(), labels[-1].ravel(),
                                       labels[:, 0].ravel(), labels[:, -1].ravel(),
                                       labels[:, :, 0].ravel(), labels[:, :, -1].ravel()]))
    border = border[border > 0]
    ijk = els.grid.voxel_of(np.asarray(inside_points))
    return bool(np.isin(labels[tuple(ijk.T)], border).any())


@pytest.mark.parametrize("resolution", [12, 17, 32, 45])
@pytest.mark.parametrize("shape", [
    {"type": "sphere", "center": [0.1, -0.2, 0.3], "radius": 0.8},
    {"type": "cube", "to_world": None},
    {"type": "obj", "filename": "cbox-tall-block"},
])
def test_closed_mesh_six_separates(shape, resolution, mi):
    """A 6-connected flood fill from outside never reaches the inside of a closed mesh."""
    from mitsuba_discrad.scene.model import bundled_scenes

    shape = dict(shape)
    if shape["type"] == "cube":
        shape["to_world"] = mi.ScalarTransform4f().rotate([1, 2, 3], 37).scale([1, 0.6, 0.3])
        inside = [[0.0, 0.0, 0.0]]
    elif shape["type"] == "obj":
        root = bundled_scenes()["cornell-box"].parent
        shape["filename"] = str(root / "meshes" / "cbox-tall-block.obj")
        inside = [[0.37, 0.16, 0.35]]
    else:
        inside = [shape["center"]]
    scene = load_scene({"type": "scene", "s": shape,
                        "e": {"type": "constant"}}, tessellation=3)
    els = voxelize(scene, resolution=resolution)
    assert not _outside_reaches_inside(els, inside)


def test_areas_are_exact_and_sides_apart():
    scene = load_scene("thin-wall", wall_thickness=0.01)  # wall far thinner than a voxel
    els = voxelize(scene, resolution=24)
    for i, s in enumerate(scene.shapes):
        assert abs(els.shape_area()[i] / s.area - 1) < 1e-9, s.id
    wall = scene.shapes.index(scene.shape("wall"))
    m = els.shape == wall
    # both faces of the wall share voxels but stay separate elements of opposite normals
    keys, counts = np.unique(els.key[m], return_counts=True)
    assert counts.max() >= 2
    shared = np.isin(els.key, keys[counts >= 2]) & m
    assert (els.n[shared, 0] > 0.9).any() and (els.n[shared, 0] < -0.9).any()
