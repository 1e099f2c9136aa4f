"""Output folders that someone else can write (issue 24 §1, §2): the lab acts
only on journals and temporaries it can only have written itself, for this
user, and no wait on a folder's lock outlasts a signal or LOCK_WAIT.

The planted files belong to another user where the tests run as root (as CI
does): the attack of the issue, a journal another user leaves in a shared
folder, followed by root's render."""

import fcntl
import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import warnings

import pytest

from mitsuba_phong import atomic, io

#: Another user's uid for the planted files (nobody).
OTHER = 65534
as_root = pytest.mark.skipif(os.geteuid() != 0, reason="planting another user's files needs root")


def shared_and_private(tmp_path):
    """A sticky world-writable folder S (like /tmp) and a 0700 folder R with a
    secret and a config, as in the issue's probe."""
    shared, private = tmp_path / "S", tmp_path / "R"
    shared.mkdir()
    shared.chmod(0o1777)
    private.mkdir(mode=0o700)
    (private / "secret.txt").write_text("root's secret")
    (private / "config").write_text("root's config")
    (shared / "payload").write_text("another user's payload")
    return shared, private


def plant(path: pathlib.Path, text: str, uid: int = OTHER) -> None:
    path.write_text(text)
    os.chown(path, uid, uid)


def write_pair(folder: pathlib.Path):
    """io.write_images into ``folder`` (a render's pair), the warnings caught."""
    import numpy as np

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        io.write_images(np.full((2, 2, 3), 0.5, np.float32), str(folder / "out.exr"))
    return [str(w.message) for w in caught if issubclass(w.category, atomic.UntrustedFile)]


@as_root
def test01_another_users_journal_renames_nothing(tmp_path):
    """The issue's attack: a journal another user planted in a shared folder,
    naming files in root's 0700 folder. Root's write renames none of them,
    says so once, and leaves the foreign journal where it is."""
    shared, private = shared_and_private(tmp_path)
    renames = [[str(shared / "payload"), str(private / "config")],
               [str(private / "secret.txt"), str(shared / "stolen.txt")]]
    plant(shared / f".report.exr{atomic.JOURNAL_SUFFIX}", json.dumps({"renames": renames}))
    said = write_pair(shared)
    assert (private / "config").read_text() == "root's config"
    assert (private / "secret.txt").read_text() == "root's secret"
    assert not (shared / "stolen.txt").exists() and (shared / "payload").exists()
    assert len(said) == 1 and "another user" in said[0], said
    assert (shared / f".report.exr{atomic.JOURNAL_SUFFIX}").exists()  # not ours to remove
    assert (shared / "out.exr").exists() and (shared / "out.png").exists()


@pytest.mark.parametrize("entries", [
    [["{S}/payload", "{R}/config"]],  # another folder
    [["../R/config", "out.exr"]],  # relative, out of the folder
    [["payload", "out.exr"]],  # not a temporary of its file
    [[".out.exr.pid1-abc.mitsuba-phong-tmp", "../R/config"]],
    [[".config.pid1-abc.mitsuba-phong-tmp", "config"]],  # not the journal of its files
], ids=["other folder", "relative path", "not a temporary", "final name elsewhere", "other files"])
def test02_a_journal_of_ours_names_only_its_folders_temporaries(tmp_path, entries):
    """Even a journal this user wrote is followed only where it names this
    folder's temporaries beside their files: a journal is never a list of
    instructions to carry out anywhere."""
    shared, private = shared_and_private(tmp_path)
    (shared / ".out.exr.pid1-abc.mitsuba-phong-tmp").write_text("a temporary")
    (shared / ".config.pid1-abc.mitsuba-phong-tmp").write_text("a temporary")
    text = json.dumps({"renames": [[t.format(S=shared, R=private), p.format(S=shared, R=private)]
                                   for t, p in entries]})
    (shared / f".out.exr{atomic.JOURNAL_SUFFIX}").write_text(text)
    said = write_pair(shared)
    assert (private / "config").read_text() == "root's config" and (shared / "payload").exists()
    assert not (shared / "config").exists()
    assert len(said) == 1, said
    assert not (shared / f".out.exr{atomic.JOURNAL_SUFFIX}").exists()  # ours and useless: removed


@pytest.mark.parametrize("text", ["[]", "null", "5", '{"renames": 5}', "[[1, 2]]", '[["a"]]',
                                  '{"renames": [[1, 2]]}', '{"renames": [["a"]]}', '{"renames": []}',
                                  "{", "\xff\xfe"])
def test03_a_malformed_journal_is_said_once_and_removed(tmp_path, text):
    """A malformed journal of this user's: the write succeeds, the journal is
    removed (so the next write does not meet it again), one warning."""
    (tmp_path / f".out.exr{atomic.JOURNAL_SUFFIX}").write_text(text)
    said = write_pair(tmp_path)
    assert len(said) == 1 and "not a journal" in said[0], said
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]
    assert write_pair(tmp_path) == []


def test04_a_fifo_a_device_link_or_a_huge_journal_is_never_read(tmp_path):
    """A FIFO (reading one waits for a writer), a link to /dev/zero (reading
    it never ends) and a journal past JOURNAL_LIMIT: each is refused at once,
    in a child with a deadline that would end a hang."""
    code = f"""
import os, warnings
import numpy as np
from mitsuba_phong import atomic, io, leftovers
folder = {str(tmp_path)!r}
os.mkfifo(os.path.join(folder, ".a.exr" + atomic.JOURNAL_SUFFIX))
os.symlink("/dev/zero", os.path.join(folder, ".b.exr" + atomic.JOURNAL_SUFFIX))
with open(os.path.join(folder, ".c.exr" + atomic.JOURNAL_SUFFIX), "w") as file:
    file.write(" " * (leftovers.JOURNAL_LIMIT + 1))
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    io.write_images(np.zeros((2, 2, 3), np.float32), os.path.join(folder, "out.exr"))
print(len([w for w in caught if issubclass(w.category, atomic.UntrustedFile)]))
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.split() == ["3"], result.stderr
    names = sorted(os.listdir(tmp_path))
    assert "out.exr" in names and not any(n.endswith(atomic.TEMP_SUFFIX) for n in names), names


@as_root
def test05_another_users_temporaries_are_left_alone(tmp_path):
    """A file named like a dead writer's temporary but another user's (or a
    link, or with a second name) is not removed; this user's orphans are."""
    orphan = tmp_path / ".out.exr.pid999999999-abc.mitsuba-phong-tmp"
    foreign = tmp_path / ".x.exr.pid999999999-abc.mitsuba-phong-tmp"
    linked = tmp_path / ".y.exr.pid999999999-abc.mitsuba-phong-tmp"
    orphan.write_text("ours")
    plant(foreign, "theirs")
    (tmp_path / "keep").write_text("a file with a second name")
    os.link(tmp_path / "keep", linked)
    write_pair(tmp_path)
    assert not orphan.exists() and foreign.read_text() == "theirs" and linked.exists()


def test06_a_journal_of_ours_is_still_completed(tmp_path):
    """What the journal is for: a writer killed between two renames (PID no
    longer running) left the new EXR renamed and the PNG as a temporary; the
    next write into the folder completes the pair first."""
    dead = 999999999
    png_tmp = tmp_path / f".out.png.pid{dead}-abc{atomic.TEMP_SUFFIX}"
    png_tmp.write_text("the new preview")
    (tmp_path / "out.exr").write_text("the new render")
    (tmp_path / "out.png").write_text("the earlier preview")
    exr_tmp = f".out.exr.pid{dead}-abd{atomic.TEMP_SUFFIX}"
    (tmp_path / f".out.exr{atomic.JOURNAL_SUFFIX}").write_text(
        json.dumps({"renames": [[exr_tmp, "out.exr"], [png_tmp.name, "out.png"]]}))
    atomic.write(str(tmp_path / "other.txt"), lambda tmp: pathlib.Path(tmp).write_text("x"))
    assert (tmp_path / "out.png").read_text() == "the new preview"
    assert sorted(os.listdir(tmp_path)) == ["other.txt", "out.exr", "out.png"]


def test07_the_writer_writes_through_its_own_descriptor(tmp_path):
    """A temporary's name swapped for a link (what another user can do in a
    folder without the sticky bit) does not redirect the data: the writer
    writes the file the lab made."""
    victim = tmp_path / "victim"
    victim.write_text("untouched")

    def swap_then_write(tmp):
        (name,) = [n for n in os.listdir(tmp_path) if n.endswith(atomic.TEMP_SUFFIX)]
        os.replace(tmp_path / name, tmp_path / "moved")
        os.symlink(victim, tmp_path / name)
        pathlib.Path(tmp).write_text("the render")
    atomic.write(str(tmp_path / "out.txt"), swap_then_write)
    assert victim.read_text() == "untouched"
    assert (tmp_path / "moved").read_text() == "the render"


def hold_lock(folder):
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def test08_a_lock_held_past_lock_wait_is_refused_by_name(tmp_path, monkeypatch):
    """Another process holding the folder's lock: the write waits LOCK_WAIT,
    then refuses with the folder named, the earlier file and no temporary
    left."""
    monkeypatch.setattr(atomic, "LOCK_WAIT", 0.2)
    (tmp_path / "out.txt").write_text("earlier")
    fd = hold_lock(tmp_path)
    try:
        with pytest.raises(OSError, match="held the lock of the folder") as raised:
            atomic.write(str(tmp_path / "out.txt"), lambda tmp: pathlib.Path(tmp).write_text("new"))
    finally:
        os.close(fd)
    assert raised.value.filename == str(tmp_path / "out.txt")
    assert os.listdir(tmp_path) == ["out.txt"] and (tmp_path / "out.txt").read_text() == "earlier"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test09_a_signal_ends_a_render_waiting_for_a_held_lock(tmp_path, signum):
    """The issue's probe: another process holds the output folder's lock
    while root renders; the signal ends the render with its exit status and
    one line, no temporary left (before: ignored until the lock went)."""
    fd = hold_lock(tmp_path)
    try:
        process = subprocess.Popen(
            [sys.executable, "-m", "mitsuba_phong", "render", "sphere", "-D", "res=16", "--spp", "1",
             "-o", str(tmp_path / "out.exr")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        waiting = threading.Event()

        def watch():  # the render's temporaries on disk: it waits for the lock
            while process.poll() is None and not waiting.is_set():
                if sum(n.endswith(atomic.TEMP_SUFFIX) for n in os.listdir(tmp_path)) == 2:
                    waiting.set()
                waiting.wait(0.01)
        watcher = threading.Thread(target=watch)
        watcher.start()
        watcher.join(120)
        assert waiting.is_set(), process.communicate()
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=60)
    finally:
        os.close(fd)
    assert process.returncode == 128 + signum, stderr
    assert [line for line in stderr.splitlines() if line.startswith("mitsuba-phong")] == [
        f"mitsuba-phong: interrupted{'' if signum == signal.SIGINT else ' by ' + signal.Signals(signum).name}"
        "; no output written"], stderr
    assert os.listdir(tmp_path) == []


def test10_the_command_line_says_an_ignored_file_in_one_line(tmp_path):
    """A render into a folder with a malformed journal: one warning line on
    stderr naming it, exit 0, the pair written."""
    journal = tmp_path / f".old.exr{atomic.JOURNAL_SUFFIX}"
    journal.write_text("[[1, 2]]")
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", "sphere", "-D", "res=8", "--spp", "1",
                             "-o", str(tmp_path / "out.exr")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert [line for line in result.stderr.splitlines() if line.startswith("mitsuba-phong")] == [
        f"mitsuba-phong: warning: ignored '{journal}': it is not a journal of renames, so this lab did not "
        "write it"], result.stderr
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]


def test11_a_name_without_room_for_its_temporary_is_refused_first(tmp_path):
    """An output name of 219–251 bytes fit the folder but not the temporary
    beside it (before: 'File name too long' after the render): refused
    before anything renders, saying how long a name may be; from Python the
    OSError names the file."""
    import numpy as np

    longest = 255 - atomic.TEMPORARY_ADDS
    out = tmp_path / ("a" * (longest - 3) + ".exr")  # its inspection pair's name is longer still
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", "sphere", "-D", "res=8", "-o",
                             str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1 and "rendering" not in result.stderr, result.stderr
    assert result.stderr.strip().endswith("leave room for the temporary written beside it"), result.stderr
    assert f"at most {longest}" in result.stderr and os.listdir(tmp_path) == []
    with pytest.raises(OSError, match=f"at most {longest} leave room") as raised:
        io.write_images(np.zeros((2, 2, 3), np.float32), str(tmp_path / ("b" * longest + ".exr")))
    assert raised.value.filename.endswith(".exr") and os.listdir(tmp_path) == []
    io.write_images(np.zeros((2, 2, 3), np.float32), str(tmp_path / ("c" * (longest - 4) + ".exr")))
