"""Split segments where an intersection area's border falls inside them.

A sector holds whole segments, so a segment with parts of two areas
(:mod:`agvcoord.geometry.parts`), say a 10 m path from one junction to the next, joins the two
areas into one, and the plant into a few giant sectors. :func:`refine` cuts such segments into
*pieces* at the areas' borders, so that each piece lies in at most one area and the sectors can
follow the junctions:

- a cut ``BORDER_MARGIN`` beyond each end of a part (the sector of an area then reaches a little
  past where the discs can touch, as far as the simulation's guard keeps AGVs apart), and
- between parts of two areas on one segment, a cut half-way between them, so the free stretch
  is shared by the two sectors;

never closer than ``MIN_PIECE`` to a segment's end or to another cut. The two segments of a
two-way lane are cut at the same points (one new node each), so they stay one lane.

The split is explicit and traceable: piece ``k`` of segment ``S`` is the segment ``S#k``, with
``part_of: {segment: S, from: a, to: b}`` (arc lengths on ``S``), and a cut is the node
``T@x`` at ``x`` metres along ``T``, the first segment of that geometry in the roadmap. A snapshot
may still name ``S``: it reads as its pieces (:func:`agvcoord.model.snapshot.build_snapshot`).
Results, traces and orders name the pieces.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvcoord.geometry.parts import Parts, part_intervals, parts_with_areas
from agvcoord.model.roadmap import Roadmap

#: How far past a part's end the cut is, as a fraction of ``delta`` [-].
BORDER_MARGIN = 0.5
#: The shortest piece a cut leaves, as a fraction of ``delta`` [-]; shorter, it is not cut.
MIN_PIECE = 0.5


@dataclass
class Refinement:
    """A refined roadmap document and what was split.

    Attributes
    ----------
    document
        The roadmap document with the pieces in place of the segments they split (in the
        segments' order) and the cut nodes after the layout's nodes.
    pieces
        Each split segment's id -> its pieces' ids, in travel order.
    nodes_added
        How many cut nodes were added.
    """

    document: dict[str, Any]
    pieces: dict[str, list[str]] = field(default_factory=dict)
    nodes_added: int = 0


def plan_cuts(length: float, parts: list[tuple[float, float, int]], delta: float) -> list[float]:
    """Where to cut one segment of ``length`` with these ``(lo, hi, area)`` parts, in order."""
    margin, shortest = BORDER_MARGIN * delta, MIN_PIECE * delta
    wanted: list[float] = []
    for k, (lo, hi, area) in enumerate(parts):
        if k == 0:
            wanted.append(lo - margin)
        if k + 1 < len(parts):
            nxt_lo, nxt_area = parts[k + 1][0], parts[k + 1][2]
            if nxt_area != area:
                wanted.append(0.5 * (hi + nxt_lo))
                if nxt_lo - hi >= 2 * margin + 2 * shortest:
                    wanted += [hi + margin, nxt_lo - margin]
            elif nxt_lo - hi >= 2 * margin + shortest:
                wanted += [hi + margin, nxt_lo - margin]
        else:
            wanted.append(hi + margin)
    cuts: list[float] = []
    # To the micrometre: a cut lies half a delta from any part, and round numbers read well.
    for at in sorted(round(x, 6) for x in wanted):
        if shortest <= at <= length - shortest and (not cuts or at - cuts[-1] >= shortest):
            cuts.append(at)
    return cuts


def _any_cut(roadmap: Roadmap, seg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether :func:`plan_cuts` could cut any segment with these parts, whatever their areas:
    one with two parts or more, or one part leaving room for a cut before or after it."""
    if len(seg) == 0:
        return False
    if len(np.unique(seg)) < len(seg):
        return True
    delta = roadmap.delta
    length = np.fromiter((s.length for s in roadmap.segments.values()), float)[seg]
    margin, shortest = BORDER_MARGIN * delta, MIN_PIECE * delta
    return bool(np.any((lo - margin >= shortest) | (hi + margin <= length - shortest)))


def _fresh(name: str, taken: set[str]) -> str:
    """``name``, or ``name~2``, ``name~3``, ... if taken; the one returned is taken now."""
    fresh, n = name, 2
    while fresh in taken:
        fresh, n = f"{name}~{n}", n + 1
    taken.add(fresh)
    return fresh


def refine(document: dict[str, Any], roadmap: Roadmap, parts: Parts | None = None) -> Refinement:
    """Cut the segments of ``document`` (the document ``roadmap`` was read from) at area borders.

    ``parts`` are the roadmap's colliding parts when the caller has them. A roadmap whose
    segments need no cut comes back as it is (the same document).
    """
    from agvcoord.geometry.collision import collision_pairs
    from agvcoord.geometry.sectors import lane_labels, shape_ids

    if parts is None:
        pairs = collision_pairs(roadmap)
        lanes = np.asarray(lane_labels(roadmap), dtype=np.intp)
        # Most segments of a grid are too short to cut: when none can be, the areas (the
        # costly part) are not needed at all.
        intervals = part_intervals(roadmap, pairs, lanes)
        if not _any_cut(roadmap, *intervals):
            return Refinement(document)
        parts = parts_with_areas(roadmap, *intervals)
    segments = list(roadmap.segments.values())
    shape = shape_ids(roadmap)
    # Cuts are planned on the first segment of each geometry and mirrored onto the others
    # (the other direction of a two-way lane), which share the cut nodes.
    leader: dict[int, int] = {}
    for i, g in enumerate(shape.tolist()):
        leader.setdefault(g, i)
    planned: dict[int, list[float]] = {}
    with_parts = np.unique(parts.segment).tolist()
    for i in with_parts:
        lead = leader[int(shape[i])]
        if lead not in planned:
            planned[lead] = plan_cuts(segments[lead].length, parts.of_segment(lead), roadmap.delta)
    if not any(planned.values()):
        return Refinement(document)
    out = copy.deepcopy(document)
    refinement = Refinement(out)
    nodes_before = len(out["nodes"])
    node_ids = {node["id"] for node in out["nodes"]}
    segment_ids = {seg["id"] for seg in out["segments"]}
    cut_nodes: dict[tuple[int, int], str] = {}  # (leader, cut number) -> node id

    def cut_node(lead: int, k: int, at: float) -> str:
        key = (lead, k)
        if key not in cut_nodes:
            name = _fresh(f"{segments[lead].id}@{at:.3f}", node_ids)
            x, y = segments[lead].point_at(at).tolist()
            out["nodes"].append({"id": name, "x": x, "y": y})
            cut_nodes[key] = name
        return cut_nodes[key]

    by_id = {seg.id: i for i, seg in enumerate(segments)}
    new_segments: list[dict[str, Any]] = []
    for entry in out["segments"]:
        i = by_id[entry["id"]]
        lead = leader[int(shape[i])]
        cuts = planned.get(lead, [])
        if not cuts:
            new_segments.append(entry)
            continue
        seg, head = segments[i], segments[lead]
        same_way = i == lead or bool(np.allclose(seg.points[0], head.points[0]))
        # The cuts on this segment, in its own arc length, and the lead's cut number of each.
        length = seg.length
        mine = (
            [(c, k) for k, c in enumerate(cuts)]
            if same_way
            else [(head.length - c, k) for k, c in reversed(list(enumerate(cuts)))]
        )
        bounds = [0.0, *(min(max(c, 0.0), length) for c, _ in mine), length]
        ends = [entry["from"], *(cut_node(lead, k, cuts[k]) for _, k in mine), entry["to"]]
        # The polyline's inner vertices as the segment holds them (repeated ones dropped).
        vertices, inner = seg.points[1:-1], seg.cumulative[1:-1]
        names = []
        for k in range(len(bounds) - 1):
            a, b = bounds[k], bounds[k + 1]
            name = _fresh(f"{entry['id']}#{k + 1}", segment_ids)
            names.append(name)
            piece: dict[str, Any] = {"id": name, "from": ends[k], "to": ends[k + 1]}
            inside = vertices[(inner > a) & (inner < b)]
            if len(inside):
                piece["via"] = inside.tolist()
            if entry.get("v_max") is not None:
                piece["v_max"] = entry["v_max"]
            # A piece cut again stays traceable to the layout's segment, not to itself.
            was = entry.get("part_of")
            origin, shift = (was["segment"], was["from"]) if was else (entry["id"], 0.0)
            piece["part_of"] = {"segment": origin, "from": shift + a, "to": shift + b}
            new_segments.append(piece)
        refinement.pieces[entry["id"]] = names
    out["segments"] = new_segments
    refinement.nodes_added = len(out["nodes"]) - nodes_before
    if out.get("sectors"):
        for sector in out["sectors"]:
            sector["segments"] = [
                p for sid in sector["segments"] for p in refinement.pieces.get(sid, [sid])
            ]
    return refinement
