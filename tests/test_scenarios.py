"""Placements of AGVs as they stand on a plant: queues along a lane, branches of a merge.

Distances are measured from the snapshot alone: arc lengths from the roadmap's segment
lengths, centres with ``Segment.point_at``.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from conftest import SAMPLES

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.model.roadmap import Roadmap
from agvcoord.model.snapshot import Snapshot, Vehicle
from agvcoord.sim.scenarios import merge_nodes, merge_snapshot, queued_snapshot

SEEDS = range(12)


@pytest.fixture(scope="module", params=["crossing-turns", "t-junction", "warehouse"])
def layout(request):
    roadmap = read_roadmap(SAMPLES / request.param / "roadmap.yaml")
    return roadmap, precompute(roadmap)


@pytest.fixture(scope="module")
def plain_crossing():
    roadmap = read_roadmap(SAMPLES / "plain-crossing" / "roadmap.yaml")
    return roadmap, precompute(roadmap)


def centre(roadmap: Roadmap, v: Vehicle) -> np.ndarray:
    return roadmap.segments[v.path[0]].point_at(v.offset)


def point_along(roadmap: Roadmap, path: tuple[str, ...], s: float) -> np.ndarray:
    """The point at arc length ``s`` along ``path`` from the start of its first segment."""
    for sid in path:
        seg = roadmap.segments[sid]
        if s <= seg.length:
            return seg.point_at(s)
        s -= seg.length
    raise AssertionError("beyond the end of the path")


def arc_gap(roadmap: Roadmap, behind: Vehicle, ahead: Vehicle) -> float:
    """Arc length from ``behind``'s centre to ``ahead``'s, along ``behind``'s path."""
    k = len(behind.path) - len(ahead.path)
    assert k >= 0 and behind.path[k:] == ahead.path, "not on one route"
    return sum(roadmap.segments[s].length for s in behind.path[:k]) - behind.offset + ahead.offset


def queue_sizes(n_agvs: int, queues: int) -> list[int]:
    return [n_agvs // queues + (1 if q < n_agvs % queues else 0) for q in range(queues)]


def split_queues(snapshot: Snapshot, queues: int) -> list[list[Vehicle]]:
    out, start = [], 0
    for size in queue_sizes(len(snapshot.vehicles), queues):
        out.append(list(snapshot.vehicles[start : start + size]))
        start += size
    return out


def area_segments(pre) -> set[str]:
    return {pre.segment_ids[m] for area in pre.areas for m in area}


def min_gap(roadmap: Roadmap, snapshot: Snapshot) -> float:
    c = np.array([centre(roadmap, v) for v in snapshot.vehicles])
    d = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    return float(d.min())


@pytest.mark.parametrize("queues", [1, 2])
def test_queued_agvs_are_the_requested_arc_length_apart(layout, queues):
    roadmap, pre = layout
    spacing = 1.5 * roadmap.delta
    spans = offsets = 0
    for seed in SEEDS:
        snapshot = queued_snapshot(roadmap, pre, 4, np.random.default_rng(seed), queues=queues)
        assert len(snapshot.vehicles) == 4
        for queue in split_queues(snapshot, queues):
            for ahead, behind in pairwise(queue):
                assert arc_gap(roadmap, behind, ahead) == pytest.approx(spacing, abs=1e-9)
                # Driving the spacing along the follower's path reaches the leader's centre.
                reached = point_along(roadmap, behind.path, behind.offset + spacing)
                assert np.allclose(reached, centre(roadmap, ahead), atol=1e-9)
            spans += len({v.path[0] for v in queue}) > 1
        offsets += sum(v.offset > 0 for v in snapshot.vehicles)
        assert min_gap(roadmap, snapshot) >= roadmap.delta
    assert spans > 0, "no queue ever spanned two segments"
    assert offsets > 0, "no AGV ever started mid-segment"


def test_queued_agvs_drive_through_the_area_from_before_it(layout):
    roadmap, pre = layout
    area = area_segments(pre)
    for seed in SEEDS:
        snapshot = queued_snapshot(roadmap, pre, 3, np.random.default_rng(seed))
        for v in snapshot.vehicles:
            assert v.path[0] not in area or v is snapshot.vehicles[0]
            assert area & set(v.path)
            # The route ends in the area or is cut exit_segments = 1 after it.
            assert v.path[-1] in area or v.path[-2] in area
            assert all(
                roadmap.segments[a].end == roadmap.segments[b].start for a, b in pairwise(v.path)
            )


def test_two_queues_come_by_different_approaches(layout):
    roadmap, pre = layout
    area = area_segments(pre)
    for seed in SEEDS:
        snapshot = queued_snapshot(roadmap, pre, 5, np.random.default_rng(seed), queues=2)
        first, second = split_queues(snapshot, 2)
        assert [len(first), len(second)] == [3, 2]

        def approach(queue):
            path = queue[-1].path  # the last AGV's path holds the whole queue's lane ahead
            cut = next(k for k, s in enumerate(path) if s in area)
            return set(path[:cut])

        assert not approach(first) & approach(second)


def test_queued_spacing_is_a_parameter(layout):
    roadmap, pre = layout
    snapshot = queued_snapshot(roadmap, pre, 3, np.random.default_rng(5), spacing=2.25)
    a, b, c = snapshot.vehicles
    assert arc_gap(roadmap, b, a) == pytest.approx(2.25)
    assert arc_gap(roadmap, c, a) == pytest.approx(4.5)


def test_queued_start_inside_lets_the_leader_stand_in_the_area(layout):
    roadmap, pre = layout
    area = area_segments(pre)
    inside = 0
    for seed in range(30):
        snapshot = queued_snapshot(roadmap, pre, 2, np.random.default_rng(seed), start_inside=True)
        a, b = snapshot.vehicles
        assert arc_gap(roadmap, b, a) == pytest.approx(1.5 * roadmap.delta)
        inside += a.path[0] in area
    assert inside > 0


def test_queued_snapshots_are_determined_by_the_seed(layout):
    roadmap, pre = layout

    def draw(seed):
        s = queued_snapshot(roadmap, pre, 5, np.random.default_rng(seed), queues=2)
        return [(v.path, v.offset) for v in s.vehicles]

    assert draw(3) == draw(3)
    assert draw(3) != draw(4)


def test_queues_that_cannot_be_placed_raise(plain_crossing):
    roadmap, pre = plain_crossing
    rng = np.random.default_rng(0)
    with pytest.raises(AgvcoordError, match="below the diameter"):
        queued_snapshot(roadmap, pre, 3, rng, spacing=0.9 * roadmap.delta)
    with pytest.raises(AgvcoordError, match="queues must be"):
        queued_snapshot(roadmap, pre, 2, rng, queues=3)
    with pytest.raises(AgvcoordError, match="could not queue 40 AGVs"):
        queued_snapshot(roadmap, pre, 40, rng, max_tries=5)


def test_merge_nodes_of_the_samples(plain_crossing):
    roadmap, _ = plain_crossing
    assert merge_nodes(roadmap, roadmap.segments) == []
    merge = read_roadmap(SAMPLES / "merge" / "roadmap.yaml")
    (node,) = merge_nodes(merge, merge.segments)
    ending = [s for s in merge.segments.values() if s.end == node]
    leaving = [s for s in merge.segments.values() if s.start == node]
    assert len(ending) >= 2 and len(leaving) == 1


def test_a_layout_without_merges_raises(plain_crossing):
    roadmap, pre = plain_crossing
    with pytest.raises(AgvcoordError, match="has no merge"):
        merge_snapshot(roadmap, pre, 2, np.random.default_rng(0))


def test_merging_agvs_come_from_both_branches_within_reach(layout):
    roadmap, pre = layout
    reach = 10 * roadmap.delta
    merges = set(merge_nodes(roadmap, roadmap.segments))
    for seed in SEEDS:
        n = 2 + seed % 3
        snapshot = merge_snapshot(roadmap, pre, n, np.random.default_rng(seed))
        assert len(snapshot.vehicles) == n
        # The segment leaving the merge: on every path, starting at a merge node.
        common = set.intersection(*(set(v.path) for v in snapshot.vehicles))
        (leaving,) = {s for s in common if roadmap.segments[s].start in merges}
        node = roadmap.segments[leaving].start
        by_branch: dict[str, list[float]] = {}
        for v in snapshot.vehicles:
            k = v.path.index(leaving)
            assert k > 0, "an AGV stands past the merge"
            branch = v.path[k - 1]
            assert roadmap.segments[branch].end == node
            distance = sum(roadmap.segments[s].length for s in v.path[:k]) - v.offset
            assert 0 < distance <= reach + 1e-9
            assert np.allclose(
                point_along(roadmap, v.path, v.offset + distance), roadmap.nodes[node]
            )
            by_branch.setdefault(branch, []).append(distance)
        assert len(by_branch) >= 2
        for distances in by_branch.values():
            d = sorted(distances)
            assert all(b - a >= roadmap.delta - 1e-9 for a, b in pairwise(d))
        assert min_gap(roadmap, snapshot) >= roadmap.delta


def test_merge_snapshots_are_determined_by_the_seed(layout):
    roadmap, pre = layout

    def draw(seed):
        s = merge_snapshot(roadmap, pre, 4, np.random.default_rng(seed))
        return [(v.path, v.offset) for v in s.vehicles]

    assert draw(7) == draw(7)
    assert draw(7) != draw(8)


def test_merges_that_cannot_be_placed_raise(layout):
    roadmap, pre = layout
    with pytest.raises(AgvcoordError, match="could not place 30 AGVs before a merge"):
        merge_snapshot(roadmap, pre, 30, np.random.default_rng(0), max_tries=5)
