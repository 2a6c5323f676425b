"""Random snapshots: AGVs converging on a sector's intersection, for benchmarks and tests.

Each AGV gets a route through the sector (from a segment nothing leads into, along random
successors, to a segment that leads nowhere or out of the sector), cut ``exit_segments``
after the intersection area as the AGV leaves it for the next sector, and a start before the
area (or, with ``start_inside``, anywhere up to the end of the area, so that AGVs may already
be inside conflict zones), at a random segment and offset. AGVs are placed one by one; a place
on the same or a colliding segment as an AGV already placed is drawn again: such a snapshot is
already in conflict at time 0, which says nothing about the methods being compared.

AGVs also stand as they really do on a plant: :func:`queued_snapshot` puts them one behind
another on a lane, a fixed arc length apart, and :func:`merge_snapshot` puts them on the
branches of a merge, close to it. Those draws only keep the discs apart at time 0 (what
:func:`~agvcoord.model.snapshot.build_snapshot` requires), so their AGVs may stand on the same or on
colliding segments: the situations a conflict model has to answer well.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import Precomputed
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, Sector
from agvcoord.model.snapshot import Snapshot, SnapshotFile, build_snapshot

#: Draws of a place for one AGV before the whole snapshot is drawn again.
PLACE_TRIES = 50


def _routes_graph(roadmap: Roadmap, members: set[str]) -> tuple[list[str], dict[str, list[str]]]:
    """Sources (nothing leads into them) and successors, within ``members``."""
    by_start: dict[str, list[str]] = {}
    for sid in members:
        by_start.setdefault(roadmap.segments[sid].start, []).append(sid)
    successors = {sid: sorted(by_start.get(roadmap.segments[sid].end, [])) for sid in members}
    has_pred = {s for succ in successors.values() for s in succ}
    sources = sorted(sid for sid in members if sid not in has_pred)
    return sources, successors


def random_route(
    rng: np.random.Generator,
    sources: list[str],
    successors: dict[str, list[str]],
    max_len: int = 60,
) -> list[str]:
    route = [sources[int(rng.integers(len(sources)))]]
    while successors[route[-1]] and len(route) < max_len:
        nxt = successors[route[-1]]
        step = nxt[int(rng.integers(len(nxt)))]
        if step in route:
            break
        route.append(step)
    return route


def random_snapshot(
    roadmap: Roadmap,
    pre: Precomputed,
    n_agvs: int,
    rng: np.random.Generator,
    sector: str | None = None,
    exit_segments: int = 1,
    max_tries: int = 200,
    start_inside: bool = False,
) -> Snapshot:
    """A snapshot of ``n_agvs`` AGVs converging on the intersection area of a sector.

    With ``start_inside``, an AGV may start on any segment of its route up to the last one in
    the intersection area, not only before the area.

    Raises
    ------
    AgvcoordError
        When no such snapshot was drawn in ``max_tries`` attempts (too many AGVs for the
        approaches of this sector).
    """
    chosen = _sector_of(pre, sector)
    members = set(chosen.segments)
    in_area = _area_segments(pre, members)
    sources, successors = _routes_graph(roadmap, members)
    if not sources:
        raise AgvcoordError(f"sector {chosen.id!r} has no segment where a route could start")
    css = pre.css
    for _ in range(max_tries):
        placed: list[tuple[list[str], float]] = []
        taken: list[str] = []
        for _k in range(n_agvs):
            for _ in range(PLACE_TRIES):
                route = random_route(rng, sources, successors)
                area = _through_area(route, in_area, exit_segments)
                first_area = area[0] if area else len(route)
                last_start = area[1] + 1 if area and start_inside else first_area
                start = int(rng.integers(max(1, last_start)))
                current = route[start]
                if not any(current == t or current in css[t] for t in taken):
                    break
            else:
                break  # this AGV found no free place: start the whole draw again
            taken.append(current)
            offset = float(rng.uniform(0.0, 0.95)) * roadmap.segments[current].length
            placed.append((route[start:], round(offset, 6)))
        else:
            return _snapshot_of(roadmap, pre, chosen, placed)
    raise AgvcoordError(
        f"could not place {n_agvs} AGVs in sector {chosen.id!r} without a conflict at time 0 "
        f"in {max_tries} draws; the sector's approaches are too short for so many"
    )


def _sector_of(pre: Precomputed, sector: str | None) -> Sector:
    """The sector named ``sector``, or the largest one."""
    if sector is None:
        return max(pre.sectors, key=lambda s: len(s.segments))
    for candidate in pre.sectors:
        if candidate.id == sector:
            return candidate
    names = ", ".join(repr(s.id) for s in pre.sectors)
    raise AgvcoordError(f"unknown sector {sector!r}; the roadmap has {names}")


def _area_segments(pre: Precomputed, members: set[str]) -> set[str]:
    """The ids of the segments of ``members`` that lie in an intersection area."""
    return {pre.segment_ids[m] for area in pre.areas for m in area} & members


def _starts(
    roadmap: Roadmap, route: list[str], positions: list[float]
) -> list[tuple[list[str], float]]:
    """Path and offset of an AGV at each arc length ``positions`` [m] along ``route``.

    A position on a segment's end is the start of the next one, since an offset must be
    shorter than the first segment.
    """
    lengths = [roadmap.segments[sid].length for sid in route]
    cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
    starts = []
    for s in positions:
        k = int(np.searchsorted(cumulative, s, side="right")) - 1
        k = min(max(k, 0), len(route) - 1)
        offset = s - float(cumulative[k])
        if offset >= lengths[k] and k + 1 < len(route):
            k, offset = k + 1, 0.0
        offset = min(max(offset, 0.0), float(np.nextafter(lengths[k], 0.0)))
        starts.append((route[k:], offset))
    return starts


def _apart(roadmap: Roadmap, placed: list[tuple[list[str], float]]) -> bool:
    """Whether all centres are at least delta apart (the check of build_snapshot)."""
    centres = np.array([roadmap.segments[path[0]].point_at(off) for path, off in placed])
    gaps = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    return bool(gaps.min() >= roadmap.delta) if len(placed) > 1 else True


def _snapshot_of(
    roadmap: Roadmap, pre: Precomputed, chosen: Sector, placed: list[tuple[list[str], float]]
) -> Snapshot:
    vehicles = [
        {"id": f"agv-{k + 1}", "path": path, "offset": offset}
        for k, (path, offset) in enumerate(placed)
    ]
    spec = SnapshotFile.model_validate(
        {"roadmap": roadmap.source, "sector": chosen.id, "vehicles": vehicles}
    )
    return build_snapshot(
        spec, Document(spec.model_dump(), "<random>"), roadmap, {s.id for s in pre.sectors}
    )


def _through_area(
    route: list[str], in_area: set[str], exit_segments: int
) -> tuple[int, int] | None:
    """Indices of the first and last area segments of ``route``, which is cut in place
    ``exit_segments`` after the last; None when the route misses the area."""
    inside = [i for i, sid in enumerate(route) if sid in in_area]
    if not inside:
        return None
    del route[inside[-1] + 1 + exit_segments :]
    return inside[0], inside[-1]


def queued_snapshot(
    roadmap: Roadmap,
    pre: Precomputed,
    n_agvs: int,
    rng: np.random.Generator,
    sector: str | None = None,
    exit_segments: int = 1,
    max_tries: int = 200,
    spacing: float | None = None,
    queues: int = 1,
    start_inside: bool = False,
) -> Snapshot:
    """A snapshot of AGVs queued one behind another, driving on through the intersection area.

    Each queue stands on one route of the sector (drawn as for :func:`random_snapshot`, cut
    ``exit_segments`` after the intersection area): its leader at a random arc length before
    the area, each follower ``spacing`` behind the one ahead, measured along the route, so a
    queue may span consecutive segments and its AGVs start mid-segment. The ``n_agvs`` AGVs
    are split as evenly as possible over ``queues`` queues on different approaches (their
    routes share no segment before the area, or before the leader if that is farther), the
    first ``n_agvs // queues`` (plus one) AGVs the first queue, leader first: ``agv-1`` leads
    it, ``agv-2`` follows, and so on. With ``start_inside``, a leader may stand anywhere up to
    the end of the area, for layouts whose approaches are too short for a queue.

    Parameters
    ----------
    spacing
        Arc length from one AGV's centre to the next one's [m]; default ``1.5 * delta``.
    queues
        Number of queues, at least 1 and at most ``n_agvs``.

    Raises
    ------
    AgvcoordError
        When ``spacing`` is below delta (the discs would overlap), ``queues`` is out of range,
        or no placement was drawn in ``max_tries`` attempts (approaches too short for the
        queues, or too few separate approaches).
    """
    delta = roadmap.delta
    spacing = 1.5 * delta if spacing is None else spacing
    if not spacing >= delta:
        raise AgvcoordError(
            f"spacing {spacing:g} m is below the diameter delta = {delta:g} m: queued AGVs "
            "would overlap; give a spacing of at least delta"
        )
    if not 1 <= queues <= n_agvs:
        raise AgvcoordError(f"queues must be between 1 and n_agvs = {n_agvs}, not {queues}")
    chosen = _sector_of(pre, sector)
    members = set(chosen.segments)
    in_area = _area_segments(pre, members)
    sources, successors = _routes_graph(roadmap, members)
    if not sources or not in_area:
        raise AgvcoordError(
            f"sector {chosen.id!r} has no route through an intersection area to queue AGVs on"
        )
    sizes = [n_agvs // queues + (1 if q < n_agvs % queues else 0) for q in range(queues)]
    for _ in range(max_tries):
        placed: list[tuple[list[str], float]] = []
        approaches: set[str] = set()
        for size in sizes:
            for _ in range(PLACE_TRIES):
                route = random_route(rng, sources, successors)
                area = _through_area(route, in_area, exit_segments)
                if area is None:
                    continue
                first_area = area[0]
                # The leader stands before the area, or before the end of its last segment.
                ahead = route[: area[1] + 1] if start_inside else route[:first_area]
                entry = sum(roadmap.segments[sid].length for sid in ahead)
                room = entry - (size - 1) * spacing
                if room < 0:
                    continue
                leader = (size - 1) * spacing + float(rng.uniform(0.0, 1.0)) * room
                queue = _starts(roadmap, route, [leader - k * spacing for k in range(size)])
                # Its approach: the route up to the area, or up to the leader inside it.
                lane = set(route[: max(first_area, len(route) - len(queue[0][0]) + 1)])
                if not approaches & lane and _apart(roadmap, placed + queue):
                    break
            else:
                break  # no room for this queue: start the whole draw again
            placed += queue
            approaches |= lane
        else:
            return _snapshot_of(roadmap, pre, chosen, placed)
    raise AgvcoordError(
        f"could not queue {n_agvs} AGVs in {queues} queue(s) {spacing:g} m apart in sector "
        f"{chosen.id!r} in {max_tries} draws; the approaches are too short or too few, give "
        "fewer AGVs, more queues or a smaller spacing"
    )


def merge_nodes(roadmap: Roadmap, segments: Iterable[str]) -> list[str]:
    """The merges among ``segments``: nodes where two or more of them end and one leaves."""
    ending: dict[str, int] = {}
    leaving: dict[str, int] = {}
    for sid in segments:
        seg = roadmap.segments[sid]
        ending[seg.end] = ending.get(seg.end, 0) + 1
        leaving[seg.start] = leaving.get(seg.start, 0) + 1
    return sorted(n for n, count in ending.items() if count >= 2 and leaving.get(n) == 1)


def merge_snapshot(
    roadmap: Roadmap,
    pre: Precomputed,
    n_agvs: int,
    rng: np.random.Generator,
    sector: str | None = None,
    exit_segments: int = 1,
    max_tries: int = 200,
    reach: float | None = None,
) -> Snapshot:
    """A snapshot of AGVs approaching one merge of the sector from its branches.

    A merge (see :func:`merge_nodes`) is drawn, and a route on from it (the segment that
    leaves, then random successors, cut ``exit_segments`` after the intersection area, or
    after the leaving segment when the area is behind). Each AGV is put on a branch, at least
    two branches used when there are two AGVs or more, and at a random arc length of at most
    ``reach`` before the merge along a random chain of segments into that branch; AGVs on one
    branch are at least delta apart along it, and all discs at least delta apart.

    Parameters
    ----------
    reach
        Largest distance to the merge along a branch [m]; default ``10 * delta``.

    Raises
    ------
    AgvcoordError
        When the sector has no merge, or no placement was drawn in ``max_tries`` attempts
        (branches too short for so many AGVs).
    """
    delta = roadmap.delta
    reach = 10.0 * delta if reach is None else reach
    chosen = _sector_of(pre, sector)
    members = set(chosen.segments)
    merges = merge_nodes(roadmap, chosen.segments)
    if not merges:
        raise AgvcoordError(
            f"sector {chosen.id!r} has no merge (a node where two or more segments end and "
            "one leaves)"
        )
    in_area = _area_segments(pre, members)
    _, successors = _routes_graph(roadmap, members)
    ending: dict[str, list[str]] = {}
    for sid in sorted(members):
        ending.setdefault(roadmap.segments[sid].end, []).append(sid)
    for _ in range(max_tries):
        node = merges[int(rng.integers(len(merges)))]
        leaving = next(s for s in sorted(members) if roadmap.segments[s].start == node)
        after = random_route(rng, [leaving], successors)
        if _through_area(after, in_area, exit_segments) is None:
            del after[1 + exit_segments :]
        branches = ending[node]
        order = [int(b) for b in rng.permutation(len(branches))]
        choice = order[: min(2, n_agvs)] + [
            int(rng.integers(len(branches))) for _ in range(n_agvs - min(2, n_agvs))
        ]
        placed: list[tuple[list[str], float]] = []
        for b, branch in enumerate(branches):
            count = choice.count(b)
            if not count:
                continue
            chain = [branch]
            length = roadmap.segments[branch].length
            while length < reach:
                into = ending.get(roadmap.segments[chain[0]].start, [])
                back = [s for s in into if s not in chain and s not in after]
                if not back:
                    break
                chain.insert(0, back[int(rng.integers(len(back)))])
                length += roadmap.segments[chain[0]].length
            span = min(reach, length)
            free = span - (count - 1) * delta
            if free <= 0:
                break
            # Distances to the merge with gaps of at least delta: sorted uniform draws in the
            # free length, each pushed back by delta per AGV ahead of it.
            ahead = np.sort(rng.uniform(0.0, free, size=count)) + delta * np.arange(count)
            positions = [length - float(x) for x in ahead]
            placed += _starts(roadmap, chain + after, positions)
        else:
            if _apart(roadmap, placed):
                return _snapshot_of(roadmap, pre, chosen, placed)
    raise AgvcoordError(
        f"could not place {n_agvs} AGVs before a merge of sector {chosen.id!r}, within "
        f"{reach:g} m and at least delta apart, in {max_tries} draws; give fewer AGVs or a "
        "longer reach"
    )
