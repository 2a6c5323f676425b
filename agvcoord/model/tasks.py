"""The tasks file of a warehouse simulation, shortest paths and task assignment.

A tasks file names the roadmap, the AGVs with their start nodes, and pick-and-drop tasks
(with an optional release time and an optional AGV). A task's path is the shortest path on
the directed roadmap from where its AGV is to the pick node and on to the drop node (Dijkstra
on segment lengths); a task with no such path is an input error naming it. Tasks without an
AGV go to free AGVs first come, first served, in the order of their release times.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from agvcoord.errors import Problem, SnapshotError
from agvcoord.model.document import Document, validate
from agvcoord.model.roadmap import Id, Roadmap

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class AgvSpec(BaseModel):
    model_config = _STRICT
    id: Id
    start: Id = Field(description="Node the AGV starts at.")


class TaskSpec(BaseModel):
    model_config = _STRICT
    id: Id
    pick: Id = Field(description="Node where the load is picked up.")
    drop: Id = Field(description="Node where it is dropped.")
    release: float = Field(default=0.0, ge=0, description="Earliest start [s].")
    agv: Id | None = Field(default=None, description="The AGV that must do it (default: any).")


class TasksFile(BaseModel):
    """Tasks file of `agvcoord simulate`."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, title="Tasks")
    roadmap: str | None = Field(
        default=None, min_length=1, description="Roadmap file, relative to this file."
    )
    stations: list[Id] = Field(
        default_factory=list, description="Nodes random tasks pick and drop at."
    )
    agvs: list[AgvSpec] = Field(min_length=1)
    tasks: list[TaskSpec] = Field(default_factory=list)


@dataclass(frozen=True)
class Task:
    id: str
    pick: str
    drop: str
    release: float
    agv: str | None


@dataclass(frozen=True)
class Tasks:
    agvs: dict[str, str]  # AGV id -> start node
    tasks: tuple[Task, ...]
    stations: tuple[str, ...] = ()


def load_tasks(doc: Document, roadmap: Roadmap) -> Tasks:
    """Validate a tasks document against its roadmap; raise :class:`SnapshotError`."""
    spec = validate(TasksFile, doc, SnapshotError)
    problems: list[Problem] = []
    agvs: dict[str, str] = {}
    for i, agv in enumerate(spec.agvs):
        if agv.id in agvs:
            problems.append(doc.problem(("agvs", i, "id"), f"duplicate AGV id {agv.id!r}"))
        if agv.start not in roadmap.nodes:
            problems.append(
                doc.problem(
                    ("agvs", i, "start"), f"AGV {agv.id!r} starts at unknown node {agv.start!r}"
                )
            )
        agvs[agv.id] = agv.start
    starts = list(agvs.values())
    for node in {n for n in starts if starts.count(n) > 1}:
        problems.append(
            doc.problem(("agvs",), f"two AGVs start at node {node!r}; give each its own")
        )
    seen: set[str] = set()
    tasks = []
    for i, t in enumerate(spec.tasks):
        if t.id in seen:
            problems.append(doc.problem(("tasks", i, "id"), f"duplicate task id {t.id!r}"))
        seen.add(t.id)
        for key, node in (("pick", t.pick), ("drop", t.drop)):
            if node not in roadmap.nodes:
                problems.append(
                    doc.problem(("tasks", i, key), f"task {t.id!r}: unknown node {node!r}")
                )
        if t.agv is not None and t.agv not in agvs:
            problems.append(
                doc.problem(("tasks", i, "agv"), f"task {t.id!r}: unknown AGV {t.agv!r}")
            )
        tasks.append(Task(t.id, t.pick, t.drop, t.release, t.agv))
    graph = Router(roadmap)
    for i, task in enumerate(tasks):
        if any(p.location.startswith(f"tasks[{i}]") for p in problems):
            continue
        if graph.route(task.pick, task.drop) is None:
            problems.append(
                doc.problem(
                    ("tasks", i),
                    f"task {task.id!r}: no path from {task.pick!r} to {task.drop!r} on the directed roadmap",
                )
            )
        starts_ok = [
            a
            for a, n in agvs.items()
            if (task.agv is None or task.agv == a) and graph.route(n, task.pick) is not None
        ]
        if task.agv is not None and not starts_ok:
            problems.append(
                doc.problem(
                    ("tasks", i), f"task {task.id!r}: AGV {task.agv!r} has no path to {task.pick!r}"
                )
            )
    for i, node in enumerate(spec.stations):
        if node not in roadmap.nodes:
            problems.append(doc.problem(("stations", i), f"unknown station node {node!r}"))
    if problems:
        raise SnapshotError(problems)
    return Tasks(agvs, tuple(tasks), tuple(spec.stations))


class Router:
    """Shortest paths on the directed roadmap, as lists of segment ids."""

    def __init__(self, roadmap: Roadmap) -> None:
        self.roadmap = roadmap
        self.out: dict[str, list[tuple[str, str, float]]] = {}
        for sid, seg in roadmap.segments.items():
            self.out.setdefault(seg.start, []).append((sid, seg.end, seg.length))
        self._cache: dict[tuple[str, str], list[str] | None] = {}

    def route(self, source: str, target: str) -> list[str] | None:
        """Segments of a shortest path from node ``source`` to node ``target``; [] if equal."""
        key = (source, target)
        if key in self._cache:
            return self._cache[key]
        best = {source: 0.0}
        back: dict[str, tuple[str, str]] = {}
        heap = [(0.0, source)]
        found = source == target
        while heap and not found:
            dist, node = heapq.heappop(heap)
            if dist > best.get(node, np.inf):
                continue
            if node == target:
                found = True
                break
            for sid, nxt, length in self.out.get(node, []):
                nd = dist + length
                if nd < best.get(nxt, np.inf) - 1e-12:
                    best[nxt] = nd
                    back[nxt] = (node, sid)
                    heapq.heappush(heap, (nd, nxt))
        if not found:
            self._cache[key] = None
            return None
        path: list[str] = []
        node = target
        while node != source:
            prev, sid = back[node]
            path.append(sid)
            node = prev
        path.reverse()
        self._cache[key] = path
        return path


def random_tasks(
    base: Tasks, n_tasks: int, rng: np.random.Generator, n_agvs: int | None = None
) -> Tasks:
    """``n_tasks`` random pick/drop tasks between the stations of ``base`` (its AGVs, or the
    first ``n_agvs`` of them)."""
    if len(base.stations) < 2:
        raise ValueError("random tasks need at least two stations in the tasks file")
    agvs = dict(list(base.agvs.items())[: n_agvs or len(base.agvs)])
    tasks = []
    for k in range(n_tasks):
        pick, drop = rng.choice(len(base.stations), size=2, replace=False)
        tasks.append(
            Task(f"task-{k + 1}", base.stations[int(pick)], base.stations[int(drop)], 0.0, None)
        )
    return Tasks(agvs, tuple(tasks), base.stations)
