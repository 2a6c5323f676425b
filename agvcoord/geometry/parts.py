"""Intersection areas from the colliding *parts* of segments.

A *part* is an arc-length interval of one segment whose points come within ``delta`` of a
segment of another lane (:func:`agvcoord.geometry.sectors.lane_labels`): where the discs of two
AGVs on different lanes can touch. It is computed exactly, straight piece by straight piece,
with the capsules of :mod:`agvcoord.geometry.capsule`, and parts of one segment closer than
``delta`` along it are one part. Two parts within ``AREA_LINK * delta`` of each other (on
any segments, of any lanes) are in one *area*; an area is the neighbourhood of a junction, a crossing or a
merge, not every segment that touches it: a 10 m path between two junctions has a part at each
end, in two areas.

Why this is enough for the sectors (paper section 2): two AGVs on different lanes can only
come within ``delta`` at positions inside parts, and those two parts are within ``delta`` of
each other, so in one area; a sector border that cuts no area leaves no such conflict between
two sectors. (AGVs of one lane, one behind the other, keep their distance by following, as at
any sector border.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from agvcoord.geometry.capsule import Pieces, blocks, capsule_ranges
from agvcoord.model.roadmap import Roadmap

#: Relative slack on ``delta`` for the capsules: a pair that the collision test finds within
#: ``delta`` (to rounding) always gets its part, if only a point of it.
DELTA_RTOL = 1e-9
#: Parts closer than this many ``delta`` are one area. ``1`` is the least that is sound (two
#: AGVs in parts within ``delta`` can touch); with it, Demo-01's merges were areas a little
#: more than a delta apart, an AGV left one straight into the next one's sector with no
#: room to be planned in, and Algorithm 1 deadlocked in 6 of 8 runs (6 random tasks, seeds
#: 0-7). At 1.5 a sector begins at least three quarters of a delta before its area's parts, and
#: 20 of 20 runs finish (`agvcoord simulate` on the imported plant, 2026-12-16).
AREA_LINK = 1.5


@dataclass(frozen=True)
class Parts:
    """The colliding parts of a roadmap's segments, sorted by segment and start.

    Attributes
    ----------
    segment
        Index of each part's segment (``roadmap.segments`` order).
    lo, hi
        The part as an arc-length interval of its segment [m].
    area
        Each part's area, ``0 .. count - 1``, numbered in the order of their first part.
    """

    segment: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    area: np.ndarray

    @property
    def count(self) -> int:
        """The number of areas."""
        return int(self.area.max()) + 1 if len(self.area) else 0

    def of_segment(self, index: int) -> list[tuple[float, float, int]]:
        """The parts of one segment as ``(lo, hi, area)``, in order along it."""
        a, b = np.searchsorted(self.segment, [index, index + 1])
        return [(float(self.lo[k]), float(self.hi[k]), int(self.area[k])) for k in range(a, b)]


def _intervals(
    roadmap: Roadmap, pairs: np.ndarray, lanes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every colliding pair of segments of different lanes, the part of each segment
    within ``delta`` of the other, piece by piece: ``(segment, lo, hi)`` arrays, unmerged."""
    pieces = Pieces(roadmap)
    pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    pairs = pairs[lanes[pairs[:, 0]] != lanes[pairs[:, 1]]]
    i, j = pairs[:, 0], pairs[:, 1]
    count = np.diff(pieces.first)
    pa, pb, block = blocks(pieces.first[i], count[i], pieces.first[j], count[j])
    r = roadmap.delta * (1 + DELTA_RTOL)
    out_seg, out_lo, out_hi = [], [], []
    for here, there, seg in ((pa, pb, j[block]), (pb, pa, i[block])):
        # the part of piece `there` within r of piece `here`, on `there`'s segment
        t_lo, t_hi = capsule_ranges(
            pieces.start[here],
            pieces.unit[here],
            pieces.length[here],
            pieces.start[there],
            pieces.unit[there],
            pieces.length[there],
            r,
        )
        hit = t_lo <= t_hi
        out_seg.append(seg[hit])
        out_lo.append(pieces.at[there][hit] + t_lo[hit])
        out_hi.append(pieces.at[there][hit] + t_hi[hit])
    return np.concatenate(out_seg), np.concatenate(out_lo), np.concatenate(out_hi)


def _merge(
    seg: np.ndarray, lo: np.ndarray, hi: np.ndarray, gap: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intervals of one segment that overlap or lie within ``gap`` of each other, as one."""
    if len(seg) == 0:
        return seg, lo, hi
    order = np.lexsort((lo, seg))
    seg, lo, hi = seg[order], lo[order], hi[order]
    # The running end of the intervals so far on their segment, for all segments at once:
    # shifted by a multiple of the segment index, a running maximum never crosses segments.
    shift = seg * (float(hi.max()) + 1.0)
    reach = np.maximum.accumulate(hi + shift) - shift
    new = np.ones(len(seg), dtype=bool)
    new[1:] = (seg[1:] != seg[:-1]) | (lo[1:] > reach[:-1] + gap)
    first = np.flatnonzero(new)
    return seg[first], lo[first], np.maximum.reduceat(hi, first)


def part_lines(roadmap: Roadmap, seg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Each part as a shapely LineString: its segment between ``lo`` and ``hi``."""
    import shapely

    if len(seg) == 0:
        return np.empty(0, dtype=object)
    segments = list(roadmap.segments.values())
    sizes = np.fromiter((len(s.points) for s in segments), dtype=np.intp, count=len(segments))
    # Straight segments (most of a big roadmap) at once: the two ends are interpolated.
    straight = sizes[seg] == 2
    ends = np.array([[s.points[0], s.points[-1]] for s in segments]).reshape(-1, 2, 2)
    length = np.fromiter((s.length for s in segments), dtype=float, count=len(segments))
    k = seg[straight]
    frac = np.stack([lo[straight], hi[straight]], axis=1) / length[k][:, None]
    coords = [ends[k, :1] + (ends[k, 1:] - ends[k, :1]) * frac[:, :, None]]
    lines = np.empty(len(seg), dtype=object)
    lines[straight] = shapely.linestrings(coords[0])
    for n in np.flatnonzero(~straight).tolist():
        segment, a, b = segments[seg[n]], float(lo[n]), float(hi[n])
        inner = segment.cumulative[1:-1]
        middle = segment.points[1:-1][(inner > a) & (inner < b)]
        lines[n] = shapely.LineString(np.vstack([segment.point_at(a), middle, segment.point_at(b)]))
    return lines


def part_intervals(
    roadmap: Roadmap, pairs: np.ndarray, lanes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The colliding parts without their areas: ``(segment, lo, hi)``, sorted."""
    seg, lo, hi = _intervals(roadmap, pairs, np.asarray(lanes, dtype=np.intp))
    seg, lo, hi = _merge(seg, lo, hi, roadmap.delta)
    return seg.astype(np.intp), lo, hi


def colliding_parts(roadmap: Roadmap, pairs: np.ndarray, lanes: np.ndarray) -> Parts:
    """The colliding parts of every segment and their areas.

    Parameters
    ----------
    pairs
        The colliding segment pairs (:func:`agvcoord.geometry.collision.collision_pairs`).
    lanes
        A lane label per segment (:func:`agvcoord.geometry.sectors.lane_labels`).
    """
    return parts_with_areas(roadmap, *part_intervals(roadmap, pairs, lanes))


def parts_with_areas(roadmap: Roadmap, seg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Parts:
    """The parts of :func:`part_intervals` with their areas: parts within
    :data:`AREA_LINK` ``delta`` of each other are one area."""
    import shapely

    lines = part_lines(roadmap, seg, lo, hi)
    if len(lines) == 0:
        empty = np.zeros(0, dtype=np.intp)
        return Parts(empty, np.zeros(0), np.zeros(0), empty)
    tree = shapely.STRtree(lines)
    a, b = tree.query(
        lines, predicate="dwithin", distance=AREA_LINK * roadmap.delta * (1 + DELTA_RTOL)
    )
    graph = sparse.coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(len(lines),) * 2)
    _, label = csgraph.connected_components(graph.tocsr(), directed=False)
    # Number the areas in the order of their first part.
    _, first = np.unique(label, return_index=True)
    rank = np.empty(len(first), dtype=np.intp)
    rank[np.argsort(first)] = np.arange(len(first))
    return Parts(seg, lo, hi, rank[label])


def segment_areas(n: int, parts: Parts) -> list[list[int]]:
    """Intersection areas as lists of segment indices: the segments holding parts of an area.

    A whole segment lies in one sector, so a segment holding parts of two areas joins them.
    Each list is sorted; the lists are ordered by their first segment.
    """
    if len(parts.segment) == 0:
        return []
    # Vertices: segments, then areas; a segment is joined to the areas of its parts.
    graph = sparse.coo_matrix(
        (np.ones(len(parts.segment), dtype=np.int8), (parts.segment, n + parts.area)),
        shape=(n + parts.count,) * 2,
    )
    _, label = csgraph.connected_components(graph.tocsr(), directed=False)
    members = np.unique(parts.segment)
    keys = label[members]
    groups: dict[int, list[int]] = {}
    for m, key in zip(members.tolist(), keys.tolist(), strict=True):
        groups.setdefault(key, []).append(m)
    return sorted(groups.values(), key=lambda g: g[0])


def joined_areas(n: int, parts: Parts) -> int:
    """How many segments hold parts of more than one area (and so join them)."""
    if len(parts.segment) == 0:
        return 0
    distinct = np.unique(np.stack([parts.segment, parts.area], axis=1), axis=0)[:, 0]
    return int((np.bincount(distinct, minlength=n) > 1).sum())


def roadmap_parts(roadmap: Roadmap, pairs: np.ndarray) -> Parts:
    """:func:`colliding_parts` with the roadmap's own lanes."""
    from agvcoord.geometry.sectors import lane_labels

    return colliding_parts(roadmap, pairs, np.asarray(lane_labels(roadmap), dtype=np.intp))
