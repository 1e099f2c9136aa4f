"""Files replaced atomically, alone or as a group (an EXR and its PNG
preview), with no moment at which a fault loses data:

- Every file is written to a hidden temporary beside it, named for the
  process that writes it (``.NAME.pidPID-XXXX.mitsuba-phong-tmp``), and
  renamed onto its name: the earlier file keeps its name until the new one
  replaces it, and an error leaves no partial file.
- A group's renames are recorded first in a journal beside them
  (``.NAME.mitsuba-phong-journal``), once the temporaries are on disk: a
  process killed between two renames (SIGKILL, an OOM kill, power loss)
  leaves a journal that the next write into that folder completes.
- Commits take turns per folder (``flock`` on the folder: released by the
  kernel when a process dies, and no lock file is left): two processes that
  write one pair leave one writer's pair, never one's EXR with the other's
  PNG. Under that lock the temporaries of writers that are no longer
  running are removed.
- A commit runs with every signal's Python handler held back (in the main
  thread, where those handlers run, whichever thread a signal landed on):
  one that comes is handled once the renames are done. A failed rename
  undoes the ones before it (the earlier file put back from a hard link).

The lab's command line handles signals at safe points only (see
:mod:`mitsuba_phong.interrupts`); the holding back is for handlers that
raise anywhere, as Python's default Ctrl-C does.

Standard library only: the command line uses it before mitsuba loads."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import signal
import tempfile
import threading
from collections.abc import Iterator, Sequence

#: The suffix of every temporary (orphans of a killed process carry it too).
TEMP_SUFFIX = ".mitsuba-phong-tmp"
#: The suffix of a group's journal of renames.
JOURNAL_SUFFIX = ".mitsuba-phong-journal"
#: Held while a group's files are renamed: a face that ends the process
#: without Python's unwinding (os._exit) takes it first.
CRITICAL = threading.RLock()

_OWNER = re.compile(r"\.pid(\d+)-[^/]*" + re.escape(TEMP_SUFFIX) + "$")
_live: set[str] = set()  # the temporaries of this process not yet renamed or removed
_live_lock = threading.Lock()


def live_temporaries() -> list[str]:
    """This process's temporaries that are neither renamed nor removed yet:
    what a face that exits at once (a second signal, a kernel that does not
    return) removes."""
    with _live_lock:
        return sorted(_live)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def naming(path: str) -> Iterator[None]:
    """OSErrors inside name ``path``, the file asked for, rather than a
    temporary (``cannot write 'x.exr': No space left on device``)."""
    try:
        yield
    except OSError as error:
        raise OSError(error.errno, error.strerror, path) from None


class SignalsHeld:
    """``with SignalsHeld():`` — in the main thread, every signal with a
    Python handler is recorded, not handled, until the block ends; then the
    recorded ones are raised again for their own handlers. Elsewhere it does
    nothing: a signal's Python handler always runs in the main thread. The
    handlers come back whatever lands while they are swapped (a handler put
    back that raises while the others are put back raises at the end)."""

    def __enter__(self):
        self.came: list[int] = []
        self.swapped = {}
        if threading.current_thread() is threading.main_thread():
            try:
                for signum in sorted(signal.valid_signals()):
                    handler = signal.getsignal(signum)
                    if callable(handler):
                        self.swapped[signum] = handler  # first: put back, whatever lands next
                        signal.signal(signum, lambda number, frame: self.came.append(number))
            except BaseException:
                self.__exit__(None, None, None)
                raise
        return self

    def __exit__(self, *exc) -> None:
        interrupted = None
        for signum, handler in self.swapped.items():
            while True:
                try:
                    signal.signal(signum, handler)
                    break
                except KeyboardInterrupt as error:  # one put back before fired: the others first
                    interrupted = interrupted or error
        self.swapped = {}
        if interrupted is not None:
            raise interrupted
        for signum in dict.fromkeys(self.came):
            signal.raise_signal(signum)


def _temporary(path: str) -> str:
    """A new temporary beside ``path`` (so that a rename is atomic), named for
    this process, with the mode a new file gets, registered as live (call it
    with signals held: made and registered as one step)."""
    folder, name = os.path.split(os.path.abspath(path))
    with naming(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.pid{os.getpid()}-", suffix=TEMP_SUFFIX, dir=folder)
    with _live_lock:
        _live.add(tmp)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a render should get
    return tmp


def _remove(tmp: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)
    with _live_lock:
        _live.discard(tmp)


def _remove_all(temps) -> None:
    """Remove every one of these temporaries that is still there, also when
    signals keep coming (one that lands while they are being held is raised
    there: the removal is tried again), then raise the first."""
    interrupted = None
    while any(tmp in _live for tmp in temps):
        try:
            with SignalsHeld():
                for tmp in temps:
                    if tmp in _live:
                        _remove(tmp)
        except KeyboardInterrupt as error:
            interrupted = interrupted or error
    if interrupted is not None:
        raise interrupted


def _fsync(path: str) -> None:
    """Make the data of ``path`` (a file or a folder) durable, where the
    filesystem allows."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's: running
        return True
    return True


def recover(folder: str) -> list[str]:
    """Complete the groups that killed writers left half renamed (their
    journals), and remove the temporaries of writers no longer running.
    Call it with the folder's lock held (every commit here does). Returns
    the files completed."""
    completed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return completed
    for name in names:
        if name.startswith(".") and name.endswith(JOURNAL_SUFFIX):
            journal = os.path.join(folder, name)
            try:
                with open(journal) as file:
                    renames = json.load(file)["renames"]
            except (OSError, ValueError, KeyError):
                renames = []  # written with its own temporary and rename: never partial
            for tmp, path in renames:
                if os.path.exists(tmp):
                    os.replace(tmp, path)
                    completed.append(path)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(journal)
    for name in names:
        owner = _OWNER.search(name)
        if name.startswith(".") and owner and not _running(int(owner[1])):
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(folder, name))
    if completed:
        _fsync(folder)
    return completed


def _lock(folder: str):
    """The folder's commit lock, held (where the filesystem has one): its fd, or None."""
    with contextlib.suppress(OSError):
        import fcntl

        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            os.close(fd)
            raise
        return fd
    return None


def _journal(renames) -> str:
    """The journal of a group's renames, on disk (its own temporary, renamed)."""
    first = renames[0][1]
    folder, name = os.path.split(os.path.abspath(first))
    journal = os.path.join(folder, f".{name}{JOURNAL_SUFFIX}")
    tmp = _temporary(first)
    try:
        with open(tmp, "w") as file:
            json.dump({"renames": [[t, p] for t, p in renames]}, file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, journal)
    finally:
        _remove(tmp)
    _fsync(folder)
    return journal


def _commit(renames) -> None:
    """Rename each temporary onto its file, all or none (see the module)."""
    for _, path in renames:  # refused before any rename: nothing to undo
        if os.path.isdir(path) and not os.path.islink(path):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), path)
    for tmp, _ in renames:
        _fsync(tmp)
    folders = sorted({os.path.dirname(path) for _, path in renames})
    with SignalsHeld(), CRITICAL:
        locks = []
        try:
            for folder in folders:
                locks.append(_lock(folder))
                recover(folder)
            journal = _journal(renames) if len(renames) > 1 else None
            _rename_all(renames, journal)
        finally:
            for fd in locks:
                if fd is not None:
                    os.close(fd)  # releases the lock
    _fsync(folders[0])


def _rename_all(renames, journal) -> None:
    done = []  # (path, its earlier file's hard link or None)
    try:
        for tmp, path in renames:
            with naming(path):
                backup = None
                if os.path.lexists(path):
                    backup = _temporary(path)
                    os.unlink(backup)
                    try:
                        os.link(path, backup, follow_symlinks=False)
                    except OSError:  # no hard links here: no undo for this one
                        _remove(backup)
                        backup = None
                os.replace(tmp, path)
                with _live_lock:
                    _live.discard(tmp)
                done.append((path, backup))
    except BaseException:
        for path, backup in reversed(done):
            if backup is not None:
                os.replace(backup, path)
            else:
                os.unlink(path)
        raise
    finally:
        if journal is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(journal)
        for _, backup in done:
            if backup is not None:
                _remove(backup)


class replacing:
    """``with replacing(paths) as temps:`` — one temporary per path, which the
    block writes; when it ends without an error they are renamed onto the
    paths together (see the module), and otherwise removed, the paths left
    as they were. Missing folders are created. OSErrors name the path."""

    def __init__(self, paths: Sequence[str]):
        self.paths = [os.path.abspath(p) for p in paths]
        self.temps: list[str] = []

    def __enter__(self) -> list[str]:
        for path in self.paths:
            with naming(path):
                os.makedirs(os.path.dirname(path), exist_ok=True)
        try:
            with SignalsHeld():  # a signal comes once every one is made and known here
                for path in self.paths:
                    self.temps.append(_temporary(path))
        except BaseException:
            _remove_all(self.temps)
            raise
        return list(self.temps)

    def __exit__(self, kind, error, traceback) -> None:
        try:
            if kind is None:
                _commit(list(zip(self.temps, self.paths)))
        finally:
            _remove_all(self.temps)

    def __del__(self) -> None:
        # a signal's handler that raised at the very start of __exit__ skipped it:
        # the temporaries go when this group is dropped
        with contextlib.suppress(BaseException):
            _remove_all(self.temps)


def write(path: str, write_into) -> None:
    """Call ``write_into(temporary_path)`` and rename the result onto
    ``path`` (:class:`replacing` for one file)."""
    with naming(path), replacing([path]) as (tmp,):
        write_into(tmp)
