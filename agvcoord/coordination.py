"""Solving one sector snapshot: conflict zones, orders, the linear program, the result.

The orders are searched by branch and bound over the linear programs: a node fixes the
orders of some zones and solves the program without the others, a relaxation whose value
bounds every completion below it. Where the relaxed schedule already keeps the windows of
every open zone apart it is a valid schedule; otherwise the most overlapping zone is branched
on, both ways, skipping a way that closes a precedence cycle. When the search ends, the best
schedule is proven optimal (or the snapshot proven infeasible) for the model; when the node
or time limit stops it first, the best schedule is reported as ``feasible`` with its bound.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvcoord.errors import SolverError
from agvcoord.ordering import (
    Orders,
    fcfs_orders,
    forced_orders,
    is_acyclic,
    repair_orders,
)
from agvcoord.problem import LinearProgram, LPSolution, build_problem, smooth_problem, solve_problem
from agvcoord.result import Result
from agvcoord.snapshot import Snapshot
from agvcoord.verification import verify_result
from agvcoord.zones import Zone, build_zones

#: Windows closer than this are taken as touching, not overlapping [s].
OVERLAP_TOL = 1e-9
#: Relative distance to a speed bound under which a speed is put on the bound.
SNAP_RTOL = 1e-8


@dataclass(frozen=True)
class SolveOptions:
    """Options of :func:`solve_snapshot`.

    Parameters
    ----------
    objective
        ``"agv-time"`` (sum of completion times, paper eq. 5) or ``"clearing-time"``.
    margin
        Least time between the windows of two AGVs in a zone [s].
    node_limit
        Largest number of linear programs the order search may solve.
    time_limit
        Wall-clock limit of the order search [s].
    """

    objective: str = "agv-time"
    margin: float = 0.0
    node_limit: int = 20000
    time_limit: float = 10.0


@dataclass
class _Search:
    snapshot: Snapshot
    zones: list[Zone]
    options: SolveOptions
    lp_solves: int = 0
    lp_seconds: float = 0.0
    best_value: float = np.inf
    best_orders: Orders | None = None
    nodes: int = 0
    complete: bool = True
    bound: float = np.inf
    log: list[str] = field(default_factory=list)

    def lp(self, orders: Mapping[int, int]) -> tuple[LinearProgram, LPSolution]:
        lp = build_problem(
            self.snapshot, self.zones, orders, self.options.objective, self.options.margin
        )
        sol = solve_problem(lp)
        self.lp_solves += 1
        self.lp_seconds += sol.seconds
        return lp, sol


def boundary_times(snapshot: Snapshot, phi: np.ndarray) -> list[np.ndarray]:
    """``T_i(b)`` for every AGV and path boundary, from ``phi`` [s]."""
    out = []
    start = 0
    for v in snapshot.vehicles:
        m = len(v.path)
        out.append(np.concatenate(([0.0], np.cumsum(v.d * phi[start : start + m]))))
        start += m
    return out


def window(zone: Zone, vehicle: int, times: list[np.ndarray]) -> tuple[float, float]:
    t = times[vehicle]
    return float(t[zone.enter_boundary(vehicle)]), float(t[zone.exit_boundary(vehicle)])


def _overlap(zone: Zone, times: list[np.ndarray]) -> float:
    sa, ea = window(zone, zone.a, times)
    sb, eb = window(zone, zone.b, times)
    return min(ea, eb) - max(sa, sb)


def _implied_first(zone: Zone, times: list[np.ndarray]) -> int:
    sa, _ = window(zone, zone.a, times)
    sb, _ = window(zone, zone.b, times)
    return zone.a if sa <= sb else zone.b


def _branch_and_bound(search: _Search, root: Orders) -> None:
    zones, snapshot = search.zones, search.snapshot
    margin = search.options.margin
    deadline = time.perf_counter() + search.options.time_limit
    counter = itertools.count()
    heap: list[tuple[float, int, Orders, int]] = []

    def evaluate(orders: Orders) -> None:
        _, sol = search.lp(orders)
        search.nodes += 1
        if sol.status != "optimal" or sol.x is None:
            return
        if sol.value >= search.best_value - 1e-9 * max(1.0, abs(search.best_value)):
            return
        times = boundary_times(snapshot, sol.x[: sum(len(v.path) for v in snapshot.vehicles)])
        open_zones = [z for z in zones if z.index not in orders]
        worst, pick = -np.inf, -1
        for z in open_zones:
            ov = _overlap(z, times) + margin
            if ov > OVERLAP_TOL and ov > worst:
                worst, pick = ov, z.index
        if pick < 0:
            full = dict(orders)
            for z in open_zones:
                full[z.index] = _implied_first(z, times)
            search.best_value, search.best_orders = sol.value, full
            return
        heapq.heappush(heap, (sol.value, next(counter), orders, pick))

    evaluate(root)
    while heap:
        value, _, orders, pick = heapq.heappop(heap)
        if value >= search.best_value - 1e-9 * max(1.0, abs(search.best_value)):
            continue
        if search.nodes >= search.options.node_limit or time.perf_counter() > deadline:
            search.complete = False
            search.bound = min(value, min((h[0] for h in heap), default=np.inf))
            search.log.append("order search stopped by its node or time limit")
            return
        zone = zones[pick]
        for first in (zone.a, zone.b):
            child = {**orders, pick: first}
            if is_acyclic(snapshot, zones, child):
                evaluate(child)
    search.bound = search.best_value


def solve_snapshot(
    snapshot: Snapshot, css: Mapping[str, frozenset[str]], options: SolveOptions | None = None
) -> Result:
    """Solve one sector snapshot and verify the answer.

    Parameters
    ----------
    css
        Collision segment set of every segment (paper eq. 1), e.g. ``Precomputed.css``.

    Returns
    -------
    A :class:`Result` whose ``status`` is ``optimal`` (proven for the model), ``feasible``
    (valid, optimality not proven within the limits) or ``infeasible`` (with a reason).

    Raises
    ------
    SolverError
        When the solver fails, or its schedule does not pass verification.
    """
    options = options or SolveOptions()
    t_start = time.perf_counter()
    zones = build_zones(snapshot, dict(css))
    t_zones = time.perf_counter()
    names = [v.id for v in snapshot.vehicles]
    search = _Search(snapshot, zones, options)
    forced, conflicts = forced_orders(zones)
    fcfs = fcfs_orders(snapshot, zones)
    fcfs_cyclic = not is_acyclic(snapshot, zones, fcfs)
    report: dict[str, Any] = {
        "vehicles": len(snapshot.vehicles),
        "zones": len(zones),
        "forced_orders": len(forced),
        "fcfs_cyclic": fcfs_cyclic,
    }

    def finish(result: dict[str, Any]) -> Result:
        result.setdefault("report", {}).update(report)
        result["objective"] = options.objective
        result["options"] = {
            "objective": options.objective,
            "time_margin": options.margin,
            "allow_wait": False,
        }
        result["solver"] = {
            "lp": "clarabel (via qpsolvers)",
            "order_search": "branch and bound",
            "lp_solves": search.lp_solves,
            "nodes": search.nodes,
            "complete": search.complete,
        }
        result["timings"] = {
            "zones": t_zones - t_start,
            "lp": search.lp_seconds,
            "total": time.perf_counter() - t_start,
        }
        return Result.model_validate(result)

    if conflicts:
        pairs = sorted({(names[c.zone.a], names[c.zone.b]) for c in conflicts})
        zone_ids = [zone_name(c.zone) for c in conflicts]
        described = "; ".join(
            f"{names[c.zone.a]} on {snapshot.vehicles[c.zone.a].path[0]} and {names[c.zone.b]} "
            f"on {snapshot.vehicles[c.zone.b].path[0]} ({zone_name(c.zone)})"
            for c in conflicts
        )
        return finish(
            _infeasible(
                f"already in conflict at time 0: {described}; both AGVs are inside the same conflict "
                "zone, so neither can go first (the default model has no schedule for this)",
                sorted({v for p in pairs for v in p}),
                zone_ids,
                proven=True,
            )
        )

    if not is_acyclic(snapshot, zones, forced):
        zone_ids = [zone_name(zones[z]) for z in sorted(forced)]
        involved = sorted({names[zones[z].a] for z in forced} | {names[zones[z].b] for z in forced})
        return finish(
            _infeasible(
                "the AGVs already inside conflict zones must each go first, and those precedences "
                "form a cycle",
                involved,
                zone_ids,
                proven=True,
            )
        )

    start_orders = repair_orders(snapshot, zones, fcfs)
    if start_orders is not None:
        _, sol = search.lp(start_orders)
        if sol.status == "optimal":
            search.best_value, search.best_orders = sol.value, start_orders
            report["start_order_value"] = sol.value
    _branch_and_bound(search, dict(forced))
    t_search = time.perf_counter()

    if search.best_orders is None:
        return finish(_explain_infeasible(search, start_orders or fcfs, names))

    lp, sol = search.lp(search.best_orders)
    if sol.status == "optimal":
        smooth = smooth_problem(lp, sol.value)
        search.lp_solves += 1
        search.lp_seconds += smooth.seconds
        if smooth.status == "optimal":
            sol = smooth
    if sol.status != "optimal" or sol.x is None:
        raise SolverError(
            "the best order found is infeasible when solved again; "
            "numerical trouble in the linear program"
        )
    status = "optimal" if search.complete else "feasible"
    phi = _snap_to_bounds(sol.x[: lp.n_phi], lp.lb[: lp.n_phi], lp.ub[: lp.n_phi])
    result = _schedule(snapshot, zones, search.best_orders, forced, phi, status)
    if not search.complete:
        gap = (sol.value - search.bound) / max(abs(sol.value), 1e-12)
        report.update({"bound": search.bound, "gap": gap})
    report["search_seconds"] = t_search - t_zones
    draft = finish(result)
    check = verify_result(snapshot, draft)
    if not check.passed:
        raise SolverError("the schedule failed its own verification: " + "; ".join(check.problems))
    report["verification"] = check.to_dict()
    return finish(draft.model_dump(exclude_none=True))


def _snap_to_bounds(phi: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Put values the interior-point solver left a hair inside a bound onto the bound.

    Clarabel stops about 1e-9 short of active bounds; a speed of 1.4999999992 for a limit of
    1.5 is the limit. The verification that follows judges the snapped schedule.
    """
    phi = np.where(np.isclose(phi, lb, rtol=SNAP_RTOL, atol=0.0), lb, phi)
    return np.where(np.isclose(phi, ub, rtol=SNAP_RTOL, atol=0.0), ub, phi)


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


def _explain_infeasible(search: _Search, orders: Orders, names: list[str]) -> dict[str, Any]:
    """Shrink one order's constraints to a set that alone conflicts with the speed bounds.

    A deletion filter: drop each precedence in turn and keep it dropped while the rest is
    still infeasible. What is left is irreducible: each of its precedences is needed.
    """
    zones, snapshot = search.zones, search.snapshot
    forced, _ = forced_orders(zones)
    proven = search.complete
    keep = dict(orders)
    for zi in sorted(orders):
        trial = {z: f for z, f in keep.items() if z != zi}
        _, sol = search.lp(trial)
        if sol.status == "infeasible":
            keep = trial
    fastest = [np.concatenate(([0.0], np.cumsum(v.d / v.v_hi))) for v in snapshot.vehicles]
    slowest = [np.concatenate(([0.0], np.cumsum(v.d / v.v_lo))) for v in snapshot.vehicles]
    conflicting: list[dict[str, Any]] = []
    for zi, first in sorted(keep.items()):
        z = zones[zi]
        second = z.other(first)
        earliest_exit = float(fastest[first][z.exit_boundary(first)])
        latest_enter = float(slowest[second][z.enter_boundary(second)])
        why = " (it is already inside)" if zi in forced else ""
        conflicting.append(
            {
                "zone": zone_name(z),
                "first": names[first],
                "second": names[second],
                "forced": zi in forced,
                "earliest_exit_of_first": earliest_exit,
                "latest_enter_of_second": latest_enter,
                "constraint": (
                    f"{names[first]} goes first{why} and leaves "
                    f"{'/'.join(_zone_segments(snapshot, z, first))} at {earliest_exit:.3g} s at "
                    f"the earliest; {names[second]} enters "
                    f"{'/'.join(_zone_segments(snapshot, z, second))} by {latest_enter:.3g} s at "
                    "the latest, even at its v_min"
                ),
            }
        )
    firsts: list[str] = sorted({c["first"] for c in conflicting})
    seconds: list[str] = sorted({c["second"] for c in conflicting})
    involved = sorted(set(firsts) | set(seconds))
    if proven:
        head = "no schedule exists within the speed bounds (every order of the conflict zones was tried)"
    else:
        head = (
            "no schedule was found within the speed bounds (the order search stopped at its "
            "limit, so infeasibility is not proven)"
        )
    detail = "; ".join(c["constraint"] for c in conflicting)
    reason = (
        f"{head}; with the first-come order these precedences cannot all hold: {detail}. "
        f"A lower v_min for {', '.join(seconds)} or a higher v_max for {', '.join(firsts)} "
        "would help"
    )
    return _infeasible(
        reason,
        involved,
        [c["zone"] for c in conflicting],
        proven,
        {"conflicting_constraints": conflicting},
    )


def _zone_segments(snapshot: Snapshot, zone: Zone, vehicle: int) -> list[str]:
    path = snapshot.vehicles[vehicle].path
    return [path[k] for k in zone.positions(vehicle)]


def _schedule(
    snapshot: Snapshot,
    zones: list[Zone],
    orders: Orders,
    forced: Orders,
    phi: np.ndarray,
    status: str,
) -> dict[str, Any]:
    times = boundary_times(snapshot, phi)
    names = [v.id for v in snapshot.vehicles]
    vehicles = []
    start = 0
    for i, v in enumerate(snapshot.vehicles):
        m = len(v.path)
        segs = []
        for k, sid in enumerate(v.path):
            velocity = 1.0 / float(phi[start + k])
            bound = (
                "v_max"
                if np.isclose(velocity, v.v_hi[k], rtol=SNAP_RTOL, atol=0.0)
                else "v_min"
                if np.isclose(velocity, v.v_lo[k], rtol=SNAP_RTOL, atol=0.0)
                else None
            )
            seg: dict[str, Any] = {
                "id": sid,
                "velocity": velocity,
                "enter": float(times[i][k]),
                "exit": float(times[i][k + 1]),
                "wait": 0.0,
            }
            if bound:
                seg["bound"] = bound
            segs.append(seg)
        start += m
        vehicles.append({"id": v.id, "completion_time": float(times[i][-1]), "segments": segs})
    conflicts = []
    for z in zones:
        first = orders[z.index]
        second = z.other(first)
        w_first, w_second = window(z, first, times), window(z, second, times)
        conflicts.append(
            {
                "zone": zone_name(z),
                "vehicles": [names[z.a], names[z.b]],
                "first": names[first],
                "windows": {names[first]: list(w_first), names[second]: list(w_second)},
                "segments": {
                    names[z.a]: _zone_segments(snapshot, z, z.a),
                    names[z.b]: _zone_segments(snapshot, z, z.b),
                },
                "slack": w_second[0] - w_first[1],
                "forced": z.index in forced,
            }
        )
    completions = [float(times[i][-1]) for i in range(len(vehicles))]
    return {
        "status": status,
        "agv_time": float(sum(completions)),
        "clearing_time": float(max(completions)),
        "vehicles": vehicles,
        "conflicts": conflicts,
    }
