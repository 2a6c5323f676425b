"""Waiting with the geometry model (--allow-wait): safe anywhere, and only where it must be.

An AGV may stand still at the start of any segment of its path; every schedule the order
rows allow must pass the independent verification, however long the waits inside the
conflicts. Of the optimal schedules the one with the least total waiting is chosen, so an AGV
only stands still where slowing down could not lose the same time.
"""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import SAMPLES
from lp_oracle import solve_lp

from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.model.result import Result
from agvcoord.sim.scenarios import queued_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.ordering import fcfs_orders, repair_orders, zone_window
from agvcoord.solve.problem import build_problem, build_variables, waitable_positions
from agvcoord.solve.smoothing import smooth_problem
from agvcoord.solve.verification import SPEED_RTOL, verify_result
from agvcoord.solve.zones import Zone, build_zones

CROSSING = SAMPLES / "crossing-4way" / "roadmap.yaml"
#: east and north reach the point where their lanes cross at the same time at top speed.
MEETING = [
    {"id": "east", "path": ["e1", "e2", "e3", "e4", "e5"], "offset": 3.0},
    {"id": "north", "path": ["n1", "n2", "n3", "n4", "n5"], "offset": 0.0},
]


def write_job(tmp_path, vehicles, roadmap=CROSSING, name="snapshot"):
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps({"roadmap": str(roadmap), "vehicles": vehicles}))
    return read_job(path)


def orders_of(snapshot, result, zones):
    """The zone orders a result reports: zone index -> index of the AGV that goes first.

    A geometry conflict is named after the first zone of its group and holds for all of it.
    """
    names = [v.id for v in snapshot.vehicles]
    first = {int(c.zone[1:]) - 1: names.index(c.first) for c in result.conflicts}
    of_group = {zones[i].group: f for i, f in first.items()}
    return {z.index: of_group[z.group] if z.group >= 0 else first[z.index] for z in zones}


def result_of(snapshot, variables, x):
    """A result from the columns ``x`` (speeds and waits) of a program, waiting allowed."""
    times = variables.times(x)
    vehicles = []
    for i, v in enumerate(snapshot.vehicles):
        base = int(variables.offsets[i])
        waits = variables.waits(x, i)
        segments = [
            {
                "id": sid,
                "velocity": float(1.0 / x[base + k]),
                "enter": float(times[i][k]),
                "exit": float(times[i][k + 1]),
                "wait": float(waits[k]),
            }
            for k, sid in enumerate(v.path)
        ]
        vehicles.append({"id": v.id, "completion_time": float(times[i][-1]), "segments": segments})
    done = [float(t[-1]) for t in times]
    return Result.model_validate(
        {
            "status": "feasible",
            "agv_time": sum(done),
            "clearing_time": max(done),
            "vehicles": vehicles,
            "conflicts": [],
            "options": {"allow_wait": True},
        }
    )


def starts_inside_conflicts(snapshot, zones):
    """``(vehicle, position)`` whose segment starts inside one of the vehicle's conflicts."""
    inside = set()
    for z in zones:
        for vehicle in (z.a, z.b):
            lo, hi = z.span(vehicle)
            at = np.concatenate(([0.0], np.cumsum(snapshot.vehicles[vehicle].d)))
            inside.update((vehicle, k) for k in range(len(at) - 1) if lo <= at[k] <= hi)
    return inside


def stress_cases(tmp_path):
    """Snapshots with AGVs whose paths run through conflicts over several segments."""
    return [
        write_job(tmp_path, MEETING, name="meeting"),
        read_job(SAMPLES / "crossing-4way" / "two-crossing.json"),
        read_job(SAMPLES / "crossing-4way" / "four-cyclic.json"),
        read_job(SAMPLES / "merge" / "follower.json"),
        read_job(SAMPLES / "merge" / "three.json"),
        read_job(SAMPLES / "tjunction" / "three-movements.json"),
    ]


def test_with_geometry_zones_every_segment_start_is_a_place_to_wait(load_job):
    job = load_job("crossing-4way", "four-cyclic")
    zones = build_zones(job.snapshot, job.pre.css, "geometry")
    assert zones and all(z.a_span is not None for z in zones)
    every = [list(range(len(v.path))) for v in job.snapshot.vehicles]
    assert waitable_positions(job.snapshot, zones) == every
    variables = build_variables(job.snapshot, zones, allow_wait=True)
    assert len(variables.wait_cols) == sum(len(v.path) for v in job.snapshot.vehicles)


def test_long_waits_inside_conflicts_pass_verification(tmp_path):
    """Every vertex of the orders' program passes verify, however it waits inside conflicts.

    The order rows bound a point's time inside a segment through the segment's boundary
    times; the programs here are pushed to extreme schedules (random costs, most of them
    rewarding long waits at segment starts inside conflicts) to check that the bounds hold
    with the waits, by the verification that trusts neither the zones nor the solver.
    """
    waited_inside = programs = 0
    for job in stress_cases(tmp_path):
        snapshot, css = job.snapshot, job.pre.css
        zones = build_zones(snapshot, css, "geometry")
        solved = solve_snapshot(snapshot, css, SolveOptions(allow_wait=True, method="exact"))
        assert solved.status == "optimal"
        # The optimum's orders, and the first-come ones (free flow reports no orders).
        choices = [repair_orders(snapshot, zones, fcfs_orders(snapshot, zones))]
        if solved.conflicts:
            choices.append(orders_of(snapshot, solved, zones))
        variables = build_variables(snapshot, zones, allow_wait=True)
        inside = starts_inside_conflicts(snapshot, zones)
        rng = np.random.default_rng(7)
        for orders in choices:
            assert orders is not None and len(orders) == len(zones)
            base = build_problem(snapshot, zones, orders, variables=variables)
            if solve_lp(base).status != "optimal":
                continue  # these orders have no schedule, with or without waits
            for _ in range(5):
                c = np.zeros(variables.n)
                c[: variables.n_phi] = rng.uniform(-1.0, 1.0, variables.n_phi) * variables.d
                for key, col in variables.wait_cols.items():
                    c[col] = -1.0 if key in inside else rng.uniform(-1.0, 0.5)
                sol = solve_lp(dataclasses.replace(base, c=c))
                assert sol.status == "optimal" and sol.x is not None
                programs += 1
                result = result_of(snapshot, variables, sol.x)
                check = verify_result(snapshot, result, allow_wait=True)
                assert check.passed, check.problems
                waited_inside += sum(
                    1
                    for key, col in variables.wait_cols.items()
                    if key in inside and sol.x[col] > 0.1
                )
    assert programs >= 20
    assert waited_inside >= 10  # the check did put long waits inside conflicts


def test_nobody_stops_where_slowing_down_does_the_same(tmp_path):
    job = write_job(tmp_path, MEETING)
    without = solve_snapshot(job.snapshot, job.pre.css)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(allow_wait=True))
    assert without.status == result.status == "optimal"
    assert result.agv_time == pytest.approx(without.agv_time, rel=1e-9)
    # someone had to lose time, and lost it driving slower, not standing still
    assert result.agv_time > result.model_extra["report"]["free_flow_agv_time"] * (1 + 1e-6)
    assert all(s.wait == 0.0 for v in result.vehicles for s in v.segments)
    assert any(s.velocity < 1.5 * (1 - 1e-6) for v in result.vehicles for s in v.segments)
    assert verify_result(job.snapshot, result).passed


def test_the_least_total_wait_is_chosen_among_equal_optima(tmp_path):
    # Of the optima of the program, standing still for part of the lost time is one (the
    # old smoothing, which only penalised the waits' squares, chose such a one); the
    # smoothing program now has none.
    job = write_job(tmp_path, MEETING)
    snapshot, css = job.snapshot, job.pre.css
    solved = solve_snapshot(snapshot, css, SolveOptions(allow_wait=True))
    zones = build_zones(snapshot, css, "geometry")
    variables = build_variables(snapshot, zones, allow_wait=True)
    lp = build_problem(snapshot, zones, orders_of(snapshot, solved, zones), variables=variables)
    smooth = smooth_problem(lp, solved.agv_time)
    assert smooth.status == "optimal" and smooth.x is not None
    assert smooth.solves == 2  # the least total wait, none; then the smoothest
    assert np.all(smooth.x[variables.n_phi : variables.n] == 0.0)
    assert smooth.value == pytest.approx(solved.agv_time, rel=1e-8)


def test_a_leader_that_cannot_slow_enough_waits(tmp_path):
    # Both arrive together at top speed and v_min 1.4 of v_max 1.5 cannot lose the time one
    # of them must yield: only standing still helps.
    fast = [dict(v, v_min=1.4) for v in MEETING]
    job = write_job(tmp_path, fast)
    without = solve_snapshot(job.snapshot, job.pre.css)
    assert without.status == "infeasible"
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(allow_wait=True))
    assert result.status == "optimal"
    waits = [s.wait for v in result.vehicles for s in v.segments if s.wait > 0]
    assert len(waits) == 1  # one stop, not stop-and-go
    assert verify_result(job.snapshot, result, allow_wait=True).passed
    assert not verify_result(job.snapshot, result, allow_wait=False).passed
    # It stands still no longer than driving at its v_min cannot make up: the segment it
    # stands at the start of, it then drives at its v_min.
    by_id = {v.id: v for v in job.snapshot.vehicles}
    for sched in result.vehicles:
        for k, seg in enumerate(sched.segments):
            if seg.wait > 0:
                assert seg.velocity <= by_id[sched.id].v_min[k] * (1 + SPEED_RTOL)


def lane_roadmap(tmp_path):
    """One two-way lane: four nodes 10 m apart, a segment each way between neighbours."""
    nodes = [{"id": f"n{i}", "x": 10.0 * i, "y": 0.0} for i in range(4)]
    east = [{"id": f"e{i}", "from": f"n{i}", "to": f"n{i + 1}"} for i in range(3)]
    west = [{"id": f"w{i}", "from": f"n{i + 1}", "to": f"n{i}"} for i in range(3)]
    path = tmp_path / "lane.yaml"
    path.write_text(
        json.dumps(
            {
                "name": "lane",
                "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
                "nodes": nodes,
                "segments": east + west,
            }
        )
    )
    return path


def test_a_head_on_meeting_on_one_lane_is_infeasible_even_with_waiting(tmp_path):
    vehicles = [
        {"id": "eastbound", "path": ["e0", "e1", "e2"], "offset": 2.0},
        {"id": "westbound", "path": ["w2", "w1", "w0"], "offset": 2.0},
    ]
    job = write_job(tmp_path, vehicles, roadmap=lane_roadmap(tmp_path))
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(allow_wait=True))
    assert result.status == "infeasible"
    assert result.model_extra["report"]["infeasibility_proven"] is True
    assert sorted(result.at_fault.vehicles) == ["eastbound", "westbound"]
    assert "eastbound" in result.reason and "westbound" in result.reason
    assert "no speeds or waits" in result.reason
    assert verify_result(job.snapshot, result).passed  # an infeasible result with its reason


def test_a_queue_that_must_yield_drives_on_with_or_without_waiting():
    # Two queues of two AGVs 1.5 delta apart on crossing lanes (seed found by a search).
    # The order search's bound on when a follower reaches a point of its first segment
    # assumes top speed there, so on that bound alone a leader that must yield to the other
    # queue cannot, and the snapshot looked infeasible without waiting (a false proof: the
    # relaxation has schedules); with the times inside segments exact, the followers slow
    # down with their leaders. Waiting allowed cannot do worse.
    roadmap = read_roadmap(CROSSING)
    pre = precompute(roadmap)
    snapshot = queued_snapshot(roadmap, pre, 4, np.random.default_rng(17), queues=2)
    without = solve_snapshot(snapshot, pre.css, SolveOptions(diagnose=False))
    assert without.status == "optimal"
    assert verify_result(snapshot, without).passed
    result = solve_snapshot(snapshot, pre.css, SolveOptions(allow_wait=True, diagnose=False))
    assert result.status == "optimal"
    assert result.agv_time <= without.agv_time * (1 + 1e-9)
    check = verify_result(snapshot, result, allow_wait=True)
    assert check.passed and check.min_separation >= roadmap.delta * (1 - 1e-6)


def test_a_window_inside_a_segment_starts_after_the_wait_at_its_start():
    # Segment 1 (4 m) is reached at 10 s; the AGV stands 2 s, then drives it in 4 s.
    snapshot = SimpleNamespace(vehicles=[SimpleNamespace(d=np.array([10.0, 4.0]))] * 2)
    zone = Zone(0, 0, 1, (1,), (0,), a_span=(10.0, 12.0), b_span=(0.0, 1.0))
    times = [np.array([0.0, 10.0, 16.0])] * 2
    waits = [np.array([0.0, 2.0])] * 2
    assert zone_window(zone, 0, times, snapshot, waits) == pytest.approx((12.0, 14.0))
    assert zone_window(zone, 0, times, snapshot) == pytest.approx((10.0, 13.0))  # no waits
