"""AGVs that stand just over ``delta`` apart: queued on a lane, or beside another's path.

The geometry model's rows near an AGV's start are graded from how far beyond ``delta`` it
stands from its neighbours (:func:`agvcoord.solve.conflicts.start_excess`), so that such AGVs
are never "in each other's way at time 0" and a follower may keep nearly its leader's speed.
Each case is checked against a schedule written by hand that passes the independent
verification: the answer is never infeasible where that schedule exists, and never worse.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import DEMO01, SAMPLES
from test_properties import schedule_of

from agvcoord.io.files import read_job
from agvcoord.model.result import Result
from agvcoord.sim.scenarios import queued_snapshot
from agvcoord.solve.capsule_table import capsule_table
from agvcoord.solve.conflicts import GRADE, ROWS_PER_DELTA, _Table, start_excess
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.verification import verify_result

#: The straight lane of samples/merge, in metres along it: x = -12 at M0 to 16 at X3.
LANE = [
    ("m1", -12.0, -4.0),
    ("m2", -4.0, 0.0),
    ("x1", 0.0, 4.0),
    ("x2", 4.0, 6.0),
    ("x3", 6.0, 16.0),
]


def queue_on_the_lane(tmp_path, gaps: list[float], lead_v_max: float, leader_first: bool):
    """AGVs queued on the lane (``gaps`` [delta] from each to the next), the last one ahead
    capped at ``lead_v_max``; the job and the AGV-Time of everyone at ``lead_v_max``."""
    (tmp_path / "roadmap.yaml").write_text((SAMPLES / "merge" / "roadmap.yaml").read_text())
    positions = np.concatenate(([-11.0], -11.0 + np.cumsum(gaps)))
    vehicles = []
    for k, x in enumerate(positions):
        i = next(i for i, (_, lo, hi) in enumerate(LANE) if lo <= x < hi)
        vehicle = {"id": f"agv-{k}", "path": [s for s, _, _ in LANE[i:]], "offset": x - LANE[i][1]}
        if k == len(positions) - 1:
            vehicle["v_max"] = lead_v_max
        vehicles.append(vehicle)
    if leader_first:
        vehicles.reverse()
    path = tmp_path / "queue.json"
    path.write_text(json.dumps({"roadmap": "roadmap.yaml", "vehicles": vehicles}))
    job = read_job(path)
    return job, float(np.sum(16.0 - positions)) / lead_v_max


def at_one_speed(job, speed: float) -> Result:
    """Every AGV at ``speed`` the whole way: a schedule written by hand."""
    return schedule_of(
        job.snapshot, np.full(sum(len(v.path) for v in job.snapshot.vehicles), 1 / speed)
    )


@pytest.mark.parametrize("leader_first", [False, True], ids=["follower-first", "leader-first"])
@pytest.mark.parametrize("gap", [1.00114, 1.002, 1.02, 1.1])
def test_two_agvs_just_over_delta_apart_are_solved_no_worse_than_one_speed(
    tmp_path, gap, leader_first
):
    """The issue's case: two AGVs on the lane 1.00114 delta apart, the one ahead capped at
    1 m/s. Both at 1 m/s is safe (verified below); the answer was "infeasible, proven: already
    in each other's way at time 0" with the follower listed first, and "optimal" at 63.31 s
    against 52.75 s with the leader listed first."""
    job, reference = queue_on_the_lane(tmp_path, [gap], 1.0, leader_first)
    by_hand = at_one_speed(job, 1.0)
    assert verify_result(job.snapshot, by_hand).passed
    assert by_hand.agv_time == pytest.approx(reference)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(diagnose=False))
    assert result.status == "optimal", result.reason
    assert verify_result(job.snapshot, result).passed
    assert result.agv_time <= reference * (1 + 1e-9)


@pytest.mark.parametrize("gap", [1.00114, 1.05])
def test_fifteen_queued_agvs_are_not_proven_infeasible(tmp_path, gap):
    job, reference = queue_on_the_lane(tmp_path, [gap] * 14, 1.0, leader_first=False)
    assert verify_result(job.snapshot, at_one_speed(job, 1.0)).passed
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(diagnose=False))
    assert result.status != "infeasible", result.reason
    assert verify_result(job.snapshot, result).passed
    assert result.agv_time <= reference * (1 + 1e-9)


def test_the_excess_is_the_distance_beyond_delta_to_the_nearest_agv_or_path(tmp_path):
    job, _ = queue_on_the_lane(tmp_path, [1.25, 3.0], 1.0, leader_first=False)
    excess = start_excess(job.snapshot)
    delta = job.snapshot.roadmap.delta
    # the middle AGV is 0.25 delta behind the one ahead and before the one behind
    np.testing.assert_allclose(excess, [0.25 * delta, 0.25 * delta, 2.0 * delta], atol=1e-9)


def test_graded_rows_start_within_the_excess_and_widen_slowly(tmp_path):
    job, _ = queue_on_the_lane(tmp_path, [1.001], 1.0, leader_first=False)
    snapshot = job.snapshot
    delta = snapshot.roadmap.delta
    width = delta / ROWS_PER_DELTA
    excess = start_excess(snapshot)
    n = len(snapshot.vehicles)
    table = _Table(
        snapshot,
        np.repeat(np.arange(n), 2),
        np.tile([0, 1], n),
        width,
        capsule_table(snapshot.roadmap, width),
        excess,
    )
    for k in range(n):
        rows = slice(table.row_range[2 * k], table.row_range[2 * k + 2])  # its two segments
        p1, p2 = table.row_p1[rows], table.row_p2[rows]
        np.testing.assert_allclose(p1[1:], p2[:-1], atol=1e-12)  # contiguous from 0
        assert p1[0] == 0.0 and p2[0] <= excess[k] / 2 + 1e-12
        w = p2 - p1
        assert np.all(w <= width + 1e-12)
        # each row at most excess / 2 + GRADE * (its start) wide, so a follower may keep
        # 1 / (1 + GRADE) of its leader's speed
        assert np.all(w <= excess[k] / 2 + GRADE * p1 + 1e-12)


@pytest.fixture(scope="module")
def demo01(tmp_path_factory):
    """openTCS Demo-01 imported with the defaults, precomputed."""
    from agvcoord.geometry.precompute import precompute
    from agvcoord.io.layout import import_layout
    from agvcoord.model.document import Document
    from agvcoord.model.roadmap import load_roadmap

    result = import_layout("opentcs", DEMO01)
    roadmap = load_roadmap(Document(result.roadmap, "demo01.yaml"))
    return roadmap, precompute(roadmap)


@pytest.mark.parametrize("seed", range(6))
def test_two_agvs_queued_on_demo01_are_never_worse_than_a_follower_at_nine_tenths(demo01, seed):
    """The issue's plant case, adapted: two AGVs queued 1.029 delta apart on Demo-01 were
    `optimal` at 132.169 s, the follower at 0.162 m/s on its first segment, where a verified
    schedule took 103.984 s. Here the schedule by hand is the leader at its top speeds and the
    follower at 0.9 of its own (its gap grows; verified below, as on Demo-01's bends the arc
    gap is not the distance); an `optimal` answer is no worse. Before the graded rows, four of
    these six seeds were (by up to 20%: 30.10 s against 25.07 s)."""
    roadmap, pre = demo01
    snapshot = queued_snapshot(
        roadmap, pre, 2, np.random.default_rng(seed), spacing=1.029 * roadmap.delta
    )
    lead, follow = snapshot.vehicles
    by_hand = schedule_of(snapshot, np.concatenate([1 / lead.v_max, 1 / (0.9 * follow.v_max)]))
    assert verify_result(snapshot, by_hand).passed
    result = solve_snapshot(snapshot, pre.css, SolveOptions(diagnose=False))
    assert result.status == "optimal", result.reason
    assert verify_result(snapshot, result).passed
    assert result.agv_time <= by_hand.agv_time * (1 + 1e-9)
