"""The schedule of a solve and the result that reports it, verified once.

The columns of a schedule (``phi = 1/v`` and waits, :class:`agvcoord.solve.problem.Variables`)
come from the orders' least times (:func:`least_schedule`), smoothed among the schedules of
equal value (:func:`smoothed_schedule`), or from a method that timed them itself. They are
put on the speed bounds where the solver left them a hair inside (:func:`snap_to_bounds`),
turned into the result's vehicles and conflicts (:func:`schedule_draft`), given the solve's
report, options, solver and timings (:func:`finish`) and checked by
:func:`agvcoord.solve.verification.verify_result` (:func:`verified`): nothing that fails the
check is reported as a schedule.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agvcoord.errors import SolverError
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.conflicts import row_slacks
from agvcoord.solve.free_flow import free_flow_result
from agvcoord.solve.motion import min_distances, motions_of
from agvcoord.solve.objective import objective_value
from agvcoord.solve.ordering import Orders, zone_windows
from agvcoord.solve.problem import build_problem
from agvcoord.solve.smoothing import LPSolution, build_face, smooth_face, smooth_problem
from agvcoord.solve.state import SolveState
from agvcoord.solve.verification import SEPARATION_RTOL, Verification, verify_result
from agvcoord.solve.zones import build_geometry, zone_name

#: Relative distance to a speed bound under which a speed is put on the bound.
SNAP_RTOL = 1e-8
#: Waits shorter than this are taken as none [s].
WAIT_TOL = 1e-7
#: What the smoothing program with waits costs per nonzero of its constraint matrix [s]: the
#: median of the 15-40 AGV campaign (`benchmarks/time_limit.py --campaign` at a 10 s limit:
#: 6 programs of 13,562 to 55,922 nonzeros, 0.17 to 4.5 s, 20 to 80 us a nonzero). Where
#: the time left is less, it is not started: clarabel stops only between its iterations.
SMOOTH_SECONDS_PER_NONZERO = 20e-6
#: The smoothing takes at most this share of what the search left, verification the rest.
SMOOTH_SHARE = 0.5


def least_schedule(state: SolveState, orders: Orders) -> np.ndarray:
    """The columns of the earliest schedule of these orders, which is optimal for them.

    Where waiting is allowed, an AGV that must lose time on a segment first drives at its
    v_min there and stands still for the rest, or as long as it must stand before it drives
    off into a zone (its drive-off time, :meth:`ConstraintGraph.drive_offs`).
    """
    snapshot, variables = state.snapshot, state.variables
    graph = state.graph
    t, _ = graph.earliest(orders, state.options.time_margin)
    if t is None:
        raise SolverError("the heuristic's orders have no schedule when solved again")
    n_phi, offsets = variables.n_phi, variables.offsets
    owner = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    start = graph.base[owner] + (np.arange(n_phi) - offsets[owner])  # node of each start
    steps = t[start + 1] - t[start]
    lb, ub = variables.lb[:n_phi], variables.ub[:n_phi]
    x = np.zeros(variables.n)
    if variables.wait_cols:
        keys = np.array(list(variables.wait_cols), dtype=int).reshape(-1, 2)
        at = offsets[keys[:, 0]] + keys[:, 1]  # the segment of each wait column
        drive_offs = np.concatenate(graph.drive_offs(t, snapshot))
        wait = np.maximum(
            np.maximum(0.0, steps[at] - variables.d[at] * ub[at]), drive_offs[at] - t[start[at]]
        )
        x[list(variables.wait_cols.values())] = wait
        steps[at] -= wait
    x[:n_phi] = np.minimum(np.maximum(steps / variables.d, lb), ub)
    return x


def columns_value(state: SolveState, x: np.ndarray) -> float:
    """The objective of the columns ``x`` (speeds and waits) [s]."""
    variables = state.variables
    steps = variables.d * x[: variables.n_phi]
    for (i, k), col in variables.wait_cols.items():
        steps[variables.offsets[i] + k] += x[col]
    done = np.concatenate(([0.0], np.cumsum(steps)))
    completions = done[variables.offsets[1:]] - done[variables.offsets[:-1]]
    return objective_value(completions.tolist(), state.options.objective)


def smoothed_schedule(state: SolveState, orders: Orders) -> np.ndarray:
    """The smoothed optimal schedule of these orders.

    Longest paths give the exact optimum of the orders' linear program (the earliest
    schedule, :func:`least_schedule`) and its value; the smoothing program then picks, among
    the schedules of that value, the one that spreads slowdowns evenly: without waiting over
    the times the optimum leaves free (:func:`build_face`, :func:`smooth_face`), with
    waiting among all schedules within ``SMOOTH_RTOL`` of that value, first the one with
    the least total waiting (:func:`smooth_problem`). Where the smoothing program fails,
    the earliest schedule stands.
    """
    o = state.options
    x = least_schedule(state, orders)
    value = columns_value(state, x)
    if o.objective == "agv-time" and state.at_free_flow(value):
        return x  # every AGV at its top speed: the only schedule of that AGV-Time
    # Smoothing is a nicety: when there is no time for it, the optimal schedule stands as is;
    # it never takes the time kept back for verification.
    smoothing = state.deadline.share(SMOOTH_SHARE, keep=state.reserve)
    if smoothing.check("smoothing"):
        return x
    started = time.perf_counter()
    smooth: Callable[[float | None, str], LPSolution]
    if state.variables.wait_cols:
        lp = build_problem(
            state.snapshot, state.zones, orders, o.objective, o.time_margin, state.variables
        )
        if smoothing.remaining() < SMOOTH_SECONDS_PER_NONZERO * lp.G.nnz:
            smoothing.note("smoothing")  # it would not end in time: the schedule stands
            state.add_time("build", time.perf_counter() - started)
            return x
        smooth = functools.partial(smooth_problem, lp, value)
    else:
        try:
            face = build_face(state.variables, state.graph, orders, x, o.objective, o.time_margin)
        except SolverError:
            return x
        smooth = functools.partial(smooth_face, face)
    built = time.perf_counter()
    state.add_time("build", built - started)
    if smoothing.check("smoothing"):
        return x
    try:
        found = smooth(smoothing.remaining(), o.qp_solver)
    except SolverError:
        if smoothing.expired():
            smoothing.note("smoothing")
        return x  # smoothing is a nicety; the optimal schedule stands without it
    finally:
        state.add_time("smoothing", time.perf_counter() - built)
        state.mark("smoothing")
    state.lp_solves += found.solves
    state.add_time("solver", found.solver_seconds)
    if found.status != "optimal" or found.x is None:
        return x
    return found.x[: state.variables.n]


def snap_to_bounds(phi: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Put values the interior-point solver left a hair inside a bound onto the bound.

    Clarabel stops about 1e-9 short of active bounds; a speed of 1.4999999992 for a limit of
    1.5 is the limit. The verification that follows judges the snapped schedule.
    """
    phi = np.where(np.abs(phi - lb) <= SNAP_RTOL * np.abs(lb), lb, phi)
    return np.where(np.abs(phi - ub) <= SNAP_RTOL * np.abs(ub), ub, phi)


def draft(
    status: str, vehicles: list[dict[str, Any]], conflicts: list[dict[str, Any]]
) -> dict[str, Any]:
    """A result with a schedule, before :func:`finish`: its AGV-Time and clearing time from
    the vehicles' completion times."""
    completions = [float(v["completion_time"]) for v in vehicles]
    return {
        "status": status,
        "agv_time": objective_value(completions, "agv-time"),
        "clearing_time": objective_value(completions, "clearing-time"),
        "vehicles": vehicles,
        "conflicts": conflicts,
    }


def schedule_draft(state: SolveState, orders: Orders, x: np.ndarray, status: str) -> dict[str, Any]:
    """The draft result of the columns ``x`` for these orders: vehicles and conflicts."""
    snapshot, variables = state.snapshot, state.variables
    x = x.copy()
    n_phi = variables.n_phi
    x[:n_phi] = snap_to_bounds(x[:n_phi], variables.lb[:n_phi], variables.ub[:n_phi])
    wait_cols = slice(n_phi, variables.n)
    x[wait_cols] = np.where(x[wait_cols] < WAIT_TOL, 0.0, x[wait_cols])  # solver dust, not a wait
    times = variables.times(x)
    all_waits = [variables.waits(x, i) for i in range(len(snapshot.vehicles))]
    velocities = 1.0 / x[:n_phi]
    v_max = np.concatenate([v.v_max for v in snapshot.vehicles])
    v_min = np.concatenate([v.v_min for v in snapshot.vehicles])
    # np.isclose(velocity, bound, rtol=SNAP_RTOL, atol=0), for every segment at once
    at_max = np.abs(velocities - v_max) <= SNAP_RTOL * np.abs(v_max)
    at_min = np.abs(velocities - v_min) <= SNAP_RTOL * np.abs(v_min)
    bounds = np.where(at_max, "v_max", np.where(at_min, "v_min", "")).tolist()
    speeds = velocities.tolist()
    vehicles = []
    for i, v in enumerate(snapshot.vehicles):
        base = int(variables.offsets[i])
        t, w = times[i].tolist(), all_waits[i].tolist()
        segs = []
        for k, sid in enumerate(v.path):
            seg: dict[str, Any] = {
                "id": sid,
                "velocity": speeds[base + k],
                "enter": t[k],
                "exit": t[k + 1],
                "wait": w[k],
            }
            if bounds[base + k]:
                seg["bound"] = bounds[base + k]
            segs.append(seg)
        vehicles.append({"id": v.id, "completion_time": t[-1], "segments": segs})
    return draft(status, vehicles, result_conflicts(state, times, all_waits, orders))


#: Slacks of the two orders of a conflict closer than this are a tie [s]: the order the
#: solve chose, if any, stands.
ORDER_TIE = 1e-9


def result_conflicts(
    state: SolveState,
    times: list[np.ndarray],
    waits: list[np.ndarray],
    orders: Orders | None = None,
) -> list[dict[str, Any]]:
    """Every conflict of a schedule, for the result: one per zone of a whole-segment model,
    one per connected conflict (group) of ``geometry`` zones, in the order of their first
    zone, whatever found the schedule (free flow included).

    ``times`` are each AGV's boundary times, ``waits`` its waits at each segment's start [s].
    ``first`` is the order the schedule realizes, read from these times; ``slack`` is the
    least, over the conflict's rows (the rectangles of :func:`~agvcoord.solve.conflicts.
    rectangles`, or a whole-segment zone's window ends), of the second's time at its side
    (reaching it) minus the first's at its own (leaving it): how late the first may run
    before the order binds (:func:`conflict_slacks`). A schedule of the model keeps it at
    least the time margin. ``orders`` (the solve's, when it has them) only break ties.
    """
    snapshot, names, zones = state.snapshot, state.names, state.zones
    if not zones:
        return []
    windows = zone_windows(snapshot, zones, times, waits).tolist()
    slack_a, slack_b = conflict_slacks(state, times, waits)
    parts: dict[int, list[int]] = {}  # conflict -> its zones, in order
    for n, z in enumerate(zones):
        parts.setdefault(z.group if z.group >= 0 else -1 - n, []).append(n)
    out = []
    for key, part in parts.items():
        lead = zones[part[0]]
        a, b = names[lead.a], names[lead.b]
        s_a, s_b = slack_a[key], slack_b[key]
        chosen = None if orders is None else orders.get(lead.index)
        if abs(s_a - s_b) <= ORDER_TIE and chosen is not None:
            first = chosen
        else:
            first = lead.a if s_a >= s_b else lead.b
        w = np.array([windows[n] for n in part])
        path_a, path_b = snapshot.vehicles[lead.a].path, snapshot.vehicles[lead.b].path
        seg_a = sorted({k for n in part for k in zones[n].a_positions})
        seg_b = sorted({k for n in part for k in zones[n].b_positions})
        conflict: dict[str, Any] = {
            "zone": zone_name(lead),
            "vehicles": [a, b],
            "first": names[first],
            "windows": {
                a: [float(w[:, 0].min()), float(w[:, 1].max())],
                b: [float(w[:, 2].min()), float(w[:, 3].max())],
            },
            "segments": {a: [path_a[k] for k in seg_a], b: [path_b[k] for k in seg_b]},
            "slack": (s_a if first == lead.a else s_b) + 0.0,  # no -0.0
            "forced": any(zones[n].index in state.forced for n in part),
        }
        spans = np.array([(*(zones[n].a_span or ()), *(zones[n].b_span or ())) for n in part])
        if spans.shape[1] == 4:  # geometry: where on each path
            conflict["intervals"] = {
                a: [float(spans[:, 0].min()), float(spans[:, 1].max())],
                b: [float(spans[:, 2].min()), float(spans[:, 3].max())],
            }
        out.append(conflict)
    return out


def conflict_slacks(
    state: SolveState, times: list[np.ndarray], waits: list[np.ndarray]
) -> tuple[dict[int, float], dict[int, float]]:
    """Per conflict, its slack with ``a`` first and with ``b`` first [s]: the least over its
    rows of the second's time reaching its side minus the first's leaving its own.

    A ``geometry`` conflict (keyed by its group) has the rectangles of its group as rows
    (:func:`~agvcoord.solve.conflicts.row_slacks`); a whole-segment zone ``n`` (keyed
    ``-1 - n``) has one, its window: the second drives into the zone after any wait at its
    entrance, the first leaves it at its exit boundary.
    """
    zones = state.zones
    slack_a: dict[int, float] = {}
    slack_b: dict[int, float] = {}
    for n, z in enumerate(zones):
        if z.group >= 0:
            continue
        a_in, a_out = z.enter_boundary(z.a), z.exit_boundary(z.a)
        b_in, b_out = z.enter_boundary(z.b), z.exit_boundary(z.b)
        slack_a[-1 - n] = float(times[z.b][b_in] + waits[z.b][b_in] - times[z.a][a_out])
        slack_b[-1 - n] = float(times[z.a][a_in] + waits[z.a][a_in] - times[z.b][b_out])
    groups = {z.group for z in zones if z.group >= 0}
    if groups:
        rects = state.rects
        if rects is None:  # a state built without them: the zones' own rectangles
            rects = build_geometry(state.snapshot, state.css)[1]
        group = rects[6]
        row_a, row_b = row_slacks(state.snapshot, rects, times, waits)
        n_groups = int(group.max()) + 1
        least_a = np.full(n_groups, np.inf)
        least_b = np.full(n_groups, np.inf)
        np.minimum.at(least_a, group, row_a)
        np.minimum.at(least_b, group, row_b)
        for g in groups:
            slack_a[g], slack_b[g] = float(least_a[g]), float(least_b[g])
    return slack_a, slack_b


def finish(state: SolveState, result: dict[str, Any]) -> Result:
    """The result of a draft: the solve's report, options, solver and timings, validated."""
    report = result.setdefault("report", {})
    report.update(state.report)
    report.update(state.time_limit_report())
    report.update(state.overrun_report("result"))
    # What coordination costs: every AGV alone at its top speed is a lower bound.
    free_flow = state.free_flow_value
    report["free_flow_agv_time"] = free_flow
    if result.get("agv_time") is not None and free_flow > 0:
        report["agv_time_over_free_flow"] = result["agv_time"] / free_flow
        if state.at_free_flow(result["agv_time"]):
            report["free_flow"] = True
    result["objective"] = state.options.objective
    result["options"] = state.options.summary()
    if state.stands_still:
        result["options"]["allow_wait"] = True
    result["solver"] = {
        "method": state.options.method,
        "schedule": state.schedule_by,
        "searches": state.searches,
        "lp_solves": state.lp_solves + sum(int(s.get("lp_solves", 0)) for s in state.searches),
    }
    result["timings"] = dict(state.timings)
    started = time.perf_counter()
    out = Result.model_validate(result)
    done = time.perf_counter()
    timings = extra(out)["timings"]  # what validation cost goes in after it
    timings["result"] = timings.get("result", 0.0) + (done - started)
    timings["total"] = done - state.started
    return out


def verified(
    state: SolveState, result: dict[str, Any], failed: Callable[[Verification], Result]
) -> Result:
    """The finished result with its verification attached; ``failed(check)`` answers when the
    schedule does not pass (it raises, or returns a result without a schedule).

    The verification always runs to its end, past the deadline if it must: a schedule found
    is never thrown away for lack of time (the search kept :attr:`SolveState.reserve` for
    it). A late result says so in ``report.time_limit_overrun`` and names the stage that
    ended past the deadline first.
    """
    out = finish(state, result)
    started = time.perf_counter()
    check = verify_result(state.snapshot, out)
    seconds = time.perf_counter() - started
    if not check.passed:
        return failed(check)
    return with_verification(state, out, check, seconds)


def with_verification(
    state: SolveState, out: Result, check: Verification, seconds: float
) -> Result:
    """The result with its verification report and timing, without validating it again."""
    more = extra(out)
    more["report"]["verification"] = check.to_dict()
    more["report"].update(state.time_limit_report())
    more["report"].update(state.overrun_report("verification"))
    more["timings"]["verification"] = seconds
    more["timings"]["total"] = time.perf_counter() - state.started
    return out


def extra(result: Result) -> dict[str, Any]:
    """The fields a result has beyond the model's (report, timings, ...), to fill in place."""
    assert result.model_extra is not None  # the model allows extra fields
    return result.model_extra


def free_flow_answer(state: SolveState, searches_free_flow: bool = True) -> Result | None:
    """Every AGV at its top speed, when that passes verification: then nothing is faster.

    Each completion time is then the least it can be, so the free-flow AGV-Time (and
    clearing time) bounds every schedule from below and this one attains it: ``optimal``,
    whatever the zone model would have said. Its conflicts are those of every schedule
    (:func:`result_conflicts`), with the orders top speed realizes. None when it is not safe, or when the time
    limit stopped the check, or when no zone's order is in doubt and the method's own
    search (``searches_free_flow``) finds it as its optimum, naming the zones' orders.
    """
    started = time.perf_counter()
    doubtful = _free_flow_doubts(state)
    if not doubtful and searches_free_flow:
        return None
    if not doubtful:
        doubtful = {(z.a, z.b) for z in state.zones}
    if _free_flow_collides(state.snapshot, state.free_flow_times, doubtful):
        state.add_time("free_flow", time.perf_counter() - started)
        return None
    answer = free_flow_result(state.snapshot).model_dump(exclude_none=True)
    answer.pop("solver", None)
    # No order was needed to build it, but an executor needs the order it realizes.
    times = state.free_flow_times
    answer["conflicts"] = result_conflicts(state, times, [np.zeros(len(t) - 1) for t in times])
    answer["report"] = {
        "free_flow": True,
        "bound": answer["agv_time"]
        if state.options.objective == "agv-time"
        else answer["clearing_time"],
        "gap": 0.0,
    }
    state = dataclasses.replace(
        state,
        schedule_by="free flow: every AGV at its top speed, verified collision-free, so no "
        "schedule is faster",
    )
    out = finish(state, answer)
    check = verify_result(state.snapshot, out, deadline=state.deadline)
    seconds = time.perf_counter() - started
    state.add_time("free_flow", seconds)
    if not (check.complete and check.passed):
        return None
    extra(out)["timings"]["free_flow"] = seconds
    return with_verification(state, out, check, seconds)


def _free_flow_doubts(state: SolveState) -> set[tuple[int, int]]:
    """The pairs of AGVs whose zones every AGV at its top speed does not keep one way or the
    other (a forced order its way; one order per group). Empty: the order search returns
    free flow as its optimum."""
    times = state.free_flow_times
    time_margin = state.options.time_margin
    group_ok: dict[int, set[int]] = {}
    doubts: set[tuple[int, int]] = set()
    for z in state.zones:
        holds = set()
        for first in (z.a, z.b):
            second = z.other(first)
            leaves = times[first][z.exit_boundary(first)] - z.slack(first) + time_margin
            if leaves <= times[second][z.enter_boundary(second)] + 1e-9:
                holds.add(first)
        if z.index in state.forced:
            holds &= {state.forced[z.index]}
        if z.group >= 0:
            holds = group_ok.setdefault(z.group, holds) & holds
            group_ok[z.group] = holds
        if not holds:
            doubts.add((z.a, z.b))
    if state.conflicts:
        doubts |= {(c.zone.a, c.zone.b) for c in state.conflicts}
    return doubts


def _free_flow_collides(
    snapshot: Snapshot, times: list[np.ndarray], pairs: set[tuple[int, int]]
) -> bool:
    """Whether two of these AGVs come closer than ``delta`` at their top speeds (``times``,
    :func:`~agvcoord.solve.free_flow.free_flow_times`): the exact distance of the doubtful pairs only, before the
    whole verification."""
    if not pairs:
        return False
    movers = sorted({i for pair in pairs for i in pair})
    at = {i: n for n, i in enumerate(movers)}
    motions = motions_of(
        snapshot,
        [snapshot.vehicles[i] for i in movers],
        np.concatenate([times[i][:-1] for i in movers]),
        np.concatenate([np.zeros(len(times[i]) - 1) for i in movers]),
        np.concatenate([times[i][1:] for i in movers]),
    )
    gaps, _ = min_distances(motions, np.array([(at[a], at[b]) for a, b in sorted(pairs)]))
    return bool(np.any(gaps < snapshot.roadmap.delta * (1 - SEPARATION_RTOL)))
