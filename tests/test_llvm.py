"""Choosing a libLLVM drjit can use, and a clear message when there is none."""

import glob
import os
import subprocess
import sys

import pytest

from mitsuba_phong import llvm


def fake_libraries(folder, names):
    for name in names:
        (folder / name).write_bytes(b"")
    return [str(folder)]


def test01_picks_newest_verified_version(tmp_path):
    dirs = fake_libraries(tmp_path, ["libLLVM-14.so.1", "libLLVM-15.so", "libLLVM.so.19.1",
                                     "libLLVM-23.so"])
    assert llvm.find_libllvm(dirs) == str(tmp_path / "libLLVM.so.19.1")


def test02_only_broken_versions_is_a_clear_error(tmp_path):
    dirs = fake_libraries(tmp_path, ["libLLVM-14.so", "libLLVM-15.so.1", "libLLVM-16.so"])
    with pytest.raises(llvm.LLVMError) as info:
        llvm.find_libllvm(dirs)
    message = str(info.value)
    assert "found: 14" in message and "15" in message and "16" in message
    assert "apt-get install libllvm19" in message and "DRJIT_LIBLLVM_PATH" in message
    with pytest.raises(llvm.LLVMError, match="found: none"):
        llvm.find_libllvm([str(tmp_path / "empty")])


def test03_user_path_is_honoured_unless_known_broken(tmp_path, monkeypatch):
    fake_libraries(tmp_path, ["libLLVM-18.so", "libLLVM-15.so"])
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "libLLVM-18.so"))
    assert llvm.configure([]) == str(tmp_path / "libLLVM-18.so")  # 18: the user's call
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "libLLVM-15.so"))
    with pytest.raises(llvm.LLVMError, match="is LLVM 15, which drjit cannot use"):
        llvm.configure([])
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "missing.so"))
    with pytest.raises(llvm.LLVMError, match="does not exist"):
        llvm.configure([])


def test04_this_process_runs_a_working_llvm(variant):
    if not variant.startswith("llvm_"):
        pytest.skip("not an LLVM variant")
    versions = llvm.loaded_versions()
    assert versions and not any(llvm.is_known_broken(v) for v in versions)


OLD = sorted(p for d in llvm.SEARCH_DIRS for p in glob.glob(os.path.join(d, "libLLVM-1[45].so*")))


@pytest.mark.skipif(not OLD, reason="no LLVM 14 or 15 on this machine")
def test05_old_llvm_gets_a_message_not_a_crash(tmp_path):
    """Pointed at LLVM 14/15, init() and the CLI stop with the install command
    before drjit can load it (it would abort mid-render)."""
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=OLD[0])
    result = subprocess.run([sys.executable, "-c", "import mitsuba_phong; mitsuba_phong.init()"],
                            env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert "which drjit cannot use" in result.stderr and "apt-get install libllvm19" in result.stderr
    assert "LLVM ERROR" not in result.stderr
    (tmp_path / "x.xml").write_text("<scene version='3.0.0'/>")
    cli = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", "x.xml", "-o",
                          str(tmp_path / "x.exr")], env=env, capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert cli.returncode == 1 and len(cli.stderr.strip().splitlines()) == 1
    assert "apt-get install libllvm19" in cli.stderr
