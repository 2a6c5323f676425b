"""An independent solver for the linear programs of fixed orders: HiGHS (scipy's linprog).

The product solves them by longest paths (agvcoord.solve.timing) and smooths with clarabel;
tests check those against this second opinion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from agvcoord.solve.problem import LinearProgram


@dataclass(frozen=True)
class Optimum:
    """``status`` is ``optimal`` or ``infeasible``; ``x`` is None when infeasible."""

    status: str
    x: np.ndarray | None
    value: float


def solve_lp(lp: LinearProgram) -> Optimum:
    """``min c x  s.t.  G x <= h,  lb <= x <= ub`` by HiGHS."""
    if lp.G.shape[0] == 0:
        x = lp.lb.copy()  # only bounds, no negative weight: everyone at top speed
        return Optimum("optimal", x, float(lp.c @ x))
    res = linprog(
        lp.c, A_ub=lp.G, b_ub=lp.h, bounds=np.column_stack((lp.lb, lp.ub)), method="highs"
    )
    if res.status == 2:
        return Optimum("infeasible", None, float("inf"))
    assert res.status == 0 and res.x is not None, res.message
    x = np.clip(res.x, lp.lb, lp.ub)  # HiGHS keeps bounds to its tolerance
    return Optimum("optimal", x, float(lp.c @ x))
