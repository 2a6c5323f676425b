"""Exceptions raised by agvcoord.

The library raises; only the command-line layer prints and chooses exit codes. Every
exception carries its evidence so that the message can say what to fix.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, replace

#: Problems reported for one input; one more line counts the rest. A person cannot act on a
#: million lines, and a stream's error line must stay small whatever the input.
MAX_PROBLEMS = 20

#: Characters of an input value that a message quotes; a longer value is cut, its length said.
MAX_QUOTED = 60

#: Characters of one location or one message shown; longer ones are cut, their length said.
MAX_TEXT = 1000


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


def quote(value: str) -> str:
    """``repr(value)``, cut to :data:`MAX_QUOTED` characters of the value for a long one."""
    if len(value) <= MAX_QUOTED:
        return repr(value)
    return f"{value[:MAX_QUOTED]!r}... ({len(value):,} characters)"


def listing(names: Sequence[str], limit: int = 10) -> str:
    """``'a', 'b' and 3 more``: the first ``limit`` names, quoted, and how many others there are."""
    shown = ", ".join(repr(name) for name in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def shorten(text: str, limit: int = MAX_TEXT) -> str:
    """``text``, or its first ``limit`` characters and how long it was."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text):,} characters in all)"


def bounded(
    problems: Sequence[Problem], more: int = 0, what: str = "problems", at_least: bool = False
) -> list[Problem]:
    """The first :data:`MAX_PROBLEMS` problems, each shortened, and one line counting the rest.

    Parameters
    ----------
    problems
        The problems found, in the order to report them.
    more
        Problems found but not in ``problems`` (counted, never built).
    what
        What the rest are, for the counting line (``"overlapping pairs"``).
    at_least
        Whether ``more`` is a lower bound rather than an exact count.
    """
    rest = max(len(problems) - MAX_PROBLEMS, 0) + more
    # One problem more is no longer than the line that would count it: show it instead.
    shown = list(problems) if more == 0 and rest <= 1 else list(problems[:MAX_PROBLEMS])
    out = [
        replace(p, location=shorten(p.location, MAX_QUOTED), message=shorten(p.message))
        for p in shown
    ]
    if len(shown) < len(problems) or more:
        source = problems[0].source if problems else ""
        count = f"at least {rest:,}" if at_least else f"{rest:,}"
        out.append(Problem(source, "", f"... and {count} more {what}"))
    return out


#: The exit codes of the command line, and of each line of ``stream`` (docs/format.md): 0
#: success, 1 bad input or another error the tool understands (2 is the usage error of the
#: command-line framework), 3 an infeasible snapshot, 130 interrupted.
EXIT_OK, EXIT_ERROR, EXIT_INFEASIBLE, EXIT_INTERRUPTED = 0, 1, 3, 130


def internal_error(exc: BaseException, evidence: str, where: str = "") -> str:
    """The message of an exception agvcoord did not raise on purpose: a bug, never the user's.

    With ``AGVCOORD_DEBUG`` set the traceback goes to stderr first.

    Parameters
    ----------
    evidence
        What to attach to the bug report (``"the input files"``).
    where
        Where the traceback would go, appended to the hint (``" on stderr"``).
    """
    if os.environ.get("AGVCOORD_DEBUG"):
        traceback.print_exc()
    return (
        f"internal error ({type(exc).__name__}: {exc}); this is a bug in agvcoord, please "
        f"report it with {evidence} (set AGVCOORD_DEBUG=1 for a traceback{where})"
    )
