"""The ``discrad`` command line: doctor, scene-info, the error contract (exit 2, one
``error: ...`` line on stderr, no traceback) and library parameters named by their flags."""

import json
import math
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

import mitsuba_discrad
from mitsuba_discrad.cli import main
from mitsuba_discrad.cli.app import DiscradGroup, flag
from mitsuba_discrad.errors import DiscradError, ParameterError

CBOX_IDS = ["floor", "ceiling", "back", "red-wall", "green-wall", "short-block", "tall-block",
            "light"]
DISCRAD = Path(sys.executable).with_name("discrad")


def invoke(*args):
    return CliRunner().invoke(main, list(args))


def one_json_object(stdout: str) -> dict:
    text = stdout.strip()
    assert text.startswith("{") and "\n" not in text, stdout
    obj = json.loads(text)
    assert isinstance(obj, dict)
    return obj


def assert_user_error(result, *fragments):
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    assert result.stdout == ""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1, result.stderr
    for f in fragments:
        assert f in errors[0], (f, errors[0])
    return errors[0]


# --------------------------------------------------------------------------------------------
# doctor


COMMANDS = ["bench", "compare", "demo", "doctor", "export", "flythrough", "reference", "render",
            "report", "scene-info", "solve"]


def test_help_lists_commands():
    r = invoke("--help")
    assert r.exit_code == 0
    lines = r.stdout.split("Commands:")[1].splitlines()
    assert [line.split()[0] for line in lines if line.startswith("  ")] == COMMANDS
    assert sorted(main.commands) == COMMANDS


def test_version():
    r = invoke("--version")
    assert r.exit_code == 0 and mitsuba_discrad.__version__ in r.stdout


def test_doctor_json(mi):
    import drjit

    r = invoke("doctor", "--json")
    assert r.exit_code == 0, r.output
    info = one_json_object(r.stdout)
    assert {"variant", "llvm_path", "mitsuba", "drjit"} <= set(info)
    assert info["variant"] == mi.variant() == mitsuba_discrad.backend.variant
    assert info["mitsuba"] == mi.__version__
    assert info["drjit"] == drjit.__version__
    if info["variant"].startswith("llvm"):
        assert info["llvm_path"] and Path(info["llvm_path"]).exists()


def test_doctor_human():
    r = invoke("doctor")
    assert r.exit_code == 0
    first = {line.split()[0]: line.split(maxsplit=1)[1] for line in r.stdout.splitlines()
             if line.strip()}
    assert first["variant"] == mitsuba_discrad.backend.variant


# --------------------------------------------------------------------------------------------
# scene-info


def test_scene_info_json_cornell_box():
    r = invoke("scene-info", "cornell-box", "--json")
    assert r.exit_code == 0, r.output
    info = one_json_object(r.stdout)
    assert {"shapes", "emitters", "bbox"} <= set(info)
    assert len(info["shapes"]) == 8
    assert [s["id"] for s in info["shapes"]] == CBOX_IDS
    model = mitsuba_discrad.load_scene("cornell-box")
    for s, m in zip(info["shapes"], model.shapes, strict=True):
        assert {"id", "triangles", "area", "material", "reflectance", "emission"} <= set(s)
        assert s["triangles"] == len(m.F) == (12 if "block" in s["id"] else 2)
        assert s["area"] == pytest.approx(m.area, rel=1e-12)
        assert s["material"] == "diffuse"
        assert len(s["reflectance"]) == 3 and len(s["emission"]) == 3
    by_id = {s["id"]: s for s in info["shapes"]}
    assert by_id["light"]["emission"] == pytest.approx([17, 12, 4])
    assert by_id["red-wall"]["reflectance"] == pytest.approx([0.63, 0.065, 0.05], rel=1e-6)
    assert by_id["green-wall"]["area"] == pytest.approx(0.5488 * 0.5592, rel=1e-6)
    assert [(e["type"], e["shape"]) for e in info["emitters"]] == [("area", "light")]
    assert info["bbox"][0] == pytest.approx([0, 0, 0], abs=1e-6)
    assert info["bbox"][1] == pytest.approx([0.556, 0.5488, 0.5592], abs=1e-6)


def test_scene_info_human_mentions_ids():
    r = invoke("scene-info", "cornell-box")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    for sid in CBOX_IDS:
        assert any(line.split()[:1] == [sid] for line in lines), sid
    light = next(line for line in lines if line.startswith("light "))
    assert "(17, 12, 4)" in light
    assert "emitter: area light" in r.stdout and "bbox:" in r.stdout


def test_scene_info_defines_and_tessellation():
    r = invoke("scene-info", "thin-wall", "-D", "wall_thickness=0.01", "--json")
    assert r.exit_code == 0, r.output
    wall = {s["id"]: s for s in one_json_object(r.stdout)["shapes"]}["wall"]
    assert wall["area"] == pytest.approx(2 + 4 * 0.01, rel=1e-6)

    r = invoke("scene-info", "furnace", "--define", "rho=0.8", "-D", "le=2", "--json")
    assert r.exit_code == 0, r.output
    for s in one_json_object(r.stdout)["shapes"]:
        assert s["reflectance"] == pytest.approx([0.8] * 3, rel=1e-6)
        assert s["emission"] == pytest.approx([2.0] * 3, rel=1e-6)

    r = invoke("scene-info", "cornell-box-specular", "--tessellation", "1", "--json")
    assert r.exit_code == 0, r.output
    sphere = {s["id"]: s for s in one_json_object(r.stdout)["shapes"]}["mirror-sphere"]
    assert sphere["triangles"] == 80 and sphere["material"] == "delta"
    assert sphere["area"] < 4 * math.pi * 0.1**2


def test_scene_info_xml_path(tmp_path):
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nf 1 2 3 4\n")
    path = tmp_path / "mine.xml"
    path.write_text('<scene version="3.0.0"><shape type="obj" id="quad">'
                    '<string name="filename" value="q.obj"/><emitter type="area"/>'
                    '</shape></scene>')
    r = invoke("scene-info", str(path), "--json")
    assert r.exit_code == 0, r.output
    info = one_json_object(r.stdout)
    assert info["shapes"][0]["id"] == "quad" and info["shapes"][0]["area"] == pytest.approx(2)


# --------------------------------------------------------------------------------------------
# user errors: exit 2, one "error: ..." line, no traceback


def test_unknown_scene_name():
    assert_user_error(invoke("scene-info", "no-such-scene"), "unknown scene 'no-such-scene'",
                      "cornell-box")


def test_missing_file(tmp_path):
    assert_user_error(invoke("scene-info", str(tmp_path / "absent.xml"), "--json"),
                      "scene file not found", "absent.xml")


def test_malformed_xml(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text('<scene version="3.0.0">\n  <shape type="obj">\n')
    assert_user_error(invoke("scene-info", str(path)), "Mitsuba could not load the scene",
                      "broken.xml")


def test_missing_mesh(tmp_path):
    path = tmp_path / "missing-mesh.xml"
    path.write_text('<scene version="3.0.0"><shape type="obj">'
                    '<string name="filename" value="absent.obj"/></shape></scene>')
    assert_user_error(invoke("scene-info", str(path)), "absent.obj")


def test_scene_without_emitter(tmp_path):
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    path = tmp_path / "dark.xml"
    path.write_text('<scene version="3.0.0"><shape type="obj">'
                    '<string name="filename" value="q.obj"/></shape></scene>')
    assert_user_error(invoke("scene-info", str(path)), "no emitter")


@pytest.mark.parametrize("define", ["rho", "=0.5", ""])
def test_bad_define_syntax(define):
    r = invoke("scene-info", "furnace", "-D", define)
    if define.startswith("="):  # NAME empty: Mitsuba reports an unused parameter
        assert_user_error(r)
    else:
        assert_user_error(r, "--define expects NAME=VALUE", repr(define))


def test_bad_define_value_and_name():
    assert_user_error(invoke("scene-info", "furnace", "-D", "rho=abc"), "abc")
    assert_user_error(invoke("scene-info", "furnace", "-D", "no_such=1"), "no_such")


def test_bad_option_is_a_usage_error():
    r = invoke("scene-info", "furnace", "--tessellation", "many")
    assert r.exit_code == 2 and "Traceback" not in r.output


# --------------------------------------------------------------------------------------------
# library errors name parameters; the CLI names its flags


def test_parameter_error_names_the_parameter():
    ex = ParameterError("transfer_radius", -1, "must be > 0 (voxel sizes), got -1")
    assert isinstance(ex, DiscradError)
    assert (ex.param, ex.value) == ("transfer_radius", -1)
    assert str(ex) == "transfer_radius must be > 0 (voxel sizes), got -1"
    assert ex.message(flag) == "--transfer-radius must be > 0 (voxel sizes), got -1"
    # several parameters, braces in a value left alone
    ex = ParameterError("max_memory", 1, template="{{x}}: lower {resolution} or raise {max_memory}")
    assert str(ex) == "{x}: lower resolution or raise max_memory"
    assert ex.message(flag) == "{x}: lower --resolution or raise --max-memory"
    back = pickle.loads(pickle.dumps(ex))  # Dask workers send errors back pickled
    assert type(back) is ParameterError and str(back) == str(ex) and back.param == "max_memory"
    with pytest.raises(TypeError):
        ParameterError("x", 1)


def test_flags_of_parameters():
    assert flag("transfer_radius") == "--transfer-radius" and flag("res") == "--res"
    assert flag("fmt") == "--format" and flag("out_exr") == "-o"
    assert flag("kind") == "--integrator"


def test_parameter_error_becomes_one_error_line_with_the_flag():
    group = DiscradGroup()

    @group.command()
    def boom():
        raise ParameterError("out_exr", "x.png", "must name an .exr file, got x.png")

    assert_user_error(CliRunner().invoke(group, ["boom"]), "error: -o must name an .exr file, "
                      "got x.png")


@pytest.mark.parametrize("args, message", [
    (["--res", "0x0"], "error: --res '0x0' is out of range"),
    (["--res", "abc"], "error: --res expects WxH (e.g. 256x256), got 'abc'"),
])
def test_library_error_names_the_flag(tmp_path, args, message):
    r = invoke("render", "cornell-box", "--solution", str(tmp_path), "-o",
               str(tmp_path / "x.exr"), *args)
    assert assert_user_error(r) == message


# --------------------------------------------------------------------------------------------
# the installed console script: real exit codes and streams


def test_console_script(tmp_path):
    assert DISCRAD.exists(), DISCRAD
    bad = subprocess.run([str(DISCRAD), "scene-info", "no-such-scene", "--json"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert bad.returncode == 2, bad
    assert bad.stdout == ""
    assert "Traceback" not in bad.stderr
    errors = [line for line in bad.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and "unknown scene 'no-such-scene'" in errors[0], bad.stderr

    ok = subprocess.run([str(DISCRAD), "scene-info", "plates", "--json"],
                        capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    info = one_json_object(ok.stdout)  # nothing but the JSON object on the real stdout
    assert [s["id"] for s in info["shapes"]] == ["emitter", "receiver"]
    assert [s["area"] for s in info["shapes"]] == pytest.approx([1.0, 1.0])


def test_mitsuba_log_goes_to_stderr(tmp_path):
    """Mitsuba's own warnings (here: an irradiance meter with a non-box filter) go to stderr,
    so that ``--json`` keeps stdout to exactly one object."""
    import subprocess
    import sys

    xml = tmp_path / "meter.xml"
    xml.write_text("""<scene version="3.0.0">
  <shape type="rectangle" id="floor"><bsdf type="diffuse"/></shape>
  <shape type="sphere"><point name="center" x="0" y="0" z="2"/><float name="radius" value="0.2"/>
    <emitter type="area"><rgb name="radiance" value="5"/></emitter></shape>
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/>
    <integer name="height" value="8"/></film></sensor>
  <sensor type="irradiancemeter"><film type="hdrfilm"><integer name="width" value="1"/>
    <integer name="height" value="1"/><rfilter type="gaussian"/></film></sensor>
</scene>""")
    code = ("import sys; from mitsuba_discrad.cli import main; "
            "sys.argv = ['discrad'] + sys.argv[1:]; main()")
    r = subprocess.run([sys.executable, "-c", code, "scene-info", str(xml), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    json.loads(r.stdout)  # one object, nothing else
    assert "WARN" in r.stderr


def test_start_up_and_exit_cost_issue_14():
    """The ``discrad`` process keeps the garbage collector off the imports' objects (its exit's
    full collections cost about 0.4 s), a program that calls :data:`main` does not; and
    the package does not import scipy.spatial (needed by a display fallback only)."""
    from mitsuba_discrad.cli.app import is_process_command

    assert not is_process_command()  # pytest: no gc.freeze() in a test run
    code = ("import sys, gc; import mitsuba_discrad.cli as c; "
            "print('scipy.spatial' in sys.modules, gc.get_freeze_count() > 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False"]
    r = subprocess.run([str(DISCRAD), "doctor", "--json"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    json.loads(r.stdout)
