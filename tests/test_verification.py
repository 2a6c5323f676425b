"""The independent check: exact separation, and every way a result can lie."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SAMPLES

from agvcoord.io.files import read_job
from agvcoord.model.result import Result
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.motion import Motion, min_distance
from agvcoord.solve.verification import verify_result


def motion(points, times):
    points = np.asarray(points, dtype=float)
    times = np.asarray(times, dtype=float)
    return Motion(times[:-1], times[1:], points[:-1], points[1:])


def test_min_distance_of_crossing_discs_is_exact():
    # a goes along x through the origin at t = 1, b along y through it at t = 1.5.
    a = motion([[-1, 0], [1, 0]], [0, 2])
    b = motion([[0, -1.5], [0, 1.5]], [0, 3])
    gap, when = min_distance(a, b)
    # |(t - 1, 1 - t)|... a(t) = (t - 1, 0), b(t) = (0, t - 1.5): |r|^2 = (t-1)^2 + (t-1.5)^2
    assert when == pytest.approx(1.25)
    assert gap == pytest.approx(np.hypot(0.25, 0.25))


def test_min_distance_only_while_both_exist():
    a = motion([[0, 0], [1, 0]], [0, 1])  # gone after t = 1
    b = motion([[5, 0], [0, 0]], [0, 5])  # reaches a's end point at t = 4
    gap, when = min_distance(a, b)
    assert when == pytest.approx(1.0)
    assert gap == pytest.approx(3.0)


def test_min_distance_with_a_wait_and_polyline():
    a = motion([[0, 0], [0, 0], [2, 0], [2, 2]], [0, 1, 2, 3])  # waits, then an L
    b = motion([[3, 1], [3, 1]], [0, 3])  # stands still
    gap, _ = min_distance(a, b)
    assert gap == pytest.approx(1.0)  # at (2, 1) on the second leg


@pytest.fixture
def solved(load_job):
    job = load_job("crossing-4way", "two-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css)
    return job.snapshot, result.model_dump()


def check(snapshot, data):
    return verify_result(snapshot, Result.model_validate(data))


def test_a_solved_result_passes(solved):
    snapshot, data = solved
    outcome = check(snapshot, data)
    assert outcome.passed, outcome.problems
    assert outcome.min_separation_delta >= 1.0
    assert outcome.closest_pair == ("east", "north")


def all_at_full_speed(snapshot, data):
    for veh, sched in zip(snapshot.vehicles, data["vehicles"], strict=True):
        t = 0.0
        for d, v_max, seg in zip(veh.d, veh.v_max, sched["segments"], strict=True):
            seg["velocity"], seg["enter"] = float(v_max), t
            t += d / v_max
            seg["exit"] = t
        sched["completion_time"] = t
    completions = [s["completion_time"] for s in data["vehicles"]]
    data["agv_time"], data["clearing_time"] = sum(completions), max(completions)
    return data


def test_conservative_zones_are_not_collisions(solved):
    # At full speed east and north pass the crossing point 2 s apart: their zone windows
    # overlap (so the solver slows one), but the discs never touch. verify judges geometry.
    snapshot, data = solved
    outcome = check(snapshot, all_at_full_speed(snapshot, data))
    assert outcome.passed
    assert outcome.min_separation == pytest.approx(np.hypot(1.5, 1.5))


def test_a_collision_is_caught(tmp_path):
    # east 10.5 m from the point (1.5, -1.5) where it crosses north's lane, north too.
    snap = tmp_path / "meet.json"
    snap.write_text(
        json.dumps(
            {
                "roadmap": str(SAMPLES / "crossing-4way" / "roadmap.yaml"),
                "vehicles": [
                    {"id": "east", "path": ["e1", "e2", "e3", "e4", "e5"], "offset": 3.0},
                    {"id": "north", "path": ["n1", "n2", "n3", "n4", "n5"], "offset": 0.0},
                ],
            }
        )
    )
    job = read_job(snap)
    data = solve_snapshot(job.snapshot, job.pre.css).model_dump()
    assert check(job.snapshot, data).passed
    outcome = check(job.snapshot, all_at_full_speed(job.snapshot, data))
    assert not outcome.passed
    assert outcome.min_separation == pytest.approx(0.0, abs=1e-9)
    assert outcome.closest_time == pytest.approx(10.5 / 1.5)
    assert any("closer than delta" in p for p in outcome.problems)


def test_speed_above_bound_is_caught(solved):
    snapshot, data = solved
    seg = data["vehicles"][1]["segments"][0]
    seg["velocity"] = 1.6
    assert any("outside" in p for p in check(snapshot, data).problems)


def test_inconsistent_times_are_caught(solved):
    snapshot, data = solved
    data["vehicles"][0]["segments"][2]["exit"] += 0.5
    problems = check(snapshot, data).problems
    assert any("take" in p for p in problems)
    assert any("enters at" in p for p in problems)


def test_wrong_totals_are_caught(solved):
    snapshot, data = solved
    data["agv_time"] -= 1.0
    data["vehicles"][0]["completion_time"] += 1.0
    problems = check(snapshot, data).problems
    assert any("agv_time" in p for p in problems)
    assert any("completion_time" in p for p in problems)


def test_unallowed_wait_is_caught(solved):
    snapshot, data = solved
    seg = data["vehicles"][0]["segments"][0]
    seg["wait"] = 1.0
    seg["exit"] += 1.0
    outcome = check(snapshot, data)
    assert any("waiting was not allowed" in p for p in outcome.problems)
    # With waiting allowed the times are consistent again (the rest shifts by the wait).
    assert not any(
        "waiting" in p
        for p in verify_result(snapshot, Result.model_validate(data), allow_wait=True).problems
    )


def test_missing_and_foreign_vehicles_are_caught(solved):
    snapshot, data = solved
    data["vehicles"][1]["id"] = "stranger"
    problems = check(snapshot, data).problems
    assert any("'north' of the snapshot has no schedule" in p for p in problems)
    assert any("'stranger' is not in the snapshot" in p for p in problems)


def test_wrong_path_is_caught(solved):
    snapshot, data = solved
    data["vehicles"][0]["segments"] = data["vehicles"][0]["segments"][:-1]
    assert any("differ from the snapshot path" in p for p in check(snapshot, data).problems)


def test_infeasible_needs_a_reason(solved):
    snapshot, _ = solved
    data = {
        "status": "infeasible",
        "agv_time": None,
        "clearing_time": None,
        "vehicles": [],
        "conflicts": [],
    }
    assert not check(snapshot, data).passed
    data["reason"] = "because"
    assert check(snapshot, data).passed


@pytest.mark.parametrize(
    ("field", "segment", "value"),
    [
        ("enter", 1, 1e308),
        ("exit", 0, -1e308),
        ("exit", 1, -1.0),
        ("wait", 1, 1e308),
        ("velocity", 0, 1e-308),
        ("velocity", 1, 5e-324),
        ("enter", 0, 1e308),  # with the wait below: their sum overflows
    ],
)
def test_absurd_numbers_fail_cleanly(solved, field, segment, value):
    """Numbers no schedule has are problems: no overflow warning, no crash in the separation
    check (an exit of -1 s once left no instant to compare and raised ValueError)."""
    import warnings

    snapshot, data = solved
    data["vehicles"][0]["segments"][segment][field] = value
    if field == "enter" and segment == 0:
        data["vehicles"][0]["segments"][0]["wait"] = 1e308
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = check(snapshot, data)
    assert not out.passed and out.problems
