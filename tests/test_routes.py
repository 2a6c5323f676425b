"""Shortest paths of the tasks' Router: lengths checked against a plain Bellman-Ford, ties
broken by (distance, node id) whatever scipy's own order, parallel segments, no path."""

from __future__ import annotations

from typing import Any

import numpy as np
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.io.importers.movingai import parse_movingai
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, load_roadmap
from agvcoord.model.tasks import Router


def roadmap(nodes: dict[str, tuple[float, float]], segments: list[tuple[str, str, str]]) -> Roadmap:
    data: dict[str, Any] = {
        "vehicle": {"diameter": 0.1, "v_min": 0.1, "v_max": 1.0},
        "nodes": [{"id": n, "x": x, "y": y} for n, (x, y) in nodes.items()],
        "segments": [{"id": s, "from": a, "to": b} for s, a, b in segments],
    }
    return load_roadmap(Document(data, "<test>"))


def grid(text: str) -> Roadmap:
    result = parse_movingai(text, "<map>")
    return load_roadmap(Document(result.roadmap, "<map>"))


def length(rm: Roadmap, path: list[str]) -> float:
    return sum(rm.segments[s].length for s in path)


def test_equal_paths_go_through_the_node_reached_first_by_distance_then_id() -> None:
    rm = grid("type octile\nheight 2\nwidth 2\nmap\n..\n..\n")
    router = Router(rm)
    # r0c1 and r1c0 are both 1 m away; "r0c1" < "r1c0", so r1c1 is reached from r0c1.
    assert router.route("r0c0", "r1c1") == ["r0c0>r0c1", "r0c1>r1c1"]
    assert router.route("r1c1", "r0c0") == ["r1c1>r0c1", "r0c1>r0c0"]
    assert router.route("r0c0", "r0c0") == []


def test_of_parallel_segments_the_shorter_then_the_first_is_taken() -> None:
    nodes = {"A": (0.0, 0.0), "B": (1.0, 0.0), "C": (2.0, 0.0)}
    rm = roadmap(nodes, [("ab1", "A", "B"), ("ab2", "A", "B"), ("bc", "B", "C")])
    assert Router(rm).route("A", "C") == ["ab1", "bc"]


def test_no_path_on_the_directed_roadmap() -> None:
    nodes = {"A": (0.0, 0.0), "B": (1.0, 0.0), "C": (5.0, 5.0)}
    rm = roadmap(nodes, [("ab", "A", "B"), ("cb", "C", "B")])
    router = Router(rm)
    assert router.route("B", "A") is None
    assert router.route("A", "C") is None
    assert router.route("C", "B") == ["cb"]


@st.composite
def graphs(draw: st.DrawFn) -> tuple[Roadmap, str, str]:
    n = draw(st.integers(2, 7))
    nodes = {
        f"n{i}": (draw(st.integers(0, 4)) * 1.0 + i * 10.0, draw(st.integers(0, 4)) * 1.0)
        for i in range(n)
    }
    names = list(nodes)
    pairs = draw(
        st.lists(
            st.tuples(st.sampled_from(names), st.sampled_from(names)).filter(
                lambda p: p[0] != p[1]
            ),
            min_size=1,
            max_size=14,
        )
    )
    segments = [(f"s{k}", a, b) for k, (a, b) in enumerate(pairs)]
    return roadmap(nodes, segments), draw(st.sampled_from(names)), draw(st.sampled_from(names))


@given(graphs())
@settings(max_examples=examples(60))
def test_routes_are_shortest_and_connected(case: tuple[Roadmap, str, str]) -> None:
    rm, source, target = case
    # Bellman-Ford, independent of the Router.
    dist = {node: np.inf for node in rm.nodes}
    dist[source] = 0.0
    for _ in range(len(rm.nodes)):
        for seg in rm.segments.values():
            dist[seg.end] = min(dist[seg.end], dist[seg.start] + seg.length)
    path = Router(rm).route(source, target)
    if not np.isfinite(dist[target]):
        assert path is None
        return
    assert path is not None
    at = source
    for sid in path:
        assert rm.segments[sid].start == at
        at = rm.segments[sid].end
    assert at == target
    assert abs(length(rm, path) - dist[target]) <= 1e-9
