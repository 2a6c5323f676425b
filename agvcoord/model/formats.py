"""The file formats by the name ``agvcoord schema NAME`` gives them, and their models."""

from __future__ import annotations

from pydantic import BaseModel

from agvcoord.model.fleet import FleetFile
from agvcoord.model.result import Result, StreamLine
from agvcoord.model.roadmap import RoadmapFile, SectorsFile
from agvcoord.model.snapshot import SnapshotFile, StreamSnapshot
from agvcoord.model.tasks import TasksFile

MODELS: dict[str, type[BaseModel]] = {
    "roadmap": RoadmapFile,
    "sectors": SectorsFile,
    "snapshot": SnapshotFile,
    "result": Result,
    "tasks": TasksFile,
    "fleet": FleetFile,
    "stream-line": StreamLine,
    "stream-snapshot": StreamSnapshot,
}
