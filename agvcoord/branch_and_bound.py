"""An exact order search of our own: branch and bound over the linear programs.

A node fixes the orders of some zones and solves the program without the others: a
relaxation whose value bounds every schedule below it. Where the relaxed schedule already
keeps the windows of every open zone apart, it is a valid schedule; otherwise the most
overlapping zone is branched on, both ways, skipping a way that closes a precedence cycle.
Best-first, so that when the node or time limit stops it the smallest open value is a bound.
It needs no MILP solver and serves as an independent check of :mod:`agvcoord.milp`.
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np

from agvcoord.ordering import Orders, SearchOutcome, is_acyclic
from agvcoord.problem import Variables, build_problem, solve_problem
from agvcoord.snapshot import Snapshot
from agvcoord.zones import Zone, window

#: Windows closer than this are taken as touching, not overlapping [s].
OVERLAP_TOL = 1e-9


def solve_branch_and_bound(
    snapshot: Snapshot,
    zones: list[Zone],
    forced: Orders,
    variables: Variables,
    objective: str = "agv-time",
    margin: float = 0.0,
    time_limit: float = 10.0,
    node_limit: int = 20000,
    incumbent: Orders | None = None,
) -> SearchOutcome:
    """Best orders of all zones (``forced`` ones fixed); ``incumbent`` seeds the bound."""
    start = time.perf_counter()
    deadline = start + time_limit
    counter = itertools.count()
    heap: list[tuple[float, int, Orders, int]] = []
    best_value, best_orders = np.inf, None
    nodes = 0

    def solve(orders: Orders):
        nonlocal nodes
        nodes += 1
        return solve_problem(build_problem(snapshot, zones, orders, objective, margin, variables))

    def prune(value: float) -> bool:
        return value >= best_value - 1e-9 * max(1.0, abs(best_value))

    if incumbent is not None:
        sol = solve(incumbent)
        if sol.status == "optimal":
            best_value, best_orders = sol.value, dict(incumbent)

    def evaluate(orders: Orders) -> None:
        nonlocal best_value, best_orders
        sol = solve(orders)
        if sol.status != "optimal" or sol.x is None or prune(sol.value):
            return
        times = variables.times(sol.x)
        worst, pick = -np.inf, -1
        open_zones = [z for z in zones if z.index not in orders]
        for z in open_zones:
            sa, ea = window(z, z.a, times)
            sb, eb = window(z, z.b, times)
            overlap = min(ea, eb) - max(sa, sb) + margin
            if overlap > OVERLAP_TOL and overlap > worst:
                worst, pick = overlap, z.index
        if pick < 0:
            full = dict(orders)
            for z in open_zones:
                full[z.index] = z.a if window(z, z.a, times)[0] <= window(z, z.b, times)[0] else z.b
            best_value, best_orders = sol.value, full
            return
        heapq.heappush(heap, (sol.value, next(counter), orders, pick))

    evaluate(dict(forced))
    while heap:
        value, _, orders, pick = heapq.heappop(heap)
        if prune(value):
            continue
        if nodes >= node_limit or time.perf_counter() > deadline:
            bound = min(value, best_value)
            status = "feasible" if best_orders is not None else "unknown"
            return SearchOutcome(
                "bnb",
                status,
                best_orders,
                best_value,
                bound,
                time.perf_counter() - start,
                nodes,
                "stopped by its node or time limit",
            )
        zone = zones[pick]
        for first in (zone.a, zone.b):
            child = {**orders, pick: first}
            if is_acyclic(snapshot, zones, child):
                evaluate(child)
    seconds = time.perf_counter() - start
    if best_orders is None:
        return SearchOutcome("bnb", "infeasible", None, np.inf, np.inf, seconds, nodes)
    return SearchOutcome("bnb", "optimal", best_orders, best_value, best_value, seconds, nodes)
