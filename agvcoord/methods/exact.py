"""An exact order search of our own: branch and bound over difference constraints.

A node fixes the orders of some classes of zones (zones whose orders must agree share one
decision, :func:`agvcoord.solve.ordering.zone_classes`) and leaves the others out. What remains is
a system of difference constraints whose least solution, found by longest paths
(:mod:`agvcoord.solve.timing`), is optimal for it: a relaxation, so its value bounds every schedule
below the node, and it costs a fraction of a millisecond, not an LP solve. Where the least
solution already keeps the windows of every open class apart, it is a valid schedule;
otherwise the class with the largest overlap is branched on, both ways. Best-first, seeded
with an incumbent (the caller's: the cycle-free first-come orders), so that when the node or
time limit stops it the smallest open bound is a proven lower bound. A child's least times
start from its parent's: more constraints only push them up.
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.methods import Traits
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.objective import objective_value
from agvcoord.solve.ordering import Orders, ZoneClasses, class_orders, zone_classes
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.problem import Variables, waitable_positions
from agvcoord.solve.search import search, search_result
from agvcoord.solve.state import SolveState
from agvcoord.solve.timing import ConstraintGraph
from agvcoord.solve.zones import Zone

#: ``geometry``: the program with exact times decides where the two bounds do not meet.
TRAITS = Traits(preload=("agvcoord.methods.milp",))

#: Windows closer than this are taken as touching, not overlapping [s].
OVERLAP_TOL = 1e-9


def solve(state: SolveState) -> Result:
    """The branch and bound's best orders (proven optimal unless a limit stopped it), their
    schedule, verified."""
    return search_result(state, search(state, [order_search]))


def order_search(
    state: SolveState, deadline: Deadline, cutoff: float | None = None
) -> SearchOutcome:
    """:func:`solve_branch_and_bound` on the state's zones.

    The first-come-first-served orders, made cycle-free, are an incumbent that costs one
    longest-path pass. A heuristic incumbent prunes more, but on the samples its own search
    cost more than the branch and bound saved (benchmarks/README.md). A relaxation only has
    to show that nothing beats ``cutoff``: no incumbent.
    """
    o = state.options
    return solve_branch_and_bound(
        state.snapshot,
        state.zones,
        state.forced,
        state.variables,
        objective=o.objective,
        time_margin=o.time_margin,
        time_limit=o.time_limit,
        node_limit=o.node_limit,
        incumbent=None if state.relaxed else state.repaired,
        graph=state.graph,
        deadline=deadline,
        cutoff=cutoff,
        classes=state.classes,
    )


def solve_branch_and_bound(
    snapshot: Snapshot,
    zones: list[Zone],
    forced: Orders,
    variables: Variables,
    objective: str = "agv-time",
    time_margin: float = 0.0,
    time_limit: float = 10.0,
    node_limit: int = 200_000,
    incumbent: Orders | None = None,
    graph: ConstraintGraph | None = None,
    deadline: Deadline | None = None,
    cutoff: float | None = None,
    classes: ZoneClasses | None = None,
    depth_first: bool = False,
) -> SearchOutcome:
    """Best orders of all zones (``forced`` ones fixed); ``incumbent`` seeds the bound.

    ``graph`` is the snapshot's :class:`ConstraintGraph` when the caller has it already.
    ``deadline``, when given, replaces ``time_limit`` [s] from now. With ``cutoff``, only
    orders better than it are searched for: when none exist the outcome is ``bounded``
    (every schedule is at least ``cutoff``), which proves a lower bound far faster than
    finding the optimum. ``classes``: the zones' :func:`zone_classes`, when the caller has
    them (not None: a contradiction of the forced orders is the caller's to report).

    ``depth_first`` takes the nodes last in, first out, the better child first: the first
    schedule comes after one dive (two nodes per level) instead of after most of the tree,
    and each later one must beat it, so that a small ``node_limit`` makes a heuristic of
    it. Run to the end, it proves the same optimum; stopped, its bound is the smallest of
    the open nodes'.
    """
    start = time.perf_counter()
    deadline = Deadline.coerce(deadline, time_limit)
    if classes is None:
        classes = zone_classes(zones, forced)
    if classes is None:
        return SearchOutcome(
            "exact", "infeasible", None, np.inf, np.inf, time.perf_counter() - start
        )
    if graph is None:
        waitable = waitable_positions(snapshot, zones) if variables.wait_cols else None
        graph = ConstraintGraph.of(snapshot, zones, waitable)
    members = classes.members(zones)
    n_classes = len(classes.fixed)
    label = classes.labels
    # Zones grouped by class, so that per-class maxima are one reduceat each.
    by_class = np.argsort(label, kind="stable")
    class_start = np.searchsorted(label[by_class], np.arange(n_classes))
    ends = graph.ends[by_class]
    exit_a, exit_b, enter_a, enter_b = ends[:, 2], ends[:, 3], ends[:, 4], ends[:, 5]
    # the length of each zone's order arc, a or b first (the margin, less any slack)
    every = np.arange(len(zones))[by_class]
    arc_a = graph.order_weights(every, np.ones(len(every), dtype=bool), time_margin)
    arc_b = graph.order_weights(every, np.zeros(len(every), dtype=bool), time_margin)
    last = np.array(
        [graph.base[i] + len(v.path) for i, v in enumerate(snapshot.vehicles)], dtype=int
    )
    nodes = 0

    def value_of(t: np.ndarray) -> float:
        return objective_value(t[last].tolist(), objective)

    def evaluate(
        decided: dict[int, int], below: np.ndarray | None = None
    ) -> tuple[float, np.ndarray] | None:
        """The node's bound and least times; ``below``, its parent's times, warm-starts them."""
        nonlocal nodes
        nodes += 1
        t, _ = graph.earliest_of(*classes.decided_zones(decided), time_margin, below)
        if t is None:
            return None
        return value_of(t), t

    best_value, best_orders = (np.inf if cutoff is None else cutoff), None
    if incumbent is not None:
        t, _ = graph.earliest(incumbent, time_margin)
        if t is not None and value_of(t) < best_value:
            best_value = value_of(t)
            best_orders = dict(incumbent)

    def prune(value: float) -> bool:
        return value >= best_value - 1e-9 * max(1.0, abs(best_value))

    counter = itertools.count()
    heap: list[tuple[float, int, dict[int, int], np.ndarray]] = []
    root = {c: int(y) for c, y in enumerate(classes.fixed) if y is not None}
    found = evaluate(root)
    if found is not None:
        heapq.heappush(heap, (found[0], next(counter), root, found[1]))
    open_classes = [c for c, y in enumerate(classes.fixed) if y is None]
    is_open = np.zeros(n_classes, dtype=bool)
    is_open[open_classes] = True
    while heap:
        value, _, decided, t = heap.pop() if depth_first else heapq.heappop(heap)
        if prune(value):
            continue
        if nodes >= node_limit or deadline.check("search"):
            bound = min(value, best_value, *(node[0] for node in heap))
            status = "feasible" if best_orders is not None else "unknown"
            return SearchOutcome(
                "exact",
                status,
                best_orders,
                best_value if best_orders is not None else np.inf,
                bound,
                time.perf_counter() - start,
                0,
                f"stopped by its node or time limit after {nodes} nodes",
            )
        # How far each order is from holding in each class: a first needs
        # exit_a + arc <= enter_b in every zone of the class, b first the other way.
        overlap_a = np.maximum.reduceat(t[exit_a] + arc_a - t[enter_b], class_start)
        overlap_b = np.maximum.reduceat(t[exit_b] + arc_b - t[enter_a], class_start)
        need = np.minimum(overlap_a, overlap_b)
        undecided = is_open.copy()
        if decided:
            undecided[np.fromiter(decided.keys(), dtype=int)] = False
        apart = np.where(undecided & (need > OVERLAP_TOL), need, -np.inf)
        pick = int(np.argmax(apart)) if apart.size else -1
        if pick < 0 or not np.isfinite(apart[pick]):
            # Every open class already holds one way: a schedule of this node's value.
            implied = {
                int(c): 1 if overlap_a[c] <= overlap_b[c] else 0 for c in np.flatnonzero(undecided)
            }
            best_value, best_orders = value, class_orders({**decided, **implied}, members)
            continue
        children = []
        for y in (1, 0):
            child = {**decided, pick: y}
            found = evaluate(child, t)
            if found is not None and not prune(found[0]):
                children.append((found[0], next(counter), child, found[1]))
        if depth_first:
            heap.extend(sorted(children, key=lambda node: -node[0]))  # the better one on top
        else:
            for node in children:
                heapq.heappush(heap, node)
    seconds = time.perf_counter() - start
    detail = f"{nodes} nodes, {len(open_classes)} open classes"
    if best_orders is None and cutoff is not None:
        return SearchOutcome("exact", "bounded", None, np.inf, cutoff, seconds, 0, detail)
    if best_orders is None:
        return SearchOutcome("exact", "infeasible", None, np.inf, np.inf, seconds, 0, detail)
    return SearchOutcome(
        "exact", "optimal", best_orders, best_value, best_value, seconds, 0, detail
    )
