"""Lanes, intersection areas and the sector partition (paper section 2, eq. 2).

A *lane* is a maximal chain of segments through nodes where the roadmap does not branch
(nodes where segments of at most two distinct geometries meet), together with the reverse
segments of a two-way lane. Consecutive segments of a lane share a node and so collide; that is expected
and does not make an intersection. A segment is in an *intersection area* when a part of it comes
within ``delta`` of a segment of another lane; an area is the cluster of such parts within
``delta`` of each other (:mod:`agvcoord.geometry.parts`), widened to whole segments. A *sector* holds at most one area, every segment lies in exactly one sector, and
no area is cut by a sector border.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from agvcoord.model.roadmap import Roadmap, Sector


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of ``n`` vertices joined by edges ``a[k]-b[k]``: for each vertex
    the smallest vertex of its component."""
    graph = sparse.coo_matrix((np.ones(len(a), dtype=np.int32), (a, b)), shape=(n, n)).tocsr()
    _, label = csgraph.connected_components(graph, directed=False)
    smallest = np.full(label.max() + 1 if n else 0, n, dtype=np.intp)
    np.minimum.at(smallest, label, np.arange(n))
    return smallest[label]


def shape_ids(roadmap: Roadmap) -> np.ndarray:
    """One id per distinct geometry, the same for both directions of a two-way lane."""
    points = [seg.points for seg in roadmap.segments.values()]
    ids = np.empty(len(points), dtype=np.intp)
    sizes = np.array([len(p) for p in points], dtype=np.intp)
    offset = 0
    for size in np.unique(sizes):
        members = np.flatnonzero(sizes == size)
        # Flattened vertex lists, -0.0 made 0.0 so that equal coordinates compare equal bitwise.
        forward = np.stack([points[k] for k in members]).reshape(len(members), -1) + 0.0
        backward = np.stack([points[k][::-1] for k in members]).reshape(len(members), -1) + 0.0
        # The lexicographically smaller of the two directions, as tuples compare.
        differ = forward != backward
        first = differ.argmax(axis=1)
        rows = np.arange(len(members))
        flip = differ.any(axis=1) & (backward[rows, first] < forward[rows, first])
        canonical = np.where(flip[:, None], backward, forward)
        _, inverse = np.unique(canonical, axis=0, return_inverse=True)
        ids[members] = offset + inverse.reshape(-1)
        offset += int(inverse.max()) + 1
    return ids


def lane_labels(roadmap: Roadmap) -> list[int]:
    """A lane label per segment (index order of ``roadmap.segments``): its lane's first segment.

    Branching is judged by geometry, not by node ids: two routes between the same two nodes
    (a bypass, two aisles) branch where they part, while the two segments of a two-way lane
    have the same geometry and are one lane.
    """
    n = len(roadmap.segments)
    if n == 0:
        return []
    shape = shape_ids(roadmap)
    row = {node: r for r, node in enumerate(roadmap.nodes)}
    segs = roadmap.segments.values()
    ends = np.array([(row[seg.start], row[seg.end]) for seg in segs], dtype=np.intp)
    # Every (node, segment) incidence; a node joins its segments into one lane when at most
    # two distinct geometries meet there.
    node = ends.T.reshape(-1)
    member = np.tile(np.arange(n), 2)
    ways = np.unique(np.stack([node, shape[member]], axis=1), axis=0)[:, 0]
    plain = np.bincount(ways, minlength=len(row)) <= 2
    at_plain = plain[node]
    # Vertices: segments, then one per node, then one per geometry; edges join a segment to
    # its non-branching nodes and to its geometry.
    a = np.concatenate([member[at_plain], np.arange(n)])
    b = np.concatenate([n + node[at_plain], n + len(row) + shape])
    return _components(n + len(row) + int(shape.max()) + 1, a, b)[:n].tolist()


def intersection_areas(roadmap: Roadmap, pairs: np.ndarray) -> list[list[int]]:
    """Intersection areas as lists of segment indices, each sorted, ordered by first index.

    The areas of the colliding parts (:mod:`agvcoord.geometry.parts`), each widened to the
    whole segments holding its parts; a segment holding parts of two areas joins them.
    """
    from agvcoord.geometry.parts import roadmap_parts, segment_areas

    return segment_areas(len(roadmap.segments), roadmap_parts(roadmap, pairs))


def _segments_at_nodes(roadmap: Roadmap) -> tuple[list[list[int]], list[tuple[int, int]]]:
    """For every node the segments that start or end there, and every segment's two nodes."""
    row = {node: r for r, node in enumerate(roadmap.nodes)}
    at_node: list[list[int]] = [[] for _ in row]
    ends: list[tuple[int, int]] = []
    for i, seg in enumerate(roadmap.segments.values()):
        a, b = row[seg.start], row[seg.end]
        at_node[a].append(i)
        if b != a:
            at_node[b].append(i)
        ends.append((a, b))
    return at_node, ends


def partition_sectors(
    roadmap: Roadmap, areas: list[list[int]], reach: float | None = None
) -> list[Sector]:
    """Grow one sector around each area by breadth-first search over shared nodes.

    Each segment joins the area nearest to it in number of segments (ties go to the area
    listed first); segments that reach no area form sectors of their own, one per connected
    piece. Sectors are ``S1, S2, ...`` in the order of their areas.

    With ``reach`` [m], a sector ends where its lanes get farther than that from its area:
    each segment joins the area nearest to it in path length if its nearer end is within
    ``reach`` of it, and the rest form sectors without an area, one per connected piece.
    """
    if reach is not None:
        return _partition_within(roadmap, areas, reach)
    ids = list(roadmap.segments)
    at_node, ends = _segments_at_nodes(roadmap)
    owner = [-1] * len(ids)
    queue: deque[int] = deque()
    for a, area in enumerate(areas):
        for m in area:
            owner[m] = a
            queue.append(m)
    next_label = len(areas)
    unowned = 0  # every segment before this one has an owner
    while True:
        while queue:
            cur = queue.popleft()
            start, end = ends[cur]
            # The neighbours without an owner, in index order (segments sharing a node).
            fresh = [m for m in at_node[start] if owner[m] == -1]
            if end != start:
                fresh += [m for m in at_node[end] if owner[m] == -1]
            if fresh:
                label = owner[cur]
                for nb in sorted(set(fresh)):
                    owner[nb] = label
                    queue.append(nb)
        while unowned < len(ids) and owner[unowned] != -1:
            unowned += 1
        if unowned == len(ids):
            break
        owner[unowned] = next_label
        queue.append(unowned)
        next_label += 1
    members: list[list[str]] = [[] for _ in range(next_label)]
    for i, o in enumerate(owner):
        members[o].append(ids[i])
    return [Sector(f"S{k + 1}", tuple(m)) for k, m in enumerate(members)]


def _partition_within(roadmap: Roadmap, areas: list[list[int]], reach: float) -> list[Sector]:
    """:func:`partition_sectors` with a ``reach``: nearest area by path length (Dijkstra from
    every area's nodes at once), up to ``reach`` from it."""
    ids = list(roadmap.segments)
    n = len(ids)
    row = {node: r for r, node in enumerate(roadmap.nodes)}
    ends = np.array(
        [(row[seg.start], row[seg.end]) for seg in roadmap.segments.values()], dtype=np.intp
    ).reshape(-1, 2)
    length = np.fromiter((seg.length for seg in roadmap.segments.values()), float, count=n)
    owner = np.full(n, -1, dtype=np.intp)
    node_area = np.full(len(row), -1, dtype=np.intp)
    for a, area in enumerate(areas):
        owner[area] = a
        for node in ends[area].ravel().tolist():
            if node_area[node] == -1:
                node_area[node] = a
    sources = np.flatnonzero(node_area >= 0)
    free = np.flatnonzero(owner == -1)
    if len(sources) and len(free):
        graph = sparse.coo_matrix(
            (length, (ends[:, 0], ends[:, 1])), shape=(len(row), len(row))
        ).tocsr()
        dist, _, nearest = csgraph.dijkstra(
            graph, directed=False, indices=sources, min_only=True, return_predecessors=True
        )
        a, b = ends[free, 0], ends[free, 1]
        near = np.where(dist[a] <= dist[b], a, b)
        within = dist[near] <= reach
        owner[free[within]] = node_area[nearest[near[within]]]
    # The rest: one sector per connected piece of segments left without an area.
    rest = np.flatnonzero(owner == -1)
    sectors_of_areas = [[ids[m] for m in np.flatnonzero(owner == a)] for a in range(len(areas))]
    pieces: list[list[str]] = []
    if len(rest):
        graph = sparse.coo_matrix(
            (np.ones(len(rest)), (ends[rest, 0], ends[rest, 1])), shape=(len(row), len(row))
        )
        _, label = csgraph.connected_components(graph.tocsr(), directed=False)
        groups: dict[int, list[str]] = {}
        for m in rest.tolist():
            groups.setdefault(int(label[ends[m, 0]]), []).append(ids[m])
        pieces = list(groups.values())
    members = sectors_of_areas + pieces
    return [Sector(f"S{k + 1}", tuple(m)) for k, m in enumerate(members)]


def partition_around(
    roadmap: Roadmap, areas: list[list[int]], given: list[Sector], reach: float | None = None
) -> list[Sector]:
    """The ``given`` sectors (openTCS blocks, say) and, for every segment they leave out,
    sectors grown as :func:`partition_sectors` grows them, numbered ``S1, S2, ...`` (skipping
    the given ids).

    The result is checked like any given sectors (:func:`check_sectors`) by whoever uses it.
    """
    taken = {sid for sec in given for sid in sec.segments}
    rest = {sid: seg for sid, seg in roadmap.segments.items() if sid not in taken}
    if not rest:
        return list(given)
    ids = list(roadmap.segments)
    row = {sid: r for r, sid in enumerate(rest)}
    inner = [[row[ids[m]] for m in area if ids[m] in row] for area in areas]
    sub = dataclasses.replace(roadmap, segments=rest, sectors=None)
    grown = partition_sectors(sub, [a for a in inner if a], reach)
    names = {sec.id for sec in given}
    out, k = list(given), 0
    for sec in grown:
        k += 1
        while f"S{k}" in names:
            k += 1
        out.append(Sector(f"S{k}", sec.segments))
    return out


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
