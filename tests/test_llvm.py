"""Choosing a libLLVM drjit can use, and a clear message when there is none."""

import glob
import os
import re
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
    monkeypatch.setattr(llvm, "not_libllvm", lambda path: None)  # empty files: see test16
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "libLLVM-18.so"))
    assert llvm.configure([]) == str(tmp_path / "libLLVM-18.so")  # 18: the user's call
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "libLLVM-15.so"))
    with pytest.raises(llvm.LLVMError, match="is LLVM 15, which drjit cannot use"):
        llvm.configure([])
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "missing.so"))
    with pytest.raises(llvm.LLVMError, match="does not exist"):
        llvm.configure([])


def test04_this_process_runs_the_chosen_llvm(variant):
    if not variant.startswith("llvm_"):
        pytest.skip("not an LLVM variant")
    chosen = os.path.realpath(os.environ["DRJIT_LIBLLVM_PATH"])
    assert chosen in llvm.loaded_libraries()
    assert not llvm.is_known_broken(llvm.major_version(chosen))
    llvm.check_loaded()


def test05_versions_are_read_from_the_real_file(tmp_path):
    """A link's own name can mislead (libLLVM.so.1): the target's name counts."""
    (tmp_path / "libLLVM.so.19.1").write_bytes(b"")
    os.symlink(tmp_path / "libLLVM.so.19.1", tmp_path / "libLLVM.so.1")
    assert llvm.major_version(str(tmp_path / "libLLVM.so.1")) == 19
    assert llvm.major_version(str(tmp_path / "libLLVM.so")) is None
    assert llvm.major_version("/x/libLLVM-15.so.1") == 15


OLD = sorted(p for d in llvm.SEARCH_DIRS for p in glob.glob(os.path.join(d, "libLLVM-1[45].so*")))


@pytest.mark.skipif(not OLD, reason="no LLVM 14 or 15 on this machine")
def test06_old_llvm_gets_a_message_not_a_crash(tmp_path):
    """Pointed at LLVM 14/15, init() and the CLI stop with the install command
    before drjit can load it (it would abort mid-render)."""
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=OLD[0])
    result = subprocess.run([sys.executable, "-c", "import mitsuba_phong; mitsuba_phong.init()"],
                            env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert "which drjit cannot use" in result.stderr and "apt-get install libllvm19" in result.stderr
    assert "LLVM ERROR" not in result.stderr
    (tmp_path / "x.xml").write_text("<scene version='3.0.0'/>")
    cli = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", str(tmp_path / "x.xml"),
                          "-o", str(tmp_path / "x.exr")], env=env, capture_output=True, text=True,
                         timeout=120)
    assert cli.returncode == 1 and len(cli.stderr.strip().splitlines()) == 1
    assert "apt-get install libllvm19" in cli.stderr
    check = subprocess.run([sys.executable, "-m", "mitsuba_phong", "llvm"], env=env,
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 1 and "which drjit cannot use" in check.stderr


def test08_cli_prints_the_library_in_use():
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "llvm"], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0
    assert llvm.major_version(result.stdout.strip()) in range(llvm.OLDEST_WORKING, llvm.NEWEST_VERSION + 1)


@pytest.mark.skipif(not OLD, reason="no LLVM 14 or 15 on this machine")
def test07_another_librarys_old_llvm_is_not_drjits():
    """Mesa's llvmpipe links LLVM 15: mapped beside drjit's library, it is no error."""
    code = ("import ctypes, mitsuba_phong; mitsuba_phong.init(); "
            f"ctypes.CDLL({OLD[0]!r}); mitsuba_phong.llvm.check_loaded(); mitsuba_phong.register(); print('ok')")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.stdout.strip() == "ok", result.stderr


@pytest.mark.skipif("avx2" not in llvm.host_flags(), reason="this CPU has no AVX2")
def test09_target_makes_drjit_generate_avx2_code():
    """$MITSUBA_PHONG_LLVM_TARGET=avx2: init() has drjit generate 8-wide AVX2
    code, which is how the suite covers AVX2 machines on an AVX-512 one."""
    code = "import mitsuba_phong; mitsuba_phong.init(); print(mitsuba_phong.llvm.target())"
    env = dict(os.environ, MITSUBA_PHONG_LLVM_TARGET="avx2")
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                            timeout=120)
    assert result.stdout.strip() == str(("haswell", "+avx2,+fma,+avx,+sse4.2,-avx512f", 8)), result.stderr


def test10_unknown_target_is_a_clear_error():
    code = "import mitsuba_phong; mitsuba_phong.init()"
    env = dict(os.environ, MITSUBA_PHONG_LLVM_TARGET="sse9")
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode != 0
    assert "MITSUBA_PHONG_LLVM_TARGET must be one of avx2, got 'sse9'" in result.stderr


def test11_our_search_finding_none_leaves_drjit_to_search(tmp_path, monkeypatch):
    """No DRJIT_LIBLLVM_PATH and no supported library in the search folders
    (empty, or only versions known to fail): no error, nothing set."""
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    assert llvm.configure([str(tmp_path / "empty")]) is None
    assert llvm.configure(fake_libraries(tmp_path, ["libLLVM-15.so.1", "libLLVM-23.so"])) is None
    assert "DRJIT_LIBLLVM_PATH" not in os.environ


def test12_init_runs_on_the_library_drjit_finds_itself():
    """init() with our search finding nothing: drjit's own pick (here the
    system's, which the Makefile installs where missing) is loaded and checked."""
    code = ("import os, mitsuba_phong; from mitsuba_phong import llvm; "
            "del os.environ['DRJIT_LIBLLVM_PATH']; search = llvm.configure; "
            "llvm.configure = lambda: search([]); mitsuba_phong.init(); "
            "print(os.environ.get('DRJIT_LIBLLVM_PATH'), *llvm.loaded_libraries())")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    configured, *loaded = result.stdout.split()
    assert configured == "None" and loaded
    assert not any(llvm.is_known_broken(llvm.major_version(p)) for p in loaded)


def test13_drjit_finding_no_library_is_one_line_naming_the_package(tmp_path):
    """Where no libLLVM can be loaded (here: an empty file of a good name),
    init() and the CLI end with one line naming the package (the file is
    refused before drjit would try it: test16)."""
    (tmp_path / "libLLVM-19.so").write_bytes(b"")
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=str(tmp_path / "libLLVM-19.so"))
    result = subprocess.run([sys.executable, "-c", "import mitsuba_phong; mitsuba_phong.init()"],
                            env=env, capture_output=True, text=True, timeout=120)
    assert f"mitsuba_phong.llvm.LLVMError: mitsuba_phong: DRJIT_LIBLLVM_PATH={tmp_path}/libLLVM-19.so " \
           "is not a shared library that loads" in result.stderr
    (tmp_path / "x.xml").write_text("<scene version='3.0.0'/>")
    cli = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", str(tmp_path / "x.xml"),
                          "-o", str(tmp_path / "x.exr")], env=env, capture_output=True, text=True,
                         timeout=120)
    last = cli.stderr.strip().splitlines()[-1]
    assert cli.returncode == 1 and "Traceback" not in cli.stderr
    assert last.startswith(f"mitsuba-phong: error: DRJIT_LIBLLVM_PATH={tmp_path}/libLLVM-19.so is not")
    assert "apt-get install libllvm19" in last and str(tmp_path / "libLLVM-19.so") in last


def test14_drjits_own_pick_is_refused_only_if_known_to_fail(monkeypatch):
    """None configured: a known-broken library alone is drjit's (refused with
    the install command); beside one of another version, it is another
    library's (Mesa's llvmpipe links LLVM 15)."""
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(llvm, "loaded_libraries", lambda: {"/x/libLLVM-15.so.1"})
    with pytest.raises(llvm.LLVMError, match="drjit loaded /x/libLLVM-15.so.1 .LLVM 15., which "
                                             "aborts renders; install LLVM 19"):
        llvm.check_loaded()
    monkeypatch.setattr(llvm, "loaded_libraries", lambda: {"/x/libLLVM-15.so.1", "/y/libLLVM.so.19.1"})
    llvm.check_loaded()


def test15_cli_fails_when_our_search_finds_none(monkeypatch, capsys):
    """`mitsuba-phong llvm` (the Makefile installs libllvm19 when it fails)
    exits 1 with what it found and what to install."""
    from mitsuba_phong import cli

    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(llvm, "candidates", lambda search_dirs: [(15, "/x/libLLVM-15.so.1")])
    assert cli.main(["llvm"]) == 1
    err = capsys.readouterr().err
    assert "no libLLVM that drjit can use was found (found: 15 (/x/libLLVM-15.so.1)" in err
    assert "apt-get install libllvm19" in err and len(err.strip().splitlines()) == 1


def test16_a_user_path_that_is_no_libllvm_is_one_line_and_exit_1(tmp_path):
    """DRJIT_LIBLLVM_PATH at libc or at random bytes: `mitsuba-phong llvm`
    printed it with exit status 0 (drjit failed later); now one line saying
    why it is no libLLVM, exit status 1. A real libLLVM still passes."""
    (tmp_path / "libLLVM-19.so").write_bytes(os.urandom(4096))
    with open("/proc/self/maps") as maps:  # this process's libc, by its path
        libc = next(line.split()[-1] for line in maps if re.search(r"/libc[.-][\w.]*so", line))
    cases = [(str(tmp_path / "libLLVM-19.so"), "is not a shared library that loads"),
             (libc, "is not a libLLVM (it does not export LLVM's C API: LLVMContextCreate)")]
    for path, message in cases:
        result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "llvm"], capture_output=True, text=True,
                                env=dict(os.environ, DRJIT_LIBLLVM_PATH=path), timeout=120)
        assert result.returncode == 1 and result.stdout == "", (path, result)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and f"DRJIT_LIBLLVM_PATH={path} {message}" in lines[0]
        assert "apt-get install libllvm19" in lines[0]
    assert llvm.not_libllvm(llvm.find_libllvm()) is None
