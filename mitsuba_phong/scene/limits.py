"""What a scene may make the lab read and expand, and how a scene file is
read: the bounds :class:`mitsuba_phong.scene.SceneFile` holds a file and its
``<include>`` tree to, checked before each file is read.

- a file must be a regular file: a folder, a device (``/dev/zero``) or a FIFO
  is refused by what it is, and is never opened for reading (a FIFO's
  ``open`` waits for a writer: the file is opened without waiting, then
  checked);
- one file may hold at most MAX_FILE_BYTES, and the text of the whole tree,
  each include counted wherever it is inlined, at most MAX_TOTAL_BYTES;
- at most MAX_INCLUDES ``<include>`` elements are inlined, and chains of
  them reach at most MAX_INCLUDE_DEPTH files deep.

The bundled scenes are a few kB and include nothing; a scene exported with
its meshes in OBJ or PLY files (which Mitsuba reads itself) stays far below.

An id given twice is refused at the user's file and line (:func:`check_ids`;
Mitsuba would name lines of the lab's rewritten text). Each refusal is a
ValueError of one line naming the bound."""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ElementTree
from xml.parsers import expat

__all__ = ["MAX_FILE_BYTES", "MAX_INCLUDES", "MAX_INCLUDE_DEPTH", "MAX_TOTAL_BYTES", "Budget",
           "check_ids", "not_a_file", "parse"]

#: Largest scene file or included file, in bytes (32 MiB).
MAX_FILE_BYTES = 32 << 20
#: Largest text of a scene with its includes inlined, in bytes (64 MiB): an
#: included file counts once for every <include> of it.
MAX_TOTAL_BYTES = 64 << 20
#: Most <include> elements a scene's tree inlines, nested ones included.
MAX_INCLUDES = 1000
#: Deepest chain of <include>s (a file that includes itself is refused sooner).
MAX_INCLUDE_DEPTH = 16


def not_a_file(path: str) -> str | None:
    """What ``path`` is where it exists but is no regular file ("a folder",
    "a FIFO", "a device", …), else None (a regular file, or nothing there)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file"


class Budget:
    """What the files of one scene have read so far: ``bytes`` and
    ``includes``, refused past the bounds by :meth:`read`; ``lines``: the
    file and line of each element with an id (element -> (file, line))."""

    def __init__(self, scene: str):
        self.scene, self.bytes, self.includes, self.lines = scene, 0, 0, {}

    def include(self, path: str, depth: int) -> None:
        """Count an <include> of ``path`` at ``depth`` (1: the scene's own)."""
        self.includes += 1
        if self.includes > MAX_INCLUDES:
            raise ValueError(f"scene '{self.scene}': more than {MAX_INCLUDES} <include> elements "
                             f"(the most a scene may inline); at '{path}'")
        if depth > MAX_INCLUDE_DEPTH:
            raise ValueError(f"scene '{self.scene}': <include> of '{path}' is deeper than "
                             f"{MAX_INCLUDE_DEPTH} files (the most a chain may reach)")

    def read(self, path: str) -> bytes:
        """The bytes of the regular file ``path``, within the bounds."""
        what = not_a_file(path)
        if what is not None:
            raise ValueError(f"scene file '{path}' is {what}, not a scene file")
        try:  # O_NONBLOCK: a FIFO put there since the check is not waited for
            descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as error:
            raise ValueError(f"scene file '{path}' is not readable: {error.strerror or error}") from None
        with os.fdopen(descriptor, "rb") as file:
            info = os.fstat(descriptor)
            if not stat.S_ISREG(info.st_mode):
                raise ValueError(f"scene file '{path}' is not a regular file, not a scene file")
            if info.st_size > MAX_FILE_BYTES:
                raise ValueError(f"scene file '{path}' holds {info.st_size:,} bytes; a scene file may "
                                 f"hold at most {MAX_FILE_BYTES:,} (put meshes in OBJ or PLY files)")
            if self.bytes + info.st_size > MAX_TOTAL_BYTES:
                raise ValueError(f"scene '{self.scene}': its files with their includes inlined exceed "
                                 f"{MAX_TOTAL_BYTES:,} bytes (the most a scene may expand to); at '{path}'")
            text = file.read(MAX_FILE_BYTES + 1)  # a file that grew since fstat is read no further
        if len(text) > MAX_FILE_BYTES:
            raise ValueError(f"scene file '{path}' holds more than {MAX_FILE_BYTES:,} bytes; a scene "
                             f"file may hold at most that")
        self.bytes += len(text)
        return text

    def tree(self, path: str) -> ElementTree.Element:
        """The root element of the file ``path`` (:meth:`read`, :func:`parse`);
        a one-line ValueError for malformed XML."""
        lines = {}
        try:
            root = parse(self.read(path), lines)
        except ElementTree.ParseError as error:
            raise ValueError(f"scene '{path}' is not well-formed XML: {error}") from None
        self.lines.update({element: (path, line) for element, line in lines.items()})
        return root


def parse(text: bytes, lines: dict) -> ElementTree.Element:
    """The element tree of ``text``, as ``ElementTree.fromstring`` builds it
    (comments and processing instructions left out); ``lines`` gets the
    line of each element that has an ``id`` (element -> line)."""
    builder = ElementTree.TreeBuilder()
    parser = expat.ParserCreate()
    parser.buffer_text = True

    def start(tag, attributes):
        element = builder.start(tag, attributes)
        if "id" in attributes:
            lines[element] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except expat.ExpatError as error:
        raise ElementTree.ParseError(str(error)) from None
    return builder.close()


def check_ids(root: ElementTree.Element, lines: dict, scene: str) -> None:
    """Refuse an id given to two plugins in the tree ``root`` of ``scene``, naming
    both places (``lines``: element -> (file, line), from :func:`parse`)."""
    seen = {}
    for element in root.iter():
        name = element.get("id")
        if name is None or element.tag == "ref":  # a <ref id=…/> names one, it gives none
            continue
        file, line = lines.get(element, (scene, "?"))
        if name in seen:
            raise ValueError(f"scene '{scene}': duplicate id \"{name}\" at {file}:{line} (first at "
                             f"{seen[name][0]}:{seen[name][1]})")
        seen[name] = file, line
