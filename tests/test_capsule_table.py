"""The roadmap's table of capsule ranges (agvcoord.solve.capsule_table) and what prepare builds
with it: the same rectangles, zones and orders as computing everything for the snapshot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import SAMPLES

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve import conflicts
from agvcoord.solve.capsule_table import TABLES_KEPT, capsule_table
from agvcoord.solve.conflicts import ROWS_PER_DELTA, rectangles
from agvcoord.solve.free_flow import free_flow_times
from agvcoord.solve.ordering import (
    fcfs_orders,
    forced_orders,
    is_acyclic,
    repair_orders,
    zone_windows,
)
from agvcoord.solve.precedence import PrecedenceGraph
from agvcoord.solve.zones import build_geometry, colliding_positions

ROADMAPS = ("plain-crossing", "crossing-turns", "t-junction", "double-lane")


def snapshots(name: str, vehicles: int, count: int, seed: int = 3):
    roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
    pre = precompute(roadmap)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        try:
            out.append(random_snapshot(roadmap, pre, vehicles, rng))
        except AgvcoordError:  # no room for that many AGVs here
            break
    return out, pre.css


@pytest.mark.parametrize("name", ROADMAPS)
def test_rectangles_from_the_table_are_those_computed_for_the_paths(name, monkeypatch):
    found, css = snapshots(name, 8, 6)
    assert found
    cached = [rectangles(s, colliding_positions(s, css)) for s in found]
    built = conflicts._Table.__init__

    def nothing_plain(self, *args):  # every (vehicle, position) computed for its path
        built(self, *args)
        self.plain = np.zeros_like(self.plain)

    monkeypatch.setattr(conflicts._Table, "__init__", nothing_plain)
    for s, got in zip(found, cached, strict=True):
        want = rectangles(s, colliding_positions(s, css))
        assert (got is None) == (want is None)
        if want is None:
            continue
        assert got[1] == want[1]
        for mine, theirs in zip(got[2:], want[2:], strict=True):
            assert mine.shape == theirs.shape
            np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(got[6], want[6])  # the same groups


def test_one_table_per_roadmap_content_delta_and_width():
    roadmap = read_roadmap(SAMPLES / "plain-crossing" / "roadmap.yaml")
    width = roadmap.delta / ROWS_PER_DELTA
    table = capsule_table(roadmap, width)
    assert capsule_table(roadmap, width) is table
    wider = dataclasses.replace(roadmap, delta=2 * roadmap.delta)  # the simulation's plans
    assert capsule_table(wider, width) is not table
    assert capsule_table(wider, width).delta == 2 * roadmap.delta
    assert capsule_table(roadmap, width / 2) is not table
    for k in range(TABLES_KEPT):  # the least recently used ones make room
        capsule_table(dataclasses.replace(roadmap, delta=3.0 + k), width)
    assert capsule_table(roadmap, width) is not table


def test_the_table_cuts_every_segment_into_rows_no_wider_than_asked():
    roadmap = read_roadmap(SAMPLES / "crossing-turns" / "roadmap.yaml")
    width = roadmap.delta / ROWS_PER_DELTA
    table = capsule_table(roadmap, width)
    for s, seg in enumerate(roadmap.segments.values()):
        rows = table.row_length[table.row_first[s] : table.row_first[s + 1]]
        assert rows.max() <= width * (1 + 1e-9)
        assert rows.sum() == pytest.approx(seg.length, abs=1e-9)


def positive_cycle(snapshot, zones, orders) -> bool:
    """Bellman-Ford on every arc at once: whether the orders' precedences hold a cycle
    longer than zero (an independent check of the incremental search)."""
    sizes = [len(v.path) for v in snapshot.vehicles]
    graph = PrecedenceGraph(sizes, 0.0, [v.d / v.v_max for v in snapshot.vehicles])
    arcs = [(u, u + 1, graph.travel[u]) for u in range(len(graph.last)) if not graph.last[u]]
    for zi, first in orders.items():
        z = zones[zi]
        second = z.other(first)
        src = graph.node(first, z.exit_boundary(first))
        dst = graph.node(second, z.enter_boundary(second))
        arcs.append((src, dst, -z.slack(first)))
    t = np.zeros(len(graph.last))
    for _ in range(len(t) + 1):
        changed = False
        for u, v, w in arcs:
            if t[u] + w > t[v] + 1e-7:
                t[v] = t[u] + w
                changed = True
        if not changed:
            return False
    return True


@pytest.mark.parametrize("name", ROADMAPS)
def test_cycle_checks_agree_with_bellman_ford(name):
    found, css = snapshots(name, 8, 5, seed=7)
    for s in found:
        zones, _ = build_geometry(s, css)
        forced, conflicts_at_start = forced_orders(zones)
        fcfs = fcfs_orders(s, zones, forced)
        assert is_acyclic(s, zones, fcfs) == (not positive_cycle(s, zones, fcfs))
        if conflicts_at_start:
            continue
        repaired = repair_orders(s, zones, fcfs, 0.0, forced)
        if repaired is not None:
            assert not positive_cycle(s, zones, repaired)
            assert is_acyclic(s, zones, repaired)


def test_first_come_orders_follow_the_free_flow_windows():
    found, css = snapshots("plain-crossing", 6, 4)
    for s in found:
        zones, _ = build_geometry(s, css)
        forced, _ = forced_orders(zones)
        windows = zone_windows(s, zones, free_flow_times(s))
        orders = fcfs_orders(s, zones, forced, windows)
        assert orders == fcfs_orders(s, zones, forced)
        for z, (a_in, a_out, b_in, b_out) in zip(zones, windows.tolist(), strict=True):
            if z.group < 0 and z.index not in forced:
                assert orders[z.index] == (z.a if (a_in, a_out) <= (b_in, b_out) else z.b)
        for z in zones:  # one order per group
            same = {orders[y.index] for y in zones if y.group == z.group}
            assert len(same) == 1
