"""Scenes as users bring them: every BSDF, shape, medium, sensor and film through the CLI.

Each case is a small Mitsuba scene (a floor, one object, an area lamp, a camera) written to
``tmp_path`` and run as a user would: ``discrad solve SCENE -o DIR --resolution 16
--sphere-radius 2`` then ``discrad render SCENE --solution DIR --res 32x32 --spp 4``, each in its
own process (a crash is an exit code < 0, not a dead test run).  Every case ends in one of:

* ``ok``: exit 0, no warning; the hybrid's mean brightness within the case's tolerance of
  Mitsuba's path tracer (256 spp, same sensor and size) where the case is meant to be modelled;
* ``warn``: exit 0 with one warning naming what is approximated (``match``);
* ``error``: exit 2, exactly one ``error:`` line naming the unsupported thing (``match``), no
  solution directory left behind.

Never a traceback, never a crash.  The tolerances are stated from the measured ratios
(:data:`CASES`, comment ``measured``: hybrid 4 spp / path 256 spp at 32x32, 2 cores).
"""

from __future__ import annotations

import re
import struct
import subprocess
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

DIFFUSE = '<bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.3, 0.3"/></bsdf>'
FLOOR = '<bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>'
PERSPECTIVE = """<sensor type="perspective">{medium}
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 2.5, 4" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <film type="{film}"><integer name="width" value="32"/><integer name="height"
            value="32"/><rfilter type="box"/></film>
    </sensor>"""
LAMP = """<shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/>
            <translate y="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    </shape>"""
SIDE = ('<transform name="to_world"><scale value="0.2"/><translate x="0.8" y="0.2"/>'
        '</transform>')
PLACE = '<transform name="to_world"><scale value="0.4"/><translate y="0.4"/></transform>'


def shape(kind: str = "cube", bsdf: str = DIFFUSE, inner: str = "", place: str = PLACE) -> str:
    """An object ``kind`` with ``bsdf``, placed over the floor; ``inner``: more properties."""
    return f'<shape type="{kind}" id="obj">{place}{inner}{bsdf}</shape>'


def bitmap_texture(name: str) -> str:
    return (f'<texture name="{name}" type="bitmap"><string name="filename" value="tex.exr"/>'
            f'<boolean name="raw" value="true"/></texture>')


def write_texture(tmp: Path) -> None:
    import mitsuba as mi

    a = np.random.default_rng(3).uniform(0.2, 0.8, (8, 8, 3)).astype(np.float32)
    mi.Bitmap(a).write(str(tmp / "tex.exr"))


def write_obj(tmp: Path) -> None:
    """A unit cube as OBJ quads (with uv)."""
    v = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    lines = [f"v {x} {y} {z}" for x, y, z in v] + ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    lines += ["f " + " ".join(f"{i}/{k + 1}" for k, i in enumerate(q)) for q in quads]
    (tmp / "cube.obj").write_text("\n".join(lines) + "\n")


def _cube_mesh():
    import mitsuba as mi

    cube = mi.load_dict({"type": "cube"})
    V = np.array(cube.vertex_positions_buffer(), np.float32).reshape(-1, 3)
    F = np.array(cube.faces_buffer(), np.uint32).reshape(-1, 3)
    return cube, V, F


def write_ply(tmp: Path) -> None:
    cube, _, _ = _cube_mesh()
    cube.write_ply(str(tmp / "cube.ply"))


def write_serialized(tmp: Path) -> None:
    """A unit cube in Mitsuba's ``serialized`` format (version 4: one zlib-compressed mesh,
    single precision positions, no normals or uv, then the offset table)."""
    _, V, F = _cube_mesh()
    body = struct.pack("<I", 0x1000) + b"cube\0" + struct.pack("<QQ", len(V), len(F))
    body += V.astype("<f4").tobytes() + F.astype("<u4").tobytes()
    data = struct.pack("<HH", 0x041C, 4) + zlib.compress(body)
    (tmp / "cube.serialized").write_bytes(data + struct.pack("<QI", 0, 1))


def write_curve(tmp: Path) -> None:
    pts = [(-0.8, 0.3, 0.0, 0.05), (-0.3, 0.8, 0.0, 0.05), (0.3, 0.8, 0.0, 0.05),
           (0.8, 0.3, 0.0, 0.05)]
    (tmp / "curve.txt").write_text("\n".join(" ".join(map(str, p)) for p in pts) + "\n")


def write_grid(tmp: Path) -> None:
    import mitsuba as mi

    g = (np.arange(8) + 0.5) / 8 - 0.5
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    sdf = (np.sqrt(X**2 + Y**2 + Z**2) - 0.35).astype(np.float32)
    mi.VolumeGrid(sdf[..., None]).write(str(tmp / "grid.vol"))
    mi.VolumeGrid(np.full((4, 4, 4, 1), 0.5, np.float32)).write(str(tmp / "density.vol"))


@dataclass
class Case:
    """One scene of the battery and what it must end in."""

    objects: str
    expect: str = "ok"  # "ok", "warn" or "error"
    match: str = ""  # regex the warning / error line must match
    tol: float | None = None  # brightness tolerance against path (None: not compared)
    prepare: object = None  # fn(tmp) writing the files the scene needs
    sensor: str = PERSPECTIVE
    film: str = "hdrfilm"
    medium: str = ""  # a <medium> placed in the sensor
    defs: str = ""  # top-level definitions (media, shapegroups)
    res: str | None = "32x32"  # --res of the render
    spp: int = 4  # --spp of the render


def _bsdf(body: str) -> str:
    return shape("cube", body)


OPAQUE = "the radiosity treats it as opaque"
APART = "cannot sample its lobes apart"
MEDIUM = ('<medium type="homogeneous" id="fog"><rgb name="albedo" value="0.8"/>'
          '<float name="scale" value="0.5"/></medium>')

#: name -> case.  Measured hybrid / path brightness (hybrid 4 spp, path 256 spp, 32x32; the
#: one-pixel meters 4096 / 65536 spp both: the irradiance meter's primary rays meet the small
#: lamp by chance, 4096 spp still vary by 30% with the seed): diffuse 0.997, twosided 0.995,
#: plastic 0.992, roughplastic 0.993, conductor 0.993, roughconductor 1.003, dielectric 0.988,
#: thindielectric 0.971 (1.065 while the render's shadow rays passed the pane by its null
#: transmission as well as its photons lit the floor; 0.929 / 0.877 before the specular
#: links and caustic photons;
#: with ``discrad render``'s defaults (direct light per pixel, one gather ray, denoised):
#: 0.961 and 0.904, the light through the glass being the caustic photons' at 16 voxels),
#: roughdielectric 0.928 (opaque to the radiosity: dark shadow),
#: blendbsdf 1.001, mask 0.986, bumpmap 0.997, normalmap 1.009, principled 1.001 (its lobes
#: apart; 1.015 through the diffuse stand-in it had),
#: principledthin 0.997, pplastic 1.024 (the two through their diffuse stand-in), hair 0.988,
#: null 0.998 (passed by the shadow rays; 0.860 when they stopped at it), textured floor 0.977;
#: obj 0.991, ply 0.997,
#: serialized 0.997, rectangle 1.001, sphere 0.994, disk 1.004, cylinder 0.993, curves 1.000 /
#: 0.994, merge 0.997, instance 1.007; radiancemeter 0.968 (with the render defaults 0.913;
#: its one pixel's gather rays: 0.918 / 0.949 with two seeds at 16k spp), irradiancemeter
#: 1.013 (path's two
#: seeds differ by 3.5%), batch 0.994.  Tolerances: about 2-3x the deviation, at least 3%.
CASES = {
    # -- BSDFs (on the cube) -------------------------------------------------------------------
    "diffuse": Case(_bsdf(DIFFUSE), tol=0.03),
    "twosided": Case(_bsdf(f'<bsdf type="twosided">{DIFFUSE}</bsdf>'), tol=0.03),
    "plastic": Case(_bsdf('<bsdf type="plastic"/>'), tol=0.03),
    "roughplastic": Case(_bsdf('<bsdf type="roughplastic"/>'), tol=0.03),
    "conductor": Case(_bsdf('<bsdf type="conductor"/>'), tol=0.03),
    "roughconductor": Case(_bsdf('<bsdf type="roughconductor"/>'), tol=0.03),
    "dielectric": Case(_bsdf('<bsdf type="dielectric"/>'), tol=0.07),
    "roughdielectric": Case(_bsdf('<bsdf type="roughdielectric"/>'), "warn", OPAQUE, tol=0.1),
    "thindielectric": Case(_bsdf('<bsdf type="thindielectric"/>'), tol=0.15),
    "blendbsdf": Case(_bsdf(f'<bsdf type="blendbsdf"><float name="weight" value="0.4"/>'
                            f'{DIFFUSE}<bsdf type="conductor"/></bsdf>'), tol=0.03),
    "mask": Case(_bsdf(f'<bsdf type="mask"><float name="opacity" value="0.5"/>{DIFFUSE}</bsdf>'),
                 "warn", OPAQUE + ".*null one, by the opacity", tol=0.04),
    "bumpmap": Case(_bsdf(f'<bsdf type="bumpmap">{bitmap_texture("arbitrary")}'
                          f'<float name="scale" value="0.1"/>{DIFFUSE}</bsdf>'),
                    tol=0.03, prepare=write_texture),
    "normalmap": Case(_bsdf(f'<bsdf type="normalmap">{bitmap_texture("normalmap")}'
                            f'{DIFFUSE}</bsdf>'), tol=0.03, prepare=write_texture),
    "principled": Case(_bsdf('<bsdf type="principled"><float name="roughness" value="0.4"/>'
                             '</bsdf>'), tol=0.04),  # its own lobes apart: no warning
    "principledthin": Case(_bsdf('<bsdf type="principledthin"/>'), "warn", OPAQUE + ".*" + APART,
                           tol=0.04),
    "pplastic": Case(_bsdf('<bsdf type="pplastic"/>'), "warn", APART, tol=0.04),
    "hair": Case(_bsdf('<bsdf type="hair"/>'), "warn", OPAQUE, tol=0.03),
    "measured": Case(_bsdf('<bsdf type="measured"><string name="filename" '
                           'value="missing.bsdf"/></bsdf>'), "error",
                     'plugin of type "measured".*missing.bsdf" does not exist'),
    "null": Case(_bsdf('<bsdf type="null"/>'), tol=0.03),  # measured 0.998 (was 0.86)
    "textured-floor": Case(shape("rectangle", f'<bsdf type="diffuse">'
                                 f'{bitmap_texture("reflectance")}</bsdf>',
                                 place='<transform name="to_world"><scale value="0.5"/>'
                                       '<rotate x="1" angle="-90"/><translate y="0.01"/>'
                                       '</transform>'), tol=0.04, prepare=write_texture),
    # -- shapes -------------------------------------------------------------------------------
    "obj": Case(shape("obj", inner='<string name="filename" value="cube.obj"/>'), tol=0.03,
                prepare=write_obj),
    "ply": Case(shape("ply", inner='<string name="filename" value="cube.ply"/>'), tol=0.03,
                prepare=write_ply),
    "serialized": Case(shape("serialized", inner='<string name="filename" '
                             'value="cube.serialized"/>'), tol=0.03, prepare=write_serialized),
    "rectangle": Case(shape("rectangle"), tol=0.03),
    "sphere": Case(shape("sphere"), tol=0.03),
    "disk": Case(shape("disk"), tol=0.03),
    "cylinder": Case(shape("cylinder"), tol=0.03),
    "bsplinecurve": Case(shape("bsplinecurve", inner='<string name="filename" '
                               'value="curve.txt"/>'), "warn", "BSplineCurve", tol=0.03,
                         prepare=write_curve),
    "linearcurve": Case(shape("linearcurve", inner='<string name="filename" value="curve.txt"/>'),
                        "warn", "LinearCurve", tol=0.03, prepare=write_curve),
    "sdfgrid": Case(shape("sdfgrid", inner='<string name="filename" value="grid.vol"/>'),
                    "error", "SDFGrid shapes are not supported", prepare=write_grid),
    "merge": Case('<shape type="merge">' + shape("cube").replace('id="obj"', 'id="a"')
                  + shape("sphere", place=SIDE).replace('id="obj"', 'id="b"') + '</shape>',
                  tol=0.03),
    "instance": Case(shape("instance", "", '<ref id="grp"/>'), tol=0.03,
                     defs='<shape type="shapegroup" id="grp">'
                     + shape("cube").replace('id="obj"', 'id="part"') + '</shape>'),
    # -- media and volumes --------------------------------------------------------------------
    "medium-in-shape": Case(shape("sphere", '<bsdf type="null"/>',
                                  '<ref name="interior" id="fog"/>'),
                            "error", "media are not supported.*Homogeneous.* inside shape 'obj'",
                            defs=MEDIUM),
    "medium-on-sensor": Case(shape("cube"), "error", "media .*around the sensor",
                             medium='<ref id="fog"/>', defs=MEDIUM),
    "heterogeneous": Case(shape("cube", '<bsdf type="null"/>',
                                '<medium type="heterogeneous" name="interior"><volume '
                                'name="sigma_t" type="gridvolume"><string name="filename" '
                                'value="density.vol"/></volume></medium>'),
                          "error", "media are not supported.*Heterogeneous", prepare=write_grid),
    # -- sensors and films --------------------------------------------------------------------
    "radiancemeter": Case(shape("cube"), sensor='<sensor type="radiancemeter"><point '
                          'name="origin" value="0, 2.5, 4"/><vector name="direction" '
                          'value="0, -2.1, -4"/><film type="hdrfilm"><integer name="width" '
                          'value="1"/><integer name="height" value="1"/><rfilter type="box"/>'
                          '</film></sensor>',
                          res=None, spp=4096, tol=0.12),
    "irradiancemeter": Case(shape("rectangle", inner='<sensor type="irradiancemeter"><film '
                                  'type="hdrfilm"><integer name="width" value="1"/><integer '
                                  'name="height" value="1"/><rfilter type="box"/></film>'
                                  '</sensor>'),
                            sensor="", res=None, spp=1 << 16, tol=0.06),
    "batch": Case(shape("cube"), sensor='<sensor type="batch">' + PERSPECTIVE.replace(
        '<film type="{film}"><integer name="width" value="32"/><integer name="height"\n'
        '            value="32"/><rfilter type="box"/></film>', "") * 2
        + '<film type="hdrfilm"><integer name="width" value="64"/><integer name="height" '
          'value="32"/></film></sensor>', res=None, tol=0.03),
    "specfilm": Case(shape("cube"), "error", "specfilm.*spectral", film="specfilm"),
}


def scene_xml(case: Case) -> str:
    sensor = case.sensor.format(medium=case.medium, film=case.film) if case.sensor else ""
    if case.film == "specfilm":
        sensor = sensor.replace('<rfilter type="box"/>', '<rfilter type="box"/><spectrum '
                                'name="band" filename="band.spd"/>')
    return (f'<scene version="3.0.0">\n{case.defs}\n{sensor}\n'
            f'<shape type="rectangle" id="floor"><transform name="to_world"><scale value="2"/>'
            f'<rotate x="1" angle="-90"/></transform>{FLOOR}</shape>\n'
            f'{case.objects}\n{LAMP}\n</scene>\n')


def discrad(*args, cwd=None) -> subprocess.CompletedProcess:
    """``discrad ARGS`` in a process of its own."""
    return subprocess.run([sys.executable, "-c", "from mitsuba_discrad.cli import main; main()",
                           *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def _warnings(text: str) -> list[str]:
    """Python's and Mitsuba's warnings in a command's output."""
    return [ln for ln in text.splitlines() if re.search(r"Warning: |\bWARN\b", ln)]


def _check_clean(p: subprocess.CompletedProcess, what: str) -> None:
    assert p.returncode >= 0, f"{what} crashed (signal {-p.returncode}):\n{p.stderr[-2000:]}"
    assert "Traceback" not in p.stderr, f"{what} ended in a traceback:\n{p.stderr[-3000:]}"


def path_brightness(xml: Path, res, spp: int = 256) -> float:
    """Mean of Mitsuba's path tracer (``spp``) from the scene's sensor at ``res``."""
    import mitsuba as mi

    from mitsuba_discrad.render.images import integrator_dict, make_sensor, render_image

    scene = mi.load_file(str(xml), optimize=False)
    img, _ = render_image(scene, integrator_dict("path"), make_sensor(scene, res, spp, 7), spp, 7)
    return float(img.mean())


def run_case(name: str, tmp: Path) -> dict:
    """Solve and render case ``name`` in ``tmp``; what it ended in (``outcome``: ok, warn,
    error), the error line, the warnings and the brightness ratio hybrid / path."""
    import mitsuba_discrad  # noqa: F401  (the variant)
    from mitsuba_discrad.files import read_exr

    case = CASES[name]
    if case.prepare is not None:
        case.prepare(tmp)
    if case.film == "specfilm":
        (tmp / "band.spd").write_text("400 1\n500 1\n600 1\n700 1\n")
    xml = tmp / "scene.xml"
    xml.write_text(scene_xml(case))
    sol = tmp / "sol"
    out: dict = {"warnings": []}
    p = discrad("solve", xml, "-o", sol, "--resolution", 16, "--sphere-radius", 2, "--quiet",
                cwd=tmp)
    steps = [("solve", p)]
    if p.returncode == 0:
        args = ["render", xml, "--solution", sol, "-o", tmp / "img.exr", "--spp", case.spp]
        p = discrad(*args, *(["--res", case.res] if case.res else []), cwd=tmp)
        steps.append(("render", p))
    for what, q in steps:
        _check_clean(q, what)
        out["warnings"].append(_warnings(q.stdout + q.stderr))
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    out.update(exit=p.returncode, step=steps[-1][0], errors=errors)
    if p.returncode != 0:
        out["outcome"] = "error"
        out["sol_left"] = sol.exists() and steps[-1][0] == "solve"
        return out
    out["outcome"] = "warn" if any(out["warnings"]) else "ok"
    if case.tol is not None:
        res = tuple(int(x) for x in case.res.split("x")) if case.res else None
        path = path_brightness(xml, res, max(256, case.spp))
        out["ratio"] = float(read_exr(tmp / "img.exr").mean()) / path
    return out


REFUSED = [name for name, case in CASES.items() if case.expect == "error"]
RENDERED = [name for name, case in CASES.items() if case.expect != "error"]


@pytest.mark.parametrize("name", REFUSED)
def test_refused_scene_is_one_error_line(name, tmp_path):
    """What cannot be modelled ends in one ``error:`` line naming it, exit 2, no solution
    directory left behind; never a traceback or a crash."""
    case = CASES[name]
    out = run_case(name, tmp_path)
    assert out["outcome"] == "error" and out["exit"] == 2 and len(out["errors"]) == 1, out
    assert re.search(case.match, out["errors"][0], re.I), out
    assert not out["sol_left"], out


@pytest.mark.parametrize("name", RENDERED)
def test_scene_solves_and_renders(name, tmp_path):
    """Each case works (within its tolerance of path), or works with one warning from each
    command naming what is approximated; never a traceback or a crash."""
    case = CASES[name]
    out = run_case(name, tmp_path)
    assert out["outcome"] == case.expect, out
    if case.expect == "warn":  # one warning from each command (each loads the scene)
        for found in out["warnings"]:
            assert len(found) == 1 and re.search(case.match, found[0]), out
    if case.tol is not None:
        assert abs(out["ratio"] - 1) < case.tol, out


# -- loose ends ----------------------------------------------------------------------------------

CHECKER = ('<bsdf type="diffuse"><texture name="reflectance" type="checkerboard"><rgb '
           'name="color0" value="0.8"/><rgb name="color1" value="0.1"/><transform '
           'name="to_uv"><scale x="6" y="6"/></transform></texture></bsdf>')


def _xml(tmp_path, objects: str, lamp: str = LAMP) -> Path:
    xml = tmp_path / "scene.xml"
    xml.write_text(scene_xml(Case(objects)).replace(LAMP, lamp))
    return xml


def test_scene_info_reflectance_of_a_texture_is_its_area_mean(tmp_path):
    """A checkerboard (0.8 / 0.1, 6x6 squares) on two triangles: both centroids read 0.8, the
    reported reflectance is the texture's mean over the surface, 0.45."""
    import json

    from click.testing import CliRunner

    from mitsuba_discrad.cli.app import main

    xml = _xml(tmp_path, shape("rectangle", CHECKER, place='<transform name="to_world">'
                               '<rotate x="1" angle="-90"/><translate y="0.01"/></transform>'))
    r = CliRunner().invoke(main, ["scene-info", str(xml), "--json"])
    assert r.exit_code == 0, r.output
    obj = next(s for s in json.loads(r.output)["shapes"] if s["id"] == "obj")
    assert abs(obj["reflectance"][0] - 0.45) < 0.01, obj


def test_bake_keeps_a_textured_emitter(tmp_path):
    """The bake's lamp mesh gets texture coordinates and emits its texture, as a solution's
    display mesh does (it used to emit the mean radiance)."""
    import mitsuba as mi

    from mitsuba_discrad import load_scene
    from mitsuba_discrad.compare.methods import bake_meshes, baked_scene
    from mitsuba_discrad.scene.materials import children, has_texture

    a = np.random.default_rng(5).uniform(2, 20, (3, 3, 3)).astype(np.float32)
    mi.Bitmap(a).write(str(tmp_path / "rad.exr"))
    lamp = LAMP.replace('<rgb name="radiance" value="10"/>',
                        '<texture name="radiance" type="bitmap"><string name="filename" '
                        'value="rad.exr"/><boolean name="raw" value="true"/></texture>')
    model = load_scene(str(_xml(tmp_path, shape("cube"), lamp)))
    baked, _ = bake_meshes(model, samples=1, edge=1.0)
    index = [s.id for s in model.shapes].index("lamp")
    assert baked[index].uv is not None and len(baked[index].uv) == len(baked[index].V)
    scene = baked_scene(model, baked)
    emitter = next(s for s in scene.shapes() if s.id() == "lamp").emitter()
    assert has_texture(emitter)
    assert children(emitter)["radiance"].class_name().startswith("BitmapTexture")


def test_no_emitter_names_every_light(tmp_path):
    from mitsuba_discrad import DiscradError, load_scene

    with pytest.raises(DiscradError, match="no area, point, spot, directional or projector "
                       "light, no environment"):
        load_scene(str(_xml(tmp_path, shape("cube"), lamp="")))
