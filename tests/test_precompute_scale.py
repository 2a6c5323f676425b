"""Precompute at scale: the vectorised steps give exactly what the plain loops gave, and the
progress of ``precompute`` goes to stderr only, on a terminal only."""

from __future__ import annotations

import io
import json
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from rich.console import Console
from typer.testing import CliRunner

from agvcoord import cli
from agvcoord.cli import precompute as precompute_command
from agvcoord.geometry.collision import collision_pairs, collision_sets, segment_geometries
from agvcoord.geometry.precompute import STEPS, precompute
from agvcoord.geometry.sectors import intersection_areas, lane_labels, partition_sectors
from agvcoord.io.files import read_roadmap
from agvcoord.io.importers.movingai import parse_movingai
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, RoadmapFile, Sector, build_roadmap, load_roadmap

ROOT = Path(__file__).resolve().parent.parent
ROADMAPS = sorted((ROOT / "samples").glob("*/roadmap.yaml"))

# --- the loops of agvcoord 0.1 (sectors.py before vectorising), kept as the oracle ----------


class _UnionFind:
    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, a: int) -> int:
        while self.parent[a] != a:
            self.parent[a] = self.parent[self.parent[a]]
            a = self.parent[a]
        return a

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)


def _shape(points: np.ndarray) -> tuple[tuple[float, float], ...]:
    forward = tuple((float(x), float(y)) for x, y in points)
    return min(forward, forward[::-1])


def reference_lane_labels(roadmap: Roadmap) -> list[int]:
    segs = list(roadmap.segments.values())
    shapes = [_shape(seg.points) for seg in segs]
    ways: dict[str, set[Any]] = {}
    at_node: dict[str, list[int]] = {}
    by_shape: dict[Any, list[int]] = {}
    for i, seg in enumerate(segs):
        for node in (seg.start, seg.end):
            ways.setdefault(node, set()).add(shapes[i])
            at_node.setdefault(node, []).append(i)
        by_shape.setdefault(shapes[i], []).append(i)
    uf = _UnionFind(len(segs))
    for node, members in at_node.items():
        if len(ways[node]) <= 2:
            for m in members[1:]:
                uf.union(members[0], m)
    for members in by_shape.values():
        for m in members[1:]:
            uf.union(members[0], m)
    return [uf.find(i) for i in range(len(segs))]


def reference_areas(roadmap: Roadmap, pairs: np.ndarray) -> list[list[int]]:
    lanes = reference_lane_labels(roadmap)
    n = len(roadmap.segments)
    in_area = np.zeros(n, dtype=bool)
    for i, j in pairs:
        if lanes[i] != lanes[j]:
            in_area[i] = in_area[j] = True
    uf = _UnionFind(n)
    for i, j in pairs:
        if in_area[i] and in_area[j]:
            uf.union(int(i), int(j))
    groups: dict[int, list[int]] = {}
    for i in np.flatnonzero(in_area):
        groups.setdefault(uf.find(int(i)), []).append(int(i))
    return sorted(groups.values(), key=lambda g: g[0])


def reference_sectors(roadmap: Roadmap, areas: list[list[int]]) -> list[Sector]:
    ids = list(roadmap.segments)
    at_node: dict[str, list[int]] = {}
    for i, seg in enumerate(roadmap.segments.values()):
        at_node.setdefault(seg.start, []).append(i)
        at_node.setdefault(seg.end, []).append(i)
    adjacency: list[set[int]] = [set() for _ in ids]
    for members in at_node.values():
        for a in members:
            adjacency[a].update(m for m in members if m != a)
    owner = [-1] * len(ids)
    queue: deque[int] = deque()
    for a, area in enumerate(areas):
        for m in area:
            owner[m] = a
            queue.append(m)
    label = len(areas)
    while True:
        while queue:
            cur = queue.popleft()
            for nb in sorted(adjacency[cur]):
                if owner[nb] == -1:
                    owner[nb] = owner[cur]
                    queue.append(nb)
        rest = [i for i, o in enumerate(owner) if o == -1]
        if not rest:
            break
        owner[rest[0]] = label
        queue.append(rest[0])
        label += 1
    members: list[list[str]] = [[] for _ in range(label)]
    for i, o in enumerate(owner):
        members[o].append(ids[i])
    return [Sector(f"S{k + 1}", tuple(m)) for k, m in enumerate(members)]


def reference_collision_sets(ids: list[str], pairs: np.ndarray) -> dict[str, frozenset[str]]:
    sets: dict[str, set[str]] = {sid: set() for sid in ids}
    for i, j in pairs.tolist():
        sets[ids[i]].add(ids[j])
        sets[ids[j]].add(ids[i])
    return {sid: frozenset(s) for sid, s in sets.items()}


def assert_like_reference(roadmap: Roadmap) -> None:
    pairs = collision_pairs(roadmap)
    ids = list(roadmap.segments)
    assert collision_sets(ids, pairs) == reference_collision_sets(ids, pairs)
    assert collision_sets(ids, map(tuple, pairs.tolist())) == collision_sets(ids, pairs)
    assert lane_labels(roadmap) == reference_lane_labels(roadmap)
    areas = intersection_areas(roadmap, pairs)
    # The areas of colliding parts hold the segments the old rule put in areas, and are as
    # fine or finer: each lies inside one area of the old rule (tests/test_parts.py checks
    # the parts themselves).
    old = reference_areas(roadmap, pairs)
    assert sorted(m for a in areas for m in a) == sorted(m for a in old for m in a)
    old_of = {m: k for k, a in enumerate(old) for m in a}
    assert all(len({old_of[m] for m in area}) == 1 for area in areas)
    assert partition_sectors(roadmap, areas) == reference_sectors(roadmap, areas)


@pytest.mark.parametrize("path", ROADMAPS, ids=lambda p: p.parent.name)
def test_samples_give_the_same_lanes_areas_and_sectors(path: Path) -> None:
    assert_like_reference(read_roadmap(path))


#: Junctions joined by corridors, and pieces that reach no junction (sectors of their own).
GRID = """type octile
height 10
width 15
map
......@@@......
@@.@@@@@@@@.@@@
@@.@@@@@@@@.@@@
@@.@@@@@@@@.@@@
.......@.......
@@.@@@@@@@@.@@@
@@.@@@@@@@@@@@@
@@@@@@@@@@@@@@@
..@@@@.@@@.....
@@@@@@@@@@@@@@.
"""


def grid(diameter: float) -> Roadmap:
    result = parse_movingai(GRID, "grid.map", diameter=diameter)
    return load_roadmap(Document(result.roadmap, "grid.map"))


@pytest.mark.parametrize("diameter", [0.3, 0.8, 1.2, 2.5])
def test_a_grid_map_gives_the_same_lanes_areas_and_sectors(diameter: float) -> None:
    roadmap = grid(diameter)
    assert_like_reference(roadmap)
    if diameter < 1:  # four junctions far enough apart to be areas of their own
        pre = precompute(roadmap)
        assert (len(pre.areas), len(pre.sectors)) == (4, 6)


def make_roadmap(
    nodes: list[tuple[float, float]], segments: list[dict[str, Any]], delta: float
) -> Roadmap:
    data: dict[str, Any] = {
        "vehicle": {"diameter": delta, "v_min": 0.2, "v_max": 1.5},
        "nodes": [{"id": f"n{k}", "x": x, "y": y} for k, (x, y) in enumerate(nodes)],
        "segments": segments,
    }
    return build_roadmap(RoadmapFile.model_validate(data), Document(data, "<test>"))


@st.composite
def random_roadmaps(draw: st.DrawFn) -> Roadmap:
    coordinate = st.sampled_from([-3.0, -1.0, -0.0, 0.0, 0.5, 1.0, 2.0, 4.0])
    nodes = draw(st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=8, unique=True))
    segments: list[dict[str, Any]] = []
    for k in range(draw(st.integers(1, 14))):
        a, b = draw(st.lists(st.integers(0, len(nodes) - 1), min_size=2, max_size=2, unique=True))
        via = draw(st.lists(st.tuples(coordinate, coordinate), max_size=2))
        shape = {"via": [list(p) for p in via]} if via else {}
        segments.append({"id": f"s{k}", "from": f"n{a}", "to": f"n{b}", **shape})
        if draw(st.booleans()):
            back = {"via": [list(p) for p in reversed(via)]} if via else {}
            segments.append({"id": f"s{k}r", "from": f"n{b}", "to": f"n{a}", **back})
    return make_roadmap(nodes, segments, draw(st.sampled_from([0.25, 1.0, 2.0])))


@settings(max_examples=examples(60))
@given(random_roadmaps())
def test_random_roadmaps_give_the_same_lanes_areas_and_sectors(roadmap: Roadmap) -> None:
    assert_like_reference(roadmap)


# --- geometry in bulk ----------------------------------------------------------------------


@pytest.mark.parametrize("path", ROADMAPS, ids=lambda p: p.parent.name)
def test_segment_geometry_is_the_per_segment_one(path: Path) -> None:
    roadmap = read_roadmap(path)
    for seg in roadmap.segments.values():
        pts = np.array(
            [roadmap.nodes[seg.start], *seg.points[1:-1].tolist(), roadmap.nodes[seg.end]]
        )
        steps = np.hypot(*np.diff(pts, axis=0).T)
        assert np.array_equal(seg.points, pts)
        assert np.array_equal(seg.cumulative, np.concatenate(([0.0], np.cumsum(steps))))
    geoms = segment_geometries(roadmap)
    one_by_one = [shapely.LineString(seg.points) for seg in roadmap.segments.values()]
    assert all(shapely.equals_exact(geoms, np.array(one_by_one, dtype=object), tolerance=0))


# --- progress ------------------------------------------------------------------------------


def test_precompute_reports_its_steps_and_times() -> None:
    seen: list[str] = []
    pre = precompute(grid(0.8), progress=seen.append)
    assert seen == list(STEPS)
    assert set(pre.timings) == {"collision_pairs", "intersection_areas", "sectors"}
    assert all(t >= 0 for t in pre.timings.values()) and sum(pre.timings.values()) <= pre.seconds


def test_precompute_progress_never_writes_to_stdout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # stderr as a terminal, so that the bar is drawn.
    terminal = io.StringIO()
    monkeypatch.setattr(
        precompute_command,
        "err_console",
        lambda: Console(file=terminal, force_terminal=True, width=100),
    )
    roadmap = tmp_path / "grid.yaml"
    roadmap.write_text(json.dumps(parse_movingai(GRID, "grid.map").roadmap), encoding="utf-8")
    with pytest.raises(SystemExit) as done:
        cli.app(["precompute", str(roadmap), "-o", str(tmp_path / "c.json")])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # one JSON line and nothing else
    assert json.loads(out)["segments"] == len(grid(0.8).segments)
    drawn = terminal.getvalue()
    assert "\x1b[" in drawn and "precompute" in drawn  # the bar, and the report after it


def test_no_bar_when_stderr_is_no_terminal(tmp_path: Path) -> None:
    roadmap = tmp_path / "grid.yaml"
    roadmap.write_text(json.dumps(parse_movingai(GRID, "grid.map").roadmap), encoding="utf-8")
    result = CliRunner().invoke(cli.app, ["precompute", str(roadmap), "-o", str(tmp_path / "c")])
    assert result.exit_code == 0, result.stderr
    assert "\x1b[" not in result.stderr and "reading" not in result.stderr
    assert json.loads(result.stdout)["cache"] == str(tmp_path / "c")
    quiet = CliRunner().invoke(
        cli.app, ["precompute", str(roadmap), "-o", str(tmp_path / "c"), "-q"]
    )
    assert quiet.exit_code == 0 and quiet.stderr == ""


def test_the_step_bar_is_off_unless_asked_for_on_a_terminal() -> None:
    for console, enabled in (
        (Console(file=io.StringIO(), force_terminal=False), True),
        (Console(file=io.StringIO(), force_terminal=True), False),
    ):
        with precompute_command.step_progress(console, enabled) as step:
            step("anything")
        assert console.file.getvalue() == ""  # type: ignore[attr-defined]
