"""The house: the package's import graph has no circle, the faces stand on the
library (the viewer imports neither the command line nor sweeps), and no
module grows past what one reading holds."""

import ast
import pathlib

PACKAGE = pathlib.Path(__file__).parent.parent / "mitsuba_phong"
#: Longest module, in lines (the issue's "~400", with the docstrings' room).
MAX_LINES = 420


def modules() -> dict[str, pathlib.Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        found[name.removesuffix(".__init__")] = path
    return found


def imports() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (anywhere in it: a lazy
    import inside a function counts), leaving out the package itself and the
    module's own parents (importing a submodule runs them anyway)."""
    mods = modules()
    graph = {}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                targets |= {base, *(f"{base}.{alias.name}" for alias in node.names)}
            elif isinstance(node, ast.Import):
                targets |= {alias.name for alias in node.names}
        graph[name] = {t for t in targets if t in mods and t != name and t != "mitsuba_phong"
                       and not name.startswith(t + ".")}
    return graph


def test01_no_import_circle():
    graph = imports()

    def reachable(start):
        seen, stack = set(), [start]
        while stack:
            for target in graph[stack.pop()]:
                if target not in seen:
                    seen.add(target)
                    stack.append(target)
        return seen

    circles = sorted(name for name in graph if name in reachable(name))
    assert not circles, f"modules on an import circle: {circles}"


def test02_the_viewer_stands_on_the_library():
    """The viewer imports neither the command line nor sweeps."""
    for name, targets in imports().items():
        if name.startswith("mitsuba_phong.viewer"):
            faces = {t for t in targets if t.startswith(("mitsuba_phong.cli", "mitsuba_phong.sweep"))}
            assert not faces, f"{name} imports {faces}"


def test03_modules_stay_readable():
    long = {name: n for name, path in modules().items() if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"
