"""A fast order search: good cycle-free starting orders, then local improvement.

Starting points are the repaired first-come order and a priority order (everyone yields to
the AGVs that reach their first zone earlier). Orders are scored without an LP solver: with
the orders fixed the program is a system of difference constraints whose least solution is
optimal (:mod:`agvcoord.solve.timing`), found by longest paths in a fraction of a millisecond; an
infeasible choice is scored by how much earlier than now the AGVs would have had to start.
Then classes of zones whose orders must agree (:func:`agvcoord.solve.ordering.zone_classes`) are
flipped one at a time, first improvement accepted, until a whole pass changes nothing or
the time is up. Nothing is proven here: the result is ``feasible`` at best, unless no order
was free to choose.
"""

from __future__ import annotations

import time

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.objective import objective_value
from agvcoord.solve.ordering import (
    Orders,
    ZoneClasses,
    arrival_rank,
    fcfs_orders,
    forced_orders,
    repair_orders,
    zone_classes,
)
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.problem import Variables, waitable_positions
from agvcoord.solve.search import search, search_result
from agvcoord.solve.state import SolveState
from agvcoord.solve.timing import ConstraintGraph
from agvcoord.solve.zones import Zone


def solve(state: SolveState) -> Result:
    """The heuristic's best orders and their least schedule, verified; nothing proven unless
    no order was free to choose (or free flow was reached)."""
    return search_result(state, search(state, [order_search], proves=False))


def order_search(
    state: SolveState, deadline: Deadline, cutoff: float | None = None
) -> SearchOutcome:
    """:func:`solve_heuristic` on the state's zones, with its constraint graph and classes."""
    o = state.options
    return solve_heuristic(
        state.snapshot,
        state.zones,
        state.variables,
        o.objective,
        o.time_margin,
        o.time_limit,
        deadline=deadline,
        graph=state.graph,
        classes=state.classes,
    )


def priority_orders(
    snapshot: Snapshot, zones: list[Zone], forced: Orders, time_margin: float = 0.0
) -> Orders | None:
    """Everyone yields to the AGVs that reach their first zone earlier at top speed."""
    rank = arrival_rank(snapshot, zones)
    preferred = {z.index: (z.a if rank[z.a] < rank[z.b] else z.b) for z in zones}
    preferred.update(forced)
    return repair_orders(snapshot, zones, preferred, time_margin)


def solve_heuristic(
    snapshot: Snapshot,
    zones: list[Zone],
    variables: Variables,
    objective: str = "agv-time",
    time_margin: float = 0.0,
    time_limit: float = 10.0,
    deadline: Deadline | None = None,
    graph: ConstraintGraph | None = None,
    classes: ZoneClasses | None = None,
) -> SearchOutcome:
    """Search orders by local improvement from the best of a few starting points.

    ``deadline``, when given, replaces ``time_limit`` [s] from now. ``graph`` and
    ``classes`` are the zones' :class:`ConstraintGraph` and :func:`zone_classes`, when the
    caller has them.
    """
    start = time.perf_counter()
    deadline = Deadline.coerce(deadline, time_limit)
    forced, conflicts = forced_orders(zones)
    if classes is None:
        classes = zone_classes(zones, forced)
    if conflicts or classes is None:
        return SearchOutcome(
            "heuristic", "unknown", None, np.inf, -np.inf, time.perf_counter() - start
        )
    if graph is None:
        waitable = waitable_positions(snapshot, zones) if variables.wait_cols else None
        graph = ConstraintGraph.of(snapshot, zones, waitable)
    evaluations = 0

    def score(orders: Orders) -> tuple[float, float]:
        """(how far from feasible, objective) of these orders."""
        nonlocal evaluations
        evaluations += 1
        t, violation = graph.earliest(orders, time_margin)
        if t is None:
            return violation, np.inf
        return 0.0, objective_value((float(s[-1]) for s in graph.times(t, snapshot)), objective)

    members: dict[int, list[Zone]] = {}
    for z in zones:
        members.setdefault(classes.label[z.index], []).append(z)

    def consistent(orders: Orders) -> Orders:
        """Give every zone the order its class's fixed value demands."""
        out = dict(orders)
        for c, fixed in enumerate(classes.fixed):
            if fixed is not None:
                for z in members[c]:
                    out[z.index] = z.a if fixed == 1 else z.b
        return out

    candidates = [
        repair_orders(snapshot, zones, fcfs_orders(snapshot, zones), time_margin),
        priority_orders(snapshot, zones, forced, time_margin),
    ]
    best: Orders | None = None
    best_key = (np.inf, np.inf)
    for cand in candidates:
        if cand is None:
            continue
        cand = consistent(cand)
        key = score(cand)
        if _better(key, best_key):
            best, best_key = cand, key
    free = [c for c, fixed in enumerate(classes.fixed) if fixed is None]
    passes = 0
    improved = best is not None
    while improved and not deadline.check("search"):
        improved = False
        passes += 1
        for c in free:
            if deadline.check("search"):
                break
            assert best is not None
            # A class flips as one: its zones are a in all or b in all.
            a_first = best[members[c][0].index] == members[c][0].a
            trial = dict(best)
            for z in members[c]:
                trial[z.index] = z.b if a_first else z.a
            key = score(trial)
            if _better(key, best_key):
                best, best_key, improved = trial, key, True
    seconds = time.perf_counter() - start
    detail = f"{passes} improvement passes, {evaluations} orders scored by longest paths"
    if best is None or best_key[0] > 0.0:
        return SearchOutcome("heuristic", "unknown", None, np.inf, -np.inf, seconds, 0, detail)
    # With no order left to choose, the one program is the whole problem: proven.
    status = "optimal" if not free else "feasible"
    bound = best_key[1] if not free else -np.inf
    return SearchOutcome("heuristic", status, best, best_key[1], bound, seconds, 0, detail)


def _better(new: tuple[float, float], old: tuple[float, float]) -> bool:
    """Less violation first; then a lower objective by more than round-off."""
    if new[0] < old[0] - 1e-12:
        return True
    if new[0] > old[0] + 1e-12:
        return False
    return new[1] < old[1] - 1e-9 * max(1.0, abs(old[1]))
