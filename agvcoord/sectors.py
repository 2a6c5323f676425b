"""Lanes, intersection areas and the sector partition (paper section 2, eq. 2).

A *lane* is a maximal chain of segments through nodes where the roadmap does not branch
(nodes where segments of at most two distinct geometries meet), together with the reverse
segments of a two-way lane. Consecutive segments of a lane share a node and so collide; that is expected
and does not make an intersection. A segment is in an *intersection area* when it collides
with a segment of another lane; an area is a cluster of such segments connected by
collisions. A *sector* holds at most one area, every segment lies in exactly one sector, and
no area is cut by a sector border.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from agvcoord.roadmap import Roadmap, Sector


class _UnionFind:
    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, a: int) -> int:
        while self.parent[a] != a:
            self.parent[a] = self.parent[self.parent[a]]
            a = self.parent[a]
        return a

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)


def _shape(points: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The geometry of a segment, the same for both directions of a two-way lane."""
    forward = tuple((float(x), float(y)) for x, y in points)
    return min(forward, forward[::-1])


def lane_labels(roadmap: Roadmap) -> list[int]:
    """A lane label per segment (index order of ``roadmap.segments``).

    Branching is judged by geometry, not by node ids: two routes between the same two nodes
    (a bypass, two aisles) branch where they part, while the two segments of a two-way lane
    have the same geometry and are one lane.
    """
    segs = list(roadmap.segments.values())
    shapes = [_shape(seg.points) for seg in segs]
    ways: dict[str, set[tuple[tuple[float, float], ...]]] = {}
    at_node: dict[str, list[int]] = {}
    by_shape: dict[tuple[tuple[float, float], ...], list[int]] = {}
    for i, seg in enumerate(segs):
        for node in (seg.start, seg.end):
            ways.setdefault(node, set()).add(shapes[i])
            at_node.setdefault(node, []).append(i)
        by_shape.setdefault(shapes[i], []).append(i)
    uf = _UnionFind(len(segs))
    for node, members in at_node.items():
        if len(ways[node]) <= 2:
            for m in members[1:]:
                uf.union(members[0], m)
    for members in by_shape.values():
        for m in members[1:]:
            uf.union(members[0], m)
    return [uf.find(i) for i in range(len(segs))]


def intersection_areas(roadmap: Roadmap, pairs: np.ndarray) -> list[list[int]]:
    """Intersection areas as lists of segment indices, each sorted, ordered by first index."""
    lanes = lane_labels(roadmap)
    n = len(roadmap.segments)
    in_area = np.zeros(n, dtype=bool)
    for i, j in pairs:
        if lanes[i] != lanes[j]:
            in_area[i] = in_area[j] = True
    uf = _UnionFind(n)
    for i, j in pairs:
        if in_area[i] and in_area[j]:
            uf.union(int(i), int(j))
    groups: dict[int, list[int]] = {}
    for i in np.flatnonzero(in_area):
        groups.setdefault(uf.find(int(i)), []).append(int(i))
    return sorted(groups.values(), key=lambda g: g[0])


def _segment_adjacency(roadmap: Roadmap) -> list[list[int]]:
    """Segments sharing a node, as an adjacency list (undirected)."""
    at_node: dict[str, list[int]] = {}
    for i, seg in enumerate(roadmap.segments.values()):
        at_node.setdefault(seg.start, []).append(i)
        at_node.setdefault(seg.end, []).append(i)
    adjacency: list[set[int]] = [set() for _ in roadmap.segments]
    for members in at_node.values():
        for a in members:
            adjacency[a].update(m for m in members if m != a)
    return [sorted(a) for a in adjacency]


def partition_sectors(roadmap: Roadmap, areas: list[list[int]]) -> list[Sector]:
    """Grow one sector around each area by breadth-first search over shared nodes.

    Each segment joins the area nearest to it in number of segments (ties go to the area
    listed first); segments that reach no area form sectors of their own, one per connected
    piece. Sectors are ``S1, S2, ...`` in the order of their areas.
    """
    ids = list(roadmap.segments)
    adjacency = _segment_adjacency(roadmap)
    owner = [-1] * len(ids)
    queue: deque[int] = deque()
    for a, area in enumerate(areas):
        for m in area:
            owner[m] = a
            queue.append(m)
    next_label = len(areas)
    while True:
        while queue:
            cur = queue.popleft()
            for nb in adjacency[cur]:
                if owner[nb] == -1:
                    owner[nb] = owner[cur]
                    queue.append(nb)
        rest = [i for i, o in enumerate(owner) if o == -1]
        if not rest:
            break
        owner[rest[0]] = next_label
        queue.append(rest[0])
        next_label += 1
    members: list[list[str]] = [[] for _ in range(next_label)]
    for i, o in enumerate(owner):
        members[o].append(ids[i])
    return [Sector(f"S{k + 1}", tuple(m)) for k, m in enumerate(members)]


@dataclass(frozen=True)
class SectorViolation:
    """A rule of the sector partition that given sectors break."""

    sector: str | None
    message: str


def check_sectors(
    roadmap: Roadmap, sectors: tuple[Sector, ...] | list[Sector], areas: list[list[int]]
) -> list[SectorViolation]:
    """Check given sectors: every segment in exactly one, at most one area each, no area cut."""
    ids = list(roadmap.segments)
    home: dict[str, str] = {}
    out: list[SectorViolation] = []
    for sec in sectors:
        for sid in sec.segments:
            if sid in home and home[sid] != sec.id:
                out.append(
                    SectorViolation(
                        sec.id,
                        (
                            f"segment {sid!r} is in sectors {home[sid]!r} and {sec.id!r}; "
                            "every segment belongs to exactly one sector"
                        ),
                    )
                )
            elif sid in home:
                out.append(SectorViolation(sec.id, f"segment {sid!r} is listed twice"))
            home.setdefault(sid, sec.id)
    missing = [sid for sid in ids if sid not in home]
    if missing:
        shown = ", ".join(repr(s) for s in missing[:10]) + (" ..." if len(missing) > 10 else "")
        out.append(
            SectorViolation(
                None,
                (
                    f"{len(missing)} segment(s) are in no sector: {shown}; "
                    "add them to a sector or drop `sectors` to have them computed"
                ),
            )
        )
    area_of = {ids[m]: a for a, group in enumerate(areas) for m in group}
    for sec in sectors:
        held = sorted({area_of[s] for s in sec.segments if s in area_of})
        if len(held) > 1:
            out.append(
                SectorViolation(
                    sec.id,
                    (
                        f"sector {sec.id!r} holds {len(held)} intersection areas "
                        f"({_describe_areas(held, areas, ids)}); a sector holds at most one"
                    ),
                )
            )
    for a, group in enumerate(areas):
        homes = sorted({home[ids[m]] for m in group if ids[m] in home})
        if len(homes) > 1:
            out.append(
                SectorViolation(
                    None,
                    (
                        f"intersection area {a + 1} (segments {_short([ids[m] for m in group])}) is cut by "
                        f"the border between sectors {', '.join(repr(h) for h in homes)}; "
                        "an area must lie in one sector"
                    ),
                )
            )
    return out


def _short(names: list[str], limit: int = 6) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _describe_areas(held: list[int], areas: list[list[int]], ids: list[str]) -> str:
    return "; ".join(f"area {a + 1}: {_short([ids[m] for m in areas[a]], 3)}" for a in held)
