"""The program of fixed orders as difference constraints, solved by longest paths.

With the orders fixed, every constraint of the linear program relates two boundary times:

    T_i(b+1) - T_i(b) >= d_ib / v_max      (not faster than the top speed)
    T_i(b+1) - T_i(b) <= d_ib / v_min      (not slower than v_min; absent where waiting is allowed)
    T_s(enter) - T_f(exit) >= margin       (the second enters after the first has left)
    T_i(0) = 0

Where AGV ``i`` may wait at the start of segment ``b``, one more node ``D_i(b)``, the time it
drives off from there (``T_i(b)`` plus the wait), with ``D_i(b) >= T_i(b)`` and
``T_i(b+1) >= D_i(b) + d_ib / v_max``; a zone's order arc then ends at the second's ``D``
of the position where its window starts: an AGV standing at that position's start is not in
the window yet, so it may stand there until the first has left, even at its very start where
``T_i(0) = 0``. (With ``geometry`` zones the window's entry ``q1`` is at or after that start;
a rectangle that also holds the start point enters through an earlier position, or touches
it at distance ``delta``, and the waits inside a window count in its exit.)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.free_flow import free_flow_times
from agvcoord.solve.ordering import Orders
from agvcoord.solve.zones import Zone


@dataclass(frozen=True)
class ConstraintGraph:
    """Arcs ``src -> dst`` with weight ``w`` meaning ``T[dst] >= T[src] + w``.

    Node ``base[i] + b`` is boundary ``b`` of AGV ``i``; the drive-off nodes of ``departs``
    come after all of them. The arcs of zone orders are added per call of :meth:`earliest`,
    from ``ends``: per zone ``a``, ``b``, the exit node of ``a`` and of ``b``, the enter node
    of ``a`` and of ``b`` (a drive-off node where the AGV may wait there).
    """

    base: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    w: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    size: int
    chains: _Chains | None = None
    #: per zone, how much shorter than the margin its arc is when ``a`` / ``b`` goes first [s]
    slacks: np.ndarray | None = None
    #: ``(AGV, position) -> node`` of the drive-off times ``D`` (see the module docstring)
    departs: dict[tuple[int, int], int] = field(default_factory=dict)

    @classmethod
    def of(
        cls, snapshot: Snapshot, zones: list[Zone], waitable: list[list[int]] | None = None
    ) -> ConstraintGraph:
        sizes = [len(v.path) + 1 for v in snapshot.vehicles]
        base = np.concatenate(([0], np.cumsum(sizes)))[:-1].astype(int)
        src: list[np.ndarray] = []
        dst: list[np.ndarray] = []
        w: list[np.ndarray] = []
        for i, v in enumerate(snapshot.vehicles):
            here = base[i] + np.arange(len(v.path))
            src.append(here)  # not faster than the top speed: T[k+1] >= T[k] + d / v_max
            dst.append(here + 1)
            w.append(v.d / v.v_max)
            slow = np.ones(len(v.path), dtype=bool)  # not slower than v_min, unless waiting
            if waitable is not None and waitable[i]:
                slow[list(waitable[i])] = False
            src.append(here[slow] + 1)
            dst.append(here[slow])
            w.append(-(v.d / v.v_min)[slow])
        # A drive-off node D_i(k) after each (AGV, position) where it may wait and some
        # zone's window of it starts, numbered after every boundary node.
        size = int(sum(sizes))
        departs: dict[tuple[int, int], int] = {}
        if waitable is not None:
            allowed = [set(positions) for positions in waitable]
            for z in zones:
                if z.bounds is not None:
                    continue  # a relaxation's arcs end where the AGV arrives
                for i, k in ((z.a, z.a_positions[0]), (z.b, z.b_positions[0])):
                    if k in allowed[i] and (i, k) not in departs:
                        departs[i, k] = size + len(departs)
            for (i, k), node in departs.items():
                v = snapshot.vehicles[i]
                src.append(np.array([base[i] + k, node]))
                dst.append(np.array([node, base[i] + k + 1]))
                w.append(np.array([0.0, v.d[k] / v.v_max[k]]))

        ends, slacks = cls._zone_ends(zones, base, departs, size)
        no_waits = waitable is None or not any(waitable)
        empty = [np.zeros(0, dtype=int)]
        return cls(
            base,
            np.concatenate(src or empty).astype(int),
            np.concatenate(dst or empty).astype(int),
            np.concatenate(w or [np.zeros(0)]).astype(float),
            base.copy(),
            ends,
            size + len(departs),
            _Chains.of(snapshot, base) if no_waits and snapshot.vehicles else None,
            slacks,
            departs,
        )

    def with_zones(self, zones: list[Zone]) -> ConstraintGraph:
        """The same AGVs' graph with other zones' order arcs: a relaxation's, whose arcs end
        where the AGV arrives, on a graph without drive-off nodes."""
        if self.departs:
            raise ValueError("only a graph without drive-off nodes takes other zones")
        ends, slacks = self._zone_ends(zones, self.base, {}, self.size)
        return dataclasses.replace(self, ends=ends, slacks=slacks)

    @staticmethod
    def _zone_ends(
        zones: list[Zone], base: np.ndarray, departs: dict[tuple[int, int], int], size: int
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Per zone, ``a``, ``b`` and the exit and enter nodes of each (see the class), and
        the slacks of its two arcs (None: none has any)."""
        # per zone: a, b, then (a enters, a exits, b enters, b exits) as boundaries
        raw = np.array([(z.a, z.b, *z._ends) for z in zones], dtype=int).reshape(-1, 6)
        a, b = raw[:, 0], raw[:, 1]
        ends = np.stack(
            (
                a,
                b,
                base[a] + raw[:, 3],
                base[b] + raw[:, 5],
                base[a] + raw[:, 2],
                base[b] + raw[:, 4],
            ),
            axis=1,
        )
        if departs:
            # an order arc ends at the second's drive-off node where it has one (not for a
            # relaxation's zones, whose arcs end where the AGV arrives)
            drive_off = np.full(size, -1)
            for (i, k), node in departs.items():
                drive_off[base[i] + k] = node
            exact = np.array([z.bounds is None for z in zones], dtype=bool)
            for col in (4, 5):
                node = drive_off[ends[:, col]]
                ends[:, col] = np.where(exact & (node >= 0), node, ends[:, col])
        slacks = np.array([(z.slack_a, z.slack_b) for z in zones], dtype=float).reshape(-1, 2)
        return ends, (slacks if slacks.any() else None)

    def order_weights(self, zi: np.ndarray, a_first: np.ndarray, time_margin: float) -> np.ndarray:
        """The length of each order arc: the margin, less the zone's slack [s]."""
        if self.slacks is None:
            return np.full(len(zi), time_margin)
        return time_margin - np.where(a_first, self.slacks[zi, 0], self.slacks[zi, 1])

    def earliest(self, orders: Orders, time_margin: float = 0.0) -> tuple[np.ndarray | None, float]:
        """The least times for these orders, or None, and how far from feasible they are.

        The second value is 0 for feasible orders; otherwise the total time by which AGVs
        would have had to start before now (infinite when the orders close a cycle).
        """
        return self.earliest_of(*self.as_arrays(orders), time_margin)

    def least_times(
        self, orders: Orders, time_margin: float = 0.0
    ) -> tuple[np.ndarray | None, float]:
        """The least times even when they push some start after now, and by how much.

        Returns None (and infinity) on a positive cycle. Where :meth:`earliest` says
        "infeasible" because AGVs would have had to start early, these are the times the
        orders would need: an order arc with slack in them does not make them infeasible.
        """
        return self.earliest_of(*self.as_arrays(orders), time_margin, late_ok=True)

    def as_arrays(self, orders: Mapping[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Orders as :meth:`earliest_of` takes them: zone indices, whether ``a`` goes first."""
        zi = np.fromiter(orders.keys(), dtype=int, count=len(orders))
        first = np.fromiter(orders.values(), dtype=int, count=len(orders))
        return zi, first == self.ends[zi, 0]

    def order_arcs(
        self, zi: np.ndarray, a_first: np.ndarray, time_margin: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The order arcs of these zone orders: the first's exit node, the second's enter
        node, and the arc's length (:meth:`order_weights`)."""
        ends = self.ends
        src = np.where(a_first, ends[zi, 2], ends[zi, 3])
        dst = np.where(a_first, ends[zi, 5], ends[zi, 4])
        return src, dst, self.order_weights(zi, a_first, time_margin)

    def earliest_of(
        self,
        zi: np.ndarray,
        a_first: np.ndarray,
        time_margin: float = 0.0,
        below: np.ndarray | None = None,
        late_ok: bool = False,
    ) -> tuple[np.ndarray | None, float]:
        """:meth:`earliest` for orders as arrays: zone indices and whether ``a`` goes first.

        With ``late_ok``, the times come back even when they start some AGV late, with the
        total lateness as the second value (see :meth:`least_times`).

        Bellman-Ford in vectorised passes: the arcs are sorted by head once, so that each
        pass takes the largest candidate per node with one ``maximum.reduceat``. ``below``
        is a warm start: any times known not to exceed the answer, such as the least times
        of a subset of these orders (more constraints only push the least times up), so
        that the passes only carry what the new orders change.
        """
        extra_src, extra_dst, extra_w = self.order_arcs(zi, a_first, time_margin)
        if self.chains is not None:
            found = self.chains.earliest(extra_src, extra_dst, extra_w, below, late_ok)
            if found is not None:
                return found
            # Not settled within its rounds: most likely a cycle of precedences, which the
            # chain passes would only find after a round per order arc. Look for one
            # directly (only sound when no order arc is shorter than zero); Bellman-Ford
            # decides what remains within a pass per node.
            if (extra_w >= 0).all() and self._precedence_cycle(extra_src, extra_dst, time_margin):
                return None, np.inf
        src = np.concatenate((self.src, extra_src))
        dst = np.concatenate((self.dst, extra_dst))
        w = np.concatenate((self.w, extra_w))
        by_dst = np.argsort(dst, kind="stable")
        src, dst, w = src[by_dst], dst[by_dst], w[by_dst]
        heads, first_arc = np.unique(dst, return_index=True)
        n = self.size
        if below is None:
            t = np.full(n, -np.inf)
            t[self.starts] = 0.0
        else:
            t = below.copy()
        for _ in range(n + 1):
            best = np.maximum.reduceat(t[src] + w, first_arc)
            rising = best > t[heads]
            if not rising.any():
                break
            t[heads[rising]] = best[rising]
        else:
            return None, np.inf  # still rising after n passes: a positive cycle
        late_start = float(np.sum(np.maximum(t[self.starts], 0.0)))
        if late_ok:
            return t, late_start
        if late_start > LATE_TOL:
            return None, late_start
        return t, 0.0

    def _precedence_cycle(self, src: np.ndarray, dst: np.ndarray, time_margin: float) -> bool:
        """Whether the top-speed arcs and these order arcs close a cycle of positive length.

        Every top-speed arc is longer than zero, so a strongly connected component that
        holds two boundaries of one AGV closes a positive cycle; one made of order arcs
        alone (one boundary per AGV) is positive when the margin is. Cycles through
        ``v_min`` arcs are not looked for here.
        """
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import connected_components

        forward = self.w > 0  # the top-speed arcs (the v_min arcs have negative weights)
        tails = np.concatenate((self.src[forward], src))
        heads = np.concatenate((self.dst[forward], dst))
        graph = csr_matrix((np.ones(len(tails)), (tails, heads)), shape=(self.size, self.size))
        count, label = connected_components(graph, directed=True, connection="strong")
        if count == self.size:
            return False
        owner = np.searchsorted(self.base, np.arange(self.size), side="right") - 1
        sizes = np.bincount(label, minlength=count)
        big = sizes[label] > 1
        pairs = np.unique(np.stack((label[big], owner[big]), axis=1), axis=0)
        per_component = np.bincount(pairs[:, 0], minlength=count)
        # a component with fewer AGVs than boundaries holds two boundaries of one AGV
        if np.any(per_component[sizes > 1] < sizes[sizes > 1]):
            return True
        return time_margin > 0

    def drive_offs(self, t: np.ndarray, snapshot: Snapshot) -> list[np.ndarray]:
        """Per AGV and path position, the least time it drives off from the segment's start:
        its drive-off node where it has one, else its arrival there [s]."""
        out = [times[:-1].copy() for times in self.times(t, snapshot)]
        for (i, k), node in self.departs.items():
            out[i][k] = t[node]
        return out

    def times(self, t: np.ndarray, snapshot: Snapshot) -> list[np.ndarray]:
        return [
            t[self.base[i] : self.base[i] + len(v.path) + 1]
            for i, v in enumerate(snapshot.vehicles)
        ]


#: Total lateness of the starts [s] above which orders are infeasible: they would need some
#: AGV to have started before now.
LATE_TOL = 1e-12
#: Relative rise of a time under which the chain passes count it as round-off [-].
RISE_TOL = 1e-12
#: Rounds of chain passes before Bellman-Ford takes over. Feasible orders settle in about
#: as many rounds as order arcs on their longest path (a few per AGV); a positive cycle
#: would take a round per order arc, thousands with segment zones.
MAX_ROUNDS = 20


@dataclass(frozen=True)
class _Chains:
    """The same constraints seen as one chain of boundaries per AGV, plus the order arcs.

    Boundary times sit in a padded array, one row per AGV. Along a row, the top-speed arcs
    ``T[k+1] >= T[k] + lo[k]`` all hold after one running maximum, ``T = A + cummax(T - A)``
    with ``A`` the cumulative ``lo``, and the ``v_min`` arcs ``T[k] >= T[k+1] - hi[k]`` after
    one running maximum from the end. A round is both passes and then the order arcs; when
    the order arcs raise nothing, every constraint holds and the times are the least ones.
    A longest path alternates monotone runs along rows with order arcs, each order arc at
    most once, so without a positive cycle the rounds end within the number of order arcs
    plus one: the same answer as Bellman-Ford in a handful of array operations per round,
    where Bellman-Ford needs a pass per arc of the longest path. Only without waiting
    (where an AGV may wait, a ``v_min`` arc is missing and the rows would break up).
    """

    flat: np.ndarray  # node index -> index into the padded array
    shape: tuple[int, int]
    lo_sum: np.ndarray  # cumulative d / v_max along each row
    hi_sum: np.ndarray  # cumulative d / v_min along each row
    pad: np.ndarray  # indices of the padding cells
    row_starts: np.ndarray  # index of each row's first cell

    @classmethod
    def of(cls, snapshot: Snapshot, base: np.ndarray) -> _Chains:
        rows = len(snapshot.vehicles)
        width = max(len(v.path) for v in snapshot.vehicles) + 1
        lo_sum = np.zeros((rows, width))
        hi_sum = np.zeros((rows, width))
        flat: list[np.ndarray] = []
        for i, (v, lo) in enumerate(zip(snapshot.vehicles, free_flow_times(snapshot), strict=True)):
            m = len(v.path)
            hi = np.concatenate(([0.0], np.cumsum(v.d / v.v_min)))
            # Padding continues the row flat: no arc leaves a padded cell but into padding.
            lo_sum[i, : m + 1], lo_sum[i, m + 1 :] = lo, lo[-1]
            hi_sum[i, : m + 1], hi_sum[i, m + 1 :] = hi, hi[-1]
            flat.append(i * width + np.arange(m + 1))
        cells = np.concatenate(flat)
        pad = np.setdiff1d(np.arange(rows * width), cells)
        row_starts = np.arange(rows) * width
        return cls(cells, (rows, width), lo_sum, hi_sum, pad, row_starts)

    def earliest(
        self,
        src: np.ndarray,
        dst: np.ndarray,
        weights: np.ndarray,
        below: np.ndarray | None,
        late_ok: bool = False,
    ) -> tuple[np.ndarray | None, float] | None:
        """The least times as :meth:`ConstraintGraph.earliest_of` gives them, or None when
        they did not settle within ``MAX_ROUNDS`` rounds (the caller falls back)."""
        rows, width = self.shape
        grid = np.full(rows * width, -np.inf)
        if below is None:
            grid[self.row_starts] = 0.0
        else:
            grid[self.flat] = below
        to, frm = self.flat[dst], self.flat[src]
        order = np.argsort(to, kind="stable")
        to, frm, weights = to[order], frm[order], weights[order]
        # the arcs into each head are consecutive now: where a new head starts
        first = np.flatnonzero(np.concatenate((to[:1] == to[:1], to[1:] != to[:-1])))
        heads = to[first]
        t = grid.reshape(rows, width)
        lo, hi = self.lo_sum, self.hi_sum
        pad = self.pad
        rounds = min(len(src) + 2, MAX_ROUNDS)
        for _ in range(rounds):
            t[:] = lo + np.maximum.accumulate(t - lo, axis=1)
            t[:] = hi + np.maximum.accumulate((t - hi)[:, ::-1], axis=1)[:, ::-1]
            grid[pad] = -np.inf  # what ran into the padding is not a boundary
            if len(heads) == 0:
                break
            best = np.maximum.reduceat(grid[frm] + weights, first)
            # The running maxima round ``(t - A) + A``: a rise below that is no rise.
            current = grid[heads]
            rising = best > current + RISE_TOL * np.maximum(1.0, np.abs(current))
            if not rising.any():
                break
            grid[heads[rising]] = best[rising]
        else:
            if rounds == len(src) + 2:
                return None, np.inf  # still rising after every order arc was used: a cycle
            return None  # undecided: let Bellman-Ford finish
        out = grid[self.flat]
        late_start = float(np.sum(np.maximum(t[:, 0], 0.0)))
        if late_ok:
            return out, late_start
        if late_start > LATE_TOL:
            return None, late_start
        return out, 0.0
