"""The roadmap: nodes, directed segments (straight or polyline), the vehicle disc, sectors.

``RoadmapFile`` is the file format of docs/format.md section 2 (its JSON Schema is generated from
it); :func:`build_roadmap` checks what a schema cannot (ids, references, lengths, speed bounds)
and returns the :class:`Roadmap` the algorithms use.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from agvcoord.errors import Problem, RoadmapError
from agvcoord.model.document import Document, validate

#: Segments shorter than this are refused: they make times and speeds meaningless [m].
MIN_SEGMENT_LENGTH = 1e-6
#: Speed bounds outside this range are refused [m/s]: far beyond any vehicle, and they keep
#: every time ``d / v`` finite and above zero (a bound of 1e-320 m/s overflowed ``1 / v``).
MIN_SPEED, MAX_SPEED = 1e-6, 1e6

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

Id = Annotated[str, Field(min_length=1, description="Non-empty identifier, unique per kind.")]
Point = Annotated[list[float], Field(min_length=2, max_length=2, description="[x, y] in metres.")]


class VehicleSpec(BaseModel):
    """The disc every AGV is modelled by, and the default speed bounds."""

    model_config = _STRICT
    diameter: float = Field(gt=0, description="delta: diameter of the disc enclosing an AGV [m].")
    v_min: float = Field(
        ge=MIN_SPEED, le=MAX_SPEED, description="Default lower speed bound [m/s] (assumption A3)."
    )
    v_max: float = Field(ge=MIN_SPEED, le=MAX_SPEED, description="Default upper speed bound [m/s].")


class NodeSpec(BaseModel):
    model_config = _STRICT
    id: Id
    x: float = Field(description="[m]")
    y: float = Field(description="[m]")


class PartOfSpec(BaseModel):
    """The segment of the layout a piece was cut from (``agvcoord import`` splits segments at
    intersection-area borders), and where on it the piece lies."""

    model_config = ConfigDict(
        extra="forbid", strict=True, allow_inf_nan=False, populate_by_name=True
    )
    segment: Id = Field(description="Id of the segment the piece was cut from.")
    from_: float = Field(alias="from", ge=0, description="Start of the piece on it [m].")
    to: float = Field(gt=0, description="End of the piece on it [m].")


class SegmentSpec(BaseModel):
    """A directed segment: straight from ``from`` to ``to``, or a polyline through ``via``."""

    model_config = ConfigDict(
        extra="forbid", strict=True, allow_inf_nan=False, populate_by_name=True
    )
    id: Id
    from_: Id = Field(alias="from", description="Start node id.")
    to: Id = Field(description="End node id.")
    via: list[Point] = Field(default_factory=list, description="Intermediate polyline points.")
    v_max: float | None = Field(
        default=None, ge=MIN_SPEED, le=MAX_SPEED, description="Segment speed limit [m/s]."
    )
    part_of: PartOfSpec | None = Field(
        default=None,
        description=(
            "This segment is a piece of another (that id is no segment itself): a snapshot "
            "may name that one, and it reads as its pieces."
        ),
    )


class SectorSpec(BaseModel):
    model_config = _STRICT
    id: Id
    segments: list[Id] = Field(min_length=1)


class SectorsFile(BaseModel):
    """A sectors file: the ``sectors:`` list of a roadmap, on its own."""

    model_config = _STRICT
    sectors: list[SectorSpec]


class RoadmapFile(BaseModel):
    """Roadmap file (docs/format.md section 2)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, title="Roadmap")
    name: str | None = None
    vehicle: VehicleSpec
    nodes: list[NodeSpec] = Field(min_length=1)
    segments: list[SegmentSpec] = Field(min_length=1)
    sectors: list[SectorSpec] | None = None


@dataclass(frozen=True)
class Segment:
    """A directed roadmap segment with its geometry.

    Attributes
    ----------
    points
        Polyline vertices, shape ``(n, 2)`` [m], from the start node to the end node.
    cumulative
        Arc length at each vertex [m]; ``cumulative[-1]`` is the length.
    """

    id: str
    start: str
    end: str
    points: np.ndarray
    cumulative: np.ndarray
    v_max: float | None
    #: ``(segment, from, to)`` when this is a piece of a segment split at import.
    part_of: tuple[str, float, float] | None = None

    @property
    def length(self) -> float:
        return float(self.cumulative[-1])

    def point_at(self, s: float) -> np.ndarray:
        """Position at arc length ``s`` [m] from the start (clamped to the segment)."""
        s = min(max(s, 0.0), self.length)
        x = np.interp(s, self.cumulative, self.points[:, 0])
        y = np.interp(s, self.cumulative, self.points[:, 1])
        return np.array([x, y])


@dataclass(frozen=True)
class Sector:
    id: str
    segments: tuple[str, ...]


def nearest_on_pieces(
    points: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For every point (rows of ``points``) and every straight piece from ``a[k]`` to
    ``b[k]``: where on the piece its nearest point lies, as a fraction of the piece in [0, 1],
    and how far it is [m]; both of shape (points, pieces). A point near the largest float
    is an infinite distance, without numpy's overflow warning.
    """
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    rel = points[:, None, :] - a[None, :, :]
    with np.errstate(over="ignore", invalid="ignore"):
        t = np.clip(np.einsum("kij,ij->ki", rel, ab) / np.where(length2 > 0, length2, 1.0), 0, 1)
        near = a[None, :, :] + t[:, :, None] * ab[None, :, :]
        gaps = np.hypot(*(points[:, None, :] - near).transpose(2, 0, 1))
    return t, gaps


def path_in_sector(
    path: Iterable[str], sector_of: Mapping[str, str], sector: str | None
) -> list[str]:
    """The segments of ``path`` from its start up to where it leaves ``sector`` (what an AGV
    on it drives in that sector, as one sector's snapshot plans it)."""
    out = []
    for sid in path:
        if sector_of.get(sid) != sector:
            break
        out.append(sid)
    return out


@dataclass(frozen=True)
class Roadmap:
    """A validated roadmap. ``segments`` keeps the file's order."""

    name: str | None
    delta: float
    v_min: float
    v_max: float
    nodes: dict[str, tuple[float, float]]
    segments: dict[str, Segment]
    sectors: tuple[Sector, ...] | None
    content_hash: str
    source: str = "<roadmap>"
    #: Hash and name of a separate sectors file, when the sectors came from one.
    sectors_hash: str | None = None
    sectors_source: str | None = None
    #: A split segment's id -> its pieces' ids, in travel order.
    pieces: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)

    def segment_index(self) -> dict[str, int]:
        return {sid: i for i, sid in enumerate(self.segments)}


def content_hash(spec: BaseModel) -> str:
    """SHA-256 of a document's canonical JSON: formatting and key order do not matter."""
    data = spec.model_dump(mode="json", by_alias=True)
    # A segment that is no piece hashes as before pieces existed: caches stay valid.
    for seg in data.get("segments") or ():
        if isinstance(seg, dict) and seg.get("part_of", 0) is None:
            del seg["part_of"]
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def load_roadmap(doc: Document, sectors_doc: Document | None = None) -> Roadmap:
    """Validate a roadmap document (and optionally a separate sectors document)."""
    spec = validate(RoadmapFile, doc, RoadmapError)
    problems: list[Problem] = []
    # The roadmap's own hash leaves a separate sectors file out, so that `solve`, which reads
    # the roadmap alone, recognises a cache made with `precompute --sectors`.
    own_hash = content_hash(spec)
    if sectors_doc is None:
        return build_roadmap(spec, doc, problems, spec_hash=own_hash)
    sectors_spec = validate(SectorsFile, sectors_doc, RoadmapError)
    if spec.sectors is not None:
        problems.append(
            doc.problem(
                ("sectors",),
                f"sectors are given both here and in {sectors_doc.source}; keep one of the two",
            )
        )
    spec = spec.model_copy(update={"sectors": sectors_spec.sectors})
    roadmap = build_roadmap(spec, doc, problems, sectors_doc, spec_hash=own_hash)
    return dataclasses.replace(
        roadmap,
        sectors_hash=content_hash(sectors_spec),
        sectors_source=sectors_doc.source,
    )


def build_roadmap(
    spec: RoadmapFile,
    doc: Document,
    problems: list[Problem] | None = None,
    sectors_doc: Document | None = None,
    *,
    spec_hash: str | None = None,
) -> Roadmap:
    """Check the references and numbers of a parsed roadmap; raise :class:`RoadmapError`.

    ``spec_hash`` is the roadmap's :func:`content_hash` when the caller has it already (it
    takes a second on a roadmap of 100,000 segments).
    """
    problems = [] if problems is None else problems
    vehicle = spec.vehicle
    if vehicle.v_min >= vehicle.v_max:
        problems.append(
            doc.problem(
                ("vehicle", "v_min"), (f"v_min {vehicle.v_min} must be below v_max {vehicle.v_max}")
            )
        )

    nodes: dict[str, tuple[float, float]] = {}
    for i, node in enumerate(spec.nodes):
        if node.id in nodes:
            problems.append(doc.problem(("nodes", i, "id"), f"duplicate node id {node.id!r}"))
            continue
        nodes[node.id] = (node.x, node.y)

    segments = _build_segments(spec.segments, nodes, doc, problems)
    problems += _too_long(spec.segments, segments, vehicle.diameter, doc)
    pieces = _pieces(spec.segments, segments, doc, problems)

    sectors = None
    if spec.sectors is not None:
        # A sectors file holds the same `sectors:` list, so locations read the same in both.
        sector_doc = sectors_doc if sectors_doc is not None else doc
        sectors = []
        seen: set[str] = set()
        for i, sec in enumerate(spec.sectors):
            if sec.id in seen:
                problems.append(
                    sector_doc.problem(("sectors", i, "id"), f"duplicate sector id {sec.id!r}")
                )
            seen.add(sec.id)
            # A sector may name a split segment: it holds its pieces.
            named = [p for sid in sec.segments for p in pieces.get(sid, (sid,))]
            if len(named) != len(sec.segments):
                sec = sec.model_copy(update={"segments": named})
            for k, sid in enumerate(sec.segments):
                if sid not in segments and not any(s.id == sid for s in spec.segments):
                    problems.append(
                        sector_doc.problem(
                            ("sectors", i, "segments", k),
                            (f"sector {sec.id!r} names segment {sid!r}, which is not in segments"),
                        )
                    )
            sectors.append(Sector(sec.id, tuple(sec.segments)))

    if problems:
        raise RoadmapError(problems)
    return Roadmap(
        name=spec.name,
        delta=vehicle.diameter,
        v_min=vehicle.v_min,
        v_max=vehicle.v_max,
        nodes=nodes,
        segments=segments,
        sectors=tuple(sectors) if sectors is not None else None,
        content_hash=spec_hash if spec_hash is not None else content_hash(spec),
        source=doc.source,
        pieces=pieces,
    )


def _too_long(
    specs: list[SegmentSpec], segments: dict[str, Segment], delta: float, doc: Document
) -> list[Problem]:
    """Segments longer than :data:`MAX_SEGMENT_DELTAS` times ``delta``, the first few each
    a problem, then one that counts the rest.

    The geometry model cuts a colliding stretch into rows a fraction of ``delta`` wide, so
    its memory grows with length over ``delta``: a 4 m segment at a ``delta`` of 1e-12 m
    asked for hundreds of TiB. Such a roadmap is almost always one in the wrong unit.
    """
    limit = MAX_SEGMENT_DELTAS * delta
    long = [
        (i, seg.id)
        for i, seg in enumerate(specs)
        if seg.id in segments and segments[seg.id].length > limit
    ]
    found = [
        doc.problem(
            ("segments", i),
            (
                f"segment {sid!r} is {segments[sid].length:.6g} m long, "
                f"{segments[sid].length / delta:.3g} times the vehicle diameter {delta:g} m; "
                f"agvcoord takes segments of at most {MAX_SEGMENT_DELTAS:,} diameters "
                f"({limit:.6g} m here): cut it into shorter segments, or check the units of "
                "vehicle.diameter and of the coordinates (metres)"
            ),
        )
        for i, sid in long[:MAX_LISTED]
    ]
    if len(long) > MAX_LISTED:
        found.append(
            doc.problem(
                ("segments",),
                f"... and {len(long) - MAX_LISTED} more segments over {limit:.6g} m",
            )
        )
    return found


#: The longest segment taken, in vehicle diameters: the geometry model's rows of a segment
#: of this length take about 150 MB in a solve of two crossing AGVs (a 4 m segment at
#: ``delta`` 2e-4 m).
MAX_SEGMENT_DELTAS = 20_000
#: How many too-long segments are listed one by one.
MAX_LISTED = 5


#: How far the pieces of a split segment may miss each other's ends [m].
PIECE_TOL = 1e-6


def _pieces(
    specs: list[SegmentSpec],
    segments: dict[str, Segment],
    doc: Document,
    problems: list[Problem],
) -> dict[str, tuple[str, ...]]:
    """The pieces of every split segment; faults (a gap, a broken chain) go to ``problems``."""
    found: dict[str, list[int]] = {}
    for i, seg in enumerate(specs):
        if seg.part_of is not None:
            found.setdefault(seg.part_of.segment, []).append(i)
    out: dict[str, tuple[str, ...]] = {}
    for name, rows in found.items():
        if name in segments:
            problems.append(
                doc.problem(
                    ("segments", rows[0], "part_of", "segment"),
                    f"segment {specs[rows[0]].id!r} is a piece of {name!r}, which is a "
                    "segment itself; a split segment is replaced by its pieces",
                )
            )
            continue
        rows.sort(key=lambda r: specs[r].part_of.from_)  # type: ignore[union-attr]
        at = 0.0
        previous: str | None = None
        for r in rows:
            spec, part = specs[r], specs[r].part_of
            assert part is not None
            piece = segments.get(spec.id)
            if piece is None:
                continue  # reported by _build_segments
            fault = None
            if abs(part.from_ - at) > PIECE_TOL:
                fault = f"starts at {part.from_} m on {name!r}, the piece before ends at {at} m"
            elif previous is not None and segments[previous].end != piece.start:
                fault = (
                    f"starts at node {piece.start!r}, but the piece before, "
                    f"{previous!r}, ends at {segments[previous].end!r}"
                )
            elif abs((part.to - part.from_) - piece.length) > PIECE_TOL + 1e-9 * part.to:
                fault = (
                    f"covers {part.to - part.from_:.9g} m of {name!r} but is "
                    f"{piece.length:.9g} m long"
                )
            if fault:
                problems.append(
                    doc.problem(
                        ("segments", r, "part_of"), f"piece {spec.id!r} of {name!r} {fault}"
                    )
                )
            at, previous = part.to, spec.id
        out[name] = tuple(specs[r].id for r in rows)
    return out


def _build_segments(
    specs: list[SegmentSpec],
    nodes: dict[str, tuple[float, float]],
    doc: Document,
    problems: list[Problem],
) -> dict[str, Segment]:
    """The segments with their geometry, in file order; faults go to ``problems``.

    The lengths of straight segments (most of a big roadmap) are computed for all at once;
    each segment's ``points`` and ``cumulative`` are then views of two shared arrays.
    """
    starts = [seg.from_ for seg in specs]
    stops = [seg.to for seg in specs]
    row = {node_id: r for r, node_id in enumerate(nodes)}
    straight = [k for k, seg in enumerate(specs) if not seg.via]
    xy = np.array(list(nodes.values()), dtype=float).reshape(-1, 2)
    ends = np.array(
        [(row.get(starts[k], 0), row.get(stops[k], 0)) for k in straight], dtype=np.intp
    ).reshape(-1, 2)
    points = xy[ends]  # (m, 2, 2): start and end of each straight segment
    # Overflow is reported as a problem below, not as a RuntimeWarning on stderr.
    with np.errstate(over="ignore", invalid="ignore"):
        lengths = np.hypot(*(points[:, 1] - points[:, 0]).T)
    cumulatives = np.stack([np.zeros_like(lengths), lengths], axis=1)
    where = dict(zip(straight, range(len(straight)), strict=True))
    length_of = lengths.tolist()

    segments: dict[str, Segment] = {}
    for i, seg in enumerate(specs):
        loc = ("segments", i)
        sid, start, stop = seg.id, starts[i], stops[i]
        if sid in segments:
            problems.append(doc.problem((*loc, "id"), f"duplicate segment id {sid!r}"))
            continue
        if start not in nodes or stop not in nodes:
            for key, ref in (("from", start), ("to", stop)):
                if ref not in nodes:
                    problems.append(
                        doc.problem(
                            (*loc, key),
                            f"segment {sid!r} names node {ref!r}, which is not in nodes",
                        )
                    )
            continue
        k = where.get(i)
        steps = None
        if k is not None:
            pts, cumulative, length = points[k], cumulatives[k], length_of[k]
            finite = math.isfinite(length)
        else:
            pts = np.array([nodes[start], *[tuple(p) for p in seg.via], nodes[stop]], dtype=float)
            with np.errstate(over="ignore", invalid="ignore"):
                steps = np.hypot(*np.diff(pts, axis=0).T)
                cumulative = np.concatenate(([0.0], np.cumsum(steps)))
            length = float(cumulative[-1])
            finite = bool(np.all(np.isfinite(cumulative)))
        if not finite:
            problems.append(doc.problem(loc, f"segment {sid!r} has a length that overflows"))
            continue
        if length < MIN_SEGMENT_LENGTH:
            problems.append(
                doc.problem(
                    loc,
                    (
                        f"segment {sid!r} has zero length ({start!r} and {stop!r} coincide); "
                        "remove it or move a node"
                    ),
                )
            )
            continue
        if steps is not None:
            keep = np.concatenate(([True], steps > 0))  # drop repeated vertices
            pts, cumulative = pts[keep], cumulative[keep]
        part_of = (
            (seg.part_of.segment, seg.part_of.from_, seg.part_of.to)
            if seg.part_of is not None
            else None
        )
        segments[sid] = Segment(sid, start, stop, pts, cumulative, seg.v_max, part_of)
    return segments
