"""The quadratic programs of the smoothing: clarabel called directly, or a qpsolvers backend.

:mod:`agvcoord.solve.problem` builds each program as data (``P, q, G, h``, bounds among the rows);
:func:`solve_qp` hands it to the backend :attr:`SolveOptions.qp_solver` names and says what
came of it. The default, clarabel, is called directly (:func:`_clarabel`): through qpsolvers'
``Problem`` and ``solve_problem`` its wrapper cost a third of the solve on programs this
small. Every other backend goes through qpsolvers.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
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
    """The QP solver asked for is not one qpsolvers finds installed.

    ``known`` says whether qpsolvers supports it at all (then installing it is the fix).
    """

    def __init__(self, solver: str, available: list[str], known: bool = False) -> None:
        self.solver = solver
        self.available = list(available)
        self.known = known
        what = (
            f"is not installed (pip install qpsolvers[{solver}] adds it)"
            if known
            else "is not one qpsolvers supports"
        )
        super().__init__(
            f"QP solver {solver!r} {what}; the installed ones are "
            f"{', '.join(self.available) or 'none'}"
        )


def check_qp_solver(solver: str) -> None:
    """Raise :class:`QPSolverNotFound` unless ``solver`` is in ``qpsolvers.available_solvers``."""
    import qpsolvers

    if solver not in qpsolvers.available_solvers:
        # qpsolvers.solvers has a <name>_solve_problem for every backend it supports,
        # None when that backend is not installed.
        known = hasattr(qpsolvers.solvers, f"{solver}_solve_problem")
        raise QPSolverNotFound(solver, qpsolvers.available_solvers, known)


@dataclass(frozen=True)
class QPSolution:
    """What the backend made of one program.

    ``status`` is ``"optimal"`` or ``"infeasible"``; ``x`` is None when infeasible.
    ``solver_seconds`` is the time inside the backend's call(s) [s].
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
    solver: str = DEFAULT_QP_SOLVER,
    time_limit: float | None = None,
) -> QPSolution:
    """Solve ``min x'Px/2 + q'x`` s.t. ``G x <= h`` with ``solver``; ``P`` symmetric, CSC.

    Bounds on ``x`` come as rows of ``G``: qpsolvers' ``solve_qp``, handed ``lb`` and
    ``ub``, stacks them with scipy's ``vstack`` and ``eye``, which tripled the smoothing's
    time on the stream benchmark, and answers None for infeasible, not converged and out of
    time alike. Clarabel is called directly with ``P``'s upper triangle (all it reads);
    another backend through qpsolvers' ``Problem`` and ``solve_problem``.

    Tight tolerances first (:data:`TIGHT`); where the backend cannot reach them, its default
    ones, which are still far below what verification tolerates. ``time_limit`` bounds the
    time of both tries [s] where the backend has a limit (:data:`TIME_LIMIT`).

    Raises :class:`QPSolverNotFound` for a backend not installed, :class:`SolverError` when
    the backend neither solves the program nor proves it infeasible.
    """
    if solver == "clarabel":
        call = _clarabel(P, q, G, h)
    else:
        check_qp_solver(solver)
        call = _qpsolvers(P, q, G, h, solver)
    inside = 0.0
    status = "not solved"
    for tight in (True, False):
        settings = dict(TIGHT.get(solver, {})) if tight else {}
        if time_limit is not None and solver in TIME_LIMIT:
            settings[TIME_LIMIT[solver]] = max(time_limit - inside, 1e-3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a backend that does not converge warns; we raise
            called = time.perf_counter()
            try:
                x, status = call(settings)
            except Exception as exc:
                raise SolverError(f"{solver} failed: {exc}") from exc
            inside += time.perf_counter() - called
        if x is not None:
            return QPSolution("optimal", x, status, inside)
        if status in INFEASIBLE:
            return QPSolution("infeasible", None, status, inside)
        if status in OUT_OF_TIME or (time_limit is not None and inside >= time_limit):
            break
    raise SolverError(f"{solver} stopped with status {status}; the schedule is not trusted")


#: One try of a backend: its settings in, the solution (None unless solved) and the
#: backend's own status word out.
Call = Callable[[dict[str, Any]], tuple[np.ndarray | None, str]]


def _clarabel(P: sp.csc_matrix, q: np.ndarray, G: sp.csc_matrix, h: np.ndarray) -> Call:
    """Tries of clarabel's own solver on the program, all rows one nonnegative cone."""
    import clarabel

    P, G = (m if getattr(m, "format", None) == "csc" else sp.csc_matrix(m) for m in (P, G))
    columns = np.repeat(np.arange(P.shape[1]), np.diff(P.indptr))
    # scipy's triu costs several solves; the programs' P are upper already
    upper = P if np.all(P.indices <= columns) else sp.triu(P, format="csc")
    cones = [clarabel.NonnegativeConeT(len(h))]

    def call(settings: dict[str, Any]) -> tuple[np.ndarray | None, str]:
        options = clarabel.DefaultSettings()
        options.verbose = False
        for key, value in settings.items():
            setattr(options, key, value)
        found = clarabel.DefaultSolver(upper, q, G, h, cones, options).solve()
        status = str(found.status).rsplit(".", 1)[-1]
        return (np.asarray(found.x) if status == "Solved" else None), status

    return call


def _qpsolvers(
    P: sp.csc_matrix, q: np.ndarray, G: sp.csc_matrix, h: np.ndarray, solver: str
) -> Call:
    """Tries of the qpsolvers backend ``solver`` on the program."""
    import qpsolvers

    problem = qpsolvers.Problem(P, q, G, h)

    def call(settings: dict[str, Any]) -> tuple[np.ndarray | None, str]:
        solution = qpsolvers.solve_problem(problem, solver, **settings)
        found = solution.found and solution.x is not None
        return (np.asarray(solution.x) if found else None), _status(solution)

    return call


#: Backend statuses (:func:`_status`) that prove the program infeasible.
INFEASIBLE = frozenset({"PrimalInfeasible", "primal infeasible"})
#: Backend statuses that say its time limit stopped it.
OUT_OF_TIME = frozenset({"MaxTime", "run time limit reached"})


def _status(solution: Any) -> str:
    """The backend's own status word, where qpsolvers passes it on (clarabel, OSQP)."""
    extras = solution.extras or {}
    if "status" in extras:  # clarabel: its SolverStatus
        return str(extras["status"]).rsplit(".", 1)[-1]
    info = extras.get("info")
    if info is not None and hasattr(info, "status"):  # OSQP: its info
        return str(info.status)
    return "solved" if solution.found else "not solved"
