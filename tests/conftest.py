"""Shared fixtures: paths of the bundled samples and a loader for their jobs."""

from __future__ import annotations

import copy
import functools
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from agvcoord.io.files import Job, read_job

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
SHARED_DATA = ROOT.parent / "shared" / "data"

# Hypothesis profiles (`--hypothesis-profile NAME`):
# - "ci", the default: the same examples on every run (derandomized, no example database), at
#   most 20 per test, so that the test command is quick and a failure reproduces anywhere;
# - "thorough", the slow suite's: still derandomized, each test's own full count;
# - "explore", for hunting bugs by hand: new random examples every run, each test's full count.
_HYPOTHESIS_COMMON = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}
settings.register_profile(
    "ci", max_examples=20, derandomize=True, database=None, **_HYPOTHESIS_COMMON
)
settings.register_profile(
    "thorough", max_examples=1000, derandomize=True, database=None, **_HYPOTHESIS_COMMON
)
settings.register_profile("explore", max_examples=1000, **_HYPOTHESIS_COMMON)
settings.load_profile("ci")


def examples(count: int) -> int:
    """A hypothesis test's number of examples: ``count``, capped by the profile in force."""
    return min(count, settings.default.max_examples)


def sample_snapshots() -> list[Path]:
    return sorted(SAMPLES.glob("*/*.json"))


@functools.cache
def _read_sample_job(sample: str, snapshot: str) -> Job:
    return read_job(SAMPLES / sample / f"{snapshot}.json")


@pytest.fixture(scope="session")
def load_job():
    """A sample's job, read and precomputed once per session; each test gets its own copy,
    so that no test sees another's changes."""

    def load(sample: str, snapshot: str) -> Job:
        return copy.deepcopy(_read_sample_job(sample, snapshot))

    return load


def geometry_margins(snapshot, css, result) -> float:
    """The least time, over every rectangle of every geometry conflict of ``result``, from
    the first leaving its part to the second reaching its own, read from the result's own
    segment times: at least the time margin for a schedule of the model."""
    from agvcoord.solve.conflicts import rectangles
    from agvcoord.solve.zones import build_zones, colliding_positions

    names = [v.id for v in snapshot.vehicles]
    zones = build_zones(snapshot, css, "geometry")
    first_of_zone = {c.zone: c.first for c in result.conflicts}
    first = {
        z.group: first_of_zone[f"z{z.index + 1}"]
        for z in zones
        if f"z{z.index + 1}" in first_of_zone
    }

    def time_at(name, p, leaving):
        v = next(x for x in result.vehicles if x.id == name)
        start = 0.0
        for seg, d in zip(v.segments, snapshot.vehicles[names.index(name)].d, strict=True):
            if p < start + d - 1e-9 or (p <= start + d + 1e-9 and not leaving):
                wait = seg.wait if (leaving or p > start + 1e-9) else 0.0
                return seg.enter + wait + (p - start) / seg.velocity
            start += d
        return v.completion_time

    found = rectangles(snapshot, colliding_positions(snapshot, css))
    if found is None:
        return float("inf")
    table, pairs, pair, row, q1, q2, group = found
    least = float("inf")
    for k, r, lo, hi, g in zip(pair, row, q1, q2, group, strict=True):
        a, b = (names[i] for i in pairs[k])
        if g not in first:
            continue  # free flow: the result names no orders
        if first[g] == a:
            gap = time_at(b, lo, False) - time_at(a, table.row_p2[r], True)
        else:
            gap = time_at(a, table.row_p1[r], False) - time_at(b, hi, True)
        least = min(least, gap)
    return least


#: The openTCS demo plant shipped in samples/ (CC-BY-4.0, The openTCS Authors).
DEMO01 = SAMPLES / "opentcs-demo01" / "Demo-01.xml"


def vda5050_validator(version: str, message: str = "order"):
    """A jsonschema validator, with format checks, of the official VDA 5050 schema of
    ``message`` (``order``, ``instantActions``, ``state``) of ``version``, as shipped with
    agvcoord: no test of a message against the standard skips on a clone."""
    import json

    import jsonschema

    from agvcoord.io.vda5050.official import shipped_schema

    schema = json.loads(shipped_schema(version, message).read_text(encoding="utf-8"))
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema, format_checker=cls.FORMAT_CHECKER)
