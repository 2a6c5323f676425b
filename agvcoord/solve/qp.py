"""The quadratic programs of the smoothing, solved through qpsolvers.

:mod:`agvcoord.solve.problem` builds each program as data (``P, q, G, h`` and the bounds);
:func:`solve_qp` hands it to the qpsolvers backend :attr:`SolveOptions.qp_solver` names,
clarabel by default, and says what came of it.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from agvcoord.errors import AgvcoordError, SolverError
from agvcoord.solve.options import DEFAULT_QP_SOLVER

#: Settings of each backend that tighten its tolerances: these programs are small and well
#: scaled, and reported times should be right to about a nanosecond (clarabel's defaults are
#: 1e-8, OSQP's 1e-3). A backend not named here runs on its own defaults.
TIGHT: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polish": True, "max_iter": 100_000},
}

#: The name of each backend's wall-clock limit setting [s]; a backend not named has none.
TIME_LIMIT: dict[str, str] = {"clarabel": "time_limit", "osqp": "time_limit"}


class QPSolverNotFound(AgvcoordError, ValueError):
    """The QP solver asked for is not one qpsolvers finds installed."""

    def __init__(self, solver: str, available: list[str]) -> None:
        self.solver = solver
        self.available = list(available)
        super().__init__(
            f"QP solver {solver!r} is not installed; the installed ones are "
            f"{', '.join(self.available) or 'none'} (pip install qpsolvers[{solver}] adds it)"
        )


def check_qp_solver(solver: str) -> None:
    """Raise :class:`QPSolverNotFound` unless ``solver`` is in ``qpsolvers.available_solvers``."""
    import qpsolvers

    if solver not in qpsolvers.available_solvers:
        raise QPSolverNotFound(solver, qpsolvers.available_solvers)


@dataclass(frozen=True)
class QPSolution:
    """What the backend made of one program.

    ``status`` is ``"optimal"`` or ``"infeasible"``; ``x`` is None when infeasible.
    ``solver_seconds`` is the time inside the qpsolvers call(s) [s].
    """

    status: str
    x: np.ndarray | None
    solver_status: str
    solver_seconds: float


def solve_qp(
    P: sp.csc_matrix,
    q: np.ndarray,
    G: sp.csc_matrix,
    h: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    solver: str = DEFAULT_QP_SOLVER,
    time_limit: float | None = None,
) -> QPSolution:
    """Solve ``min x'Px/2 + q'x`` s.t. ``G x <= h``, ``lb <= x <= ub`` with ``solver``.

    Tight tolerances first (:data:`TIGHT`); where the backend cannot reach them, its default
    ones, which are still far below what verification tolerates. ``time_limit`` bounds the
    time of both tries [s] where the backend has a limit (:data:`TIME_LIMIT`).

    Raises :class:`QPSolverNotFound` for a backend not installed, :class:`SolverError` when
    the backend neither solves the program nor proves it infeasible.
    """
    import qpsolvers

    check_qp_solver(solver)
    inside = 0.0
    status = "not solved"
    for tight in (True, False):
        settings = dict(TIGHT.get(solver, {})) if tight else {}
        if time_limit is not None and solver in TIME_LIMIT:
            settings[TIME_LIMIT[solver]] = max(time_limit - inside, 1e-3)
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            called = time.perf_counter()
            try:
                x = qpsolvers.solve_qp(P, q, G, h, lb=lb, ub=ub, solver=solver, **settings)
            except Exception as exc:
                raise SolverError(f"{solver} failed: {exc}") from exc
            inside += time.perf_counter() - called
        if x is not None:
            return QPSolution("optimal", np.asarray(x), "solved", inside)
        # solve_qp says only None; the backend's status is in the warning it gave.
        status = str(said[-1].message) if said else "not solved"
        if "Infeasible" in status and "Dual" not in status:
            return QPSolution("infeasible", None, status, inside)
        if "MaxTime" in status or (time_limit is not None and inside >= time_limit):
            break
    raise SolverError(f"{solver} stopped ({status}); the schedule is not trusted")
