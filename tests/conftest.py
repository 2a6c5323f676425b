"""Shared fixtures: paths of the bundled samples and a loader for their jobs."""

from __future__ import annotations

from pathlib import Path

import pytest

from agvcoord.io.files import Job, read_job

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


#: The folders of the official VDA 5050 schemas in ../shared/data/vda5050, per version.
VDA5050_SCHEMA_DIRS = {"2.1.0": "2.1.0", "3.0.0": "3.0.0-main"}


def vda5050_validator(version: str, message: str = "order"):
    """A jsonschema validator of the official VDA 5050 schema of ``message`` (``order``,
    ``instantActions``, ``state``) of ``version``, with format checks; skips the test when
    jsonschema or the shared schemas are missing."""
    import json

    jsonschema = pytest.importorskip("jsonschema")
    path = SHARED_DATA / "vda5050" / VDA5050_SCHEMA_DIRS[version] / f"{message}.schema"
    if not path.is_file():
        pytest.skip(f"the VDA 5050 schemas are not in {path.parent.parent}")
    schema = json.loads(path.read_text(encoding="utf-8"))
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema, format_checker=cls.FORMAT_CHECKER)
