"""Lint, format and type checks run with the tests, so CI enforces them."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys

import pytest
from conftest import ROOT


def run_tool(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, check=False
    )


# `python -m ruff` needs the module, not a `ruff` on PATH (a venv used without activating it)
@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="ruff is in the test extra")
def test_ruff_lint():
    proc = run_tool("ruff", "check", "agvcoord", "tests", "benchmarks", "tools")
    assert proc.returncode == 0, proc.stdout + proc.stderr


# `python -m ruff` needs the module, not a `ruff` on PATH (a venv used without activating it)
@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="ruff is in the test extra")
def test_ruff_format():
    proc = run_tool("ruff", "format", "--check", "agvcoord", "tests", "benchmarks", "tools")
    assert proc.returncode == 0, (
        "run `ruff format agvcoord tests benchmarks tools`:\n" + proc.stdout
    )


def test_mypy():
    pytest.importorskip("mypy")
    proc = run_tool("mypy")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_citations_of_the_contract_exist():
    """Docstrings, messages and tests cite docs/format.md by section; DESIGN.md, which the
    repository does not hold, is cited nowhere."""
    contract = (ROOT / "docs" / "format.md").read_text(encoding="utf-8")
    sections = set(re.findall(r"^## (\d+)\. ", contract, flags=re.MULTILINE))
    cited = 0
    for path in [*ROOT.glob("agvcoord/**/*.py"), *ROOT.glob("tests/*.py"), ROOT / "README.md"]:
        text = path.read_text(encoding="utf-8")
        if path.name != "test_tooling.py":  # this test names it
            assert "DESIGN.md" not in text, path
        for number in re.findall(r"docs/format\.md,? sections? (\d+)", text):
            assert number in sections, (path, number)
            cited += 1
    assert cited >= 5
