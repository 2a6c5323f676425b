"""Near-degenerate inputs and concurrent writers: nothing unsafe, nothing half-written."""

from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES

from agvcoord.geometry.precompute import precompute
from agvcoord.io.cache import cache_from_text
from agvcoord.io.files import read_job, read_roadmap, write_cache
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.verification import verify_result


def solve_file(tmp_path: Path, roadmap: str, vehicles: list[dict]) -> tuple:
    road = tmp_path / "r.yaml"
    road.write_text(roadmap)
    snap = tmp_path / "s.json"
    snap.write_text(json.dumps({"roadmap": "r.yaml", "vehicles": vehicles}))
    job = read_job(snap)
    result = solve_snapshot(job.snapshot, job.pre.css)
    return job, result


CROSS = """vehicle: {{diameter: 1.0, v_min: {v_min}, v_max: 1.5}}
nodes:
  - {{id: A0, x: -20, y: 0}}
  - {{id: E0, x: 0, y: -20}}
  - {{id: A, x: -10, y: 0}}
  - {{id: B, x: -0.0005, y: 0}}
  - {{id: C, x: 0.0005, y: 0}}
  - {{id: D, x: 10, y: 0}}
  - {{id: E, x: 0, y: -10}}
  - {{id: F, x: 0, y: 10}}
segments:
  - {{id: xa, from: A0, to: A}}
  - {{id: ye, from: E0, to: E}}
  - {{id: ab, from: A, to: B}}
  - {{id: bc, from: B, to: C}}
  - {{id: cd, from: C, to: D}}
  - {{id: ef, from: E, to: F}}
"""


def test_a_millimetre_segment_in_a_crossing(tmp_path):
    job, result = solve_file(
        tmp_path,
        CROSS.format(v_min=0.2),
        [
            {"id": "x", "path": ["xa", "ab", "bc", "cd"], "offset": 0.0},
            {"id": "y", "path": ["ye", "ef"], "offset": 0.5},
        ],
    )
    assert result.status == "optimal"
    assert verify_result(job.snapshot, result).passed


@pytest.mark.parametrize("v_min", [1.4, 1.49, 1.499999])
def test_v_min_close_to_v_max(tmp_path, v_min):
    job, result = solve_file(
        tmp_path,
        CROSS.format(v_min=v_min),
        [
            {"id": "x", "path": ["xa", "ab", "bc", "cd"], "offset": 0.0},
            {"id": "y", "path": ["ye", "ef"], "offset": 0.0},
        ],
    )
    if result.status == "infeasible":
        assert result.reason
    else:
        check = verify_result(job.snapshot, result)
        assert check.passed, check.problems
        assert all(
            v_min * (1 - 1e-9) <= s.velocity <= 1.5 * (1 + 1e-9)
            for v in result.vehicles
            for s in v.segments
        )


@pytest.mark.parametrize("zones", ["pair", "segment"])
def test_many_agvs_in_one_zone(zones):
    roadmap = read_roadmap(SAMPLES / "plain-crossing" / "roadmap.yaml")
    pre = precompute(roadmap)
    for seed in range(3):
        snapshot = random_snapshot(roadmap, pre, 10, np.random.default_rng(seed))
        result = solve_snapshot(snapshot, pre.css, SolveOptions(zone_model=zones, diagnose=False))
        if result.status == "infeasible":
            assert result.reason
        else:
            assert verify_result(snapshot, result).passed


def _write(args: tuple[str, str]) -> None:
    roadmap_path, target = args
    roadmap = read_roadmap(roadmap_path)
    for _ in range(5):
        write_cache(precompute(roadmap), target)


def test_concurrent_writers_leave_one_whole_cache(tmp_path):
    roadmap_path = str(SAMPLES / "crossing-turns" / "roadmap.yaml")
    target = str(tmp_path / "shared.agvcache.json")
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        pool.map(_write, [(roadmap_path, target)] * 8)
    roadmap = read_roadmap(roadmap_path)
    loaded = cache_from_text(Path(target).read_text(), roadmap, target)
    assert len(loaded.pairs) == len(precompute(roadmap).pairs)
    assert [p.name for p in tmp_path.iterdir()] == ["shared.agvcache.json"]  # no temporary left
