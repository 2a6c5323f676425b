"""The layers of the package: the pure core imports nothing of the file layer."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "agvcoord"

#: Packages whose modules take and return Python objects: no file, no stream, no agvcoord.io.
PURE = ("model", "solve", "methods", "geometry")


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imported(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """Every module an ``import`` or ``from ... import`` of ``path`` names, with its line,
    relative imports resolved, at any depth (inside functions too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _module_name(path, root).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            found.append((node.lineno, module))
            # `from agvcoord import io` names the package through its member.
            found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
    return found


def _pure_files() -> list[Path]:
    return sorted(p for layer in PURE for p in (PACKAGE / layer).rglob("*.py"))


def _imports_of(path: Path, package: str) -> list[str]:
    """Where ``path`` imports ``package`` or one of its modules: ``file:line: imports name``."""
    return [
        f"{path.relative_to(ROOT)}:{line}: imports {name}"
        for line, name in _imported(path)
        if name == package or name.startswith(package + ".")
    ]


def test_the_pure_layers_exist() -> None:
    assert all((PACKAGE / layer / "__init__.py").is_file() for layer in PURE)
    assert len(_pure_files()) > len(PURE)


@pytest.mark.parametrize("path", _pure_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_model_and_solver_modules_import_nothing_from_io(path: Path) -> None:
    assert _imports_of(path, "agvcoord.io") == [], (
        "model, solve, methods and geometry take and return objects; reading and writing "
        "files is agvcoord.io's (move the file work there, or the pure part here)"
    )


def test_the_import_scan_sees_every_form(tmp_path: Path) -> None:
    """The scan catches absolute, relative, nested and package-member imports."""
    pkg = tmp_path / "agvcoord" / "model"
    pkg.mkdir(parents=True)
    sample = pkg / "sample.py"
    sample.write_text(
        "import agvcoord.io.disk\n"
        "from ..io import text\n"
        "from agvcoord import io\n"
        "def f():\n"
        "    from agvcoord.io.files import read_job\n"
    )
    names = {name for _, name in _imported(sample, tmp_path)}
    assert {"agvcoord.io.disk", "agvcoord.io", "agvcoord.io.files"} <= names


def _library_files() -> list[Path]:
    """Every module of the library below the command line (``python -m agvcoord`` runs it)."""
    return sorted(
        p
        for p in PACKAGE.rglob("*.py")
        if p.relative_to(PACKAGE).parts[0] not in ("cli", "__main__.py")
    )


@pytest.mark.parametrize("path", _library_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_library_imports_nothing_from_the_command_line(path: Path) -> None:
    assert _imports_of(path, "agvcoord.cli") == [], (
        "the command line sits on the library, never below it: what a command and the library "
        "share (exit codes, the wording of an internal error) lives in agvcoord.errors"
    )


@pytest.mark.parametrize(
    "path", sorted((PACKAGE / "draw").rglob("*.py")), ids=lambda p: p.relative_to(ROOT).as_posix()
)
def test_pictures_draw_what_they_are_given(path: Path) -> None:
    """draw/ takes roadmaps, snapshots, results and rows; it never solves or simulates."""
    offending = [
        f"{path.relative_to(ROOT)}:{line}: imports {name}"
        for line, name in _imported(path)
        if name.startswith(("agvcoord.solve.", "agvcoord.methods", "agvcoord.sim."))
        and not name.startswith("agvcoord.sim.study")  # the study's row type, for annotations
    ]
    assert offending == []
