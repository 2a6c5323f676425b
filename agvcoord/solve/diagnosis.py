"""Why a snapshot has no schedule, and what would give it one.

The exact order search (HiGHS) answers "is there a schedule?" in milliseconds for a sector,
so the diagnosis asks it repeatedly: a deletion filter drops each AGV, then each zone, while
the rest stays infeasible, which leaves an irreducible core (every AGV and zone in it is
needed for the conflict); bisections then find the numbers that would fix it: the largest
``v_min`` of an AGV that gives a schedule, the largest time margin, and whether waiting or the
finer zone model would.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from agvcoord.deadline import Deadline, TimeLimitReached
from agvcoord.methods.milp import solve_geometry_milp, solve_milp
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.infeasibility import suggest
from agvcoord.solve.options import DEFAULT_ZONE_MODEL
from agvcoord.solve.ordering import forced_orders, is_acyclic
from agvcoord.solve.problem import build_variables
from agvcoord.solve.zones import Zone, build_geometry, build_zones, relaxed

#: Bisection steps for a number that would fix the snapshot.
BISECTION_STEPS = 20


@dataclasses.dataclass(frozen=True)
class Setting:
    """The model choices a feasibility check depends on."""

    objective: str = "agv-time"
    time_margin: float = 0.0
    allow_wait: bool = False
    zone_model: str = DEFAULT_ZONE_MODEL
    time_limit: float = 2.0


def feasible(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    setting: Setting,
    zone_filter: set[int] | None = None,
    deadline: Deadline | None = None,
) -> bool | None:
    """Whether a schedule exists; None when the search could not tell within its limit.

    ``zone_filter`` keeps only these zone indices (of :func:`build_zones`' numbering).
    ``deadline`` bounds it too, on top of ``setting.time_limit``.
    """
    if deadline is None:
        deadline = Deadline(setting.time_limit)
    elif deadline.remaining() > setting.time_limit:
        deadline = deadline.share(setting.time_limit / deadline.remaining())
    if deadline.expired():
        return None
    rects = None
    try:
        if setting.zone_model == "geometry":
            zones, rects = build_geometry(snapshot, css, deadline)
        else:
            zones = build_zones(snapshot, css, setting.zone_model, deadline)
    except TimeLimitReached:
        return None
    kept = zones if zone_filter is None else [z for z in zones if z.index in zone_filter]
    kept = [dataclasses.replace(z, index=i) for i, z in enumerate(kept)]
    forced, conflicts = forced_orders(kept)
    # geometry: the relaxation's cycles are contradictions, the restriction's need not be
    cyclic = relaxed(kept) if rects is not None else kept
    if conflicts or not is_acyclic(snapshot, cyclic, forced, setting.time_margin):
        return False
    variables = build_variables(snapshot, zones, setting.allow_wait, setting.time_margin)
    if setting.zone_model == "geometry":
        if rects is None or not kept:
            return True  # no conflict left: every AGV at its top speed
        groups = np.array(sorted({z.group for z in kept}))
        table, pair_keys, i_pair, i_row, q1, q2, group = rects
        mask = np.isin(group, groups)
        out = solve_geometry_milp(
            snapshot,
            kept,
            (table, pair_keys, i_pair[mask], i_row[mask], q1[mask], q2[mask], group[mask]),
            forced,
            variables,
            setting.objective,
            setting.time_margin,
            deadline,
        )
    else:
        out = solve_milp(
            snapshot,
            kept,
            forced,
            variables,
            setting.objective,
            setting.time_margin,
            setting.time_limit,
            deadline=deadline,
        )
    return {"optimal": True, "feasible": True, "infeasible": False}.get(out.status)


def subset(snapshot: Snapshot, keep: list[int]) -> Snapshot:
    return dataclasses.replace(snapshot, vehicles=tuple(snapshot.vehicles[i] for i in keep))


def with_v_min(snapshot: Snapshot, vehicle: int, v_min: float) -> Snapshot:
    vehicles = list(snapshot.vehicles)
    v = vehicles[vehicle]
    vehicles[vehicle] = dataclasses.replace(
        v, v_min=np.minimum(np.full(len(v.path), v_min), v.v_max)
    )
    return dataclasses.replace(snapshot, vehicles=tuple(vehicles))


def diagnose(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    setting: Setting,
    budget: float = 10.0,
    deadline: Deadline | None = None,
) -> dict[str, Any]:
    """An irreducible infeasible core and the fixes found, as a JSON-ready dict.

    A fix of an option is a suggestion (``option``, by its :class:`SolveOptions` name,
    ``change`` and ``value``, :func:`agvcoord.solve.infeasibility.suggest`) with a ``text``;
    a fix of an AGV's ``v_min`` names the ``vehicle`` and the ``v_min``.

    ``budget`` bounds the wall-clock time [s], or ``deadline`` when given; what it cut short
    is said in ``incomplete``.
    """
    deadline = Deadline.coerce(deadline, budget)
    names = [v.id for v in snapshot.vehicles]
    incomplete: list[str] = []
    check = functools.partial(feasible, deadline=deadline.share(1.0, stage="diagnosis"))
    if check(snapshot, css, setting) is not False:
        return {"proven": False, "note": "the exact search could not prove infeasibility in time"}

    # Irreducible set of AGVs: drop each while the rest stays infeasible.
    keep = list(range(len(snapshot.vehicles)))
    for i in range(len(snapshot.vehicles)):
        if deadline.check("diagnosis"):
            incomplete.append("vehicles")
            break
        kept = [k for k in keep if k != i]
        if len(kept) >= 2 and check(subset(snapshot, kept), css, setting) is False:
            keep = kept
    core = subset(snapshot, keep)

    # Irreducible set of zones among them.
    try:
        zones: list[Zone] = build_zones(core, css, setting.zone_model, deadline)
    except TimeLimitReached:
        zones = []
        incomplete.append("zones")
    zone_keep = {z.index for z in zones}
    for z in zones:
        if deadline.check("diagnosis"):
            incomplete.append("zones")
            break
        trial: set[int] = zone_keep - {z.index}
        if check(core, css, setting, trial) is False:
            zone_keep = trial
    core_names = [names[k] for k in keep]
    core_zones = [
        {
            "vehicles": [core.vehicles[z.a].id, core.vehicles[z.b].id],
            "segments": {
                core.vehicles[z.a].id: [core.vehicles[z.a].path[p] for p in z.a_positions],
                core.vehicles[z.b].id: [core.vehicles[z.b].path[p] for p in z.b_positions],
            },
        }
        for z in zones
        if z.index in zone_keep
    ]

    fixes: list[dict[str, Any]] = []
    if (
        not setting.allow_wait
        and not deadline.check("diagnosis")
        and check(snapshot, css, dataclasses.replace(setting, allow_wait=True))
    ):
        fixes.append(
            {
                **suggest("allow_wait", "set", True),
                "text": "allowing AGVs to wait "
                + ("at segment starts" if setting.zone_model == "geometry" else "outside the zones")
                + " gives a schedule",
            }
        )
    if (
        setting.zone_model == "pair"
        and not deadline.check("diagnosis")
        and check(snapshot, css, dataclasses.replace(setting, zone_model="segment"))
    ):
        fixes.append(
            {
                **suggest("zone_model", "set", "segment"),
                "text": "the finer zone model (segment: one window per pair of colliding segments) gives a schedule",
            }
        )
    if setting.time_margin > 0 and not deadline.check("diagnosis"):
        best = _largest(
            lambda m: check(snapshot, css, dataclasses.replace(setting, time_margin=m)),
            0.0,
            setting.time_margin,
        )
        if best is not None:
            fixes.append(
                {
                    **suggest("time_margin", "lower", best),
                    "text": f"a time margin of at most {_down(best)} s gives a schedule",
                }
            )
    for k in keep:
        if deadline.check("diagnosis"):
            incomplete.append("fixes")
            break
        v = snapshot.vehicles[k]
        current = float(np.max(v.v_min))
        best = _largest(
            lambda s, k=k: check(with_v_min(snapshot, k, s), css, setting),
            current * 1e-3,
            current,
        )
        if best is not None:
            fixes.append(
                {
                    "vehicle": names[k],
                    "v_min": best,
                    "text": f"{names[k]} with v_min at most {_down(best)} m/s (now {current:.3g}) gives a schedule",
                }
            )
    out: dict[str, Any] = {
        "proven": True,
        "vehicles": core_names,
        "zones": core_zones,
        "fixes": fixes,
    }
    if incomplete:
        out["incomplete"] = incomplete
    return out


def _down(x: float, digits: int = 3) -> str:
    """``x`` rounded down to ``digits`` significant digits: a number said is one that works."""
    if x <= 0 or not np.isfinite(x):
        return f"{x:g}"
    scale = 10.0 ** (np.floor(np.log10(x)) - (digits - 1))
    return f"{np.floor(x / scale) * scale:.{digits}g}"


def _largest(ok: Any, lo: float, hi: float, geometric: bool = False) -> float | None:
    """Largest value in ``[lo, hi)`` for which ``ok`` holds, assuming it holds below it.

    None when it fails already at ``lo``. Returns the feasible end of the last bracket, so
    the number reported is one that was checked. ``geometric`` halves the ratio instead of
    the difference: a relative precision over a range of several decades.
    """
    if ok(lo) is not True:
        return None
    good, bad = lo, hi
    for _ in range(BISECTION_STEPS):
        mid = float(np.sqrt(good * bad)) if geometric else 0.5 * (good + bad)
        if ok(mid) is True:
            good = mid
        else:
            bad = mid
    return good
