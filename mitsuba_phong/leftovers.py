"""What earlier writers leave in an output folder, and what of it this
user's lab may act on: the journals of groups a kill cut short (completed)
and the temporaries of writers no longer running (removed), by
:func:`recover`, which :mod:`mitsuba_phong.atomic` calls under a folder's
lock before every commit.

An output folder may be shared (``/tmp``, a course's drop folder), so
everything in it may have been put there by someone else. A journal is
followed only where it can only be this lab's, by this user: a regular file
of this user (not a link, a FIFO or a device), at most
:data:`JOURNAL_LIMIT` bytes, naming only this user's temporaries (regular
files with one link) beside their files in the same folder, all of one
writer that no longer runs. Nothing else is acted on: it is said once
(:class:`UntrustedFile`) and left where it is, except a malformed journal of
this user's own, which is removed. Threat model: docs/reliability.md.

Standard library only."""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import warnings

#: The suffix of every temporary (orphans of a killed process carry it too).
TEMP_SUFFIX = ".mitsuba-phong-tmp"
#: The suffix of a group's journal of renames.
JOURNAL_SUFFIX = ".mitsuba-phong-journal"
#: The most bytes a journal of this lab takes (a group of a few names).
JOURNAL_LIMIT = 16384

#: A temporary's name: the file's name, the writer's PID, mkstemp's letters.
TEMPORARY = re.compile(r"\.(.+)\.pid(\d{1,10})-[a-z0-9_]+" + re.escape(TEMP_SUFFIX))


class UntrustedFile(UserWarning):
    """A file in an output folder that looks like this lab's (a journal, a
    temporary) but that this user's lab cannot have written: ignored."""


def fsync(path: str) -> None:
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
    except (ProcessLookupError, OverflowError):  # no such process, or no such PID
        return False
    except OSError:  # another user's: running
        return True
    return True


def _ours(status: os.stat_result) -> bool:
    """A regular file of this user with one name: what the lab writes."""
    return stat.S_ISREG(status.st_mode) and status.st_uid == os.geteuid() and status.st_nlink == 1


def _read_journal(folder: str, name: str) -> list[tuple[str, str]]:
    """The renames a journal in ``folder`` asks for, as full paths; a
    ValueError saying why it is not one this user's lab wrote. Never follows
    a link, never waits on a FIFO or a device, reads at most JOURNAL_LIMIT
    bytes."""
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(os.path.join(folder, name), flags)
    except OSError as error:
        raise ValueError(f"cannot be opened as a file ({error.strerror})") from None
    try:
        status = os.fstat(fd)
        if not stat.S_ISREG(status.st_mode):
            raise ValueError("is not a regular file")
        if status.st_uid != os.geteuid():
            raise ValueError(f"belongs to another user (uid {status.st_uid})")
        if status.st_size > JOURNAL_LIMIT:
            raise ValueError(f"is larger than a journal ({status.st_size:,} bytes)")
        data = os.read(fd, JOURNAL_LIMIT + 1)
    finally:
        os.close(fd)
    try:
        renames = json.loads(data)["renames"]
        pairs = [(os.path.basename(tmp), os.path.basename(path)) for tmp, path in renames]
        # names only (older journals held full paths): nothing outside this folder
        if not pairs or any(os.path.dirname(entry) not in ("", folder) for pair in renames for entry in pair):
            raise ValueError
    except (ValueError, TypeError, KeyError, IndexError, AttributeError):
        raise ValueError("is not a journal of renames") from None
    writers = set()
    for tmp, path in pairs:
        match = TEMPORARY.fullmatch(tmp)
        if not match or match[1] != path or path in ("", ".", ".."):
            raise ValueError(f"names {tmp!r}, which is not a temporary of {path!r}")
        writers.add(int(match[2]))
    if name != f".{pairs[0][1]}{JOURNAL_SUFFIX}" or len(writers) != 1:
        raise ValueError("is not the journal of its files")
    if _running(writers.pop()):
        return []  # its writer still commits (a folder without locks): not ours to finish
    return [(os.path.join(folder, tmp), os.path.join(folder, path)) for tmp, path in pairs]


def _untrusted(path: str, why: str) -> None:
    warnings.warn(f"ignored '{path}': it {why}, so this lab did not write it", UntrustedFile, stacklevel=2)


def recover(folder: str) -> list[str]:
    """Complete the groups that this user's killed writers left half renamed
    (their journals), and remove this user's temporaries of writers no longer
    running. A journal or temporary that another user wrote, or that is not
    one (a link, a FIFO, malformed, naming other files or folders), is
    ignored with an :class:`UntrustedFile` warning and left as it is; a
    malformed journal of this user's is removed. Call it with the folder's
    lock held (every commit here does). Returns the files completed."""
    completed = []
    folder = os.path.abspath(folder)
    try:
        names = os.listdir(folder)
    except OSError:
        return completed
    for name in names:
        if not (name.startswith(".") and name.endswith(JOURNAL_SUFFIX)):
            continue
        journal = os.path.join(folder, name)
        try:
            renames = _read_journal(folder, name)
        except ValueError as error:
            _untrusted(journal, str(error))
            with contextlib.suppress(OSError):
                if _ours(os.lstat(journal)):  # this user's, but no journal: never replayable
                    os.unlink(journal)
            continue
        for tmp, path in renames:
            try:
                ours = _ours(os.lstat(tmp))
            except FileNotFoundError:
                continue  # renamed before the kill
            if not ours:
                _untrusted(tmp, "is not a file of this user's")
                continue
            os.replace(tmp, path)
            completed.append(path)
        if renames:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(journal)
    for name in names:
        owner = TEMPORARY.fullmatch(name)
        if owner and not _running(int(owner[2])):
            with contextlib.suppress(OSError):
                if _ours(os.lstat(os.path.join(folder, name))):
                    os.unlink(os.path.join(folder, name))
    if completed:
        fsync(folder)
    return completed
