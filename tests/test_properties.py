"""Properties on random roadmaps and snapshots: every answer verified, exact never beaten.

A random case is a junction of random lanes (straight or bent, random directions, all passing
near the centre so that they cross) and random AGVs converging on it. For every case and
every method: a schedule passes `verify`, or the answer is `infeasible` with a reason;
`exact` (and `milp`) is never worse than another optimization method and finds a schedule
wherever one does; the same input gives the same answer. Where there are few zones, every
claim of a proof is checked against all orders by HiGHS, with none of the order code: an
``optimal`` value is the least over them, and ``infeasibility_proven`` means that none has a
schedule.

AGVs are placed before the intersection area, or (a third of the cases) anywhere up to its
end, so that some already stand inside conflict zones; and swaps, two AGVs each starting
inside its zone with the other's path (the placements that found a false proof of
infeasibility, issue 13).

CI runs a few hundred cases. The long campaign: `AGVCOORD_CAMPAIGN=10000 python -m pytest
tests/test_properties.py -k campaign -s` checks 10,000 snapshots (random cases in which the
AGVs cannot be placed are drawn again) and prints the counts.
"""

from __future__ import annotations

import os
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agvcoord.coordination import SolveOptions, solve_snapshot
from agvcoord.documents import Document
from agvcoord.errors import AgvcoordError
from agvcoord.precompute import precompute
from agvcoord.problem import build_problem
from agvcoord.roadmap import load_roadmap
from agvcoord.scenarios import random_snapshot
from agvcoord.snapshot import Snapshot, SnapshotFile, build_snapshot
from agvcoord.verification import verify_result
from agvcoord.zones import build_zones

METHODS = ("exact", "milp", "heuristic", "paper", "negotiated")


def random_junction(rng: np.random.Generator, n_lanes: int, bent: bool) -> dict:
    nodes, segments = [], []
    for lane in range(n_lanes):
        angle = rng.uniform(0, np.pi)
        offset = rng.uniform(-2.5, 2.5)
        direction = np.array([np.cos(angle), np.sin(angle)])
        normal = np.array([-direction[1], direction[0]])
        sign = 1 if rng.random() < 0.5 else -1
        stations = np.linspace(-14, 14, int(rng.integers(5, 9)))
        pts = [sign * s * direction + offset * normal for s in stations]
        for k, p in enumerate(pts):
            nodes.append(
                {"id": f"L{lane}N{k}", "x": round(float(p[0]), 4), "y": round(float(p[1]), 4)}
            )
        for k in range(len(pts) - 1):
            seg = {"id": f"L{lane}s{k}", "from": f"L{lane}N{k}", "to": f"L{lane}N{k + 1}"}
            if bent and rng.random() < 0.4:
                mid = (pts[k] + pts[k + 1]) / 2 + rng.uniform(-0.8, 0.8) * normal
                seg["via"] = [[round(float(mid[0]), 4), round(float(mid[1]), 4)]]
            segments.append(seg)
    return {
        "name": "random",
        "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
        "nodes": nodes,
        "segments": segments,
    }


#: Up to this many zones, every proof is checked against all 2**zones orders.
BRUTE_FORCE_ZONES = 8


def least_over_all_orders(snapshot: Snapshot, css: dict, zones: str) -> float:
    """The least AGV-Time over every order of every zone, each a linear program for HiGHS.

    Nothing of the order search takes part: orders that close a cycle are simply infeasible
    programs. Infinity when no order has a schedule.
    """
    from scipy.optimize import linprog

    built = build_zones(snapshot, css, zones)
    best = np.inf
    for bits in range(2 ** len(built)):
        orders = {z.index: (z.a if bits >> k & 1 else z.b) for k, z in enumerate(built)}
        lp = build_problem(snapshot, built, orders)
        bounds = np.column_stack((lp.lb, lp.ub))
        if lp.G.shape[0] == 0:
            return float(lp.c @ lp.lb)
        res = linprog(lp.c, A_ub=lp.G, b_ub=lp.h, bounds=bounds, method="highs")
        if res.status == 0:
            best = min(best, float(res.fun))
        else:
            assert res.status == 2, res.message  # infeasible, nothing else
    return best


def check_proofs(snapshot: Snapshot, css: dict, zones: str, results: dict, tally: Counter) -> None:
    """Every ``optimal`` and every proven ``infeasible`` against all orders by HiGHS."""
    if len(build_zones(snapshot, css, zones)) > BRUTE_FORCE_ZONES:
        return
    least = least_over_all_orders(snapshot, css, zones)
    tally["proofs checked"] += 1
    for method, result in results.items():
        if result.status == "optimal":
            assert result.agv_time == pytest.approx(least, rel=1e-6), method
        elif result.status == "infeasible" and result.model_extra["report"].get(
            "infeasibility_proven"
        ):
            assert least == np.inf, (method, result.reason, least)


def swap_case(rng: np.random.Generator) -> dict:
    """Two lanes that each start beside the other's end: lane A straight along x, lane B
    from beside A's far end over an arc back to beside A's start."""
    lengths = rng.uniform(2.0, 5.0, int(rng.integers(2, 4)))
    xs = np.concatenate(([0.0], np.cumsum(lengths)))
    side = 1 if rng.random() < 0.5 else -1
    near = lambda: side * float(rng.uniform(0.1, 0.95))  # noqa: E731
    b_start = (float(rng.uniform(xs[-2], xs[-1] - 0.3)), near())
    b_end = (float(rng.uniform(xs[0] + 0.3, xs[1])), near())
    apexes = [
        (float(x), side * float(rng.uniform(1.8, 4.0)))
        for x in np.sort(rng.uniform(b_end[0], b_start[0], int(rng.integers(1, 3))))[::-1]
    ]
    nodes = [{"id": f"A{k}", "x": round(float(x), 4), "y": 0.0} for k, x in enumerate(xs)]
    b_points = [b_start, *apexes, b_end]
    nodes += [
        {"id": f"B{k}", "x": round(x, 4), "y": round(y, 4)} for k, (x, y) in enumerate(b_points)
    ]
    segments = [{"id": f"a{k}", "from": f"A{k}", "to": f"A{k + 1}"} for k in range(len(xs) - 1)]
    segments += [
        {"id": f"b{k}", "from": f"B{k}", "to": f"B{k + 1}"} for k in range(len(b_points) - 1)
    ]
    return {
        "name": "swap",
        "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
        "nodes": nodes,
        "segments": segments,
    }


def check_swap(seed: int, zones: str, tally: Counter) -> None:
    rng = np.random.default_rng(seed)
    try:
        roadmap = load_roadmap(Document(swap_case(rng), "<swap>"))
    except AgvcoordError:
        tally["roadmap rejected"] += 1
        return
    pre = precompute(roadmap)
    a = sorted((s for s in roadmap.segments if s.startswith("a")), key=lambda s: int(s[1:]))
    b = sorted((s for s in roadmap.segments if s.startswith("b")), key=lambda s: int(s[1:]))
    start_a = int(rng.integers(len(a) - 1))
    vehicles = [{"id": "v1", "path": a[start_a:]}, {"id": "v2", "path": b}]
    for v in vehicles:
        v["offset"] = round(float(rng.uniform(0, 0.9)) * roadmap.segments[v["path"][0]].length, 6)
    if vehicles[1]["path"][0] in pre.css[vehicles[0]["path"][0]]:
        tally["no snapshot"] += 1
        return
    spec = SnapshotFile.model_validate({"roadmap": "<swap>", "vehicles": vehicles})
    snapshot = build_snapshot(
        spec, Document(spec.model_dump(), "<swap>"), roadmap, {s.id for s in pre.sectors}
    )
    check_snapshot(snapshot, pre, zones, seed, tally)


def check_case(
    seed: int,
    n_lanes: int,
    n_agvs: int,
    bent: bool,
    zones: str,
    tally: Counter,
    start_inside: bool = False,
) -> None:
    rng = np.random.default_rng(seed)
    try:
        roadmap = load_roadmap(Document(random_junction(rng, n_lanes, bent), "<random>"))
    except AgvcoordError:
        tally["roadmap rejected"] += 1  # e.g. two nodes of different lanes coincide
        return
    pre = precompute(roadmap)
    try:
        snapshot = random_snapshot(
            roadmap, pre, n_agvs, rng, max_tries=20, start_inside=start_inside
        )
    except AgvcoordError:
        tally["no snapshot"] += 1
        return
    check_snapshot(snapshot, pre, zones, seed, tally)


def check_snapshot(snapshot: Snapshot, pre, zones: str, seed: int, tally: Counter) -> None:
    results = {}
    for method in METHODS:
        options = SolveOptions(method=method, zones=zones, diagnose=False, time_limit=5.0)
        result = solve_snapshot(snapshot, pre.css, options)
        results[method] = result
        tally[f"{method} {result.status}"] += 1
        if result.status == "infeasible":
            assert result.reason, method
        else:
            check = verify_result(snapshot, result)
            assert check.passed, (method, check.problems)
            # nobody is faster than alone at top speed
            free_flow = result.model_extra["report"]["free_flow_agv_time"]
            assert result.agv_time >= free_flow * (1 - 1e-9), method
    exact = results["exact"]
    for method in ("milp", "heuristic", "paper"):
        other = results[method]
        if other.status != "infeasible":
            assert exact.status != "infeasible", (
                f"{method} found a schedule that exact missed (seed {seed})"
            )
            assert exact.agv_time <= other.agv_time * (1 + 1e-6) + 1e-9, (method, seed)
    milp = results["milp"]
    if exact.status == "optimal" and milp.status == "infeasible":
        # HiGHS may stop on a solve error; that is allowed only when milp says so honestly.
        assert milp.model_extra["report"]["infeasibility_proven"] is False, seed
        tally["milp solver error"] += 1
    elif exact.status == "optimal":
        assert milp.status == "optimal"
        assert milp.agv_time == pytest.approx(exact.agv_time, rel=1e-6)
    again = solve_snapshot(
        snapshot, pre.css, SolveOptions(method="exact", zones=zones, diagnose=False)
    )
    assert again.status == exact.status and again.agv_time == exact.agv_time
    assert [c.first for c in again.conflicts] == [c.first for c in exact.conflicts]
    check_proofs(snapshot, pre.css, zones, results, tally)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10**6),
    n_lanes=st.integers(2, 4),
    n_agvs=st.integers(2, 5),
    bent=st.booleans(),
    zones=st.sampled_from(["pair", "segment"]),
)
def test_random_cases(seed: int, n_lanes: int, n_agvs: int, bent: bool, zones: str) -> None:
    check_case(seed, n_lanes, n_agvs, bent, zones, Counter(), start_inside=seed % 3 == 0)


def test_swaps_are_never_proven_infeasible_falsely() -> None:
    tally: Counter = Counter()
    for seed in range(150):
        check_swap(seed, "pair" if seed % 2 else "segment", tally)
    # the seeds hold both kinds of answer, and the check ran on most of them
    assert tally["exact optimal"] >= 30 and tally["proofs checked"] >= 100, tally


def test_a_few_hundred_seeded_cases() -> None:
    tally: Counter = Counter()
    for seed in range(200):
        check_case(
            seed,
            2 + seed % 3,
            2 + seed % 4,
            seed % 2 == 0,
            "pair" if seed % 3 else "segment",
            tally,
            start_inside=seed % 3 == 1,
        )
    assert tally["exact optimal"] + tally["exact infeasible"] >= 100
    assert tally["proofs checked"] >= 100, tally


@pytest.mark.skipif(
    "AGVCOORD_CAMPAIGN" not in os.environ, reason="set AGVCOORD_CAMPAIGN=N for the long campaign"
)
def test_campaign() -> None:
    """Draw random cases until N snapshots have been solved by every method and checked."""
    n = int(os.environ["AGVCOORD_CAMPAIGN"])
    tally: Counter = Counter()
    seed = 0
    while tally["exact optimal"] + tally["exact infeasible"] < n:
        check_case(
            10**6 + seed,
            2 + seed % 4,
            2 + seed % 6,
            seed % 2 == 0,
            "pair" if seed % 3 else "segment",
            tally,
            start_inside=seed % 3 == 1,
        )
        if seed % 4 == 0:
            check_swap(10**6 + seed, "pair" if seed % 8 else "segment", tally)
        seed += 1
    print(f"\ncampaign: {n} snapshots checked, from {seed} random cases:")
    for key, count in sorted(tally.items()):
        print(f"  {key}: {count}")
