"""Placements: where AGVs stand and the routes they still drive, as snapshot documents.

``agvcoord snapshot`` turns "AGV V goes from A to B" (:func:`place_routes`) or the order a
vehicle reports driving (:func:`place_orders`, the edges of a VDA 5050 ``state``) into the
path and offset of each AGV, and those into a snapshot document (docs/format.md section 3)
or one per sector (:func:`sector_documents`, the input lines of ``agvcoord stream``).

A start is read as a node id, as ``SEGMENT@OFFSET`` (metres along the segment, which may be
one ``agvcoord import`` split into pieces) or as ``X,Y``, snapped to the nearest point of the
nearest segment. Routes are the shortest paths of :class:`~agvcoord.model.tasks.Router`.
Nothing here reads or writes a file; every fault is a :class:`~agvcoord.errors.Problem` of a
:class:`~agvcoord.errors.SnapshotError`, one per AGV.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvcoord.errors import Problem, SnapshotError, quote
from agvcoord.model.document import Document, Location
from agvcoord.model.roadmap import MIN_SEGMENT_LENGTH, Roadmap, nearest_on_pieces, path_in_sector
from agvcoord.model.snapshot import (
    Snapshot,
    Suggestions,
    as_pieces,
    build_snapshot,
    parse_snapshot,
)
from agvcoord.model.tasks import Router

#: Segments whose nearest points are this close to the nearest one's are equally near [m].
SNAP_TIE = 1e-9

#: A point snapped within this of a segment's end stands at that node [m].
AT_NODE = MIN_SEGMENT_LENGTH

#: Decimals of an offset written [m]: a nanometre, far below any vehicle's localisation.
OFFSET_DIGITS = 9

_POINT = re.compile(r"\s*([-+]?[\d.]+(?:[eE][-+]?\d+)?)\s*,\s*([-+]?[\d.]+(?:[eE][-+]?\d+)?)\s*")


class _Fault(Exception):
    """One thing wrong with one AGV's input, at ``location`` (empty: the AGV as a whole)."""

    def __init__(self, message: str, location: Location = ()) -> None:
        super().__init__(message)
        self.location = location


@dataclass(frozen=True)
class Snap:
    """The point of ``segment`` nearest to a given point.

    Attributes
    ----------
    offset
        Arc length of that point from the segment's start [m].
    distance
        From the given point to it [m].
    """

    segment: str
    offset: float
    distance: float
    #: The node at that point, when it is an end of the segment.
    node: str | None = None


def snap_point(
    roadmap: Roadmap, point: tuple[float, float], segments: Sequence[str] | None = None
) -> list[Snap]:
    """The nearest points to ``point`` of the roadmap's segments (or of ``segments``):
    of every segment as near as the nearest one (within :data:`SNAP_TIE`), in roadmap order.

    A two-way lane has two segments on one line, so a point on it snaps onto both.
    """
    ids = list(roadmap.segments) if segments is None else list(segments)
    segs = [roadmap.segments[sid] for sid in ids]
    a = np.concatenate([s.points[:-1] for s in segs])
    b = np.concatenate([s.points[1:] for s in segs])
    at = np.concatenate([s.cumulative[:-1] for s in segs])
    counts = np.array([len(s.points) - 1 for s in segs])
    owner = np.repeat(np.arange(len(segs)), counts)
    along, apart = nearest_on_pieces(np.asarray([point], dtype=float), a, b)
    t, gaps = along[0], apart[0]
    length2 = np.einsum("ij,ij->i", b - a, b - a)
    best = gaps.min()
    out: list[Snap] = []
    for k in np.flatnonzero(gaps <= best + SNAP_TIE):
        seg = segs[owner[k]]
        offset = float(at[k] + t[k] * math.sqrt(length2[k]))
        snap = Snap(seg.id, min(max(offset, 0.0), seg.length), float(gaps[k]))
        if not any(s.segment == snap.segment for s in out):
            out.append(snap)
    return out


@dataclass(frozen=True)
class Start:
    """Where an AGV stands: ``offset`` along the first of the segments ``head`` it must drive
    first, which end at ``node``; or, with ``head`` empty, at ``node`` itself.

    ``snap`` says how a point ``X,Y`` was snapped onto the roadmap.
    """

    node: str
    head: tuple[str, ...] = ()
    offset: float = 0.0
    snap: Snap | None = None


@dataclass(frozen=True)
class Placed:
    """One AGV of a snapshot: its path (roadmap segment ids, pieces for a split segment),
    the offset on its first segment [m], and how its start was snapped, if it was."""

    id: str
    path: tuple[str, ...]
    offset: float
    snap: Snap | None = None

    def length(self, roadmap: Roadmap) -> float:
        """Distance still to drive [m]."""
        return sum(roadmap.segments[sid].length for sid in self.path) - self.offset


@dataclass(frozen=True)
class RouteRequest:
    """``--agv ID FROM TO``: AGV ``id`` drives a shortest route from ``start`` to node
    ``target``; ``source`` names the request in messages."""

    id: str
    start: str
    target: str
    source: str


@dataclass(frozen=True)
class OrderRequest:
    """The order an AGV reports driving (a VDA 5050 ``state``): ``edges`` still to drive, in
    order, each with its location in ``doc``; the node the last one must end at; where the AGV
    stands, as a ``position`` (x, y [m]) or else the node ``last_node``."""

    id: str
    doc: Document
    edges: tuple[tuple[str, Location], ...]
    end: tuple[str, Location] | None
    position: tuple[float, float] | None
    position_location: Location
    last_node: str
    last_node_location: Location


@dataclass
class Placements:
    """The AGVs placed, and notes for a person (an AGV left out, a position not used)."""

    vehicles: list[Placed]
    notes: list[str] = field(default_factory=list)


def place_routes(
    roadmap: Roadmap, requests: Sequence[RouteRequest], tolerance: float
) -> Placements:
    """Each AGV on the shortest route from its start to its target.

    Parameters
    ----------
    tolerance
        How far a start ``X,Y`` may be from the roadmap [m].

    Raises
    ------
    agvcoord.errors.SnapshotError
        One problem per request at fault: an unknown node or segment (with a suggestion), an
        offset outside its segment, a point too far from the roadmap, no route, a start that is
        the target, a duplicate AGV id.
    """
    router = Router(roadmap)
    nodes, segments = Suggestions(roadmap.nodes), Suggestions(_segment_names(roadmap))
    problems: list[Problem] = []
    placed: list[Placed] = []
    seen: set[str] = set()
    for req in requests:
        try:
            if req.id in seen:
                raise _Fault(f"duplicate AGV id {quote(req.id)}; give each AGV its own")
            seen.add(req.id)
            if req.target not in roadmap.nodes:
                raise _Fault(f"unknown node {quote(req.target)}{nodes.of(req.target)}", ("TO",))
            starts = read_start(roadmap, req.start, tolerance, nodes, segments)
            placed.append(_shortest(roadmap, router, req, starts))
        except _Fault as fault:
            problems.append(Problem(req.source, _where(fault.location), str(fault)))
    if problems:
        raise SnapshotError(problems)
    return Placements(placed)


def read_start(
    roadmap: Roadmap,
    text: str,
    tolerance: float,
    nodes: Suggestions | None = None,
    segments: Suggestions | None = None,
) -> list[Start]:
    """The starts ``text`` may mean: a node id, ``SEGMENT@OFFSET`` or ``X,Y`` (as equally
    near points, one per segment, when the point lies on a two-way lane)."""
    if text in roadmap.nodes:
        return [Start(text)]
    sid, at, offset_text = text.rpartition("@")
    if at and sid:
        try:
            offset = float(offset_text)
        except ValueError:
            offset = math.nan
        if math.isfinite(offset):
            return [_on_segment(roadmap, sid, offset, segments)]
    point = _POINT.fullmatch(text)
    if point is not None:
        xy = (float(point[1]), float(point[2]))
        if all(math.isfinite(v) for v in xy):
            return _snapped(roadmap, xy, tolerance)
    hint = (nodes or Suggestions(roadmap.nodes)).of(text)
    raise _Fault(
        f"unknown node {quote(text)}{hint}; FROM is a node id, SEGMENT@OFFSET (metres along "
        "the segment) or X,Y (metres)",
        ("FROM",),
    )


def _on_segment(roadmap: Roadmap, sid: str, offset: float, segments: Suggestions | None) -> Start:
    pieces = roadmap.pieces.get(sid)
    if pieces is None and sid not in roadmap.segments:
        hint = (segments or Suggestions(_segment_names(roadmap))).of(sid)
        raise _Fault(f"unknown segment {quote(sid)}{hint}", ("FROM",))
    chain = pieces or (sid,)
    length = sum(roadmap.segments[p].length for p in chain)
    if not 0 <= offset < length:
        raise _Fault(
            f"offset {offset:g} is outside segment {quote(sid)}, whose length is "
            f"{length:.6g} m; it must be in [0, length)",
            ("FROM",),
        )
    path, offset = as_pieces(roadmap, [sid], offset)
    return Start(roadmap.segments[chain[-1]].end, tuple(path), offset)


def _snapped(
    roadmap: Roadmap,
    xy: tuple[float, float],
    tolerance: float,
    segments: Sequence[str] | None = None,
    location: Location = ("FROM",),
) -> list[Start]:
    snaps = snap_point(roadmap, xy, segments)
    if snaps[0].distance > tolerance:
        onto = "the nearest segment" if segments is None else "its first edge's segment"
        raise _Fault(
            f"({xy[0]:g}, {xy[1]:g}) is {snaps[0].distance:.3g} m from {onto} "
            f"{quote(snaps[0].segment)}, more than the snap tolerance {tolerance:g} m; "
            "give a point on the roadmap or raise the tolerance",
            location,
        )
    return [_start_at(roadmap, snap) for snap in snaps]


def _start_at(roadmap: Roadmap, snap: Snap) -> Start:
    seg = roadmap.segments[snap.segment]
    if snap.offset <= AT_NODE:
        return Start(seg.start, snap=dataclasses.replace(snap, node=seg.start))
    if snap.offset >= seg.length - AT_NODE:
        return Start(seg.end, snap=dataclasses.replace(snap, node=seg.end))
    return Start(seg.end, (seg.id,), snap.offset, snap)


def _shortest(roadmap: Roadmap, router: Router, req: RouteRequest, starts: list[Start]) -> Placed:
    """The shortest of the routes from the starts to the target."""
    best: tuple[float, Start, list[str]] | None = None
    for start in starts:
        if not start.head and start.node == req.target:
            raise _Fault(
                f"already there: it starts at its target node {quote(req.target)}; leave it "
                "out of the snapshot or give another target",
            )
        rest = router.route(start.node, req.target)
        if rest is None:
            continue
        path = [*start.head, *rest]
        length = sum(roadmap.segments[sid].length for sid in path) - start.offset
        if best is None or length < best[0] - SNAP_TIE:
            best = (length, start, path)
    if best is None:
        where = starts[0].head[0] if starts[0].head else starts[0].node
        raise _Fault(
            f"no path from {quote(req.start)} to {quote(req.target)} on the directed roadmap "
            f"(from {'segment' if starts[0].head else 'node'} {quote(where)})",
        )
    _, start, path = best
    return Placed(req.id, tuple(path), start.offset, start.snap)


def place_orders(
    roadmap: Roadmap, requests: Sequence[OrderRequest], tolerance: float
) -> Placements:
    """Each AGV on the edges its order still has to drive, from where it stands.

    The route is the edges in order, each a roadmap segment or a segment the roadmap split
    (read as its pieces); the last must end at the order's last node. The AGV stands at
    ``position``, snapped onto the first edge (refused past ``tolerance`` [m]), else at the
    start of the first edge, which must be ``last_node``. An AGV with no edge left, or at the
    end of its last one, has nothing to drive: it is left out with a note.

    Raises
    ------
    agvcoord.errors.SnapshotError
        One problem per AGV at fault, located in its message.
    """
    problems: list[Problem] = []
    placements = Placements([])
    seen: set[str] = set()
    names = Suggestions(_segment_names(roadmap))
    for req in requests:
        try:
            if req.id in seen:
                raise _Fault(f"duplicate AGV id {quote(req.id)}; give each AGV its own")
            seen.add(req.id)
            placed = _follow(roadmap, req, tolerance, names)
        except _Fault as fault:
            problems.append(req.doc.problem(fault.location, f"AGV {quote(req.id)}: {fault}"))
            continue
        if placed is None:
            placements.notes.append(f"{req.doc.source}: AGV {quote(req.id)}: no order to drive")
        else:
            placements.vehicles.append(placed)
    if problems:
        raise SnapshotError(problems)
    return placements


def _follow(
    roadmap: Roadmap, req: OrderRequest, tolerance: float, names: Suggestions
) -> Placed | None:
    if not req.edges:
        return None
    chains: list[tuple[str, ...]] = []
    for eid, loc in req.edges:
        chain = roadmap.pieces.get(eid) or ((eid,) if eid in roadmap.segments else None)
        if chain is None:
            raise _Fault(f"unknown edge {quote(eid)}{names.of(eid)}: no roadmap segment", loc)
        if chains and roadmap.segments[chains[-1][-1]].end != roadmap.segments[chain[0]].start:
            raise _Fault(
                f"edge {quote(eid)} does not start where the edge before it ends "
                f"({quote(roadmap.segments[chains[-1][-1]].end)}); the edges must chain",
                loc,
            )
        chains.append(chain)
    last = roadmap.segments[chains[-1][-1]].end
    if req.end is not None and req.end[0] != last:
        raise _Fault(
            f"the last edge ends at node {quote(last)}, not at the order's last node "
            f"{quote(req.end[0])}",
            req.end[1],
        )
    first = chains[0]
    if req.position is not None:
        start = _snapped(roadmap, req.position, tolerance, first, req.position_location)[0]
        snap = start.snap
        assert snap is not None
        k = first.index(snap.segment)
        if start.head:
            head, offset = first[k:], start.offset
        elif start.node == roadmap.segments[snap.segment].start:
            head, offset = first[k:], 0.0
        else:
            head, offset = first[k + 1 :], 0.0
        rest = [sid for chain in chains[1:] for sid in chain]
        path = [*head, *rest]
        if not path:
            return None  # at the end of its last edge
        return Placed(req.id, tuple(path), offset, snap)
    if req.last_node not in roadmap.nodes:
        raise _Fault(
            f"no position, and lastNodeId {quote(req.last_node)} is no roadmap node"
            f"{Suggestions(roadmap.nodes).of(req.last_node) if req.last_node else ''}",
            req.last_node_location,
        )
    begin = roadmap.segments[first[0]].start
    if begin != req.last_node:
        raise _Fault(
            f"no position, and the first edge {quote(req.edges[0][0])} starts at node "
            f"{quote(begin)}, not at lastNodeId {quote(req.last_node)}",
            req.edges[0][1],
        )
    return Placed(req.id, tuple(sid for chain in chains for sid in chain), 0.0)


def _segment_names(roadmap: Roadmap) -> list[str]:
    """The names a path may use: segment ids and the segments split into pieces."""
    return [*roadmap.segments, *roadmap.pieces]


def _where(location: Location) -> str:
    return " ".join(str(part) for part in location)


def snapshot_document(
    vehicles: Sequence[Placed], roadmap_ref: str, sector: str | None = None
) -> dict[str, Any]:
    """A snapshot document (docs/format.md section 3) of the AGVs placed, offsets rounded to
    :data:`OFFSET_DIGITS` decimals: a point snapped onto a piece and the same point given as
    an offset along the split segment then give one document, not two a rounding apart."""
    doc: dict[str, Any] = {"roadmap": roadmap_ref}
    if sector is not None:
        doc["sector"] = sector
    doc["vehicles"] = [
        {"id": v.id, "path": list(v.path), "offset": round(v.offset, OFFSET_DIGITS)}
        for v in vehicles
    ]
    return doc


def sector_documents(
    vehicles: Sequence[Placed], sector_of: Mapping[str, str], roadmap_ref: str
) -> list[dict[str, Any]]:
    """One snapshot document per sector that holds an AGV, in the order of their first AGVs:
    each AGV in the sector of its first segment, its path cut where it leaves that sector
    (as the simulation plans a sector)."""
    by_sector: dict[str | None, list[Placed]] = {}
    for v in vehicles:
        sector = sector_of.get(v.path[0])
        kept = path_in_sector(v.path, sector_of, sector)
        by_sector.setdefault(sector, []).append(Placed(v.id, tuple(kept), v.offset, v.snap))
    return [snapshot_document(vs, roadmap_ref, sector) for sector, vs in by_sector.items()]


def checked_snapshot(
    data: dict[str, Any],
    roadmap: Roadmap,
    sector_ids: AbstractSet[str] | None = None,
    source: str = "<snapshot>",
) -> Snapshot:
    """The snapshot ``data`` is, checked as ``solve`` reads it (AGVs closer than delta are
    refused); raise :class:`~agvcoord.errors.SnapshotError` naming ``source``."""
    doc = Document(data, source)
    return build_snapshot(parse_snapshot(doc), doc, roadmap, sector_ids)
