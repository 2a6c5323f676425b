"""Shared fixtures: paths of the bundled samples and a loader for their jobs."""

from __future__ import annotations

from pathlib import Path

import pytest

from agvcoord.files import Job, read_job

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
SHARED_DATA = ROOT.parent / "shared" / "data"


def sample_snapshots() -> list[Path]:
    return sorted(SAMPLES.glob("*/*.json"))


@pytest.fixture
def load_job():
    def load(sample: str, snapshot: str) -> Job:
        return read_job(SAMPLES / sample / f"{snapshot}.json")

    return load
