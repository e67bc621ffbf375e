"""Every bundled scene loads; the files the scenes name ship as package data; issue 12's scenes
(textures, sun and sky, spot lights, instances, an orthographic camera) solve and render like
the path tracer at low settings (within :data:`TOL`, and within :data:`DRIFT` of what was
measured).

The low-settings check (``slow``) solves at resolution 20 with sphere radius 4 and renders
32 x 32 images: the hybrid at 32 spp against path at 1024 spp, mean brightness over pixels and
channels.  :data:`MEASURED` holds the ratios measured at these settings (the full-size figures
are in ``benchmarks/results/bundled_scenes.json``, where two scenes miss issue 12's 2%).
"""

import re
from fnmatch import fnmatch
from pathlib import Path

import numpy as np
import pytest

from mitsuba_discrad import load_scene
from mitsuba_discrad.compare.metrics import brightness_ratio
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render.images import make_sensor, render_image, render_solution
from mitsuba_discrad.scene.model import bundled_scenes
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

ROOT = Path(__file__).resolve().parents[1]

# issue 12's scenes: what each must hold (Mitsuba plugin names of its emitters, its sensor type)
NEW_SCENES = {
    "textured-room": ({"area"}, "perspective"),
    "courtyard": ({"sunsky"}, "perspective"),
    "spot-stage": ({"spot"}, "perspective"),
    "instances": ({"area", "point"}, "perspective"),
    "ortho-blocks": ({"directional", "constant"}, "orthographic"),
}

# brightness ratio hybrid / path measured at the settings of test_new_scene_like_path_low_res
# (the courtyard's door and windows and the room's picture lie 1 cm / 5 mm in front of a wall:
# at resolution 20, voxels of 80 cm / 20 cm, the wall around them is too dark; the textured
# room was 0.9209 before its samples took their texture patch's mean, issue 14)
MEASURED = {"courtyard": 0.9194, "instances": 1.0029, "ortho-blocks": 0.9826,
            "spot-stage": 0.9882, "textured-room": 0.9647}
TOL = 0.10  # |ratio - 1| at these low settings
DRIFT = 0.03  # |ratio - MEASURED|: a regression guard


def test_every_bundled_scene_loads():
    names = bundled_scenes()
    assert set(NEW_SCENES) <= set(names)
    for name in sorted(names):
        m = load_scene(name)
        assert m.shapes, name
        assert m.source.endswith(f"{name}.xml")
        w, h = m.mi_scene.sensors()[0].film().size()
        assert w > 0 and h > 0


def _plugin_names(xml: str, tag: str) -> set:
    return set(re.findall(rf'<{tag} type="([a-z_]+)"', xml))


@pytest.mark.parametrize("name", sorted(NEW_SCENES))
def test_new_scene_holds_what_it_is_for(name):
    emitters, sensor = NEW_SCENES[name]
    xml = bundled_scenes()[name].read_text()
    assert 'version="3.0.0"' in xml
    assert _plugin_names(xml, "emitter") == emitters
    assert _plugin_names(xml, "sensor") == {sensor}
    film = load_scene(name).mi_scene.sensors()[0].film()
    assert tuple(film.size()) == (256, 256)


def test_scene_files_ship_as_package_data():
    """Every file a bundled scene names (meshes, textures) matches a package-data pattern."""
    toml = (ROOT / "pyproject.toml").read_text()  # no tomllib on Python 3.10
    section = toml.split("[tool.setuptools.package-data]")[1].split("\n[")[0]
    line = re.search(r'"mitsuba_discrad.scenes" = \[(.*)\]', section).group(1)
    patterns = re.findall(r'"([^"]+)"', line)
    assert "textures/*" in patterns
    for name, path in bundled_scenes().items():
        for f in re.findall(r'name="filename" value="([^"]+)"', path.read_text()):
            assert (path.parent / f).is_file(), (name, f)
            assert any(fnmatch(f, p) for p in patterns), (name, f, patterns)


def test_textures_are_small_and_reproducible(tmp_path):
    """The committed PNGs are what scenes/textures/make_textures.py writes."""
    import importlib.util

    src = ROOT / "scenes" / "textures" / "make_textures.py"
    spec = importlib.util.spec_from_file_location("make_textures", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name in ("wood", "painting", "paving"):
        out = tmp_path / f"{name}.png"
        mod.write_png(out, getattr(mod, name)())
        committed = ROOT / "scenes" / "textures" / f"{name}.png"
        assert out.read_bytes() == committed.read_bytes(), name
        assert committed.stat().st_size < 16 * 1024


@pytest.mark.parametrize("name", sorted(NEW_SCENES))
def test_new_scene_like_path_low_res(name):
    model = load_scene(name)
    r = solve_scene(model, Params(resolution=20, sphere_radius=4, direct_samples=16))
    mp = MeshParams()
    sol = Solution.from_result(r, display_meshes(r, mp), mp)
    img = render_solution(model, sol, "discrad", 32, (32, 32), seed=1)["image"]
    sensor = make_sensor(model.mi_scene, (32, 32), 1024, 2)
    ref, _ = render_image(model.mi_scene, {"type": "path", "max_depth": -1}, sensor, 1024, 2)
    assert np.all(np.isfinite(img)) and img.mean() > 0
    ratio = brightness_ratio(img, ref)
    assert abs(ratio - 1) < TOL, (name, ratio)
    assert abs(ratio - MEASURED[name]) < DRIFT, (name, ratio, MEASURED[name])
