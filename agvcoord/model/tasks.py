"""The tasks file of a warehouse simulation, shortest paths and task assignment.

A tasks file names the roadmap, the AGVs with their start nodes, and pick-and-drop tasks
(with an optional release time and an optional AGV). A task's path is the shortest path on
the directed roadmap from where its AGV is to the pick node and on to the drop node (Dijkstra
on segment lengths, scipy's); a task with no such path is an input error naming it. Tasks without an
AGV go to free AGVs first come, first served, in the order of their release times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from agvcoord.errors import AgvcoordError, Problem, SnapshotError
from agvcoord.model.document import Document, validate
from agvcoord.model.roadmap import Id, Roadmap

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

#: Paths whose lengths differ by less than this are equally short [m].
TIE_TOLERANCE = 1e-12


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
    """Shortest paths on the directed roadmap, as lists of segment ids.

    The distances from a node are scipy's Dijkstra (:func:`scipy.sparse.csgraph.dijkstra`)
    on segment lengths, once per source node. Of several paths equally short (to
    :data:`TIE_TOLERANCE`), the path is the one a Dijkstra that pops nodes in the order of
    (distance, node id) and keeps the first of equal relaxations would take: each node is
    reached through the first of its in-segments, in that order, that gets within the
    tolerance of its distance. So the path does not depend on scipy's own tie breaking.
    """

    def __init__(self, roadmap: Roadmap) -> None:
        self.roadmap = roadmap
        self.ids = sorted(roadmap.nodes)
        self.index = {node: i for i, node in enumerate(self.ids)}
        #: Per node, the segments into it: (start node index, out-list position, id, length).
        self.into: list[list[tuple[int, int, str, float]]] = [[] for _ in self.ids]
        order: dict[str, int] = {}
        rows, cols, lengths = [], [], []
        for sid, seg in roadmap.segments.items():
            u, v = self.index[seg.start], self.index[seg.end]
            position = order[seg.start] = order.get(seg.start, -1) + 1
            self.into[v].append((u, position, sid, seg.length))
            rows.append(u)
            cols.append(v)
            lengths.append(seg.length)
        n = len(self.ids)
        # Parallel segments: the graph keeps the shortest (a sparse matrix would add them up).
        best: dict[tuple[int, int], float] = {}
        for u, v, length in zip(rows, cols, lengths, strict=True):
            best[(u, v)] = min(length, best.get((u, v), np.inf))
        from scipy.sparse import csr_matrix

        keys = list(best)
        self.graph = csr_matrix(
            (
                [best[k] for k in keys],
                ([k[0] for k in keys], [k[1] for k in keys]),
            ),
            shape=(n, n),
        )
        self._dist: dict[int, np.ndarray] = {}
        self._cache: dict[tuple[str, str], list[str] | None] = {}

    def distances(self, source: str) -> np.ndarray:
        """Length of a shortest path from node ``source`` to every node [m] (inf: none),
        indexed as :attr:`ids`."""
        i = self.index[source]
        if i not in self._dist:
            from scipy.sparse.csgraph import dijkstra

            self._dist[i] = dijkstra(self.graph, directed=True, indices=i)
        return self._dist[i]

    def route(self, source: str, target: str) -> list[str] | None:
        """Segments of a shortest path from node ``source`` to node ``target``; [] if equal."""
        key = (source, target)
        if key not in self._cache:
            self._cache[key] = self._route(source, target)
        return self._cache[key]

    def _route(self, source: str, target: str) -> list[str] | None:
        if source == target:
            return []
        dist = self.distances(source)
        start, node = self.index[source], self.index[target]
        if not np.isfinite(dist[node]):
            return None
        ids = self.ids
        path: list[str] = []
        while node != start:
            entering = sorted(
                (e for e in self.into[node] if np.isfinite(dist[e[0]])),
                key=lambda e: (dist[e[0]], ids[e[0]], e[1]),
            )
            reached, via = np.inf, None
            for u, _, sid, length in entering:
                if dist[u] + length < reached - TIE_TOLERANCE:
                    reached, via = dist[u] + length, (u, sid)
            assert via is not None  # a finite distance is reached through some segment
            node = via[0]
            path.append(via[1])
        path.reverse()
        return path


def random_tasks(
    base: Tasks, n_tasks: int, rng: np.random.Generator, n_agvs: int | None = None
) -> Tasks:
    """``n_tasks`` random pick/drop tasks between the stations of ``base`` (its AGVs, or the
    first ``n_agvs`` of them)."""
    if len(base.stations) < 2:
        raise AgvcoordError(
            "random tasks need at least two stations in the tasks file's `stations`, "
            f"it names {len(base.stations)}"
        )
    agvs = dict(list(base.agvs.items())[: n_agvs or len(base.agvs)])
    tasks = []
    for k in range(n_tasks):
        pick, drop = rng.choice(len(base.stations), size=2, replace=False)
        tasks.append(
            Task(f"task-{k + 1}", base.stations[int(pick)], base.stations[int(drop)], 0.0, None)
        )
    return Tasks(agvs, tuple(tasks), base.stations)
