"""The ``geometry`` model's search with exact times (:mod:`agvcoord.solve.exact_times`)
against HiGHS's mixed-integer program of the same model, and its pieces."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES

from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.exact_times import binding_rows
from agvcoord.solve.verification import verify_result


def test_binding_rows_keeps_one_of_each_row_no_other_implies():
    rng = np.random.default_rng(3)
    n = 400
    group = rng.integers(0, 3, n)
    n1 = rng.integers(0, 2, n)
    n2 = rng.integers(5, 7, n)
    # a coarse grid, so that ties and exact duplicates occur
    l1 = rng.integers(0, 6, n) / 5
    l2 = rng.integers(0, 6, n) / 5
    kept = set(binding_rows(group, n1, l1, n2, l2).tolist())

    def implies(s: int, r: int) -> bool:
        same = (group[s], n1[s], n2[s]) == (group[r], n1[r], n2[r])
        return bool(same and l1[s] >= l1[r] and l2[s] <= l2[r])

    for r in range(n):
        if r in kept:
            # nothing else kept implies it, not even a duplicate
            assert not any(implies(s, r) for s in kept if s != r), r
        else:
            assert any(implies(s, r) for s in kept), r
    assert binding_rows(*(np.zeros(0),) * 5).size == 0


def _fallbacks(count: int, agvs: int = 8):
    """Snapshots of the stream benchmark's kind whose restriction and relaxation optima do not
    meet, so that the search with exact times decides (seeded; the first ``count``)."""
    from agvcoord.geometry.precompute import precompute
    from agvcoord.io.files import read_roadmap
    from agvcoord.sim.scenarios import random_snapshot

    roadmap = read_roadmap(SAMPLES / "plain-crossing" / "roadmap.yaml")
    pre = precompute(roadmap)
    rng = np.random.default_rng(1)
    found = []
    for _ in range(60):
        snapshot = random_snapshot(roadmap, pre, agvs, rng)
        result = solve_snapshot(snapshot, pre.css, SolveOptions(method="exact", diagnose=False))
        searches = result.model_extra["solver"]["searches"]
        if any(s.get("detail", "").startswith("exact times:") for s in searches):
            found.append((snapshot, pre.css, result))
            if len(found) == count:
                break
    assert len(found) == count, "the benchmark's snapshots no longer need the exact times"
    return found


def test_exact_times_search_proves_what_highs_proves():
    """Where the two bounds do not meet, the branch and bound with exact times and HiGHS's
    mixed-integer program of the model (``milp``: it shares no order code) find the same
    optimum, and the schedule passes the independent verification."""
    for snapshot, css, exact in _fallbacks(3):
        milp = solve_snapshot(snapshot, css, SolveOptions(method="milp", diagnose=False))
        assert exact.status == milp.status == "optimal"
        # HiGHS keeps its rows to its tolerances (big-M rows): never better by more
        assert exact.agv_time == pytest.approx(milp.agv_time, rel=1e-6)
        assert verify_result(snapshot, exact).passed
        searches = exact.model_extra["solver"]["searches"]
        assert searches[-1]["status"] == "optimal"
        assert searches[-1]["bound"] == pytest.approx(exact.agv_time, rel=1e-9)
        # below the restriction's optimum the schedule is the search's own, else the
        # restriction's orders smoothed
        schedule = exact.model_extra["solver"]["schedule"]
        if searches[-1]["value"] < searches[0]["value"] * (1 - 1e-9):
            assert schedule.startswith("the search with exact times")
        else:
            assert "smoothed among the optima" in schedule


def test_exact_times_search_stopped_by_its_node_limit_is_honest():
    ((snapshot, css, best),) = _fallbacks(1)
    options = SolveOptions(method="exact", node_limit=2, diagnose=False)
    result = solve_snapshot(snapshot, css, options)
    assert result.status == "feasible"
    assert verify_result(snapshot, result).passed
    assert result.agv_time >= best.agv_time * (1 - 1e-9)
    # the bound it reports is one: below the optimum the full search proves
    assert result.model_extra["report"]["bound"] <= best.agv_time * (1 + 1e-9)
    last = result.model_extra["solver"]["searches"][-1]
    assert last["detail"].startswith("exact times:") and "stopped" in last["detail"]
