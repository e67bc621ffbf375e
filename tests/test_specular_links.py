"""Extended form factors through specular chains (transport/specular.py).

A closed unit cube whose walls are diffuse (reflectance ``rho``) and emit ``le``, one wall a
perfect mirror (Mitsuba ``conductor`` with ``material="none"``: reflectance 1).  By the image
method the mirror box is half of a closed 1 x 1 x 2 box of diffuse emitting walls, so every
diffuse wall has the radiance ``le / (1 - rho)`` exactly, as in the furnace.
"""

from __future__ import annotations

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.solve.pipeline import Params, solve_scene
from mitsuba_discrad.transport.specular import specular_links, specular_shapes
from mitsuba_discrad.voxels.locate import locate
from mitsuba_discrad.voxels.voxelize import voxelize

RHO, LE = 0.5, 1.0
#: (axis rotation, angle, translation) of the six inward-facing walls; the last is the mirror
WALLS = [((0, 1, 0), 0, (0, 0, -0.5)), ((0, 1, 0), 90, (-0.5, 0, 0)),
         ((0, 1, 0), -90, (0.5, 0, 0)), ((1, 0, 0), -90, (0, -0.5, 0)),
         ((1, 0, 0), 90, (0, 0.5, 0)), ((0, 1, 0), 180, (0, 0, 0.5))]


def mirror_box(mirror: bool = True) -> dict:
    import mitsuba as mi

    T = mi.ScalarTransform4f
    d = {"type": "scene",
         "sensor": {"type": "perspective", "fov": 90,
                    "to_world": T().look_at(origin=[0, 0, 0], target=[0, 0, 1], up=[0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": 32, "height": 32}}}
    for k, (axis, angle, t) in enumerate(WALLS):
        shape = {"type": "rectangle",
                 "to_world": T().translate(t) @ T().rotate(axis, angle) @ T().scale(0.5)}
        if mirror and k == len(WALLS) - 1:
            shape["bsdf"] = {"type": "conductor", "material": "none"}
        else:
            shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": RHO}}
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": LE}}
        d[f"wall-{k}"] = shape
    return d


@pytest.fixture(scope="module")
def box():
    return load_scene(mirror_box())


def test_locate_finds_each_elements_own_centroid(box):
    els = voxelize(box, 16)
    i = np.arange(len(els))
    assert np.array_equal(locate(els, els.p, els.n, els.shape, els.side), i)
    # a point just outside its element's voxel still finds an element of its shape and side
    p = els.p + 0.49 * els.grid.h * np.roll(els.n, 1, axis=1)
    j = locate(els, p, els.n, els.shape, els.side)
    assert np.all(j >= 0)
    assert np.all(els.shape[j] == els.shape) and np.all(els.side[j] == els.side)


def _corner(a, b, c):
    """View factor from a point to an a x b rectangle parallel to it at distance c, the point
    below one corner (Howell's catalogue, B-3)."""
    A, B = a / c, b / c
    return (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
            + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B))) / (2 * np.pi)


def _parallel_square(x, y, c=1.0, h=0.5):
    """View factor from (x, y) to the square [-h, h]^2 at distance c (four corner pieces)."""
    return sum(_corner(abs(ex - x), abs(ey - y), c) for ex in (-h, h) for ey in (-h, h))


def test_links_see_the_mirror_with_the_view_factor(box):
    """Row sums of S on the wall facing the mirror (a perfect mirror: throughput 1) are the view
    factor from each element to the mirror.  Measured at 64 directions: mean -0.5%, median
    |error| 0.5%, 95th percentile 1.0% (the discrete lines' own estimate: +4.2%, 8.7%, 23%)."""
    els = voxelize(box, 16)
    k = specular_shapes(box.shapes)
    assert k == [5]
    S, stats = specular_links(box, els, 64, seed=1)
    assert stats["links"] > 0
    floor = (els.shape == 0) & (els.side == 0)
    F = _parallel_square(els.p[floor, 0], els.p[floor, 1])
    err = np.asarray(S[0].sum(1)).ravel()[floor] / F - 1
    assert abs(err.mean()) < 0.01
    assert np.median(np.abs(err)) < 0.01 and np.percentile(np.abs(err), 95) < 0.02
    for c in (1, 2):  # a perfect mirror reflects every channel alike
        assert np.allclose(S[c].data, S[0].data)
    # the links never start on the mirror (it has no diffuse reflectance to gather with)
    assert not np.isin(S[0].tocoo().row, np.flatnonzero(els.shape == 5)).any()


def test_mirror_box_is_the_furnace():
    """Caustic photons (emitters seen in the mirror) + links (reflected light seen in it): every
    diffuse wall at le / (1 - rho) = 2 within 3% (specular off: about 15-25% dark)."""
    model = load_scene(mirror_box())
    expect = LE / (1 - RHO)
    means = {}
    for spec in ("off", "on"):
        r = solve_scene(model, Params(resolution=16, specular=spec))
        m = np.array([d["mean_radiance"] for d in r.shape_means()])[:-1]
        means[spec] = m
    assert np.all(means["off"] < 0.9 * expect)
    np.testing.assert_allclose(means["on"], expect, rtol=0.03)
