"""Writing a docs page: its markdown with the figure shown under it."""

import pathlib

import mitsuba_phong.io


def write_report(folder: pathlib.Path, name: str, lines: list, fig) -> None:
    """Write ``folder/name.png`` from ``fig`` and ``folder/name.md`` from
    ``lines`` (with the figure appended), each atomically, then print the
    markdown."""
    text = "\n".join(lines + [f"![{name}]({name}.png)", ""])
    mitsuba_phong.io.write_report(folder, name, text, fig=fig)
    print(text)
