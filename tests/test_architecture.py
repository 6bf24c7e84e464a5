"""The stages import downwards only, and modules stay small (docs/architecture.md).

    iterplan (application)  ->  iterplan_compiler (task -> spec -> controller)  ->  runtime (plan -> mission)

``runtime`` imports neither ``iterplan_compiler`` nor ``iterplan``; ``iterplan_compiler`` never
imports ``iterplan``. Every module of the three packages is parsed with ``ast``, so imports inside
functions count as much as those at the top, and so do ``importlib.import_module("...")`` and
``__import__("...")`` with a literal name.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("iterplan", "iterplan_compiler", "runtime")

# package -> the packages it must never import (the stages above it)
FORBIDDEN = {
    "runtime": {"iterplan_compiler", "iterplan"},
    "iterplan_compiler": {"iterplan"},
    "iterplan": set(),
}

MAX_LINES = 600
# Modules allowed over MAX_LINES, each with the reason (none now). An entry for a file that is no
# longer too long fails below, so the list cannot go stale.
TOO_LONG_FOR_NOW: set[str] = set()


def modules() -> list[Path]:
    """Every Python module of the three packages."""
    return sorted(p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py"))


def module_name(path: Path, root: Path = REPO) -> tuple[str, bool]:
    """(dotted name, is a package ``__init__``) of a module file under ``root``."""
    parts = path.relative_to(root).with_suffix("").parts
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def imported_modules(source: str, name: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, wherever it is."""
    package = name.split(".") if is_package else name.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package, one level up per extra dot
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            found.append((node.lineno, target))
        elif isinstance(node, ast.Call) and _is_dynamic_import(node.func) and node.args \
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
            found.append((node.lineno, node.args[0].value))
    return found


def _is_dynamic_import(func: ast.expr) -> bool:
    return (isinstance(func, ast.Name) and func.id in ("__import__", "import_module")) or \
        (isinstance(func, ast.Attribute) and func.attr == "import_module")


def violations(path: Path, source: str, root: Path = REPO) -> list[str]:
    """The imports of one module that go upwards, as ``file:line: imports X``."""
    name, is_package = module_name(path, root)
    forbidden = FORBIDDEN[name.split(".")[0]]
    return [f"{path.relative_to(root)}:{line}: imports {target}"
            for line, target in imported_modules(source, name, is_package)
            if target.split(".")[0] in forbidden]


def test_imports_go_downwards_only():
    found = [v for path in modules() for v in violations(path, path.read_text(encoding="utf-8"))]
    assert found == [], "upward imports (see docs/architecture.md):\n" + "\n".join(found)


@pytest.mark.parametrize("file, source", [
    ("runtime/x.py", "def f():\n    from iterplan.cli import main\n"),
    ("runtime/x.py", "import iterplan_compiler.task as t\n"),
    ("runtime/sub/x.py", "from ...iterplan_compiler import task\n"),
    ("runtime/x.py", "import importlib\nimportlib.import_module('iterplan.loader')\n"),
    ("runtime/x.py", "class A:\n    def m(self):\n        __import__('iterplan_compiler')\n"),
    ("iterplan_compiler/fsp/x.py", "try:\n    import iterplan\nexcept ImportError:\n    pass\n"),
])
def test_the_check_sees_every_kind_of_upward_import(tmp_path, file, source):
    path = tmp_path / file
    assert len(violations(path, source, root=tmp_path)) == 1


@pytest.mark.parametrize("file, source", [
    ("runtime/x.py", "from .geometry import Grid\nimport numpy\n"),
    ("runtime/sub/__init__.py", "from .. import errors\n"),
    ("iterplan_compiler/x.py", "from runtime.errors import InputError\nfrom .patterns import load_pattern\n"),
    ("iterplan/x.py", "import iterplan_compiler, runtime\nfrom iterplan.commands import Command\n"),
])
def test_downward_and_sideways_imports_are_fine(tmp_path, file, source):
    assert violations(tmp_path / file, source, root=tmp_path) == []


def test_relative_imports_resolve_from_the_package():
    assert imported_modules("from . import a\nfrom ..b import c\n", "iterplan.commands.fly", False) == \
        [(1, "iterplan.commands"), (2, "iterplan.b")]
    assert imported_modules("from .spec import Spec\n", "iterplan_compiler.fsp", True) == \
        [(1, "iterplan_compiler.fsp.spec")]


def test_no_module_is_too_long():
    lengths = {str(p.relative_to(REPO)): len(p.read_text(encoding="utf-8").splitlines()) for p in modules()}
    too_long = sorted(f"{f}: {n} lines" for f, n in lengths.items() if n > MAX_LINES and f not in TOO_LONG_FOR_NOW)
    assert too_long == [], f"modules over {MAX_LINES} lines (split them along their seams):\n" + "\n".join(too_long)
    stale = sorted(f for f in TOO_LONG_FOR_NOW if lengths.get(f, 0) <= MAX_LINES)
    assert stale == [], f"no longer over {MAX_LINES} lines (or gone): remove from TOO_LONG_FOR_NOW: {stale}"


def test_every_package_ships_in_the_wheel():
    """A package missing from pyproject's list works in an editable install and breaks a real one."""
    import tomllib

    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    on_disk = {".".join(p.parent.relative_to(REPO).parts) for pkg in PACKAGES for p in (REPO / pkg).rglob("__init__.py")}
    assert sorted(on_disk - listed) == []
