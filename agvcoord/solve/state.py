"""The state of one solve: its inputs, what is derived from them once, and its bookkeeping.

:func:`prepare` builds it (conflict zones, columns, forced and first-come orders) before any
method runs; every method (:mod:`agvcoord.methods`) takes it and reads what it needs: the
constraint graph, the zone classes, the repaired first-come orders and the relaxation are
built on first use and then shared by the search, the schedule and the explanation.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.free_flow import free_flow_times
from agvcoord.solve.objective import objective_value
from agvcoord.solve.options import SolveOptions
from agvcoord.solve.ordering import (
    Orders,
    TimeZeroConflict,
    ZoneClasses,
    fcfs_orders,
    forced_orders,
    is_acyclic,
    repair_orders,
    zone_classes,
    zone_windows,
)
from agvcoord.solve.problem import Variables, build_variables, waitable_positions
from agvcoord.solve.timing import ConstraintGraph
from agvcoord.solve.zones import Zone, build_geometry, build_zones, relaxed

# How one time limit is split (each a share of the time left when the stage starts, so the
# stages together never take longer than the limit). The search leaves a fifth for the
# schedule and its verification, or for the explanation of an infeasible snapshot.
SEARCH_SHARE = 0.8
#: The least share of the time left the search gets, whatever the verification reserve: with
#: no time it finds nothing, and a schedule verified late beats none.
SEARCH_LEAST_SHARE = 0.25
# The verification reserve (:func:`verification_reserve`) [s]: a constant, per path segment
# and per conflict zone. Calibrated by `python benchmarks/time_limit.py --calibrate` (building
# the result and verifying it, on the campaign's 48 solves of 15-40 AGVs on Demo-01 and the
# warehouse sample, load 1.4-2.3 on 2 cores): 0.005-0.18 s, e.g. 0.095 s for 40 AGVs, 555
# path segments and 6,286 zones (reserve 0.110 s), 0.005-0.010 s for 15 AGVs, 210 segments
# and 300 zones (0.014 s); the reserve covered 36 of 41 measured, the rest by at most 2.4x.
RESERVE_BASE = 0.005
RESERVE_PER_SEGMENT = 2e-5
RESERVE_PER_ZONE = 1.5e-5
#: Relative excess over the free-flow AGV-Time still taken as free flow (float dust).
FREE_FLOW_RTOL = 1e-12


@dataclass
class SolveState:
    """One call of :func:`agvcoord.solve_snapshot`: its inputs, derived objects and
    bookkeeping (what the result's ``report``, ``solver`` and ``timings`` will say)."""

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
    #: How the schedule was found (the result's ``solver.schedule``); by default the orders'
    #: longest paths smoothed by the QP solver of the options.
    schedule_by: str = ""
    #: The negotiated strategy stands still by design, whatever the allow_wait option says.
    stands_still: bool = False
    #: The one deadline of this solve (``options.time_limit`` from its start).
    deadline: Deadline = field(default_factory=Deadline)
    #: Zones two AGVs are both inside at time 0.
    conflicts: list[TimeZeroConflict] = field(default_factory=list)
    #: ``geometry``: the rectangles of :func:`agvcoord.solve.conflicts.rectangles`, for the
    #: program with exact times
    rects: Any = None
    #: True for :attr:`relaxation`: its zones bound the exact times from below
    relaxed: bool = False
    #: The first stage found ending past the deadline (:meth:`mark`), None while in time.
    overrun_stage: str | None = None

    def __post_init__(self) -> None:
        if not self.schedule_by:
            self.schedule_by = (
                "longest paths (the orders' exact optimum), smoothed among the optima by "
                + self.options.qp_solver
            )

    @functools.cached_property
    def relaxation(self) -> SolveState:
        """The same state on the relaxation of its ``geometry`` zones (:func:`relaxed`)."""
        state = dataclasses.replace(self, zones=relaxed(self.zones), relaxed=True)
        state.__dict__["classes"] = self.classes  # the same groups and forced orders
        if not self.variables.wait_cols:  # the same AGVs' arcs: only the zones' differ
            state.__dict__["graph"] = self.graph.with_zones(state.zones)
        return state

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
        return repair_orders(
            self.snapshot,
            self.zones,
            self.fcfs,
            self.options.time_margin,
            self.forced,
            self.free_flow_windows,
        )

    @functools.cached_property
    def free_flow_times(self) -> list[np.ndarray]:
        """Every AGV's boundary times at its top speed (:func:`free_flow_times`), found once."""
        return free_flow_times(self.snapshot)

    @functools.cached_property
    def free_flow_windows(self) -> np.ndarray:
        """The zones' windows at top speed (:func:`zone_windows`), found once."""
        return zone_windows(self.snapshot, self.zones, self.free_flow_times)

    @functools.cached_property
    def free_flow_value(self) -> float:
        """The AGV-Time of every AGV at its top speed, a lower bound of every schedule [s]."""
        return objective_value((t[-1] for t in self.free_flow_times), "agv-time")

    def at_free_flow(self, agv_time: float) -> bool:
        """Whether an AGV-Time is the free-flow one (up to :data:`FREE_FLOW_RTOL`): then every
        AGV drives at its top speed all the way, and nothing is faster."""
        return agv_time <= self.free_flow_value * (1 + FREE_FLOW_RTOL)

    @property
    def names(self) -> list[str]:
        return [v.id for v in self.snapshot.vehicles]

    def add_time(self, key: str, seconds: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + seconds

    @functools.cached_property
    def reserve(self) -> float:
        """Time kept back from the search to build and verify its schedule [s]
        (:func:`verification_reserve`)."""
        return verification_reserve(self.snapshot, self.zones)

    def search_budget(self) -> Deadline:
        """The share of the time left that a method's search may take: :data:`SEARCH_SHARE`
        of it, less the :attr:`reserve` (but at least :data:`SEARCH_LEAST_SHARE` of it)."""
        return self.deadline.share(SEARCH_SHARE, keep=self.reserve, least=SEARCH_LEAST_SHARE)

    def mark(self, stage: str) -> None:
        """Note that ``stage`` has ended: the first to end past the deadline is the one
        the result's ``report.time_limit_overrun_stage`` names."""
        if self.overrun_stage is None and self.deadline.expired():
            self.overrun_stage = stage

    def time_limit_report(self) -> dict[str, Any]:
        """``time_limit_reached`` and, when it was, the stages it cut short."""
        out: dict[str, Any] = {"time_limit_reached": self.deadline.reached}
        if self.deadline.reached:
            out["time_limit_stages"] = list(self.deadline.cut)
        return out

    def overrun_report(self, stage: str) -> dict[str, Any]:
        """``time_limit_overrun`` (seconds past the deadline, now) and the stage that ended
        past it first (``stage``, the one ending now, if none did before), when the solve is
        late: a schedule found is verified even then, never dropped."""
        self.mark(stage)
        if self.overrun_stage is None:
            return {}
        late = self.deadline.clock() - self.deadline.end
        return {
            "time_limit_overrun": max(late, 0.0),
            "time_limit_overrun_stage": self.overrun_stage,
        }


def verification_reserve(snapshot: Snapshot, zones: list[Zone]) -> float:
    """Time to keep back from the search for building and verifying the schedule it finds
    [s], from the snapshot's size: ``RESERVE_BASE + RESERVE_PER_SEGMENT * (path segments)
    + RESERVE_PER_ZONE * (zones)`` (the measurement is beside the constants)."""
    segments = sum(len(v.path) for v in snapshot.vehicles)
    return RESERVE_BASE + RESERVE_PER_SEGMENT * segments + RESERVE_PER_ZONE * len(zones)


def empty_state(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    options: SolveOptions,
    deadline: Deadline,
    started: float,
) -> SolveState:
    """The state of a solve that has no zones (yet): what the time limit left of it."""
    return SolveState(
        snapshot,
        css,
        options,
        [],
        build_variables(snapshot, [], options.allow_wait, options.time_margin),
        {},
        {"vehicles": len(snapshot.vehicles)},
        started,
        deadline=deadline,
    )


def prepare(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    options: SolveOptions,
    zone_model: str,
    deadline: Deadline,
    started: float,
) -> SolveState:
    """Zones (of ``zone_model``), columns, forced and first-come orders: the state before any
    search.

    Raises :class:`~agvcoord.deadline.TimeLimitReached` past ``deadline``: without all zones
    nothing is safe.
    """
    rects = None
    if zone_model == "geometry":
        zones, rects = build_geometry(snapshot, css, deadline)
    else:
        zones = build_zones(snapshot, css, zone_model, deadline)
    deadline.require("zones")
    variables = build_variables(snapshot, zones, options.allow_wait, options.time_margin)
    forced, conflicts = forced_orders(zones)
    times = free_flow_times(snapshot)
    windows = zone_windows(snapshot, zones, times)
    fcfs = fcfs_orders(snapshot, zones, forced, windows)
    deadline.require("zones")
    report: dict[str, Any] = {
        "vehicles": len(snapshot.vehicles),
        "zones": len(zones),
        "forced_orders": len(forced),
    }
    state = SolveState(
        snapshot, css, options, zones, variables, forced, report, started, fcfs, deadline=deadline
    )
    state.conflicts = conflicts
    state.rects = rects
    # found once, here, for the first-come orders
    state.__dict__["free_flow_times"] = times
    state.__dict__["free_flow_windows"] = windows
    # Repairing keeps every first-come order unless it would close a cycle, so the repaired
    # orders differ from the first-come ones exactly when those are cyclic.
    repaired = state.repaired
    report["fcfs_cyclic"] = (
        repaired != fcfs
        if repaired is not None
        else not is_acyclic(snapshot, zones, fcfs, options.time_margin)
    )
    deadline.require("zones")
    state.timings["zones"] = time.perf_counter() - started
    return state
