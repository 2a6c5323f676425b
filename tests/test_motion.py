"""Motions in flat arrays: computed for many AGVs and pairs at once, the same as one by one."""

from __future__ import annotations

import numpy as np
import pytest

from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.motion import (
    Motion,
    Motions,
    min_distance,
    min_distances,
    motion_of,
    motions_of,
)


def stated(result):
    """Per AGV, its stated enter, wait and exit times of each segment [s]."""
    return [
        tuple(np.array([getattr(s, k) for s in v.segments]) for k in ("enter", "wait", "exit"))
        for v in result.vehicles
    ]


@pytest.mark.parametrize("sample,snapshot", [("merge", "three"), ("tjunction", "three-movements")])
def test_motions_of_a_fleet_are_the_motions_of_each(load_job, sample, snapshot):
    job = load_job(sample, snapshot)
    snap = job.snapshot
    times = stated(solve_snapshot(snap, job.pre.css))
    # a wait on every other segment, and every AGV a little along its first segment
    times = [(e, np.where(np.arange(len(w)) % 2 == 1, 0.5, w), x + 1.0) for e, w, x in times]
    fleet = motions_of(
        snap, list(snap.vehicles), *(np.concatenate([t[k] for t in times]) for k in range(3))
    )
    assert len(fleet) == len(snap.vehicles)
    for i, veh in enumerate(snap.vehicles):
        one, alone = fleet.motion(i), motion_of(snap, veh, *times[i])
        for got, want in zip(
            (one.t0, one.t1, one.p0, one.p1), (alone.t0, alone.t1, alone.p0, alone.p1), strict=True
        ):
            assert np.array_equal(got, want)
        waits = int(np.sum(times[i][1] > 0))
        assert len(one.t0) >= len(veh.path) + waits  # a piece per wait and per stretch
        assert one.t0[0] == 0.0 and one.end_time() == pytest.approx(times[i][2][-1])


def line(start, end, t0, t1):
    return Motion(np.array([t0]), np.array([t1]), np.array([start], float), np.array([end], float))


def test_min_distances_of_many_pairs_are_those_of_each_pair():
    rng = np.random.default_rng(3)
    motions = []
    for _ in range(7):
        k = int(rng.integers(1, 5))
        times = np.concatenate(([0.0], np.cumsum(rng.uniform(0.0, 2.0, size=k))))
        points = rng.normal(size=(k + 1, 2)) * 3
        motions.append(Motion(times[:-1], times[1:], points[:-1], points[1:]))
    motions.append(line([0, 0], [0, 0], 0.0, 0.0))  # there at time 0 only
    pairs = np.array([(a, b) for a in range(len(motions)) for b in range(a + 1, len(motions))])
    gaps, when = min_distances(Motions.of(motions), pairs)
    for (a, b), gap, t in zip(pairs.tolist(), gaps, when, strict=True):
        one = min_distance(motions[a], motions[b])
        assert (gap, t) == one
        # the closest distance is no more than at any instant both exist
        horizon = min(motions[a].end_time(), motions[b].end_time())
        probe = np.linspace(0.0, horizon, 50)
        apart = np.linalg.norm(motions[a].positions(probe) - motions[b].positions(probe), axis=1)
        assert gap <= apart.min() + 1e-12


def test_bounding_boxes_and_end_times_of_many_motions():
    motions = [
        line([0, 1], [2, -1], 0.0, 1.0),
        Motion(*(np.zeros(0),) * 2, *(np.zeros((0, 2)),) * 2),
    ]
    fleet = Motions.of(motions)
    assert fleet.bounding_boxes().tolist() == [[0, -1, 2, 1], [np.inf, np.inf, -np.inf, -np.inf]]
    assert fleet.end_times().tolist() == [1.0, 0.0]
    assert motions[0].positions(np.array([-1.0, 0.5, 2.0])).tolist() == [[0, 1], [1, 0], [2, -1]]
