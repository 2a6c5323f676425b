"""Whole-warehouse simulation: tasks, sectors and the paper's Algorithm 1 (section 4).

Time advances in steps of ``step`` seconds. Every AGV follows the shortest path of its task
(to the pick node, then to the drop node; then the next free task, first come first served).

- ``optimized`` strategy (Algorithm 1): each sector with an intersection area keeps the queue
  of AGVs in the sector whose remaining path there crosses the area; whenever that queue
  changes, the sector's snapshot (every AGV in the sector, from its current position, on its
  remaining path in the sector) is solved again and the new speeds (and waits, with
  ``allow_wait``) are applied. Outside planned sectors AGVs drive at their top speed. An
  AGV standing still (held at the area's entrance, stopped by the guard) is planned as one
  that may go on standing where it is, not as one bound to drive on at ``v_min`` at least.
  When no schedule exists for them all, the AGVs already in the area are planned alone and
  the others wait at its entrance; when not even that has one, the sector lets one AGV at a
  time into its area until a plan succeeds, and those inside keep their last plan.
- ``negotiated`` strategy: top speed; an intersection area is a resource held by one AGV at a
  time, granted first come first served; the others stand at its entrance.

Under both, a guard keeps every AGV at least ``delta + 2 v_max step`` from every other at the
end of each step (an AGV that would come closer does not move; moving apart is always
allowed), so that between steps, when each moves at most ``v_max step``, no two come closer
than ``delta``: this is how an AGV keeps its distance from the one in front, and the last line
of safety when a plan and reality part. With the ``geometry`` zone model, whose plans keep
AGVs only ``delta`` apart, the sector plans are made with the guard's distance as ``delta``,
so that the guard does not stop AGVs that follow their plan. The separation is checked at
every step anyway, and a breach stops the simulation with an error.

Waiting for a task's release is not a deadlock: when no AGV is on its way, or none has moved
for ``deadlock_after`` seconds, and tasks wait for their release, time jumps to the next
release. Otherwise, when no AGV has moved for ``deadlock_after`` seconds, the run stops and
reports the AGVs in the deadlock; when no AGV is on its way and the released tasks left
cannot be reached by any AGV from where it stands, it stops and names those tasks.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import Precomputed
from agvcoord.io.traces import trace_line
from agvcoord.model.roadmap import Roadmap, path_in_sector
from agvcoord.model.snapshot import Snapshot, Vehicle
from agvcoord.model.tasks import Router, Task, Tasks, random_tasks
from agvcoord.sim import SIMULATION_ZONE_MODEL, STRATEGIES
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.options import DEFAULT_QP_SOLVER, SolveOptions
from agvcoord.solve.verification import SEPARATION_RTOL

#: A sector is planned again when one of its AGVs has been stopped by the guard this long [s].
STUCK_REPLAN = 2.0

#: An AGV standing still when its sector is planned may stand on for this long in the plan [s].
STAND_MAX = 120.0

#: The least distance left on its segment with which a standing AGV is planned [m] (keeps
#: the lowest speed of that segment, ``STAND_ROOM / STAND_MAX``, well scaled).
STAND_ROOM = 1e-3


class SimulationError(AgvcoordError):
    """Two AGVs came closer than delta: a bug, never an outcome."""


@dataclass
class Agv:
    id: str
    node: str
    route: list[str] = field(default_factory=list)
    k: int = 0  # index of the current segment in route
    s: float = 0.0  # distance travelled on it [m]
    task: Task | None = None
    done_tasks: list[str] = field(default_factory=list)
    completion: float = 0.0
    waiting: float = 0.0
    plan: dict[int, tuple[float, float]] = field(default_factory=dict)  # k -> (velocity, wait)
    wait_left: float = 0.0
    holds: str | None = None  # the intersection area it is in
    held: bool = False  # optimized: left out of its sector's last plan
    stopped_since: float | None = None  # when the guard last began to stop it
    standing: bool = True  # it did not move in the last step
    finished: bool = False

    @property
    def active(self) -> bool:
        return self.task is not None and self.k < len(self.route)


@dataclass
class SimulationResult:
    strategy: str
    total_time: float
    agv_time: float
    completion: dict[str, float]
    waiting: dict[str, float]
    tasks_done: int
    tasks_total: int
    resolves: int
    resolve_failures: int
    resolve_seconds: float
    guard_stops: int
    min_separation: float | None  # None: never two AGVs on the floor at once
    deadlock: list[str]
    steps: int
    wall_seconds: float
    unreachable: list[str] = field(default_factory=list)  # tasks no AGV could reach
    stopped: str | None = None  # why the run ended before every task was done
    #: Per sector, the number of AGVs in each of its plans (optimized), in order.
    plan_sizes: dict[str, list[int]] = field(default_factory=dict)

    @property
    def finished(self) -> bool:
        return self.stopped is None and self.tasks_done == self.tasks_total

    def to_dict(self) -> dict[str, Any]:
        return {
            "strategy": self.strategy,
            "finished": self.finished,
            "stopped": self.stopped,
            "total_time": self.total_time,
            "agv_time": self.agv_time,
            "tasks_done": self.tasks_done,
            "tasks_total": self.tasks_total,
            "waiting_time": sum(self.waiting.values()),
            "resolves": self.resolves,
            "resolve_failures": self.resolve_failures,
            "resolve_seconds": self.resolve_seconds,
            "guard_stops": self.guard_stops,
            "min_separation": self.min_separation,
            "deadlock": self.deadlock,
            "unreachable_tasks": self.unreachable,
            "steps": self.steps,
            "wall_seconds": self.wall_seconds,
            "plans": {
                "sectors": len(self.plan_sizes),
                "largest": max((max(n) for n in self.plan_sizes.values()), default=0),
                "mean_agvs": (
                    sum(map(sum, self.plan_sizes.values()))
                    / max(1, sum(map(len, self.plan_sizes.values())))
                ),
                "by_sector": {sec: len(n) for sec, n in sorted(self.plan_sizes.items())},
            },
            "vehicles": {
                a: {"completion_time": self.completion[a], "waiting_time": self.waiting[a]}
                for a in self.completion
            },
        }


#: Wall-clock limit of one sector plan [s]; the run goes on with the last plan past it.
PLAN_TIME_LIMIT = 2.0


def plan_options(
    method: str = "auto",
    zone_model: str = SIMULATION_ZONE_MODEL,
    allow_wait: bool = True,
    qp_solver: str = DEFAULT_QP_SOLVER,
) -> SolveOptions:
    """The options of the sector plans: no diagnosis (a sector without a plan is planned
    again as its AGVs move), :data:`PLAN_TIME_LIMIT` per plan."""
    return SolveOptions(
        method=method,
        zone_model=zone_model,
        qp_solver=qp_solver,
        allow_wait=allow_wait,
        diagnose=False,
        time_limit=PLAN_TIME_LIMIT,
    )


def fleet_tasks(
    tasks: Tasks, random_count: int | None = None, seed: int = 0, agvs: int | None = None
) -> Tasks:
    """The tasks of a run: those of ``tasks``, or ``random_count`` random ones between its
    stations drawn with ``seed``; done by its first ``agvs`` AGVs (default: all).

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When random tasks are asked for and ``tasks`` has fewer than two stations.
    """
    if random_count is not None:
        return random_tasks(tasks, random_count, np.random.default_rng(seed), agvs)
    if agvs is None:
        return tasks
    return dataclasses.replace(tasks, agvs=dict(list(tasks.agvs.items())[:agvs]))


def simulate_warehouse(
    roadmap: Roadmap,
    pre: Precomputed,
    tasks: Tasks,
    strategy: str = "optimized",
    options: SolveOptions | None = None,
    step: float = 0.1,
    trace: IO[str] | None = None,
    max_time: float | None = None,
    deadlock_after: float = 60.0,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Run the tasks to the end, or to a deadlock, or to ``max_time`` [s] of simulated time
    (default: an hour after the last task's release)."""
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES}, not {strategy!r}")
    options = options or plan_options()
    if options.zone_model != "geometry" and options.free_flow_first:
        # whole-segment plans keep delta; free flow that passes at delta is closer than the
        # guard below lets AGVs come, and the guard fighting such plans deadlocked the fleet
        options = dataclasses.replace(options, free_flow_first=False)
    wall = time.perf_counter()
    router = Router(roadmap)
    segs = roadmap.segments
    delta = roadmap.delta
    sector_of = pre.sector_of()
    area_segments = [{pre.segment_ids[m] for m in area} for area in pre.areas]
    area_of = {sid: a for a, members in enumerate(area_segments) for sid in members}
    v_top = max(max(roadmap.v_max, 1e-9), max((s.v_max or 0.0) for s in segs.values()))
    guard = delta + 2 * v_top * step
    # Plans of the geometry model let AGVs pass and follow at delta (plus a row), closer than
    # the guard lets them come: the guard stopped the planned AGVs again and again, reality
    # parted from the plans and sectors locked (seeds 1, 2, 4, 5, 6 of 40 random tasks on the
    # warehouse sample). They are planned with the guard's clearance instead. The pair and
    # segment models keep whole segments apart and are planned with delta, as in the paper.
    plan_roadmap = (
        dataclasses.replace(roadmap, delta=guard) if options.zone_model == "geometry" else roadmap
    )
    # ... and with the collision sets of that clearance: the precomputed ones (at delta) miss
    # the segments between delta and the guard's distance, whose conflicts the plans then
    # missed too, and the guard stopped those AGVs instead (40 of 390 runs of the warehouse
    # study deadlocked).
    plan_css = pre.css
    if plan_roadmap is not roadmap:
        from agvcoord.geometry.collision import collision_pairs, collision_sets

        plan_css = collision_sets(list(segs), collision_pairs(plan_roadmap))
    agvs = [Agv(aid, node) for aid, node in tasks.agvs.items()]
    pending = sorted(tasks.tasks, key=lambda t: (t.release, t.id))
    total_tasks = len(pending)
    if max_time is None:
        max_time = max((task.release for task in pending), default=0.0) + 3600.0
    queues: dict[str, frozenset[str]] = {}
    fallback: set[str] = set()
    last_plan: dict[str, float] = {}
    resolves = failures = guard_stops = 0
    resolve_seconds = 0.0
    plan_sizes: dict[str, list[int]] = {}
    min_sep: float | None = None
    t = 0.0
    steps = 0
    stopped: str | None = None
    last_move = 0.0

    def position(a: Agv) -> np.ndarray:
        if a.k < len(a.route):
            return segs[a.route[a.k]].point_at(a.s)
        return np.array(roadmap.nodes[a.node], dtype=float)

    def routes(a: Agv) -> list[tuple[Task, list[str]]]:
        """The released tasks ``a`` may do and can reach, first come first served."""
        out = []
        for task in pending:
            if task.release <= t + 1e-9 and task.agv in (None, a.id):
                to_pick = router.route(a.node, task.pick)
                to_drop = router.route(task.pick, task.drop)
                if to_pick is not None and to_drop is not None:
                    out.append((task, to_pick + to_drop))
        return out

    def assign() -> None:
        for a in agvs:
            while a.task is None and not a.finished:
                choices = routes(a)
                if not choices:
                    if not any(task.agv in (None, a.id) for task in pending):
                        a.finished = True  # no more work: it leaves the floor
                    break
                task, route = choices[0]
                pending.remove(task)
                if not route:  # it stands at the pick node, which is the drop node
                    a.done_tasks.append(task.id)
                    a.completion = t
                    continue
                a.task, a.route, a.k, a.s = task, route, 0, 0.0
                a.plan.clear()

    def in_sector(a: Agv, sector: str) -> list[str]:
        return path_in_sector(a.route[a.k :], sector_of, sector)

    def to_area(a: Agv, sector: str) -> float:
        """Distance along the route to the sector's area (0 inside it, inf if never)."""
        dist = -a.s
        for sid in in_sector(a, sector):
            if sid in area_of:
                return max(0.0, dist)
            dist += segs[sid].length
        return np.inf

    def replan(sector: str) -> None:
        nonlocal failures
        members = sorted(
            (a for a in agvs if a.active and sector_of.get(a.route[a.k]) == sector),
            key=lambda a: (to_area(a, sector), a.id),
        )
        # Plan the AGVs nearest to the area first and leave out one whose current segment
        # collides with that of an AGV already in: it follows that one (guard) and waits at
        # the area's entrance until a later plan takes it in. Otherwise the snapshot would be
        # in conflict at time 0 and have no schedule at all.
        planned: list[Agv] = []
        for a in members:
            here = a.route[a.k]
            if any(here == b.route[b.k] or here in plan_css[b.route[b.k]] for b in planned):
                a.plan.clear()
                a.wait_left = 0.0
                a.held = True
                continue
            planned.append(a)
        if not planned:
            return
        outcome = solve_for(sector, planned)
        if outcome is None:
            # No schedule for them all from where they are (reality has parted from the
            # last plan: the guard stopped one, say). Those already in the area are planned
            # alone, and the others wait at its entrance until the next plan takes them in.
            inside = [a for a in planned if a.route[a.k] in area_of]
            if inside and len(inside) < len(planned):
                outcome = solve_for(sector, inside)
                if outcome is not None:
                    for a in planned:
                        if a not in inside:
                            a.plan.clear()
                            a.wait_left = 0.0
                            a.held = True
                    planned = inside
        last_plan[sector] = t
        if outcome is None:
            # Until a plan succeeds, one AGV at a time into the area; those in it keep the
            # last plan that coordinated them rather than each driving at top speed into
            # the others' way.
            failures += 1
            fallback.add(sector)
            for a in planned:
                a.held = True
            return
        fallback.discard(sector)
        vehicles, result = outcome
        by_id = {v.id: v for v in result.vehicles}
        for a, vehicle in zip(planned, vehicles, strict=True):
            a.plan.clear()
            a.held = False
            segments = by_id[a.id].segments
            for n, seg in enumerate(segments):
                a.plan[a.k + n] = (seg.velocity, seg.wait)
            a.wait_left = a.plan.get(a.k, (0.0, 0.0))[1]
            if a.standing:
                # Whole-segment windows: standing first and then driving at top speed
                # occupies the segment for the same time as the planned crawl.
                top = float(vehicle.v_max[0])
                drive = (segs[a.route[a.k]].length - a.s) / top
                a.plan[a.k] = (top, 0.0)
                a.wait_left = max(0.0, segments[0].exit - drive)

    def solve_for(sector: str, group: list[Agv]) -> tuple[list[Vehicle], Any] | None:
        """The sector's schedule for ``group`` from where they are now, None if none found."""
        nonlocal resolves, resolve_seconds
        vehicles = []
        for a in group:
            path = tuple(in_sector(a, sector))
            d = np.array([segs[p].length for p in path])
            v_min = np.full(len(path), roadmap.v_min)
            v_max = np.array([min(roadmap.v_max, segs[p].v_max or np.inf) for p in path])
            offset = a.s
            d[0] = max(d[0] - a.s, 1e-9)
            if a.standing:
                # It stands (held at the area's entrance, stopped by the guard, waiting) and
                # can go on standing: v_min does not bind it on the rest of its segment, or
                # the plan would have to drive it on at once, into the area behind or across
                # an AGV inside, and a sector with a schedule would be called infeasible.
                d[0] = max(d[0], min(STAND_ROOM, segs[path[0]].length))
                offset = segs[path[0]].length - d[0]
                v_min[0] = min(v_min[0], d[0] / STAND_MAX)
            vehicles.append(Vehicle(a.id, path, offset, d, v_min, v_max))
        snapshot = Snapshot(plan_roadmap, sector, tuple(vehicles), "<simulation>")
        start = time.perf_counter()
        try:
            result = solve_snapshot(snapshot, plan_css, options)
        except AgvcoordError:
            result = None
        resolve_seconds += time.perf_counter() - start
        resolves += 1
        plan_sizes.setdefault(sector, []).append(len(group))
        if result is None or result.status == "infeasible":
            return None
        return vehicles, result

    def may_enter(a: Agv, sid: str) -> bool:
        """Whether ``a`` may drive onto segment ``sid`` now.

        Negotiated, or in a sector whose last plan failed: an intersection area is entered
        only when no one else is in it. Optimized: an AGV the last plan left out waits at
        the area's entrance.
        """
        area = area_of.get(sid)
        if area is None or a.holds == f"area{area}":
            return True
        key = f"area{area}"
        if strategy == "optimized" and sector_of.get(sid) not in fallback:
            return not a.held
        return not any(b.holds == key for b in agvs if b is not a)

    def advance(a: Agv, budget: float) -> tuple[int, float]:
        """Where ``a`` would be after driving ``budget`` metres (stopping where it must)."""
        k, s = a.k, a.s
        while budget > 1e-12 and k < len(a.route):
            length = segs[a.route[k]].length
            room = length - s
            if budget < room:
                return k, s + budget
            budget -= room
            k, s = k + 1, 0.0
            if k < len(a.route) and not may_enter(a, a.route[k]):
                return k - 1, segs[a.route[k - 1]].length - 1e-9
            if k < len(a.route) and a.plan.get(k, (0.0, 0.0))[1] > 0:
                return k, 0.0  # a planned wait begins at this segment's start
        return k, s

    assign()
    while t < max_time:
        if strategy == "optimized":
            for sector in {sector_of[a.route[a.k]] for a in agvs if a.active}:
                queue = frozenset(
                    a.id
                    for a in agvs
                    if a.active
                    and sector_of.get(a.route[a.k]) == sector
                    and any(sid in area_of for sid in in_sector(a, sector))
                )
                blocked = any(
                    a.stopped_since is not None and t - a.stopped_since > STUCK_REPLAN
                    for a in agvs
                    if a.active and sector_of.get(a.route[a.k]) == sector
                )
                recent = t - last_plan.get(sector, -np.inf) < STUCK_REPLAN
                if queue != queues.get(sector, frozenset()) or (blocked and queue and not recent):
                    queues[sector] = queue
                    if queue:
                        replan(sector)
        pos = {a.id: position(a) for a in agvs if not a.finished}
        moved = False
        for a in agvs:
            if not a.active:
                continue
            a.standing = True
            if a.wait_left > 0:
                a.wait_left = max(0.0, a.wait_left - step)
                a.waiting += step
                continue
            velocity = a.plan.get(a.k, (None, 0.0))[0] if strategy == "optimized" else None
            if velocity is None:
                velocity = min(roadmap.v_max, segs[a.route[a.k]].v_max or np.inf)
            k, s = advance(a, velocity * step)
            new = (
                segs[a.route[min(k, len(a.route) - 1)]].point_at(s)
                if k < len(a.route)
                else np.array(roadmap.nodes[segs[a.route[-1]].end], dtype=float)
            )
            ok = True
            for b in agvs:
                if b is a or b.finished:
                    continue
                old_gap = float(np.linalg.norm(pos[a.id] - pos[b.id]))
                new_gap = float(np.linalg.norm(new - pos[b.id]))
                if new_gap < guard and new_gap < old_gap - 1e-12:
                    ok = False
                    break
            if not ok:
                guard_stops += 1
                a.waiting += step
                if a.stopped_since is None:
                    a.stopped_since = t
                continue
            a.stopped_since = None
            if (k, s) != (a.k, a.s):
                moved = True
                # Come to a stop at an area's entrance (see advance), it stands from now on.
                a.standing = k < len(a.route) and s >= segs[a.route[k]].length - 1e-6
            else:
                a.waiting += step  # held at an area's entrance
            area_now = area_of.get(a.route[k]) if k < len(a.route) else None
            a.holds = f"area{area_now}" if area_now is not None else None
            entered_new = k != a.k
            a.k, a.s = k, s
            pos[a.id] = new
            if a.k >= len(a.route):
                a.node = segs[a.route[-1]].end
                assert a.task is not None
                a.done_tasks.append(a.task.id)
                a.completion = t + step
                a.task, a.route, a.k, a.s, a.plan, a.holds = None, [], 0, 0.0, {}, None
            elif entered_new:
                a.wait_left = a.plan.get(a.k, (0.0, 0.0))[1]
                a.standing = a.standing or a.wait_left > 0
        t += step
        steps += 1
        if moved:
            last_move = t
        ids = [a.id for a in agvs if not a.finished]
        if len(ids) > 1:
            pts = np.array([pos[i] for i in ids])
            gaps = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
            np.fill_diagonal(gaps, np.inf)
            closest = float(gaps.min())
            min_sep = closest if min_sep is None else min(min_sep, closest)
            if closest < delta * (1 - SEPARATION_RTOL):
                i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
                raise SimulationError(
                    f"AGVs {ids[i]!r} and {ids[j]!r} came {closest:.4f} m apart at t = {t:.2f} s, "
                    f"closer than delta = {delta} m"
                )
        if trace is not None:
            trace.write(trace_line(t, {i: pos[i] for i in ids}))
        assign()
        if progress is not None and steps % 50 == 0:
            progress(
                total_tasks - len(pending) - sum(a.task is not None for a in agvs), total_tasks
            )
        busy = [a for a in agvs if a.active]
        if all(a.finished for a in agvs) or (not pending and not busy):
            break
        if busy and t - last_move <= deadlock_after:
            continue
        # Nobody is on the way, or nobody has moved for a long time: a release to come may
        # change that (waiting for it is no deadlock), else the run is over.
        later = [task.release for task in pending if task.release > t + 1e-9]
        if later:
            release = min(later)
            for a in busy:
                a.waiting += release - t
            t = last_move = release
            assign()
        elif busy:
            stopped = "deadlock"
            break
        else:
            stopped = "unreachable"
            break
    else:
        stopped = "time limit"
    done = sum(len(a.done_tasks) for a in agvs)
    completion = {a.id: a.completion for a in agvs}
    return SimulationResult(
        strategy,
        max(completion.values(), default=0.0),
        float(sum(completion.values())),
        completion,
        {a.id: a.waiting for a in agvs},
        done,
        total_tasks,
        resolves,
        failures,
        resolve_seconds,
        guard_stops,
        min_sep,
        [a.id for a in agvs if a.active] if stopped == "deadlock" else [],
        steps,
        time.perf_counter() - wall,
        [task.id for task in pending] if stopped == "unreachable" else [],
        stopped,
        plan_sizes,
    )
