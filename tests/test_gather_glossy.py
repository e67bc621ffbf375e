"""The hybrid's final gather on glossy hits: the emitters' light a glossy lobe reflects onto
the diffuse receiver (``integrators/discrad.py``: ``glossy_direct``), checked against Mitsuba's
``path`` on a scene written as a user would (a spot over a rough metal sphere on a floor)."""

from mitsuba_discrad import load_scene
from mitsuba_discrad.compare import metrics as M
from mitsuba_discrad.compare import references as REF
from mitsuba_discrad.display.meshes import MeshParams, display_meshes
from mitsuba_discrad.render.images import render_solution
from mitsuba_discrad.solution.format import Solution
from mitsuba_discrad.solve.pipeline import Params, solve_scene

SPOT_ON_ROUGH_METAL = """<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="3, 2.5, 3" target="0, 0.4, 0" up="0, 1, 0"/>
    </transform>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/>
    </film></sensor>
  <emitter type="spot"><transform name="to_world"><lookat origin="1, 4, 1" target="0, 0, 0"/>
    </transform><rgb name="intensity" value="40"/><float name="cutoff_angle" value="25"/>
  </emitter>
  <shape type="sphere" id="ball"><point name="center" value="0, 0.5, 0"/>
    <float name="radius" value="0.5"/>
    <bsdf type="roughconductor"><float name="alpha" value="0.25"/></bsdf></shape>
  <shape type="rectangle" id="floor"><transform name="to_world"><rotate x="1" angle="-90"/>
    <scale value="3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></shape>
</scene>"""


def test_gather_sees_a_spot_on_rough_metal(tmp_path):
    """32x32, solve resolution 16, the hybrid (direct=render, gather 1, 32 spp, seeds 0 and 1)
    against a 512-spp path reference: brightness 0.985 and 0.982 (without the glossy hit's
    emitter sample 0.958 and 0.955, the floor before the sphere too dark; ``gather_glossy=
    "diffuse"``, which takes nothing from glossy hits, 0.954 and 0.951)."""
    path = tmp_path / "spot-ball.xml"
    path.write_text(SPOT_ON_ROUGH_METAL)
    model = load_scene(str(path))
    ref = REF.reference_image(model, 512, (32, 32), cache=False)
    result = solve_scene(model, Params(resolution=16))
    sol = Solution.from_result(result, display_meshes(result, MeshParams()), MeshParams())
    ratios = {}
    for glossy in ("receiver", "diffuse"):
        ratios[glossy] = [M.brightness_ratio(render_solution(
            model, sol, "discrad", 32, None, seed=s, direct="render", gather=1,
            gather_glossy=glossy)["image"], ref["image"]) for s in (0, 1)]
    assert all(abs(b - 1) < 0.03 for b in ratios["receiver"]), ratios
    assert all(b < 0.97 for b in ratios["diffuse"]), ratios
    assert min(ratios["receiver"]) > max(ratios["diffuse"]) + 0.015, ratios
