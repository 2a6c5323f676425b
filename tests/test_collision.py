"""Collision segment sets (paper eq. 1), checked against two independent computations.

The package finds colliding pairs with shapely's STRtree (``dwithin``). Here the same pairs
are computed by brute force over all pairs, once with ``shapely.distance`` and once with a
pure-numpy polyline distance written for these tests, on the samples, on hand cases with
known answers and on random roadmaps.
"""

from __future__ import annotations

from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.geometry.collision import collision_pairs, collision_sets
from agvcoord.io.files import read_roadmap
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, RoadmapFile, build_roadmap

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
SAMPLE_NAMES = ["crossing-4way", "tjunction", "merge"]

#: Pairs whose numpy distance is this close to delta are not compared with numpy: the two
#: computations may round a tie differently [m].
TIE = 1e-9


def make_roadmap(
    nodes: dict[str, tuple[float, float]],
    segments: list[dict[str, Any]],
    delta: float = 1.0,
) -> Roadmap:
    data = {
        "vehicle": {"diameter": delta, "v_min": 0.2, "v_max": 1.5},
        "nodes": [{"id": k, "x": float(x), "y": float(y)} for k, (x, y) in nodes.items()],
        "segments": segments,
    }
    return build_roadmap(RoadmapFile.model_validate(data), Document(data, "<test>"))


def named_pairs(roadmap: Roadmap) -> set[frozenset[str]]:
    ids = list(roadmap.segments)
    return {frozenset((ids[i], ids[j])) for i, j in collision_pairs(roadmap).tolist()}


# --- independent computations ------------------------------------------------------------


def brute_force_shapely(roadmap: Roadmap) -> set[tuple[int, int]]:
    geoms = [shapely.LineString(seg.points) for seg in roadmap.segments.values()]
    return {
        (i, j)
        for i, j in combinations(range(len(geoms)), 2)
        if shapely.distance(geoms[i], geoms[j]) <= roadmap.delta
    }


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` (shape ``(..., 2)``) to the segments ``a``-``b``."""
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def polyline_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Distance between two polylines (vertex arrays), from their straight pieces.

    Two pieces are 0 apart when they cross properly; otherwise their distance is the least
    distance of an end point of one to the other (touching and collinear overlaps give 0
    there).
    """
    a, b = p[:-1][:, None, :], p[1:][:, None, :]
    c, d = q[:-1][None, :, :], q[1:][None, :, :]
    a, b, c, d = np.broadcast_arrays(a, b, c, d)
    ends = np.minimum.reduce(
        [
            point_segment_distance(a, c, d),
            point_segment_distance(b, c, d),
            point_segment_distance(c, a, b),
            point_segment_distance(d, a, b),
        ]
    )
    crossing = (_cross(a, b, c) * _cross(a, b, d) < 0) & (_cross(c, d, a) * _cross(c, d, b) < 0)
    return float(np.where(crossing, 0.0, ends).min())


def numpy_distances(roadmap: Roadmap) -> dict[tuple[int, int], float]:
    pts = [seg.points for seg in roadmap.segments.values()]
    return {(i, j): polyline_distance(pts[i], pts[j]) for i, j in combinations(range(len(pts)), 2)}


def assert_matches_numpy(roadmap: Roadmap, found: set[tuple[int, int]]) -> None:
    ids = list(roadmap.segments)
    for (i, j), dist in numpy_distances(roadmap).items():
        if dist < roadmap.delta - TIE:
            assert (i, j) in found, f"{ids[i]}, {ids[j]} are {dist} apart but not found"
        elif dist > roadmap.delta + TIE:
            assert (i, j) not in found, f"{ids[i]}, {ids[j]} are {dist} apart but found"


# --- the distance helper itself -----------------------------------------------------------


def test_polyline_distance_helper_on_known_values() -> None:
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    assert polyline_distance(square, np.array([[5.5, -2.0], [5.5, 6.0]])) == pytest.approx(1.5)
    assert polyline_distance(square, np.array([[2.0, -1.0], [2.0, 1.0]])) == 0.0  # crossing
    assert polyline_distance(square, np.array([[6.0, 7.0], [9.0, 11.0]])) == pytest.approx(
        np.hypot(2.0, 3.0)
    )
    collinear = np.array([[6.0, 0.0], [9.0, 0.0]])
    assert polyline_distance(square, collinear) == pytest.approx(2.0)
    for p, q in [(square, collinear), (collinear, square)]:
        assert polyline_distance(p, q) == pytest.approx(
            shapely.distance(shapely.LineString(p), shapely.LineString(q))
        )


# --- samples -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_pairs_match_brute_force(name: str) -> None:
    roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
    pairs = collision_pairs(roadmap)
    found = {(int(i), int(j)) for i, j in pairs}
    assert found == brute_force_shapely(roadmap)
    assert_matches_numpy(roadmap, found)
    assert len(found) == len(pairs), "duplicate rows"


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_pairs_are_ordered_index_rows(name: str) -> None:
    roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
    pairs = collision_pairs(roadmap)
    assert pairs.dtype.kind == "i" and pairs.shape[1] == 2
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert pairs.tolist() == sorted(pairs.tolist())


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_collision_sets_are_symmetric_and_match_pairs(name: str) -> None:
    roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
    ids = list(roadmap.segments)
    pairs = collision_pairs(roadmap)
    css = collision_sets(ids, map(tuple, pairs.tolist()))
    assert set(css) == set(ids)
    expected = {sid: set() for sid in ids}
    for i, j in brute_force_shapely(roadmap):
        expected[ids[i]].add(ids[j])
        expected[ids[j]].add(ids[i])
    assert {k: set(v) for k, v in css.items()} == expected
    for p, others in css.items():
        assert p not in others
        for q in others:
            assert p in css[q]


def test_crossing_sample_known_pairs() -> None:
    roadmap = read_roadmap(SAMPLES / "crossing-4way" / "roadmap.yaml")
    css = collision_sets(list(roadmap.segments), map(tuple, collision_pairs(roadmap).tolist()))
    # The middle segment of each lane comes within delta of both crossing lanes.
    assert css["e3"] == {"e2", "e4", "n2", "n3", "s3", "s4"}
    # Approaches are 2.5 m from the crossing lanes: only their lane neighbour.
    assert css["e1"] == {"e2"}
    assert css["n5"] == {"n4"}


# --- hand cases ----------------------------------------------------------------------------


@pytest.mark.parametrize("delta", [1.0, 0.8, 0.25])
def test_parallel_lanes_exactly_delta_apart_collide(delta: float) -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (10, 0), "C": (0, delta), "D": (10, delta)},
        [{"id": "low", "from": "A", "to": "B"}, {"id": "high", "from": "C", "to": "D"}],
        delta,
    )
    assert named_pairs(roadmap) == {frozenset(("low", "high"))}


@pytest.mark.parametrize("delta", [1.0, 0.8, 0.25])
def test_parallel_lanes_just_over_delta_apart_do_not_collide(delta: float) -> None:
    gap = delta + 1e-9
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (10, 0), "C": (0, gap), "D": (10, gap)},
        [{"id": "low", "from": "A", "to": "B"}, {"id": "high", "from": "C", "to": "D"}],
        delta,
    )
    assert named_pairs(roadmap) == set()
    assert collision_pairs(roadmap).shape == (0, 2)


def test_crossing_segments_collide() -> None:
    roadmap = make_roadmap(
        {"A": (-5, 0), "B": (5, 0), "C": (0, -5), "D": (0, 5), "E": (20, 20), "F": (30, 20)},
        [
            {"id": "ab", "from": "A", "to": "B"},
            {"id": "cd", "from": "C", "to": "D"},
            {"id": "far", "from": "E", "to": "F"},
        ],
    )
    assert named_pairs(roadmap) == {frozenset(("ab", "cd"))}


def test_two_way_lane_segments_collide() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (6, 0)},
        [{"id": "ab", "from": "A", "to": "B"}, {"id": "ba", "from": "B", "to": "A"}],
    )
    assert named_pairs(roadmap) == {frozenset(("ab", "ba"))}


def test_two_way_polyline_lane_segments_collide() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (6, 6)},
        [
            {"id": "ab", "from": "A", "to": "B", "via": [[6.0, 0.0]]},
            {"id": "ba", "from": "B", "to": "A", "via": [[6.0, 0.0]]},
        ],
    )
    assert named_pairs(roadmap) == {frozenset(("ab", "ba"))}


def test_consecutive_segments_of_a_lane_collide() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (5, 0), "C": (10, 0), "D": (15, 0)},
        [
            {"id": "s1", "from": "A", "to": "B"},
            {"id": "s2", "from": "B", "to": "C"},
            {"id": "s3", "from": "C", "to": "D"},
        ],
    )
    # s1 and s3 are 5 m apart: only neighbours collide.
    assert named_pairs(roadmap) == {frozenset(("s1", "s2")), frozenset(("s2", "s3"))}


def test_polyline_is_judged_by_its_shape_not_its_chord() -> None:
    # The chord A-B passes through (5, 5); the polyline via (0, 10) stays 5 m from it.
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (10, 10), "C": (5, 5), "D": (5.5, 5.5)},
        [
            {"id": "bend", "from": "A", "to": "B", "via": [[0.0, 10.0]]},
            {"id": "dot", "from": "C", "to": "D"},
        ],
    )
    assert named_pairs(roadmap) == set()


def test_polyline_corner_within_delta_collides() -> None:
    # The bend's corner (4, 0) is 0.9 m from the post at x = 4.9; its end nodes are far.
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (4, 4), "C": (4.9, -3), "D": (4.9, 0)},
        [
            {"id": "bend", "from": "A", "to": "B", "via": [[4.0, 0.0]]},
            {"id": "post", "from": "C", "to": "D"},
        ],
    )
    assert named_pairs(roadmap) == {frozenset(("bend", "post"))}
    far = make_roadmap(
        {"A": (0, 0), "B": (4, 4), "C": (5.1, -3), "D": (5.1, 0)},
        [
            {"id": "bend", "from": "A", "to": "B", "via": [[4.0, 0.0]]},
            {"id": "post", "from": "C", "to": "D"},
        ],
    )
    assert named_pairs(far) == set()


def test_single_segment_has_no_pairs() -> None:
    roadmap = make_roadmap({"A": (0, 0), "B": (1, 0)}, [{"id": "s", "from": "A", "to": "B"}])
    assert collision_pairs(roadmap).shape == (0, 2)
    assert collision_sets(["s"], []) == {"s": frozenset()}


# --- random roadmaps -----------------------------------------------------------------------

# Coordinates on a quarter-metre grid: exact ties at delta, touching and collinear pieces
# are common, which is where a spatial index and a brute force are most likely to differ.
coordinate = st.integers(min_value=0, max_value=80).map(lambda k: k / 4)
point = st.tuples(coordinate, coordinate)


@st.composite
def random_roadmaps(draw: st.DrawFn) -> Roadmap:
    positions = draw(st.lists(point, min_size=2, max_size=10, unique=True))
    nodes = {f"n{k}": p for k, p in enumerate(positions)}
    names = list(nodes)
    n_segments = draw(st.integers(min_value=1, max_value=14))
    segments = []
    for k in range(n_segments):
        start, end = draw(st.lists(st.sampled_from(names), min_size=2, max_size=2, unique=True))
        via = draw(st.lists(point, max_size=3))
        seg: dict[str, Any] = {"id": f"s{k}", "from": start, "to": end}
        if via:
            seg["via"] = [list(p) for p in via]
        segments.append(seg)
    delta = draw(st.sampled_from([0.25, 0.5, 1.0, 1.5, 3.0]))
    return make_roadmap(nodes, segments, delta)


@settings(max_examples=examples(80))
@given(random_roadmaps())
def test_random_roadmaps_strtree_equals_brute_force(roadmap: Roadmap) -> None:
    pairs = collision_pairs(roadmap)
    found = {(int(i), int(j)) for i, j in pairs}
    assert len(found) == len(pairs)
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert found == brute_force_shapely(roadmap)
    assert_matches_numpy(roadmap, found)
