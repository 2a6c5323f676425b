"""The geometry's rectangles (agvcoord.solve.conflicts) and the conflicts a result lists.

Every result with a schedule lists every conflict of its zone model, free flow included,
with the order its times realize and its slack: the least, over the conflict's rows, of the
second's time reaching its side minus the first's leaving its own (docs/format.md section 4).
The tests recompute both from the result's own segment times and from the paths sampled
here, not from the solver's code.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from conftest import SAMPLES
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from agvcoord.io.files import read_job
from agvcoord.solve.conflicts import ROWS_PER_DELTA, components, rectangles
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.options import SolveOptions
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import build_zones, colliding_positions


@pytest.mark.parametrize("seed", range(20))
def test_components_are_scipys_connected_components(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    edges = int(rng.integers(0, 2 * n))
    src, dst = rng.integers(0, n, edges), rng.integers(0, n, edges)
    if seed % 2:  # chains of neighbours, as rectangles of consecutive rows
        dst = np.minimum(src + rng.integers(0, 3, edges), n - 1)
    graph = coo_matrix((np.ones(edges), (src, dst)), shape=(n, n))
    _, want = connected_components(graph, directed=False)
    np.testing.assert_array_equal(components(n, src, dst), want)


def test_components_without_edges_are_the_nodes():
    np.testing.assert_array_equal(components(3, np.zeros(0, int), np.zeros(0, int)), [0, 1, 2])


#: (sample, snapshot) with a schedule in every zone model, free-flow answers among them.
SCHEDULED = [
    ("crossing-4way", "close-crossing"),
    ("crossing-4way", "follower"),
    ("crossing-4way", "four-crossing"),
    ("crossing-4way", "four-cyclic"),
    ("crossing-4way", "four-cyclic-close"),
    ("crossing-4way", "simultaneous"),
    ("crossing-4way", "too-slow-to-clear"),
    ("crossing-4way", "two-crossing"),
    ("merge", "follower"),
    ("merge", "simultaneous"),
    ("merge", "three"),
    ("merge", "three-close"),
    ("tjunction", "blocked-turn"),
    ("tjunction", "left-turn-and-straight"),
    ("tjunction", "three-movements"),
    ("tjunction", "three-movements-close"),
]


def time_at(result, snapshot, name: str, p: float, leaving: bool) -> float:
    """When AGV ``name`` of ``result`` passes ``p`` [m from where it stood], from the
    result's own segments: linear in each segment's speed, after any wait at its start. A
    point is left when the AGV drives past it, reached when it first gets there (a
    segment's start before the wait there)."""
    vehicle = next(v for v in result.vehicles if v.id == name)
    d = next(v for v in snapshot.vehicles if v.id == name).d
    start = 0.0
    for k, (seg, length) in enumerate(zip(vehicle.segments, d, strict=True)):
        end = start + length
        last = k == len(d) - 1
        if (p <= end + 1e-9 if leaving else p < end - 1e-9) or last:
            inside = max(p - start, 0.0)
            wait = seg.wait if leaving or inside > 1e-9 else 0.0
            return seg.enter + wait + inside / seg.velocity
        start = end
    raise AssertionError("unreachable")


def slacks_by_hand(snapshot, css, result) -> dict[str, float]:
    """Each geometry conflict's slack (by its ``zone``), from the rectangles of
    ``rectangles`` and the result's own times: the least over its group's rows of the
    second reaching its side minus the first leaving its own."""
    names = [v.id for v in snapshot.vehicles]
    zones = build_zones(snapshot, css, "geometry")
    conflict_of = {}
    for c in result.conflicts:
        (z,) = (z for z in zones if f"z{z.index + 1}" == c.zone)
        conflict_of[z.group] = c
    table, pairs, pair, row, q1, q2, group = rectangles(
        snapshot, colliding_positions(snapshot, css)
    )
    least: dict[str, float] = {}
    for k, r, lo, hi, g in zip(pair.tolist(), row.tolist(), q1, q2, group.tolist(), strict=True):
        a, b = (names[i] for i in pairs[k])
        c = conflict_of[g]  # every group is listed
        if c.first == a:
            gap = time_at(result, snapshot, b, lo, False) - time_at(
                result, snapshot, a, table.row_p2[r], True
            )
        else:
            gap = time_at(result, snapshot, a, table.row_p1[r], False) - time_at(
                result, snapshot, b, hi, True
            )
        least[c.zone] = min(least.get(c.zone, np.inf), gap)
    assert set(least) == {c.zone for c in result.conflicts}
    return least


def test_a_free_flow_answer_lists_its_conflict_with_first_and_slack(load_job):
    """two-crossing at top speed is safe: north passes the crossing about 1 s before east.
    The negotiated method answers it as free flow without a search, and lists the conflict
    with the order top speed realizes."""
    job = load_job("crossing-4way", "two-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method="negotiated"))
    assert result.status == "optimal" and result.model_extra["report"]["free_flow"] is True
    (conflict,) = result.conflicts
    assert sorted(conflict.vehicles) == ["east", "north"]
    assert conflict.first == "north"
    assert conflict.slack > 0.5
    assert conflict.intervals is not None
    assert conflict.slack == pytest.approx(
        slacks_by_hand(job.snapshot, job.pre.css, result)[conflict.zone], abs=1e-9
    )
    assert verify_result(job.snapshot, result).passed


@pytest.mark.parametrize("zones", ["pair", "segment"])
def test_a_free_flow_answer_lists_every_zone_of_a_whole_segment_model(load_job, zones):
    """Free flow, safe by the exact distances, lists every zone of the paper's models; its
    slack is the window's gap, negative where top speed overlaps whole-segment windows."""
    job = load_job("tjunction", "three-movements")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model=zones))
    assert result.model_extra["report"]["free_flow"] is True
    built = build_zones(job.snapshot, job.pre.css, zones)
    assert [c.zone for c in result.conflicts] == [f"z{z.index + 1}" for z in built]
    for c in result.conflicts:
        second = next(v for v in c.vehicles if v != c.first)
        assert c.slack == pytest.approx(c.windows[second][0] - c.windows[c.first][1], abs=1e-9)
        # the order realized: the other way round would be tighter still
        assert c.slack >= c.windows[c.first][0] - c.windows[second][1] - 1e-9


def test_a_close_follower_at_top_speed_has_its_order_and_a_slack_within_a_row(tmp_path):
    """A follower 1.1 delta behind its leader, both at top speed: safe, so the answer is free
    flow, but the rows (a follower keeps delta and up to a row behind) do not quite hold.
    The order is still the leader's; the slack says by how much the cover binds, never
    more than a row's width at top speed."""
    snapshot = {
        "roadmap": str(SAMPLES / "crossing-4way" / "roadmap.yaml"),
        "sector": "S1",
        "vehicles": [
            {"id": "leader", "path": ["e3", "e4", "e5"], "offset": 0.0},
            {"id": "follower", "path": ["e2", "e3", "e4", "e5"], "offset": 1.9},
        ],
    }
    (tmp_path / "close.json").write_text(json.dumps(snapshot))
    job = read_job(tmp_path / "close.json")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert result.model_extra["report"]["free_flow"] is True
    (conflict,) = result.conflicts
    assert conflict.first == "leader"
    row = job.snapshot.roadmap.delta / ROWS_PER_DELTA / 1.5
    assert -row - 1e-9 <= conflict.slack < 0.0
    assert conflict.slack == pytest.approx(
        slacks_by_hand(job.snapshot, job.pre.css, result)["z1"], abs=1e-9
    )


@pytest.mark.parametrize("method", ["auto", "heuristic", "negotiated"])
@pytest.mark.parametrize(("sample", "snapshot"), SCHEDULED)
def test_every_geometry_conflict_has_the_slack_its_times_give(load_job, sample, snapshot, method):
    job = load_job(sample, snapshot)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method=method))
    assert result.status in ("optimal", "feasible")
    assert result.conflicts
    by_hand = slacks_by_hand(job.snapshot, job.pre.css, result)
    for c in result.conflicts:
        assert c.slack is not None and c.intervals is not None
        assert c.slack == pytest.approx(by_hand[c.zone], abs=1e-7)
        # a schedule of the model keeps every row; these samples' free flow does too
        assert c.slack >= -1e-9
    assert verify_result(job.snapshot, result).passed


def test_slack_is_at_least_the_time_margin_asked_for(load_job):
    job = load_job("crossing-4way", "four-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(time_margin=2.0))
    assert result.conflicts
    assert all(c.slack >= 2.0 - 1e-7 for c in result.conflicts)


def sampled_conflicts(snapshot, step: float) -> dict[tuple[str, str], int]:
    """Per pair of AGVs, the connected parts of the set of positions ``(p, q)`` of their
    remaining paths within ``delta`` of each other, each path sampled every ``step`` [m]
    (shapely for the points, 8-connected parts of the grid by scipy)."""
    roadmap = snapshot.roadmap
    lines = []
    for v in snapshot.vehicles:
        points = [roadmap.segments[sid].points for sid in v.path]
        line = shapely.LineString(np.concatenate([points[0], *(p[1:] for p in points[1:])]))
        at = np.arange(v.offset, line.length + step / 2, step)
        lines.append(shapely.get_coordinates(shapely.line_interpolate_point(line, at)))
    out = {}
    for i, a in enumerate(snapshot.vehicles):
        for j in range(i + 1, len(snapshot.vehicles)):
            b = snapshot.vehicles[j]
            gap = np.linalg.norm(lines[i][:, None, :] - lines[j][None, :, :], axis=2)
            _, parts = ndimage.label(gap <= roadmap.delta, structure=np.ones((3, 3)))
            if parts:
                out[a.id, b.id] = parts
    return out


@pytest.mark.parametrize("zones", ["geometry", "pair"])
@pytest.mark.parametrize(("sample", "snapshot"), SCHEDULED)
def test_every_pair_that_comes_within_delta_is_listed(load_job, sample, snapshot, zones):
    """As many geometry conflicts per pair as the sampled paths have parts within delta;
    with the pair model, a conflict for every pair that comes within delta (its zones are
    whole segments, so a pair may have one more)."""
    job = load_job(sample, snapshot)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model=zones))
    listed: dict[tuple[str, str], int] = {}
    for c in result.conflicts:
        key = tuple(c.vehicles)
        listed[key] = listed.get(key, 0) + 1
    sampled = sampled_conflicts(job.snapshot, job.snapshot.roadmap.delta / 40)
    if zones == "geometry":
        assert listed == sampled
    else:
        assert set(sampled) <= set(listed)


@pytest.mark.parametrize("method", ["auto", "milp"])
@pytest.mark.parametrize("snapshot", ["blocked", "too-slow-close"])
def test_slack_of_a_schedule_with_waits(load_job, snapshot, method):
    """AGVs too slow to clear the crossing in time wait (--allow-wait): the slack counts the
    drive after each wait, and is still the model's (>= 0)."""
    job = load_job("crossing-4way", snapshot)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(allow_wait=True, method=method))
    assert result.status == "optimal"
    assert sum(s.wait for v in result.vehicles for s in v.segments) > 1.0
    by_hand = slacks_by_hand(job.snapshot, job.pre.css, result)
    for c in result.conflicts:
        assert c.slack == pytest.approx(by_hand[c.zone], abs=1e-7)
        assert c.slack >= -1e-7
    assert verify_result(job.snapshot, result).passed
