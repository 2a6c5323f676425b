"""Collision segment sets (paper eq. 1).

Two segments collide when their geometries come within ``delta`` of each other: the traces of
two discs of diameter ``delta`` centred on them overlap. A spatial index (shapely's STRtree)
keeps this near-linear in the number of segments instead of all pairs.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import shapely

from agvcoord.roadmap import Roadmap


def segment_geometries(roadmap: Roadmap) -> list[shapely.LineString]:
    return [shapely.LineString(seg.points) for seg in roadmap.segments.values()]


def collision_pairs(roadmap: Roadmap) -> np.ndarray:
    """Every colliding pair of distinct segments, as indices into ``roadmap.segments``.

    Returns
    -------
    An ``(n, 2)`` int array with ``i < j`` in each row, rows sorted.
    """
    geoms = segment_geometries(roadmap)
    tree = shapely.STRtree(geoms)
    left, right = tree.query(geoms, predicate="dwithin", distance=roadmap.delta)
    keep = left < right
    pairs = np.stack([left[keep], right[keep]], axis=1).astype(np.int64)
    if len(pairs) == 0:
        return pairs.reshape(0, 2)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]


def collision_sets(ids: list[str], pairs: Iterable[tuple[int, int]]) -> dict[str, frozenset[str]]:
    """CSS(p) for every segment id, from index pairs."""
    sets: dict[str, set[str]] = {sid: set() for sid in ids}
    for i, j in pairs:
        sets[ids[i]].add(ids[j])
        sets[ids[j]].add(ids[i])
    return {sid: frozenset(s) for sid, s in sets.items()}
