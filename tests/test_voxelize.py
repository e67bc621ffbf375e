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


@pytest.mark.parametrize("resolution,bound", [(24, 0.0005), (40, 0.0005)])
def test_lines_do_not_pass_through_a_turned_box(resolution, bound, mi):
    """A closed room around a floating box turned about two axes: from inside the room no back
    face can be seen, so every line of a wall element should end on a front face (the room is
    closed: none escapes).  Where a turned face crosses a voxel face along its dominant axis it
    leaves slivers that hold no scan-conversion sample; without the crossing samples
    (:func:`.voxel_kernels.crossing_samples`) those slivers had no element and lines went
    through the box's near face to the back of its far one.  Measured (R 4, area mean over the
    walls): 1.20% / 1.00% of the walls' samples blocked at resolution 24 / 40 without them,
    0.60% / 0.40% with them; what was left was the rim of a face's element boxes past a turned
    face's edge, met by lines that pass beside the box: with the rim facets
    (:mod:`mitsuba_discrad.voxels.rims`) 0.011% / 0.011%."""
    from mitsuba_discrad.solve.pipeline import Params, _transport

    T = mi.ScalarTransform4f
    room = {"type": "cube", "flip_normals": True, "bsdf": {"type": "diffuse"}}
    box = {"type": "cube", "bsdf": {"type": "diffuse"},
           "to_world": T().rotate([0, 1, 0], 23).rotate([1, 0, 0], 11).scale(0.45)}
    scene = load_scene({"type": "scene", "room": room, "box": box,
                        "light": {"type": "point", "position": [0.5, 0.7, 0.5]}})
    els = voxelize(scene, resolution=resolution)
    tr = _transport(els, Params(resolution=resolution, sphere_radius=4.0), None, {})
    blocked = 1 - np.asarray(tr.A.sum(axis=1)).ravel() - tr.env
    wall = els.shape == [s.id for s in scene.shapes].index("room")
    lost = np.average(blocked[wall], weights=els.area[wall])
    assert lost < bound, lost
    assert np.abs(tr.env[wall]).max() < 1e-9  # closed: nothing escapes
