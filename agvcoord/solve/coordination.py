"""Solving one sector snapshot: conflict zones, an order search, the program, the result.

The order in which AGVs pass each conflict zone is the combinatorial part of the problem;
once it is fixed, the rest is a linear program in ``phi = 1/v``. The methods:

- ``exact``: a branch and bound of our own over classes of zones, each node's relaxation
  solved by longest paths (:mod:`agvcoord.methods.exact`): ``optimal`` only when proven,
  else ``feasible`` with bound and gap.
- ``milp``: the same problem as a mixed-integer program solved by HiGHS
  (:mod:`agvcoord.methods.milp`): an independent exact method, slower here.
- ``heuristic``: good starting orders, then local improvement (:mod:`agvcoord.methods.heuristic`).
- ``paper``: the paper's non-convex program (eqs. 17, 36) solved locally by SLSQP
  (:mod:`agvcoord.methods.paper`), as the reference the others are measured against.
- ``auto`` (default): ``exact`` within the time limit; when it cannot prove the optimum,
  the better of its best and the heuristic's.
- ``negotiated``: not the paper's method but the one it is compared with: full speed, stops
  at zone entrances by priority, priorities optimised by a search (:mod:`agvcoord.methods.negotiated`).

Whatever the method, the schedule of the chosen orders is their exact optimum by longest
paths (:mod:`agvcoord.solve.timing`), smoothed among the schedules of equal value by clarabel, and
checked by :func:`agvcoord.solve.verification.verify_result`; nothing that fails the check is
reported as a schedule. ``Result.timings`` splits the time into ``zones``, ``search``,
``build``, ``smoothing`` (of which ``solver`` is inside clarabel), ``result`` and
``verification``.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvcoord.deadline import Deadline, TimeLimitReached
from agvcoord.errors import SolverError
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.free_flow import free_flow_result, free_flow_times
from agvcoord.solve.options import SolveOptions
from agvcoord.solve.ordering import (
    Orders,
    SearchOutcome,
    TimeZeroConflict,
    ZoneClasses,
    fcfs_orders,
    forced_orders,
    is_acyclic,
    repair_orders,
    zone_classes,
    zone_window,
    zone_windows,
)
from agvcoord.solve.problem import (
    Variables,
    build_problem,
    build_variables,
    smooth_problem,
    waitable_positions,
)
from agvcoord.solve.timing import LATE_TOL, ConstraintGraph
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import (
    Zone,
    build_geometry,
    build_zones,
    relaxed,
)

#: Relative distance to a speed bound under which a speed is put on the bound.
SNAP_RTOL = 1e-8
#: Waits shorter than this are taken as none [s].
WAIT_TOL = 1e-7

# How one time limit is split (each a share of the time left when the stage starts, so the
# stages together never take longer than the limit). The search leaves a fifth for the
# schedule and its verification, or for the explanation of an infeasible snapshot; in
# ``auto`` the exact search takes three quarters of the search's time and the heuristic the
# rest; the smoothing takes at most half of what the search left, verification the rest.
SEARCH_SHARE = 0.8
AUTO_EXACT_SHARE = 0.75
SMOOTH_SHARE = 0.5


@dataclass
class _Job:
    """One call of :func:`solve_snapshot`: its inputs, derived objects and bookkeeping."""

    snapshot: Snapshot
    css: Mapping[str, frozenset[str]]
    options: SolveOptions
    zones: list[Zone]
    variables: Variables
    forced: Orders
    report: dict[str, Any]
    started: float
    fcfs: Orders = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    searches: list[dict[str, Any]] = field(default_factory=list)
    lp_solves: int = 0
    schedule_by: str = (
        "longest paths (the orders' exact optimum), smoothed among the optima by clarabel"
    )
    #: The negotiated strategy stands still by design, whatever the allow_wait option says.
    stands_still: bool = False
    #: The one deadline of this solve (``options.time_limit`` from its start).
    deadline: Deadline = field(default_factory=Deadline)
    #: Zones two AGVs are both inside at time 0.
    conflicts: list[TimeZeroConflict] = field(default_factory=list)
    #: ``geometry``: the rectangles of :func:`agvcoord.solve.conflicts.rectangles`, for the
    #: program with exact times
    rects: Any = None

    @functools.cached_property
    def relaxation(self) -> _Job:
        """The same job on the relaxation of its ``geometry`` zones (:func:`relaxed`)."""
        job = dataclasses.replace(self, zones=relaxed(self.zones))
        job.__dict__["classes"] = self.classes  # the same groups and forced orders
        return job

    @functools.cached_property
    def classes(self) -> ZoneClasses | None:
        """Zones whose orders must agree (:func:`zone_classes`), found once."""
        return zone_classes(self.zones, self.forced)

    @functools.cached_property
    def graph(self) -> ConstraintGraph:
        """The snapshot's constraint graph, built once for search, schedule and explanation."""
        waitable = (
            waitable_positions(self.snapshot, self.zones) if self.variables.wait_cols else None
        )
        return ConstraintGraph.of(self.snapshot, self.zones, waitable)

    @functools.cached_property
    def repaired(self) -> Orders | None:
        """The first-come orders made cycle-free (:func:`repair_orders`), found once."""
        if self.conflicts:
            return None
        return repair_orders(self.snapshot, self.zones, self.fcfs, self.options.margin, self.forced)

    def add_time(self, key: str, seconds: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + seconds

    @functools.cached_property
    def free_flow_value(self) -> float:
        """The AGV-Time of every AGV at its top speed, a lower bound of every schedule [s]."""
        return float(sum(t[-1] for t in free_flow_times(self.snapshot)))

    @property
    def names(self) -> list[str]:
        return [v.id for v in self.snapshot.vehicles]

    def time_limit_report(self) -> dict[str, Any]:
        """``time_limit_reached`` and, when it was, the stages it cut short."""
        out: dict[str, Any] = {"time_limit_reached": self.deadline.reached}
        if self.deadline.reached:
            out["time_limit_stages"] = list(self.deadline.cut)
        return out

    def finish(self, result: dict[str, Any]) -> Result:
        report = result.setdefault("report", {})
        report.update(self.report)
        report.update(self.time_limit_report())
        # What coordination costs: every AGV alone at its top speed is a lower bound.
        free_flow = self.free_flow_value
        report["free_flow_agv_time"] = free_flow
        if result.get("agv_time") is not None and free_flow > 0:
            report["agv_time_over_free_flow"] = result["agv_time"] / free_flow
            # at the free-flow AGV-Time every AGV drives at its top speed all the way
            if result["agv_time"] <= free_flow * (1 + 1e-12):
                report["free_flow"] = True
        result["objective"] = self.options.objective
        result["options"] = self.options.summary()
        if self.stands_still:
            result["options"]["allow_wait"] = True
        result["solver"] = {
            "method": self.options.method,
            "schedule": self.schedule_by,
            "searches": self.searches,
            "lp_solves": self.lp_solves + sum(int(s.get("lp_solves", 0)) for s in self.searches),
        }
        result["timings"] = dict(self.timings)
        started = time.perf_counter()
        out = Result.model_validate(result)
        done = time.perf_counter()
        timings = _extra(out)["timings"]  # what validation cost goes in after it
        timings["result"] = timings.get("result", 0.0) + (done - started)
        timings["total"] = done - self.started
        return out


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
    ``report.infeasibility_proven``). ``report.time_limit_reached`` says whether the time
    limit cut a stage short (``report.time_limit_stages``: which).

    Raises
    ------
    SolverError
        When the solver fails, or a schedule it claims does not pass verification.
    """
    options = options or SolveOptions()
    deadline = deadline if deadline is not None else Deadline(options.time_limit)
    started = time.perf_counter()
    try:
        job = _prepare(snapshot, css, options, deadline, started)
    except TimeLimitReached as stop:
        job = _Job(
            snapshot,
            css,
            options,
            [],
            build_variables(snapshot, [], options.allow_wait, options.margin),
            {},
            {"vehicles": len(snapshot.vehicles)},
            started,
            deadline=deadline,
        )
        job.timings["zones"] = time.perf_counter() - started
        return job.finish(
            _infeasible(
                f"{_limit_text(options)} was reached while building the conflict zones "
                f"({stop.stage}), before any schedule was searched; infeasibility is not "
                "proven (a longer --time-limit may give a schedule)",
                job.names,
                [],
                proven=False,
            )
        )
    report = job.report
    zones, forced, fcfs = job.zones, job.forced, job.fcfs
    conflicts = job.conflicts
    names = job.names

    # Verification checks distances, not the time margin between windows that a positive
    # --time-margin asks for: free flow is the answer only without one.
    if options.method != "paper" and options.margin == 0 and options.free_flow_first:
        answer = _free_flow_answer(job)
        if answer is not None:
            return answer
    if conflicts:
        if all(c.zone.a_span is not None for c in conflicts):
            described = "; ".join(
                f"{names[c.zone.a]} and {names[c.zone.b]} ({zone_name(c.zone)})" for c in conflicts
            )
            means = "speeds or waits" if options.allow_wait else "admissible speeds"
            reason = (
                f"already in each other's way at time 0: {described}; each stands within delta "
                "of the path the other still has to drive, so neither can pass first and no "
                f"{means} keep them delta apart"
            )
        else:
            described = "; ".join(
                f"{names[c.zone.a]} on {snapshot.vehicles[c.zone.a].path[0]} and "
                f"{names[c.zone.b]} on {snapshot.vehicles[c.zone.b].path[0]} ({zone_name(c.zone)})"
                for c in conflicts
            )
            reason = (
                f"already in conflict at time 0: {described}; both AGVs are inside the same "
                "conflict zone, so neither can go first and no choice of speeds helps"
                + _segment_model_hint(job)
            )
        vehicles = sorted(
            {names[c.zone.a] for c in conflicts} | {names[c.zone.b] for c in conflicts}
        )
        return job.finish(
            _infeasible(reason, vehicles, [zone_name(c.zone) for c in conflicts], proven=True)
        )
    if not is_acyclic(snapshot, zones, forced, options.margin):
        involved = sorted({names[zones[z].a] for z in forced} | {names[zones[z].b] for z in forced})
        return job.finish(
            _infeasible(
                "the AGVs already inside conflict zones must each go first, and those "
                "precedences form a cycle",
                involved,
                [zone_name(zones[z]) for z in sorted(forced)],
                proven=True,
            )
        )
    if options.method == "paper":
        return _solve_paper(job)
    if options.method == "negotiated":
        return _solve_negotiated(job)

    outcome = _search(job)
    job.timings["search"] = time.perf_counter() - started - job.timings["zones"]
    if outcome.orders is None:
        explaining = time.perf_counter()
        # geometry: what the relaxation cannot satisfy is what no schedule can
        explained = job.relaxation if job.rects is not None else job
        why = _explain_infeasible(explained, outcome, explained.repaired or fcfs)
        job.add_time("explanation", time.perf_counter() - explaining)
        return job.finish(why)
    status = "optimal" if outcome.status == "optimal" else "feasible"
    if options.objective == "agv-time" and outcome.value <= job.free_flow_value * (1 + 1e-12):
        status = "optimal"  # every AGV at its top speed: nothing is faster
    if status == "feasible" and np.isfinite(outcome.bound):
        report.update({"bound": outcome.bound, "gap": outcome.gap})
    if outcome.x is not None:
        x = outcome.x
        job.schedule_by = "the program with exact times (HiGHS), not smoothed"
    elif outcome.method == "heuristic":
        x = _least_schedule(job, outcome.orders)
        job.schedule_by = "longest paths (the least solution of the orders' difference constraints)"
    else:
        x = _schedule_of(job, outcome.orders)
    started_result = time.perf_counter()
    draft = _schedule(job, outcome.orders, x, status)
    job.add_time("result", time.perf_counter() - started_result)
    return _verified(job, draft)


def _prepare(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    options: SolveOptions,
    deadline: Deadline,
    started: float,
) -> _Job:
    """Zones, variables, forced and first-come orders: the job before any search.

    Raises :class:`TimeLimitReached` past ``deadline``: without all zones nothing is safe.
    """
    rects = None
    if zone_model(options) == "geometry":
        zones, rects = build_geometry(snapshot, css, deadline)
    else:
        zones = build_zones(snapshot, css, zone_model(options), deadline)
    deadline.require("zones")
    variables = build_variables(snapshot, zones, options.allow_wait, options.margin)
    forced, conflicts = forced_orders(zones)
    fcfs = fcfs_orders(snapshot, zones, forced)
    deadline.require("zones")
    report: dict[str, Any] = {
        "vehicles": len(snapshot.vehicles),
        "zones": len(zones),
        "forced_orders": len(forced),
    }
    job = _Job(
        snapshot, css, options, zones, variables, forced, report, started, fcfs, deadline=deadline
    )
    job.conflicts = conflicts
    job.rects = rects
    # Repairing keeps every first-come order unless it would close a cycle, so the repaired
    # orders differ from the first-come ones exactly when those are cyclic.
    repaired = job.repaired
    report["fcfs_cyclic"] = (
        repaired != fcfs
        if repaired is not None
        else not is_acyclic(snapshot, zones, fcfs, options.margin)
    )
    deadline.require("zones")
    job.timings["zones"] = time.perf_counter() - started
    return job


def zone_model(options: SolveOptions) -> str:
    """The zone model a solve runs on: the paper's program knows whole segments only."""
    if options.method == "paper" and options.zones == "geometry":
        return "pair"
    return options.zones


def _limit_text(options: SolveOptions) -> str:
    return f"the time limit of {options.time_limit:g} s (--time-limit)"


def _least_schedule(job: _Job, orders: Orders) -> np.ndarray:
    """The columns of the earliest schedule of these orders, which is optimal for them.

    Where waiting is allowed, an AGV that must lose time on a segment first drives at its
    v_min there and stands still for the rest, or as long as it must stand before it drives
    off into a zone (its drive-off time, :meth:`ConstraintGraph.drive_offs`).
    """
    snapshot, variables = job.snapshot, job.variables
    graph = job.graph
    t, _ = graph.earliest(orders, job.options.margin)
    if t is None:
        raise SolverError("the heuristic's orders have no schedule when solved again")
    x = np.zeros(variables.n)
    drive_offs = graph.drive_offs(t, snapshot)
    for i, times in enumerate(graph.times(t, snapshot)):
        v = snapshot.vehicles[i]
        base = int(variables.offsets[i])
        steps = np.diff(times)
        for k in range(len(v.path)):
            col = variables.wait_cols.get((i, k))
            wait = 0.0
            if col is not None:
                wait = max(0.0, steps[k] - v.d[k] / v.v_lo[k], drive_offs[i][k] - times[k])
                x[col] = wait
            phi = (steps[k] - wait) / v.d[k]
            x[base + k] = min(max(phi, 1.0 / v.v_hi[k]), 1.0 / v.v_lo[k])
    return x


def _search(job: _Job) -> SearchOutcome:
    if job.rects is not None or (job.zones and job.zones[0].relax is not None):
        return _search_geometry(job)
    return _search_orders(job)


#: Relative difference under which the two bounds of the geometry search meet.
BOUNDS_RTOL = 1e-9


def _search_geometry(job: _Job) -> SearchOutcome:
    """The order search of the ``geometry`` model, whose times inside segments are exact.

    The order searches run on difference constraints that bound those times from both
    sides: the restriction (``job.zones``, through the top speed of each segment's far
    side: every schedule it has is one of the model's) and the relaxation
    (:func:`relaxed`: every schedule of the model keeps it). Where the restriction's optimum
    meets the relaxation's (or free flow), it is the model's optimum; where the relaxation
    has none, the model has none. Otherwise the program with exact times
    (:func:`agvcoord.methods.milp.solve_geometry_milp`) decides, in the time that is left.
    ``--method milp`` is that program alone, ``heuristic`` the restriction's.
    """
    from agvcoord.methods.milp import solve_geometry_milp

    o = job.options
    search = job.deadline.share(SEARCH_SHARE)

    def exact_times(method: str) -> SearchOutcome:
        out = solve_geometry_milp(
            job.snapshot,
            job.zones,
            job.rects,
            job.forced,
            job.variables,
            o.objective,
            o.margin,
            search,
            method=method,
        )
        job.searches.append(out.summary())
        return out

    if o.method == "milp":
        if job.rects is None:
            return SearchOutcome("milp", "infeasible", None, np.inf, np.inf, 0.0)
        return exact_times("milp")
    upper = _search_orders(
        job, search.share(AUTO_EXACT_SHARE) if o.method != "heuristic" else search
    )
    floor = job.free_flow_value if o.objective == "agv-time" else -np.inf
    if upper.orders is not None and upper.value <= floor * (1 + BOUNDS_RTOL):
        return dataclasses.replace(upper, status="optimal", bound=upper.value)
    if o.method == "heuristic":
        # the restriction's "no schedule" is no proof: the model may still have one
        return dataclasses.replace(upper, status="feasible" if upper.orders else "unknown")
    # Nothing of the relaxation below the restriction's optimum proves that optimum.
    cutoff = (
        upper.value * (1 - BOUNDS_RTOL)
        if upper.orders is not None and upper.status == "optimal"
        else None
    )
    lower = _search_orders(
        job.relaxation, search.share(AUTO_EXACT_SHARE), relaxation=True, cutoff=cutoff
    )
    if lower.status == "bounded":
        return dataclasses.replace(upper, bound=upper.value)
    if lower.status == "infeasible":
        return dataclasses.replace(
            lower, method="exact", detail="the relaxation has no schedule: " + lower.detail
        )
    low = lower.value if lower.status == "optimal" else lower.bound
    if upper.orders is not None and low >= upper.value * (1 - BOUNDS_RTOL):
        return dataclasses.replace(upper, status="optimal", bound=upper.value)
    if job.rects is None or search.check("search"):
        if upper.orders is None:
            return dataclasses.replace(upper, status="unknown", bound=low)
        return dataclasses.replace(upper, status="feasible", bound=max(low, -np.inf))
    exact = exact_times("exact")
    if exact.status in ("optimal", "infeasible"):
        return exact
    candidates = [out for out in (upper, exact) if out.orders is not None]
    if not candidates:
        return dataclasses.replace(exact, bound=max(low, exact.bound))
    best = min(candidates, key=lambda out: out.value)
    return dataclasses.replace(best, status="feasible", bound=max(low, exact.bound))


def _search_orders(
    job: _Job,
    search: Deadline | None = None,
    relaxation: bool = False,
    cutoff: float | None = None,
) -> SearchOutcome:
    """The order searches of ``options.method`` on the job's zones (difference constraints)."""
    from agvcoord.methods.exact import solve_branch_and_bound
    from agvcoord.methods.heuristic import solve_heuristic
    from agvcoord.methods.milp import solve_milp

    o = job.options
    args = (job.snapshot, job.zones)
    outcomes: list[SearchOutcome] = []
    # One budget for all searches: auto's heuristic gets what its exact search left.
    if search is None:
        search = job.deadline.share(SEARCH_SHARE)
    if o.method == "milp":
        outcomes.append(
            solve_milp(
                *args,
                job.forced,
                job.variables,
                o.objective,
                o.margin,
                o.time_limit,
                deadline=search,
            )
        )
    if o.method in ("exact", "auto") or relaxation:
        # The first-come-first-served orders, made cycle-free, are an incumbent that costs
        # one longest-path pass. A heuristic incumbent prunes more, but on the samples its
        # own search cost more than the branch and bound saved (benchmarks/README.md).
        # The relaxation only has to show that nothing beats ``cutoff``: no incumbent.
        seed = None if relaxation else job.repaired
        outcomes.append(
            solve_branch_and_bound(
                *args,
                job.forced,
                job.variables,
                o.objective,
                o.margin,
                o.time_limit,
                o.node_limit,
                seed,
                job.graph,
                deadline=search.share(AUTO_EXACT_SHARE) if o.method == "auto" else search,
                cutoff=cutoff,
                classes=job.classes,
            )
        )
    if not relaxation and (
        o.method == "heuristic"
        or (o.method == "auto" and outcomes[-1].status not in ("optimal", "infeasible"))
    ):
        outcomes.append(
            solve_heuristic(
                *args, job.variables, o.objective, o.margin, o.time_limit, deadline=search
            )
        )
    job.searches.extend(
        {**out.summary(), "zones": "relaxation" if relaxation else "restriction"}
        if job.rects is not None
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


def _schedule_of(job: _Job, orders: Orders) -> np.ndarray:
    """The smoothed optimal schedule of these orders.

    Longest paths give the exact optimum of the orders' linear program (the earliest
    schedule, :func:`_least_schedule`) and its value; the smoothing program then picks, among
    all schedules within ``SMOOTH_RTOL`` of that value, the one with the least total waiting
    and, of those, the one that spreads slowdowns evenly (:func:`smooth_problem`). Where the
    smoothing program fails, the earliest schedule stands.
    """
    o = job.options
    x = _least_schedule(job, orders)
    if o.objective == "agv-time" and _objective_value(job, x) <= job.free_flow_value * (1 + 1e-12):
        return x  # every AGV at its top speed: the only schedule of that AGV-Time
    # Smoothing is a nicety: when there is no time for it, the optimal schedule stands as is.
    smoothing = job.deadline.share(SMOOTH_SHARE)
    if smoothing.check("smoothing"):
        return x
    started = time.perf_counter()
    lp = build_problem(job.snapshot, job.zones, orders, o.objective, o.margin, job.variables)
    built = time.perf_counter()
    job.add_time("build", built - started)
    if smoothing.check("smoothing"):
        return x
    try:
        smooth = smooth_problem(lp, _objective_value(job, x), smoothing.remaining())
    except SolverError:
        if smoothing.expired():
            smoothing.note("smoothing")
        return x  # smoothing is a nicety; the optimal schedule stands without it
    finally:
        job.add_time("smoothing", time.perf_counter() - built)
    job.lp_solves += smooth.solves
    job.add_time("solver", smooth.solver_seconds)
    if smooth.status != "optimal" or smooth.x is None:
        return x
    return smooth.x[: job.variables.n]


def _objective_value(job: _Job, x: np.ndarray) -> float:
    """AGV-Time or clearing time of the columns ``x`` (speeds and waits)."""
    variables = job.variables
    finish = []
    for i, v in enumerate(job.snapshot.vehicles):
        cols, vals = variables.time_row(i, len(v.path))
        finish.append(float(np.dot(x[cols], vals)))
    return max(finish) if job.options.objective == "clearing-time" else sum(finish)


def _snap_to_bounds(phi: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Put values the interior-point solver left a hair inside a bound onto the bound.

    Clarabel stops about 1e-9 short of active bounds; a speed of 1.4999999992 for a limit of
    1.5 is the limit. The verification that follows judges the snapped schedule.
    """
    phi = np.where(np.abs(phi - lb) <= SNAP_RTOL * np.abs(lb), lb, phi)
    return np.where(np.abs(phi - ub) <= SNAP_RTOL * np.abs(ub), ub, phi)


def _verified(job: _Job, result: dict[str, Any]) -> Result:
    draft = job.finish(result)
    started = time.perf_counter()
    check = verify_result(
        job.snapshot, draft, allow_wait=job.options.allow_wait, deadline=job.deadline
    )
    if not check.complete:
        return _unverified(job, draft, check, time.perf_counter() - started)
    if not check.passed:
        raise SolverError("the schedule failed its own verification: " + "; ".join(check.problems))
    return _with_verification(job, draft, check, time.perf_counter() - started)


def _free_flow_answer(job: _Job) -> Result | None:
    """Every AGV at its top speed, when that passes verification: then nothing is faster.

    Each completion time is then the least it can be, so the free-flow AGV-Time (and
    clearing time) bounds every schedule from below and this one attains it: ``optimal``,
    whatever the zone model would have said. None when it is not safe, or when the time
    limit stopped the check.
    """
    started = time.perf_counter()
    doubtful = _free_flow_doubts(job)
    if not doubtful and job.options.method != "negotiated":
        return None  # the search finds it, as its optimum, and names the zones' orders
    if not doubtful:
        doubtful = {(z.a, z.b) for z in job.zones}
    if _free_flow_collides(job.snapshot, doubtful):
        job.add_time("free_flow", time.perf_counter() - started)
        return None
    draft = free_flow_result(job.snapshot).model_dump(exclude_none=True)
    draft.pop("solver", None)
    draft["report"] = {
        "free_flow": True,
        "bound": draft["agv_time"]
        if job.options.objective == "agv-time"
        else draft["clearing_time"],
        "gap": 0.0,
    }
    job = dataclasses.replace(
        job,
        schedule_by="free flow: every AGV at its top speed, verified collision-free, so no "
        "schedule is faster",
    )
    out = job.finish(draft)
    check = verify_result(job.snapshot, out, deadline=job.deadline)
    seconds = time.perf_counter() - started
    job.add_time("free_flow", seconds)
    if not (check.complete and check.passed):
        return None
    _extra(out)["timings"]["free_flow"] = seconds
    return _with_verification(job, out, check, seconds)


def _free_flow_doubts(job: _Job) -> set[tuple[int, int]]:
    """The pairs of AGVs whose zones every AGV at its top speed does not keep one way or the
    other (a forced order its way; one order per group). Empty: the order search returns
    free flow as its optimum."""
    times = free_flow_times(job.snapshot)
    margin = job.options.margin
    group_ok: dict[int, set[int]] = {}
    doubts: set[tuple[int, int]] = set()
    for z in job.zones:
        holds = set()
        for first in (z.a, z.b):
            second = z.other(first)
            leaves = times[first][z.exit_boundary(first)] - z.slack(first) + margin
            if leaves <= times[second][z.enter_boundary(second)] + 1e-9:
                holds.add(first)
        if z.index in job.forced:
            holds &= {job.forced[z.index]}
        if z.group >= 0:
            holds = group_ok.setdefault(z.group, holds) & holds
            group_ok[z.group] = holds
        if not holds:
            doubts.add((z.a, z.b))
    if job.conflicts:
        doubts |= {(c.zone.a, c.zone.b) for c in job.conflicts}
    return doubts


def _free_flow_collides(snapshot: Snapshot, pairs: set[tuple[int, int]]) -> bool:
    """Whether two of these AGVs come closer than ``delta`` at their top speeds: the exact
    distance of the doubtful pairs only, before the whole verification."""
    from agvcoord.solve.verification import SEPARATION_RTOL, min_distance, motion_of

    times = free_flow_times(snapshot)
    motions = {}
    for i in {i for pair in pairs for i in pair}:
        t = times[i]
        motions[i] = motion_of(snapshot, snapshot.vehicles[i], t[:-1], np.zeros(len(t) - 1), t[1:])
    delta = snapshot.roadmap.delta
    return any(
        min_distance(motions[a], motions[b])[0] < delta * (1 - SEPARATION_RTOL)
        for a, b in sorted(pairs)
    )


def _unverified(job: _Job, draft: Result, check: Any, seconds: float) -> Result:
    """What is left when the time limit stopped verification: no schedule can be claimed."""
    value = f"{draft.agv_time:.6g} s" if draft.agv_time is not None else "unknown"
    out = job.finish(
        _infeasible(
            f"{_limit_text(job.options)} was reached while verifying the schedule found "
            f"(AGV-Time {value}); a schedule that did not pass the whole verification is not "
            "reported, and infeasibility is not proven (a longer --time-limit lets "
            "verification finish)",
            job.names,
            [],
            proven=False,
        )
    )
    extra = _extra(out)
    extra["report"]["verification"] = check.to_dict()
    extra["timings"]["verification"] = seconds
    extra["timings"]["total"] = time.perf_counter() - job.started
    return out


def _with_verification(job: _Job, draft: Result, check: Any, seconds: float) -> Result:
    """The result with its verification report and timing, without validating it again."""
    extra = _extra(draft)
    extra["report"]["verification"] = check.to_dict()
    extra["report"].update(job.time_limit_report())
    extra["timings"]["verification"] = seconds
    extra["timings"]["total"] = time.perf_counter() - job.started
    return draft


def _extra(result: Result) -> dict[str, Any]:
    """The fields a result has beyond the model's (report, timings, ...), to fill in place."""
    assert result.model_extra is not None  # the model allows extra fields
    return result.model_extra


def _solve_paper(job: _Job) -> Result:
    from agvcoord.methods.paper import solve_paper

    o = job.options
    # The paper has no waiting; its program is in the speeds alone.
    variables = build_variables(job.snapshot, job.zones, False, o.margin)
    job = dataclasses.replace(job, variables=variables, schedule_by="SLSQP (the paper's eq. 36)")
    out = solve_paper(
        job.snapshot,
        job.zones,
        variables,
        o.objective,
        o.margin,
        deadline=job.deadline.share(SEARCH_SHARE),
    )
    job.searches.append(
        {
            "method": "paper",
            "status": "feasible" if out.x is not None else "unknown",
            "seconds": out.seconds,
            "iterations": out.iterations,
            "detail": out.message,
        }
    )
    job.timings["search"] = out.seconds
    if out.x is None:
        why = (
            f"{_limit_text(o)} stopped it after {out.iterations} iteration(s), before any "
            "iterate satisfied every zone's constraint (eq. 17)"
            if out.stopped
            else out.message
        )
        return job.finish(
            _infeasible(
                f"the paper's method (SLSQP from the all-fastest start) found no schedule: "
                f"{why}; infeasibility is not proven (try --method exact)",
                job.names,
                [],
                proven=False,
            )
        )
    times = variables.times(out.x)
    orders = {
        z.index: (
            z.a
            if zone_window(z, z.a, times, job.snapshot)[0]
            <= zone_window(z, z.b, times, job.snapshot)[0]
            else z.b
        )
        for z in job.zones
    }
    result = _schedule(job, orders, out.x, "feasible")
    draft = job.finish(result)
    started = time.perf_counter()
    check = verify_result(job.snapshot, draft, deadline=job.deadline)
    if not check.complete:
        return _unverified(job, draft, check, time.perf_counter() - started)
    if not check.passed:
        return job.finish(
            _infeasible(
                "the paper's method (SLSQP) returned speeds that fail verification ("
                + "; ".join(check.problems[:3])
                + "); infeasibility is not proven (try --method exact)",
                job.names,
                [],
                proven=False,
            )
        )
    return _with_verification(job, draft, check, time.perf_counter() - started)


def _solve_negotiated(job: _Job) -> Result:
    """The negotiated strategy: top speed, stops at zone entrances, priorities searched."""
    from agvcoord.methods.negotiated import search_priorities

    o = job.options
    snapshot, zones, names = job.snapshot, job.zones, job.names
    job = dataclasses.replace(
        job, schedule_by="event-driven negotiation by priority", stands_still=True
    )
    found = search_priorities(
        snapshot, zones, o.objective, o.margin, o.seed, deadline=job.deadline.share(SEARCH_SHARE)
    )
    job.searches.append(
        {
            "method": "negotiated",
            "status": "feasible" if found.best.finished else "unknown",
            "seconds": found.seconds,
            "runs": found.runs,
            "deadlocks": found.deadlocks,
            "priority": [
                names[i] for i in sorted(range(len(names)), key=lambda i: found.best.rank[i])
            ],
        }
    )
    job.timings["search"] = found.seconds
    run = found.best
    if not run.finished:
        stuck = [names[i] for i in run.deadlock]
        return job.finish(
            _infeasible(
                f"deadlock: {', '.join(stuck)} wait for each other under every priority order "
                f"tried ({found.runs} runs); an AGV already inside a zone goes first there, and "
                "here that leaves no order in which everyone can finish",
                stuck,
                [],
                proven=False,
            )
        )
    vehicles = []
    for i, v in enumerate(snapshot.vehicles):
        segs = []
        for k, sid in enumerate(v.path):
            wait = float(run.depart[i][k] - run.arrive[i][k])
            segs.append(
                {
                    "id": sid,
                    "velocity": float(v.v_hi[k]),
                    "enter": float(run.arrive[i][k]),
                    "exit": float(run.arrive[i][k + 1]),
                    "wait": wait if wait > WAIT_TOL else 0.0,
                    "bound": "v_max",
                }
            )
        vehicles.append({"id": v.id, "completion_time": float(run.arrive[i][-1]), "segments": segs})
    conflicts = []
    for z in zones:
        first = run.orders[z.index]
        second = z.other(first)

        def occupied(i: int, z: Zone = z) -> list[float]:
            # From driving into the zone (after any wait at its entrance) to leaving it.
            return [
                float(run.depart[i][z.enter_boundary(i)]),
                float(run.arrive[i][z.exit_boundary(i)]),
            ]

        w_first, w_second = occupied(first), occupied(second)
        conflicts.append(
            {
                "zone": zone_name(z),
                "vehicles": [names[z.a], names[z.b]],
                "first": names[first],
                "windows": {names[first]: w_first, names[second]: w_second},
                "segments": {
                    names[z.a]: _zone_segments(snapshot, z, z.a),
                    names[z.b]: _zone_segments(snapshot, z, z.b),
                },
                "slack": w_second[0] - w_first[1],
                "forced": z.index in job.forced,
            }
        )
    done = run.completion()
    waits = run.waits()
    job.report["waiting"] = {
        "total": float(sum(float(w.sum()) for w in waits)),
        "worst": float(max(float(w.sum()) for w in waits)),
        "per_vehicle": {names[i]: float(w.sum()) for i, w in enumerate(waits)},
    }
    result = {
        "status": "feasible",
        "agv_time": float(sum(done)),
        "clearing_time": float(max(done)),
        "vehicles": vehicles,
        "conflicts": conflicts,
    }
    draft = job.finish(result)
    started = time.perf_counter()
    check = verify_result(snapshot, draft, deadline=job.deadline)
    if not check.complete:
        return _unverified(job, draft, check, time.perf_counter() - started)
    if not check.passed:
        raise SolverError(
            "the negotiated schedule failed verification: " + "; ".join(check.problems)
        )
    return _with_verification(job, draft, check, time.perf_counter() - started)


def _segment_model_hint(job: _Job) -> str:
    if job.options.zones != "pair":
        return ""
    try:
        finer = build_zones(job.snapshot, job.css, "geometry", job.deadline.share(1.0, "hint"))
    except TimeLimitReached:
        return ""
    _, conflicts = forced_orders(finer)
    if conflicts:
        return ""
    return (
        "; the exact geometry (--zones geometry, the default) has no conflict at time 0 here "
        "and may give a schedule"
    )


def zone_name(zone: Zone) -> str:
    return f"z{zone.index + 1}"


def _infeasible(
    reason: str,
    vehicles: list[str],
    zones: list[str],
    proven: bool,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    return {
        "status": "infeasible",
        "agv_time": None,
        "clearing_time": None,
        "vehicles": [],
        "conflicts": [],
        "reason": reason,
        "at_fault": {"vehicles": vehicles, "zones": zones},
        "report": {"infeasibility_proven": proven, **(extra or {})},
    }


#: Slack of an order arc in the least times above which it does not shape them [s].
SLACK_TOL = 1e-7


def _slack(graph: Any, zone: Zone, first: int, times: np.ndarray, margin: float) -> float:
    """``T(second enters) - T(first exits) - margin`` in ``times``: how loose the order is
    (through the zone's order arc, which its slack shortens)."""
    second = zone.other(first)
    leaves = times[graph.base[first] + zone.exit_boundary(first)]
    enters = times[graph.base[second] + zone.enter_boundary(second)]
    return float(enters - leaves - margin + zone.slack(first))


#: Runs of zones at most this long are filtered one by one; longer ones are first tried whole
#: (4 was the fastest of 1 to 16 on 11-AGV snapshots of the samples; the subset is the same).
FILTER_BLOCK = 4


def _deletion_filter(
    graph: Any, zones: list[Zone], orders: Orders, margin: float, deadline: Deadline | None = None
) -> Orders:
    """An irreducible infeasible subset of infeasible ``orders``: the deletion filter.

    Past ``deadline`` it stops where it is (noted as the ``explanation`` cut short): what it
    keeps is then still infeasible, but not irreducible.

    Zone by zone in index order, an order is dropped when the rest stays infeasible. Two
    shortcuts give the very same subset with fewer longest-path solves:

    - an order arc with slack in the least times of what is kept does not shape them, so
      dropping it leaves the rest as infeasible as it was, with no check;
    - a run of zones whose orders can all go at once is dropped at once: had they been
      tried one by one, each would have been dropped (more orders kept only keep the rest
      infeasible). A run that cannot go whole is split in halves, first half first.
    """
    keep = orders
    times, _ = graph.least_times(keep, margin)

    def without(block: set[int]) -> tuple[Orders, Any] | None:
        """The kept orders minus ``block`` and their times, if they are still infeasible."""
        trial = {z: f for z, f in keep.items() if z not in block}
        trial_times, late = graph.least_times(trial, margin)
        infeasible = trial_times is None or late > LATE_TOL
        return (trial, trial_times) if infeasible else None

    def visit(block: list[int]) -> None:
        nonlocal keep, times
        if deadline is not None and deadline.check("explanation"):
            return
        if len(block) > FILTER_BLOCK:
            found = without(set(block))
            if found is not None:
                keep, times = found
                return
            visit(block[: len(block) // 2])
            visit(block[len(block) // 2 :])
            return
        for zi in block:
            if times is not None and _slack(graph, zones[zi], keep[zi], times, margin) > SLACK_TOL:
                del keep[zi]
                continue
            if deadline is not None and deadline.check("explanation"):
                return
            found = without({zi})
            if found is not None:
                keep, times = found

    visit(sorted(orders))
    return keep


def _explain_infeasible(job: _Job, outcome: SearchOutcome, orders: Orders) -> dict[str, Any]:
    """Why there is no schedule: a core of AGVs and zones, precedences that conflict, fixes.

    For the first-come order, a deletion filter drops each precedence in turn and keeps it
    dropped while the rest is still infeasible: what is left is irreducible. With
    ``diagnose`` the exact search then finds an irreducible set of AGVs and zones over all
    orders, and numbers that would fix it (:mod:`agvcoord.solve.diagnosis`).
    """
    snapshot, zones, o = job.snapshot, job.zones, job.options
    names = job.names
    proven = outcome.status == "infeasible"

    # Feasibility of fixed orders is a question of difference constraints: longest paths
    # answer it exactly and far faster than an LP solver, which matters with hundreds of zones.
    graph = job.graph
    keep = _deletion_filter(graph, zones, dict(orders), o.margin, job.deadline)
    fastest = [np.concatenate(([0.0], np.cumsum(v.d / v.v_hi))) for v in snapshot.vehicles]
    slowest = [np.concatenate(([0.0], np.cumsum(v.d / v.v_lo))) for v in snapshot.vehicles]
    conflicting: list[dict[str, Any]] = []
    for zi, first in sorted(keep.items()):
        z = zones[zi]
        second = z.other(first)
        # through the order arc: the part of the boundary segments outside the zone, at top
        # speed, is the zone's slack
        earliest_exit = float(fastest[first][z.exit_boundary(first)]) - z.slack(first)
        latest_enter = float(slowest[second][z.enter_boundary(second)])
        inside = " (it is already inside)" if zi in job.forced else ""
        conflicting.append(
            {
                "zone": zone_name(z),
                "first": names[first],
                "second": names[second],
                "forced": zi in job.forced,
                "earliest_exit_of_first": earliest_exit,
                "latest_enter_of_second": latest_enter,
                "constraint": (
                    f"{names[first]} goes first{inside} and leaves "
                    f"{'/'.join(_zone_segments(snapshot, z, first))} at {earliest_exit:.3g} s at "
                    f"the earliest; {names[second]} enters "
                    f"{'/'.join(_zone_segments(snapshot, z, second))} by {latest_enter:.3g} s at "
                    "the latest, even at its v_min"
                ),
            }
        )
    firsts = sorted({str(c["first"]) for c in conflicting})
    seconds = sorted({str(c["second"]) for c in conflicting})
    involved = sorted(set(firsts) | set(seconds)) or names
    if proven:
        head = f"no schedule exists ({outcome.method} search: every order of the conflict zones is infeasible)"
    elif "search" in job.deadline.cut:
        head = (
            f"no schedule was found: {_limit_text(o)} was reached before the {outcome.method} "
            "search could find one or prove infeasibility"
        )
    else:
        head = (
            f"no schedule was found ({outcome.method} search stopped before it could prove "
            "infeasibility)"
        )
    detail = "; ".join(str(c["constraint"]) for c in conflicting)
    reason = f"{head}; with the first-come order these precedences cannot all hold: {detail}"
    extra: dict[str, Any] = {"conflicting_constraints": conflicting}
    if o.diagnose:
        from agvcoord.solve.diagnosis import Setting, diagnose

        setting = Setting(o.objective, o.margin, o.allow_wait, o.zones, min(2.0, o.time_limit))
        found = diagnose(snapshot, job.css, setting, deadline=job.deadline)
        extra["diagnosis"] = found
        if found.get("proven"):
            proven = True
            involved = list(found["vehicles"])
            cut = {"vehicles", "zones"} & set(found.get("incomplete", []))
            core = (
                "a core that the time limit left partly reduced" if cut else "an irreducible core"
            )
            reason = (
                f"no schedule exists: {', '.join(involved)} cannot all pass their "
                f"{len(found['zones'])} shared zone(s) within their speed bounds ({core}); "
                f"{detail}"
            )
            fixes = [f["text"] for f in found["fixes"]]
            reason += (
                (". What would fix it: " + "; ".join(fixes))
                if fixes
                else (". No change of v_min, waiting or zone model alone fixes it")
            )
    if not o.diagnose or "fixes" not in extra.get("diagnosis", {}):
        reason += f". A lower v_min for {', '.join(seconds)} or a higher v_max for {', '.join(firsts)} would help"
    return _infeasible(reason, involved, [str(c["zone"]) for c in conflicting], proven, extra)


def _zone_segments(snapshot: Snapshot, zone: Zone, vehicle: int) -> list[str]:
    path = snapshot.vehicles[vehicle].path
    return [path[k] for k in zone.positions(vehicle)]


def _schedule(job: _Job, orders: Orders, x: np.ndarray, status: str) -> dict[str, Any]:
    snapshot, zones, variables = job.snapshot, job.zones, job.variables
    x = x.copy()
    n_phi = variables.n_phi
    x[:n_phi] = _snap_to_bounds(x[:n_phi], variables.lb[:n_phi], variables.ub[:n_phi])
    wait_cols = slice(n_phi, variables.n)
    x[wait_cols] = np.where(x[wait_cols] < WAIT_TOL, 0.0, x[wait_cols])  # solver dust, not a wait
    times = variables.times(x)
    phi = x[:n_phi]
    names = job.names
    vehicles = []
    for i, v in enumerate(snapshot.vehicles):
        base = int(variables.offsets[i])
        waits = variables.waits(x, i)
        segs = []
        velocities = 1.0 / phi[base : base + len(v.path)]
        # np.isclose(velocity, bound, rtol=SNAP_RTOL, atol=0), for the whole path at once
        at_max = np.abs(velocities - v.v_hi) <= SNAP_RTOL * np.abs(v.v_hi)
        at_min = np.abs(velocities - v.v_lo) <= SNAP_RTOL * np.abs(v.v_lo)
        for k, sid in enumerate(v.path):
            velocity = float(velocities[k])
            bound = "v_max" if at_max[k] else "v_min" if at_min[k] else None
            seg: dict[str, Any] = {
                "id": sid,
                "velocity": velocity,
                "enter": float(times[i][k]),
                "exit": float(times[i][k + 1]),
                "wait": float(waits[k]),
            }
            if bound:
                seg["bound"] = bound
            segs.append(seg)
        vehicles.append({"id": v.id, "completion_time": float(times[i][-1]), "segments": segs})
    conflicts: list[dict[str, Any]] = []
    all_waits = [variables.waits(x, i) for i in range(len(snapshot.vehicles))]
    windows = zone_windows(snapshot, zones, times, all_waits).tolist()
    # geometry: one conflict per connected part, the hull of its zones
    hull: dict[int, list[Any]] = {}
    for z, w in zip(zones, windows, strict=True):
        if z.group < 0 or z.a_span is None or z.b_span is None:
            first = orders[z.index]
            second = z.other(first)
            slack = float(
                times[second][z.enter_boundary(second)]
                + all_waits[second][z.enter_boundary(second)]  # drives off after its wait
                - times[first][z.exit_boundary(first)]
                + z.slack(first)
            )
            conflicts.append(
                {
                    "zone": zone_name(z),
                    "vehicles": [names[z.a], names[z.b]],
                    "first": names[first],
                    "windows": {names[z.a]: w[:2], names[z.b]: w[2:]},
                    "segments": {
                        names[z.a]: _zone_segments(snapshot, z, z.a),
                        names[z.b]: _zone_segments(snapshot, z, z.b),
                    },
                    "slack": slack,
                    "forced": z.index in job.forced,
                }
            )
            continue
        found = hull.get(z.group)
        if found is None:
            # a geometry conflict has no one slack: its windows may overlap (a follower)
            entry = {
                "zone": zone_name(z),
                "vehicles": [names[z.a], names[z.b]],
                "first": names[orders[z.index]],
                "forced": False,
            }
            conflicts.append(entry)
            found = hull[z.group] = [entry, z, [*w], [*z.a_span, *z.b_span], set(), set()]
        entry, lead, win, span, seg_a, seg_b = found
        win[0], win[1] = min(win[0], w[0]), max(win[1], w[1])
        win[2], win[3] = min(win[2], w[2]), max(win[3], w[3])
        span[0], span[1] = min(span[0], z.a_span[0]), max(span[1], z.a_span[1])
        span[2], span[3] = min(span[2], z.b_span[0]), max(span[3], z.b_span[1])
        seg_a.update(z.a_positions)
        seg_b.update(z.b_positions)
        entry["forced"] = entry["forced"] or z.index in job.forced
    for entry, lead, win, span, seg_a, seg_b in hull.values():
        a, b = names[lead.a], names[lead.b]
        path_a, path_b = snapshot.vehicles[lead.a].path, snapshot.vehicles[lead.b].path
        entry["windows"] = {a: win[:2], b: win[2:]}
        entry["segments"] = {
            a: [path_a[k] for k in sorted(seg_a)],
            b: [path_b[k] for k in sorted(seg_b)],
        }
        entry["intervals"] = {a: span[:2], b: span[2:]}
    completions = [float(t[-1]) for t in times]
    return {
        "status": status,
        "agv_time": float(sum(completions)),
        "clearing_time": float(max(completions)),
        "vehicles": vehicles,
        "conflicts": conflicts,
    }
