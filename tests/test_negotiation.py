"""The negotiated strategy: cases whose outcome is derived by hand, deadlocks, the search."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from conftest import SAMPLES

from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.methods.negotiated import arrival_rank, search_priorities, simulate
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import build_zones

# two-crossing (see test_coordination): east 22 m with its zone after 9 m, north 22 m with its
# zone from 6 m to 11 m, both at 1.5 m/s. north first: east arrives at its zone at 6 s,
# stands until north leaves at 22/3 s: it waits 4/3 s, AGV-Time 44/3 + 48/3 = 92/3.
# east first: north arrives at 4 s and stands until east leaves at 14/1.5 s: waits 16/3 s.


def test_priority_decides_who_stands_and_for_how_long(load_job):
    job = load_job("crossing-4way", "two-crossing")
    zones = build_zones(job.snapshot, job.pre.css)
    east, north = 0, 1
    north_first = simulate(job.snapshot, zones, (1, 0))
    assert north_first.finished
    assert north_first.waits()[east].tolist() == pytest.approx([0, 0, 4 / 3, 0, 0])
    assert north_first.waits()[north].sum() == 0
    assert north_first.value("agv-time") == pytest.approx(92 / 3)
    east_first = simulate(job.snapshot, zones, (0, 1))
    assert east_first.waits()[north].tolist() == pytest.approx([0, 16 / 3, 0, 0, 0])
    assert east_first.value("agv-time") == pytest.approx(104 / 3)
    assert east_first.value("clearing-time") == pytest.approx(44 / 3 + 16 / 3)


def test_search_finds_the_better_priority(load_job):
    job = load_job("crossing-4way", "two-crossing")
    zones = build_zones(job.snapshot, job.pre.css)
    found = search_priorities(job.snapshot, zones, seed=3)
    assert found.value == pytest.approx(92 / 3)
    assert found.best.rank == (1, 0)  # north ahead of east


@pytest.mark.parametrize("zones", ["geometry", "pair"])
def test_negotiated_result_waits_at_full_speed_and_verifies(load_job, zones):
    # close-crossing (two-crossing is free flow): east 2 m further on, so it reaches its zone
    # after 7 m at 14/3 s and stands at e3 until north has left n2+n3 at 22/3 s.
    job = load_job("crossing-4way", "close-crossing")
    options = SolveOptions(method="negotiated", zone_model=zones)
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == "feasible"
    assert result.agv_time == pytest.approx(92 / 3)
    east = next(v for v in result.vehicles if v.id == "east")
    assert all(s.velocity == pytest.approx(1.5) for s in east.segments)
    assert east.segments[2].wait == pytest.approx(8 / 3)
    assert result.model_extra["options"]["allow_wait"] is True
    assert result.model_extra["report"]["waiting"]["total"] == pytest.approx(8 / 3)
    assert verify_result(job.snapshot, result).passed


def test_an_agv_inside_a_zone_goes_first_whatever_its_priority(load_job):
    job = load_job("crossing-4way", "too-slow-to-clear")  # east is inside at time 0, at 0.3 m/s
    # On the pair model: on the default one east, 2 delta from south's lane, is not inside.
    zones = build_zones(job.snapshot, job.pre.css, "pair")
    run = simulate(job.snapshot, zones, (1, 0))  # south has the higher priority, yet waits
    assert run.finished
    # east leaves e2/e3 at (2.5 + 2) / 0.3 = 15 s; south is 0.5 m / 1.5 m/s from s3.
    assert run.waits()[1][1] == pytest.approx(15 - 0.5 / 1.5)  # at the start of s3


def test_deadlock_is_reported_not_run_forever(tmp_path):
    # With segment zones, main is inside (m2 beside b2) and goes first there; if branch had
    # priority in the zones downstream, branch would wait at b2 for main to leave m2 while
    # main waits at x1 for branch to leave b2. main at most 0.5 m/s: at top speed both, main
    # is long past the merge when branch comes, and the answer would be free flow.
    snap = tmp_path / "s.json"
    snap.write_text(
        json.dumps(
            {
                "roadmap": str(SAMPLES / "merge" / "roadmap.yaml"),
                "vehicles": [
                    {"id": "main", "path": ["m2", "x1", "x2"], "offset": 1.0, "v_max": 0.5},
                    {"id": "branch", "path": ["b1", "b2", "x1", "x2"], "offset": 0.0},
                ],
            }
        )
    )
    job = read_job(snap)
    zones = build_zones(job.snapshot, job.pre.css, "segment")
    stuck = simulate(job.snapshot, zones, (1, 0))
    assert not stuck.finished
    assert sorted(stuck.deadlock) == [0, 1]
    assert stuck.value("agv-time") == float("inf")
    # The priority search steps around it: main first works.
    found = search_priorities(job.snapshot, zones)
    assert found.best.finished and found.deadlocks >= 0
    result = solve_snapshot(
        job.snapshot, job.pre.css, SolveOptions(method="negotiated", zone_model="segment")
    )
    assert result.status == "feasible"
    assert verify_result(job.snapshot, result).passed


def test_arrival_rank_is_first_come_first_served(load_job):
    job = load_job("crossing-4way", "two-crossing")
    zones = build_zones(job.snapshot, job.pre.css)
    assert arrival_rank(job.snapshot, zones) == (1, 0)  # north reaches its zone at 4 s, east at 6 s


def test_search_is_deterministic_for_a_seed(load_job):
    job = load_job("crossing-4way", "four-cyclic")
    zones = build_zones(job.snapshot, job.pre.css)
    a = search_priorities(job.snapshot, zones, seed=5)
    b = search_priorities(job.snapshot, zones, seed=5)
    assert a.best.rank == b.best.rank and a.value == b.value


def test_priority_search_climbs_out_of_a_deadlock():
    """From a first-come order in which AGVs end up stuck, and which no single swap of two
    priorities frees, the climb still reaches one that lets every AGV finish: fewer AGVs
    stuck counts as progress. (A regression: swaps used to be judged by the objective
    alone, infinite for every deadlocked run, so such a start was never left.)"""
    roadmap = read_roadmap(SAMPLES / "t-junction" / "roadmap.yaml")
    pre = precompute(roadmap)
    rng = np.random.default_rng(0)
    for n in (7, 8, 9):
        snapshot = random_snapshot(roadmap, pre, n, rng)
    assert len(snapshot.vehicles) == 9
    zones = build_zones(snapshot, pre.css, "segment")
    first_come = arrival_rank(snapshot, zones)
    assert not simulate(snapshot, zones, first_come).finished
    for a, b in itertools.combinations(range(9), 2):
        swapped = list(first_come)
        swapped[a], swapped[b] = swapped[b], swapped[a]
        assert not simulate(snapshot, zones, tuple(swapped)).finished
    found = search_priorities(snapshot, zones, restarts=0, time_limit=10.0)
    assert found.best.finished
    assert np.isfinite(found.value)
