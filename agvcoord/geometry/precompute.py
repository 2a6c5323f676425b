"""Offline precomputation: collision sets, intersection areas and sectors of a roadmap."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from agvcoord.errors import Problem, RoadmapError
from agvcoord.model.roadmap import Roadmap, Sector

if TYPE_CHECKING:
    from agvcoord.geometry.parts import Parts


@dataclass
class Precomputed:
    """What ``precompute`` derives from a roadmap; what the cache file stores.

    Attributes
    ----------
    pairs
        Colliding segment pairs as indices into ``segment_ids``, ``i < j``.
    areas
        Intersection areas as lists of segment indices (:mod:`agvcoord.geometry.parts`).
    sectors_source
        ``"given"`` when the sectors came from the roadmap or a sectors file, else ``"computed"``.
    seconds
        Time the computation took [s] (0 for a precomputation read from a cache).
    timings
        The same split by step [s]: ``collision_pairs``, ``intersection_areas``, ``sectors``.
    """

    roadmap_hash: str
    sectors_hash: str | None
    delta: float
    segment_ids: list[str]
    pairs: np.ndarray
    areas: list[list[int]]
    sectors: list[Sector]
    sectors_source: str
    seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)
    #: The colliding parts the areas came from (not kept in a cache file).
    parts: Parts | None = field(default=None, repr=False)
    _css: dict[str, frozenset[str]] | None = field(default=None, repr=False)

    @property
    def css(self) -> dict[str, frozenset[str]]:
        """CSS(p) for every segment id (paper eq. 1)."""
        if self._css is None:
            from agvcoord.geometry.collision import collision_sets

            self._css = collision_sets(self.segment_ids, self.pairs)
        return self._css

    def sector_of(self) -> dict[str, str]:
        return {sid: sec.id for sec in self.sectors for sid in sec.segments}

    def joined(self) -> int:
        """How many segments hold parts of two areas and join them into one (none once a
        roadmap is split at area borders; 0 when the parts are not known)."""
        if self.parts is None:
            return 0
        from agvcoord.geometry.parts import joined_areas

        return joined_areas(len(self.segment_ids), self.parts)

    def sector_table(self, roadmap: Roadmap) -> list[dict[str, object]]:
        """Every sector: id, its area (numbered from 1 as messages name them, or None),
        segment ids, length and the length of its area's segments [m]."""
        area_of = {m: a for a, members in enumerate(self.areas) for m in members}
        index = {sid: i for i, sid in enumerate(self.segment_ids)}
        out: list[dict[str, object]] = []
        for sec in self.sectors:
            rows = [index[sid] for sid in sec.segments]
            held = sorted({area_of[r] for r in rows if r in area_of})
            lengths = [roadmap.segments[sid].length for sid in sec.segments]
            out.append(
                {
                    "id": sec.id,
                    "area": held[0] + 1 if len(held) == 1 else None,
                    "segments": list(sec.segments),
                    "length": round(sum(lengths), 6),
                    "area_length": round(
                        sum(x for r, x in zip(rows, lengths, strict=True) if r in area_of), 6
                    ),
                }
            )
        return out

    def summary(self) -> dict[str, object]:
        return {
            "segments": len(self.segment_ids),
            "collision_pairs": len(self.pairs),
            "intersection_areas": len(self.areas),
            "sectors": len(self.sectors),
            "sectors_source": self.sectors_source,
            "seconds": round(self.seconds, 6),
        }


#: The steps of :func:`precompute`, in order, as ``progress`` names them.
STEPS = ("collision pairs", "intersection areas", "sectors")


def precompute(
    roadmap: Roadmap,
    progress: Callable[[str], None] | None = None,
    reach: float | None = None,
) -> Precomputed:
    """Compute CSS, intersection areas and the sector partition (or check the given one).

    Parameters
    ----------
    progress
        Called with the name of each step of :data:`STEPS` as it begins.
    reach
        Bound on a computed sector's extent: how far from its area its lanes reach [m]
        (:func:`agvcoord.geometry.sectors.partition_sectors`); None, unbounded.

    Raises
    ------
    RoadmapError
        When the roadmap gives sectors that break the partition rules.
    """
    # Imported here: shapely and scipy's graph routines are for precomputing, and `solve`
    # with a cache should not pay for loading them.
    from agvcoord.geometry.collision import collision_pairs
    from agvcoord.geometry.parts import roadmap_parts, segment_areas
    from agvcoord.geometry.sectors import check_sectors, partition_sectors

    timings: dict[str, float] = {}
    start = clock = time.perf_counter()

    def step(name: str, key: str | None = None) -> None:
        nonlocal clock
        now = time.perf_counter()
        if key is not None:
            timings[key] = now - clock
        clock = now
        if progress is not None and name:
            progress(name)

    step(STEPS[0])
    pairs = collision_pairs(roadmap)
    step(STEPS[1], "collision_pairs")
    parts = roadmap_parts(roadmap, pairs)
    areas = segment_areas(len(roadmap.segments), parts)
    step(STEPS[2], "intersection_areas")
    if roadmap.sectors is not None:
        violations = check_sectors(roadmap, roadmap.sectors, areas)
        if violations:
            index = {sec.id: i for i, sec in enumerate(roadmap.sectors)}
            origin = roadmap.sectors_source or roadmap.source
            raise RoadmapError(
                [
                    Problem(
                        origin,
                        f"sectors[{index[v.sector]}]" if v.sector in index else "sectors",
                        v.message,
                    )
                    for v in violations
                ]
            )
        sectors, source = list(roadmap.sectors), "given"
    else:
        sectors, source = partition_sectors(roadmap, areas, reach), "computed"
    step("", "sectors")
    return Precomputed(
        roadmap_hash=roadmap.content_hash,
        sectors_hash=roadmap.sectors_hash,
        delta=roadmap.delta,
        segment_ids=list(roadmap.segments),
        pairs=pairs,
        areas=areas,
        sectors=sectors,
        sectors_source=source,
        seconds=time.perf_counter() - start,
        timings=timings,
        parts=parts,
    )
