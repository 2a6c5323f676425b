"""The free-flow schedule: every AGV at its top speed, checked by the independent verification."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES, geometry_margins

from agvcoord.io.files import read_job
from agvcoord.model.document import Document
from agvcoord.model.roadmap import load_roadmap
from agvcoord.model.snapshot import SnapshotFile, build_snapshot
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.free_flow import free_flow_result
from agvcoord.solve.verification import verify_result


def crossing(start_b: float, v_max_b1: float | None = None):
    """Lane a along x and lane b along y, crossing at the origin, each two 5 m segments.

    AGV a starts 5 m before the crossing, AGV b ``start_b`` m before it; both at 1 m/s unless
    b's first segment has its own limit.
    """
    b1 = {"id": "b1", "from": "B0", "to": "O"}
    if v_max_b1 is not None:
        b1["v_max"] = v_max_b1
    roadmap = load_roadmap(
        Document(
            {
                "vehicle": {"diameter": 1.0, "v_min": 0.1, "v_max": 1.0},
                "nodes": [
                    {"id": "A0", "x": -5.0, "y": 0.0},
                    {"id": "O", "x": 0.0, "y": 0.0},
                    {"id": "A2", "x": 5.0, "y": 0.0},
                    {"id": "B0", "x": 0.0, "y": -5.0},
                    {"id": "B2", "x": 0.0, "y": 5.0},
                ],
                "segments": [
                    {"id": "a1", "from": "A0", "to": "O"},
                    {"id": "a2", "from": "O", "to": "A2"},
                    b1,
                    {"id": "b2", "from": "O", "to": "B2"},
                ],
            },
            "<crossing>",
        )
    )
    spec = SnapshotFile.model_validate(
        {
            "roadmap": "<crossing>",
            "vehicles": [
                {"id": "a", "path": ["a1", "a2"]},
                {"id": "b", "path": ["b1", "b2"], "offset": 5.0 - start_b},
            ],
        }
    )
    return build_snapshot(spec, Document(spec.model_dump(), "<crossing>"), roadmap)


def test_free_flow_drives_every_segment_at_the_top_speed():
    snapshot = crossing(start_b=2.0, v_max_b1=0.5)
    result = free_flow_result(snapshot)
    a, b = result.vehicles
    assert [s.velocity for s in a.segments] == [1.0, 1.0]
    assert [s.velocity for s in b.segments] == [0.5, 1.0]  # b1's own limit
    # b starts 3 m into b1: 2 m at 0.5 m/s, then 5 m at 1 m/s.
    assert [(s.enter, s.exit) for s in b.segments] == [(0.0, 4.0), (4.0, 9.0)]
    assert b.completion_time == 9.0
    assert a.completion_time == 10.0
    assert result.agv_time == 19.0
    assert result.clearing_time == 10.0
    assert all(s.wait == 0.0 and s.bound == "v_max" for v in result.vehicles for s in v.segments)


def test_free_flow_agv_time_is_the_sum_of_d_over_v_hi():
    job = read_job(SAMPLES / "tjunction" / "three-movements.json")
    expected = sum(float(np.sum(v.d / v.v_max)) for v in job.snapshot.vehicles)
    assert free_flow_result(job.snapshot).agv_time == pytest.approx(expected, rel=1e-12)


def test_free_flow_verifies_where_nobody_is_in_the_way():
    # b passes the crossing 3 s before a: a at (t - 5, 0), b at (0, t - 2), closest at t = 3.5.
    snapshot = crossing(start_b=2.0)
    check = verify_result(snapshot, free_flow_result(snapshot))
    assert check.passed, check.problems
    assert check.min_separation == pytest.approx(3 / np.sqrt(2))
    assert check.closest_time == pytest.approx(3.5)


def test_free_flow_fails_on_a_crossing_at_the_same_time():
    snapshot = crossing(start_b=5.0)
    check = verify_result(snapshot, free_flow_result(snapshot))
    assert not check.passed
    assert check.min_separation == pytest.approx(0.0, abs=1e-9)
    assert check.closest_time == pytest.approx(5.0)


def test_free_flow_bounds_every_solved_schedule():
    job = read_job(SAMPLES / "crossing-4way" / "four-cyclic.json")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.status == "optimal"
    assert free_flow_result(job.snapshot).agv_time <= result.agv_time


@pytest.mark.parametrize("zones", ["geometry", "pair", "segment"])
def test_a_time_margin_is_kept_even_where_free_flow_is_safe(zones):
    """At top speed two-crossing's north passes the crossing point 2 s before east: safe,
    but not with 5 s between their windows, which --time-margin 5 asks for."""
    from agvcoord.solve.coordination import SolveOptions

    job = read_job(SAMPLES / "crossing-4way" / "two-crossing.json")
    result = solve_snapshot(
        job.snapshot, job.pre.css, SolveOptions(time_margin=5.0, zone_model=zones)
    )
    assert result.status == "optimal"
    assert result.agv_time > result.model_extra["report"]["free_flow_agv_time"] + 1.0
    assert result.conflicts and verify_result(job.snapshot, result).passed
    if zones == "geometry":
        assert geometry_margins(job.snapshot, job.pre.css, result) >= 5.0 - 1e-6
    else:
        assert all(c.slack >= 5.0 - 1e-7 for c in result.conflicts)
