"""The order search shared by the methods that search orders (exact, milp, heuristic, auto).

A method gives its searches of the state's zones (:data:`OrderSearch`); :func:`search_orders`
runs them in one budget, :func:`search` adds what the ``geometry`` model needs to prove an
optimum (the relaxation and the program with exact times), and :func:`search_result` turns
the best orders into the verified result: the schedule of the orders, or the explanation of
why there is none.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.errors import SolverError
from agvcoord.model.result import Result
from agvcoord.solve.infeasibility import explain_infeasible, search_cut_short
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.schedule import (
    finish,
    least_schedule,
    schedule_draft,
    smoothed_schedule,
    verified,
)
from agvcoord.solve.state import SolveState
from agvcoord.solve.verification import Verification

#: One method's order search of a state's zones within a deadline (``order_search`` of
#: :mod:`agvcoord.methods.exact`, ``heuristic``, ``milp``); ``cutoff``: only orders better
#: than it are worth finding (a search that cannot use it ignores it).
OrderSearch = Callable[[SolveState, Deadline, float | None], SearchOutcome]

#: Of the budget of a combination of searches (``auto``), the share of the first (exact);
#: the next gets what it left.
AUTO_EXACT_SHARE = 0.75
#: Relative difference under which the two bounds of the geometry search meet.
BOUNDS_RTOL = 1e-9
#: Nodes of the search with exact times a method that proves nothing (the heuristic) may
#: spend where the restriction has no schedule [-].
HEURISTIC_EXACT_NODES = 64


def search_orders(
    state: SolveState,
    searches: Sequence[OrderSearch],
    budget: Deadline,
    cutoff: float | None = None,
) -> SearchOutcome:
    """The searches on the state's zones (difference constraints), one budget for all.

    A later search runs only when the ones before proved nothing; in a combination, the
    first gets :data:`AUTO_EXACT_SHARE` of the budget and the next what is left of it. On a
    relaxation (``state.relaxed``) only the first runs: it has to show that nothing beats
    ``cutoff``.
    """
    outcomes: list[SearchOutcome] = []
    for n, run in enumerate(searches[:1] if state.relaxed else searches):
        if outcomes and outcomes[-1].status in ("optimal", "infeasible"):
            break
        first_of_many = n == 0 and len(searches) > 1
        outcomes.append(
            run(state, budget.share(AUTO_EXACT_SHARE) if first_of_many else budget, cutoff)
        )
    state.searches.extend(
        {**out.summary(), "zones": "relaxation" if state.relaxed else "restriction"}
        if state.rects is not None
        else out.summary()
        for out in outcomes
    )
    found = [out for out in outcomes if out.orders is not None]
    if not found:
        proven = next((out for out in outcomes if out.status == "infeasible"), None)
        return proven or outcomes[-1]
    best = min(found, key=lambda out: out.value)
    bound = max((out.bound for out in outcomes), default=-np.inf)
    return dataclasses.replace(best, bound=max(best.bound, bound))


def search(
    state: SolveState, searches: Sequence[OrderSearch], proves: bool = True
) -> SearchOutcome:
    """The best orders the searches find, within the state's search budget.

    On the ``geometry`` model, whose times inside segments are exact, the searches run on
    difference constraints that bound those times from both sides: the restriction
    (``state.zones``, through the top speed of each segment's far side: every schedule it
    has is one of the model's) and, when the method ``proves``, the relaxation
    (``state.relaxation``: every schedule of the model keeps it). Where the restriction's
    optimum meets the relaxation's (or free flow), it is the model's optimum; where the
    relaxation has none, the model has none. Otherwise the program with exact times
    (:func:`agvcoord.methods.milp.exact_times`) decides, in the time that is left.
    """
    budget = state.search_budget()
    if state.rects is None:
        return search_orders(state, searches, budget)
    o = state.options
    upper = search_orders(state, searches, budget.share(AUTO_EXACT_SHARE) if proves else budget)
    floor = state.free_flow_value if o.objective == "agv-time" else -np.inf
    if upper.orders is not None and upper.value <= floor * (1 + BOUNDS_RTOL):
        return dataclasses.replace(upper, status="optimal", bound=upper.value)
    if not proves:
        if upper.orders is not None:
            return dataclasses.replace(upper, status="feasible")
        # The restriction's "no schedule" is no proof: the model may still have one, and
        # the search with exact times finds many within a few nodes (AGVs queued close).
        if not _branch_and_bound_times(state):
            return dataclasses.replace(upper, status="unknown")  # only a whole program
        found = exact_search(state, budget, upper, floor, HEURISTIC_EXACT_NODES)
        if found.orders is None:
            return dataclasses.replace(upper, status="unknown")
        return dataclasses.replace(found, method=upper.method, status="feasible")
    # Nothing of the relaxation below the restriction's optimum proves that optimum.
    cutoff = (
        upper.value * (1 - BOUNDS_RTOL)
        if upper.orders is not None and upper.status == "optimal"
        else None
    )
    lower = search_orders(state.relaxation, searches, budget.share(AUTO_EXACT_SHARE), cutoff)
    if lower.status == "bounded":
        return dataclasses.replace(upper, bound=upper.value)
    if lower.status == "infeasible":
        return dataclasses.replace(
            lower, method="exact", detail="the relaxation has no schedule: " + lower.detail
        )
    low = lower.value if lower.status == "optimal" else lower.bound
    if upper.orders is not None and low >= upper.value * (1 - BOUNDS_RTOL):
        return dataclasses.replace(upper, status="optimal", bound=upper.value)
    if budget.check("search"):
        if upper.orders is None:
            return dataclasses.replace(upper, status="unknown", bound=low)
        return dataclasses.replace(upper, status="feasible", bound=low)
    exact = exact_search(state, budget, upper, low)
    if exact.status in ("optimal", "infeasible"):
        return exact
    candidates = [out for out in (upper, exact) if out.orders is not None]
    if not candidates:
        return dataclasses.replace(exact, bound=max(low, exact.bound))
    best = min(candidates, key=lambda out: out.value)
    return dataclasses.replace(best, status="feasible", bound=max(low, exact.bound))


def exact_search(
    state: SolveState,
    budget: Deadline,
    upper: SearchOutcome,
    low: float,
    node_limit: int | None = None,
) -> SearchOutcome:
    """The model with exact times where the two bounds do not meet, its summary recorded.

    For the AGV-Time without waiting, the branch and bound of
    :mod:`agvcoord.solve.exact_times`, seeded with the restriction's optimum (``upper``) and
    the relaxation's bound ``low`` (at most ``node_limit`` nodes, by default the options');
    otherwise the mixed-integer program (:func:`agvcoord.methods.milp.exact_times`).
    """
    o = state.options
    if not _branch_and_bound_times(state):
        from agvcoord.methods.milp import exact_times

        return exact_times(state, budget, "exact")
    from agvcoord.solve.exact_times import ExactRows, exact_branch_and_bound

    relaxation = state.relaxation
    assert state.classes is not None  # the relaxation search ran on them
    vehicles = state.snapshot.vehicles
    rows = ExactRows.of(
        relaxation.graph, [v.d for v in vehicles], state.rects, state.zones, state.classes
    )
    incumbent = (upper.value, upper.orders) if upper.orders is not None else None
    out = exact_branch_and_bound(
        relaxation.graph,
        relaxation.zones,
        rows,
        state.classes,
        [v.d / v.v_max for v in vehicles],
        [v.d / v.v_min for v in vehicles],
        o.time_margin,
        budget,
        incumbent,
        low,
        o.node_limit if node_limit is None else node_limit,
    )
    if out.x is not None:
        # boundary times to the columns: one speed (pace) per segment
        times = relaxation.graph.times(out.x, state.snapshot)
        phi = np.concatenate([np.diff(t) / v.d for t, v in zip(times, vehicles, strict=True)])
        x = np.clip(phi, state.variables.lb, state.variables.ub)
        out = dataclasses.replace(out, x=x)
    state.searches.append(out.summary())
    return out


def _branch_and_bound_times(state: SolveState) -> bool:
    """Whether :mod:`agvcoord.solve.exact_times` can time this state's orders: the AGV-Time,
    no waiting (else only the mixed-integer program can)."""
    return state.options.objective == "agv-time" and not state.variables.wait_cols


def search_result(state: SolveState, outcome: SearchOutcome) -> Result:
    """The verified result of an order search: the schedule of its orders, or why none.

    The schedule is the one the search timed itself (the program with exact times), the
    least one of the heuristic's orders, or else the smoothed optimum of the orders.
    """
    state.timings["search"] = time.perf_counter() - state.started - state.timings["zones"]
    state.mark("search")
    if outcome.orders is None and outcome.status != "infeasible" and state.deadline.expired():
        return finish(state, search_cut_short(state))
    if outcome.orders is None:
        explaining = time.perf_counter()
        # geometry: what the relaxation cannot satisfy is what no schedule can
        explained = state.relaxation if state.rects is not None else state
        why = explain_infeasible(explained, outcome, explained.repaired or state.fcfs)
        state.add_time("explanation", time.perf_counter() - explaining)
        state.mark("explanation")
        return finish(state, why)
    status = "optimal" if outcome.status == "optimal" else "feasible"
    if state.options.objective == "agv-time" and state.at_free_flow(outcome.value):
        status = "optimal"  # every AGV at its top speed: nothing is faster
    if status == "feasible" and np.isfinite(outcome.bound):
        state.report.update({"bound": outcome.bound, "gap": outcome.gap})
    if outcome.x is not None:
        x = outcome.x
        state.schedule_by = (
            "the search with exact times (least times by longest paths, or a node's linear "
            "program by HiGHS), not smoothed"
            if outcome.detail.startswith("exact times:")
            else "the program with exact times (HiGHS), not smoothed"
        )
    elif outcome.method == "heuristic":
        x = least_schedule(state, outcome.orders)
        state.schedule_by = (
            "longest paths (the least solution of the orders' difference constraints)"
        )
    else:
        x = smoothed_schedule(state, outcome.orders)
    started = time.perf_counter()
    draft = schedule_draft(state, outcome.orders, x, status)
    state.add_time("result", time.perf_counter() - started)
    return verified(state, draft, _failed)


def _failed(check: Verification) -> Result:
    raise SolverError("the schedule failed its own verification: " + "; ".join(check.problems))
