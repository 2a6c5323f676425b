"""Collision segment sets (paper eq. 1).

Two segments collide when their geometries come within ``delta`` of each other: the traces of
two discs of diameter ``delta`` centred on them overlap. A spatial index (shapely's STRtree)
keeps this near-linear in the number of segments instead of all pairs.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from agvcoord.model.roadmap import Roadmap


def segment_geometries(roadmap: Roadmap) -> np.ndarray:
    """The segments' polylines as an array of shapely LineStrings, built in one call."""
    import shapely

    points = [seg.points for seg in roadmap.segments.values()]
    if not points:
        return np.empty(0, dtype=object)
    sizes = np.fromiter((len(p) for p in points), dtype=np.intp, count=len(points))
    return shapely.linestrings(
        np.concatenate(points), indices=np.repeat(np.arange(len(points)), sizes)
    )


def collision_pairs(roadmap: Roadmap) -> np.ndarray:
    """Every colliding pair of distinct segments, as indices into ``roadmap.segments``.

    Returns
    -------
    An ``(n, 2)`` int array with ``i < j`` in each row, rows sorted.
    """
    import shapely  # here, not at the top: `solve` needs only collision_sets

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
    """CSS(p) for every segment id, from index pairs (an ``(n, 2)`` array is fastest)."""
    if not isinstance(pairs, np.ndarray):
        pairs = np.array(list(pairs), dtype=np.int64)
    pairs = pairs.reshape(-1, 2)
    # Both directions of every pair, grouped by their first segment.
    first = np.concatenate([pairs[:, 0], pairs[:, 1]])
    other = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(first, kind="stable")
    bounds = np.searchsorted(first[order], np.arange(len(ids) + 1)).tolist()
    names = np.array(ids, dtype=object)[other[order]].tolist()
    return {sid: frozenset(names[bounds[k] : bounds[k + 1]]) for k, sid in enumerate(ids)}
