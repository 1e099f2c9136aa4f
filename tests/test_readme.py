"""The README and the pages of docs/ are executable: every ``sh`` and
``python`` block in them runs here, in a temporary folder, against the
installed package (the ``mitsuba-phong`` beside this interpreter), so the
text cannot drift from the code. The folder holds a copy of the repository's
``examples/`` (what the pages run from a checkout) and nothing else: the
scenes come from the package.

A block may be preceded by one HTML comment that the rendered page does
not show: ``<!-- test: slow -->`` (run under ``-m slow``) or
``<!-- test: skip: REASON -->`` (never run here; the reason says where it is
covered instead). Shell blocks run line by line under ``bash -e``; python
blocks run as one script.
"""

import os
import pathlib
import re
import shutil
import subprocess
import sys
import textwrap

import pytest

REPO = pathlib.Path(__file__).parent.parent
#: The executable pages: the front page, then the manual.
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
# a fence may be indented (a block inside a list item), its code with it
FENCE = re.compile(r"(?:^ *<!-- test: (?P<mark>[^>]*?) -->\n)?^(?P<indent> *)```(?P<lang>\w*)\n"
                   r"(?P<code>.*?)^(?P=indent)```$", re.M | re.S)
RUN = ("sh", "python")


def blocks():
    """(page, line number, language, code, mark) of each fenced block."""
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            line = text.count("\n", 0, match.start("lang")) + 1
            yield page.name, line, match["lang"], textwrap.dedent(match["code"]), match["mark"] or ""


def cases():
    for page, line, lang, code, mark in blocks():
        if lang not in RUN:
            continue
        marks = []
        if mark == "slow":
            marks.append(pytest.mark.slow)
        elif mark.startswith("skip: "):
            marks.append(pytest.mark.skip(reason=f"{page} line {line}: {mark[6:]}"))
        elif mark:
            raise ValueError(f"{page} line {line}: unknown test mark '{mark}' "
                             f"(allowed: slow, skip: REASON)")
        yield pytest.param(lang, code, id=f"{page.removesuffix('.md')}-line{line}-{lang}", marks=marks)


def test01_every_block_is_runnable_or_says_why_not():
    """Blocks in other languages are only those that are not commands (a
    synopsis is ``text``, a pyproject snippet ``toml``), and every skip gives
    a reason."""
    languages = {lang for _, _, lang, _, _ in blocks()}
    assert languages <= {*RUN, "text", "toml", "xml"}, languages
    # the fence pattern still finds the pages' commands (14 blocks today)
    assert sum(lang in RUN for _, _, lang, _, _ in blocks()) >= 12
    for page, line, _, _, mark in blocks():  # also on the blocks cases() does not run
        assert mark in ("", "slow") or re.fullmatch(r"skip: \S.*", mark), (page, line, mark)


@pytest.mark.parametrize("lang, code", list(cases()))
def test02_block_runs(lang, code, tmp_path):
    shutil.copytree(REPO / "examples", tmp_path / "examples")
    env = dict(os.environ)
    # the installed package's command first on PATH, whatever the caller's PATH
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    if lang == "python":
        command = [sys.executable, "-c", code]
    else:
        command = ["bash", "-e", "-c", code]
    result = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, f"exit status {result.returncode}:\n{result.stdout}\n{result.stderr}"
    assert "Traceback" not in result.stderr, result.stderr
