"""The ``geometry`` model's optimum with exact times inside segments: branch and bound over
orders, linear programs only where the longest paths cannot decide.

With the orders fixed and no waiting, the time an AGV passes a point of a segment is linear
in the segment's two boundary times, ``T(p) = (1 - l) T(k) + l T(k+1)`` (one speed per
segment), so every order of a rectangle of :func:`agvcoord.solve.conflicts.rectangles` is
one linear row, and the program of the orders is a linear program over boundary times.

The search branches on classes of zones (:class:`agvcoord.solve.ordering.ZoneClasses`). At
a node with some classes decided:

1. The relaxation's least times (longest paths, :mod:`agvcoord.solve.timing`) bound every
   schedule below the node from below; a node no better than the incumbent is dropped.
2. Those times are a schedule (one speed per segment) whose exact windows are checked. A
   class whose rectangles overlap both ways is branched on. When nothing overlaps, the
   times are a schedule of the model at the node's bound: the node's optimum.
3. Only when the decided orders themselves are broken in exact times (the relaxation
   forgave them) is the node's linear program solved (HiGHS, warm-started from the last
   basis: only row bounds change between nodes). Its optimum is a sharper bound, and a
   schedule when it keeps the open classes apart; else the worst of them is branched on.

Choosing a class propagates along the implications between classes (``y_later <=
y_earlier``): a implies rule of the alternative-graph branch and bound (D'Ariano,
Pacciarelli and Pranzo 2007). The search starts from the incumbent the restriction's
optimum gives and the relaxation's optimum as the root bound, so most of its work is
proving; it is exact for the model ``solve_geometry_milp`` writes as a mixed-integer
program, and replaces it where it applies (AGV-Time, no waiting).
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.solve.conflicts import POSITION_TOL, Rectangles
from agvcoord.solve.ordering import Orders, ZoneClasses
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.timing import ConstraintGraph
from agvcoord.solve.zones import Zone

#: Windows that overlap by less than this count as apart [s] (the verification allows far
#: more; the linear program keeps its rows to 1e-9).
OVERLAP_TOL = 1e-7
#: Relative improvement under which a value is no better than the incumbent.
PRUNE_RTOL = 1e-9


@dataclass(frozen=True)
class ExactRows:
    """Per rectangle, the boundary nodes and fractions of its four corner times.

    ``T_a(p2)`` is ``(1 - la2) t[na2] + la2 t[na2 + 1]`` (likewise ``p1`` on ``a``'s path,
    ``q1``, ``q2`` on ``b``'s); ``cls`` is the class of the rectangle's group, and
    ``order`` sorts rectangles by class (``start`` where each class begins in it).
    """

    na1: np.ndarray
    la1: np.ndarray
    na2: np.ndarray
    la2: np.ndarray
    nb1: np.ndarray
    lb1: np.ndarray
    nb2: np.ndarray
    lb2: np.ndarray
    cls: np.ndarray
    order: np.ndarray
    start: np.ndarray
    present: np.ndarray

    @classmethod
    def of(
        cls,
        graph: ConstraintGraph,
        snapshot_d: list[np.ndarray],
        rects: Rectangles,
        zones: list[Zone],
        classes: ZoneClasses,
    ) -> ExactRows:
        table, pair_keys, i_pair, i_row, q1, q2, group = rects
        keys = np.asarray(pair_keys, dtype=int).reshape(-1, 2)
        a, b = keys[i_pair, 0], keys[i_pair, 1]
        p1, p2 = table.row_p1[i_row], table.row_p2[i_row]
        at = [np.concatenate(([0.0], np.cumsum(d))) for d in snapshot_d]

        def corner(who: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            node = np.zeros(len(p), dtype=int)
            frac = np.zeros(len(p))
            for i in np.unique(who).tolist():
                mine = who == i
                m = len(snapshot_d[i])
                k = np.clip(np.searchsorted(at[i], p[mine] - POSITION_TOL, side="right") - 1, 0, m - 1)
                node[mine] = graph.base[i] + k
                frac[mine] = np.clip((p[mine] - at[i][k]) / snapshot_d[i][k], 0.0, 1.0)
            return node, frac

        na1, la1 = corner(a, p1)
        na2, la2 = corner(a, p2)
        nb1, lb1 = corner(b, q1)
        nb2, lb2 = corner(b, q2)
        class_of_group: dict[int, int] = {}
        for z in zones:
            class_of_group.setdefault(z.group, classes.label[z.index])
        label = np.array([class_of_group[int(g)] for g in group.tolist()], dtype=int)
        order = np.argsort(label, kind="stable")
        n_classes = len(classes.fixed)
        start = np.searchsorted(label[order], np.arange(n_classes))
        present = np.bincount(label, minlength=n_classes) > 0
        return cls(na1, la1, na2, la2, nb1, lb1, nb2, lb2, label, order, start, present)

    def overlaps(self, t: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Per class, how far ``a`` first and ``b`` first are from holding in times ``t``
        (at most 0: it holds; classes without rectangles: ``-inf``)."""

        def at(node: np.ndarray, frac: np.ndarray) -> np.ndarray:
            return t[node] + frac * (t[node + 1] - t[node])

        over_a = (at(self.na2, self.la2) + margin - at(self.nb1, self.lb1))[self.order]
        over_b = (at(self.nb2, self.lb2) + margin - at(self.na1, self.la1))[self.order]
        n = len(self.start)
        out_a = np.full(n, -np.inf)
        out_b = np.full(n, -np.inf)
        if len(over_a):
            starts = np.minimum(self.start, len(over_a) - 1)
            out_a = np.where(self.present, np.maximum.reduceat(over_a, starts), -np.inf)
            out_b = np.where(self.present, np.maximum.reduceat(over_b, starts), -np.inf)
        return out_a, out_b


class _Program:
    """The linear program of decided orders over boundary times, kept in one HiGHS model.

    Every rectangle has its two rows from the start, free; deciding a class gives its rows
    of the chosen order their bound. Between nodes only row bounds change, so HiGHS starts
    each solve from the basis of the one before.
    """

    def __init__(
        self,
        graph: ConstraintGraph,
        lo: list[np.ndarray],
        hi: list[np.ndarray],
        last: np.ndarray,
        rows: ExactRows,
        margin: float,
    ) -> None:
        import highspy

        self.highs = h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        n = graph.size
        col_lo = np.zeros(n)
        col_hi = np.full(n, highspy.kHighsInf)
        col_hi[graph.starts] = 0.0
        cost = np.zeros(n)
        cost[last] = 1.0
        h.addVars(n, col_lo, col_hi)
        h.changeColsCost(n, np.arange(n, dtype=np.int32), cost)
        # segments: d / v_max <= T(k+1) - T(k) <= d / v_min
        tails = np.concatenate(
            [graph.base[i] + np.arange(len(x)) for i, x in enumerate(lo)]
        ).astype(np.int32)
        n_seg = len(tails)
        seg_lo = np.concatenate(lo)
        seg_hi = np.minimum(np.concatenate(hi), highspy.kHighsInf)
        idx = np.stack((tails, tails + 1), axis=1).reshape(-1)
        val = np.tile([-1.0, 1.0], n_seg)
        h.addRows(n_seg, seg_lo, seg_hi, 2 * n_seg, np.arange(0, 2 * n_seg, 2, dtype=np.int32), idx, val)
        # per rectangle: a first, T_a(p2) - T_b(q1) <= -margin; b first, T_b(q2) - T_a(p1) <= -margin
        r = len(rows.cls)

        def four(n1, l1, n2, l2):
            i = np.stack((n1, n1 + 1, n2, n2 + 1), axis=1).reshape(-1).astype(np.int32)
            v = np.stack((1.0 - l1, l1, -(1.0 - l2), -l2), axis=1).reshape(-1)
            return i, v

        ia, va = four(rows.na2, rows.la2, rows.nb1, rows.lb1)
        ib, vb = four(rows.nb2, rows.lb2, rows.na1, rows.la1)
        free_lo = np.full(2 * r, -highspy.kHighsInf)
        free_hi = np.full(2 * r, highspy.kHighsInf)
        h.addRows(
            2 * r,
            free_lo,
            free_hi,
            8 * r,
            np.arange(0, 8 * r, 4, dtype=np.int32),
            np.concatenate((ia, ib)),
            np.concatenate((va, vb)),
        )
        self.first_row = n_seg
        self.rows = rows
        self.margin = margin
        self.n = n
        self.inf = highspy.kHighsInf
        self.optimal = highspy.HighsModelStatus.kOptimal
        self.infeasible = highspy.HighsModelStatus.kInfeasible
        self.solves = 0
        by_class: dict[int, list[int]] = {}
        for k, c in enumerate(rows.cls.tolist()):
            by_class.setdefault(c, []).append(k)
        self.by_class = {c: np.asarray(v, dtype=np.int32) for c, v in by_class.items()}
        self.active: dict[int, int] = {}

    def solve(self, decided: dict[int, int]) -> tuple[float, np.ndarray] | None:
        """The optimum of the decided orders' rows and its times; None: no schedule."""
        changed_rows: list[np.ndarray] = []
        uppers: list[np.ndarray] = []
        r = len(self.rows.cls)
        for c in set(self.active) | set(decided):
            want, have = decided.get(c), self.active.get(c)
            if want == have or c not in self.by_class:
                continue
            ks = self.by_class[c]
            a_rows, b_rows = self.first_row + ks, self.first_row + r + ks
            bound_a = -self.margin if want == 1 else self.inf
            bound_b = -self.margin if want == 0 else self.inf
            changed_rows += [a_rows, b_rows]
            uppers += [np.full(len(ks), bound_a), np.full(len(ks), bound_b)]
        self.active = {c: y for c, y in decided.items() if c in self.by_class}
        if changed_rows:
            idx = np.concatenate(changed_rows).astype(np.int32)
            hi = np.concatenate(uppers)
            self.highs.changeRowsBounds(len(idx), idx, np.full(len(idx), -self.inf), hi)
        self.solves += 1
        self.highs.run()
        status = self.highs.getModelStatus()
        if status == self.infeasible:
            return None
        if status != self.optimal:
            raise RuntimeError(f"HiGHS: {self.highs.modelStatusToString(status)}")
        t = np.asarray(self.highs.getSolution().col_value, dtype=float)
        return float(self.highs.getInfo().objective_function_value), t


def exact_branch_and_bound(
    relaxation: ConstraintGraph,
    relaxed_zones: list[Zone],
    rows: ExactRows,
    classes: ZoneClasses,
    lo: list[np.ndarray],
    hi: list[np.ndarray],
    margin: float,
    deadline: Deadline,
    incumbent: tuple[float, Orders] | None,
    root_bound: float,
    node_limit: int,
) -> SearchOutcome:
    """The model's best orders with exact times (see the module docstring).

    ``relaxation`` is the relaxation's constraint graph (``relaxed_zones`` its zones), ``lo``
    and ``hi`` each AGV's least and most time per segment [s], ``incumbent`` the best value
    and orders known (the restriction's), ``root_bound`` a proven lower bound (the
    relaxation's optimum). The outcome's ``x`` is left to the caller: its ``detail`` holds
    the counts, and when the optimum is not the incumbent's its times are in
    :attr:`SearchOutcome.x` as boundary times (the caller turns them into columns).
    """
    start = time.perf_counter()
    n_classes = len(classes.fixed)
    label = np.asarray(classes.label, dtype=int).reshape(-1)
    members: dict[int, list[Zone]] = {}
    for z in relaxed_zones:
        members.setdefault(int(label[z.index]), []).append(z)
    last = np.array([relaxation.base[i] + len(x) for i, x in enumerate(lo)], dtype=int)
    later_of: dict[int, list[int]] = {}
    earlier_of: dict[int, list[int]] = {}
    for later, earlier in classes.edges:
        earlier_of.setdefault(later, []).append(earlier)
        later_of.setdefault(earlier, []).append(later)
    program: _Program | None = None
    nodes = 0

    def decide(decided: dict[int, int], c: int, y: int) -> dict[int, int] | None:
        """``decided`` with class ``c`` set to ``y`` and what the implications force."""
        out = dict(decided)
        stack = [(c, y)]
        while stack:
            k, v = stack.pop()
            have = out.get(k)
            if have is not None:
                if have != v:
                    return None
                continue
            out[k] = v
            # y_later <= y_earlier: 1 goes to the earlier ones, 0 to the later ones
            stack += [(e, 1) for e in earlier_of.get(k, ())] if v == 1 else [
                (e, 0) for e in later_of.get(k, ())
            ]
        return out

    def relaxed_times(decided: dict[int, int], below: np.ndarray | None) -> np.ndarray | None:
        choice = np.full(n_classes, -1)
        if decided:
            choice[np.fromiter(decided, dtype=int)] = np.fromiter(decided.values(), dtype=int)
        per_zone = choice[label]
        zi = np.flatnonzero(per_zone >= 0)
        t, _ = relaxation.earliest_of(zi, per_zone[zi] == 1, margin, below)
        return t

    def orders_of(decided: dict[int, int]) -> Orders:
        return {z.index: (z.a if y == 1 else z.b) for c, y in decided.items() for z in members[c]}

    best_value = incumbent[0] if incumbent is not None else np.inf
    best_orders = dict(incumbent[1]) if incumbent is not None else None
    best_times: np.ndarray | None = None

    def worse(value: float) -> bool:
        return value >= best_value - PRUNE_RTOL * max(1.0, abs(best_value))

    root: dict[int, int] | None = {}
    for c, y in enumerate(classes.fixed):
        if y is not None and root is not None:
            root = decide(root, c, int(y))
    counter = itertools.count()
    heap: list[tuple[float, int, dict[int, int], np.ndarray | None]] = []
    if root is not None:
        heap.append((root_bound, next(counter), root, None))
    stopped = False
    while heap:
        bound, _, decided, below = heapq.heappop(heap)
        if worse(bound):
            continue
        if nodes >= node_limit or deadline.check("search"):
            heapq.heappush(heap, (bound, next(counter), decided, below))
            stopped = True
            break
        nodes += 1
        t = relaxed_times(decided, below)
        if t is None:
            continue
        value = float(t[last].sum())
        bound = max(bound, value)
        if worse(bound):
            continue
        over_a, over_b = rows.overlaps(t, margin)
        need = np.minimum(over_a, over_b)
        open_ = np.ones(n_classes, dtype=bool)
        if decided:
            open_[np.fromiter(decided, dtype=int)] = False
        apart = np.where(open_ & (need > OVERLAP_TOL), need, -np.inf)
        times = t
        if not np.isfinite(apart).any():
            keys = np.fromiter(decided, dtype=int, count=len(decided))
            ys = np.fromiter(decided.values(), dtype=int, count=len(decided))
            broken = np.where(ys == 1, over_a[keys], over_b[keys]) > OVERLAP_TOL
            if broken.any():
                # The relaxation forgave a decided order: its exact program decides.
                if program is None:
                    program = _Program(relaxation, lo, hi, last, rows, margin)
                solved = program.solve(decided)
                if solved is None:
                    continue
                bound, times = max(bound, solved[0]), solved[1]
                if worse(bound):
                    continue
                over_a, over_b = rows.overlaps(times, margin)
                need = np.minimum(over_a, over_b)
                apart = np.where(open_ & (need > OVERLAP_TOL), need, -np.inf)
        if not np.isfinite(apart).any():
            implied = {
                int(c): 1 if over_a[c] <= over_b[c] else 0 for c in np.flatnonzero(open_)
            }
            best_value, best_orders, best_times = bound, orders_of({**decided, **implied}), times
            continue
        pick = int(np.argmax(apart))
        for y in (1, 0):
            child = decide(decided, pick, y)
            if child is not None:
                heapq.heappush(heap, (bound, next(counter), child, t))
    seconds = time.perf_counter() - start
    solves = program.solves if program is not None else 0
    detail = f"exact times: {nodes} nodes, {solves} linear programs (HiGHS)"
    if stopped:
        low = min(heap[0][0], best_value) if heap else best_value
        status = "feasible" if best_orders is not None else "unknown"
        return SearchOutcome(
            "exact",
            status,
            best_orders,
            best_value,
            low,
            seconds,
            solves,
            detail + ", stopped by its node or time limit",
            best_times,
        )
    if best_orders is None:
        return SearchOutcome("exact", "infeasible", None, np.inf, np.inf, seconds, solves, detail)
    return SearchOutcome(
        "exact", "optimal", best_orders, best_value, best_value, seconds, solves, detail, best_times
    )
