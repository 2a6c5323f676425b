"""Solving a stream of snapshots: one JSON line in, one result line out, in order.

An integration job that solves many snapshots of one roadmap pays for reading the roadmap and
its cache once, not per snapshot as ``agvcoord solve`` does. Each input line is a snapshot
(docs/format.md section 3) as one JSON object; each output line is its result (section 4) with
these fields more:

- ``line``: the input line it answers (1-based; blank lines are skipped but counted);
- ``id``: the line's ``id``, when it has one (any JSON string of up to 256 characters, or
  number): an envelope field of the stream for correlation, not part of the snapshot;
- ``exit_code``: what ``agvcoord solve`` would have exited with for this snapshot alone: 0 a
  schedule, 1 bad input or another error, 3 infeasible;
- ``sector``: the snapshot's sector, when it names one.

A line may leave ``roadmap`` out: it means the served roadmap. When it names one, that must be
the served file (compared by resolved path, a relative one taken from the current directory as
for ``agvcoord solve -``): a snapshot of another site's ``roadmap.yaml`` is an error, not
solved on this map.

A line that cannot be solved (not JSON, not a snapshot, an unknown segment, a solver failure)
gives an error result ``{"line": n, "status": "error", "exit_code": 1, "errors": [...]}`` with
one ``{"source", "location", "message"}`` per problem (at most
:data:`~agvcoord.errors.MAX_PROBLEMS`, then one that counts the rest; long values cut), and
the stream goes on.
"""

from __future__ import annotations

import gc
import json
import os
import time
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from agvcoord.errors import (
    EXIT_ERROR,
    EXIT_INFEASIBLE,
    EXIT_OK,
    AgvcoordError,
    CacheError,
    InputError,
    Problem,
    SnapshotError,
    bounded,
    internal_error,
    quote,
)
from agvcoord.geometry.precompute import Precomputed
from agvcoord.io.text import parse_text
from agvcoord.model.document import Document
from agvcoord.model.result import result_json
from agvcoord.model.roadmap import Roadmap
from agvcoord.model.snapshot import build_snapshot, parse_stream_snapshot, readable_line_id
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.options import SolveOptions


@dataclass
class StreamStats:
    """What a stream did: results by status and the time spent solving."""

    lines: int = 0
    statuses: Counter[str] = field(default_factory=Counter)
    seconds: float = 0.0

    @property
    def results(self) -> int:
        return sum(self.statuses.values())

    def summary(self) -> str:
        parts = ", ".join(f"{n} {s}" for s, n in sorted(self.statuses.items()))
        rate = self.results / self.seconds if self.seconds > 0 else 0.0
        return (
            f"stream: {self.results} result(s) ({parts or 'none'}) in {self.seconds:.3f} s, "
            f"{rate:.1f} results/s"
        )


@dataclass(frozen=True)
class Served:
    """The roadmap a stream serves and everything derived from it once."""

    roadmap: Roadmap
    roadmap_path: Path
    pre: Precomputed
    sector_ids: frozenset[str] = frozenset()
    resolved: Path | None = None  # roadmap_path, absolute and without symbolic links
    #: The names lines gave that are the served file: resolved once, not on every line.
    named: set[str] = field(default_factory=set, compare=False)

    @classmethod
    def of(cls, roadmap: Roadmap, roadmap_path: Path, pre: Precomputed) -> Served:
        pre.css  # noqa: B018 -- build the collision sets now, not inside the first solve
        sector_ids = frozenset(s.id for s in pre.sectors)
        return cls(roadmap, roadmap_path, pre, sector_ids, roadmap_path.resolve())

    def is_named_by(self, named: str) -> bool:
        """Whether the path ``named`` (relative to the current directory) is the served file.

        A name found to be the served file is remembered for the rest of the stream: the
        lines of one stream name the same file, and resolving it is system calls.
        """
        if named in self.named:
            return True
        if self._names(named):
            self.named.add(named)
            return True
        return False

    def _names(self, named: str) -> bool:
        try:
            path = Path(named)
            if path.resolve() == (self.resolved or self.roadmap_path.resolve()):
                return True
            return path.is_file() and os.path.samefile(path, self.roadmap_path)
        except (OSError, ValueError):  # too long, a NUL byte, unreadable: not the served file
            return False


def solve_line(text: str, number: int, served: Served, options: SolveOptions) -> tuple[str, str]:
    """The result line (compact JSON, without the newline) for one input line, and its
    status; never raises for bad input."""
    source = f"<stdin>:{number}"
    ident = None
    try:
        doc = parse_text(text, source, fmt="json")
        if not isinstance(doc.data, dict):
            raise SnapshotError(
                [Problem(source, "", "expected a snapshot, a JSON object on one line")]
            )
        ident = readable_line_id(doc.data)
        spec = parse_stream_snapshot(doc)
        _check_roadmap(spec.roadmap, doc, served)
        snapshot = build_snapshot(spec, doc, served.roadmap, served.sector_ids)
        result = solve_snapshot(snapshot, served.pre.css, options)
    except InputError as exc:
        return _error(number, ident, exc.problems)
    except AgvcoordError as exc:
        return _error(number, ident, [Problem(source, "", str(exc))])
    except Exception as exc:  # a bug must not take the rest of the stream down with it
        message = internal_error(exc, "this line and the roadmap", " on stderr")
        return _error(number, ident, [Problem(source, "", message)])
    code = EXIT_INFEASIBLE if result.status == "infeasible" else EXIT_OK
    head: dict[str, Any] = {"line": number}
    if ident is not None:
        head["id"] = ident
    head["exit_code"] = code
    if snapshot.sector is not None:
        head["sector"] = snapshot.sector
    # the head's fields, then the result's: its JSON object without the opening brace
    return _dumps(head)[:-1] + "," + result_json(result)[1:], result.status


def _dumps(data: dict[str, Any]) -> str:
    return json.dumps(data, separators=(",", ":"), allow_nan=False)


def _check_roadmap(named: str | None, doc: Document, served: Served) -> None:
    """A line may leave its roadmap out; when it names one, it must name the served file."""
    if named is None or served.is_named_by(named):
        return
    raise SnapshotError(
        [
            doc.problem(
                ("roadmap",),
                f"the snapshot is for roadmap {quote(named)}, but this stream serves "
                f"{str(served.resolved or served.roadmap_path)!r}; a line's roadmap is "
                f"taken relative to the current directory ({os.getcwd()!r}): leave "
                "`roadmap` out to mean the served one, or start one stream per roadmap",
            )
        ]
    )


def _error(
    number: int, ident: str | int | float | None, problems: list[Problem]
) -> tuple[str, str]:
    head: dict[str, Any] = {"line": number}
    if ident is not None:
        head["id"] = ident
    line = {
        **head,
        "status": "error",
        "exit_code": EXIT_ERROR,
        "errors": [
            {"source": p.source, "location": p.location, "message": p.message}
            for p in bounded(problems)
        ],
    }
    return _dumps(line), "error"


def numbered(lines: Iterable[str]) -> Iterator[tuple[int, str]]:
    """Non-blank lines with their 1-based numbers."""
    for number, text in enumerate(lines, start=1):
        if text.strip():
            yield number, text


def warm_up(options: SolveOptions) -> None:
    """Import now what solving imports on first use, so the first lines do not pay for it.

    A one-off ``solve`` defers these imports to where they are needed; a stream needs them
    for some line sooner or later, and a pipeline should see the same latency on every line.
    The method's own modules come from the registry (:func:`agvcoord.methods.preload`).
    """
    import importlib

    from agvcoord.methods import preload

    modules = [
        *preload(options.method),
        "scipy.sparse.csgraph",  # cycles of orders the chain passes do not settle
        "qpsolvers",  # and its backends: clarabel, the smoothing program's default
    ]
    if options.zone_model == "geometry":
        # its conflicts, and the exact-times program where the two bounds do not meet
        modules += ["agvcoord.solve.conflicts", "scipy.optimize"]
    if options.diagnose:
        modules += ["agvcoord.solve.diagnosis", "scipy.optimize"]
    for name in modules:
        importlib.import_module(name)
    # What is loaded now (modules, the roadmap, its collision sets) lives as long as the
    # stream: keep the collector from walking it again and again while lines are solved.
    gc.collect()
    gc.freeze()


def run_stream(
    lines: Iterable[str], out: TextIO, served: Served, options: SolveOptions
) -> StreamStats:
    """Solve every non-blank line of ``lines`` and write one result line each to ``out``.

    Each line is written and flushed before the next is read, so a reader on the other end
    of a pipe gets every result as soon as it is ready.
    """
    stats = StreamStats()
    for number, text in numbered(lines):
        started = time.perf_counter()
        line, status = solve_line(text, number, served, options)
        out.write(line + "\n")
        out.flush()
        stats.seconds += time.perf_counter() - started
        stats.lines = number
        stats.statuses[status] += 1
    return stats


def open_served(cache: Path, roadmap: Path | None = None) -> Served:
    """The roadmap and precomputation a stream serves, from a cache file.

    Without ``roadmap``, the roadmap the cache was computed for is looked up by the name the
    cache records: beside the cache (where ``precompute`` puts it by default), then as given
    (relative to the current directory).

    Raises
    ------
    CacheError
        When the cache is missing, damaged or stale, or names no roadmap that exists.
    InputError
        When the roadmap is invalid.
    """
    from agvcoord.io.cache import cache_from_data, parse_cache
    from agvcoord.io.files import read_cache_text, read_roadmap

    data = parse_cache(read_cache_text(cache), str(cache))
    if roadmap is None:
        roadmap = _recorded_roadmap(data, cache)
    rm = read_roadmap(roadmap)
    return Served.of(rm, roadmap, cache_from_data(data, rm, str(cache)))


def _recorded_roadmap(data: dict[str, Any], cache: Path) -> Path:
    named = data.get("roadmap")
    if not isinstance(named, str) or not named:
        raise CacheError(
            f"{cache}: the cache records no roadmap file; give it with --roadmap ROADMAP"
        )
    recorded = Path(named)
    beside = cache.parent / recorded.name
    candidates = [recorded, beside] if recorded.is_absolute() else [beside, recorded]
    for path in candidates:
        if path.is_file():
            return path
    raise CacheError(
        f"{cache}: the roadmap it was computed for, {named!r}, is neither beside the cache nor "
        "at that path; give it with --roadmap ROADMAP"
    )
