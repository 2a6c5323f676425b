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

import numpy as np
import scipy.sparse as sp

from agvcoord.deadline import Deadline
from agvcoord.documents import native_stdout_silenced
from agvcoord.ordering import Orders, SearchOutcome, zone_classes
from agvcoord.problem import Variables, horizon, objective_vector, order_row
from agvcoord.snapshot import Snapshot
from agvcoord.zones import Zone

#: Relative gap at which HiGHS may call a solution optimal.
MIP_REL_GAP = 1e-7


def _time_bounds(
    snapshot: Snapshot, variables: Variables, cap: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Earliest and latest time of every path boundary [s]."""
    early, late = [], []
    for i, v in enumerate(snapshot.vehicles):
        early.append(np.concatenate(([0.0], np.cumsum(v.d / v.v_hi))))
        steps = v.d / v.v_lo + np.array(
            [cap if (i, k) in variables.wait_cols else 0.0 for k in range(len(v.path))]
        )
        late.append(np.concatenate(([0.0], np.cumsum(steps))))
    return early, late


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


def solve_milp(
    snapshot: Snapshot,
    zones: list[Zone],
    forced: Orders,
    variables: Variables,
    objective: str = "agv-time",
    margin: float = 0.0,
    time_limit: float = 10.0,
    deadline: Deadline | None = None,
) -> SearchOutcome:
    """Find the best orders of all zones (``forced`` ones fixed) with HiGHS.

    ``deadline``, when given, replaces ``time_limit`` [s] from now: it bounds building the
    program (looked at between zone classes) and HiGHS (given what is left of it).
    """
    from scipy.optimize import Bounds, LinearConstraint, milp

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
    cap = horizon(snapshot, zones, margin)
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
                arc = margin - z.slack(first)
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
    options = {
        "time_limit": max(deadline.remaining(), 1e-3),
        "mip_rel_gap": MIP_REL_GAP,
        "disp": False,
    }
    with native_stdout_silenced():
        res = milp(
            c_vec,
            integrality=integrality,
            bounds=Bounds(lb, ub),
            constraints=constraints,
            options=options,
        )
        if res.status not in (0, 1, 2):
            # HiGHS reported a solve error (seen on rare random instances): once more
            # without presolve, which is where such errors arise, before giving up.
            res = milp(
                c_vec,
                integrality=integrality,
                bounds=Bounds(lb, ub),
                constraints=constraints,
                options={**options, "presolve": False},
            )
    seconds = time.perf_counter() - start
    if res.status == 1:  # HiGHS: time limit (or iteration limit) reached
        deadline.note("search")
    bound = getattr(res, "mip_dual_bound", None)
    bound = float(bound) if bound is not None and np.isfinite(bound) else -np.inf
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
        if res.status == 0:
            return SearchOutcome(
                "milp", "optimal", orders, float(res.fun), float(res.fun), seconds, 0, message
            )
        return SearchOutcome("milp", "feasible", orders, float(res.fun), bound, seconds, 0, message)
    if res.status == 2:
        return SearchOutcome("milp", "infeasible", None, np.inf, np.inf, seconds, 0, message)
    return SearchOutcome("milp", "unknown", None, np.inf, bound, seconds, 0, message)
