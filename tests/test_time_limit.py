"""`--time-limit` bounds the whole solve (issue 13, item 4), checked through the mechanism.

No wall-clock thresholds: a deadline on a clock the test moves makes each stage stop, and the
result must say so honestly. Speed itself is measured by benchmarks/time_limit.py.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DEMO01, SAMPLES, sample_snapshots
from typer.testing import CliRunner

import agvcoord.methods.exact
import agvcoord.methods.heuristic
import agvcoord.methods.milp as milp
import agvcoord.solve.schedule as schedule
import agvcoord.solve.search as search
from agvcoord.cli import app
from agvcoord.deadline import Deadline, TimeLimitReached
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.methods.negotiated import search_priorities
from agvcoord.methods.paper import solve_paper
from agvcoord.model.document import Document
from agvcoord.model.result import Result
from agvcoord.model.snapshot import SnapshotFile, build_snapshot
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.motion import min_distance, motion_of
from agvcoord.solve.options import METHODS, SolveOptions
from agvcoord.solve.problem import build_variables
from agvcoord.solve.state import (
    SEARCH_LEAST_SHARE,
    SEARCH_SHARE,
    SolveState,
    verification_reserve,
)
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import Zone, build_zones, pair_zones, segment_zones


class Clock:
    """A clock that stands still until the test moves it; ``tick`` advances every read."""

    def __init__(self, tick: float = 0.0) -> None:
        self.now = 0.0
        self.tick = tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


def report(result: Result) -> dict:
    assert result.model_extra is not None
    return result.model_extra["report"]


def job_of(sample: str, snapshot: str):
    return read_job(SAMPLES / sample / f"{snapshot}.json")


@pytest.mark.parametrize("method", METHODS)
def test_an_expired_deadline_gives_infeasible_not_proven(method):
    job = job_of("tjunction", "three-movements")
    clock = Clock()
    deadline = Deadline(1.0, clock)
    clock.now = 5.0
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method=method), deadline)
    assert result.status == "infeasible"
    assert report(result)["infeasibility_proven"] is False
    assert report(result)["time_limit_reached"] is True
    assert report(result)["time_limit_stages"] == ["zones"]
    assert "time limit" in (result.reason or "")
    assert report(result)["suggestions"] == [{"option": "time_limit", "change": "raise"}]


@pytest.mark.parametrize("method", METHODS)
def test_within_the_limit_nothing_is_reported_cut(method):
    job = job_of("tjunction", "three-movements")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method=method))
    assert result.status in ("optimal", "feasible")
    assert report(result)["time_limit_reached"] is False
    assert "time_limit_stages" not in report(result)


def test_zone_building_stops_at_the_deadline():
    job = job_of("merge", "three")
    clock = Clock()
    deadline = Deadline(1.0, clock)
    assert build_zones(job.snapshot, job.pre.css, "segment", deadline)  # in time: zones
    clock.now = 2.0
    with pytest.raises(TimeLimitReached):
        build_zones(job.snapshot, job.pre.css, "segment", deadline)
    assert deadline.cut == ["zones"]


@pytest.mark.parametrize("snapshot", sample_snapshots(), ids=lambda p: f"{p.parent.name}/{p.stem}")
@pytest.mark.parametrize("model", ["pair", "segment"])
def test_zones_through_the_segment_index_are_those_of_all_pairs(snapshot, model):
    """The index from segment id to AGVs finds exactly the zones of comparing every pair."""
    job = read_job(snapshot)
    vehicles = job.snapshot.vehicles
    finder = pair_zones if model == "pair" else segment_zones
    expected = []
    for a in range(len(vehicles)):
        for b in range(a + 1, len(vehicles)):
            for pa, pb in finder(vehicles[a].path, vehicles[b].path, job.pre.css):
                expected.append(Zone(len(expected), a, b, pa, pb))
    assert build_zones(job.snapshot, job.pre.css, model) == expected


def solved(sample="merge", snapshot="three", **options):
    job = job_of(sample, snapshot)
    return job, solve_snapshot(job.snapshot, job.pre.css, SolveOptions(**options))


def test_verification_cut_short_does_not_pass():
    job, result = solved()
    assert verify_result(job.snapshot, result).passed
    clock = Clock()
    deadline = Deadline(1.0, clock)
    clock.now = 2.0
    check = verify_result(job.snapshot, result, deadline=deadline)
    assert not check.passed and not check.complete
    assert any("not verified" in p for p in check.problems)
    assert deadline.cut == ["verification"]


@pytest.mark.parametrize("method", ["exact", "paper", "negotiated"])
def test_a_schedule_verified_past_the_limit_is_reported_with_the_overrun(monkeypatch, method):
    """Issue 26: a schedule found is verified to the end, never dropped for lack of time."""
    clock = Clock()
    real = schedule.verify_result

    def verify_late(*args, **kwargs):
        clock.now = 100.0  # the deadline passes as verification starts
        return real(*args, **kwargs)

    monkeypatch.setattr(schedule, "verify_result", verify_late)
    job = job_of("merge", "three")
    result = solve_snapshot(
        job.snapshot, job.pre.css, SolveOptions(method=method), Deadline(10.0, clock)
    )
    assert result.status in ("optimal", "feasible") and result.vehicles
    assert verify_result(job.snapshot, result).passed
    rep = report(result)
    assert rep["verification"]["complete"] is True and rep["verification"]["passed"] is True
    assert rep["time_limit_overrun"] == pytest.approx(90.0)
    # the negotiated method checks free flow first (verification too), then negotiates
    first = "free_flow" if method == "negotiated" else "verification"
    assert rep["time_limit_overrun_stage"] == first


def test_a_solve_in_time_reports_no_overrun():
    _, result = solved()
    assert "time_limit_overrun" not in report(result)
    assert "time_limit_overrun_stage" not in report(result)


def test_a_share_keeps_the_reserve_but_never_all_of_the_time():
    clock = Clock()
    deadline = Deadline(1.0, clock)
    assert deadline.share(0.8, keep=0.1).end == pytest.approx(0.8)
    assert deadline.share(0.8, keep=0.5).end == pytest.approx(0.5)
    assert deadline.share(0.8, keep=0.9, least=0.25).end == pytest.approx(0.25)
    assert deadline.share(0.8, keep=2.0).end == pytest.approx(0.0)


def test_the_search_budget_keeps_the_verification_reserve():
    """The search's share of a limit ends the snapshot's reserve before the deadline where
    that is sooner than its usual share, and never before its least share."""
    job = job_of("merge", "three")
    zones = build_zones(job.snapshot, job.pre.css, "geometry")
    reserve = verification_reserve(job.snapshot, zones)
    assert reserve > 0
    for limit, expected in (
        (3 * reserve, 2 * reserve),  # the reserve binds: 3r - r < 0.8 * 3r
        (10 * reserve, 10 * reserve * SEARCH_SHARE),  # the usual share binds
        (reserve, reserve * SEARCH_LEAST_SHARE),  # no room for the reserve: the least share
    ):
        state = SolveState(
            job.snapshot,
            job.pre.css,
            SolveOptions(allow_wait=True),
            zones,
            build_variables(job.snapshot, zones, True, 0.0),
            {},
            {},
            0.0,
            deadline=Deadline(limit, Clock()),
        )
        assert state.reserve == pytest.approx(reserve)
        assert state.search_budget().end == pytest.approx(expected)


def campaign_vehicles():
    """The benchmark's generator of campaign snapshots (benchmarks/time_limit.py)."""
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "time_limit.py"
    spec = importlib.util.spec_from_file_location("time_limit_benchmark", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.campaign_vehicles


def test_allow_wait_of_many_agvs_past_the_limit_gives_the_verified_schedule(tmp_path, monkeypatch):
    """Issue 26: 16 AGVs on Demo-01 with waiting, the deadline passing while HiGHS solves
    the program with exact times: the restriction's schedule is verified and returned as
    ``feasible``, not thrown away as "infeasible, reached while verifying"."""
    roadmap_file = tmp_path / "demo01.yaml"
    imported = CliRunner().invoke(
        app, ["import", "opentcs", str(DEMO01), "-o", str(roadmap_file), "-q"]
    )
    assert imported.exit_code == 0, imported.stderr
    roadmap = read_roadmap(roadmap_file)
    vehicles = campaign_vehicles()(roadmap, 16, np.random.default_rng(2))
    assert vehicles is not None
    spec = SnapshotFile.model_validate({"roadmap": str(roadmap_file), "vehicles": vehicles})
    snapshot = build_snapshot(spec, Document(spec.model_dump(), "<test>"), roadmap)
    clock = Clock()
    real = milp._highs
    calls = []

    def highs_late(*args, **kwargs):
        calls.append(args[-1].remaining())
        clock.now = 100.0  # the deadline passes as HiGHS starts
        return real(*args, **kwargs)

    monkeypatch.setattr(milp, "_highs", highs_late)
    result = solve_snapshot(
        snapshot, precompute(roadmap).css, SolveOptions(allow_wait=True), Deadline(10.0, clock)
    )
    assert calls, "the snapshot no longer reaches the program with exact times"
    assert result.status == "feasible" and len(result.vehicles) == 16
    assert verify_result(snapshot, result).passed
    rep = report(result)
    assert rep["verification"]["passed"] is True
    assert "search" in rep["time_limit_stages"]
    assert rep["time_limit_overrun_stage"] == "search"
    assert rep["time_limit_overrun"] > 0
    assert "reason" not in result.model_dump(exclude_none=True)


def brute_force_closest(snapshot, result):
    """The smallest distance over every pair of AGVs, without any pruning."""
    motions = []
    for veh, sched in zip(snapshot.vehicles, result.vehicles, strict=True):
        arrays = [
            np.array([getattr(s, k) for s in sched.segments]) for k in ("enter", "wait", "exit")
        ]
        motions.append(motion_of(snapshot, veh, *arrays))
    gaps = [
        min_distance(motions[a], motions[b])[0]
        for a in range(len(motions))
        for b in range(a + 1, len(motions))
    ]
    return min(gaps) if gaps else None


@pytest.mark.parametrize("sample,snapshot", [("merge", "three"), ("tjunction", "three-movements")])
@pytest.mark.parametrize("scale", [1.0, 0.3, 0.6, 3.0])
def test_pruned_separation_check_is_exact(sample, snapshot, scale):
    """The sweep over bounding boxes finds the same closest approach and the same
    violations as comparing every pair, also when every other AGV is made faster or slower
    than solved (so that they collide)."""
    job, result = solved(sample, snapshot)
    data = result.model_dump()
    for i, v in enumerate(data["vehicles"]):
        f = scale if i % 2 == 0 else 1.0  # every other AGV faster or slower: they meet
        for s in v["segments"]:
            s["enter"] *= f
            s["exit"] *= f
            s["velocity"] /= f
        v["completion_time"] *= f
    done = [v["completion_time"] for v in data["vehicles"]]
    data["agv_time"], data["clearing_time"] = sum(done), max(done)
    changed = Result.model_validate(data)
    check = verify_result(job.snapshot, changed)
    expected = brute_force_closest(job.snapshot, changed)
    assert check.min_separation == pytest.approx(expected, rel=1e-12, abs=1e-12)
    delta = job.snapshot.roadmap.delta
    too_close = any("closer than delta" in p for p in check.problems)
    assert too_close == (expected < delta * (1 - 1e-6))


def test_paper_stops_at_the_deadline_with_a_verified_iterate_or_none():
    job = job_of("crossing-4way", "follower")
    # The paper's method on the paper's zones, where SLSQP takes many iterations (on the
    # default model's zones it stops after one: full speed is safe there).
    zones = build_zones(job.snapshot, job.pre.css, "pair")
    variables = build_variables(job.snapshot, zones)
    full = solve_paper(job.snapshot, zones, variables, "clearing-time", isolate=False)
    assert not full.stopped and full.iterations > 3
    # Every read of the clock is a second: the deadline passes after a few iterations.
    deadline = Deadline(4.0, Clock(tick=1.0))
    cut = solve_paper(
        job.snapshot, zones, variables, "clearing-time", deadline=deadline, isolate=False
    )
    assert cut.stopped and cut.iterations < full.iterations
    assert deadline.cut == ["search"]


def test_paper_in_a_child_process_is_stopped_at_the_deadline():
    job = job_of("merge", "three")
    zones = build_zones(job.snapshot, job.pre.css)
    variables = build_variables(job.snapshot, zones)
    alone = solve_paper(job.snapshot, zones, variables, isolate=False)
    child = solve_paper(job.snapshot, zones, variables, deadline=Deadline(60.0), isolate=True)
    assert child.x is not None and np.array_equal(child.x, alone.x)
    clock = Clock()
    deadline = Deadline(1.0, clock)
    clock.now = 2.0
    stopped = solve_paper(job.snapshot, zones, variables, deadline=deadline, isolate=True)
    assert stopped.stopped and stopped.x is None
    assert deadline.cut == ["search"]


def test_auto_splits_one_budget_between_exact_and_the_heuristic(monkeypatch):
    """The heuristic that auto runs after an unfinished exact search gets what is left of
    the one search budget, not a fresh limit."""
    seen: dict[str, Deadline] = {}
    real_bb = agvcoord.methods.exact.solve_branch_and_bound
    real_h = agvcoord.methods.heuristic.solve_heuristic

    def exact(*args, **kwargs):
        seen["exact"] = kwargs["deadline"]
        return real_bb(*args, **{**kwargs, "node_limit": 0})  # never proves

    def heuristic(*args, **kwargs):
        seen["heuristic"] = kwargs["deadline"]
        return real_h(*args, **kwargs)

    monkeypatch.setattr(agvcoord.methods.exact, "solve_branch_and_bound", exact)
    monkeypatch.setattr(agvcoord.methods.heuristic, "solve_heuristic", heuristic)
    job = job_of("tjunction", "three-movements-close")  # three-movements is free flow
    clock = Clock()
    overall = Deadline(10.0, clock)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method="auto"), overall)
    assert result.status in ("optimal", "feasible")
    assert seen["exact"].end <= seen["heuristic"].end <= overall.end
    assert seen["exact"].end - overall.start <= 10.0 * 0.8 * 0.75 + 1e-9
    assert seen["heuristic"].end - overall.start <= 10.0 * 0.8 + 1e-9


def test_searches_stop_at_an_expired_deadline():
    job = job_of("tjunction", "three-movements")
    zones = build_zones(job.snapshot, job.pre.css)
    clock = Clock()
    deadline = Deadline(1.0, clock)
    clock.now = 2.0
    found = search_priorities(job.snapshot, zones, deadline=deadline)
    assert found.runs == 1  # only the first-come run, which is always made
    assert deadline.cut == ["search"]


def test_the_explanation_of_an_infeasible_snapshot_keeps_to_the_limit(monkeypatch):
    clock = Clock()
    real = search.explain_infeasible

    def explain_late(*args, **kwargs):
        clock.now = 100.0
        return real(*args, **kwargs)

    monkeypatch.setattr(search, "explain_infeasible", explain_late)
    job = job_of("crossing-4way", "too-slow-close")  # too-slow-to-clear is free flow
    result = solve_snapshot(
        job.snapshot, job.pre.css, SolveOptions(method="exact"), Deadline(10.0, clock)
    )
    assert result.status == "infeasible" and result.reason
    # The exact search proved it before the limit; only the explanation was cut.
    assert report(result)["infeasibility_proven"] is True
    assert report(result)["time_limit_reached"] is True
    assert set(report(result)["time_limit_stages"]) <= {"explanation", "diagnosis"}


def test_help_says_what_the_limit_covers():
    runner = CliRunner()
    for command in ("solve", "stream"):
        out = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).stdout
        text = " ".join(out.replace("│", " ").split())
        assert "whole solve" in text and "outside it" in text, command


def test_cli_result_reports_the_time_limit(tmp_path):
    out = tmp_path / "result.json"
    snapshot = SAMPLES / "merge" / "three.json"
    result = CliRunner().invoke(app, ["solve", str(snapshot), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.stderr
    assert json.loads(out.read_text())["report"]["time_limit_reached"] is False


def test_a_search_stopped_by_the_limit_is_not_explained(monkeypatch):
    """The deadline passes as the search hands over, with nothing found and nothing proven:
    the answer says so and spends no time explaining a search that was only stopped."""
    import dataclasses
    import math

    import agvcoord.methods.exact as exact
    import agvcoord.solve.search as search

    job = job_of("crossing-4way", "four-cyclic-close")
    clock = Clock()
    explained = []
    monkeypatch.setattr(search, "explain_infeasible", lambda *args: explained.append(args) or {})

    def late(state, outcome):
        clock.now = 100.0  # the limit has passed when the search hands over
        stopped = dataclasses.replace(outcome, status="unknown", orders=None, value=math.inf)
        return search.search_result(state, stopped)

    monkeypatch.setattr(exact, "search_result", late)
    result = solve_snapshot(
        job.snapshot,
        job.pre.css,
        SolveOptions(method="exact", diagnose=False, free_flow_first=False),
        Deadline(10.0, clock),
    )
    assert result.status == "infeasible"
    assert "reached before the search found a schedule" in (result.reason or "")
    assert report(result)["infeasibility_proven"] is False
    assert report(result)["suggestions"] == [{"option": "time_limit", "change": "raise"}]
    assert explained == []


def test_a_smoothing_with_waits_that_would_not_end_in_time_is_not_started(monkeypatch):
    """The smoothing with waits costs about 20 us a nonzero of its program (0.17-4.5 s on the
    campaign's 40-AGV snapshots): where less time is left, the optimal schedule stands as
    found, verified, and the result says the limit cut the smoothing."""
    import agvcoord.solve.schedule as schedule

    job = job_of("crossing-4way", "blocked")
    options = SolveOptions(allow_wait=True, diagnose=False)
    smoothed = solve_snapshot(job.snapshot, job.pre.css, options)
    assert "smoothing" in smoothed.model_extra["timings"]
    monkeypatch.setattr(schedule, "SMOOTH_SECONDS_PER_NONZERO", 1e6)  # never enough time
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == smoothed.status and result.agv_time == pytest.approx(smoothed.agv_time)
    assert verify_result(job.snapshot, result, allow_wait=True).passed
    assert "smoothing" not in result.model_extra["timings"]
    assert "smoothing" in report(result)["time_limit_stages"]
