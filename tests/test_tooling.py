"""Lint, format and type checks run with the tests, so CI enforces them."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from conftest import ROOT


def run_tool(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, check=False
    )


@pytest.mark.skipif(shutil.which("ruff") is None, reason="ruff is in the test extra")
def test_ruff_lint():
    proc = run_tool("ruff", "check", "agvcoord", "tests")
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.skipif(shutil.which("ruff") is None, reason="ruff is in the test extra")
def test_ruff_format():
    proc = run_tool("ruff", "format", "--check", "agvcoord", "tests")
    assert proc.returncode == 0, "run `ruff format agvcoord tests`:\n" + proc.stdout


def test_mypy():
    pytest.importorskip("mypy")
    proc = run_tool("mypy")
    assert proc.returncode == 0, proc.stdout + proc.stderr
