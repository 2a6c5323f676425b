"""The paper's own formulation, solved as the paper did: a reference to measure against.

Minimise the AGV-Time in ``phi`` (eq. 36a with the sign of eq. 10 corrected) under the speed
bounds (eq. 11) and, for every conflict zone, the quadratic constraint of eq. 17,

    (alpha_ij - alpha_ji)^2 >= (beta_ij + beta_ji + 2 margin)^2,

with ``alpha = omega_max + omega_min`` and ``beta = omega_max - omega_min`` of each AGV's window
(eqs. 18-31). The feasible set is not convex (it is the union "i first" or "j first" per zone),
so a general nonlinear solver (scipy's SLSQP) finds a local solution from the all-fastest
start, which is where the paper starts too. Nothing here is proven; the answer goes through
the same verification as every other.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from agvcoord.problem import Variables, horizon, objective_vector
from agvcoord.snapshot import Snapshot
from agvcoord.zones import Zone


@dataclass(frozen=True)
class PaperOutcome:
    """``x`` is the local solution (columns of ``variables``, then ``z`` for clearing time),
    or None when SLSQP did not converge to a point that satisfies the constraints."""

    x: np.ndarray | None
    value: float
    iterations: int
    seconds: float
    message: str


def _dense_row(variables: Variables, vehicle: int, boundary: int, n: int) -> np.ndarray:
    row = np.zeros(n)
    cols, vals = variables.time_row(vehicle, boundary)
    np.add.at(row, cols, vals)
    return row


def solve_paper(
    snapshot: Snapshot,
    zones: list[Zone],
    variables: Variables,
    objective: str = "agv-time",
    margin: float = 0.0,
    max_iter: int = 500,
) -> PaperOutcome:
    """Solve eq. 36 locally with SLSQP from every AGV at top speed."""
    from scipy.optimize import minimize

    start = time.perf_counter()
    c = objective_vector(variables, objective)
    n = len(c)
    # Windows as linear maps: omega_min = E x, omega_max = X x, one row per (zone, side).
    enter_a = np.array(
        [_dense_row(variables, z.a, z.enter_boundary(z.a), n) for z in zones]
    ).reshape(-1, n)
    exit_a = np.array([_dense_row(variables, z.a, z.exit_boundary(z.a), n) for z in zones]).reshape(
        -1, n
    )
    enter_b = np.array(
        [_dense_row(variables, z.b, z.enter_boundary(z.b), n) for z in zones]
    ).reshape(-1, n)
    exit_b = np.array([_dense_row(variables, z.b, z.exit_boundary(z.b), n) for z in zones]).reshape(
        -1, n
    )
    # Scaled by a time squared so that constraints and objective are of one magnitude; SLSQP
    # is sensitive to that.
    t_scale = max(1.0, float(np.max([np.sum(v.d / v.v_hi) for v in snapshot.vehicles])))
    alpha_diff = ((exit_a + enter_a) - (exit_b + enter_b)) / t_scale
    beta_sum = ((exit_a - enter_a) + (exit_b - enter_b)) / t_scale
    two_margin = 2 * margin / t_scale

    def separation(x: np.ndarray) -> np.ndarray:  # eq. 17, >= 0 when feasible
        return (alpha_diff @ x) ** 2 - (beta_sum @ x + two_margin) ** 2

    def separation_jac(x: np.ndarray) -> np.ndarray:
        da = alpha_diff @ x
        db = beta_sum @ x + two_margin
        return 2 * da[:, None] * alpha_diff - 2 * db[:, None] * beta_sum

    constraints = []
    if zones:
        constraints.append({"type": "ineq", "fun": separation, "jac": separation_jac})
    lb = variables.lb
    ub = variables.ub
    x0 = lb.copy()  # all at top speed, no waiting
    if objective == "clearing-time":
        finish = np.array(
            [_dense_row(variables, i, len(v.path), n) for i, v in enumerate(snapshot.vehicles)]
        )
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: x[-1] - finish @ x,
                "jac": lambda x: np.eye(n)[-1] - finish,
            }
        )
        lb = np.append(lb, 0.0)
        ub = np.append(ub, horizon(snapshot, zones, margin) * len(snapshot.vehicles))
        x0 = np.append(x0, float(np.max(finish[:, :-1] @ x0)))
    bounds = list(zip(lb, ub, strict=True))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = minimize(
            lambda x: float(c @ x),
            x0,
            jac=lambda x: c,
            bounds=bounds,
            constraints=constraints,
            method="SLSQP",
            options={"maxiter": max_iter, "ftol": 1e-9},
        )
    seconds = time.perf_counter() - start
    x = np.clip(res.x, lb, ub)
    # SLSQP may stop at its precision limit ("positive directional derivative") on a point
    # that satisfies every constraint; such a point is its answer too. Verification decides.
    ok = not zones or float(np.min(separation(x))) >= -1e-9
    return PaperOutcome(
        x if ok else None, float(c @ x) if ok else np.inf, int(res.nit), seconds, str(res.message)
    )
