"""Random snapshots: AGVs converging on a sector's intersection, for benchmarks and tests.

Each AGV gets a route through the sector (from a segment nothing leads into, along random
successors, to a segment that leads nowhere or out of the sector), cut ``exit_segments``
after the intersection area as the AGV leaves it for the next sector, and a start before the
area (or, with ``start_inside``, anywhere up to the end of the area, so that AGVs may already
be inside conflict zones), at a random segment and offset. AGVs are placed one by one; a place
on the same or a colliding segment as an AGV already placed is drawn again: such a snapshot is
already in conflict at time 0, which says nothing about the methods being compared.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agvcoord.documents import Document
from agvcoord.errors import AgvcoordError
from agvcoord.precompute import Precomputed
from agvcoord.roadmap import Roadmap
from agvcoord.snapshot import Snapshot, SnapshotFile, build_snapshot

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
    sectors = {s.id: s for s in pre.sectors}
    chosen = (
        sectors[sector] if sector is not None else max(pre.sectors, key=lambda s: len(s.segments))
    )
    members = set(chosen.segments)
    in_area = {pre.segment_ids[m] for area in pre.areas for m in area} & members
    sources, successors = _routes_graph(roadmap, members)
    if not sources:
        raise AgvcoordError(f"sector {chosen.id!r} has no segment where a route could start")
    css = pre.css
    for _ in range(max_tries):
        vehicles: list[dict[str, Any]] = []
        taken: list[str] = []
        for k in range(n_agvs):
            for _ in range(PLACE_TRIES):
                route = random_route(rng, sources, successors)
                inside = [i for i, sid in enumerate(route) if sid in in_area]
                if inside:
                    route = route[: inside[-1] + 1 + exit_segments]
                first_area = inside[0] if inside else len(route)
                last_start = inside[-1] + 1 if inside and start_inside else first_area
                start = int(rng.integers(max(1, last_start)))
                current = route[start]
                if not any(current == t or current in css[t] for t in taken):
                    break
            else:
                break  # this AGV found no free place: start the whole draw again
            taken.append(current)
            offset = float(rng.uniform(0.0, 0.95)) * roadmap.segments[current].length
            vehicles.append(
                {"id": f"agv-{k + 1}", "path": route[start:], "offset": round(offset, 6)}
            )
        else:
            spec = SnapshotFile.model_validate(
                {"roadmap": roadmap.source, "sector": chosen.id, "vehicles": vehicles}
            )
            return build_snapshot(
                spec, Document(spec.model_dump(), "<random>"), roadmap, set(sectors)
            )
    raise AgvcoordError(
        f"could not place {n_agvs} AGVs in sector {chosen.id!r} without a conflict at time 0 "
        f"in {max_tries} draws; the sector's approaches are too short for so many"
    )
