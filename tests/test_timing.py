"""Longest paths over difference constraints give the linear program's optimum exactly."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES
from lp_oracle import solve_lp

from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.objective import objective_value
from agvcoord.solve.ordering import fcfs_orders, repair_orders
from agvcoord.solve.problem import build_problem, build_variables, waitable_positions
from agvcoord.solve.timing import ConstraintGraph
from agvcoord.solve.zones import build_zones


@pytest.fixture(scope="module")
def crossing_turns():
    roadmap = read_roadmap(SAMPLES / "crossing-turns" / "roadmap.yaml")
    return roadmap, precompute(roadmap)


@pytest.mark.parametrize("seed", range(6))
def test_least_solution_equals_the_lp_optimum(crossing_turns, seed):
    roadmap, pre = crossing_turns
    rng = np.random.default_rng(seed)
    checked = 0
    for trial in range(8):
        snapshot = random_snapshot(roadmap, pre, int(rng.integers(2, 7)), rng)
        zones = build_zones(snapshot, pre.css, "segment" if trial % 2 else "pair")
        allow_wait = trial % 3 == 0
        variables = build_variables(snapshot, zones, allow_wait)
        graph = ConstraintGraph.of(
            snapshot, zones, waitable_positions(snapshot, zones) if allow_wait else None
        )
        base = repair_orders(snapshot, zones, fcfs_orders(snapshot, zones))
        if base is None:
            continue
        for _ in range(3):
            orders = {z: (zones[z].other(f) if rng.random() < 0.2 else f) for z, f in base.items()}
            for objective in ("agv-time", "clearing-time"):
                lp = solve_lp(build_problem(snapshot, zones, orders, objective, 0.3, variables))
                t, violation = graph.earliest(orders, 0.3)
                if lp.status == "optimal":
                    assert t is not None and violation == 0.0
                    value = objective_value([s[-1] for s in graph.times(t, snapshot)], objective)
                    assert value == pytest.approx(lp.value, rel=1e-7)
                else:
                    assert t is None and violation > 0
                checked += 1
    assert checked > 0


def test_least_times_respect_every_constraint(crossing_turns):
    roadmap, pre = crossing_turns
    rng = np.random.default_rng(42)
    snapshot = random_snapshot(roadmap, pre, 5, rng)
    zones = build_zones(snapshot, pre.css)
    orders = repair_orders(snapshot, zones, fcfs_orders(snapshot, zones))
    graph = ConstraintGraph.of(snapshot, zones)
    t, _ = graph.earliest(orders, 0.5)
    if t is None:
        pytest.skip("this draw is infeasible")
    times = graph.times(t, snapshot)
    for v, ti in zip(snapshot.vehicles, times, strict=True):
        steps = np.diff(ti)
        assert ti[0] == 0.0
        assert np.all(steps >= v.d / v.v_max - 1e-12) and np.all(steps <= v.d / v.v_min + 1e-12)
    for zi, first in orders.items():
        z = zones[zi]
        second = z.other(first)
        assert (
            times[first][z.exit_boundary(first)] + 0.5
            <= times[second][z.enter_boundary(second)] + 1e-12
        )


@pytest.mark.parametrize("model", ["pair", "segment"])
def test_chain_passes_equal_bellman_ford(crossing_turns, model, monkeypatch):
    """The chain-structured passes and plain Bellman-Ford agree on times and verdicts.

    Random partial orders are mostly infeasible, by late starts and by positive cycles, so
    all three outcomes and the hand-over to Bellman-Ford after ``MAX_ROUNDS`` are covered.
    """
    import dataclasses

    from agvcoord.solve import timing

    roadmap, pre = crossing_turns
    rng = np.random.default_rng(11)
    outcomes = {"feasible": 0, "late": 0, "cycle": 0}
    handed_over = 0
    original = timing._Chains.earliest

    def counting(self, *args, **kwargs):
        nonlocal handed_over
        found = original(self, *args, **kwargs)
        handed_over += found is None
        return found

    monkeypatch.setattr(timing._Chains, "earliest", counting)
    for _ in range(30):
        snapshot = random_snapshot(roadmap, pre, int(rng.integers(2, 12)), rng)
        zones = build_zones(snapshot, pre.css, model)
        fast = ConstraintGraph.of(snapshot, zones)
        assert fast.chains is not None
        slow = dataclasses.replace(fast, chains=None)
        for _trial in range(6):
            orders = {z.index: (z.a if rng.random() < 0.5 else z.b) for z in zones}
            time_margin = float(rng.choice([0.0, 0.5]))
            t1, v1 = fast.earliest(orders, time_margin)
            t2, v2 = slow.earliest(orders, time_margin)
            assert (t1 is None) == (t2 is None)
            if t2 is not None:
                np.testing.assert_allclose(t1, t2, rtol=1e-12, atol=1e-9)
                outcomes["feasible"] += 1
            elif np.isinf(v2):
                assert np.isinf(v1)
                outcomes["cycle"] += 1
            else:
                assert v1 == pytest.approx(v2, rel=1e-9, abs=1e-9)
                outcomes["late"] += 1
    assert outcomes["feasible"] and outcomes["cycle"], outcomes
    if model == "pair":
        assert outcomes["late"], outcomes
    else:
        assert handed_over > 0


def test_the_objective_of_columns_is_the_objective_of_their_completion_times(crossing_turns):
    """objective_vector is objective_value written over a program's columns: the AGV-Time of
    any speeds and waits is ``c @ x``; the clearing time is the least ``z`` above every
    completion time."""
    from agvcoord.solve.objective import objective_vector

    roadmap, pre = crossing_turns
    rng = np.random.default_rng(11)
    snapshot = random_snapshot(roadmap, pre, 4, rng)
    zones = build_zones(snapshot, pre.css, "pair")
    variables = build_variables(snapshot, zones, allow_wait=True)
    assert variables.wait_cols
    for _ in range(5):
        x = rng.uniform(variables.lb, np.minimum(variables.ub, 10.0))
        completions = [t[-1] for t in variables.times(x)]
        c = objective_vector(variables, "agv-time")
        assert c @ x == pytest.approx(objective_value(completions, "agv-time"), rel=1e-12)
        z = objective_value(completions, "clearing-time")
        assert objective_vector(variables, "clearing-time") @ np.append(x, z) == z
        assert z == max(completions)
    with pytest.raises(ValueError, match="agv-time"):
        objective_value(completions, "speed")
