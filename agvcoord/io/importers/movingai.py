"""MovingAI grid maps (the MAPF benchmark's ``.map`` files) as agvcoord roadmaps.

A map is a header (``type octile``, ``height H``, ``width W``, ``map``) and then ``H`` rows of
``W`` characters: ``.``, ``G`` and ``S`` are free, ``@``, ``O``, ``T`` and ``W`` are obstacles
(Sturtevant's format, as used by Stern et al. 2019). Every free cell becomes a node at its
centre, with the first row at the top, so that north is up; every pair of 4-neighbouring free
cells becomes two opposite straight segments (a link), except across aisles (below). Node
``r12c34`` is the cell in row 12 (counted from the top, from 0) and column 34; segment
``r12c34>r12c35`` runs from it to its east.
A free cell with no free neighbour would be a node without a segment, so it is skipped and
counted.

Aisles become lanes. In a corridor at most ``aisle_width`` cells wide (default 2) the cells
are parallel lanes along the corridor, joined only where corridors cross: the link between two
neighbouring free cells is left out when it runs *across* such a corridor, that is when the
run of free cells through both cells in the link's direction (the row run of an east-west
link, the column run of a north-south one) is at most ``aisle_width`` long while at both
cells the run in the other direction is longer. Without this a two-cell aisle is a ladder
with a rung at every cell: every node a junction, every segment in conflict with the lane
beside it, and the intersection areas of a whole warehouse merge into one. Open areas (both
runs long) and crossings keep every link; ``aisle_width=1`` keeps every link (a one-cell
corridor has no link across it). The link left out keeps both its cells linked (each has the
long run along the corridor), and where leaving links out would split cells that were
connected (a closed box two cells wide), the first of them in row-major order that rejoins
the parts is kept. The links left out are counted as ``"links across aisles"`` (each a pair of
opposite segments).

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

#: Widest corridor [cells] whose cells become parallel lanes, by default.
DEFAULT_AISLE_WIDTH = 2

#: Row faults of one kind reported one by one before the rest are summed up in one problem.
MAX_ROW_PROBLEMS = 10

_HEADER_HELP = "a MovingAI map starts with the lines `type octile`, `height H`, `width W`, `map`"


def import_movingai(
    path: Path,
    cell: float = 1.0,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
    aisle_width: int = DEFAULT_AISLE_WIDTH,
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
    aisle_width
        Widest corridor [cells] whose cells become parallel lanes, with no link across the
        corridor (see the module's docstring); 1 keeps every link.

    Raises
    ------
    InputError
        When an option is out of range, or the file is unreadable, not text or not a map.
    """
    source = str(path)
    vehicle = _vehicle(source, cell, diameter, v_min, v_max)
    _check_aisle_width(source, aisle_width)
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
    return parse_movingai(
        text, source, Path(path).stem, cell=cell, aisle_width=aisle_width, **vehicle
    )


def parse_movingai(
    text: str,
    source: str,
    name: str | None = None,
    cell: float = 1.0,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
    aisle_width: int = DEFAULT_AISLE_WIDTH,
) -> ImportResult:
    """Build the roadmap of a MovingAI map given as text; see :func:`import_movingai`.

    ``source`` names the text in problems; ``name`` becomes the roadmap's name.
    """
    vehicle = _vehicle(source, cell, diameter, v_min, v_max)
    _check_aisle_width(source, aisle_width)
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
    across = 0
    if aisle_width > 1:
        east, south, across = _lanes(free, east, south, aisle_width)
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
            "rows": height,
            "columns": width,
            "free cells": n_free,
            "obstacle cells": height * width - n_free,
        },
        skipped={
            what: n
            for what, n in (("isolated free cells", isolated), ("links across aisles", across))
            if n
        },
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


def _check_aisle_width(source: str, aisle_width: int) -> None:
    """Raise unless ``aisle_width`` is a whole number of cells, at least 1."""
    if isinstance(aisle_width, int) and not isinstance(aisle_width, bool) and aisle_width >= 1:
        return
    raise InputError(
        [
            Problem(
                source,
                "",
                f"the aisle width must be a whole number of cells, at least 1 (1 keeps every "
                f"link), not {aisle_width!r}",
            )
        ]
    )


def _runs(free: np.ndarray) -> np.ndarray:
    """Length of the run of free cells along each row through every cell (0 at obstacles)."""
    starts = free.copy()
    starts[:, 1:] &= ~free[:, :-1]
    run = np.cumsum(starts.ravel()).reshape(free.shape)  # run r's cells are numbered r
    lengths = np.bincount(run[free], minlength=int(run[-1, -1]) + 1)
    return np.where(free, lengths[run], 0)


def _lanes(
    free: np.ndarray, east: np.ndarray, south: np.ndarray, aisle_width: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """``east`` and ``south`` without the links across corridors at most ``aisle_width`` wide.

    Returns the links kept and how many were left out. A link is left out when its own run
    (row run for ``east``, column run for ``south``) is at most ``aisle_width`` long and the
    other run is longer at both its cells; links that rejoin cells the rest leaves apart are
    then put back, the first in row-major order for each pair of parts.
    """
    rows = _runs(free)
    cols = _runs(free.T).T
    cut_east = east & (rows[:, :-1] <= aisle_width)
    cut_east &= (cols[:, :-1] > aisle_width) & (cols[:, 1:] > aisle_width)
    cut_south = south & (cols[:-1, :] <= aisle_width)
    cut_south &= (rows[:-1, :] > aisle_width) & (rows[1:, :] > aisle_width)
    if not (cut_east.any() or cut_south.any()):
        return east, south, 0
    kept_east, kept_south = east & ~cut_east, south & ~cut_south
    _rejoin(free.shape, kept_east, kept_south, cut_east, cut_south)
    across = int(east.sum() - kept_east.sum() + south.sum() - kept_south.sum())
    return kept_east, kept_south, across


def _rejoin(
    shape: tuple[int, int],
    east: np.ndarray,
    south: np.ndarray,
    cut_east: np.ndarray,
    cut_south: np.ndarray,
) -> None:
    """Put back into ``east`` and ``south`` (in place) the cut links that parts need to meet.

    The parts are the connected components of the cells under the links kept; the links put
    back are a minimum spanning forest of the parts joined by cut links, weighted by their
    row-major rank (so for each pair of parts the first link between them, and none where the
    cut left every part whole).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

    height, width = shape
    cells = height * width
    index = np.arange(cells).reshape(shape)
    a = np.concatenate((index[:, :-1][east], index[:-1, :][south]))
    b = np.concatenate((index[:, 1:][east], index[1:, :][south]))
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(cells, cells))
    _, part = connected_components(graph, directed=False)
    # Cut links in row-major order of their west or north cell, east before south.
    ca = np.concatenate((index[:, :-1][cut_east], index[:-1, :][cut_south]))
    kind = np.concatenate((np.zeros(int(cut_east.sum()), int), np.ones(int(cut_south.sum()), int)))
    order = np.lexsort((kind, ca))
    ca, kind = ca[order], kind[order]
    cb = ca + np.where(kind == 0, 1, width)
    pa, pb = part[ca], part[cb]
    between = np.nonzero(pa != pb)[0]
    if len(between) == 0:
        return
    lo, hi = np.minimum(pa[between], pb[between]), np.maximum(pa[between], pb[between])
    # The first cut link of each pair of parts (duplicates would add up in a sparse matrix).
    pairs = np.unique(np.stack((lo, hi), axis=1), axis=0, return_index=True)[1]
    first = between[pairs]
    n_parts = int(part.max()) + 1
    forest = minimum_spanning_tree(
        coo_matrix(
            (first + 1.0, (np.minimum(pa[first], pb[first]), np.maximum(pa[first], pb[first]))),
            shape=(n_parts, n_parts),
        )
    ).tocoo()
    back = np.rint(forest.data).astype(np.int64) - 1
    for link in back.tolist():
        r, c = divmod(int(ca[link]), width)
        if kind[link] == 0:
            east[r, c] = True
        else:
            south[r, c] = True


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
