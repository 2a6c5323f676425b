"""A fast order search: good cycle-free starting orders, then local improvement.

Starting points are the repaired first-come order and priority orders (everyone yields to
the AGVs that reach their first zone earlier). Each is scored by the linear program with its
order constraints softened (:func:`agvcoord.problem.elastic`), so that an infeasible choice
still says how far it is from feasible. Then single zones are flipped, first improvement
accepted, until a whole pass changes nothing or the time is up. Nothing is proven here: the
result is ``feasible`` at best, unless no zone's order was free to choose.
"""

from __future__ import annotations

import time

import numpy as np

from agvcoord.ordering import (
    Orders,
    SearchOutcome,
    creates_cycle,
    fcfs_orders,
    forced_orders,
    free_flow_times,
    is_acyclic,
    precedence_graph,
    repair_orders,
)
from agvcoord.problem import Variables, build_problem, elastic, solve_problem
from agvcoord.snapshot import Snapshot
from agvcoord.zones import Zone

#: Cost of one second of violated order constraint, in seconds of objective.
PENALTY = 1e4
#: Total slack below which a choice of orders counts as feasible [s].
FEASIBLE_SLACK = 1e-7


def priority_orders(snapshot: Snapshot, zones: list[Zone], forced: Orders) -> Orders | None:
    """Everyone yields to the AGVs that reach their first zone earlier at top speed."""
    times = free_flow_times(snapshot)
    first_zone = [np.inf] * len(snapshot.vehicles)
    for z in zones:
        for v in (z.a, z.b):
            first_zone[v] = min(first_zone[v], float(times[v][z.enter_boundary(v)]))
    rank = {
        v: r
        for r, v in enumerate(
            sorted(range(len(snapshot.vehicles)), key=lambda v: (first_zone[v], v))
        )
    }
    preferred = {z.index: (z.a if rank[z.a] < rank[z.b] else z.b) for z in zones}
    preferred.update(forced)
    return repair_orders(snapshot, zones, preferred)


def solve_heuristic(
    snapshot: Snapshot,
    zones: list[Zone],
    variables: Variables,
    objective: str = "agv-time",
    margin: float = 0.0,
    time_limit: float = 10.0,
) -> SearchOutcome:
    """Search orders by local improvement from the best of a few starting points."""
    start = time.perf_counter()
    deadline = start + time_limit
    forced, conflicts = forced_orders(zones)
    solves = 0

    def score(orders: Orders) -> tuple[float, float]:
        """(total slack, objective) of the softened program for these orders."""
        nonlocal solves
        lp = build_problem(snapshot, zones, orders, objective, margin, variables)
        soft = elastic(lp, PENALTY)
        sol = solve_problem(soft)
        solves += 1
        if sol.x is None:  # cannot happen for an elastic program, but never trust it
            return np.inf, np.inf
        slack = float(np.sum(sol.x[len(lp.c) :]))
        return slack, float(lp.c @ sol.x[: len(lp.c)])

    if conflicts:
        return SearchOutcome(
            "heuristic", "unknown", None, np.inf, -np.inf, time.perf_counter() - start
        )
    candidates = [
        repair_orders(snapshot, zones, fcfs_orders(snapshot, zones)),
        priority_orders(snapshot, zones, forced),
    ]
    best: Orders | None = None
    best_key = (np.inf, np.inf)
    for cand in candidates:
        if cand is None or (best is not None and cand == best):
            continue
        key = score(cand)
        if _better(key, best_key):
            best, best_key = cand, key
    passes = 0
    free = [z for z in zones if z.index not in forced]
    improved = best is not None
    while improved and time.perf_counter() < deadline:
        improved = False
        passes += 1
        for z in free:
            if time.perf_counter() >= deadline:
                break
            assert best is not None
            current = best[z.index]
            trial = {**best, z.index: z.other(current)}
            graph = precedence_graph(
                snapshot, zones, {k: v for k, v in best.items() if k != z.index}
            )
            if creates_cycle(graph, z, trial[z.index]):
                continue
            key = score(trial)
            if _better(key, best_key):
                best, best_key, improved = trial, key, True
    seconds = time.perf_counter() - start
    detail = f"{passes} improvement passes"
    if best is None or best_key[0] > FEASIBLE_SLACK or not is_acyclic(snapshot, zones, best):
        return SearchOutcome("heuristic", "unknown", None, np.inf, -np.inf, seconds, solves, detail)
    # With no order left to choose, the one linear program is the whole problem.
    status = "optimal" if not free else "feasible"
    bound = best_key[1] if not free else -np.inf
    return SearchOutcome("heuristic", status, best, best_key[1], bound, seconds, solves, detail)


def _better(new: tuple[float, float], old: tuple[float, float]) -> bool:
    """Less violation first; then a lower objective by more than round-off."""
    if new[0] < old[0] - FEASIBLE_SLACK:
        return True
    if new[0] > old[0] + FEASIBLE_SLACK:
        return False
    return new[1] < old[1] - 1e-9 * max(1.0, abs(old[1]))
