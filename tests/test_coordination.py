"""The sector solve: hand-computed optima, brute force over orders, infeasibility, options."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import geometry_margins
from lp_oracle import solve_lp

from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.ordering import fcfs_orders, forced_orders, is_acyclic, repair_orders
from agvcoord.solve.problem import build_problem, build_variables
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import build_zones

V_MAX = 1.5


def schedule_of(result, vehicle_id):
    return next(v for v in result.vehicles if v.id == vehicle_id)


def brute_force_best(snapshot, css, objective="agv-time", time_margin=0.0):
    """The best LP value over every cycle-free order of every zone, by enumeration."""
    zones = build_zones(snapshot, css)
    best = np.inf
    for choice in itertools.product(*[(z.a, z.b) for z in zones]):
        orders = {z.index: first for z, first in zip(zones, choice, strict=True)}
        if not is_acyclic(snapshot, zones, orders):
            continue
        sol = solve_lp(build_problem(snapshot, zones, orders, objective, time_margin))
        if sol.status == "optimal":
            best = min(best, sol.value)
    return best


# --- two AGVs crossing, derived by hand -------------------------------------------------
# two-crossing: east reaches the crossing point 3 m after north, so at top speed they pass
# 3 / sqrt(2) delta apart: free flow is the answer (every model but the paper's).


def test_two_crossing_is_free_flow_on_every_model(load_job):
    job = load_job("crossing-4way", "two-crossing")
    for zones in ("geometry", "pair", "segment"):
        result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model=zones))
        report = result.model_extra["report"]
        assert result.status == "optimal" and report["free_flow"] is True, zones
        assert result.agv_time == pytest.approx(report["free_flow_agv_time"], rel=1e-12)
        assert report["agv_time_over_free_flow"] == pytest.approx(1.0, rel=1e-12)
        assert all(s.velocity == V_MAX for v in result.vehicles for s in v.segments)
        assert verify_result(job.snapshot, result).passed


# close-crossing: east starts 2 m further on, so both reach the crossing point together and
# full speed is not safe. On the paper's pair model (one zone e3+e4 / n2+n3):
# east: 4 m left on e1, then e2 3 m, e3 2 m, e4 3 m, e5 8 m (20 m); it reaches the zone
# after 7 m. north: 6 m left on n1 and the same lengths (22 m); its zone starts after 6 m and
# ends after 11 m. Alone: 40/3 s and 44/3 s.
# north first: north leaves its zone at 11 / 1.5 = 22/3 s; east may enter only then, so it
# loses 22/3 - 7 / 1.5 = 8/3 s before the zone: AGV-Time 84/3 + 8/3 = 92/3.
# east first: east leaves at 12 / 1.5 = 8 s, north loses 8 - 4 = 4 s: 96/3.


def test_close_crossing_hand_optimum_on_pair_zones(load_job):
    job = load_job("crossing-4way", "close-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
    assert result.status == "optimal"
    assert result.agv_time == pytest.approx(92 / 3, rel=1e-8)
    assert result.clearing_time == pytest.approx(16.0, rel=1e-8)
    (conflict,) = result.conflicts
    assert conflict.first == "north"
    assert conflict.windows["east"][0] == pytest.approx(22 / 3, rel=1e-8)
    north = schedule_of(result, "north")
    assert all(s.velocity == pytest.approx(V_MAX, rel=1e-9) for s in north.segments)
    east = schedule_of(result, "east")
    # The slowdown is spread evenly over the 7 m before the zone, then full speed.
    assert east.segments[0].velocity == pytest.approx(7 / (22 / 3), rel=1e-7)
    assert east.segments[1].velocity == pytest.approx(7 / (22 / 3), rel=1e-7)
    assert [s.velocity for s in east.segments[2:]] == pytest.approx([V_MAX] * 3, rel=1e-9)
    assert verify_result(job.snapshot, result).passed


def test_close_crossing_geometry_beats_the_pair_zones(load_job):
    """The default model lets east pass as soon as north has, not when north left e3+e4."""
    job = load_job("crossing-4way", "close-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css)
    report = result.model_extra["report"]
    assert result.status == "optimal" and "free_flow" not in report
    assert verify_result(job.snapshot, result).passed
    assert report["free_flow_agv_time"] == pytest.approx(84 / 3, rel=1e-12)
    assert report["free_flow_agv_time"] < result.agv_time < 92 / 3 - 1e-6
    assert {c.first for c in result.conflicts} == {"north"}


def test_the_result_says_what_coordination_costs(load_job):
    """Free flow, both AGVs alone at top speed: 20 m + 22 m at 1.5 m/s; the optimum is 92/3 s."""
    job = load_job("crossing-4way", "close-crossing")
    options = SolveOptions(zone_model="pair")
    report = solve_snapshot(job.snapshot, job.pre.css, options).model_extra["report"]
    assert report["free_flow_agv_time"] == pytest.approx(84 / 3, rel=1e-12)
    assert report["agv_time_over_free_flow"] == pytest.approx(92 / 84, rel=1e-8)
    job = load_job("crossing-4way", "already-in-conflict")
    report = solve_snapshot(job.snapshot, job.pre.css, options).model_extra["report"]
    assert report["free_flow_agv_time"] > 0 and "agv_time_over_free_flow" not in report


def test_close_crossing_each_order_by_hand(load_job):
    job = load_job("crossing-4way", "close-crossing")
    snapshot = job.snapshot
    zones = build_zones(snapshot, job.pre.css, "pair")
    (zone,) = zones
    east, north = 0, 1
    assert zone.positions(east) == (2, 3) and zone.positions(north) == (1, 2)
    north_first = solve_lp(build_problem(snapshot, zones, {0: north}))
    east_first = solve_lp(build_problem(snapshot, zones, {0: east}))
    assert north_first.value == pytest.approx(92 / 3, rel=1e-8)
    assert east_first.value == pytest.approx(96 / 3, rel=1e-8)


def test_time_margin_delays_the_second(load_job):
    job = load_job("crossing-4way", "close-crossing")
    options = SolveOptions(time_margin=1.0, zone_model="pair")
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == "optimal"
    # east now loses 8/3 + 1 s: 84/3 + 11/3.
    assert result.agv_time == pytest.approx(95 / 3, rel=1e-8)
    (conflict,) = result.conflicts
    assert conflict.slack == pytest.approx(1.0, abs=1e-7)


def test_time_margin_on_the_default_model_keeps_it_between_every_pair(load_job):
    """In every rectangle of every conflict, the second reaches its part a margin after the
    first has left its part, in the result's own times (read at the rectangle's ends)."""
    job = load_job("crossing-4way", "close-crossing")
    plain = solve_snapshot(job.snapshot, job.pre.css)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(time_margin=1.0))
    assert result.status == "optimal" and result.agv_time > plain.agv_time
    assert verify_result(job.snapshot, result).passed
    assert geometry_margins(job.snapshot, job.pre.css, result) >= 1.0 - 1e-6


def test_clearing_time_objective(load_job):
    job = load_job("crossing-4way", "close-crossing")
    options = SolveOptions(objective="clearing-time", zone_model="pair")
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == "optimal"
    # north first: east finishes at 22/3 + 13 / 1.5 = 16; east first: north at 8 + 16 / 1.5.
    assert result.clearing_time == pytest.approx(16.0, rel=1e-8)
    assert verify_result(job.snapshot, result).passed


# --- the order search ---------------------------------------------------------------------


def test_fcfs_is_cyclic_at_the_four_way_crossing(load_job):
    # four-cyclic-close: east and west 3 m further on than in four-cyclic, so each meets the
    # next at its crossing point at top speed (in four-cyclic they miss by 3 m: free flow).
    job = load_job("crossing-4way", "four-cyclic-close")
    snapshot = job.snapshot
    zones = build_zones(snapshot, job.pre.css, "pair")
    assert len(zones) == 4  # east-north, east-south, north-west, west-south; no parallel pairs
    fcfs = fcfs_orders(snapshot, zones)
    assert not is_acyclic(snapshot, zones, fcfs)
    # Handed to the solver, the cyclic order has no schedule: the LP says so too.
    assert solve_lp(build_problem(snapshot, zones, fcfs)).status == "infeasible"
    repaired = repair_orders(snapshot, zones, fcfs)
    assert repaired is not None and is_acyclic(snapshot, zones, repaired)
    result = solve_snapshot(snapshot, job.pre.css, SolveOptions(zone_model="pair"))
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
        pytest.param("crossing-4way", "four-cyclic", marks=pytest.mark.slow),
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


@pytest.mark.parametrize("draws", [1, pytest.param(12, marks=pytest.mark.slow)])
def test_random_offsets_match_brute_force(load_job, draws):
    """Shift the four AGVs of the crossing randomly; the search must find the true optimum.

    That is the model's optimum (brute force over its orders), or free flow when every AGV
    at top speed passes verification: then nothing is faster, and the rows of the model
    may put its own optimum slightly above it.
    """
    job = load_job("crossing-4way", "four-cyclic")
    rng = np.random.default_rng(7)
    base = job.snapshot
    for _ in range(draws):
        vehicles = []
        for v in base.vehicles:
            offset = float(rng.uniform(0.0, 7.5))
            d = v.d.copy()
            d[0] = 8.0 - offset
            vehicles.append(type(v)(v.id, v.path, offset, d, v.v_min, v.v_max))
        snapshot = type(base)(base.roadmap, base.sector, tuple(vehicles), base.source)
        result = solve_snapshot(snapshot, job.pre.css)
        best = brute_force_best(snapshot, job.pre.css)
        report = result.model_extra["report"]
        if report.get("free_flow"):
            assert result.status == "optimal"
            assert result.agv_time == pytest.approx(report["free_flow_agv_time"], rel=1e-12)
            assert result.agv_time <= best * (1 + 1e-7)
            assert verify_result(snapshot, result).passed
        elif np.isfinite(best):
            assert result.status == "optimal"
            assert result.agv_time == pytest.approx(best, rel=1e-7)
            assert verify_result(snapshot, result).passed
        else:
            assert result.status == "infeasible"


# --- infeasible snapshots ------------------------------------------------------------------


def test_conflict_at_time_zero(load_job):
    """On the paper's pair model, east on e3 and north on n2 are both inside one zone."""
    job = load_job("crossing-4way", "already-in-conflict")
    zones = build_zones(job.snapshot, job.pre.css, "pair")
    _, conflicts = forced_orders(zones)
    assert len(conflicts) == 1
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
    assert result.status == "infeasible"
    assert "already in conflict at time 0" in result.reason
    assert sorted(result.at_fault.vehicles) == ["east", "north"]
    assert result.at_fault.zones == ["z1"]
    assert result.vehicles == []


def test_an_agv_may_yield_by_slowing_on_the_segment_it_stands_on(load_job):
    """east (on e3, 2 m before north's lane) and north (on n2, 1.5 m before east's) start
    2.5 delta apart: east at v_min on e3 lets north pass (closest approach 1.78 delta).

    The order search's bound of a time inside a segment through its start at top speed
    cannot see that slowing down on the first segment delays the AGV there; that search
    alone once proved this snapshot infeasible. The relaxation has a schedule, so the
    exact-times program decides, and finds one."""
    job = load_job("crossing-4way", "already-in-conflict")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.status in ("optimal", "feasible"), result.reason
    assert verify_result(job.snapshot, result).passed


def test_speed_bounds_make_it_infeasible(load_job):
    # too-slow-close: east 1 m further on than in too-slow-to-clear, so that it is in
    # south's way at top speed too (too-slow-to-clear is free flow: south passes first).
    job = load_job("crossing-4way", "too-slow-close")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
    assert result.status == "infeasible"
    report = result.model_extra["report"]
    assert report["infeasibility_proven"] is True
    (constraint,) = report["conflicting_constraints"]
    # east (v_max 0.3) has 1.5 m of e2 and 2 m of e3 ahead: 35/3 s at the earliest to leave;
    # south (v_min 1.0) is 0.5 m from s3, so it enters by 0.5 s at the latest.
    assert constraint["first"] == "east" and constraint["forced"] is True
    assert constraint["earliest_exit_of_first"] == pytest.approx(35 / 3)
    assert constraint["latest_enter_of_second"] == pytest.approx(0.5)
    assert sorted(result.at_fault.vehicles) == ["east", "south"]
    # The diagnosis: south must not reach s3 before 35/3 s, so v_min <= 0.5 / (35/3) m/s.
    diagnosis = report["diagnosis"]
    assert diagnosis["proven"] is True
    assert sorted(diagnosis["vehicles"]) == ["east", "south"]
    (fix,) = [f for f in diagnosis["fixes"] if f.get("vehicle") == "south"]
    assert 1.5 / 35 * (1 - 1e-3) <= fix["v_min"] <= 1.5 / 35
    assert {"option": "allow_wait", "change": "set", "value": True}.items() <= next(
        f for f in diagnosis["fixes"] if f.get("option") == "allow_wait"
    ).items()
    assert "--" not in result.reason  # options are named by the command line, not here
    assert "south with v_min at most 0.0428 m/s" in result.reason


def test_speed_bounds_make_it_infeasible_on_the_default_model_too(load_job):
    """east can neither clear south's lane in time nor keep off it until south has passed;
    waiting (east stands until south is through) is the way out."""
    job = load_job("crossing-4way", "too-slow-close")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.status == "infeasible"
    assert result.model_extra["report"]["infeasibility_proven"] is True
    assert sorted(result.at_fault.vehicles) == ["east", "south"]
    waiting = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(allow_wait=True))
    assert waiting.status == "optimal"
    assert verify_result(job.snapshot, waiting).passed
    job = load_job("crossing-4way", "too-slow-to-clear")
    free = solve_snapshot(job.snapshot, job.pre.css)
    assert free.status == "optimal" and free.model_extra["report"]["free_flow"] is True


def test_windows_never_overlap_in_a_schedule_of_the_model(load_job):
    for sample, snap in [
        ("crossing-4way", "four-cyclic"),
        ("tjunction", "three-movements"),
        ("merge", "three"),
    ]:
        job = load_job(sample, snap)
        result = solve_snapshot(job.snapshot, job.pre.css)
        # geometry conflicts' windows may overlap (the two are at different ends of one):
        # in every rectangle the second comes after the first has left
        assert geometry_margins(job.snapshot, job.pre.css, result) >= -1e-6
        # A schedule of the pair model keeps its whole-segment windows apart ...
        options = SolveOptions(zone_model="pair", free_flow_first=False)
        pair = solve_snapshot(job.snapshot, job.pre.css, options)
        assert pair.conflicts
        for c in pair.conflicts:
            second = next(v for v in c.vehicles if v != c.first)
            assert c.windows[c.first][1] <= c.windows[second][0] + 1e-9
            assert c.slack >= -1e-9
        # ... free flow, safe by the exact distances, need not: its conflicts say by how much
        free = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
        assert free.model_extra["report"]["free_flow"] is True
        assert len(free.conflicts) == len(pair.conflicts)
        for c in free.conflicts:
            second = next(v for v in c.vehicles if v != c.first)
            gap = c.windows[second][0] - c.windows[c.first][1]
            assert c.slack == pytest.approx(gap, abs=1e-9)


def test_boundary_times_are_cumulative(load_job):
    job = load_job("crossing-4way", "two-crossing")
    phi = np.concatenate([1.0 / v.v_max for v in job.snapshot.vehicles])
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
    from agvcoord.geometry.precompute import precompute
    from agvcoord.model.document import Document
    from agvcoord.model.roadmap import load_roadmap
    from agvcoord.model.snapshot import SnapshotFile, build_snapshot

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


# At top speed v1 is long past B2 when v2 comes down b2, so every method but the paper's
# answers free flow; with a1 limited to 0.3 m/s, v2 would meet v1 there, so it must wait on b1
# until v1 has left a1 at 4 / 0.3 s. The paper's own program does not take free flow and
# does not find the slow variant (SLSQP from the all-fastest start), so it keeps the first.
SLOW_SWAP_ROADMAP = {
    **SWAP_ROADMAP,
    "segments": [{**SWAP_ROADMAP["segments"][0], "v_max": 0.3}, *SWAP_ROADMAP["segments"][1:]],
}


@pytest.mark.parametrize("method", ["auto", "exact", "milp", "heuristic", "paper"])
@pytest.mark.parametrize("zones", ["pair", "segment"])
def test_forced_orders_of_equal_times_have_a_schedule(method, zones):
    roadmap = SWAP_ROADMAP if method == "paper" else SLOW_SWAP_ROADMAP
    snapshot, pre = snapshot_on(roadmap, SWAP_VEHICLES)
    options = SolveOptions(method=method, zone_model=zones, diagnose=False)
    result = solve_snapshot(snapshot, pre.css, options)
    assert result.status in ("optimal", "feasible"), result.reason
    assert "free_flow" not in result.model_extra["report"]
    assert verify_result(snapshot, result).passed
    # v2 must not leave b1 before v1 leaves a1 (at 4 / v_max of a1), nor v1 leave a1 after
    # v2 left b1: both at that instant, then each at top speed on its second segment.
    a1 = 4 / (1.5 if method == "paper" else 0.3)
    b2 = float(np.hypot(3.0, 2.5))
    assert result.agv_time == pytest.approx(2 * a1 + 4 / 1.5 + b2 / 1.5, abs=1e-3)
    v1, v2 = schedule_of(result, "v1"), schedule_of(result, "v2")
    assert v1.segments[0].exit == pytest.approx(v2.segments[0].exit, abs=1e-6)


@pytest.mark.parametrize("zones", ["pair", "segment"])
def test_forced_orders_of_equal_times_with_a_margin_are_infeasible(zones):
    snapshot, pre = snapshot_on(SLOW_SWAP_ROADMAP, SWAP_VEHICLES)
    options = SolveOptions(time_margin=0.1, zone_model=zones, diagnose=False)
    result = solve_snapshot(snapshot, pre.css, options)
    assert result.status == "infeasible"
    assert result.model_extra["report"]["infeasibility_proven"] is True
    assert "cycle" in result.reason


def test_the_default_model_lets_v1_pass_b2_before_v2_comes_down():
    """Neither AGV stands within delta of the other's path, so there is no cycle: v1 passes
    B2 first and v2 slows a little, margin or not."""
    snapshot, pre = snapshot_on(SLOW_SWAP_ROADMAP, SWAP_VEHICLES)
    for time_margin in (0.0, 0.1):
        result = solve_snapshot(
            snapshot, pre.css, SolveOptions(time_margin=time_margin, diagnose=False)
        )
        assert result.status == "optimal"
        assert verify_result(snapshot, result).passed
        report = result.model_extra["report"]
        assert report["free_flow_agv_time"] < result.agv_time < 2 * 4 / 0.3 + (4 + 3.9) / 1.5


def test_precedence_cycles_are_contradictions_only_when_longer_than_zero():
    from agvcoord.solve.precedence import PrecedenceGraph

    # two AGVs of two segments each; nodes 0..2 are AGV 0's boundaries, 3..5 AGV 1's
    graph = PrecedenceGraph([2, 2])
    graph.add(graph.node(0, 1), graph.node(1, 1))
    assert not graph.closes_cycle(graph.node(1, 1), graph.node(0, 1))  # t0(1) == t1(1)
    assert graph.closes_cycle(graph.node(1, 2), graph.node(0, 1))  # through a travel arc
    assert graph.closes_cycle(graph.node(1, 1), graph.node(0, 0))  # t0(0) < t0(1)
    strict = PrecedenceGraph([2, 2], time_margin=0.5)
    strict.add(strict.node(0, 1), strict.node(1, 1))
    assert strict.closes_cycle(strict.node(1, 1), strict.node(0, 1))
