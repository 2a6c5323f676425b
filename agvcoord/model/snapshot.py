"""The snapshot: the AGVs of one sector at time 0 (docs/format.md section 3).

:func:`build_snapshot` checks a parsed snapshot against its roadmap and returns the
:class:`Snapshot` the solver uses: for each AGV its path, the distance ``d`` still to travel on
each path segment (the first one shortened by ``offset``) and the effective speed bounds.
"""

from __future__ import annotations

import difflib
from collections.abc import Collection, Iterable, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from agvcoord.errors import (
    MAX_PROBLEMS,
    AgvcoordError,
    Problem,
    SnapshotError,
    bounded,
    listing,
    quote,
    shorten,
)
from agvcoord.model.document import Document, validate
from agvcoord.model.result import MAX_LINE_ID, LineId, Result
from agvcoord.model.roadmap import MAX_SPEED, MIN_SPEED, Id, Roadmap

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class VehicleState(BaseModel):
    model_config = _STRICT
    id: Id
    path: list[Id] = Field(min_length=1, description="Consecutive segment ids still to travel.")
    offset: float = Field(
        default=0.0,
        ge=0,
        description="Distance already travelled on the first segment [m], in [0, its length).",
    )
    v_min: float | None = Field(
        default=None, ge=MIN_SPEED, le=MAX_SPEED, description="Lower speed bound [m/s]."
    )
    v_max: float | None = Field(
        default=None, ge=MIN_SPEED, le=MAX_SPEED, description="Upper speed bound [m/s]."
    )


class SnapshotFile(BaseModel):
    """Snapshot file (docs/format.md section 3)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, title="Snapshot")
    roadmap: str = Field(min_length=1, description="Roadmap file, relative to the snapshot file.")
    sector: str | None = Field(default=None, min_length=1)
    vehicles: list[VehicleState] = Field(min_length=1)


class StreamSnapshot(SnapshotFile):
    """Input line of ``agvcoord stream``: a snapshot that may omit its roadmap and carry an id."""

    model_config = ConfigDict(
        extra="forbid", strict=True, allow_inf_nan=False, title="StreamSnapshot"
    )
    id: LineId | None = Field(
        default=None,
        description=(
            f"Any string (at most {MAX_LINE_ID} characters) or number; the result line repeats it."
        ),
    )
    roadmap: str | None = Field(  # type: ignore[assignment]  # optional here, unlike in a file
        default=None,
        min_length=1,
        description=(
            "The roadmap file, relative to the current directory of `stream`; it must be the "
            "file the stream serves. Omitted: the served roadmap."
        ),
    )


@dataclass(frozen=True)
class Vehicle:
    """One AGV of a snapshot.

    Attributes
    ----------
    d
        Distance still to travel on each path segment [m] (paper eq. 7).
    v_min, v_max
        Effective speed bounds on each path segment [m/s].
    """

    id: str
    path: tuple[str, ...]
    offset: float
    d: np.ndarray
    v_min: np.ndarray
    v_max: np.ndarray


@dataclass(frozen=True)
class Snapshot:
    roadmap: Roadmap
    sector: str | None
    vehicles: tuple[Vehicle, ...]
    source: str = "<snapshot>"


def parse_snapshot(doc: Document) -> SnapshotFile:
    return validate(SnapshotFile, doc, SnapshotError)


def parse_stream_snapshot(doc: Document) -> StreamSnapshot:
    return validate(StreamSnapshot, doc, SnapshotError)


_LINE_ID: TypeAdapter[str | int | float] = TypeAdapter(LineId)


def readable_line_id(data: Any) -> str | int | float | None:
    """The ``id`` of a stream line's data, when it has a valid one, else None.

    An error line repeats the id whenever it can be read, whatever else is wrong with the line.
    """
    if not isinstance(data, dict) or data.get("id") is None:
        return None
    try:
        return _LINE_ID.validate_python(data["id"])
    except ValidationError:
        return None


def build_snapshot(
    spec: SnapshotFile, doc: Document, roadmap: Roadmap, sector_ids: AbstractSet[str] | None = None
) -> Snapshot:
    """Check a parsed snapshot against its roadmap; raise :class:`SnapshotError`.

    The error carries at most :data:`~agvcoord.errors.MAX_PROBLEMS` problems and a line that
    counts the rest, so that a snapshot of thousands of AGVs piled on one spot costs neither
    quadratic memory nor millions of lines.
    """
    problems: list[Problem] = []
    if spec.sector is not None and sector_ids is not None and spec.sector not in sector_ids:
        problems.append(
            doc.problem(
                ("sector",),
                (
                    f"unknown sector {quote(spec.sector)}"
                    f"{Suggestions(sector_ids).of(spec.sector)}; "
                    f"the roadmap has {listing(sorted(sector_ids), 8) if sector_ids else 'no sectors'}"
                ),
            )
        )
    seen: set[str] = set()
    vehicles: list[Vehicle] = []
    suggestions = Suggestions(roadmap.segments)
    for i, veh in enumerate(spec.vehicles):
        loc = ("vehicles", i)
        name = quote(veh.id)
        if veh.id in seen:
            problems.append(doc.problem((*loc, "id"), f"duplicate vehicle id {name}"))
        seen.add(veh.id)
        before = len(problems)
        path, offset = as_pieces(roadmap, veh.path, veh.offset)
        if path is not veh.path:
            veh = veh.model_copy(update={"path": path, "offset": offset})
        for k, sid in enumerate(veh.path):
            if sid not in roadmap.segments:
                problems.append(
                    doc.problem(
                        (*loc, "path", k),
                        f"vehicle {name}: unknown segment {quote(sid)}{suggestions.of(sid)}",
                    )
                )
        if len(problems) > before:
            continue
        segs = [roadmap.segments[sid] for sid in veh.path]
        for k in range(1, len(segs)):
            if segs[k - 1].end != segs[k].start:
                problems.append(
                    doc.problem(
                        (*loc, "path", k),
                        (
                            f"vehicle {name}: segment {quote(segs[k].id)} starts at node "
                            f"{quote(segs[k].start)} but the previous segment "
                            f"{quote(segs[k - 1].id)} ends at {quote(segs[k - 1].end)}; "
                            "a path must be a chain of connected segments"
                        ),
                    )
                )
        if veh.offset >= segs[0].length:
            problems.append(
                doc.problem(
                    (*loc, "offset"),
                    (
                        f"vehicle {name}: offset {veh.offset} is outside the first segment "
                        f"{quote(segs[0].id)}, whose length is {segs[0].length:.6g}; "
                        "it must be in [0, length)"
                    ),
                )
            )
        v_min = veh.v_min if veh.v_min is not None else roadmap.v_min
        v_hi_default = veh.v_max if veh.v_max is not None else roadmap.v_max
        # Say where a bound comes from: a default taken from the roadmap is not in this file.
        lo_name = "v_min" if veh.v_min is not None else "the roadmap's vehicle.v_min"
        if v_min >= v_hi_default:
            hi_name = "v_max" if veh.v_max is not None else "the roadmap's vehicle.v_max"
            problems.append(
                doc.problem(
                    (*loc, "v_min" if veh.v_min is not None else "v_max"),
                    (f"vehicle {name}: {lo_name} {v_min} must be below {hi_name} {v_hi_default}"),
                )
            )
        lo_owner = "the vehicle's v_min" if veh.v_min is not None else lo_name
        highs = []
        for k, seg in enumerate(segs):
            hi = min(v_hi_default, seg.v_max) if seg.v_max is not None else v_hi_default
            # Only the segment's own limit is reported here; a vehicle v_max below v_min
            # was reported above, once, rather than again for every segment.
            if seg.v_max is not None and seg.v_max < v_min:
                problems.append(
                    doc.problem(
                        (*loc, "path", k),
                        (
                            f"vehicle {name}: segment {quote(seg.id)} allows at most "
                            f"{seg.v_max} m/s (its v_max), below {lo_owner} {v_min}; "
                            "lower the vehicle's v_min or raise the segment's v_max"
                        ),
                    )
                )
            highs.append(hi)
        if len(problems) > before:
            continue
        d = np.array([seg.length for seg in segs], dtype=float)
        d[0] -= veh.offset
        vehicles.append(
            Vehicle(
                id=veh.id,
                path=tuple(veh.path),
                offset=veh.offset,
                d=d,
                v_min=np.full(len(segs), v_min),
                v_max=np.array(highs, dtype=float),
            )
        )
    index = {v.id: i for i, v in enumerate(spec.vehicles)}
    found = _overlaps(roadmap, vehicles, max(MAX_PROBLEMS - len(problems), 0))
    for a, b, gap in found.pairs:
        va, vb = vehicles[a].id, vehicles[b].id
        problems.append(
            doc.problem(
                ("vehicles", index[vb]),
                f"vehicles {quote(va)} and {quote(vb)} overlap at time 0: their centres are "
                f"{gap:.3g} m apart, less than the diameter delta = {roadmap.delta:g} m; "
                "no schedule can separate AGVs that already touch",
            )
        )
    if problems or found.total:
        unlisted = found.total - len(found.pairs)
        # The rest are all overlapping pairs unless other problems filled the list already.
        what = "overlapping pairs" if len(problems) <= MAX_PROBLEMS else "problems"
        raise SnapshotError(
            bounded(problems, more=unlisted, what=what, at_least=not found.exact)
            if unlisted
            else bounded(problems)
        )
    return Snapshot(roadmap, spec.sector, tuple(vehicles), doc.source)


def as_pieces(roadmap: Roadmap, path: list[str], offset: float) -> tuple[list[str], float]:
    """``path`` with every segment the roadmap split replaced by its pieces, and ``offset``
    moved onto the piece it falls on; ``path`` itself when nothing in it was split."""
    if not roadmap.pieces or not any(sid in roadmap.pieces for sid in path):
        return path, offset
    out: list[str] = []
    for k, sid in enumerate(path):
        pieces = roadmap.pieces.get(sid)
        if pieces is None:
            out.append(sid)
            continue
        if k == 0:
            kept, offset = _piece_at(roadmap, pieces, offset)
            out += kept
        else:
            out += pieces
    return out, offset


#: An offset this close to a cut between two pieces [m] is on the cut: it belongs to the
#: next piece (the cuts are written to the micrometre).
CUT_TOL = 1e-6


def _piece_at(roadmap: Roadmap, pieces: Sequence[str], offset: float) -> tuple[list[str], float]:
    """The pieces from the one that ``offset`` (metres along the split segment) falls on, and
    the offset along that piece.

    The pieces' ``part_of`` spans say where the cuts are on the segment; a point on a cut
    belongs to the next piece. Along a piece, the offset is taken in proportion to its span,
    so that it stays inside the piece whose written coordinates made its length differ from
    its span by rounding.
    """

    def span(sid: str) -> tuple[float, float]:
        part = roadmap.segments[sid].part_of
        assert part is not None  # a split segment's pieces are each part_of it
        return part[1], part[2]

    kept = list(pieces)
    while len(kept) > 1 and offset >= span(kept[0])[1] - CUT_TOL:
        kept.pop(0)
    lo, hi = span(kept[0])
    along = min(max(offset - lo, 0.0), hi - lo)
    return kept, along / (hi - lo) * roadmap.segments[kept[0]].length if hi > lo else 0.0


@dataclass(frozen=True)
class Overlaps:
    """What :func:`_overlaps` found.

    Attributes
    ----------
    pairs
        The first overlapping pairs ``(a, b, gap [m])``, ``a < b``, in the order of ``a`` then
        ``b``; at most the limit asked for.
    total
        How many pairs overlap in all (a lower bound when ``exact`` is false).
    exact
        Whether ``total`` is exact.
    """

    pairs: list[tuple[int, int, float]]
    total: int
    exact: bool = True


#: Up to this many vehicles, every pair is compared at once (an n x n array); beyond, a k-d tree.
_DIRECT_PAIRS = 256


def _overlaps(roadmap: Roadmap, vehicles: list[Vehicle], limit: int) -> Overlaps:
    """The pairs of vehicles whose centres start closer than delta: the first ``limit``, and a count.

    Every pair whose centres are less than delta apart (``hypot`` of the difference, the test
    the solver's verification makes) is found and counted; only the first ``limit`` are built.
    Time and memory grow as n log n with the number n of vehicles, plus n times ``limit``.
    """
    if len(vehicles) < 2:
        return Overlaps([], 0)
    starts = np.array([roadmap.segments[v.path[0]].point_at(v.offset) for v in vehicles])
    delta = roadmap.delta
    if len(vehicles) <= _DIRECT_PAIRS:
        diff = starts[:, None, :] - starts[None, :, :]
        gaps = np.hypot(diff[..., 0], diff[..., 1])
        close = np.triu(gaps < delta, k=1)
        a_s, b_s = np.nonzero(close)
        pairs = [
            (int(a), int(b), float(gaps[a, b]))
            for a, b in zip(a_s[:limit], b_s[:limit], strict=True)
        ]
        return Overlaps(pairs, int(a_s.size))
    return _overlaps_tree(starts, delta, limit)


def _overlaps_tree(starts: np.ndarray, delta: float, limit: int) -> Overlaps:
    from scipy.spatial import cKDTree

    n = len(starts)
    # The tree compares squared distances, rounded unlike hypot: ask it with a radius a hair
    # wider (a superset) and a hair narrower (a subset), and decide each pair by hypot.
    wide, narrow = delta * (1 + 1e-9), delta * (1 - 1e-9)
    # AGVs on the very same spot are counted by multiplicity: a k-d tree cannot split a pile
    # of equal points, and comparing them pair by pair would be quadratic again.
    spots, where, weight = np.unique(starts, axis=0, return_inverse=True, return_counts=True)
    where = where.reshape(-1)
    tree = cKDTree(spots)
    w = weight.astype(float)
    ordered = tree.count_neighbors(tree, np.array([narrow, wide]), weights=(w, w))
    within_narrow, within_wide = ((np.rint(ordered).astype(np.int64) - n) // 2).tolist()
    if within_wide == 0:
        return Overlaps([], 0)
    # The candidates, in vehicle order: on a shared spot, or with another spot within reach.
    nearest, _ = tree.query(spots, k=2, distance_upper_bound=wide)
    reachable = (weight > 1) | np.isfinite(nearest[:, 1])
    members = np.argsort(where, kind="stable")  # vehicles grouped by spot, in vehicle order
    bounds = np.concatenate([[0], np.cumsum(weight)])
    pairs: list[tuple[int, int, float]] = []
    for a in np.flatnonzero(reachable[where]):
        near_spots = tree.query_ball_point(spots[where[a]], wide)
        near = np.concatenate([members[bounds[s] : bounds[s + 1]] for s in near_spots])
        near = np.sort(near[near > a])
        gaps = np.hypot(starts[near, 0] - starts[a, 0], starts[near, 1] - starts[a, 1])
        pairs.extend(
            (int(a), int(b), float(g)) for b, g in zip(near, gaps, strict=True) if g < delta
        )
        if len(pairs) > limit:
            break
    else:
        return Overlaps(pairs, len(pairs))
    if within_narrow == within_wide:
        return Overlaps(pairs[:limit], within_narrow)
    # Some pair is within a hair of delta: decide every pair of distinct spots by hypot, when
    # there are few enough to list; else the count is a lower bound.
    spot_pairs = (int(tree.count_neighbors(tree, wide)) - len(spots)) // 2
    if spot_pairs > _LISTED_SPOT_PAIRS:
        return Overlaps(pairs[:limit], max(within_narrow, len(pairs)), exact=False)
    ij = tree.query_pairs(wide, output_type="ndarray")
    diff = spots[ij[:, 0]] - spots[ij[:, 1]]
    close = ij[np.hypot(diff[:, 0], diff[:, 1]) < delta]
    piled = weight * (weight - 1) // 2
    total = int(piled.sum()) + int((weight[close[:, 0]] * weight[close[:, 1]]).sum())
    return Overlaps(pairs[:limit], total)


#: Pairs of distinct spots within reach that are listed to count overlaps exactly [pairs].
_LISTED_SPOT_PAIRS = 1_000_000


class Suggestions:
    """'did you mean' for unknown ids, within a budget of id comparisons per snapshot.

    ``difflib`` compares the unknown id with every known one, about 15 microseconds each for
    ids that look alike: a 135,000-segment grid would cost 2 seconds per unknown id, so past
    the budget (about 0.3 s) the message goes without.
    """

    BUDGET = 20_000
    LONGEST = 200  # an id longer than this is no typo of a roadmap's id

    def __init__(self, known: Collection[str]) -> None:
        self.known = known
        self.left = self.BUDGET

    def of(self, name: str) -> str:
        if len(self.known) > self.left or len(name) > self.LONGEST:
            return ""
        self.left -= len(self.known)
        return _did_you_mean(name, self.known)


def _did_you_mean(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {quote(close[0])}?)" if close else ""


def check_answers(snapshot: Snapshot, result: Result) -> None:
    """Raise unless ``result`` can be the answer to ``snapshot``: the same AGVs on the same paths.

    An infeasible result need not schedule every AGV. Not a verification (see
    :func:`agvcoord.solve.verification.verify_result`): only whether the two files belong together.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        Naming the AGVs or the path that differ.
    """
    paths = {v.id: list(v.path) for v in snapshot.vehicles}
    timed = {s.id: [seg.id for seg in s.segments] for s in result.vehicles}
    unknown = [a for a in timed if a not in paths]
    missing = [a for a in paths if a not in timed] if result.status != "infeasible" else []
    wrong = [a for a in timed if a in paths and timed[a] != paths[a]]
    if unknown:
        message = (
            f"the result schedules {listing(unknown)}, which the snapshot does not have "
            f"(it has {listing(list(paths))})"
        )
    elif missing:
        message = f"the result has no schedule for the snapshot's {listing(missing)}"
    elif wrong:
        a = wrong[0]
        message = (
            f"the result's segments of {a!r} ({', '.join(timed[a])}) are not its path in the "
            f"snapshot ({', '.join(paths[a])})"
        )
    else:
        return
    raise AgvcoordError(shorten(f"{message}; is it the snapshot's result?"))
