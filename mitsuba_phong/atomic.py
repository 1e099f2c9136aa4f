"""Files replaced atomically, alone or as a group (an EXR and its PNG
preview), with no moment at which a fault loses data:

- Every file is written to a hidden temporary beside it, named for the
  process that writes it (``.NAME.pidPID-XXXX.mitsuba-phong-tmp``), and
  renamed onto its name: the earlier file keeps its name until the new one
  replaces it, and an error leaves no partial file. The writer writes the
  temporary through the descriptor that made it (``/proc/self/fd/N`` where
  the system has it), so a name that another user swaps in a folder they
  may write cannot redirect the data elsewhere.
- A group's renames are recorded first in a journal beside them
  (``.NAME.mitsuba-phong-journal``: the temporaries' and the files' names,
  no folders), once the temporaries are on disk: a process killed between
  two renames (SIGKILL, an OOM kill, power loss) leaves a journal that the
  next write into that folder completes. A journal is followed only where
  it can only be this lab's, by this user (:func:`recover`: a regular file
  of this user, small, naming this user's temporaries of one dead writer
  beside their files); anything else is ignored with one warning
  (:class:`UntrustedFile`), and nothing another user wrote is moved or
  removed.
- Commits take turns per folder (``flock`` on the folder: released by the
  kernel when a process dies, and no lock file is left): two processes that
  write one pair leave one writer's pair, never one's EXR with the other's
  PNG. The wait for the lock is bounded (:data:`LOCK_WAIT`: then
  :class:`FolderLocked`) and interruptible: any process that can open the
  folder can hold its lock. Under that lock this user's temporaries of
  writers that are no longer running are removed.
- The renames run with every signal's Python handler held back (in the main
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
import signal
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence

from . import interrupts
from .leftovers import JOURNAL_SUFFIX, TEMP_SUFFIX, UntrustedFile, fsync, recover

__all__ = ["CRITICAL", "JOURNAL_SUFFIX", "LOCK_WAIT", "TEMP_SUFFIX", "FolderLocked", "SignalsHeld",
           "UntrustedFile", "live_temporaries", "naming", "recover", "replacing", "write"]

#: Held while a group's files are renamed: a face that ends the process
#: without Python's unwinding (os._exit) takes it first.
CRITICAL = threading.RLock()

#: Seconds a commit waits for another process to release a folder's lock
#: (a commit holds it for milliseconds) before it refuses the folder.
LOCK_WAIT = 10.0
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


#: The bytes a temporary's name adds to its file's (a 7-digit PID): what a
#: name may take is the folder's NAME_MAX less this.
TEMPORARY_ADDS = len(f"..pid{4194304}-abcdefgh{TEMP_SUFFIX}")


def check_name(path: str) -> None:
    """An OSError (ENAMETOOLONG) naming ``path`` if its name leaves no room
    for the temporary beside it, with the length it may have."""
    folder, name = os.path.split(os.path.abspath(path))
    try:
        most = os.pathconf(folder if os.path.isdir(folder) else "/", "PC_NAME_MAX") - TEMPORARY_ADDS
    except (OSError, ValueError):
        most = 255 - TEMPORARY_ADDS
    if len(os.fsencode(name)) > most:
        raise OSError(errno.ENAMETOOLONG, f"the name is {len(os.fsencode(name))} bytes; at most {most} leave "
                      f"room for the temporary written beside it", path)


class FolderLocked(TimeoutError):
    """Another process held a folder's commit lock for :data:`LOCK_WAIT` s."""


def _temporary(path: str, keep_open: bool = False):
    """A new temporary beside ``path`` (so that a rename is atomic), named for
    this process, with the mode a new file gets, registered as live (call it
    with signals held: made and registered as one step). With ``keep_open``,
    ``(name, descriptor)``: the descriptor it was made with, to write it by."""
    folder, name = os.path.split(os.path.abspath(path))
    check_name(path)
    with naming(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.pid{os.getpid()}-", suffix=TEMP_SUFFIX, dir=folder)
    with _live_lock:
        _live.add(tmp)
    os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 is not what a render should get
    if keep_open:
        return tmp, fd
    os.close(fd)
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


def _lock(folder: str):
    """The folder's commit lock, held (where the filesystem has one): its fd,
    or None. Waits at most LOCK_WAIT seconds (then :class:`FolderLocked`),
    at a safe point of :mod:`mitsuba_phong.interrupts` every 20 ms: another
    process can hold the lock for as long as it likes."""
    try:
        import fcntl

        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except (ImportError, OSError):
        return None
    deadline = time.monotonic() + LOCK_WAIT
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return fd
            except BlockingIOError:
                pass
            except OSError:  # no locks on this filesystem
                os.close(fd)
                return None
            if time.monotonic() > deadline:
                raise FolderLocked(errno.ETIMEDOUT, f"another process has held the lock of the folder "
                                   f"'{folder}' for {LOCK_WAIT:g} s; write elsewhere or try again later")
            interrupts.check()
            time.sleep(0.02)
    except BaseException:
        os.close(fd)
        raise


def _journal(renames) -> str:
    """The journal of a group's renames, on disk (its own temporary,
    renamed): the names in the folder, never a path to follow."""
    first = renames[0][1]
    folder, name = os.path.split(os.path.abspath(first))
    journal = os.path.join(folder, f".{name}{JOURNAL_SUFFIX}")
    tmp = _temporary(first)
    try:
        with open(tmp, "w") as file:
            json.dump({"renames": [[os.path.basename(t), os.path.basename(p)] for t, p in renames]}, file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, journal)
    finally:
        _remove(tmp)
    fsync(folder)
    return journal


def _commit(renames) -> None:
    """Rename each temporary onto its file, all or none (see the module)."""
    for _, path in renames:  # refused before any rename: nothing to undo
        if os.path.isdir(path) and not os.path.islink(path):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), path)
    for tmp, _ in renames:
        fsync(tmp)
    folders = sorted({os.path.dirname(path) for _, path in renames})
    locks = []
    try:
        for folder in folders:  # the waits: signals are taken here as anywhere
            locks.append(_lock(folder))
        with SignalsHeld(), CRITICAL:
            for folder in folders:
                recover(folder)
            journal = _journal(renames) if len(renames) > 1 else None
            _rename_all(renames, journal)
    finally:
        for fd in locks:
            if fd is not None:
                os.close(fd)  # releases the lock
    fsync(folders[0])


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


#: Where a descriptor can be opened by name again (Linux): the writers get it.
_BY_DESCRIPTOR = "/proc/self/fd"


class replacing:
    """``with replacing(paths) as temps:`` — one temporary per path, which the
    block writes (by the name in ``temps``: the descriptor that made it,
    where the system can name one); when it ends without an error they are
    renamed onto the paths together (see the module), and otherwise removed,
    the paths left as they were. Missing folders are created. OSErrors name
    the path."""

    def __init__(self, paths: Sequence[str]):
        self.paths = [os.path.abspath(p) for p in paths]
        self.temps: list[str] = []
        self.fds: list[int] = []

    def __enter__(self) -> list[str]:
        for path in self.paths:
            with naming(path):
                os.makedirs(os.path.dirname(path), exist_ok=True)
        try:
            with SignalsHeld():  # a signal comes once every one is made and known here
                for path in self.paths:
                    tmp, fd = _temporary(path, keep_open=True)
                    self.temps.append(tmp)
                    self.fds.append(fd)
        except BaseException:
            self._close()
            _remove_all(self.temps)
            raise
        if os.path.isdir(_BY_DESCRIPTOR):
            return [f"{_BY_DESCRIPTOR}/{fd}" for fd in self.fds]
        return list(self.temps)

    def _close(self) -> None:
        while self.fds:
            with contextlib.suppress(OSError):
                os.close(self.fds.pop())

    def __exit__(self, kind, error, traceback) -> None:
        try:
            self._close()
            if kind is None:
                _commit(list(zip(self.temps, self.paths)))
        finally:
            _remove_all(self.temps)

    def __del__(self) -> None:
        # a signal's handler that raised at the very start of __exit__ skipped it:
        # the temporaries go when this group is dropped
        with contextlib.suppress(BaseException):
            self._close()
            _remove_all(self.temps)


def write(path: str, write_into) -> None:
    """Call ``write_into(temporary_path)`` and rename the result onto
    ``path`` (:class:`replacing` for one file)."""
    with naming(path), replacing([path]) as (tmp,):
        write_into(tmp)
