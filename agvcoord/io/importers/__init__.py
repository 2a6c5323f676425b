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
    pieces
        The segments split at intersection-area borders, each id -> its pieces' ids (set by
        :func:`agvcoord.io.layout.import_layout`, not by the importers).
    """

    roadmap: dict[str, Any]
    read: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    pieces: dict[str, list[str]] = field(default_factory=dict)
