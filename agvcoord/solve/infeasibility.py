"""Why a snapshot has no schedule: the reason, the AGVs and zones at fault, what may fix it.

Conflicts at time 0 and cycles of forced orders are told at once; when a search finds no
orders, :func:`explain_infeasible` reduces the first-come precedences to a set that cannot all
hold (:func:`deletion_filter`) and, with ``diagnose``, asks :mod:`agvcoord.solve.diagnosis` for
an irreducible core and fixes. What would fix it is data (``report.suggestions``, the fixes of
``report.diagnosis``: options by their :class:`~agvcoord.solve.options.SolveOptions` names),
which the command line words (:mod:`agvcoord.cli.hints`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agvcoord.deadline import Deadline, TimeLimitReached
from agvcoord.model.result import Suggestion
from agvcoord.solve.free_flow import free_flow_times
from agvcoord.solve.options import SolveOptions
from agvcoord.solve.ordering import Orders, forced_orders
from agvcoord.solve.outcome import SearchOutcome
from agvcoord.solve.state import SolveState
from agvcoord.solve.timing import LATE_TOL, ConstraintGraph
from agvcoord.solve.zones import Zone, build_zones, zone_name, zone_segments

#: Slack of an order arc in the least times above which it does not shape them [s].
SLACK_TOL = 1e-7
#: Runs of zones at most this long are filtered one by one; longer ones are first tried whole
#: (4 was the fastest of 1 to 16 on 11-AGV snapshots of the samples; the subset is the same).
FILTER_BLOCK = 4


def suggest(option: str, change: str = "set", value: Any = None) -> dict[str, Any]:
    """One suggestion as the report holds it (:class:`Suggestion`)."""
    return Suggestion.model_validate(
        {"option": option, "change": change, "value": value}
    ).model_dump(exclude_none=True)


def longer_time_limit() -> dict[str, Any]:
    """The report of a result that a longer time limit may turn into a schedule."""
    return {"suggestions": [suggest("time_limit", "raise")]}


def time_limit_text(options: SolveOptions) -> str:
    return f"the time limit of {options.time_limit:g} s"


def infeasible(
    reason: str,
    vehicles: list[str],
    zones: list[str],
    proven: bool,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A result without a schedule, before :func:`agvcoord.solve.schedule.finish`: why, and
    who is at fault."""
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


def zones_cut_short(state: SolveState, stage: str) -> dict[str, Any]:
    """The time limit passed while the conflict zones were built: nothing was searched."""
    return infeasible(
        f"{time_limit_text(state.options)} was reached while building the conflict zones "
        f"({stage}), before any schedule was searched; infeasibility is not proven",
        state.names,
        [],
        proven=False,
        extra=longer_time_limit(),
    )


def search_cut_short(state: SolveState) -> dict[str, Any]:
    """The time limit passed before the search found a schedule or proved there is none.

    No explanation is looked for then: on 40 AGVs of Demo-01 it took 0.07 s more after a
    0.2 s limit had passed, to explain a search that was only stopped.
    """
    return infeasible(
        f"{time_limit_text(state.options)} was reached before the search found a schedule; "
        "infeasibility is not proven",
        state.names,
        [],
        proven=False,
        extra=longer_time_limit(),
    )


def conflict_at_start(state: SolveState) -> dict[str, Any]:
    """Two AGVs already in each other's way at time 0 (``state.conflicts``): proven."""
    names, snapshot, conflicts = state.names, state.snapshot, state.conflicts
    extra: dict[str, Any] = {}
    if all(c.zone.a_span is not None for c in conflicts):
        described = "; ".join(
            f"{names[c.zone.a]} and {names[c.zone.b]} ({zone_name(c.zone)})" for c in conflicts
        )
        means = "speeds or waits" if state.options.allow_wait else "admissible speeds"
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
        )
        if _geometry_has_no_conflict(state):
            reason += (
                "; the exact geometry (the geometry zone model, the default) has no conflict "
                "at time 0 here and may give a schedule"
            )
            extra["suggestions"] = [suggest("zone_model", "set", "geometry")]
    vehicles = sorted({names[c.zone.a] for c in conflicts} | {names[c.zone.b] for c in conflicts})
    return infeasible(reason, vehicles, [zone_name(c.zone) for c in conflicts], True, extra)


def _geometry_has_no_conflict(state: SolveState) -> bool:
    """Whether the ``geometry`` zones of a ``pair`` solve have no conflict at time 0."""
    if state.options.zone_model != "pair":
        return False
    try:
        finer = build_zones(
            state.snapshot, state.css, "geometry", state.deadline.share(1.0, "hint")
        )
    except TimeLimitReached:
        return False
    _, conflicts = forced_orders(finer)
    return not conflicts


def cyclic_forced(state: SolveState) -> dict[str, Any]:
    """The orders that the start positions force close a cycle: proven."""
    names, zones, forced = state.names, state.zones, state.forced
    involved = sorted({names[zones[z].a] for z in forced} | {names[zones[z].b] for z in forced})
    return infeasible(
        "the AGVs already inside conflict zones must each go first, and those "
        "precedences form a cycle",
        involved,
        [zone_name(zones[z]) for z in sorted(forced)],
        proven=True,
    )


def _slack(
    graph: ConstraintGraph, zone: Zone, first: int, times: np.ndarray, time_margin: float
) -> float:
    """``T(second enters) - T(first exits) - margin`` in ``times``: how loose the order is
    (through the zone's order arc, which its slack shortens)."""
    second = zone.other(first)
    leaves = times[graph.base[first] + zone.exit_boundary(first)]
    enters = times[graph.base[second] + zone.enter_boundary(second)]
    return float(enters - leaves - time_margin + zone.slack(first))


def deletion_filter(
    graph: ConstraintGraph,
    zones: list[Zone],
    orders: Orders,
    time_margin: float,
    deadline: Deadline | None = None,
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
    times, _ = graph.least_times(keep, time_margin)

    def without(block: set[int]) -> tuple[Orders, Any] | None:
        """The kept orders minus ``block`` and their times, if they are still infeasible."""
        trial = {z: f for z, f in keep.items() if z not in block}
        trial_times, late = graph.least_times(trial, time_margin)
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
            if (
                times is not None
                and _slack(graph, zones[zi], keep[zi], times, time_margin) > SLACK_TOL
            ):
                del keep[zi]
                continue
            if deadline is not None and deadline.check("explanation"):
                return
            found = without({zi})
            if found is not None:
                keep, times = found

    visit(sorted(orders))
    return keep


def explain_infeasible(state: SolveState, outcome: SearchOutcome, orders: Orders) -> dict[str, Any]:
    """Why there is no schedule: a core of AGVs and zones, precedences that conflict, fixes.

    For the first-come order, a deletion filter drops each precedence in turn and keeps it
    dropped while the rest is still infeasible: what is left is irreducible. With
    ``diagnose`` the exact search then finds an irreducible set of AGVs and zones over all
    orders, and numbers that would fix it (:mod:`agvcoord.solve.diagnosis`).
    """
    snapshot, zones, o = state.snapshot, state.zones, state.options
    names = state.names
    proven = outcome.status == "infeasible"

    # Feasibility of fixed orders is a question of difference constraints: longest paths
    # answer it exactly and far faster than an LP solver, which matters with hundreds of zones.
    keep = deletion_filter(state.graph, zones, dict(orders), o.time_margin, state.deadline)
    fastest = free_flow_times(snapshot)
    slowest = [np.concatenate(([0.0], np.cumsum(v.d / v.v_min))) for v in snapshot.vehicles]
    conflicting: list[dict[str, Any]] = []
    for zi, first in sorted(keep.items()):
        z = zones[zi]
        second = z.other(first)
        # through the order arc: the part of the boundary segments outside the zone, at top
        # speed, is the zone's slack
        earliest_exit = float(fastest[first][z.exit_boundary(first)]) - z.slack(first)
        latest_enter = float(slowest[second][z.enter_boundary(second)])
        inside = " (it is already inside)" if zi in state.forced else ""
        conflicting.append(
            {
                "zone": zone_name(z),
                "first": names[first],
                "second": names[second],
                "forced": zi in state.forced,
                "earliest_exit_of_first": earliest_exit,
                "latest_enter_of_second": latest_enter,
                "constraint": (
                    f"{names[first]} goes first{inside} and leaves "
                    f"{'/'.join(zone_segments(snapshot, z, first))} at {earliest_exit:.3g} s at "
                    f"the earliest; {names[second]} enters "
                    f"{'/'.join(zone_segments(snapshot, z, second))} by {latest_enter:.3g} s at "
                    "the latest, even at its v_min"
                ),
            }
        )
    firsts = sorted({str(c["first"]) for c in conflicting})
    seconds = sorted({str(c["second"]) for c in conflicting})
    involved = sorted(set(firsts) | set(seconds)) or names
    if proven:
        head = f"no schedule exists ({outcome.method} search: every order of the conflict zones is infeasible)"
    elif "search" in state.deadline.cut:
        head = (
            f"no schedule was found: {time_limit_text(o)} was reached before the "
            f"{outcome.method} search could find one or prove infeasibility"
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

        setting = Setting(
            o.objective, o.time_margin, o.allow_wait, o.zone_model, min(2.0, o.time_limit)
        )
        found = diagnose(snapshot, state.css, setting, deadline=state.deadline)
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
    return infeasible(reason, involved, [str(c["zone"]) for c in conflicting], proven, extra)
