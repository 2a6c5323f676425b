"""Lanes, intersection areas and the sector partition (paper section 2, eq. 2)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.errors import RoadmapError
from agvcoord.geometry.collision import collision_pairs
from agvcoord.geometry.precompute import precompute
from agvcoord.geometry.sectors import (
    check_sectors,
    intersection_areas,
    lane_labels,
    partition_sectors,
)
from agvcoord.io.files import read_roadmap
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, RoadmapFile, Sector, build_roadmap

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def make_roadmap(
    nodes: dict[str, tuple[float, float]],
    segments: list[dict[str, Any]],
    delta: float = 1.0,
    sectors: list[dict[str, Any]] | None = None,
) -> Roadmap:
    data: dict[str, Any] = {
        "vehicle": {"diameter": delta, "v_min": 0.2, "v_max": 1.5},
        "nodes": [{"id": k, "x": float(x), "y": float(y)} for k, (x, y) in nodes.items()],
        "segments": segments,
    }
    if sectors is not None:
        data["sectors"] = sectors
    return build_roadmap(RoadmapFile.model_validate(data), Document(data, "<test>"))


def seg(sid: str, start: str, end: str) -> dict[str, Any]:
    return {"id": sid, "from": start, "to": end}


def sample(name: str) -> Roadmap:
    return read_roadmap(SAMPLES / name / "roadmap.yaml")


def lanes_by_name(roadmap: Roadmap) -> set[frozenset[str]]:
    """The lanes as sets of segment ids (labels themselves are arbitrary)."""
    groups: dict[int, set[str]] = {}
    for sid, label in zip(roadmap.segments, lane_labels(roadmap), strict=True):
        groups.setdefault(label, set()).add(sid)
    return {frozenset(g) for g in groups.values()}


def areas_by_name(roadmap: Roadmap) -> list[set[str]]:
    ids = list(roadmap.segments)
    return [
        {ids[m] for m in area} for area in intersection_areas(roadmap, collision_pairs(roadmap))
    ]


def assert_partition_rules(roadmap: Roadmap, sectors: list[Sector], areas: list[list[int]]) -> None:
    """The rules of docs/format.md section 1, checked here without check_sectors."""
    ids = list(roadmap.segments)
    listed = [sid for sec in sectors for sid in sec.segments]
    assert sorted(listed) == sorted(ids), "every segment in exactly one sector"
    assert len({sec.id for sec in sectors}) == len(sectors), "sector ids are unique"
    home = {sid: sec.id for sec in sectors for sid in sec.segments}
    for area in areas:
        assert len({home[ids[m]] for m in area}) == 1, "an area lies in one sector"
    for sec in sectors:
        held = {a for a, area in enumerate(areas) for m in area if ids[m] in sec.segments}
        assert len(held) <= 1, f"sector {sec.id} holds areas {held}"


# --- lanes ---------------------------------------------------------------------------------


def test_plain_chain_is_one_lane() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (5, 0), "C": (10, 3), "D": (15, 3)},
        [seg("ab", "A", "B"), seg("bc", "B", "C"), seg("cd", "C", "D")],
    )
    assert lanes_by_name(roadmap) == {frozenset({"ab", "bc", "cd"})}


def test_two_way_lane_between_junctions_is_one_lane() -> None:
    # J1 and J2 have three neighbours each; the lane J1 <-> J2 runs both ways.
    roadmap = make_roadmap(
        {"A": (-5, 5), "B": (-5, -5), "J1": (0, 0), "J2": (10, 0), "C": (15, 5), "D": (15, -5)},
        [
            seg("a", "A", "J1"),
            seg("b", "J1", "B"),
            seg("fwd", "J1", "J2"),
            seg("back", "J2", "J1"),
            seg("c", "J2", "C"),
            seg("d", "D", "J2"),
        ],
    )
    assert lanes_by_name(roadmap) == {
        frozenset({"fwd", "back"}),
        frozenset({"a"}),
        frozenset({"b"}),
        frozenset({"c"}),
        frozenset({"d"}),
    }


def test_two_way_chain_through_plain_nodes_is_one_lane() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (5, 0), "C": (10, 0)},
        [seg("ab", "A", "B"), seg("bc", "B", "C"), seg("cb", "C", "B"), seg("ba", "B", "A")],
    )
    assert lanes_by_name(roadmap) == {frozenset({"ab", "bc", "cb", "ba"})}


def test_junction_of_degree_three_ends_three_lanes() -> None:
    roadmap = make_roadmap(
        {"A": (-10, 0), "B": (-5, 0), "J": (0, 0), "C": (5, 0), "D": (10, 0), "E": (0, 5)},
        [
            seg("ab", "A", "B"),
            seg("bj", "B", "J"),
            seg("jc", "J", "C"),
            seg("cd", "C", "D"),
            seg("je", "J", "E"),
        ],
    )
    assert lanes_by_name(roadmap) == {
        frozenset({"ab", "bj"}),
        frozenset({"jc", "cd"}),
        frozenset({"je"}),
    }


def test_two_routes_between_the_same_nodes_are_two_lanes() -> None:
    # A straight aisle and a bypass both run A -> B: the roadmap branches at A and B, so
    # where they part and meet is an intersection area, though no third node is involved.
    bypass = {"id": "bypass", "from": "A", "to": "B", "via": [[0.0, 5.0], [10.0, 5.0]]}
    roadmap = make_roadmap(
        {"P": (-10, 0), "A": (0, 0), "B": (10, 0), "Q": (20, 0)},
        [seg("pa", "P", "A"), seg("aisle", "A", "B"), bypass, seg("bq", "B", "Q")],
    )
    assert lanes_by_name(roadmap) == {
        frozenset({"pa"}),
        frozenset({"aisle"}),
        frozenset({"bypass"}),
        frozenset({"bq"}),
    }
    assert areas_by_name(roadmap) == [{"pa", "aisle", "bypass", "bq"}]


def test_loop_out_one_way_and_back_another_is_one_lane() -> None:
    back = {"id": "back", "from": "B", "to": "A", "via": [[10.0, 5.0], [0.0, 5.0]]}
    roadmap = make_roadmap({"A": (0, 0), "B": (10, 0)}, [seg("out", "A", "B"), back])
    assert lanes_by_name(roadmap) == {frozenset({"out", "back"})}
    assert areas_by_name(roadmap) == []


def test_two_way_polyline_lane_is_one_lane() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (10, 10), "J": (20, 10), "C": (25, 15), "D": (25, 5)},
        [
            {"id": "there", "from": "A", "to": "B", "via": [[10.0, 0.0]]},
            {"id": "back", "from": "B", "to": "A", "via": [[10.0, 0.0]]},
            seg("bj", "B", "J"),
            seg("jc", "J", "C"),
            seg("jd", "J", "D"),
        ],
    )
    assert lanes_by_name(roadmap) == {
        frozenset({"there", "back", "bj"}),
        frozenset({"jc"}),
        frozenset({"jd"}),
    }


def test_sample_lanes() -> None:
    assert lanes_by_name(sample("crossing-4way")) == {
        frozenset(f"{d}{k}" for k in range(1, 6)) for d in "enws"
    }
    assert lanes_by_name(sample("merge")) == {
        frozenset({"m1", "m2"}),
        frozenset({"b1", "b2"}),
        frozenset({"x1", "x2", "x3"}),
    }
    # Every node of the T-junction with two or more segments is a junction of degree 3.
    tj = sample("tjunction")
    assert lanes_by_name(tj) == {frozenset({sid}) for sid in tj.segments}


# --- intersection areas --------------------------------------------------------------------


def test_crossing_sample_has_one_area_of_the_middle_segments() -> None:
    assert areas_by_name(sample("crossing-4way")) == [
        {f"{d}{k}" for d in "enws" for k in (2, 3, 4)}
    ]


def test_tjunction_sample_is_one_area_of_everything() -> None:
    # Every segment is its own lane and ends at a junction node, where it touches segments
    # of other lanes: all twelve are in the area, connected through the junction nodes.
    tj = sample("tjunction")
    assert areas_by_name(tj) == [set(tj.segments)]


def test_merge_sample_area_is_the_merge() -> None:
    # m2, b2 and x1 meet at J; m1 and b1 end 2.2 m and more from the other lane; x2, x3
    # touch only their own lane.
    assert areas_by_name(sample("merge")) == [{"m2", "b2", "x1"}]


def test_areas_are_sorted_and_ordered() -> None:
    for name in ("crossing-4way", "tjunction", "merge"):
        roadmap = sample(name)
        areas = intersection_areas(roadmap, collision_pairs(roadmap))
        assert all(area == sorted(area) for area in areas)
        assert [area[0] for area in areas] == sorted(area[0] for area in areas)


def test_lane_without_crossings_has_no_area() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (5, 0), "C": (10, 0)},
        [seg("ab", "A", "B"), seg("bc", "B", "C"), seg("cb", "C", "B")],
    )
    assert areas_by_name(roadmap) == []


# --- partition -----------------------------------------------------------------------------


def two_crossings(with_island: bool = False) -> Roadmap:
    """A horizontal lane through two crossings 40 m apart, and optionally a far lane."""
    nodes: dict[str, tuple[float, float]] = {
        f"H{k}": (x, 0.0) for k, x in enumerate([-10, -2, 2, 20, 38, 42, 50])
    }
    segments = [seg(f"h{k}", f"H{k - 1}", f"H{k}") for k in range(1, 7)]
    for name, x in (("u", 0.0), ("v", 40.0)):
        nodes.update({f"{name.upper()}{k}": (x, y) for k, y in enumerate([-10, -2, 2, 10])})
        segments += [
            seg(f"{name}{k}", f"{name.upper()}{k - 1}", f"{name.upper()}{k}") for k in range(1, 4)
        ]
    if with_island:
        nodes.update({"L0": (100, 100), "L1": (110, 100), "L2": (120, 100)})
        segments += [seg("l1", "L0", "L1"), seg("l2", "L1", "L2")]
    return make_roadmap(nodes, segments)


@pytest.mark.parametrize("name", ["crossing-4way", "tjunction", "merge"])
def test_partition_of_samples_follows_the_rules(name: str) -> None:
    roadmap = sample(name)
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    sectors = partition_sectors(roadmap, areas)
    assert_partition_rules(roadmap, sectors, areas)
    assert check_sectors(roadmap, sectors, areas) == []


def test_partition_of_crossing_sample_is_one_sector() -> None:
    roadmap = sample("crossing-4way")
    sectors = partition_sectors(roadmap, intersection_areas(roadmap, collision_pairs(roadmap)))
    assert sectors == [Sector("S1", tuple(roadmap.segments))]


def test_given_sectors_of_merge_sample_are_valid() -> None:
    roadmap = sample("merge")
    assert roadmap.sectors is not None
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    assert check_sectors(roadmap, roadmap.sectors, areas) == []
    pre = precompute(roadmap)
    assert pre.sectors_source == "given"
    assert pre.sectors == list(roadmap.sectors)


def test_two_crossings_joined_by_a_long_lane_give_two_sectors() -> None:
    roadmap = two_crossings()
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    ids = list(roadmap.segments)
    assert [{ids[m] for m in a} for a in areas] == [{"h2", "u2"}, {"h5", "v2"}]
    sectors = partition_sectors(roadmap, areas)
    assert_partition_rules(roadmap, sectors, areas)
    # h3 is one segment from the first crossing, h4 one from the second.
    assert [(s.id, set(s.segments)) for s in sectors] == [
        ("S1", {"h1", "h2", "h3", "u1", "u2", "u3"}),
        ("S2", {"h4", "h5", "h6", "v1", "v2", "v3"}),
    ]


def test_disconnected_lane_without_area_is_its_own_sector() -> None:
    roadmap = two_crossings(with_island=True)
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    sectors = partition_sectors(roadmap, areas)
    assert_partition_rules(roadmap, sectors, areas)
    assert check_sectors(roadmap, sectors, areas) == []
    assert len(sectors) == 3
    assert set(sectors[2].segments) == {"l1", "l2"}


def test_roadmap_without_areas_has_one_sector_per_connected_piece() -> None:
    roadmap = make_roadmap(
        {"A": (0, 0), "B": (5, 0), "C": (0, 20), "D": (5, 20)},
        [seg("ab", "A", "B"), seg("cd", "C", "D"), seg("dc", "D", "C")],
    )
    sectors = partition_sectors(roadmap, [])
    assert [set(s.segments) for s in sectors] == [{"ab"}, {"cd", "dc"}]


# --- check_sectors -------------------------------------------------------------------------


def crossing_and_areas() -> tuple[Roadmap, list[str], list[list[int]]]:
    roadmap = sample("crossing-4way")
    return roadmap, list(roadmap.segments), intersection_areas(roadmap, collision_pairs(roadmap))


def test_check_reports_a_segment_in_two_sectors() -> None:
    roadmap, ids, areas = crossing_and_areas()
    sectors = [Sector("A", tuple(ids)), Sector("B", ("e1",))]
    violations = check_sectors(roadmap, sectors, areas)
    assert len(violations) == 1
    assert violations[0].sector == "B"
    message = violations[0].message
    assert "'e1'" in message and "'A'" in message and "'B'" in message
    assert "exactly one sector" in message


def test_check_reports_a_segment_listed_twice_in_one_sector() -> None:
    roadmap, ids, areas = crossing_and_areas()
    violations = check_sectors(roadmap, [Sector("A", (*ids, "e5"))], areas)
    assert [(v.sector, "'e5'" in v.message, "twice" in v.message) for v in violations] == [
        ("A", True, True)
    ]


def test_check_reports_segments_in_no_sector() -> None:
    roadmap, ids, areas = crossing_and_areas()
    kept = tuple(s for s in ids if s not in ("e5", "n1"))
    violations = check_sectors(roadmap, [Sector("A", kept)], areas)
    assert len(violations) == 1
    message = violations[0].message
    assert "2 segment(s) are in no sector" in message
    assert "'e5'" in message and "'n1'" in message
    assert "add them to a sector" in message


def test_check_reports_two_areas_in_one_sector() -> None:
    roadmap = two_crossings()
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    violations = check_sectors(roadmap, [Sector("all", tuple(roadmap.segments))], areas)
    assert len(violations) == 1
    assert violations[0].sector == "all"
    message = violations[0].message
    assert "holds 2 intersection areas" in message and "at most one" in message
    assert "h2" in message and "h5" in message


def test_check_reports_an_area_cut_by_a_border() -> None:
    roadmap, ids, areas = crossing_and_areas()
    sectors = [Sector("A", tuple(s for s in ids if s != "e3")), Sector("B", ("e3",))]
    violations = check_sectors(roadmap, sectors, areas)
    assert len(violations) == 1
    message = violations[0].message
    assert "is cut by the border between sectors 'A', 'B'" in message
    assert "must lie in one sector" in message


def test_check_reports_every_violation_at_once() -> None:
    roadmap = two_crossings()
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    everything_but = tuple(s for s in roadmap.segments if s not in ("h6", "u2"))
    sectors = [Sector("A", everything_but), Sector("B", ("u2", "h1"))]
    messages = [v.message for v in check_sectors(roadmap, sectors, areas)]
    assert any("'h1' is in sectors 'A' and 'B'" in m for m in messages)
    assert any("in no sector: 'h6'" in m for m in messages)
    assert any("holds 2 intersection areas" in m for m in messages)
    assert any("is cut by the border" in m for m in messages)
    assert len(messages) == 4


def test_precompute_refuses_given_sectors_that_cut_an_area() -> None:
    roadmap = make_roadmap(
        {"A": (-5, 0), "B": (5, 0), "C": (0, -5), "D": (0, 5)},
        [seg("ab", "A", "B"), seg("cd", "C", "D")],
        sectors=[{"id": "one", "segments": ["ab"]}, {"id": "two", "segments": ["cd"]}],
    )
    with pytest.raises(RoadmapError) as info:
        precompute(roadmap)
    assert "cut by the border" in str(info.value)


# --- random roadmaps -----------------------------------------------------------------------

# Few nodes and many segments between them: junctions, two-way lanes, chains and crossings.
coordinate = st.integers(min_value=0, max_value=40).map(lambda k: k / 2)


@st.composite
def random_roadmaps(draw: st.DrawFn) -> Roadmap:
    positions = draw(
        st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=12, unique=True)
    )
    nodes = {f"n{k}": p for k, p in enumerate(positions)}
    names = list(nodes)
    segments: list[dict[str, Any]] = []
    for k in range(draw(st.integers(min_value=1, max_value=16))):
        start, end = draw(st.lists(st.sampled_from(names), min_size=2, max_size=2, unique=True))
        via = draw(st.lists(st.tuples(coordinate, coordinate), max_size=2))
        shape: dict[str, Any] = {"via": [list(p) for p in via]} if via else {}
        segments.append({"id": f"s{k}", "from": start, "to": end, **shape})
        if draw(st.booleans()):  # the way back along the same geometry
            back = {"via": [list(p) for p in reversed(via)]} if via else {}
            segments.append({"id": f"s{k}r", "from": end, "to": start, **back})
    delta = draw(st.sampled_from([0.25, 0.5, 1.0, 2.0]))
    return make_roadmap(nodes, segments, delta)


@settings(max_examples=examples(80))
@given(random_roadmaps())
def test_random_roadmaps_partition_passes_check(roadmap: Roadmap) -> None:
    pairs = collision_pairs(roadmap)
    areas = intersection_areas(roadmap, pairs)
    sectors = partition_sectors(roadmap, areas)
    assert check_sectors(roadmap, sectors, areas) == []
    assert_partition_rules(roadmap, sectors, areas)
    # Areas are disjoint, and a segment is in one exactly when it collides with another lane.
    lanes = lane_labels(roadmap)
    index = roadmap.segment_index()
    for sid in roadmap.segments:  # both ways of a two-way lane are one lane
        if sid.endswith("r"):
            assert lanes[index[sid]] == lanes[index[sid[:-1]]]
    in_area = sorted(m for area in areas for m in area)
    assert len(in_area) == len(set(in_area))
    crossing = sorted({int(m) for i, j in pairs if lanes[i] != lanes[j] for m in (i, j)})
    assert in_area == crossing
