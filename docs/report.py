"""Writing a docs page: a markdown file and its matplotlib figure, atomically."""

import io
import pathlib

from mitsuba_phong.rendering import atomic_write


def write_report(folder: pathlib.Path, name: str, lines: list, fig) -> None:
    """Write ``folder/name.png`` from ``fig`` and ``folder/name.md`` from
    ``lines`` (with the figure appended), then print the markdown."""
    png = io.BytesIO()
    fig.savefig(png, dpi=80)
    lines = lines + [f"![{name}]({name}.png)", ""]
    atomic_write(str(folder / f"{name}.png"), lambda t: pathlib.Path(t).write_bytes(png.getvalue()))
    atomic_write(str(folder / f"{name}.md"), lambda t: pathlib.Path(t).write_text("\n".join(lines)))
    print("\n".join(lines))
