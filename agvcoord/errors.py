"""Exceptions raised by agvcoord.

The library raises; only the command-line layer prints and chooses exit codes. Every
exception carries its evidence so that the message can say what to fix.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input file.

    Parameters
    ----------
    source
        The file (or ``<stdin>``) the problem was found in.
    location
        Where in the document, e.g. ``segments[3].from``; empty for the whole file.
    message
        What is wrong and, where it helps, how to fix it.
    """

    source: str
    location: str
    message: str

    def __str__(self) -> str:
        where = f"{self.source}: {self.location}" if self.location else self.source
        return f"{where}: {self.message}"


class AgvcoordError(Exception):
    """Root of every error agvcoord raises on purpose."""


class InputError(AgvcoordError):
    """An input file is unreadable or invalid; carries one :class:`Problem` per fault."""

    def __init__(self, problems: list[Problem]) -> None:
        if not problems:
            raise ValueError("InputError needs at least one problem")
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class RoadmapError(InputError):
    """The roadmap (or its sectors file) is invalid."""


class SnapshotError(InputError):
    """The snapshot is invalid for its roadmap."""


class ResultError(InputError):
    """A result file handed to ``verify`` cannot be read as a result."""


class CacheError(AgvcoordError):
    """A cache file is damaged, of another version, or belongs to another roadmap."""


class SolverError(AgvcoordError):
    """The numerical solver failed for a reason other than infeasibility."""
