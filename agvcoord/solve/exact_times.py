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
   forgave them) and no open class overlaps, or once the tree has grown past
   :data:`EAGER_AFTER` nodes per open class, is the node's linear program solved (HiGHS, warm-started from the last
   basis: only row bounds change between nodes; the rows of a decided order join it only
   once its optimum breaks them, and rows another implies never). Its optimum is a sharper
   bound, and a schedule when it keeps the open classes apart; else the worst of them is
   branched on.

The search starts from the incumbent the restriction's optimum gives and the relaxation's
optimum as the root bound, so most of its work is proving. It is exact for the model
:func:`agvcoord.methods.milp.solve_geometry_milp` writes as one mixed-integer program, and
replaces that program where it applies (the AGV-Time, no waiting): on the stream
benchmark's eleven-AGV snapshots it proves the same optima 10 to 90 times faster.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.errors import SolverError
from agvcoord.solve.conflicts import POSITION_TOL, Rectangles
from agvcoord.solve.ordering import Orders, ZoneClasses, class_orders
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.timing import ConstraintGraph
from agvcoord.solve.zones import Zone

#: Windows that overlap by less than this count as apart [s] (the verification allows far
#: more; the linear program keeps its rows to 1e-9).
OVERLAP_TOL = 1e-7
#: Nodes per open class after which a node whose decided orders break in exact times gets
#: its linear program even while some open class still overlaps [-]. Before, the
#: relaxation's bounds alone are cheaper; on a queued eleven-AGV snapshot where they are
#: weak (168.9 against an optimum of 181.6) they let the tree grow past 22,000 nodes, and
#: the programs' bounds end it within 430.
EAGER_AFTER = 4
#: Relative improvement under which a value is no better than the incumbent.
PRUNE_RTOL = 1e-9


@dataclass(frozen=True)
class OrderRows:
    """The rows of one way round of every rectangle: ``first`` leaves before ``second``
    reaches, ``(1 - l1) t[n1] + l1 t[n1 + 1] + margin <= (1 - l2) t[n2] + l2 t[n2 + 1]``,
    only those that bind (:func:`binding_rows`), sorted by class (``start``: where each
    class begins; ``present``: whether it has any).
    """

    n1: np.ndarray
    l1: np.ndarray
    n2: np.ndarray
    l2: np.ndarray
    cls: np.ndarray
    start: np.ndarray
    present: np.ndarray

    @classmethod
    def of(
        cls,
        n1: np.ndarray,
        l1: np.ndarray,
        n2: np.ndarray,
        l2: np.ndarray,
        label: np.ndarray,
        n_classes: int,
    ) -> OrderRows:
        keep = binding_rows(label, n1, l1, n2, l2)
        keep = keep[np.argsort(label[keep], kind="stable")]
        label = label[keep]
        return cls(
            n1[keep],
            l1[keep],
            n2[keep],
            l2[keep],
            label,
            np.searchsorted(label, np.arange(n_classes)),
            np.bincount(label, minlength=n_classes) > 0,
        )

    def overlap(self, t: np.ndarray, margin: float) -> np.ndarray:
        """Per class, by how much its rows fail in times ``t`` (at most 0: they hold;
        ``-inf``: no rows)."""
        n = len(self.start)
        if not len(self.cls):
            return np.full(n, -np.inf)
        first = t[self.n1] + self.l1 * (t[self.n1 + 1] - t[self.n1])
        second = t[self.n2] + self.l2 * (t[self.n2 + 1] - t[self.n2])
        worst = np.maximum.reduceat(first + margin - second, np.minimum(self.start, len(first) - 1))
        return np.where(self.present, worst, -np.inf)

    def of_class(self, c: int) -> slice:
        end = self.start[c + 1] if c + 1 < len(self.start) else len(self.cls)
        return slice(int(self.start[c]), int(end))


@dataclass(frozen=True)
class ExactRows:
    """Both ways round of every rectangle of :func:`agvcoord.solve.conflicts.rectangles`:
    ``a_first`` holds ``T_a(p2) + margin <= T_b(q1)``, ``b_first`` ``T_b(q2) + margin <=
    T_a(p1)``, in boundary times (the nodes of the relaxation's constraint graph)."""

    a_first: OrderRows
    b_first: OrderRows

    @classmethod
    def of(
        cls,
        graph: ConstraintGraph,
        lengths: list[np.ndarray],
        rects: Rectangles,
        zones: list[Zone],
        classes: ZoneClasses,
    ) -> ExactRows:
        table, pair_keys, i_pair, i_row, q1, q2, group = rects
        keys = np.asarray(pair_keys, dtype=int).reshape(-1, 2)
        a, b = keys[i_pair, 0], keys[i_pair, 1]
        p1, p2 = table.row_p1[i_row], table.row_p2[i_row]
        at = [np.concatenate(([0.0], np.cumsum(d))) for d in lengths]

        def corner(who: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """The segment's start node and the fraction of it at ``p`` on ``who``'s path."""
            node = np.zeros(len(p), dtype=int)
            frac = np.zeros(len(p))
            for i in np.unique(who).tolist():
                mine = who == i
                k = np.searchsorted(at[i], p[mine] - POSITION_TOL, side="right") - 1
                k = np.clip(k, 0, len(lengths[i]) - 1)
                node[mine] = graph.base[i] + k
                frac[mine] = np.clip((p[mine] - at[i][k]) / lengths[i][k], 0.0, 1.0)
            return node, frac

        class_of_group: dict[int, int] = {}
        for z in zones:
            class_of_group.setdefault(z.group, classes.label[z.index])
        label = np.array([class_of_group[int(g)] for g in group.tolist()], dtype=int)
        n = len(classes.fixed)
        na1, la1 = corner(a, p1)
        na2, la2 = corner(a, p2)
        nb1, lb1 = corner(b, q1)
        nb2, lb2 = corner(b, q2)
        return cls(
            OrderRows.of(na2, la2, nb1, lb1, label, n), OrderRows.of(nb2, lb2, na1, la1, label, n)
        )

    def overlaps(self, t: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Per class, how far ``a`` first and ``b`` first are from holding in times ``t``."""
        return self.a_first.overlap(t, margin), self.b_first.overlap(t, margin)

    def has(self, c: int) -> bool:
        """Whether class ``c`` has rectangles."""
        return bool(self.a_first.present[c] or self.b_first.present[c])


class _Program:
    """The linear program of decided orders over boundary times, kept in one HiGHS model.

    A class's rows join the model the first time it is decided; after that, changing the
    decision only changes row bounds, so HiGHS starts each solve from the basis of the one
    before.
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
        h.setOptionValue("presolve", "off")  # small and re-solved warm: presolve only costs
        n = graph.size
        col_hi = np.full(n, highspy.kHighsInf)
        col_hi[graph.starts] = 0.0
        cost = np.zeros(n)
        cost[last] = 1.0
        h.addVars(n, np.zeros(n), col_hi)
        h.changeColsCost(n, np.arange(n, dtype=np.int32), cost)
        # segments: d / v_max <= T(k+1) - T(k) <= d / v_min
        tails = np.concatenate([graph.base[i] + np.arange(len(x)) for i, x in enumerate(lo)])
        n_seg = len(tails)
        h.addRows(
            n_seg,
            np.concatenate(lo),
            np.minimum(np.concatenate(hi), highspy.kHighsInf),
            2 * n_seg,
            np.arange(0, 2 * n_seg, 2, dtype=np.int32),
            np.stack((tails, tails + 1), axis=1).reshape(-1).astype(np.int32),
            np.tile([-1.0, 1.0], n_seg),
        )
        self.n_rows = n_seg
        self.rows = rows
        self.margin = margin
        self.inf = highspy.kHighsInf
        self.optimal = highspy.HighsModelStatus.kOptimal
        self.infeasible = highspy.HighsModelStatus.kInfeasible
        self.solves = 0
        #: per class in the model, its rows of a first and of b first
        self.placed: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.active: dict[int, int] = {}

    def _place(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """Add class ``c``'s rows (free) to the model: those of ``a`` first, of ``b`` first."""
        out = []
        for way in (self.rows.a_first, self.rows.b_first):
            k = way.of_class(c)
            n1, l1, n2, l2 = way.n1[k], way.l1[k], way.n2[k], way.l2[k]
            count = len(n1)
            self.highs.addRows(
                count,
                np.full(count, -self.inf),
                np.full(count, self.inf),
                4 * count,
                np.arange(0, 4 * count, 4, dtype=np.int32),
                np.stack((n1, n1 + 1, n2, n2 + 1), axis=1).reshape(-1).astype(np.int32),
                np.stack((1.0 - l1, l1, -(1.0 - l2), -l2), axis=1).reshape(-1),
            )
            out.append(np.arange(self.n_rows, self.n_rows + count, dtype=np.int32))
            self.n_rows += count
        self.placed[c] = (out[0], out[1])
        return self.placed[c]

    def solve(self, decided: dict[int, int], broken: list[int]) -> tuple[float, np.ndarray] | None:
        """The optimum of the decided orders' rows and its times; None: no schedule.

        Rows are enforced lazily: first those of the ``broken`` classes (decided orders the
        caller's times break) and of the classes enforced before that are still decided as
        they were; then, while the optimum breaks another decided order, that one's too.
        """
        enforce = {c: y for c, y in self.active.items() if decided.get(c) == y}
        enforce.update({c: decided[c] for c in broken})
        keys = np.fromiter(decided, dtype=int, count=len(decided))
        ys = np.fromiter(decided.values(), dtype=int, count=len(decided))
        while True:
            self._enforce(enforce)
            status = self._run()
            if status == self.infeasible:
                return None
            t = np.asarray(self.highs.getSolution().col_value, dtype=float)
            over_a, over_b = self.rows.overlaps(t, self.margin)
            fails = np.where(ys == 1, over_a[keys], over_b[keys]) > OVERLAP_TOL
            more = [int(c) for c in keys[fails] if int(c) not in enforce]
            if not more:
                return float(self.highs.getInfo().objective_function_value), t
            enforce.update({c: decided[c] for c in more})

    def _run(self) -> object:
        """Solve from the last basis; when that ends neither optimal nor infeasible (HiGHS
        says "Unknown" where a warm start of an infeasible program loses its way), once
        more from scratch."""
        for cold in (False, True):
            if cold:
                self.highs.clearSolver()
            self.solves += 1
            self.highs.run()
            status = self.highs.getModelStatus()
            if status in (self.optimal, self.infeasible):
                return status
        raise SolverError(
            "HiGHS could not solve a linear program of the search with exact times: "
            + self.highs.modelStatusToString(status)
        )

    def _enforce(self, enforce: dict[int, int]) -> None:
        """Bound the rows of exactly these classes' orders; free every other row."""
        changed: list[np.ndarray] = []
        uppers: list[np.ndarray] = []
        for c in set(self.active) | set(enforce):
            want, have = enforce.get(c), self.active.get(c)
            if want == have or not self.rows.has(c):
                continue
            a_rows, b_rows = self.placed.get(c) or self._place(c)
            changed += [a_rows, b_rows]
            uppers += [
                np.full(len(a_rows), -self.margin if want == 1 else self.inf),
                np.full(len(b_rows), -self.margin if want == 0 else self.inf),
            ]
        self.active = {c: y for c, y in enforce.items() if self.rows.has(c)}
        if changed:
            idx = np.concatenate(changed).astype(np.int32)
            # in highspy since 1.7, missing from its type stubs (1.16)
            self.highs.changeRowsBounds(  # type: ignore[attr-defined]
                len(idx), idx, np.full(len(idx), -self.inf), np.concatenate(uppers)
            )


def binding_rows(
    group: np.ndarray, n1: np.ndarray, l1: np.ndarray, n2: np.ndarray, l2: np.ndarray
) -> np.ndarray:
    """Indices of the rows ``(1 - l1) t[n1] + l1 t[n1+1] - (1 - l2) t[n2] - l2 t[n2+1] <= c``
    (one ``c`` per ``group``) that no other row implies on its own.

    Rows of one group and the same two segments differ in ``(l1, l2)`` only, and time only
    grows along a segment: a row with a later point on the first segment (``l1`` at least
    as large) and an earlier one on the second (``l2`` at most as large) implies it.
    """
    if not len(group):
        return np.zeros(0, dtype=int)
    order = np.lexsort((l2, -l1, n2, n1, group))
    g, a, b = group[order], n1[order], n2[order]
    new = np.concatenate(([True], (g[1:] != g[:-1]) | (a[1:] != a[:-1]) | (b[1:] != b[:-1])))
    # The running minimum of l2 within each run of one (group, n1, n2), with l1 falling:
    # lifting every run above all later ones makes one running minimum restart at each run.
    run = np.cumsum(new) - 1
    lifted = l2[order] + 2.0 * (run[-1] - run)
    before = np.concatenate(([np.inf], np.minimum.accumulate(lifted)[:-1]))
    return np.sort(order[new | (lifted < before)])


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
    members = classes.members(relaxed_zones)
    last = np.array([relaxation.base[i] + len(x) for i, x in enumerate(lo)], dtype=int)
    program: _Program | None = None
    nodes = 0

    def relaxed_times(decided: dict[int, int], below: np.ndarray | None) -> np.ndarray | None:
        t, _ = relaxation.earliest_of(*classes.decided_zones(decided), margin, below)
        return t

    best_value = incumbent[0] if incumbent is not None else np.inf
    best_orders = dict(incumbent[1]) if incumbent is not None else None
    best_times: np.ndarray | None = None

    def worse(value: float) -> bool:
        return value >= best_value - PRUNE_RTOL * max(1.0, abs(best_value))

    # Implications between classes (``classes.edges``) only come from segment zones: the
    # geometry model's zones that must agree already share a group, and so a class.
    root = {c: int(y) for c, y in enumerate(classes.fixed) if y is not None}
    counter = itertools.count()
    heap: list[tuple[float, int, dict[int, int], np.ndarray | None]] = [
        (root_bound, next(counter), root, None)
    ]
    stopped = False
    eager_after = EAGER_AFTER * sum(y is None for y in classes.fixed)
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
        if nodes > eager_after or not np.isfinite(apart).any():
            keys = np.fromiter(decided, dtype=int, count=len(decided))
            ys = np.fromiter(decided.values(), dtype=int, count=len(decided))
            broken = np.where(ys == 1, over_a[keys], over_b[keys]) > OVERLAP_TOL
            if broken.any():
                # The relaxation forgave a decided order: its exact program decides.
                if program is None:
                    program = _Program(relaxation, lo, hi, last, rows, margin)
                solved = program.solve(decided, keys[broken].tolist())
                if solved is None:
                    continue
                bound, times = max(bound, solved[0]), solved[1]
                if worse(bound):
                    continue
                over_a, over_b = rows.overlaps(times, margin)
                need = np.minimum(over_a, over_b)
                apart = np.where(open_ & (need > OVERLAP_TOL), need, -np.inf)
        if not np.isfinite(apart).any():
            implied = {int(c): 1 if over_a[c] <= over_b[c] else 0 for c in np.flatnonzero(open_)}
            best_value, best_orders, best_times = (
                bound,
                class_orders({**decided, **implied}, members),
                times,
            )
            continue
        pick = int(np.argmax(apart))
        for y in (1, 0):
            heapq.heappush(heap, (bound, next(counter), {**decided, pick: y}, t))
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
