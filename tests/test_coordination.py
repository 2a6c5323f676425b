"""The sector solve: hand-computed optima, brute force over orders, infeasibility, options."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agvcoord.coordination import SolveOptions, solve_snapshot
from agvcoord.ordering import fcfs_orders, forced_orders, is_acyclic, repair_orders
from agvcoord.problem import build_problem, build_variables, solve_problem
from agvcoord.verification import verify_result
from agvcoord.zones import build_zones

V_MAX = 1.5


def schedule_of(result, vehicle_id):
    return next(v for v in result.vehicles if v.id == vehicle_id)


def brute_force_best(snapshot, css, objective="agv-time", margin=0.0):
    """The best LP value over every cycle-free order of every zone, by enumeration."""
    zones = build_zones(snapshot, css)
    best = np.inf
    for choice in itertools.product(*[(z.a, z.b) for z in zones]):
        orders = {z.index: first for z, first in zip(zones, choice, strict=True)}
        if not is_acyclic(snapshot, zones, orders):
            continue
        sol = solve_problem(build_problem(snapshot, zones, orders, objective, margin))
        if sol.status == "optimal":
            best = min(best, sol.value)
    return best


# --- two AGVs crossing, derived by hand -------------------------------------------------
# east: 6 m left on e1, then e2 3 m, e3 2 m, e4 3 m, e5 8 m (22 m); its zone with north is
# e3+e4, which it reaches after 9 m. north: the same lengths, its zone n2+n3 starts after
# 6 m and ends after 11 m. Alone, each needs 22 / 1.5 = 14.667 s.
# north first: north leaves its zone at 11 / 1.5 = 7.333 s; east may enter only then, so it
# loses 7.333 - 9 / 1.5 = 1.333 s before the zone: AGV-Time 2 * 44/3 + 4/3 = 92/3.
# east first: east leaves at 14 / 1.5 = 9.333 s, north loses 9.333 - 4 = 5.333 s: 104/3.


def test_two_crossing_hand_optimum(load_job):
    job = load_job("crossing-4way", "two-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.status == "optimal"
    assert result.agv_time == pytest.approx(92 / 3, rel=1e-8)
    assert result.clearing_time == pytest.approx(16.0, rel=1e-8)
    (conflict,) = result.conflicts
    assert conflict.first == "north"
    assert conflict.windows["east"][0] == pytest.approx(22 / 3, rel=1e-8)
    north = schedule_of(result, "north")
    assert all(s.velocity == pytest.approx(V_MAX, rel=1e-9) for s in north.segments)
    east = schedule_of(result, "east")
    # The slowdown is spread evenly over the 9 m before the zone, then full speed.
    assert east.segments[0].velocity == pytest.approx(9 / (22 / 3), rel=1e-7)
    assert east.segments[1].velocity == pytest.approx(9 / (22 / 3), rel=1e-7)
    assert [s.velocity for s in east.segments[2:]] == pytest.approx([V_MAX] * 3, rel=1e-9)
    assert verify_result(job.snapshot, result).passed


def test_the_result_says_what_coordination_costs(load_job):
    """Free flow, both AGVs alone at top speed: 2 x 22 m / 1.5 m/s; the optimum is 92/3 s."""
    job = load_job("crossing-4way", "two-crossing")
    report = solve_snapshot(job.snapshot, job.pre.css).model_extra["report"]
    assert report["free_flow_agv_time"] == pytest.approx(88 / 3, rel=1e-12)
    assert report["agv_time_over_free_flow"] == pytest.approx(92 / 88, rel=1e-8)
    job = load_job("crossing-4way", "already-in-conflict")
    report = solve_snapshot(job.snapshot, job.pre.css).model_extra["report"]
    assert report["free_flow_agv_time"] > 0 and "agv_time_over_free_flow" not in report


def test_two_crossing_each_order_by_hand(load_job):
    job = load_job("crossing-4way", "two-crossing")
    snapshot = job.snapshot
    zones = build_zones(snapshot, job.pre.css)
    (zone,) = zones
    east, north = 0, 1
    assert zone.positions(east) == (2, 3) and zone.positions(north) == (1, 2)
    north_first = solve_problem(build_problem(snapshot, zones, {0: north}))
    east_first = solve_problem(build_problem(snapshot, zones, {0: east}))
    assert north_first.value == pytest.approx(92 / 3, rel=1e-8)
    assert east_first.value == pytest.approx(104 / 3, rel=1e-8)


def test_time_margin_delays_the_second(load_job):
    job = load_job("crossing-4way", "two-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(margin=1.0))
    assert result.status == "optimal"
    # east now loses 1.333 + 1 s: 88/3 + 7/3.
    assert result.agv_time == pytest.approx(95 / 3, rel=1e-8)
    (conflict,) = result.conflicts
    assert conflict.slack == pytest.approx(1.0, abs=1e-7)


def test_clearing_time_objective(load_job):
    job = load_job("crossing-4way", "two-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(objective="clearing-time"))
    assert result.status == "optimal"
    # north first: east finishes at 7.333 + 13 / 1.5 = 16; east first: north at 9.333 + 16/1.5.
    assert result.clearing_time == pytest.approx(16.0, rel=1e-8)
    assert verify_result(job.snapshot, result).passed


# --- the order search ---------------------------------------------------------------------


def test_fcfs_is_cyclic_at_the_four_way_crossing(load_job):
    job = load_job("crossing-4way", "four-cyclic")
    snapshot = job.snapshot
    zones = build_zones(snapshot, job.pre.css)
    assert len(zones) == 4  # east-north, east-south, north-west, west-south; no parallel pairs
    fcfs = fcfs_orders(snapshot, zones)
    assert not is_acyclic(snapshot, zones, fcfs)
    # Handed to the solver, the cyclic order has no schedule: the LP says so too.
    assert solve_problem(build_problem(snapshot, zones, fcfs)).status == "infeasible"
    repaired = repair_orders(snapshot, zones, fcfs)
    assert repaired is not None and is_acyclic(snapshot, zones, repaired)
    result = solve_snapshot(snapshot, job.pre.css)
    assert result.status == "optimal"
    assert result.model_extra["report"]["fcfs_cyclic"] is True
    chosen = {
        z.index: [v.id for v in snapshot.vehicles].index(c.first)
        for z, c in zip(zones, result.conflicts, strict=True)
    }
    assert is_acyclic(snapshot, zones, chosen)
    assert verify_result(snapshot, result).passed


@pytest.mark.parametrize(
    ("sample", "snapshot"),
    [
        ("crossing-4way", "two-crossing"),
        ("crossing-4way", "four-cyclic"),
        ("tjunction", "left-turn-and-straight"),
        ("tjunction", "three-movements"),
        ("merge", "simultaneous"),
        ("merge", "three"),
    ],
)
@pytest.mark.parametrize("objective", ["agv-time", "clearing-time"])
def test_search_matches_brute_force(load_job, sample, snapshot, objective):
    job = load_job(sample, snapshot)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(objective=objective))
    best = brute_force_best(job.snapshot, job.pre.css, objective)
    assert result.status == "optimal"
    value = result.agv_time if objective == "agv-time" else result.clearing_time
    assert value == pytest.approx(best, rel=1e-7)


def test_random_offsets_match_brute_force(load_job):
    """Shift the four AGVs of the crossing randomly; the search must find the true optimum."""
    job = load_job("crossing-4way", "four-cyclic")
    rng = np.random.default_rng(7)
    base = job.snapshot
    for _ in range(12):
        vehicles = []
        for v in base.vehicles:
            offset = float(rng.uniform(0.0, 7.5))
            d = v.d.copy()
            d[0] = 8.0 - offset
            vehicles.append(type(v)(v.id, v.path, offset, d, v.v_lo, v.v_hi))
        snapshot = type(base)(base.roadmap, base.sector, tuple(vehicles), base.source)
        result = solve_snapshot(snapshot, job.pre.css)
        best = brute_force_best(snapshot, job.pre.css)
        if np.isfinite(best):
            assert result.status == "optimal"
            assert result.agv_time == pytest.approx(best, rel=1e-7)
            assert verify_result(snapshot, result).passed
        else:
            assert result.status == "infeasible"


# --- infeasible snapshots ------------------------------------------------------------------


def test_conflict_at_time_zero(load_job):
    job = load_job("crossing-4way", "already-in-conflict")
    zones = build_zones(job.snapshot, job.pre.css)
    _, conflicts = forced_orders(zones)
    assert len(conflicts) == 1
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.status == "infeasible"
    assert "already in conflict at time 0" in result.reason
    assert sorted(result.at_fault.vehicles) == ["east", "north"]
    assert result.at_fault.zones == ["z1"]
    assert result.vehicles == []


def test_speed_bounds_make_it_infeasible(load_job):
    job = load_job("crossing-4way", "too-slow-to-clear")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.status == "infeasible"
    report = result.model_extra["report"]
    assert report["infeasibility_proven"] is True
    (constraint,) = report["conflicting_constraints"]
    # east (v_max 0.3) has 2.5 m of e2 and 2 m of e3 ahead: 15 s at the earliest to leave;
    # south (v_min 1.0) is 0.5 m from s3, so it enters by 0.5 s at the latest.
    assert constraint["first"] == "east" and constraint["forced"] is True
    assert constraint["earliest_exit_of_first"] == pytest.approx(15.0)
    assert constraint["latest_enter_of_second"] == pytest.approx(0.5)
    assert sorted(result.at_fault.vehicles) == ["east", "south"]
    # The diagnosis: south must not reach s3 before 15 s, so v_min <= 0.5 / 15 m/s.
    diagnosis = report["diagnosis"]
    assert diagnosis["proven"] is True
    assert sorted(diagnosis["vehicles"]) == ["east", "south"]
    (fix,) = [f for f in diagnosis["fixes"] if f.get("vehicle") == "south"]
    assert 0.5 / 15 * (1 - 1e-3) <= fix["v_min"] <= 0.5 / 15
    assert any(f.get("option") == "--allow-wait" for f in diagnosis["fixes"])
    assert "south with v_min at most 0.0333 m/s" in result.reason


def test_windows_never_overlap_in_any_sample_result(load_job):
    for sample, snap in [
        ("crossing-4way", "four-cyclic"),
        ("tjunction", "three-movements"),
        ("merge", "three"),
    ]:
        job = load_job(sample, snap)
        result = solve_snapshot(job.snapshot, job.pre.css)
        for c in result.conflicts:
            second = next(v for v in c.vehicles if v != c.first)
            assert c.windows[c.first][1] <= c.windows[second][0] + 1e-9
            assert c.slack >= -1e-9


def test_boundary_times_are_cumulative(load_job):
    job = load_job("crossing-4way", "two-crossing")
    phi = np.concatenate([1.0 / v.v_hi for v in job.snapshot.vehicles])
    variables = build_variables(job.snapshot, build_zones(job.snapshot, job.pre.css))
    times = variables.times(phi)
    assert times[0] == pytest.approx([0, 4, 6, 7.3333333, 9.3333333, 14.6666667], rel=1e-6)


# --- a cycle of equal times is not a contradiction ------------------------------------------
# v1 starts inside its zone with v2's second segment, v2 inside its zone with v1's second
# segment: each must go first where it already is, so v1 leaves a1 no later than v2 enters
# b2 and v2 leaves b1 no later than v1 enters a2. The two boundary times are equal, which a
# schedule can do (found by the campaign of issue 13; the old cycle check called it proven
# infeasible).
SWAP_ROADMAP = {
    "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
    "nodes": [
        {"id": "A0", "x": 0, "y": 0},
        {"id": "A1", "x": 4, "y": 0},
        {"id": "A2", "x": 8, "y": 0},
        {"id": "B0", "x": 7, "y": 0.5},
        {"id": "B1", "x": 4, "y": 3},
        {"id": "B2", "x": 1, "y": 0.5},
    ],
    "segments": [
        {"id": "a1", "from": "A0", "to": "A1"},
        {"id": "a2", "from": "A1", "to": "A2"},
        {"id": "b1", "from": "B0", "to": "B1"},
        {"id": "b2", "from": "B1", "to": "B2"},
    ],
}


def snapshot_on(roadmap_doc: dict, vehicles: list[dict]):
    from agvcoord.documents import Document
    from agvcoord.precompute import precompute
    from agvcoord.roadmap import load_roadmap
    from agvcoord.snapshot import SnapshotFile, build_snapshot

    roadmap = load_roadmap(Document(roadmap_doc, "<test>"))
    pre = precompute(roadmap)
    spec = SnapshotFile.model_validate({"roadmap": "<test>", "vehicles": vehicles})
    snapshot = build_snapshot(
        spec, Document(spec.model_dump(), "<test>"), roadmap, {s.id for s in pre.sectors}
    )
    return snapshot, pre


SWAP_VEHICLES = [
    {"id": "v1", "path": ["a1", "a2"], "offset": 0.0},
    {"id": "v2", "path": ["b1", "b2"], "offset": 0.0},
]


@pytest.mark.parametrize("method", ["auto", "exact", "milp", "heuristic", "paper"])
@pytest.mark.parametrize("zones", ["pair", "segment"])
def test_forced_orders_of_equal_times_have_a_schedule(method, zones):
    snapshot, pre = snapshot_on(SWAP_ROADMAP, SWAP_VEHICLES)
    options = SolveOptions(method=method, zones=zones, diagnose=False)
    result = solve_snapshot(snapshot, pre.css, options)
    assert result.status in ("optimal", "feasible"), result.reason
    assert verify_result(snapshot, result).passed
    # v1 alone needs 8 / 1.5 s; v2 must not leave b1 before v1 leaves a1 at 4 / 1.5 s.
    assert result.agv_time == pytest.approx(10.6034, abs=1e-3)
    v1, v2 = schedule_of(result, "v1"), schedule_of(result, "v2")
    assert v1.segments[0].exit == pytest.approx(v2.segments[0].exit, abs=1e-6)


def test_forced_orders_of_equal_times_with_a_margin_are_infeasible():
    snapshot, pre = snapshot_on(SWAP_ROADMAP, SWAP_VEHICLES)
    result = solve_snapshot(snapshot, pre.css, SolveOptions(margin=0.1, diagnose=False))
    assert result.status == "infeasible"
    assert result.model_extra["report"]["infeasibility_proven"] is True
    assert "cycle" in result.reason


def test_precedence_cycles_are_contradictions_only_when_longer_than_zero():
    from agvcoord.ordering import PrecedenceGraph

    # two AGVs of two segments each; nodes 0..2 are AGV 0's boundaries, 3..5 AGV 1's
    graph = PrecedenceGraph([2, 2])
    graph.add(graph.node(0, 1), graph.node(1, 1))
    assert not graph.closes_cycle(graph.node(1, 1), graph.node(0, 1))  # t0(1) == t1(1)
    assert graph.closes_cycle(graph.node(1, 2), graph.node(0, 1))  # through a travel arc
    assert graph.closes_cycle(graph.node(1, 1), graph.node(0, 0))  # t0(0) < t0(1)
    strict = PrecedenceGraph([2, 2], margin=0.5)
    strict.add(strict.node(0, 1), strict.node(1, 1))
    assert strict.closes_cycle(strict.node(1, 1), strict.node(0, 1))
