"""Precedences between boundary times, and the cycles that no schedule satisfies.

Every zone order is an arc between two AGVs' boundary times (:func:`agvcoord.solve.ordering.
order_arcs` gives both of a zone's); :class:`PrecedenceGraph` adds them one by one and says
which would close a cycle longer than zero, which has no schedule.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.zones import Zone


class PrecedenceGraph:
    """Boundary times of every AGV as nodes; arcs ``u -> v`` mean ``t(u) + w <= t(v)``.

    Node ``(i, b)`` is the time AGV ``i`` passes boundary ``b`` of its path (``b = 0`` is now,
    ``b = k`` the end of path segment ``k - 1``). Consecutive boundaries of one AGV are linked
    by a *travel* arc, which is strict: a segment takes a positive time at a finite top speed.
    Zone orders add arcs of length ``margin``, which are strict only when the margin is.

    A cycle of precedences is a contradiction only when it is longer than zero: one that
    holds a travel arc, or any one when the margin is positive. A cycle of order arcs alone
    says that some boundary times are equal, which a schedule can do (two AGVs each leaving a
    zone at the instant the other enters it).

    With ``durations`` (each AGV's segment times at top speed), order arcs may be shorter
    than the margin (the ``geometry`` model's slack, :attr:`Zone.slack`), a travel arc is as
    long as its segment at top speed, and a cycle is weighed: it is a contradiction when its
    length is positive.
    """

    def __init__(
        self, sizes: list[int], time_margin: float = 0.0, durations: list[np.ndarray] | None = None
    ) -> None:
        self.base = np.concatenate(([0], np.cumsum([m + 1 for m in sizes]))).astype(int).tolist()
        n = self.base[-1]
        self.strict_orders = time_margin > 0
        self.time_margin = time_margin
        # travel arcs (i, b) -> (i, b + 1) are implicit: every node but an AGV's last has one
        self.last = np.zeros(n, dtype=bool)
        self.last[np.asarray(self.base[1:], dtype=int) - 1] = True
        self.succ: list[list[int]] = [[] for _ in range(n)]
        self.weighted = durations is not None
        if durations is not None:
            travel = np.zeros(n)
            potential = np.zeros(n)
            for i, d in enumerate(durations):
                travel[self.base[i] : self.base[i] + len(d)] = d
                potential[self.base[i] : self.base[i] + len(d) + 1] = np.concatenate(
                    ([0.0], np.cumsum(d))
                )
            self.travel = travel.tolist()
            self.weights: list[list[float]] = [[] for _ in range(n)]
            # Times that every arc so far keeps (t(v) >= t(u) + w): an arc they keep too
            # cannot close a positive cycle, and needs no search.
            self.potential = potential.tolist()

    def node(self, vehicle: int, boundary: int) -> int:
        return self.base[vehicle] + boundary

    def closes_cycle(self, src: int, dst: int, weight: float | None = None) -> bool:
        """Whether an order arc ``src -> dst`` would close a cycle longer than zero.

        A search over (node, whether a strict arc was passed) from ``dst`` back to ``src``;
        in a weighted graph, the longest path from ``dst`` to ``src`` plus the arc's
        ``weight`` (the margin less the zone's slack).
        """
        if self.weighted:
            w = self.time_margin if weight is None else weight
            if self.potential[dst] >= self.potential[src] + w:
                return False
            return self._longest(dst, src, w) + w > CYCLE_TOL
        start = (dst, self.strict_orders)
        seen = {start}
        stack = [start]
        while stack:
            cur, strict = stack.pop()
            if cur == src and strict:
                return True
            steps = [(nxt, strict or self.strict_orders) for nxt in self.succ[cur]]
            if not self.last[cur]:
                steps.append((cur + 1, True))
            for state in steps:
                if state not in seen:
                    seen.add(state)
                    stack.append(state)
        return False

    def _longest(self, start: int, goal: int, weight: float | None = None) -> float:
        """The longest path from ``start`` to ``goal`` (``-inf`` if none); the graph holds no
        cycle longer than zero, which the callers keep so.

        With ``weight`` (of an arc ``goal -> start``), only as far as the answer to
        :meth:`closes_cycle` needs: a node from which no path could reach ``goal`` long
        enough for a cycle longer than zero is not searched past, and then a path that
        makes no such cycle may come out shorter than it is. Past node ``x`` a path to
        ``goal`` is at most ``potential[goal] - potential[x]`` long (plus the round-off
        the potentials keep, :data:`PRUNE_TOL` at most).
        """
        best = {start: 0.0}
        queue = deque([start])
        queued = {start}
        travel, last, succ, weights = self.travel, self.last, self.succ, self.weights
        potential = self.potential
        # x is searched past while best[x] - potential[x] > floor
        floor = -np.inf if weight is None else -PRUNE_TOL - weight - potential[goal]
        while queue:
            cur = queue.popleft()
            queued.discard(cur)
            here = best[cur]
            steps = list(zip(succ[cur], weights[cur], strict=True))
            if not last[cur]:
                steps.append((cur + 1, travel[cur]))
            for nxt, w in steps:
                value = here + w
                if value > best.get(nxt, -np.inf) + CYCLE_TOL:
                    best[nxt] = value
                    if nxt not in queued and value - potential[nxt] > floor:
                        queued.add(nxt)
                        queue.append(nxt)
        return best.get(goal, -np.inf)

    def add(self, src: int, dst: int, weight: float | None = None) -> None:
        self.succ[src].append(dst)
        if self.weighted:
            w = self.time_margin if weight is None else weight
            self.weights[src].append(w)
            if self.potential[dst] < self.potential[src] + w:
                self._raise(dst, self.potential[src] + w)

    def adds(self, src: int, dst: int, weight: float) -> bool:
        """Add an order arc unless it closes a cycle longer than zero (:meth:`closes_cycle`
        and :meth:`add` in one step); whether it was added."""
        if self.weighted:
            potential = self.potential
            if potential[dst] >= potential[src] + weight:
                self.succ[src].append(dst)
                self.weights[src].append(weight)
                return True
            if self._longest(dst, src, weight) + weight > CYCLE_TOL:
                return False
            self.succ[src].append(dst)
            self.weights[src].append(weight)
            self._raise(dst, potential[src] + weight)
            return True
        if self.closes_cycle(src, dst):
            return False
        self.succ[src].append(dst)
        return True

    def _raise(self, node: int, value: float) -> None:
        """Raise the potential of ``node`` and what depends on it until every arc holds."""
        potential, travel, last, succ, weights = (
            self.potential,
            self.travel,
            self.last,
            self.succ,
            self.weights,
        )
        potential[node] = value
        queue = deque([node])
        while queue:
            cur = queue.popleft()
            here = potential[cur]
            steps = list(zip(succ[cur], weights[cur], strict=True))
            if not last[cur]:
                steps.append((cur + 1, travel[cur]))
            for nxt, w in steps:
                if potential[nxt] < here + w - CYCLE_TOL:
                    potential[nxt] = here + w
                    queue.append(nxt)


#: Length of a cycle of precedences [s] under which it is round-off, not a contradiction.
CYCLE_TOL = 1e-9
#: What the potentials may be short of a path's length [s]: :data:`CYCLE_TOL` per arc, on
#: paths of up to a thousand arcs.
PRUNE_TOL = 1e-6


def precedence_graph(snapshot: Snapshot, zones: list[Zone], time_margin: float) -> PrecedenceGraph:
    """The empty precedence graph of a snapshot: weighted when some zone has slack."""
    sizes = [len(v.path) for v in snapshot.vehicles]
    if any(z.slack_a or z.slack_b for z in zones):
        return PrecedenceGraph(sizes, time_margin, [v.d / v.v_max for v in snapshot.vehicles])
    return PrecedenceGraph(sizes, time_margin)


Arc = tuple[int, int, float]


def order_arcs(graph: PrecedenceGraph, zones: list[Zone]) -> list[tuple[Arc, Arc]]:
    """Per zone (by position in ``zones``), the arcs ``(src, dst, weight)`` of ``graph`` of
    its two orders, ``a`` first and ``b`` first: from the first one's exit boundary to the
    second one's enter boundary, the margin less the first one's slack long."""
    base, margin = graph.base, graph.time_margin
    out = []
    for z in zones:
        a_in, a_out, b_in, b_out = z._ends
        out.append(
            (
                (base[z.a] + a_out, base[z.b] + b_in, margin - z.slack_a),
                (base[z.b] + b_out, base[z.a] + a_in, margin - z.slack_b),
            )
        )
    return out
