"""Colliding parts and the areas they make: exact where discs touch, sound for sectors."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import shapely
from conftest import examples
from hypothesis import given, settings
from test_precompute_scale import random_roadmaps

from agvcoord.geometry.collision import collision_pairs, segment_geometries
from agvcoord.geometry.parts import colliding_parts, joined_areas, segment_areas
from agvcoord.geometry.sectors import lane_labels
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, RoadmapFile, build_roadmap


def make_roadmap(
    nodes: dict[str, tuple[float, float]], segments: list[dict[str, Any]], delta: float
) -> Roadmap:
    data: dict[str, Any] = {
        "vehicle": {"diameter": delta, "v_min": 0.2, "v_max": 1.5},
        "nodes": [{"id": k, "x": x, "y": y} for k, (x, y) in nodes.items()],
        "segments": segments,
    }
    return build_roadmap(RoadmapFile.model_validate(data), Document(data, "<test>"))


def parts_of(roadmap: Roadmap):
    lanes = np.asarray(lane_labels(roadmap))
    return colliding_parts(roadmap, collision_pairs(roadmap), lanes), lanes


def two_junctions(length: float = 10.0, delta: float = 1.0) -> Roadmap:
    """A two-way lane a--b of ``length`` with a branch off each end: two T-junctions."""
    nodes = {"a": (0.0, 0.0), "b": (length, 0.0), "c": (0.0, 4.0), "d": (length, 4.0)}
    nodes |= {"e": (-4.0, 0.0), "f": (length + 4.0, 0.0)}
    segments = [
        {"id": "ab", "from": "a", "to": "b"},
        {"id": "ba", "from": "b", "to": "a"},
        {"id": "ca", "from": "c", "to": "a"},
        {"id": "db", "from": "d", "to": "b"},
        {"id": "ea", "from": "e", "to": "a"},
        {"id": "bf", "from": "b", "to": "f"},
    ]
    return make_roadmap(nodes, segments, delta)


def test_a_long_segment_between_two_junctions_has_a_part_at_each_end_in_two_areas() -> None:
    roadmap = two_junctions()
    parts, _ = parts_of(roadmap)
    ab = list(roadmap.segments).index("ab")
    (lo1, hi1, area1), (lo2, hi2, area2) = parts.of_segment(ab)
    # The branches meet the lane at right angles: the discs touch within delta of a node.
    assert (lo1, hi1) == (0.0, pytest.approx(1.0))
    assert (lo2, hi2) == (pytest.approx(9.0), 10.0)
    assert area1 != area2
    assert parts.count == 2
    # Whole segments: ab and ba hold both areas and join them into one.
    assert len(segment_areas(len(roadmap.segments), parts)) == 1
    assert joined_areas(len(roadmap.segments), parts) == 2


def test_a_short_segment_between_two_junctions_joins_them_in_one_area() -> None:
    # 1.5 m apart with delta 1: the parts of the two junctions are within delta of each other.
    parts, _ = parts_of(two_junctions(length=1.5))
    assert parts.count == 1


def test_a_shallow_merge_has_a_long_part() -> None:
    # Two lanes merging at 10 degrees stay within delta for about delta / sin(10 deg).
    angle = np.radians(10.0)
    nodes = {"m": (0.0, 0.0), "p": (-10.0, 0.0), "q": (-10 * np.cos(angle), 10 * np.sin(angle))}
    nodes["r"] = (5.0, 0.0)
    segments = [
        {"id": "pm", "from": "p", "to": "m"},
        {"id": "qm", "from": "q", "to": "m"},
        {"id": "mr", "from": "m", "to": "r"},
    ]
    roadmap = make_roadmap(nodes, segments, 1.0)
    parts, _ = parts_of(roadmap)
    ((lo, hi, _),) = parts.of_segment(list(roadmap.segments).index("pm"))
    assert hi == 10.0
    assert 10.0 - lo > 1.0 / np.sin(angle) * 0.95


@settings(max_examples=examples(60))
@given(random_roadmaps())
def test_parts_hold_every_close_pair_of_points_of_two_lanes_in_one_area(
    roadmap: Roadmap,
) -> None:
    """Soundness, the property sectors rest on: wherever points of two lanes come within
    delta, both lie in parts of one area. And tightness: every part's points come within
    delta of another lane, or lie in a gap of at most delta between two such stretches
    (merged into one part), so within 1.5 delta."""
    parts, lanes = parts_of(roadmap)
    segments = list(roadmap.segments.values())
    delta = roadmap.delta
    samples = []  # (segment, arc length, point)
    for i, seg in enumerate(segments):
        for s in np.linspace(0.0, seg.length, 41):
            samples.append((i, float(s), seg.point_at(s)))
    where = np.array([p for _, _, p in samples])
    close = np.linalg.norm(where[:, None] - where[None, :], axis=2) <= delta * (1 - 1e-6)

    def area_at(i: int, s: float) -> int | None:
        for lo, hi, area in parts.of_segment(i):
            if lo - 1e-7 <= s <= hi + 1e-7:
                return area
        return None

    for a, b in zip(*np.nonzero(np.triu(close, 1)), strict=True):
        (i, s, _), (j, t, _) = samples[a], samples[b]
        if lanes[i] == lanes[j]:
            continue
        area_i, area_j = area_at(i, s), area_at(j, t)
        assert area_i is not None and area_j is not None, (segments[i].id, s, segments[j].id, t)
        assert area_i == area_j
    lines = segment_geometries(roadmap)
    for k in range(len(parts.segment)):
        i = int(parts.segment[k])
        others = [j for j in range(len(segments)) if lanes[j] != lanes[i]]
        for s in np.linspace(parts.lo[k], parts.hi[k], 5):
            point = shapely.Point(segments[i].point_at(float(s)))
            assert min(point.distance(lines[j]) for j in others) <= 1.5 * delta * (1 + 1e-6)
