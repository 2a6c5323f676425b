"""Properties on random roadmaps and snapshots: every answer verified, exact never beaten.

A random case is a junction of random lanes (straight or bent, random directions, all passing
near the centre so that they cross) and random AGVs converging on it. For every case and
every method: a schedule passes `verify`, or the answer is `infeasible` with a reason;
`exact` (and `milp`) is never worse than another optimization method and finds a schedule
wherever one does; the same input gives the same answer.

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
from agvcoord.roadmap import load_roadmap
from agvcoord.scenarios import random_snapshot
from agvcoord.verification import verify_result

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


def check_case(
    seed: int, n_lanes: int, n_agvs: int, bent: bool, zones: str, tally: Counter
) -> None:
    rng = np.random.default_rng(seed)
    try:
        roadmap = load_roadmap(Document(random_junction(rng, n_lanes, bent), "<random>"))
    except AgvcoordError:
        tally["roadmap rejected"] += 1  # e.g. two nodes of different lanes coincide
        return
    pre = precompute(roadmap)
    try:
        snapshot = random_snapshot(roadmap, pre, n_agvs, rng, max_tries=20)
    except AgvcoordError:
        tally["no snapshot"] += 1
        return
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


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10**6),
    n_lanes=st.integers(2, 4),
    n_agvs=st.integers(2, 5),
    bent=st.booleans(),
    zones=st.sampled_from(["pair", "segment"]),
)
def test_random_cases(seed: int, n_lanes: int, n_agvs: int, bent: bool, zones: str) -> None:
    check_case(seed, n_lanes, n_agvs, bent, zones, Counter())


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
        )
    assert tally["exact optimal"] + tally["exact infeasible"] >= 100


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
        )
        seed += 1
    print(f"\ncampaign: {n} snapshots checked, from {seed} random cases:")
    for key, count in sorted(tally.items()):
        print(f"  {key}: {count}")
