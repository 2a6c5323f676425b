"""The corpus of hostile inputs in tests/corpus/: each ends with exit 1 and no traceback.

How fast each is refused is measured by ``benchmarks/refusals.py``, not asserted here."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from agvcoord.cli import app

CORPUS = ROOT / "tests" / "corpus"
runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, list(args))


@pytest.mark.parametrize("path", sorted(CORPUS.iterdir()), ids=lambda p: p.name)
def test_corpus_file_is_refused_cleanly(path: Path):
    command = "precompute" if path.stem.endswith("-roadmap") else "solve"
    result = (
        run(command, str(path), "-o", "/dev/null")
        if command == "solve"
        else run(command, str(path), "-o", str(path) + ".cache.json")
    )
    assert result.exit_code == 1, (result.exit_code, result.stderr)
    assert result.stdout == ""
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines and all(line.startswith("error: ") for line in lines), result.stderr
    assert not Path(str(path) + ".cache.json").exists()


def test_a_100_mb_file_is_refused_without_reading_it(tmp_path: Path):
    big = tmp_path / "big.json"
    with big.open("wb") as handle:
        handle.truncate(100 * 1024 * 1024)  # sparse: no 100 MB written to disk
    result = run("solve", str(big))
    assert result.exit_code == 1
    assert "limit" in result.stderr


def test_overlapping_agvs_are_an_input_error():
    result = run("solve", str(CORPUS / "overlapping-agvs.json"))
    assert "overlap at time 0" in result.stderr and "0.4 m apart" in result.stderr
