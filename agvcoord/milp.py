"""The exact order search as a mixed-integer linear program, solved by HiGHS (scipy).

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

from agvcoord.documents import stdout_to_stderr
from agvcoord.ordering import Orders, SearchOutcome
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


def solve_milp(
    snapshot: Snapshot,
    zones: list[Zone],
    forced: Orders,
    variables: Variables,
    objective: str = "agv-time",
    margin: float = 0.0,
    time_limit: float = 10.0,
) -> SearchOutcome:
    """Find the best orders of all zones (``forced`` ones fixed) with HiGHS."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    start = time.perf_counter()
    cap = horizon(snapshot, zones, margin)
    early, late = _time_bounds(snapshot, variables, cap)
    c_cont = objective_vector(variables, objective)
    n_cont = len(c_cont)
    free = [z for z in zones if z.index not in forced]
    n = n_cont + len(free)
    lb = np.concatenate(
        (variables.lb, [0.0] if objective == "clearing-time" else [], np.zeros(len(free)))
    )
    ub_z = [cap * len(snapshot.vehicles)] if objective == "clearing-time" else []
    ub = np.concatenate((variables.ub, ub_z, np.ones(len(free))))
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    rhs: list[float] = []

    def add(rc: list[int], rv: list[float], bound: float) -> None:
        rows.extend([len(rhs)] * len(rc))
        cols.extend(rc)
        vals.extend(rv)
        rhs.append(bound)

    for zi, first in forced.items():
        rc, rv = order_row(variables, zones[zi], first)
        add(rc, rv, -margin)
    for j, z in enumerate(free):
        y = n_cont + j
        big_ab = max(
            0.0, late[z.a][z.exit_boundary(z.a)] - early[z.b][z.enter_boundary(z.b)] + margin
        )
        big_ba = max(
            0.0, late[z.b][z.exit_boundary(z.b)] - early[z.a][z.enter_boundary(z.a)] + margin
        )
        rc, rv = order_row(variables, z, z.a)
        add([*rc, y], [*rv, big_ab], big_ab - margin)
        rc, rv = order_row(variables, z, z.b)
        add([*rc, y], [*rv, -big_ba], -margin)
    if objective == "clearing-time":
        for i, v in enumerate(snapshot.vehicles):
            rc, rv = variables.time_row(i, len(v.path))
            add([*rc, variables.n], [*rv, -1.0], 0.0)
    c = np.concatenate((c_cont, np.zeros(len(free))))
    integrality = np.concatenate((np.zeros(n_cont), np.ones(len(free))))
    constraints = []
    if rhs:
        A = sp.csr_matrix((vals, (rows, cols)), shape=(len(rhs), n))
        constraints.append(LinearConstraint(A, -np.inf, np.array(rhs)))
    options = {"time_limit": max(time_limit, 1e-3), "mip_rel_gap": MIP_REL_GAP, "disp": False}
    with stdout_to_stderr():
        res = milp(
            c,
            integrality=integrality,
            bounds=Bounds(lb, ub),
            constraints=constraints,
            options=options,
        )
    seconds = time.perf_counter() - start
    bound = getattr(res, "mip_dual_bound", None)
    bound = float(bound) if bound is not None and np.isfinite(bound) else -np.inf
    message = str(res.message)
    if res.x is not None and res.status in (0, 1):
        orders: Orders = dict(forced)
        for j, z in enumerate(free):
            orders[z.index] = z.a if res.x[n_cont + j] > 0.5 else z.b
        if res.status == 0:
            return SearchOutcome(
                "exact", "optimal", orders, float(res.fun), float(res.fun), seconds, 0, message
            )
        return SearchOutcome(
            "exact", "feasible", orders, float(res.fun), bound, seconds, 0, message
        )
    if res.status == 2:
        return SearchOutcome("exact", "infeasible", None, np.inf, np.inf, seconds, 0, message)
    return SearchOutcome("exact", "unknown", None, np.inf, bound, seconds, 0, message)
