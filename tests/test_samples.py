"""Every bundled sample gives its recorded answer, and every schedule passes `verify`."""

from __future__ import annotations

import json

import pytest
from conftest import ROOT, sample_snapshots
from make_golden import summarise

GOLDEN = json.loads((ROOT / "tests" / "golden" / "samples.json").read_text())
REGENERATE = "python tests/make_golden.py"


def test_every_sample_has_a_golden_answer():
    names = {f"{p.parent.name}/{p.stem}" for p in sample_snapshots()}
    assert names == set(GOLDEN), (
        f"samples and golden answers differ; regenerate with `{REGENERATE}`"
    )


def test_samples_cover_the_cases_the_docs_promise():
    statuses = {name: g["status"] for name, g in GOLDEN.items()}
    assert {"optimal", "infeasible"} <= set(statuses.values())
    for sample in ("crossing-4way", "tjunction", "merge"):
        assert sum(name.startswith(sample + "/") for name in statuses) >= 3


@pytest.mark.parametrize("path", sample_snapshots(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_sample_answer_matches_golden(path):
    expected = GOLDEN[f"{path.parent.name}/{path.stem}"]
    got = summarise(path)
    assert got["status"] == expected["status"], f"regenerate with `{REGENERATE}` if intended"
    if expected["status"] == "infeasible":
        assert got["at_fault"] == expected["at_fault"]
    else:
        assert got["agv_time"] == pytest.approx(expected["agv_time"], rel=1e-7)
        assert got["zones"] == expected["zones"]
