"""Importers of layouts kept in other tools, each writing agvcoord's native roadmap.

Every importer is a function ``import_<format>(path, **options) -> ImportResult`` that reads
one file and returns the roadmap document (a dict that follows ``schemas/roadmap.schema.json``)
with what it read, what it skipped and any warnings. Bad files raise
:class:`agvcoord.errors.InputError` with one :class:`~agvcoord.errors.Problem` per fault.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class ImportResult:
    """A roadmap document and the account of the import.

    Attributes
    ----------
    roadmap
        ``{"name", "vehicle": {"diameter", "v_min", "v_max"}, "nodes": [{"id", "x", "y"}],
        "segments": [{"id", "from", "to", "via"?, "v_max"?}]}`` in metres and m/s.
    read
        Counts of what was read, e.g. ``{"points": 59, "paths": 75}``.
    skipped
        Counts of what was left out and why, e.g. ``{"paths locked": 2}``.
    warnings
        One sentence each, for people.
    blocks
        The plant's blocks (openTCS), block name -> ids of the segments it holds, in roadmap
        order; a block that holds no segment is left out.
    stations
        Where the plant's locations (openTCS) are reached: ``{"location", "node", "type"}``,
        one per location and point it links to, in file order.
    parking
        Ids of the nodes that are parking positions (openTCS ``PARK_POSITION`` points).
    vehicles
        Names of the plant's vehicles, in file order.
    vehicle_vda5050
        The ``vda5050:*`` properties of the vehicles that have any (openTCS's VDA 5050
        driver: ``manufacturer``, ``serialNumber``, ``version``, ``mapId``,
        ``interfaceName``, ...), by vehicle name, the prefix left out.
    pieces
        The segments split at intersection-area borders, each id -> its pieces' ids (set by
        :func:`agvcoord.io.layout.import_layout`, not by the importers).
    """

    roadmap: dict[str, Any]
    read: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    blocks: dict[str, list[str]] = field(default_factory=dict)
    stations: list[dict[str, str]] = field(default_factory=list)
    parking: list[str] = field(default_factory=list)
    vehicles: list[str] = field(default_factory=list)
    vehicle_vda5050: dict[str, dict[str, str]] = field(default_factory=dict)
    pieces: dict[str, list[str]] = field(default_factory=dict)
