"""MovingAI grid maps (the MAPF benchmark's ``.map`` files) as agvcoord roadmaps.

A map is a header (``type octile``, ``height H``, ``width W``, ``map``) and then ``H`` rows of
``W`` characters: ``.``, ``G`` and ``S`` are free, ``@``, ``O``, ``T`` and ``W`` are obstacles
(Sturtevant's format, as used by Stern et al. 2019). Every free cell becomes a node at its
centre, with the first row at the top, so that north is up; every pair of 4-neighbouring free
cells becomes two opposite straight segments. Node ``r12c34`` is the cell in row 12 (counted
from the top, from 0) and column 34; segment ``r12c34>r12c35`` runs from it to its east.
A free cell with no free neighbour would be a node without a segment, so it is skipped and
counted.

:func:`parse_movingai` builds the roadmap from the text; :func:`import_movingai` reads the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import InputError, Problem
from agvcoord.io.disk import read_bytes
from agvcoord.io.importers import ImportResult
from agvcoord.io.importers.options import GIVEN_V_MAX, GIVEN_V_MIN, check_options, check_speeds
from agvcoord.model.roadmap import MIN_SEGMENT_LENGTH

#: Characters of a passable cell and of an obstacle (swamp ``S`` is passable from plain
#: terrain; water ``W`` is not, so on a one-terrain roadmap it is an obstacle).
FREE = ".GS"
OBSTACLES = "@OTW"

DEFAULT_V_MIN = 0.2
DEFAULT_V_MAX = 1.5
#: The default vehicle diameter, as a fraction of the cell size: neighbouring lanes stay apart.
DEFAULT_DIAMETER_PER_CELL = 0.8

#: Largest extent of a map, cells times cell size [m]: beyond it coordinates no longer resolve
#: the micrometres a segment needs (doubles near 1e9 are 1e-7 apart), and rounding them to
#: the nanometre overflows near 1e299.
MAX_EXTENT = 1e9

#: Row faults of one kind reported one by one before the rest are summed up in one problem.
MAX_ROW_PROBLEMS = 10

_HEADER_HELP = "a MovingAI map starts with the lines `type octile`, `height H`, `width W`, `map`"


def import_movingai(
    path: Path,
    cell: float = 1.0,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
) -> ImportResult:
    """Read a MovingAI ``.map`` file as a roadmap of 4-connected cell centres.

    Parameters
    ----------
    path
        The ``.map`` file; its stem names the roadmap.
    cell
        Side of a grid cell [m].
    diameter
        Vehicle disc diameter delta [m]; default ``0.8 * cell``.
    v_min, v_max
        Default speed bounds [m/s]; default 0.2 and 1.5.

    Raises
    ------
    InputError
        When an option is out of range, or the file is unreadable, not text or not a map.
    """
    source = str(path)
    vehicle = _vehicle(source, cell, diameter, v_min, v_max)
    raw = read_bytes(Path(path))
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise InputError(
            [Problem(source, f"line {line}", "not text (not UTF-8); expected a MovingAI map")]
        ) from exc
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise InputError(
            [Problem(source, f"line {line}", "not text (NUL bytes); expected a MovingAI map")]
        )
    return parse_movingai(text, source, Path(path).stem, cell=cell, **vehicle)


def parse_movingai(
    text: str,
    source: str,
    name: str | None = None,
    cell: float = 1.0,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
) -> ImportResult:
    """Build the roadmap of a MovingAI map given as text; see :func:`import_movingai`.

    ``source`` names the text in problems; ``name`` becomes the roadmap's name.
    """
    vehicle = _vehicle(source, cell, diameter, v_min, v_max)
    warnings: list[str] = []
    # Trailing blanks and carriage returns (Windows line ends) are not part of a row.
    lines = [line.rstrip(" \t\r") for line in text.split("\n")]
    height, width, first_row, kind = _header(lines, source)
    _check_extent(source, cell, height, width)
    if kind != "octile":
        warnings.append(
            f"the map's type is {kind!r}, not 'octile'; it is read as a 4-connected grid anyway"
        )
    free = _grid(lines, first_row, height, width, source)

    n_free = int(free.sum())
    if n_free == 0:
        raise InputError(
            [
                Problem(
                    source, "", f"the map has no free cell ({' '.join(FREE)}): nothing to drive on"
                )
            ]
        )
    east = free[:, :-1] & free[:, 1:]  # east[r, c]: cells (r, c) and (r, c + 1) are free
    south = free[:-1, :] & free[1:, :]  # south[r, c]: cells (r, c) and (r + 1, c) are free
    linked = np.zeros_like(free)
    linked[:, :-1] |= east
    linked[:, 1:] |= east
    linked[:-1, :] |= south
    linked[1:, :] |= south
    isolated = n_free - int(linked.sum())
    if not linked.any():
        raise InputError(
            [
                Problem(
                    source,
                    "",
                    f"none of the {n_free} free cells has a free neighbour (north, south, east "
                    "or west), so the map has no segment",
                )
            ]
        )

    delta = vehicle["diameter"]
    if delta >= cell:
        warnings.append(
            f"the vehicle diameter {delta:g} m is not below the cell size {cell:g} m: discs on "
            "neighbouring parallel lanes collide, so every lane conflicts with its neighbours"
        )

    rows, cols = np.nonzero(linked)  # row-major order
    xs = np.round((cols + 0.5) * cell, 9).tolist()
    ys = np.round((height - 1 - rows + 0.5) * cell, 9).tolist()
    node_ids = [f"r{r}c{c}" for r, c in zip(rows.tolist(), cols.tolist(), strict=True)]
    nodes = [{"id": nid, "x": x, "y": y} for nid, x, y in zip(node_ids, xs, ys, strict=True)]

    # Pairs in row-major order of their west or north cell, the east pair before the south one.
    er, ec = np.nonzero(east)
    sr, sc = np.nonzero(south)
    pr = np.concatenate((er, sr))
    pc = np.concatenate((ec, sc))
    pk = np.concatenate((np.zeros(len(er), dtype=np.int64), np.ones(len(sr), dtype=np.int64)))
    order = np.lexsort((pk, pc, pr))
    segments: list[dict[str, Any]] = []
    for r, c, k in zip(pr[order].tolist(), pc[order].tolist(), pk[order].tolist(), strict=True):
        a = f"r{r}c{c}"
        b = f"r{r}c{c + 1}" if k == 0 else f"r{r + 1}c{c}"
        segments.append({"id": f"{a}>{b}", "from": a, "to": b})
        segments.append({"id": f"{b}>{a}", "from": b, "to": a})

    roadmap: dict[str, Any] = {
        "name": name,
        "vehicle": vehicle,
        "nodes": nodes,
        "segments": segments,
    }
    if name is None:
        del roadmap["name"]
    return ImportResult(
        roadmap=roadmap,
        read={
            "height": height,
            "width": width,
            "free cells": n_free,
            "obstacle cells": height * width - n_free,
        },
        skipped={"isolated free cells": isolated} if isolated else {},
        warnings=warnings,
    )


def _vehicle(
    source: str,
    cell: float,
    diameter: float | None,
    v_min: float | None,
    v_max: float | None,
) -> dict[str, float]:
    """The vehicle of the roadmap, defaults filled in; raises for options out of range.

    A grid map gives no speeds and no vehicle, so every default is a fixed number (0.8 cells,
    0.2 and 1.5 m/s), where the other importers take theirs from the file.
    """
    check_options(source, cell=cell, diameter=diameter, v_min=v_min, v_max=v_max)
    delta = DEFAULT_DIAMETER_PER_CELL * cell if diameter is None else diameter
    low, low_from = (DEFAULT_V_MIN, "the default") if v_min is None else (v_min, GIVEN_V_MIN)
    high, high_from = (DEFAULT_V_MAX, "the default") if v_max is None else (v_max, GIVEN_V_MAX)
    check_speeds(source, low, low_from, high, high_from)
    return {"diameter": float(delta), "v_min": float(low), "v_max": float(high)}


def _check_extent(source: str, cell: float, height: int, width: int) -> None:
    """Raise unless every cell centre has a coordinate and a neighbour at least 1e-6 m away."""
    extent = max(height, width) * cell
    if cell >= MIN_SEGMENT_LENGTH and extent <= MAX_EXTENT:
        return
    raise InputError(
        [
            Problem(
                source,
                "",
                f"a cell size of {cell:g} m does not fit a {height} x {width} map: give --cell "
                f"from {MIN_SEGMENT_LENGTH:g} m (the shortest segment) up to "
                f"{MAX_EXTENT / max(height, width):g} m (a map at most {MAX_EXTENT:g} m across)",
            )
        ]
    )


def _header(lines: list[str], source: str) -> tuple[int, int, int, str]:
    """Height, width, index of the first row in ``lines`` and the map type."""
    try:
        map_line = next(i for i, line in enumerate(lines) if line.strip().lower() == "map")
    except StopIteration:
        raise InputError(
            [Problem(source, "line 1", f"no `map` line ends the header; {_HEADER_HELP}")]
        ) from None
    problems: list[Problem] = []
    values: dict[str, tuple[str, int]] = {}
    for i, line in enumerate(lines[:map_line]):
        words = line.split()
        if not words:
            continue
        key = words[0].lower()
        where = f"line {i + 1}"
        if key not in ("type", "height", "width") or len(words) != 2:
            problems.append(
                Problem(source, where, f"not a header line: {line[:40]!r}; {_HEADER_HELP}")
            )
        elif key in values:
            problems.append(
                Problem(source, where, f"`{key}` is given twice (first on line {values[key][1]})")
            )
        else:
            values[key] = (words[1], i + 1)
    for key in ("type", "height", "width"):
        if key not in values and not problems:
            problems.append(
                Problem(
                    source,
                    f"line {map_line + 1}",
                    f"the header has no `{key}` line; {_HEADER_HELP}",
                )
            )
    sizes: dict[str, int] = {}
    for key in ("height", "width"):
        if key not in values:
            continue
        word, number = values[key]
        if word.isascii() and word.isdigit() and int(word) > 0:
            sizes[key] = int(word)
        else:
            problems.append(
                Problem(
                    source, f"line {number}", f"{key} must be a positive integer, not {word[:20]!r}"
                )
            )
    if problems:
        raise InputError(problems)
    return sizes["height"], sizes["width"], map_line + 1, values["type"][0].lower()


def _grid(lines: list[str], first: int, height: int, width: int, source: str) -> np.ndarray:
    """The free cells as an ``(height, width)`` bool array; raises for a malformed grid."""
    rows = lines[first:]
    while rows and not rows[-1].strip():  # the file's final newline, or blank lines after it
        rows.pop()
    problems: list[Problem] = []
    if len(rows) != height:
        if len(rows) < height:
            where = f"line {first + len(rows)}" if rows else f"line {first}"
            message = f"the map has {len(rows)} rows after `map`; the header says height {height}"
        else:
            where = f"line {first + height + 1}"
            message = (
                f"the map has {len(rows)} rows after `map`, more than the header's height {height}"
            )
        problems.append(Problem(source, where, message))
    known = set(FREE + OBSTACLES)
    short = [i for i, row in enumerate(rows) if len(row) != width]
    for i in short[:MAX_ROW_PROBLEMS]:
        problems.append(
            Problem(
                source,
                f"line {first + i + 1}",
                f"the row has {len(rows[i])} characters; the header says width {width}",
            )
        )
    if len(short) > MAX_ROW_PROBLEMS:
        problems.append(
            Problem(
                source,
                "",
                f"... and {len(short) - MAX_ROW_PROBLEMS} more rows not {width} characters long",
            )
        )
    strange = [i for i, row in enumerate(rows) if not known.issuperset(row)]
    for i in strange[:MAX_ROW_PROBLEMS]:
        row = rows[i]
        column = next(k for k, ch in enumerate(row) if ch not in known)
        count = sum(ch not in known for ch in row)
        more = f" ({count} in this row)" if count > 1 else ""
        problems.append(
            Problem(
                source,
                f"line {first + i + 1}",
                f"unknown character {row[column]!r} at column {column + 1}{more}; free cells are "
                f"{' '.join(FREE)} and obstacles {' '.join(OBSTACLES)}",
            )
        )
    if len(strange) > MAX_ROW_PROBLEMS:
        problems.append(
            Problem(
                source,
                "",
                f"... and {len(strange) - MAX_ROW_PROBLEMS} more rows with unknown characters",
            )
        )
    if problems:
        raise InputError(problems)
    codes = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(height, width)
    return np.isin(codes, np.frombuffer(FREE.encode("ascii"), dtype=np.uint8))
