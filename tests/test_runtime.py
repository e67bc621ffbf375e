"""Variant and libLLVM selection, with faked paths (no drjit involved)."""

import pytest

from mitsuba_discrad import runtime
from mitsuba_discrad.runtime import BackendError, choose_backend, llvm_version_of

CANDS = [(15, "/usr/lib/x86_64-linux-gnu/libLLVM-15.so"),
         (19, "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"),
         (17, "/usr/lib/llvm-17/lib/libLLVM.so")]


@pytest.mark.parametrize("path, version", [
    ("/usr/lib/x86_64-linux-gnu/libLLVM-15.so", 15),
    ("/usr/lib/x86_64-linux-gnu/libLLVM-14.0.6.so.1", 14),
    ("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", 19),
    ("/usr/lib64/libLLVM.so.18", 18),
    ("/usr/lib/llvm-17/lib/libLLVM.so", 17),
    ("/opt/homebrew/opt/llvm/lib/libLLVM.20.dylib", 20),
    ("/usr/lib/libfoo.so", None),
])
def test_llvm_version_of(path, version):
    assert llvm_version_of(path) == version


def test_newest_llvm_at_least_16_wins():
    b = choose_backend({}, cuda=False, llvm_candidates=CANDS)
    assert (b.variant, b.llvm_version, b.llvm_path) == (
        "llvm_ad_rgb", 19, "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")


def test_only_old_llvm_is_a_clear_error():
    with pytest.raises(BackendError) as ex:
        choose_backend({}, cuda=False, llvm_candidates=CANDS[:1])
    msg = str(ex.value)
    assert "libllvm19" in msg and "LLVM 15" in msg and "DRJIT_LIBLLVM_PATH" in msg


def test_no_llvm_at_all_is_a_clear_error():
    with pytest.raises(BackendError, match="found: none"):
        choose_backend({}, cuda=False, llvm_candidates=[])


def test_cuda_preferred_when_it_works():
    b = choose_backend({}, cuda=True, llvm_candidates=CANDS)
    assert b.variant == "cuda_ad_rgb" and b.cuda


def test_env_variant_overrides_cuda():
    b = choose_backend({"DISCRAD_VARIANT": "llvm_ad_rgb"}, cuda=True, llvm_candidates=CANDS)
    assert b.variant == "llvm_ad_rgb" and b.llvm_version == 19


def test_env_cuda_variant_needs_no_llvm():
    b = choose_backend({"DISCRAD_VARIANT": "cuda_ad_rgb"}, cuda=False, llvm_candidates=[])
    assert b.variant == "cuda_ad_rgb" and b.llvm_path is None


def test_explicit_llvm_path_is_honoured(tmp_path):
    lib = tmp_path / "libLLVM-18.so"
    lib.write_bytes(b"")
    b = choose_backend({"DRJIT_LIBLLVM_PATH": str(lib)}, cuda=False, llvm_candidates=CANDS)
    assert b.llvm_path == str(lib) and b.llvm_version == 18 and b.reason == "DRJIT_LIBLLVM_PATH"


def test_explicit_llvm_path_missing_is_an_error(tmp_path):
    with pytest.raises(BackendError, match="does not exist"):
        choose_backend({"DRJIT_LIBLLVM_PATH": str(tmp_path / "nope.so")}, cuda=False,
                       llvm_candidates=CANDS)


def test_search_collapses_symlinks_and_sorts(tmp_path):
    real = tmp_path / "libLLVM.so.19.1"
    real.write_bytes(b"")
    (tmp_path / "libLLVM-19.so").symlink_to(real)
    (tmp_path / "libLLVM-15.so").write_bytes(b"")
    found = runtime.find_llvm_candidates((str(tmp_path / "libLLVM*.so*"),))
    assert [v for v, _ in found] == [19, 15]


def test_package_picked_a_jit_variant(mi):
    """The variant is the package's choice (no test module sets one): import sets it."""
    import mitsuba_discrad

    assert mi.variant() is not None and mi.variant() == mitsuba_discrad.backend.variant
    assert mi.variant().startswith(("llvm_", "cuda_"))


def test_cli_without_backend_is_one_clear_error():
    """No usable libLLVM (a bad DRJIT_LIBLLVM_PATH, no GPU): exit 2, one line, what to do."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "discrad"
    env = dict(os.environ, DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so",
               DISCRAD_VARIANT="llvm_ad_rgb")
    r = subprocess.run([str(exe), "doctor"], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "libllvm19" in lines[0]
