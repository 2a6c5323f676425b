"""Orders of the conflict zones: who goes first, and which choices are free of cycles.

Fixing an order for every zone turns the paper's non-convex disjunction (eq. 17) into linear
constraints ``exit_first <= enter_second``. A choice of orders is only worth handing to a
solver when the precedences it implies are free of cycles: every boundary time of an AGV grows
strictly along its path, so a cycle such as four AGVs each yielding to the next at a crossing
means ``t < t`` and has no schedule.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.free_flow import free_flow_times
from agvcoord.solve.precedence import order_arcs, precedence_graph
from agvcoord.solve.zones import Zone

#: zone index -> index of the vehicle that goes first
Orders = dict[int, int]


@dataclass(frozen=True)
class TimeZeroConflict:
    """Two AGVs already inside the same conflict zone at time 0: no schedule exists."""

    zone: Zone


def forced_orders(zones: Iterable[Zone]) -> tuple[Orders, list[TimeZeroConflict]]:
    """Orders that the start positions decide.

    An AGV whose window starts at time 0 (it is already in the zone) must go first; two such
    AGVs in one zone are a conflict at time 0. Zones of one group (``geometry`` model) share
    their order, so an AGV forced first in one zone of a group is first in all of them, and
    a group where each AGV is forced somewhere is a conflict at time 0 too.
    """
    forced: Orders = {}
    conflicts: list[TimeZeroConflict] = []
    by_group: dict[int, list[Zone]] = {}
    for z in zones:
        a_in, b_in = z.inside_at_start(z.a), z.inside_at_start(z.b)
        if a_in and b_in:
            conflicts.append(TimeZeroConflict(z))
        elif a_in:
            forced[z.index] = z.a
        elif b_in:
            forced[z.index] = z.b
        if z.group >= 0:
            by_group.setdefault(z.group, []).append(z)
    for members in by_group.values():
        firsts = {forced[z.index] for z in members if z.index in forced}
        if len(firsts) > 1:
            if not any(c.zone.group == members[0].group for c in conflicts):
                conflicts.append(TimeZeroConflict(members[0]))
            continue
        if firsts:
            (first,) = firsts
            for z in members:
                forced[z.index] = first
    return forced, conflicts


def is_acyclic(
    snapshot: Snapshot, zones: list[Zone], orders: Mapping[int, int], time_margin: float = 0.0
) -> bool:
    """Whether these orders are free of cycles longer than zero (see
    :class:`~agvcoord.solve.precedence.PrecedenceGraph`)."""
    graph = precedence_graph(snapshot, zones, time_margin)
    arcs = order_arcs(graph, zones)
    for zi, first in orders.items():
        src, dst, w = arcs[zi][0] if first == zones[zi].a else arcs[zi][1]
        if not graph.adds(src, dst, w):
            return False
    return True


def zone_window(
    zone: Zone,
    vehicle: int,
    times: list[np.ndarray],
    snapshot: Snapshot,
    waits: list[np.ndarray] | None = None,
) -> tuple[float, float]:
    """When ``vehicle`` enters and leaves ``zone`` given its boundary times [s].

    For a zone with an arc-length span (``geometry``), the times at the span's ends, each
    interpolated inside its segment (exact for one speed per segment). With ``waits`` (per
    AGV, the wait at each segment's start [s]), the drive inside a segment starts after
    its wait: a span that starts at a segment's start is entered when the AGV drives off.
    """
    t = times[vehicle]
    span = zone.span(vehicle)
    if span is None:
        return float(t[zone.enter_boundary(vehicle)]), float(t[zone.exit_boundary(vehicle)])
    at = np.concatenate(([0.0], np.cumsum(snapshot.vehicles[vehicle].d)))
    if waits is None or not np.any(waits[vehicle]):
        enter, leave = np.interp(span, at, t)
        return float(enter), float(leave)
    w = waits[vehicle]
    last = len(at) - 2
    k_in = int(np.clip(np.searchsorted(at, span[0], side="right") - 1, 0, last))
    k_out = int(np.clip(np.searchsorted(at, span[1], side="left") - 1, 0, last))

    def at_time(k: int, p: float) -> float:
        off = t[k] + w[k]  # drives off from the segment's start
        return float(off + (p - at[k]) / (at[k + 1] - at[k]) * (t[k + 1] - off))

    return at_time(k_in, span[0]), at_time(k_out, span[1])


def zone_windows(
    snapshot: Snapshot,
    zones: list[Zone],
    times: list[np.ndarray],
    waits: list[np.ndarray] | None = None,
) -> np.ndarray:
    """:func:`zone_window` of every zone at once: rows ``(a enters, a leaves, b enters, b
    leaves)`` [s]."""
    out = np.zeros((len(zones), 4))
    if not zones:
        return out
    waiting = waits is not None and any(np.any(w) for w in waits)
    if waiting and zones[0].a_span is None:
        for n, z in enumerate(zones):
            out[n] = (
                *zone_window(z, z.a, times, snapshot, waits),
                *zone_window(z, z.b, times, snapshot, waits),
            )
        return out
    if zones[0].a_span is None:
        for n, z in enumerate(zones):
            out[n] = (
                times[z.a][z.enter_boundary(z.a)],
                times[z.a][z.exit_boundary(z.a)],
                times[z.b][z.enter_boundary(z.b)],
                times[z.b][z.exit_boundary(z.b)],
            )
        return out
    spans = np.array([z.a_span + z.b_span for z in zones if z.a_span and z.b_span])
    owners = np.array([(z.a, z.b) for z in zones], dtype=int)
    # every span end of one vehicle at once: its entries of (zone, column), by vehicle
    owner = np.repeat(owners, 2, axis=1).ravel()
    by_vehicle = np.argsort(owner, kind="stable")
    cut = np.searchsorted(owner[by_vehicle], np.arange(len(snapshot.vehicles) + 1))
    flat_spans, flat_out = spans.ravel(), out.ravel()
    for i, v in enumerate(snapshot.vehicles):
        mine = by_vehicle[cut[i] : cut[i + 1]]
        if not len(mine):
            continue
        at = np.concatenate(([0.0], np.cumsum(v.d)))
        w = waits[i] if waits is not None and waiting else None
        if w is None or not np.any(w):
            flat_out[mine] = np.interp(flat_spans[mine], at, times[i])
            continue
        # zone_window's drive after the wait, for all of this AGV's span ends at once: the
        # even columns are entries (after the wait at the segment's start), the odd exits
        t, last = times[i], len(at) - 2
        p = flat_spans[mine]
        entering = mine % 2 == 0
        k = np.where(
            entering,
            np.searchsorted(at, p, side="right") - 1,
            np.searchsorted(at, p, side="left") - 1,
        )
        k = np.clip(k, 0, last)
        off = t[k] + w[k]  # drives off from the segment's start
        flat_out[mine] = off + (p - at[k]) / (at[k + 1] - at[k]) * (t[k + 1] - off)
    return out


def arrival_rank(snapshot: Snapshot, zones: list[Zone]) -> tuple[int, ...]:
    """Priorities by who reaches its first zone first at top speed (first come, first served)."""
    windows = zone_windows(snapshot, zones, free_flow_times(snapshot))
    first = [np.inf] * len(snapshot.vehicles)
    for z, w in zip(zones, windows.tolist(), strict=True):
        first[z.a] = min(first[z.a], w[0])
        first[z.b] = min(first[z.b], w[2])
    order = sorted(range(len(snapshot.vehicles)), key=lambda v: (first[v], v))
    rank = [0] * len(order)
    for r, v in enumerate(order):
        rank[v] = r
    return tuple(rank)


def fcfs_orders(
    snapshot: Snapshot,
    zones: list[Zone],
    forced: Orders | None = None,
    windows: np.ndarray | None = None,
) -> Orders:
    """First come, first served: in each zone, who would enter first at top speed goes first.

    Ties go to the one that would leave first, then to the vehicle listed first. Forced
    orders are kept (``forced``: the zones' :func:`forced_orders`, when the caller has them).
    Zones of one group all take the order of the group's forced zone, or else of its zone
    entered first. The result may be cyclic; see :func:`repair_orders`. ``windows``: the
    zones' :func:`zone_windows` at top speed, when the caller has them.
    """
    if forced is None:
        forced, _ = forced_orders(zones)
    if not zones:
        return {}
    if windows is None:
        windows = zone_windows(snapshot, zones, free_flow_times(snapshot))
    index, a, b, group = np.array([(z.index, z.a, z.b, z.group) for z in zones]).T
    a_in, a_out, b_in, b_out = windows.T
    a_first = (a_in < b_in) | ((a_in == b_in) & ((a_out < b_out) | ((a_out == b_out) & (a <= b))))
    first = np.where(a_first, a, b)
    pinned = np.array([z.index in forced for z in zones])
    if pinned.any():
        first[pinned] = [forced[z.index] for z in zones if z.index in forced]
    # a group takes the order of its forced zone, or else of the zone entered first (the
    # first of those in the list on a tie)
    grouped = np.flatnonzero(group >= 0)
    if len(grouped):
        arrival = np.where(pinned, -np.inf, np.minimum(a_in, b_in))[grouped]
        by_group = grouped[np.lexsort((grouped, arrival, group[grouped]))]
        g = group[by_group]
        lead = by_group[np.concatenate(([True], g[1:] != g[:-1]))]
        first[grouped] = first[lead][np.searchsorted(group[lead], group[grouped])]
    return dict(zip(index.tolist(), first.tolist(), strict=True))


def repair_orders(
    snapshot: Snapshot,
    zones: list[Zone],
    preferred: Orders,
    time_margin: float = 0.0,
    forced: Orders | None = None,
    windows: np.ndarray | None = None,
) -> Orders | None:
    """A cycle-free choice of orders as close to ``preferred`` as a greedy pass gets.

    Forced orders go in first; then the other zones in the order their first AGV would
    arrive at top speed, each in its preferred direction unless that closes a cycle, in
    which case the other way round. Returns None when some zone fits neither way, which
    happens only when the forced orders already leave no room. ``forced``: the zones'
    :func:`forced_orders` when the caller has them (and no conflict at time 0), ``windows``
    their :func:`zone_windows` at top speed.
    """
    if forced is None:
        forced, conflicts = forced_orders(zones)
        if conflicts:
            return None
    if windows is None:
        windows = zone_windows(snapshot, zones, free_flow_times(snapshot))
    arrival = {
        z.index: a
        for z, a in zip(zones, np.minimum(windows[:, 0], windows[:, 2]).tolist(), strict=True)
    }
    zones_by_index = {z.index: z for z in zones}
    graph = precedence_graph(snapshot, zones, time_margin)
    arcs = dict(zip((z.index for z in zones), order_arcs(graph, zones), strict=True))
    out: Orders = {}
    # The zones of one group (geometry) share one order: decided together, at the arrival
    # of the group's first zone, arc by arc; when one arc of a group closes a cycle, the
    # graph is built again without the group and the other order is tried.
    units: dict[tuple[str, int], list[Zone]] = {}
    for z in zones:
        units.setdefault(("group", z.group) if z.group >= 0 else ("zone", z.index), []).append(z)

    def key(members: list[Zone]) -> tuple[bool, float, int]:
        return (
            not any(z.index in forced for z in members),
            min(arrival[z.index] for z in members),
            members[0].index,
        )

    for members in sorted(units.values(), key=key):
        pinned = next((forced[z.index] for z in members if z.index in forced), None)
        lead = members[0]
        wish = preferred[lead.index]
        choices = [pinned] if pinned is not None else [wish, lead.other(wish)]
        for first in choices:
            added = 0
            for z in members:
                if not graph.adds(*arcs[z.index][0 if first == z.a else 1]):
                    break
                added += 1
            if added == len(members):
                out.update({z.index: first for z in members})
                break
            if added:  # take the group's arcs out again
                graph = precedence_graph(snapshot, zones, time_margin)
                for zi, f in out.items():
                    graph.add(*arcs[zi][0 if f == zones_by_index[zi].a else 1])
        else:
            return None
    return out


def implications(zones: list[Zone]) -> list[tuple[Zone, Zone]]:
    """Pairs ``(z2, z1)`` of zones of the same two AGVs where ``a`` first in ``z2`` forces ``a``
    first in ``z1``.

    ``b`` first in ``z1`` and ``a`` first in ``z2`` close the cycle
    ``T_a(exit z2) <= T_b(enter z2) <= T_b(exit z1) <= T_a(enter z1) <= T_a(exit z2)`` whenever
    ``b`` enters ``z2`` before it leaves ``z1`` and ``a`` enters ``z1`` before it leaves ``z2``,
    and it is strict (infeasible) when one of the two is strictly before. HiGHS would find
    this by branching; said as constraints, the relaxation is much tighter, above all for
    the segment model, where two AGVs on one lane share many zones.
    """
    by_pair: dict[tuple[int, int], list[Zone]] = {}
    for z in zones:
        if z.group >= 0:
            # geometry zones: their slack breaks the cycle argument between boundaries, and
            # the zones that must agree already share a group (see zone_classes)
            continue
        by_pair.setdefault((z.a, z.b), []).append(z)
    out: list[tuple[Zone, Zone]] = []
    for group in by_pair.values():
        if len(group) < 2:
            continue
        bounds = np.array(
            [
                (z.a_positions[0], z.a_positions[-1] + 1, z.b_positions[0], z.b_positions[-1] + 1)
                for z in group
            ]
        )
        enter_a, exit_a, enter_b, exit_b = bounds.T
        # [z1, z2]: b enters z2 before it leaves z1, a enters z1 before it leaves z2
        b_side = enter_b[None, :] - exit_b[:, None]
        a_side = enter_a[:, None] - exit_a[None, :]
        holds = (b_side <= 0) & (a_side <= 0) & ((b_side < 0) | (a_side < 0))
        np.fill_diagonal(holds, False)
        out.extend((group[j], group[i]) for i, j in zip(*np.nonzero(holds), strict=True))
    return out


def strong_components(n: int, arcs: list[tuple[int, int]]) -> tuple[int, list[int]]:
    """Strongly connected components of a directed graph on ``0..n-1`` (Tarjan, iterative).

    Returns the number of components and a label per node; components are numbered in
    the order of their smallest node, so the labels do not depend on the arcs' order.
    """
    succ: list[list[int]] = [[] for _ in range(n)]
    for u, v in arcs:
        succ[u].append(v)
    index = [-1] * n
    low = [0] * n
    on_stack = [False] * n
    stack: list[int] = []
    comp = [-1] * n
    found = 0
    counter = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        work = [(root, 0)]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        while work:
            node, i = work[-1]
            if i < len(succ[node]):
                work[-1] = (node, i + 1)
                nxt = succ[node][i]
                if index[nxt] < 0:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack[nxt] = True
                    work.append((nxt, 0))
                elif on_stack[nxt]:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                while True:
                    member = stack.pop()
                    on_stack[member] = False
                    comp[member] = found
                    if member == node:
                        break
                found += 1
    # Renumber by smallest member.
    first: dict[int, int] = {}
    for node in range(n):
        first.setdefault(comp[node], len(first))
    return len(first), [first[c] for c in comp]


@dataclass(frozen=True)
class ZoneClasses:
    """Zones whose orders must agree, merged: one binary per class.

    ``label[z]`` is the class of zone ``z``; ``edges`` are implications between classes
    (``y_later <= y_earlier``), and ``fixed[c]`` is 1 (``a`` first), 0 or None (free).
    """

    label: list[int]
    fixed: list[int | None]
    edges: list[tuple[int, int]]

    @functools.cached_property
    def labels(self) -> np.ndarray:
        """``label`` as an integer array."""
        return np.asarray(self.label, dtype=int).reshape(-1)

    def members(self, zones: list[Zone]) -> dict[int, list[Zone]]:
        """The zones of each class."""
        out: dict[int, list[Zone]] = {}
        for z in zones:
            out.setdefault(self.label[z.index], []).append(z)
        return out

    def decided_zones(self, decided: Mapping[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """The zones of the decided classes (1: each zone's ``a`` first, 0: its ``b``), as
        :meth:`~agvcoord.solve.timing.ConstraintGraph.earliest_of` takes them: zone indices
        and whether ``a`` goes first."""
        choice = np.full(len(self.fixed), -1)
        if decided:
            count = len(decided)
            choice[np.fromiter(decided.keys(), dtype=int, count=count)] = np.fromiter(
                decided.values(), dtype=int, count=count
            )
        per_zone = choice[self.labels]
        zi = np.flatnonzero(per_zone >= 0)
        return zi, per_zone[zi] == 1


def class_orders(decided: Mapping[int, int], members: Mapping[int, list[Zone]]) -> Orders:
    """The zone orders of decided classes (1: each zone's ``a`` first, 0: its ``b``);
    ``members``: :meth:`ZoneClasses.members`."""
    return {z.index: (z.a if y == 1 else z.b) for c, y in decided.items() for z in members[c]}


def zone_classes(zones: list[Zone], forced: Orders) -> ZoneClasses | None:
    """Strongly connected implications share one binary; None when forced orders contradict.

    When ``a`` first in ``z2`` forces it in ``z1`` and ``a`` first in ``z1`` forces it in
    ``z2``, the two zones have the same order in every schedule: one binary serves both. Two
    AGVs following each other along a lane share dozens of segment zones and one order.
    """
    pairs = implications(zones)
    n = len(zones)
    if n == 0:
        return ZoneClasses([], [], [])
    if pairs:
        arcs = [(z2.index, z1.index) for z2, z1 in pairs]
        previous: dict[int, int] = {}
        for z in zones:  # one group, one order: a cycle through its zones
            if z.group >= 0:
                if z.group in previous:
                    arcs.append((previous[z.group], z.index))
                    arcs.append((z.index, previous[z.group]))
                previous[z.group] = z.index
        count, label = strong_components(n, arcs)
    else:
        # No implications (geometry zones): the classes are the groups, numbered as
        # strong_components numbers them, in the order of their first zone.
        number: dict[int, int] = {}
        label = [
            number.setdefault(z.group if z.group >= 0 else -1 - z.index, len(number)) for z in zones
        ]
        count = len(number)
    fixed: list[int | None] = [None] * count
    for zi, first in forced.items():
        value = 1 if first == zones[zi].a else 0
        c = int(label[zi])
        if fixed[c] is not None and fixed[c] != value:
            return None
        fixed[c] = value
    edges = sorted(
        {(int(label[z2.index]), int(label[z1.index])) for z2, z1 in pairs}
        - {(c, c) for c in range(count)}
    )
    # Propagate fixed values along implications: y_later = 1 forces y_earlier = 1, and
    # y_earlier = 0 forces y_later = 0.
    changed = True
    while changed:
        changed = False
        for later, earlier in edges:
            if fixed[later] == 1 and fixed[earlier] != 1:
                if fixed[earlier] == 0:
                    return None
                fixed[earlier], changed = 1, True
            if fixed[earlier] == 0 and fixed[later] != 0:
                if fixed[later] == 1:
                    return None
                fixed[later], changed = 0, True
    return ZoneClasses([int(x) for x in label], fixed, edges)
