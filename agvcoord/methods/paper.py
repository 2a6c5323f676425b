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

import contextlib
import dataclasses
import functools
import os
import signal
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.errors import SolverError
from agvcoord.methods import Traits
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.infeasibility import infeasible, suggest, time_limit_text
from agvcoord.solve.objective import objective_vector
from agvcoord.solve.ordering import zone_window
from agvcoord.solve.problem import Variables, build_variables, horizon
from agvcoord.solve.schedule import finish, schedule_draft, verified
from agvcoord.solve.state import SolveState
from agvcoord.solve.verification import Verification
from agvcoord.solve.zones import Zone

#: Its program knows windows of whole segments only (``pair`` given ``geometry``); it is the
#: reference the others are measured against, so it answers even where free flow would.
TRAITS = Traits(preload=("scipy.optimize",), zone_models=("pair", "segment"), free_flow_first=False)


def solve(state: SolveState) -> Result:
    """SLSQP's local solution of eq. 36 from every AGV at top speed, verified.

    Nothing is proven: no solution, or one that fails verification, is ``infeasible`` with
    ``report.infeasibility_proven`` false and the exact method suggested.
    """
    o = state.options
    # The paper has no waiting; its program is in the speeds alone.
    variables = build_variables(state.snapshot, state.zones, False, o.time_margin)
    state = dataclasses.replace(
        state, variables=variables, schedule_by="SLSQP (the paper's eq. 36)"
    )
    out = solve_paper(
        state.snapshot,
        state.zones,
        variables,
        o.objective,
        o.time_margin,
        deadline=state.search_budget(),
    )
    state.searches.append(
        {
            "method": "paper",
            "status": "feasible" if out.x is not None else "unknown",
            "seconds": out.seconds,
            "iterations": out.iterations,
            "detail": out.message,
        }
    )
    state.timings["search"] = out.seconds
    state.mark("search")
    if out.x is None:
        why = (
            f"{time_limit_text(o)} stopped it after {out.iterations} iteration(s), before any "
            "iterate satisfied every zone's constraint (eq. 17)"
            if out.stopped
            else out.message
        )
        return finish(
            state,
            _not_proven(
                "the paper's method (SLSQP from the all-fastest start) found no schedule: "
                f"{why}; infeasibility is not proven",
                state,
            ),
        )
    times = variables.times(out.x)
    orders = {
        z.index: (
            z.a
            if zone_window(z, z.a, times, state.snapshot)[0]
            <= zone_window(z, z.b, times, state.snapshot)[0]
            else z.b
        )
        for z in state.zones
    }

    def failed(check: Verification) -> Result:
        return finish(
            state,
            _not_proven(
                "the paper's method (SLSQP) returned speeds that fail verification ("
                + "; ".join(check.problems[:3])
                + "); infeasibility is not proven",
                state,
            ),
        )

    return verified(state, schedule_draft(state, orders, out.x, "feasible"), failed)


def _not_proven(reason: str, state: SolveState) -> dict[str, object]:
    """No schedule from the paper's method, which proves nothing: the exact method may."""
    extra = {"suggestions": [suggest("method", "set", "exact")]}
    return infeasible(reason, state.names, [], proven=False, extra=extra)


@dataclass(frozen=True)
class PaperOutcome:
    """``x`` is the local solution (columns of ``variables``, then ``z`` for clearing time),
    or None when SLSQP did not converge to a point that satisfies the constraints."""

    x: np.ndarray | None
    value: float
    iterations: int
    seconds: float
    message: str
    #: True when the deadline stopped it before SLSQP was done.
    stopped: bool = False


#: Rows of the window matrices built at once (bounds the temporaries) [-].
ROW_CHUNK = 256


def _dense_row(variables: Variables, vehicle: int, boundary: int, n: int) -> np.ndarray:
    row = np.zeros(n)
    cols, vals = variables.time_row(vehicle, boundary)
    np.add.at(row, cols, vals)
    return row


def _window_rows(
    variables: Variables, zones: list[Zone], n: int, t_scale: float, deadline: Deadline
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(alpha_diff, beta_sum)``: per zone, eq. 17's ``alpha_ij - alpha_ji`` and
    ``beta_ij + beta_ji`` as rows over ``x``, divided by ``t_scale``.

    Built a chunk of zones at a time, so that only two ``zones x n`` matrices are kept;
    None when ``deadline`` passes first.
    """
    alpha_diff = np.empty((len(zones), n))
    beta_sum = np.empty((len(zones), n))
    for lo in range(0, len(zones), ROW_CHUNK):
        if deadline.check("search"):
            return None
        chunk = zones[lo : lo + ROW_CHUNK]

        def rows(side: str, end: str, chunk: list[Zone] = chunk) -> np.ndarray:
            out = []
            for z in chunk:
                vehicle = z.a if side == "a" else z.b
                boundary = z.enter_boundary(vehicle) if end == "enter" else z.exit_boundary(vehicle)
                out.append(_dense_row(variables, vehicle, boundary, n))
            return np.array(out).reshape(-1, n)

        enter_a, exit_a = rows("a", "enter"), rows("a", "exit")
        enter_b, exit_b = rows("b", "enter"), rows("b", "exit")
        alpha_diff[lo : lo + len(chunk)] = ((exit_a + enter_a) - (exit_b + enter_b)) / t_scale
        beta_sum[lo : lo + len(chunk)] = ((exit_a - enter_a) + (exit_b - enter_b)) / t_scale
    return alpha_diff, beta_sum


#: Up to this many entries of the window matrices (zones x columns) SLSQP runs in this
#: process, stopped between iterations (the samples: at most a few thousand). Above, one
#: iteration takes long (10 AGVs of the warehouse sample on 30 segments, 85,500 entries:
#: 0.4 s; 40 AGVs, 8.4 million: 175 s for the first), so it runs in a forked child
#: process that is killed at the deadline.
INLINE_ENTRIES = 10_000


def solve_paper(
    snapshot: Snapshot,
    zones: list[Zone],
    variables: Variables,
    objective: str = "agv-time",
    time_margin: float = 0.0,
    max_iter: int = 500,
    deadline: Deadline | None = None,
    isolate: bool | None = None,
) -> PaperOutcome:
    """Solve eq. 36 locally with SLSQP from every AGV at top speed.

    ``deadline`` stops SLSQP: the answer is then the best iterate so far that satisfies
    every constraint, if any (``stopped`` says so). A small program runs here and looks at
    the clock after every iteration; a big one (``isolate``; by default more than
    :data:`INLINE_ENTRIES` matrix entries, where fork is available) runs in a forked child
    that reports its iterates and is killed at the deadline, since SLSQP cannot be stopped
    inside an iteration.
    """
    deadline = deadline if deadline is not None else Deadline()
    start = time.perf_counter()
    n = variables.n + (1 if objective == "clearing-time" else 0)
    if isolate is None:
        isolate = len(zones) * n > INLINE_ENTRIES and np.isfinite(deadline.end)
    isolate = isolate and hasattr(os, "fork")
    run = functools.partial(_slsqp, snapshot, zones, variables, objective, time_margin, max_iter)
    if isolate:
        found = _in_child(run, deadline)
    else:
        best: list[np.ndarray] = []
        found = run(deadline, best.append)
        found.setdefault("best", best[-1] if best else None)
    seconds = time.perf_counter() - start
    c = objective_vector(variables, objective)
    iterations = int(found.get("nit", 0))
    if found.get("stopped"):
        deadline.note("search")
        x = found.get("best")
        if x is None:
            return PaperOutcome(
                None, np.inf, iterations, seconds, "stopped by the time limit", True
            )
        message = "stopped by the time limit; the best iterate that satisfies the constraints"
        return PaperOutcome(x, float(c @ x), iterations, seconds, message, True)
    x = found["x"]
    ok = bool(found["ok"])
    return PaperOutcome(
        x if ok else None, float(c @ x) if ok else np.inf, iterations, seconds, found["message"]
    )


def _in_child(
    run: Callable[[Deadline, Callable[[np.ndarray], None]], dict[str, Any]], deadline: Deadline
) -> dict[str, Any]:
    """``run`` (:func:`_slsqp`) in a forked child, killed at ``deadline``; its iterates and
    answer come back by pipe."""
    from multiprocessing.connection import Connection

    read_fd, write_fd = os.pipe()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # fork with threads (3.12+)
        pid = os.fork()
    if pid == 0:  # the child: never return into the caller's code
        _child(run, deadline, read_fd, write_fd)
    os.close(write_fd)
    conn = Connection(read_fd, writable=False)
    best: np.ndarray | None = None
    answer: dict[str, Any] | None = None
    error = None
    try:
        while answer is None and error is None:
            left = deadline.remaining()
            if left <= 0 or not conn.poll(left):
                deadline.note("search")
                break
            try:
                kind, payload = conn.recv()
            except (EOFError, OSError):
                error = "the SLSQP process ended without an answer"
                break
            if kind == "best":
                best = payload
            elif kind == "done":
                answer = payload
            else:
                error = str(payload)
    finally:
        conn.close()
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    if answer is not None:
        answer.setdefault("best", best)
        return answer
    if error is not None and not deadline.expired():
        raise SolverError(f"the paper's method (SLSQP) failed: {error}")
    deadline.note("search")
    return {"stopped": True, "best": best, "nit": 0}


def _child(
    run: Callable[[Deadline, Callable[[np.ndarray], None]], dict[str, Any]],
    deadline: Deadline,
    read_fd: int,
    write_fd: int,
) -> NoReturn:
    """The forked child: run, send the better iterates and the answer, exit at once.

    ``os._exit`` skips every exit handler and buffer the parent's code owns (an unflushed
    stdout would otherwise be written twice).
    """
    from multiprocessing.connection import Connection

    try:
        os.close(read_fd)
        out = Connection(write_fd, readable=False)
        try:
            found = run(deadline, lambda x: out.send(("best", x)))
            out.send(("done", found))
        except BaseException as exc:  # reported to the parent, which raises
            with contextlib.suppress(BaseException):
                out.send(("error", f"{type(exc).__name__}: {exc}"))
        out.close()
    finally:
        os._exit(0)


def _slsqp(
    snapshot: Snapshot,
    zones: list[Zone],
    variables: Variables,
    objective: str,
    time_margin: float,
    max_iter: int,
    deadline: Deadline,
    improved: Callable[[np.ndarray], None],
) -> dict[str, Any]:
    """Build eq. 36 and run SLSQP; ``improved`` gets every better iterate that satisfies
    eq. 17. Returns ``x``, ``ok``, ``nit``, ``message`` and ``stopped`` (by the deadline)."""
    from scipy.optimize import minimize

    c = objective_vector(variables, objective)
    n = len(c)
    # Scaled by a time squared so that constraints and objective are of one magnitude; SLSQP
    # is sensitive to that.
    t_scale = max(1.0, float(np.max([np.sum(v.d / v.v_max) for v in snapshot.vehicles])))
    # Windows as linear maps: omega_min = E x, omega_max = X x, one row per (zone, side).
    built = _window_rows(variables, zones, n, t_scale, deadline)
    if built is None:
        return {"stopped": True, "nit": 0}
    alpha_diff, beta_sum = built
    two_margin = 2 * time_margin / t_scale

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
        ub = np.append(ub, horizon(snapshot, zones, time_margin) * len(snapshot.vehicles))
        x0 = np.append(x0, float(np.max(finish[:, :-1] @ x0)))

    def satisfies(x: np.ndarray) -> bool:
        """Eq. 17 holds in every zone at ``x``, as for SLSQP's own answer below."""
        return not zones or float(np.min(separation(x))) >= -1e-9

    best_value = [np.inf]

    def callback(xk: np.ndarray) -> None:
        x = np.clip(xk, lb, ub)
        if float(c @ x) < best_value[0] and satisfies(x):
            best_value[0] = float(c @ x)
            improved(x)
        if deadline.check("search"):
            raise StopIteration

    bounds = list(zip(lb, ub, strict=True))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = minimize(
                lambda x: float(c @ x),
                x0,
                jac=lambda x: c,
                bounds=bounds,
                constraints=constraints,
                method="SLSQP",
                callback=callback,
                options={"maxiter": max_iter, "ftol": 1e-9},
            )
        except StopIteration:  # scipy < 1.11 lets the callback's StopIteration through
            return {"stopped": True, "nit": 0}
    if res.status == 99:  # the callback stopped it at the deadline
        return {"stopped": True, "nit": int(res.nit)}
    x = np.clip(res.x, lb, ub)
    # SLSQP may stop at its precision limit ("positive directional derivative") on a point
    # that satisfies every constraint; such a point is its answer too. Verification decides.
    return {"x": x, "ok": satisfies(x), "nit": int(res.nit), "message": str(res.message)}
