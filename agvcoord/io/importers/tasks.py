"""A tasks file for `agvcoord simulate` made from an imported plant: its stations and its fleet.

:func:`plant_tasks` builds the document (pure): the plant's stations, and one AGV per vehicle
of the plant, each at a node of its own; the tasks are left to ``simulate --random-tasks``.
:func:`tasks_text` serialises it and :func:`write_tasks` writes it atomically.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agvcoord.errors import InputError, Problem
from agvcoord.io import disk
from agvcoord.io.importers import ImportResult
from agvcoord.model.document import Document, validate
from agvcoord.model.tasks import TasksFile

#: AGVs of a tasks file made from a plant that names no vehicle.
DEFAULT_FLEET = 4


@dataclass
class PlantTasks:
    """A tasks document (``schemas/tasks.schema.json``) and what was assumed making it."""

    document: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


def plant_tasks(result: ImportResult, roadmap: str, source: str = "<tasks>") -> PlantTasks:
    """The tasks document of an imported plant: its stations and one AGV per vehicle.

    ``stations`` are the distinct nodes of ``result.stations``, in file order. Each of
    ``result.vehicles`` (or :data:`DEFAULT_FLEET` AGVs ``AGV-1``, ... when the plant names none,
    with a warning) starts at a node of its own: the parking positions first (those that are
    no station before those that are), then the stations, then the other nodes, and never
    closer than the vehicle diameter to another AGV's start (the simulation would stop at a
    breach there). There are
    no tasks: ``simulate --random-tasks N`` draws them between the stations.

    Parameters
    ----------
    result
        An import that carries ``stations``, ``parking`` and ``vehicles`` (openTCS's).
    roadmap
        The roadmap file as the tasks file names it (relative to the tasks file).
    source
        Names the document in problems.

    Raises
    ------
    InputError
        When the roadmap has fewer nodes far enough apart than there are AGVs.
    """
    warnings: list[str] = []
    names = list(result.vehicles)
    if not names:
        names = [f"AGV-{k + 1}" for k in range(DEFAULT_FLEET)]
        warnings.append(
            f"the plant has no vehicle; the tasks file has {DEFAULT_FLEET} AGVs, "
            f"{names[0]} to {names[-1]}: edit its agvs to change the fleet"
        )
    stations = list(dict.fromkeys(s["node"] for s in result.stations))
    if len(stations) < 2:
        warnings.append(
            f"the plant has {len(stations)} station nodes (locations linked to points); "
            "simulate --random-tasks needs two: add stations to the tasks file"
        )
    nodes = result.roadmap["nodes"]
    where = {n["id"]: complex(n["x"], n["y"]) for n in nodes}
    delta = float(result.roadmap["vehicle"]["diameter"])
    # An AGV standing at a station is in the way of the tasks there until it leaves: the
    # parking positions that are no station come first.
    free = [p for p in result.parking if p not in stations]
    candidates = dict.fromkeys([*free, *result.parking, *stations, *(n["id"] for n in nodes)])
    starts: list[str] = []
    for node in candidates:
        if len(starts) == len(names):
            break
        if all(abs(where[node] - where[other]) >= delta for other in starts):
            starts.append(node)
    if len(starts) < len(names):
        raise InputError(
            [
                Problem(
                    source,
                    "agvs",
                    f"{len(names)} AGVs need as many start nodes at least {delta:g} m (the "
                    f"vehicle diameter) apart; the roadmap has {len(starts)}",
                )
            ]
        )
    document: dict[str, Any] = {
        "roadmap": roadmap,
        "stations": stations,
        "agvs": [{"id": name, "start": node} for name, node in zip(names, starts, strict=True)],
        "tasks": [],
    }
    validate(TasksFile, Document(document, source))
    return PlantTasks(document, warnings)


def tasks_text(document: dict[str, Any], fmt: str = "yaml", header: str = "") -> str:
    """The tasks document as the text of a tasks file: ``"json"``, or YAML after ``header``
    (comment lines, each starting with ``#``)."""
    if fmt == "json":
        return json.dumps(document, indent=1) + "\n"
    import yaml

    return header + yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=100)


def write_tasks(document: dict[str, Any], path: str | Path, header: str = "") -> None:
    """Write the tasks document (or another small document, a fleet) to ``path``: JSON for
    a ``.json`` name, else YAML.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When the file cannot be written.
    """
    fmt = "json" if Path(path).suffix.lower() == ".json" else "yaml"
    disk.write_atomic(path, tasks_text(document, fmt, header))
