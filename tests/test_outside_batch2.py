"""Tiny versions of issue 12's second batch of outside scenes: what no other test covered.

An orthographic camera on a film with a crop window (the hybrid renders the crop, as path does),
and instances of a shape group under non-uniform scales seen by a camera with a shifted
principal point.  Each solves at 24 voxels (sphere radius 4) and compares the hybrid's mean
brightness (64 spp) with Mitsuba's path tracer (1024 spp) on the same sensor, 48x36 px;
tolerances are set from the measured ratios (:data:`MEASURED`).
"""

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render.images import make_sensor, render_image, render_solution
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene


def _T(*ops):
    """A ``ScalarTransform4f`` from ``("s", (x, y, z))``, ``("r", axis, angle)``,
    ``("t", (x, y, z))`` applied in order (as a Mitsuba XML ``<transform>`` lists them)."""
    import mitsuba as mi

    T = mi.ScalarTransform4f()
    for op in ops:
        if op[0] == "s":
            T = mi.ScalarTransform4f().scale(op[1]) @ T
        elif op[0] == "r":
            T = mi.ScalarTransform4f().rotate(op[1], op[2]) @ T
        else:
            T = mi.ScalarTransform4f().translate(op[1]) @ T
    return T


def _diffuse(rgb):
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": rgb}}


def _floor():
    return {"type": "rectangle", "to_world": _T(("r", [1, 0, 0], -90), ("s", [2, 2, 2])),
            "bsdf": _diffuse([0.5, 0.45, 0.4])}


def _ortho_crop_scene():
    """Orthographic view of a floor and two boxes under a sky and a sun; 64x48 film, crop
    48x36 at (8, 6)."""
    import mitsuba as mi

    look = mi.ScalarTransform4f().look_at(origin=[3, 3.5, 4], target=[0, 0.3, 0], up=[0, 1, 0])
    return {"type": "scene",
            "cam": {"type": "orthographic", "to_world": look @ mi.ScalarTransform4f().scale(
                [1.8, 1.8, 1]),
                "film": {"type": "hdrfilm", "width": 64, "height": 48, "crop_offset_x": 8,
                         "crop_offset_y": 6, "crop_width": 48, "crop_height": 36,
                         "rfilter": {"type": "gaussian"}}},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.3, 0.35, 0.45]}},
            "sun": {"type": "directional", "direction": [0.4, -1, -0.3],
                    "irradiance": {"type": "rgb", "value": [2.0, 1.9, 1.7]}},
            "floor": _floor(),
            "a": {"type": "cube", "to_world": _T(("s", [0.3, 0.5, 0.3]), ("t", [-0.6, 0.5, -0.4])),
                  "bsdf": _diffuse([0.7, 0.7, 0.7])},
            "b": {"type": "cube", "to_world": _T(("s", [0.4, 0.2, 0.3]), ("r", [0, 1, 0], 30),
                                                 ("t", [0.6, 0.2, 0.3])),
                  "bsdf": _diffuse([0.7, 0.4, 0.3])}}


def _instances_scene():
    """Three instances of a group (a box and a ball on it) under non-uniform scales, lit by an
    area lamp; a perspective camera with a shifted principal point, 48x36."""
    import mitsuba as mi

    look = mi.ScalarTransform4f().look_at(origin=[0, 2.2, 3.6], target=[0, 0.4, 0], up=[0, 1, 0])
    group = {"type": "shapegroup",
             "box": {"type": "cube", "bsdf": _diffuse([0.6, 0.45, 0.3])},
             "ball": {"type": "sphere", "center": [0, 1.3, 0], "radius": 0.3,
                      "bsdf": _diffuse([0.2, 0.3, 0.7])}}
    return {"type": "scene",
            "cam": {"type": "perspective", "fov": 45, "principal_point_offset_y": 0.08,
                    "to_world": look,
                    "film": {"type": "hdrfilm", "width": 48, "height": 36}},
            "group": group,
            "i1": {"type": "instance", "shapegroup": {"type": "ref", "id": "group"},
                   "to_world": _T(("s", [0.6, 0.3, 0.4]), ("t", [-0.9, 0.3, -0.3]))},
            "i2": {"type": "instance", "shapegroup": {"type": "ref", "id": "group"},
                   "to_world": _T(("s", [0.25, 0.5, 0.25]), ("r", [0, 1, 0], 35),
                                  ("t", [0.8, 0.5, -0.5]))},
            "i3": {"type": "instance", "shapegroup": {"type": "ref", "id": "group"},
                   "to_world": _T(("s", [0.3, 0.2, 0.5]), ("t", [0.1, 0.2, 0.7]))},
            "floor": _floor(),
            "lamp": {"type": "rectangle", "to_world": _T(("s", [0.5, 0.5, 1]),
                                                         ("r", [1, 0, 0], 90), ("t", [0, 2.4, 0])),
                     "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 12.0}}}}


#: hybrid / path mean brightness measured (these settings; instances at the CLI's default
#: resolution and meshes: 0.962 at 24 voxels, where the boxes are 2-4 voxels wide)
MEASURED = {"ortho-crop": 0.988, "instances": 0.988}
SCENES = {"ortho-crop": _ortho_crop_scene, "instances": _instances_scene}


@pytest.mark.parametrize("name", list(SCENES))
def test_outside_scene_like_path(name):
    """The hybrid renders the scene's own sensor and film (the crop window's size) with the
    brightness of path, within 3% (measured :data:`MEASURED`)."""
    model = load_scene(SCENES[name]())
    if name == "instances":
        r, mp = solve_scene(model, Params()), MeshParams()
    else:
        r, mp = solve_scene(model, Params(resolution=24, sphere_radius=4)), MeshParams(
            mesh="uniform", max_edge=2.0)
    sol = Solution.from_result(r, display_meshes(r, mp), mp)
    h = render_solution(model, sol, "discrad", 64)["image"]
    sensor = make_sensor(model.mi_scene, None, 1024, 0)
    p = render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, 1024, 0)[0]
    assert h.shape == p.shape == (36, 48, 3)
    ratio = float(h.mean() / p.mean())
    assert abs(ratio - 1) < 0.03, ratio


def test_instanced_sphere_gets_the_direct_light_of_a_plain_one():
    """The direct light of a sphere an instance places equals that of the same sphere placed
    as a plain shape, within 0.5% (measured: equal to 1e-7).  The direct-light kernel's
    preliminary hits name no shape on an instance; its own-surface test (sample points of a
    curved element behind the true surface) then missed, and the instanced balls got 41% of
    the light (0.070 against 0.170)."""
    flat = _instances_scene()
    group = flat.pop("group")
    for k in ("i1", "i2", "i3"):
        T = flat.pop(k)["to_world"]
        flat[k + "-box"] = {"type": "cube", "to_world": T, "bsdf": group["box"]["bsdf"]}
    D = {}
    for name, d in (("instanced", _instances_scene()), ("flat", flat)):
        # a plain sphere needs a uniform scale: every instance gets one
        for k, s in (("i1", 0.4), ("i2", 0.35), ("i3", 0.3)):
            t = {"i1": [-0.9, 0.3, -0.3], "i2": [0.8, 0.5, -0.5], "i3": [0.1, 0.2, 0.7]}[k]
            if name == "instanced":
                d[k]["to_world"] = _T(("s", [s] * 3), ("t", t))
            else:
                d[k + "-box"]["to_world"] = _T(("s", [s] * 3), ("t", t))
                d[k + "-ball"] = {"type": "sphere", "bsdf": group["ball"]["bsdf"],
                                  "to_world": _T(("s", [0.3 * s] * 3),
                                                 ("t", [t[0], t[1] + 1.3 * s, t[2]]))}
        r = solve_scene(load_scene(d), Params(resolution=24, sphere_radius=4))
        els = r.elements
        balls = np.isin(els.shape, [i for i, sid in enumerate(els.shape_ids) if "ball" in sid])
        D[name] = float((r.D[balls, 2] * els.area[balls]).sum() / els.area[balls].sum())
    assert D["flat"] > 0.1
    assert abs(D["instanced"] / D["flat"] - 1) < 5e-3, D
