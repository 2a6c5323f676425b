"""The negotiated strategy the paper compares against (Digani et al. 2014b), with priorities
optimised per run by a decoupled priority search (after Bennewitz et al. 2001).

Every AGV drives at its top speed. A conflict zone is a shared resource: the AGV of higher
priority passes it first, the other stands still at the zone's entrance until the first has
left the zone. An AGV that stands at a boundary is still on the segment it came from, so it
leaves a zone only when it drives on from the zone's last boundary, not when it reaches it;
with that rule standing is safe in both zone models (where the standing point is near the
other's segment, that segment collides with the one stood on too, whose own zone then holds
one of the two back, or both: a deadlock). An AGV already inside a zone at time 0 goes first there whatever
its priority. :func:`simulate` runs this protocol event by event; a run in which every
unfinished AGV waits for another that cannot move is a deadlock, reported with the AGVs that
wait for each other, never run forever. :func:`search_priorities` climbs over priority
orders (swaps of two AGVs, first improvement, seeded random restarts) for the smallest
objective; from a deadlocked order it climbs towards fewer AGVs left stuck.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.errors import SolverError
from agvcoord.methods import Traits
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.infeasibility import infeasible
from agvcoord.solve.objective import objective_value
from agvcoord.solve.ordering import Orders, arrival_rank, forced_orders
from agvcoord.solve.schedule import WAIT_TOL, draft, finish, result_conflicts, verified
from agvcoord.solve.state import SolveState
from agvcoord.solve.verification import Verification
from agvcoord.solve.zones import Zone

#: It searches priorities, not orders: free flow is checked for every zone before it runs.
TRAITS = Traits(searches_free_flow=False)


def solve(state: SolveState) -> Result:
    """The best priority order's run (top speed, stops at zone entrances), verified; a
    deadlock under every order tried is ``infeasible``, not proven."""
    o = state.options
    snapshot, names = state.snapshot, state.names
    state = dataclasses.replace(
        state, schedule_by="event-driven negotiation by priority", stands_still=True
    )
    found = search_priorities(
        snapshot, state.zones, o.objective, o.time_margin, o.seed, deadline=state.search_budget()
    )
    state.searches.append(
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
    state.timings["search"] = found.seconds
    state.mark("search")
    run = found.best
    if not run.finished:
        stuck = [names[i] for i in run.deadlock]
        return finish(
            state,
            infeasible(
                f"deadlock: {', '.join(stuck)} wait for each other under every priority order "
                f"tried ({found.runs} runs); an AGV already inside a zone goes first there, and "
                "here that leaves no order in which everyone can finish",
                stuck,
                [],
                proven=False,
            ),
        )
    waits = run.waits()
    state.report["waiting"] = {
        "total": float(sum(float(w.sum()) for w in waits)),
        "worst": float(max(float(w.sum()) for w in waits)),
        "per_vehicle": {names[i]: float(w.sum()) for i, w in enumerate(waits)},
    }
    conflicts = result_conflicts(state, run.arrive, waits, run.orders)
    result = draft("feasible", _vehicles(snapshot, run), conflicts)
    return verified(state, result, _failed)


def _failed(check: Verification) -> Result:
    raise SolverError("the negotiated schedule failed verification: " + "; ".join(check.problems))


def _vehicles(snapshot: Snapshot, run: NegotiatedRun) -> list[dict[str, Any]]:
    """The result's vehicles: top speed on every segment, the waits at their starts."""
    vehicles = []
    for i, v in enumerate(snapshot.vehicles):
        segs = []
        for k, sid in enumerate(v.path):
            wait = float(run.depart[i][k] - run.arrive[i][k])
            segs.append(
                {
                    "id": sid,
                    "velocity": float(v.v_max[k]),
                    "enter": float(run.arrive[i][k]),
                    "exit": float(run.arrive[i][k + 1]),
                    "wait": wait if wait > WAIT_TOL else 0.0,
                    "bound": "v_max",
                }
            )
        vehicles.append({"id": v.id, "completion_time": float(run.arrive[i][-1]), "segments": segs})
    return vehicles


@dataclass(frozen=True)
class NegotiatedRun:
    """One run of the protocol for one priority order.

    ``arrive[i][b]`` is when AGV ``i`` reaches boundary ``b`` of its path, ``depart[i][b]``
    when it drives on into segment ``b`` (``depart - arrive`` is its wait there) [s].
    ``deadlock`` lists the AGVs left waiting for each other, empty when every AGV finished.
    """

    rank: tuple[int, ...]
    orders: Orders
    arrive: list[np.ndarray]
    depart: list[np.ndarray]
    deadlock: tuple[int, ...]

    @property
    def finished(self) -> bool:
        return not self.deadlock

    def completion(self) -> list[float]:
        return [float(a[-1]) for a in self.arrive]

    def key(self, objective: str) -> tuple[int, float]:
        """For comparing runs: fewer AGVs left in a deadlock first, then the objective."""
        return len(self.deadlock), self.value(objective)

    def value(self, objective: str) -> float:
        if not self.finished:
            return float("inf")
        return objective_value(self.completion(), objective)

    def waits(self) -> list[np.ndarray]:
        return [d - a[:-1] for a, d in zip(self.arrive, self.depart, strict=True)]


def zone_orders(zones: list[Zone], rank: tuple[int, ...], forced: Orders) -> Orders:
    """Who passes each zone first: the AGV inside at time 0, else the higher priority."""
    return {z.index: forced.get(z.index, z.a if rank[z.a] < rank[z.b] else z.b) for z in zones}


def simulate(
    snapshot: Snapshot, zones: list[Zone], rank: tuple[int, ...], time_margin: float = 0.0
) -> NegotiatedRun:
    """Run the protocol; ``rank[i]`` is AGV ``i``'s priority (0 is the highest)."""
    forced, _ = forced_orders(zones)
    orders = zone_orders(zones, rank, forced)
    n = len(snapshot.vehicles)
    travel = [v.d / v.v_max for v in snapshot.vehicles]
    # AGV i, before entering segment b, waits for (j, boundary): j's leaving of the zone.
    gates: list[dict[int, list[tuple[int, int]]]] = [{} for _ in range(n)]
    for z in zones:
        first = orders[z.index]
        second = z.other(first)
        gates[second].setdefault(z.enter_boundary(second), []).append(
            (first, z.exit_boundary(first))
        )
    arrive = [np.full(len(v.path) + 1, np.nan) for v in snapshot.vehicles]
    depart = [np.full(len(v.path), np.nan) for v in snapshot.vehicles]
    at = [0] * n  # the boundary each AGV has reached
    for i in range(n):
        arrive[i][0] = 0.0
    moving = True
    while moving:
        moving = False
        for i, v in enumerate(snapshot.vehicles):
            while at[i] < len(v.path):
                b = at[i]
                release = arrive[i][b]
                blocked = False
                for j, exit_b in gates[i].get(b, []):
                    # j is off the zone when it drives on from its exit boundary (or ends there).
                    gone = depart[j][exit_b] if exit_b < len(depart[j]) else arrive[j][exit_b]
                    if np.isnan(gone):
                        blocked = True
                        break
                    release = max(release, gone + time_margin)
                if blocked:
                    break
                depart[i][b] = release
                arrive[i][b + 1] = release + travel[i][b]
                at[i] = b + 1
                moving = True
    stuck = tuple(i for i, v in enumerate(snapshot.vehicles) if at[i] < len(v.path))
    return NegotiatedRun(tuple(rank), orders, arrive, depart, stuck)


@dataclass(frozen=True)
class PrioritySearch:
    """The best run found, how many runs were simulated, and how many deadlocked."""

    best: NegotiatedRun
    value: float
    runs: int
    deadlocks: int
    seconds: float


def search_priorities(
    snapshot: Snapshot,
    zones: list[Zone],
    objective: str = "agv-time",
    time_margin: float = 0.0,
    seed: int = 0,
    restarts: int = 3,
    time_limit: float = 10.0,
    deadline: Deadline | None = None,
) -> PrioritySearch:
    """Hill climbing over priority orders from first come first served and random restarts.

    ``deadline``, when given, replaces ``time_limit`` [s] from now. The first run (first
    come, first served) is always made: it is the answer when there is no time for more.
    """
    start = time.perf_counter()
    deadline = Deadline.coerce(deadline, time_limit)
    rng = np.random.default_rng(seed)
    n = len(snapshot.vehicles)
    runs = deadlocks = 0

    def run(rank: tuple[int, ...]) -> NegotiatedRun:
        nonlocal runs, deadlocks
        runs += 1
        out = simulate(snapshot, zones, rank, time_margin)
        deadlocks += not out.finished
        return out

    best = run(arrival_rank(snapshot, zones))
    starts = [best.rank] + [tuple(int(x) for x in rng.permutation(n)) for _ in range(restarts)]
    for rank in starts:
        if deadline.check("search"):
            break
        current = run(rank) if rank != best.rank else best
        improved = True
        while improved and not deadline.check("search"):
            improved = False
            for a in range(n):
                for b in range(a + 1, n):
                    if deadline.check("search"):
                        break
                    swapped = list(current.rank)
                    swapped[a], swapped[b] = swapped[b], swapped[a]
                    trial = run(tuple(swapped))
                    # Fewer AGVs stuck first: from a deadlock, a swap that frees some
                    # of them is progress even though neither run finishes.
                    if _better(trial.key(objective), current.key(objective)):
                        current, improved = trial, True
        if _better(current.key(objective), best.key(objective)):
            best = current
    return PrioritySearch(best, best.value(objective), runs, deadlocks, time.perf_counter() - start)


def _better(new: tuple[int, float], old: tuple[int, float]) -> bool:
    if new[0] != old[0]:
        return new[0] < old[0]
    return new[1] < old[1] - 1e-9 * max(1.0, abs(old[1])) if np.isfinite(new[1]) else False
