"""Files replaced atomically, alone or as a group (an EXR and its PNG
preview), with no moment at which a fault loses data:

- Every file is written to a hidden temporary beside it
  (``.NAME.XXXXXX.mitsuba-phong-tmp``) and renamed onto its name: the
  earlier file keeps its name until the new one replaces it, and an error
  leaves no partial file.
- A group's renames run in a critical section in which no signal's Python
  handler runs (in the main thread: Ctrl-C, SIGTERM and SIGHUP are held
  until the renames are done, also when they land on one of drjit's
  threads), and a failed rename undoes the ones before it (the earlier file
  put back from a hard link).
- A group's renames are recorded first in a journal beside them
  (``.NAME.mitsuba-phong-journal``), after the temporaries are on disk: a
  process killed between two renames (SIGKILL, an OOM kill, power loss)
  leaves a journal that the next write into that folder completes.
- Writers take turns per folder (``flock`` on the folder: released by the
  kernel when a process dies, and no lock file is left): two processes that
  write one pair leave one writer's pair, never one's EXR with the other's
  PNG. Under that lock the temporaries of dead writers are removed.

Standard library only: the command line uses it before mitsuba loads."""

from __future__ import annotations

import contextlib
import errno
import json
import os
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


def _temporary(path: str) -> str:
    """A new temporary beside ``path`` (so that a rename is atomic), with the
    mode a new file gets, registered as live (call it with signals deferred:
    made and registered as one step)."""
    folder, name = os.path.split(os.path.abspath(path))
    with naming(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=TEMP_SUFFIX, dir=folder)
    with _live_lock:
        _live.add(tmp)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a render should get
    return tmp


def _forget(tmp: str) -> None:
    with _live_lock:
        _live.discard(tmp)


def _remove(tmp: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)
    _forget(tmp)


def _fsync(path: str) -> None:
    """Make the data of ``path`` (a file or a folder) durable, where the
    filesystem allows."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def _folder_locked(folder: str) -> Iterator[None]:
    """The folder's writers' lock (where the filesystem has one), and under
    it what killed writers left behind, cleared."""
    fd = None
    with contextlib.suppress(OSError):
        import fcntl

        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        recover(folder)
        yield
    finally:
        if fd is not None:
            os.close(fd)  # releases the lock


def recover(folder: str) -> list[str]:
    """Complete the groups that killed writers left half renamed (their
    journals), and remove orphaned temporaries. Call it with the folder's
    lock held (every writer here does). Returns the files completed."""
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
            with _signals_deferred(), CRITICAL:
                for tmp, path in renames:
                    if os.path.exists(tmp):
                        os.replace(tmp, path)
                        completed.append(path)
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(journal)
    for name in names:
        path = os.path.join(folder, name)
        if name.startswith(".") and name.endswith(TEMP_SUFFIX) and path not in _live:
            with contextlib.suppress(OSError):
                os.unlink(path)
    if completed:
        _fsync(folder)
    return completed


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """In the main thread: every signal with a Python handler is recorded,
    not handled, until the block ends; then the recorded ones are raised
    again for their own handlers. (A signal's Python handler always runs in
    the main thread, whichever thread the signal landed on: elsewhere there
    is nothing to defer.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    handlers = {}
    try:
        for signum in sorted(signal.valid_signals()):
            handler = signal.getsignal(signum)
            if callable(handler):
                handlers[signum] = handler
                signal.signal(signum, lambda number, frame: came.append(number))
        yield
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(came):
            signal.raise_signal(signum)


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
    with _signals_deferred(), CRITICAL:
        journal = _journal(renames) if len(renames) > 1 else None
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
                            _forget(backup)
                            backup = None
                    os.replace(tmp, path)
                    _forget(tmp)
                    done.append((path, backup))
        except BaseException:
            for path, backup in reversed(done):
                if backup is not None:
                    os.replace(backup, path)
                    _forget(backup)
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
    _fsync(os.path.dirname(os.path.abspath(renames[0][1])))


@contextlib.contextmanager
def replacing(paths: Sequence[str]) -> Iterator[list[str]]:
    """Write ``paths`` as a group: yields one temporary per path, which the
    block writes; when it ends without an error they are renamed onto the
    paths together (see the module), and otherwise removed, the paths left
    as they were. Missing folders are created. OSErrors name the path."""
    paths = [os.path.abspath(p) for p in paths]
    folders = sorted({os.path.dirname(p) for p in paths})
    with contextlib.ExitStack() as stack:
        for folder, path in ((f, next(p for p in paths if os.path.dirname(p) == f)) for f in folders):
            with naming(path):
                os.makedirs(folder, exist_ok=True)
            stack.enter_context(_folder_locked(folder))
        temps = []
        try:
            with _signals_deferred():  # a signal comes once every one is made and known here
                for path in paths:
                    temps.append(_temporary(path))
            yield temps
            _commit(list(zip(temps, paths)))
        finally:
            with _signals_deferred():  # all of them, also when a signal ended the block
                for tmp in temps:
                    if tmp in _live:
                        _remove(tmp)


def write(path: str, write_into) -> None:
    """Call ``write_into(temporary_path)`` and rename the result onto
    ``path`` (:func:`replacing` for one file)."""
    with naming(path), replacing([path]) as (tmp,):
        write_into(tmp)
