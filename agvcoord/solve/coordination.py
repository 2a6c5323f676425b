"""Solving one sector snapshot: the driver, from the snapshot to the verified result.

The order in which AGVs pass each conflict zone is the combinatorial part of the problem;
once it is fixed, the rest is a linear program in ``phi = 1/v``. The methods, one module each
under :mod:`agvcoord.methods` (``options.method`` names one):

- ``exact``: a branch and bound of our own over classes of zones, each node's relaxation
  solved by longest paths (:mod:`agvcoord.methods.exact`): ``optimal`` only when proven,
  else ``feasible`` with bound and gap.
- ``milp``: the same problem as a mixed-integer program solved by HiGHS
  (:mod:`agvcoord.methods.milp`): an independent exact method, slower here.
- ``heuristic``: good starting orders, then local improvement (:mod:`agvcoord.methods.heuristic`).
- ``paper``: the paper's non-convex program (eqs. 17, 36) solved locally by SLSQP
  (:mod:`agvcoord.methods.paper`), as the reference the others are measured against.
- ``auto`` (default): ``exact`` within the time limit; when it cannot prove the optimum,
  the better of its best and the heuristic's (:mod:`agvcoord.methods.auto`).
- ``negotiated``: not the paper's method but the one it is compared with: full speed, stops
  at zone entrances by priority, priorities optimised by a search (:mod:`agvcoord.methods.negotiated`).

The driver builds the state (:mod:`agvcoord.solve.state`: conflict zones, forced and
first-come orders), answers what every method would answer alike (free flow that passes
verification, conflicts at time 0, cycles of forced orders) and hands the rest to the method.
Whatever the method, the schedule of the chosen orders is their exact optimum by longest
paths (:mod:`agvcoord.solve.timing`), smoothed among the schedules of equal value by a QP
solver through qpsolvers (``SolveOptions.qp_solver``, clarabel by default;
:mod:`agvcoord.solve.schedule`), and checked by
:func:`agvcoord.solve.verification.verify_result`; nothing that fails the check is reported as
a schedule. ``Result.timings`` splits the time into ``zones``, ``search``, ``build``,
``smoothing`` (of which ``solver`` is inside the QP solver), ``result`` and ``verification``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

from agvcoord.deadline import Deadline, TimeLimitReached
from agvcoord.methods import Method, method
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.infeasibility import conflict_at_start, cyclic_forced, zones_cut_short
from agvcoord.solve.options import SolveOptions
from agvcoord.solve.ordering import is_acyclic
from agvcoord.solve.schedule import finish, free_flow_answer
from agvcoord.solve.state import empty_state, prepare


def solve_snapshot(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    options: SolveOptions | None = None,
    deadline: Deadline | None = None,
) -> Result:
    """Solve one sector snapshot and verify the answer.

    Parameters
    ----------
    css
        Collision segment set of every segment (paper eq. 1), e.g. ``Precomputed.css``.
    deadline
        The deadline of the whole solve; by default ``options.time_limit`` from now.

    Returns
    -------
    A :class:`Result` whose ``status`` is ``optimal`` (proven for the model), ``feasible``
    (verified, optimality not proven) or ``infeasible`` (with a reason; proven or not is in
    ``report.infeasibility_proven``, what may give a schedule in ``report.suggestions``).
    ``report.time_limit_reached`` says whether the time limit cut a stage short
    (``report.time_limit_stages``: which).

    Raises
    ------
    SolverError
        When the solver fails, or a schedule it claims does not pass verification.
    """
    options = options or SolveOptions()
    deadline = deadline if deadline is not None else Deadline(options.time_limit)
    started = time.perf_counter()
    chosen = method(options.method)
    try:
        state = prepare(snapshot, css, options, zone_model(chosen, options), deadline, started)
    except TimeLimitReached as stop:
        state = empty_state(snapshot, css, options, deadline, started)
        state.timings["zones"] = time.perf_counter() - started
        state.mark("zones")
        return finish(state, zones_cut_short(state, stop.stage))
    state.mark("zones")
    # Verification checks distances, not the time margin between windows that a positive
    # time margin asks for: free flow is the answer only without one.
    if chosen.traits.free_flow_first and options.time_margin == 0 and options.free_flow_first:
        answer = free_flow_answer(state, chosen.traits.searches_free_flow)
        if answer is not None:
            return answer
        state.mark("free_flow")
    if state.conflicts:
        return finish(state, conflict_at_start(state))
    if not is_acyclic(snapshot, state.zones, state.forced, options.time_margin):
        return finish(state, cyclic_forced(state))
    return chosen.solve(state)


def zone_model(chosen: Method, options: SolveOptions) -> str:
    """The zone model a solve runs on: ``options.zones``, or the first the method knows
    when it does not know that one (the paper's program knows whole segments only)."""
    known = chosen.traits.zone_models
    if known is None or options.zone_model in known:
        return options.zone_model
    return known[0]
