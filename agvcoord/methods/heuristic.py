"""A fast order search: the branch and bound, depth first and cut short.

The incumbent is the repaired first-come order (everyone yielding to the AGVs that reach
their first zone earlier added nothing on the benchmark's snapshots, at the cost of another
repair). Then the branch and bound of
:mod:`agvcoord.methods.exact` runs depth first, the better child first, for at most
:data:`NODE_BUDGET` nodes: its first dive ends in a schedule within two nodes per
conflicting class, and what budget is left goes to schedules that beat it. Each node is one
pass of longest paths (:mod:`agvcoord.solve.timing`), no LP solver. When the dive empties
its stack within the budget, it has proven its orders the best; otherwise nothing is proven
(``feasible`` at best), and where it found no schedule, that is no proof that none exists.
"""

from __future__ import annotations

import time

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.methods.exact import solve_branch_and_bound
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.ordering import (
    Orders,
    TimeZeroConflict,
    ZoneClasses,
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
    """:func:`solve_heuristic` on the state's zones, with its constraint graph, classes and
    repaired first-come orders."""
    o = state.options
    if state.conflicts:  # AGVs already inside one zone: no orders to search
        return SearchOutcome("heuristic", "unknown", None, np.inf, -np.inf, 0.0)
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
        start_orders=state.repaired,
        forced=state.forced,
    )


#: Nodes of the depth-first branch and bound [-]: on the stream benchmark's snapshots (8 and
#: 11 AGVs converging on the junction samples) its schedules are within 1% of the optimum on
#: average (benchmarks/stream.py --heuristic).
NODE_BUDGET = 32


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
    start_orders: Orders | None = None,
    forced: Orders | None = None,
) -> SearchOutcome:
    """Starting orders improved by a short depth-first branch and bound.

    ``deadline``, when given, replaces ``time_limit`` [s] from now. ``graph`` and
    ``classes`` are the zones' :class:`ConstraintGraph` and :func:`zone_classes`, when the
    caller has them; ``start_orders`` the incumbent (by default the repaired first-come
    orders) and ``forced`` the orders the start positions force (by default found here).
    """
    start = time.perf_counter()
    deadline = Deadline.coerce(deadline, time_limit)
    conflicts: list[TimeZeroConflict] = []
    if forced is None:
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
    members = classes.members(zones)

    def consistent(orders: Orders) -> Orders:
        """Give every zone the order its class's fixed value demands."""
        out = dict(orders)
        for c, fixed in enumerate(classes.fixed):
            if fixed is not None:
                for z in members[c]:
                    out[z.index] = z.a if fixed == 1 else z.b
        return out

    if start_orders is None:
        start_orders = repair_orders(snapshot, zones, fcfs_orders(snapshot, zones), time_margin)
    # the branch and bound scores it, and keeps it only when it has a schedule
    incumbent = consistent(start_orders) if start_orders is not None else None
    out = solve_branch_and_bound(
        snapshot,
        zones,
        forced,
        variables,
        objective=objective,
        time_margin=time_margin,
        node_limit=NODE_BUDGET,
        incumbent=incumbent,
        graph=graph,
        deadline=deadline,
        classes=classes,
        depth_first=True,
    )
    seconds = time.perf_counter() - start
    detail = f"depth first, {out.detail or out.status}"
    if out.orders is None:
        status = "infeasible" if out.status == "infeasible" else "unknown"
        return SearchOutcome("heuristic", status, None, np.inf, out.bound, seconds, 0, detail)
    return SearchOutcome(
        "heuristic", out.status, out.orders, out.value, out.bound, seconds, 0, detail
    )
