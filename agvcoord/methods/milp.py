"""The order search as a mixed-integer linear program, solved by HiGHS (scipy): ``--method milp``.

One binary ``y_z`` per zone whose order the start positions leave open: ``y_z = 1`` puts the
zone's vehicle ``a`` first. With big-M constants taken from the earliest and latest times each
boundary can be passed, the two ways of eq. 14 become

    T_a(exit) - T_b(enter) + margin <= M_ab (1 - y_z)
    T_b(exit) - T_a(enter) + margin <= M_ba y_z

HiGHS proves optimality to a relative gap of ``MIP_REL_GAP``, or infeasibility; when its time
limit stops it first, the best orders found and the dual bound are returned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from agvcoord.deadline import Deadline
from agvcoord.methods import Traits
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.conflicts import POSITION_TOL, Rectangles
from agvcoord.solve.free_flow import free_flow_times
from agvcoord.solve.native import native_stdout_silenced
from agvcoord.solve.objective import objective_vector
from agvcoord.solve.ordering import Orders, zone_classes
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.problem import Variables, horizon, order_row
from agvcoord.solve.search import search, search_result
from agvcoord.solve.state import SolveState
from agvcoord.solve.zones import Zone

TRAITS = Traits(preload=("scipy.optimize", "highspy"))

#: Relative gap at which HiGHS may call a solution optimal.
MIP_REL_GAP = 1e-7


def solve(state: SolveState) -> Result:
    """HiGHS's best orders and their schedule, verified: on ``geometry`` zones the program
    with exact times alone (:func:`exact_times`), else :func:`solve_milp`."""
    if state.rects is not None:
        return search_result(state, exact_times(state, state.search_budget()))
    return search_result(state, search(state, [order_search]))


def order_search(
    state: SolveState, deadline: Deadline, cutoff: float | None = None
) -> SearchOutcome:
    """:func:`solve_milp` on the state's zones."""
    o = state.options
    return solve_milp(
        state.snapshot,
        state.zones,
        state.forced,
        state.variables,
        o.objective,
        o.time_margin,
        o.time_limit,
        deadline=deadline,
    )


def exact_times(state: SolveState, deadline: Deadline, method: str = "milp") -> SearchOutcome:
    """:func:`solve_geometry_milp` on the state's ``geometry`` zones, its summary recorded
    among the state's searches (as ``method``)."""
    o = state.options
    out = solve_geometry_milp(
        state.snapshot,
        state.zones,
        state.rects,
        state.forced,
        state.variables,
        o.objective,
        o.time_margin,
        deadline,
        method=method,
    )
    state.searches.append(out.summary())
    return out


def _time_bounds(
    snapshot: Snapshot, variables: Variables, cap: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Earliest and latest time of every path boundary [s]."""
    late = []
    for i, v in enumerate(snapshot.vehicles):
        steps = v.d / v.v_min + np.array(
            [cap if (i, k) in variables.wait_cols else 0.0 for k in range(len(v.path))]
        )
        late.append(np.concatenate(([0.0], np.cumsum(steps))))
    return free_flow_times(snapshot), late


def _pareto(rows: list[tuple[int, int, float, Zone]]) -> list[Zone]:
    """Zones whose order row is not implied by another's: ``(exit of first, enter of second,
    slack)``.

    With the same order, ``T_f(exit) + margin - slack <= T_s(enter)`` for a later exit, an
    earlier enter and a smaller slack implies it for an earlier exit, a later enter and a
    larger slack: only the extremes need a row.
    """
    keep = []
    for ex, en, sl, z in rows:
        if not any(
            (ex2 >= ex and en2 <= en and sl2 <= sl) and (ex2, en2, sl2) != (ex, en, sl)
            for ex2, en2, sl2, _ in rows
        ):
            keep.append(z)
    seen: set[tuple[int, int, float]] = set()
    out = []
    for z, key in ((z, (ex, en, sl)) for ex, en, sl, z in rows if z in keep):
        if key not in seen:
            seen.add(key)
            out.append(z)
    return out


@dataclass(frozen=True)
class MipAnswer:
    """What one HiGHS run of a program gives, in the terms of ``scipy.optimize.milp``:
    ``status`` 0 optimal, 1 stopped by the time limit, 2 infeasible, 4 another end; ``x``
    and ``fun`` the best solution found (HiGHS's incumbent when the limit stopped it)."""

    status: int
    x: np.ndarray | None
    fun: float
    message: str


def _highs(
    c: np.ndarray,
    integrality: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    constraints: list[Any],
    deadline: Deadline,
) -> tuple[MipAnswer, float]:
    """HiGHS on one program within the deadline: its answer and proven dual bound.

    HiGHS gets the deadline's remaining time as its own time limit and a callback that
    interrupts it when the deadline passes (the deadline's clock, which HiGHS's timer is
    not); where either stops it with an incumbent, the incumbent is the answer. Its
    feasibility-jump heuristic is off: it looks at neither (measured on 24 AGVs of Demo-01
    with waiting: 1.7 s past a time limit of 0.5 s, finding nothing). A HiGHS solve error
    (seen on rare random instances) gets one more try without presolve, where such errors
    arise, in what is left of the deadline; a time limit is noted on the deadline.
    """
    import highspy

    A = sp.vstack([k.A for k in constraints]).tocsr() if constraints else None
    h = highspy.Highs()
    lp = highspy.HighsLp()
    lp.num_col_ = len(c)
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.maximum(lb, -highspy.kHighsInf)
    lp.col_upper_ = np.minimum(ub, highspy.kHighsInf)
    if A is not None:
        low = np.concatenate([np.broadcast_to(k.lb, k.A.shape[0]) for k in constraints])
        high = np.concatenate([np.broadcast_to(k.ub, k.A.shape[0]) for k in constraints])
        lp.num_row_ = A.shape[0]
        lp.row_lower_ = np.maximum(low, -highspy.kHighsInf)
        lp.row_upper_ = np.minimum(high, highspy.kHighsInf)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.num_col_ = len(c)
        lp.a_matrix_.num_row_ = A.shape[0]
        lp.a_matrix_.start_ = A.indptr
        lp.a_matrix_.index_ = A.indices
        lp.a_matrix_.value_ = A.data
    kinds = highspy.HighsVarType
    lp.integrality_ = [kinds.kInteger if v else kinds.kContinuous for v in integrality]
    h.setOptionValue("output_flag", False)
    h.setOptionValue("mip_rel_gap", MIP_REL_GAP)
    # absent before HiGHS 1.10, which does not run it; setting an unknown option is harmless
    h.setOptionValue("mip_heuristic_run_feasibility_jump", False)

    def interrupt(event: Any) -> None:
        if deadline.expired():
            event.interrupt()

    if hasattr(h, "cbMipInterrupt"):  # highspy >= 1.8
        h.cbMipInterrupt.subscribe(interrupt)
    h.passModel(lp)
    stopped = {
        highspy.HighsModelStatus.kTimeLimit,
        highspy.HighsModelStatus.kInterrupt,
        highspy.HighsModelStatus.kIterationLimit,
        highspy.HighsModelStatus.kSolutionLimit,
    }
    with native_stdout_silenced():
        for presolve in ("choose", "off"):
            h.setOptionValue("presolve", presolve)
            h.setOptionValue("time_limit", max(deadline.remaining(), 1e-3))
            h.run()
            model = h.getModelStatus()
            if model == highspy.HighsModelStatus.kOptimal:
                status = 0
            elif model == highspy.HighsModelStatus.kInfeasible:
                status = 2
            elif model in stopped or deadline.expired():
                status = 1
            else:
                status = 4
                continue
            break
    info = h.getInfo()
    message = h.modelStatusToString(model)
    x, fun = None, np.inf
    if status in (0, 1) and info.primal_solution_status == 2:  # kSolutionStatusFeasible
        x = np.asarray(h.getSolution().col_value, dtype=float)
        fun = float(info.objective_function_value)
    if status == 1:
        deadline.note("search")
    bound = float(info.mip_dual_bound) if status in (0, 1) else -np.inf
    answer = MipAnswer(status, x, fun, message)
    return answer, bound if np.isfinite(bound) else -np.inf


def _outcome(
    method: str,
    res: Any,
    bound: float,
    seconds: float,
    detail: str,
    orders: Orders | None = None,
    x: np.ndarray | None = None,
) -> SearchOutcome:
    """The outcome of a HiGHS run (see :func:`_highs`): ``orders`` (and the columns ``x``)
    read from its solution when it has one, optimal when HiGHS proved it."""
    if orders is not None:
        value = float(res.fun)
        if res.status == 0:
            return SearchOutcome(method, "optimal", orders, value, value, seconds, 0, detail, x)
        return SearchOutcome(method, "feasible", orders, value, bound, seconds, 0, detail, x)
    if res.status == 2:
        return SearchOutcome(method, "infeasible", None, np.inf, np.inf, seconds, 0, detail)
    return SearchOutcome(method, "unknown", None, np.inf, bound, seconds, 0, detail)


def solve_milp(
    snapshot: Snapshot,
    zones: list[Zone],
    forced: Orders,
    variables: Variables,
    objective: str = "agv-time",
    time_margin: float = 0.0,
    time_limit: float = 10.0,
    deadline: Deadline | None = None,
) -> SearchOutcome:
    """Find the best orders of all zones (``forced`` ones fixed) with HiGHS.

    ``deadline``, when given, replaces ``time_limit`` [s] from now: it bounds building the
    program (looked at between zone classes) and HiGHS (given what is left of it).
    """
    from scipy.optimize import LinearConstraint

    start = time.perf_counter()
    deadline = Deadline.coerce(deadline, time_limit)

    def out_of_time() -> SearchOutcome:
        return SearchOutcome(
            "milp",
            "unknown",
            None,
            np.inf,
            -np.inf,
            time.perf_counter() - start,
            0,
            "stopped by the time limit while building the program",
        )

    classes = zone_classes(zones, forced)
    if classes is None:
        return SearchOutcome(
            "milp",
            "infeasible",
            None,
            np.inf,
            np.inf,
            time.perf_counter() - start,
            0,
            "the forced orders contradict each other",
        )
    cap = horizon(snapshot, zones, time_margin)
    early, late = _time_bounds(snapshot, variables, cap)
    c_cont = objective_vector(variables, objective)
    n_cont = len(c_cont)
    free_classes = [c for c, f in enumerate(classes.fixed) if f is None]
    column = {c: n_cont + j for j, c in enumerate(free_classes)}
    n = n_cont + len(free_classes)
    lb = np.concatenate(
        (variables.lb, [0.0] if objective == "clearing-time" else [], np.zeros(len(free_classes)))
    )
    ub_z = [cap * len(snapshot.vehicles)] if objective == "clearing-time" else []
    ub = np.concatenate((variables.ub, ub_z, np.ones(len(free_classes))))
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    rhs: list[float] = []

    def add(rc: list[int], rv: list[float], bound: float) -> None:
        rows.extend([len(rhs)] * len(rc))
        cols.extend(rc)
        vals.extend(rv)
        rhs.append(bound)

    members: dict[int, list[Zone]] = {}
    for z in zones:
        members.setdefault(classes.label[z.index], []).append(z)
    for c, group in members.items():
        if deadline.check("search"):
            return out_of_time()
        fixed = classes.fixed[c]
        for side in ("a", "b"):
            if fixed is not None and fixed != (1 if side == "a" else 0):
                continue
            firsts = [getattr(z, side) for z in group]
            needed = _pareto(
                [
                    (z.exit_boundary(f), z.enter_boundary(z.other(f)), z.slack(f), z)
                    for z, f in zip(group, firsts, strict=True)
                ]
            )
            for z in needed:
                first = getattr(z, side)
                second = z.other(first)
                rc, rv = order_row(variables, z, first)
                arc = time_margin - z.slack(first)
                if fixed is not None:
                    add(rc, rv, -arc)
                    continue
                big = max(
                    0.0,
                    late[first][z.exit_boundary(first)]
                    - early[second][z.enter_boundary(second)]
                    + arc,
                )
                if side == "a":  # binding when y = 1
                    add([*rc, column[c]], [*rv, big], big - arc)
                else:  # binding when y = 0
                    add([*rc, column[c]], [*rv, -big], -arc)
    for later, earlier in classes.edges:
        if later in column and earlier in column:
            add([column[later], column[earlier]], [1.0, -1.0], 0.0)
    if objective == "clearing-time":
        for i, v in enumerate(snapshot.vehicles):
            rc, rv = variables.time_row(i, len(v.path))
            add([*rc, variables.n], [*rv, -1.0], 0.0)
    c_vec = np.concatenate((c_cont, np.zeros(len(free_classes))))
    integrality = np.concatenate((np.zeros(n_cont), np.ones(len(free_classes))))
    constraints = []
    if rhs:
        A = sp.csr_matrix((vals, (rows, cols)), shape=(len(rhs), n))
        constraints.append(LinearConstraint(A, -np.inf, np.array(rhs)))
    if deadline.check("search"):
        return out_of_time()
    res, bound = _highs(c_vec, integrality, lb, ub, constraints, deadline)
    seconds = time.perf_counter() - start
    message = f"{res.message} ({len(zones)} zones, {len(free_classes)} binaries)"
    if res.x is not None and res.status in (0, 1):
        orders: Orders = {}
        for z in zones:
            cls = classes.label[z.index]
            y = (
                classes.fixed[cls]
                if classes.fixed[cls] is not None
                else int(res.x[column[cls]] > 0.5)
            )
            orders[z.index] = z.a if y == 1 else z.b
        return _outcome("milp", res, bound, seconds, message, orders)
    return _outcome("milp", res, bound, seconds, message)


def solve_geometry_milp(
    snapshot: Snapshot,
    zones: list[Zone],
    rects: Rectangles,
    forced: Orders,
    variables: Variables,
    objective: str = "agv-time",
    time_margin: float = 0.0,
    deadline: Deadline | None = None,
    method: str = "milp",
) -> SearchOutcome:
    """The ``geometry`` model with exact times, as one mixed-integer program (HiGHS).

    One binary per connected conflict left open by the start positions (``y = 1``: its
    ``a`` first), a time column per path boundary (``tau_i(k+1) = tau_i(k) + w_ik + d_ik
    phi_ik``), and per rectangle ``[p1, p2] x [q1, q2]`` of :func:`agvcoord.solve.conflicts.
    rectangles` its two orders with the times inside segments written exactly (one speed per
    segment makes them linear: ``T(p) = tau(k) + w + (p - start) phi``, leaving a point after
    any wait at its segment's start, reaching one before it):

        T_a(p2) - T_b(q1) + margin <= M (1 - y)        T_b(q2) - T_a(p1) + margin <= M y

    It is the model the order search bounds from both sides (``relaxed``), so its optimum is
    the one ``exact`` proves; it uses none of the order code.
    """
    from scipy.optimize import LinearConstraint

    start = time.perf_counter()
    deadline = Deadline.coerce(deadline, 10.0)
    table, pair_keys, i_pair, i_row, q1, q2, group = rects
    vehicles = snapshot.vehicles
    n_var = variables.n
    sizes = [len(v.path) for v in vehicles]
    node_base = n_var + np.concatenate(([0], np.cumsum([m + 1 for m in sizes])))[:-1]
    n_nodes = sum(m + 1 for m in sizes)
    first_of_group: dict[int, int] = {}
    for z in zones:
        if z.index in forced:
            first_of_group[z.group] = 1 if forced[z.index] == z.a else 0
    groups = sorted(set(group.tolist()))
    free = [g for g in groups if g not in first_of_group]
    y_col = {g: n_var + n_nodes + j for j, g in enumerate(free)}
    n = n_var + n_nodes + len(free) + (1 if objective == "clearing-time" else 0)
    cap = horizon(snapshot, zones, time_margin)
    big = cap + time_margin
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    eq_rhs: list[float] = []
    eq_rows, eq_cols, eq_vals = [], [], []
    # tau_i(0) = 0; tau_i(k+1) - tau_i(k) - d phi - w = 0
    r = 0
    for i, v in enumerate(vehicles):
        eq_rows.append(r)
        eq_cols.append(int(node_base[i]))
        eq_vals.append(1.0)
        eq_rhs.append(0.0)
        r += 1
        base = int(variables.offsets[i])
        for k in range(len(v.path)):
            eq_rows += [r, r, r]
            eq_cols += [int(node_base[i]) + k + 1, int(node_base[i]) + k, base + k]
            eq_vals += [1.0, -1.0, -float(v.d[k])]
            col = variables.wait_cols.get((i, k))
            if col is not None:
                eq_rows.append(r)
                eq_cols.append(col)
                eq_vals.append(-1.0)
            eq_rhs.append(0.0)
            r += 1
    keys = np.asarray(pair_keys, dtype=int)
    a = keys[i_pair, 0]
    b = keys[i_pair, 1]
    p1, p2 = table.row_p1[i_row], table.row_p2[i_row]
    at = [np.concatenate(([0.0], np.cumsum(v.d))) for v in vehicles]

    def time_terms(
        who: np.ndarray, p: np.ndarray, leaving: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per rectangle, up to three ``(column, value)`` terms of ``T_who(p)``."""
        k = np.zeros(len(p), dtype=int)
        inside = np.zeros(len(p))
        wait = np.full(len(p), -1, dtype=int)
        phi = np.zeros(len(p), dtype=int)
        for i in np.unique(who):
            mine = who == i
            ki = np.clip(
                np.searchsorted(at[i], p[mine] - POSITION_TOL, side="right") - 1, 0, sizes[i] - 1
            )
            if not leaving:  # reaching a segment's start is its boundary time, before a wait
                ki = np.clip(
                    np.searchsorted(at[i], p[mine] + POSITION_TOL, side="right") - 1,
                    0,
                    sizes[i] - 1,
                )
            k[mine] = ki
            inside[mine] = np.maximum(p[mine] - at[i][ki], 0.0)
            phi[mine] = int(variables.offsets[i]) + ki
            for n_, kk in zip(np.flatnonzero(mine), ki.tolist(), strict=True):
                col = variables.wait_cols.get((int(i), kk))
                if col is not None and (leaving or inside[n_] > POSITION_TOL):
                    wait[n_] = col
        node = node_base[who] + k
        return node, phi, inside, wait

    def add_rows(
        first: np.ndarray,
        leave_p: np.ndarray,
        second: np.ndarray,
        reach_q: np.ndarray,
        y: np.ndarray,
        y_sign: float,
        rhs: np.ndarray,
    ) -> None:
        n1, f1, d1, w1 = time_terms(first, leave_p, True)
        n2, f2, d2, w2 = time_terms(second, reach_q, False)
        count = len(first)
        idx = np.arange(count)
        parts = [
            (idx, n1, np.ones(count)),
            (idx, f1, d1),
            (idx, n2, -np.ones(count)),
            (idx, f2, -d2),
        ]
        has = w1 >= 0
        parts.append((idx[has], w1[has], np.ones(int(has.sum()))))
        has = w2 >= 0
        parts.append((idx[has], w2[has], -np.ones(int(has.sum()))))
        has = y >= 0
        parts.append((idx[has], y[has], np.full(int(has.sum()), y_sign * big)))
        offset = sum(len(x) for x in ub_parts)
        for rr, cc, vv in parts:
            rows.append(rr + offset)
            cols.append(cc)
            vals.append(vv)
        ub_parts.append(rhs)

    ub_parts: list[np.ndarray] = []
    fixed = np.array([first_of_group.get(int(g), -1) for g in group], dtype=int)
    ycol = np.array([y_col.get(int(g), -1) for g in group], dtype=int)
    a_side = fixed != 0  # a first is possible (free, or forced that way)
    b_side = fixed != 1
    # a first (binding when y = 1): T_a(p2) - T_b(q1) + big y <= big - margin
    m = a_side
    add_rows(
        a[m],
        p2[m],
        b[m],
        q1[m],
        ycol[m],
        1.0,
        np.where(ycol[m] >= 0, big - time_margin, -time_margin),
    )
    # b first (binding when y = 0): T_b(q2) - T_a(p1) - big y <= -margin
    m = b_side
    add_rows(b[m], q2[m], a[m], p1[m], ycol[m], -1.0, np.full(int(m.sum()), -time_margin))
    n_ub = sum(len(x) for x in ub_parts)
    A_ub = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_ub, n)
    )
    A_eq = sp.csr_matrix((eq_vals, (eq_rows, eq_cols)), shape=(len(eq_rhs), n))
    c = np.zeros(n)
    lb = np.zeros(n)
    ub = np.full(n, np.inf)
    lb[:n_var], ub[:n_var] = variables.lb, variables.ub
    lb[n_var : n_var + n_nodes], ub[n_var : n_var + n_nodes] = 0.0, cap
    lb[n_var + n_nodes : n_var + n_nodes + len(free)] = 0.0
    ub[n_var + n_nodes : n_var + n_nodes + len(free)] = 1.0
    ends = [int(node_base[i]) + sizes[i] for i in range(len(vehicles))]
    constraints = [
        LinearConstraint(A_ub, -np.inf, np.concatenate(ub_parts)),
        LinearConstraint(A_eq, np.array(eq_rhs), np.array(eq_rhs)),
    ]
    if objective == "clearing-time":
        c[-1] = 1.0
        ub[-1] = cap * len(vehicles)
        A_z = sp.csr_matrix(
            (
                [1.0] * len(ends) + [-1.0] * len(ends),
                (list(range(len(ends))) * 2, ends + [n - 1] * len(ends)),
            ),
            shape=(len(ends), n),
        )
        constraints.append(LinearConstraint(A_z, -np.inf, 0.0))
    else:
        c[ends] = 1.0
    integrality = np.zeros(n)
    integrality[n_var + n_nodes : n_var + n_nodes + len(free)] = 1
    if deadline.check("search"):
        return SearchOutcome(method, "unknown", None, np.inf, -np.inf, time.perf_counter() - start)
    res, bound = _highs(c, integrality, lb, ub, constraints, deadline)
    seconds = time.perf_counter() - start
    detail = f"{res.message} (exact times: {len(group)} rectangles, {len(free)} binaries)"
    if res.x is not None and res.status in (0, 1):
        orders: Orders = {}
        for z in zones:
            y = first_of_group.get(z.group)
            if y is None:
                y = int(res.x[y_col[z.group]] > 0.5)
            orders[z.index] = z.a if y == 1 else z.b
        # HiGHS keeps bounds to its feasibility tolerance (1e-7): a speed of 1.5000014 for
        # a limit of 1.5 is the limit
        x = np.clip(np.asarray(res.x[:n_var], dtype=float), variables.lb, variables.ub)
        return _outcome(method, res, bound, seconds, detail, orders, x)
    return _outcome(method, res, bound, seconds, detail)
