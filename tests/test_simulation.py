"""Whole-warehouse simulation: tasks, routing, both strategies, traces, deadlocks."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import SnapshotError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.disk import read_document
from agvcoord.io.files import read_roadmap
from agvcoord.io.text import parse_text
from agvcoord.io.traces import check_trace
from agvcoord.model.tasks import Router, Task, Tasks, load_tasks, random_tasks
from agvcoord.sim.simulation import fleet_tasks, plan_options, simulate_warehouse
from agvcoord.solve.coordination import SolveOptions

WAREHOUSE = SAMPLES / "warehouse"
runner = CliRunner()


@pytest.fixture(scope="module")
def warehouse():
    roadmap = read_roadmap(WAREHOUSE / "roadmap.yaml")
    return (
        roadmap,
        precompute(roadmap),
        load_tasks(read_document(WAREHOUSE / "tasks.yaml"), roadmap),
    )


def test_warehouse_sample_is_like_fig_6(warehouse):
    _, pre, tasks = warehouse
    assert len(pre.sectors) == 9
    assert len(pre.areas) == 5  # T and cross junctions; the corners' two turns never meet
    assert all(
        sum(1 for s in sec.segments if any(pre.segment_ids[m] == s for a in pre.areas for m in a))
        >= 0
        for sec in pre.sectors
    )
    assert len(tasks.agvs) == 20 and len(tasks.tasks) == 30 and len(tasks.stations) == 12


def test_router_finds_shortest_paths(warehouse):
    roadmap, _, _ = warehouse
    router = Router(roadmap)
    path = router.route("J11J12N2", "J11J12N5")  # three segments straight up the lane
    assert path == ["J11J12_3", "J11J12_4", "J11J12_5"]
    assert router.route("J11J12N2", "J11J12N2") == []
    # Against the lane: around the block, so much longer, but it exists.
    back = router.route("J11J12N5", "J11J12N2")
    assert back is not None and sum(roadmap.segments[s].length for s in back) > 50


def test_tasks_file_errors(warehouse):
    roadmap, _, _ = warehouse
    text = """
agvs:
  - {id: a, start: J11J12N2}
  - {id: a, start: nowhere}
tasks:
  - {id: t1, pick: J11J12N5, drop: nowhere}
  - {id: t2, pick: J11J12N5, drop: J12J13N5, agv: ghost}
"""
    with pytest.raises(SnapshotError) as info:
        load_tasks(parse_text(text, "t.yaml"), roadmap)
    messages = "\n".join(str(p) for p in info.value.problems)
    assert "duplicate AGV id 'a'" in messages
    assert "unknown node 'nowhere'" in messages
    assert "unknown AGV 'ghost'" in messages


def test_task_without_a_path_is_an_input_error(tmp_path):
    road = tmp_path / "r.yaml"
    road.write_text(
        "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}\nnodes:\n  - {id: A, x: 0, y: 0}\n"
        "  - {id: B, x: 10, y: 0}\nsegments:\n  - {id: ab, from: A, to: B}\n"
    )
    roadmap = read_roadmap(road)
    doc = parse_text("agvs: [{id: a, start: A}]\ntasks: [{id: t, pick: B, drop: A}]\n", "t.yaml")
    with pytest.raises(SnapshotError, match="no path from 'B' to 'A'"):
        load_tasks(doc, roadmap)


@pytest.mark.parametrize("strategy", ["optimized", "negotiated"])
def test_both_strategies_finish_safely(warehouse, strategy, tmp_path):
    roadmap, pre, base = warehouse
    tasks = random_tasks(base, 12, np.random.default_rng(3), 6)
    trace = tmp_path / "trace.jsonl"
    with trace.open("w") as handle:
        result = simulate_warehouse(roadmap, pre, tasks, strategy, trace=handle)
    assert result.tasks_done == result.tasks_total == 12
    assert not result.deadlock
    assert result.min_separation >= roadmap.delta
    assert result.total_time == max(result.completion.values())
    report = check_trace(trace, roadmap)
    assert report["passed"] and report["steps"] == result.steps
    assert report["min_separation"] == pytest.approx(result.min_separation, abs=1e-5)
    if strategy == "optimized":
        assert result.resolves > 0


def test_followers_and_paths_ending_inside_an_area(warehouse):
    roadmap, pre, _ = warehouse
    # Two AGVs on one lane into the centre junction, the first ending inside the junction
    # box (J22SS2 is a node of the northbound straight through J22), and one crossing it.
    tasks = Tasks(
        {"lead": "J21J22N5", "follow": "J21J22N2", "cross": "J32J22N3"},
        (
            Task("ends-inside", "J21J22N7", "J22SS2", 0.0, "lead"),
            Task("follows", "J21J22N4", "J22J23N4", 0.0, "follow"),
            Task("crosses", "J32J22N5", "J22J12N4", 0.0, "cross"),
        ),
    )
    router = Router(roadmap)
    assert all(router.route(t.pick, t.drop) for t in tasks.tasks)
    for strategy in ("optimized", "negotiated"):
        result = simulate_warehouse(roadmap, pre, tasks, strategy)
        assert result.tasks_done == 3 and not result.deadlock
        assert result.min_separation >= roadmap.delta


def test_head_on_on_a_two_way_lane_is_a_reported_deadlock(tmp_path):
    road = tmp_path / "r.yaml"
    road.write_text(
        "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}\nnodes:\n  - {id: A, x: 0, y: 0}\n"
        "  - {id: M, x: 10, y: 0}\n  - {id: B, x: 20, y: 0}\nsegments:\n"
        "  - {id: am, from: A, to: M}\n  - {id: mb, from: M, to: B}\n"
        "  - {id: bm, from: B, to: M}\n  - {id: ma, from: M, to: A}\n"
    )
    tasks_file = tmp_path / "t.yaml"
    tasks_file.write_text(
        "agvs: [{id: west, start: A}, {id: east, start: B}]\n"
        "tasks: [{id: go-east, pick: M, drop: B, agv: west}, {id: go-west, pick: M, drop: A, agv: east}]\n"
    )
    result = runner.invoke(
        app, ["simulate", str(road), str(tasks_file), "--strategy", "negotiated", "-q"]
    )
    assert result.exit_code == 3
    summary = json.loads(result.stdout)
    assert summary["finished"] is False
    assert sorted(summary["deadlock"]) == ["east", "west"]
    assert summary["min_separation"] >= 1.0


def test_cli_simulate_and_verify_trace(tmp_path):
    trace = tmp_path / "t.jsonl"
    out = tmp_path / "s.json"
    result = runner.invoke(
        app,
        [
            "simulate",
            str(WAREHOUSE / "roadmap.yaml"),
            str(WAREHOUSE / "tasks.yaml"),
            "--agvs",
            "5",
            "--random-tasks",
            "8",
            "--seed",
            "2",
            "--trace",
            str(trace),
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.stderr
    summary = json.loads(out.read_text())
    assert summary["finished"] and summary["tasks_done"] == 8
    assert "optimized: finished" in result.stderr
    check = runner.invoke(app, ["verify-trace", str(WAREHOUSE / "roadmap.yaml"), str(trace)])
    assert check.exit_code == 0, check.stderr
    assert json.loads(check.stdout)["passed"] is True


def test_verify_trace_catches_a_collision_and_bad_lines(tmp_path):
    trace = tmp_path / "t.jsonl"
    trace.write_text(
        '{"t": 0.0, "positions": {"a": [0, 0], "b": [3, 0]}}\n'
        '{"t": 0.1, "positions": {"a": [1, 0], "b": [1.5, 0]}}\n'
    )
    result = runner.invoke(app, ["verify-trace", str(WAREHOUSE / "roadmap.yaml"), str(trace)])
    assert result.exit_code == 1
    assert "line 2: t = 0.1 s: 'a' and 'b' are 0.5000 m apart" in result.stderr
    trace.write_text('{"t": 0.0, "positions": {"a": [0, 0]}}\nnot json\n')
    result = runner.invoke(app, ["verify-trace", str(WAREHOUSE / "roadmap.yaml"), str(trace)])
    assert result.exit_code == 1
    assert "line 2" in result.stderr and "Traceback" not in result.stderr


def test_warehouse_study_rows_and_summary():
    from agvcoord.sim.study import WarehouseSeries, run_warehouse_study, summarize_warehouse

    series = [WarehouseSeries(1, True, 2), WarehouseSeries(4, False, 1)]
    rows = run_warehouse_study([3], series, seed=4)
    assert len(rows) == 2 * (2 + 1) and {r["strategy"] for r in rows} == {"optimized", "negotiated"}
    assert {r["tasks_total"] for r in rows if r["series"] == "1 per AGV"} == {3}
    assert {r["tasks_total"] for r in rows if r["series"] == "4 tasks"} == {4}
    per_agv, fixed = summarize_warehouse(rows)
    assert (per_agv["series"], fixed["series"]) == ("1 per AGV", "4 tasks")
    assert per_agv["n_agvs"] == 3 and per_agv["both_finished"] == 2 and fixed["runs"] == 1
    assert per_agv["optimized_total_mean"] > 0 and per_agv["negotiated_total_mean"] > 0
    assert per_agv["optimized_deadlocks"] == 0 and per_agv["optimized_deadlock_share"] == 0.0


def test_warehouse_summary_counts_deadlocked_runs():
    """The summary counted deadlocks from a field the rows never had: always 0."""
    from agvcoord.sim.study import summarize_warehouse

    def row(strategy, run, deadlocked):
        return {
            "series": "2 per AGV",
            "n_agvs": 4,
            "run": run,
            "strategy": strategy,
            "finished": not deadlocked,
            "deadlocked": deadlocked,
            "total_time": 100.0 + run,
            "waiting_time": 1.0,
            "min_separation": 1.3,
        }

    rows = [row("optimized", r, r == 0) for r in range(4)]
    rows += [row("negotiated", r, False) for r in range(4)]
    (entry,) = summarize_warehouse(rows)
    assert entry["optimized_deadlocks"] == 1 and entry["optimized_deadlock_share"] == 0.25
    assert entry["negotiated_deadlocks"] == 0 and entry["both_finished"] == 3


def test_cli_warehouse_study_runs_both_series(tmp_path):
    out = tmp_path / "study"
    result = runner.invoke(
        app,
        [
            "bench",
            "warehouse",
            "--agvs",
            "3",
            "--runs",
            "1",
            "--tasks-per-agv",
            "1",
            "--tasks",
            "2",
            "--tasks-runs",
            "1",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert [g["series"] for g in summary["groups"]] == ["1 per AGV", "2 tasks"]
    assert "runs that deadlocked: optimized 0/1, negotiated 0/1" in result.stderr
    header = (out / "runs.csv").read_text().splitlines()[0].split(",")
    assert "series" in header and "deadlocked" in header
    assert (out / "fig10_total_time.png").read_bytes().startswith(b"\x89PNG")


def test_followers_across_a_sector_border(warehouse):
    """J11J21_6 (sector S11) and J11J21_7 (S21) share a node: border segments that collide."""
    roadmap, pre, _ = warehouse
    sector = {sid: s.id for s in pre.sectors for sid in s.segments}
    assert sector["J11J21_6"] != sector["J11J21_7"]
    assert "J11J21_7" in pre.css["J11J21_6"]
    tasks = Tasks(
        {"ahead": "J11J21N6", "behind": "J11J21N4", "across": "J21J22N2"},
        (
            Task("a", "J11J21N8", "J21J31N3", 0.0, "ahead"),
            Task("b", "J11J21N6", "J21J22N5", 0.0, "behind"),
            Task("c", "J21J22N4", "J22J23N2", 0.0, "across"),
        ),
    )
    for strategy in ("optimized", "negotiated"):
        result = simulate_warehouse(roadmap, pre, tasks, strategy)
        assert result.tasks_done == 3 and not result.deadlock, strategy
        assert result.min_separation >= roadmap.delta


LINE = (
    "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}\nnodes:\n  - {id: A, x: 0, y: 0}\n"
    "  - {id: M, x: 10, y: 0}\n  - {id: B, x: 20, y: 0}\n  - {id: C, x: 0, y: 10}\n"
    "  - {id: D, x: 20, y: 10}\nsegments:\n  - {id: am, from: A, to: M}\n"
    "  - {id: mb, from: M, to: B}\n  - {id: cd, from: C, to: D}\n"
)


def _strict_json(text):
    """JSON as the standard says it: no Infinity or NaN."""

    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("strategy", ["optimized", "negotiated"])
@pytest.mark.parametrize(
    "tasks",
    [
        "agvs: [{id: a, start: A}]\ntasks: [{id: t, pick: M, drop: B}]\n",
        "agvs: [{id: a, start: A}, {id: b, start: C}]\ntasks: []\n",
        "agvs: [{id: a, start: A}, {id: b, start: C}]\ntasks: [{id: t, pick: M, drop: M}]\n",
        "agvs: [{id: a, start: A}]\ntasks: [{id: t, pick: A, drop: A}]\n",
    ],
    ids=["one-agv", "no-tasks", "pick-is-drop", "pick-is-drop-where-it-stands"],
)
def test_at_most_one_agv_on_the_floor_has_no_closest_approach(tmp_path, tasks, strategy):
    road, tasks_file, trace = tmp_path / "r.yaml", tmp_path / "t.yaml", tmp_path / "t.jsonl"
    road.write_text(LINE)
    tasks_file.write_text(tasks)
    result = runner.invoke(
        app, ["simulate", str(road), str(tasks_file), "--strategy", strategy, "--trace", str(trace)]
    )
    assert result.exit_code == 0, result.stderr
    summary = _strict_json(result.stdout)
    assert summary["finished"] is True and summary["tasks_done"] == summary["tasks_total"]
    assert summary["min_separation"] is None
    assert "no two AGVs on the floor at once" in result.stderr
    check = runner.invoke(app, ["verify-trace", str(road), str(trace)])
    assert check.exit_code == 0, check.stderr
    report = _strict_json(check.stdout)
    assert report["passed"] and report["min_separation"] is None and report["closest"] is None


@pytest.mark.parametrize(
    "text", ["", '{"t": 0.1, "positions": {"a": [0, 0]}}\n{"t": 0.2, "positions": {}}\n']
)
def test_verify_trace_without_two_agvs(tmp_path, text):
    road, trace = tmp_path / "r.yaml", tmp_path / "t.jsonl"
    road.write_text(LINE)
    trace.write_text(text)
    result = runner.invoke(app, ["verify-trace", str(road), str(trace)])
    assert result.exit_code == 0, result.stderr
    report = _strict_json(result.stdout)
    assert report["passed"] and report["min_separation"] is None
    assert "internal error" not in result.stderr and "no two AGVs" in result.stderr


@pytest.mark.parametrize("strategy", ["optimized", "negotiated"])
def test_tasks_released_late_are_waited_for_not_a_deadlock(tmp_path, strategy):
    road, tasks_file, trace = tmp_path / "r.yaml", tmp_path / "t.yaml", tmp_path / "t.jsonl"
    road.write_text(LINE)
    tasks_file.write_text(
        "agvs: [{id: a, start: A}, {id: b, start: C}]\n"
        "tasks: [{id: t1, pick: M, drop: B, release: 100}, {id: t2, pick: C, drop: D, release: 100}]\n"
    )
    result = runner.invoke(
        app,
        ["simulate", str(road), str(tasks_file), "--strategy", strategy, "--trace", str(trace)],
    )
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["finished"] and summary["tasks_done"] == 2 and summary["deadlock"] == []
    # Both drive 20 m at 1.5 m/s once released, not before.
    for vehicle in summary["vehicles"].values():
        assert vehicle["completion_time"] >= 100 + 20 / 1.5 - 0.2
    frames = [json.loads(line) for line in trace.read_text().splitlines()]
    starts = {"a": [0.0, 0.0], "b": [0.0, 10.0]}
    assert all(f["positions"][i] == starts[i] for f in frames if f["t"] < 100 for i in starts)
    assert runner.invoke(app, ["verify-trace", str(road), str(trace)]).exit_code == 0


def test_a_run_that_stops_says_why_and_a_deadlock_names_agvs(tmp_path):
    road, tasks_file = tmp_path / "r.yaml", tmp_path / "t.yaml"
    road.write_text(LINE)
    # After t1 the AGV stands at B, from where A cannot be reached on the one-way lane.
    tasks_file.write_text(
        "agvs: [{id: a, start: A}]\n"
        "tasks: [{id: t1, pick: M, drop: B, agv: a}, {id: t2, pick: A, drop: M, agv: a}]\n"
    )
    result = runner.invoke(app, ["simulate", str(road), str(tasks_file)])
    assert result.exit_code == 3
    summary = json.loads(result.stdout)
    assert summary["tasks_done"] == 1 and not summary["finished"]
    assert summary["stopped"] == "unreachable" and summary["unreachable_tasks"] == ["t2"]
    assert summary["deadlock"] == [] and "deadlock" not in result.stderr
    assert "no AGV can reach task(s) t2" in result.stderr


def test_verify_trace_rejects_3d_positions_time_going_back_and_positions_off_the_roadmap(
    tmp_path,
):
    road, trace = tmp_path / "r.yaml", tmp_path / "t.jsonl"
    road.write_text(LINE)

    def check(lines, *options):
        trace.write_text("".join(json.dumps(line) + "\n" for line in lines))
        result = runner.invoke(app, ["verify-trace", str(road), str(trace), *options])
        return result, json.loads(result.stdout)

    good = {"a": [1.0, 0.0], "b": [5.0, 10.0]}
    result, report = check([{"t": 0.1, "positions": good}, {"t": 0.2, "positions": good}])
    assert result.exit_code == 0 and report["passed"]

    result, report = check([{"t": 0.1, "positions": {"a": [1.0, 0.0, 7.0], "b": [5.0, 10.0]}}])
    assert result.exit_code == 1 and not report["passed"]
    assert "the position of 'a' is [1.0, 0.0, 7.0], not [x, y]" in result.stderr

    for times in ([0.2, 0.1], [0.1, 0.1]):
        result, _ = check([{"t": t, "positions": good} for t in times])
        assert result.exit_code == 1
        assert f"line 2: t = {times[1]:g} s is not after t = {times[0]:g} s of line 1" in (
            result.stderr
        )

    off = {"a": [1.0, 0.5], "b": [5.0, 10.0]}  # 0.5 m beside segment am
    result, _ = check([{"t": 0.1, "positions": off}])
    assert result.exit_code == 1
    assert "'a' at (1, 0.5) is 0.5 m off the roadmap" in result.stderr
    result, _ = check([{"t": 0.1, "positions": off}], "--tolerance", "0.6")
    assert result.exit_code == 0, result.stderr

    # Many faults: one line each for the first 20, then a count.
    result, report = check([{"t": 1.0, "positions": off}] * 100)
    assert result.exit_code == 1
    assert report["problem_count"] == 100 + 99 and len(report["problems"]) == 20
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 21 and lines[-1].endswith("and 179 more problem(s) like these")
    assert "Traceback" not in result.stderr


CLI_OPTIONS = SolveOptions(zone_model="segment", allow_wait=False, diagnose=False, time_limit=2.0)


def test_an_agv_held_at_the_entrance_is_planned_standing(warehouse):
    """``follow`` is left out of the first plan of J32 (its segment touches ``lead``'s) and
    stops at the area's entrance; a later plan takes it in from there. Planned as if it still
    drove at v_min or more, it had to enter at once, behind ``lead``: no schedule, and the
    sector fell back to one AGV at a time with those inside at top speed."""
    roadmap, pre, _ = warehouse
    tasks = Tasks(
        {"lead": "J31J32N5", "follow": "J31J32N4", "west": "J22J32N9"},
        (
            Task("turn", "J31J32N6", "J32J22N4", 0.0, "lead"),
            Task("behind", "J31J32N6", "J32J22N4", 0.0, "follow"),
            Task("across", "J22J32N10", "J32J33N4", 0.0, "west"),
        ),
    )
    result = simulate_warehouse(roadmap, pre, tasks, "optimized", CLI_OPTIONS)
    assert result.finished and result.tasks_done == 3
    assert result.resolve_failures == 0
    assert result.min_separation >= roadmap.delta


def test_agvs_crossing_inside_an_area_do_not_lock_each_other(warehouse):
    """Four AGVs through the centre junction J22 (reduced from the 40-task runs of seeds 3
    and 4). A failed plan let the AGVs inside the area drive at top speed; two on crossing
    paths came nose to nose, the guard stopped both for good, and the run deadlocked."""
    roadmap, pre, _ = warehouse
    tasks = Tasks(
        {"v0": "J32J22N7", "v1": "J12J22N4", "v2": "J12J22N5", "v3": "J21J22N7"},
        (
            Task("t0", "J32J22N8", "J22J21N4", 0.0, "v0"),
            Task("t1", "J12J22N5", "J22J23N4", 0.0, "v1"),
            Task("t2", "J12J22N6", "J22J32N4", 0.0, "v2"),
            Task("t3", "J22SI", "J22J21N4", 0.0, "v3"),
        ),
    )
    for strategy in ("optimized", "negotiated"):
        result = simulate_warehouse(roadmap, pre, tasks, strategy, CLI_OPTIONS)
        assert result.finished and not result.deadlock, strategy
        assert result.tasks_done == 4 and result.min_separation >= roadmap.delta


@pytest.mark.parametrize(
    ("seed", "zones"),
    [
        pytest.param(3, "segment", marks=pytest.mark.slow),
        (4, "segment"),
        pytest.param(1, "geometry", marks=pytest.mark.slow),
        pytest.param(4, "geometry", marks=pytest.mark.slow),
    ],
)
def test_forty_random_tasks_finish_under_the_optimized_strategy(seed, zones, tmp_path):
    # geometry plans are made with the guard's clearance (and its collision sets); without
    # that the fleet deadlocked at seeds 1 and 4. (segment, the simulation's default, still
    # deadlocks at seed 1: a known gap, see README.)
    trace = tmp_path / "t.jsonl"
    result = runner.invoke(
        app,
        [
            "simulate",
            str(WAREHOUSE / "roadmap.yaml"),
            str(WAREHOUSE / "tasks.yaml"),
            "--random-tasks",
            "40",
            "--seed",
            str(seed),
            "--zones",
            zones,
            "--trace",
            str(trace),
            "-q",
        ],
    )
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["finished"] and summary["tasks_done"] == 40 and summary["deadlock"] == []
    check = runner.invoke(app, ["verify-trace", str(WAREHOUSE / "roadmap.yaml"), str(trace)])
    assert check.exit_code == 0, check.stderr


def test_fleet_tasks_draw_between_the_stations_for_the_first_agvs(warehouse):
    _, _, tasks = warehouse
    assert fleet_tasks(tasks) is tasks
    first = fleet_tasks(tasks, agvs=3)
    assert list(first.agvs) == list(tasks.agvs)[:3] and first.tasks == tasks.tasks
    drawn = fleet_tasks(tasks, 7, seed=5, agvs=4)
    assert len(drawn.tasks) == 7 and list(drawn.agvs) == list(tasks.agvs)[:4]
    assert all({t.pick, t.drop} <= set(tasks.stations) and t.pick != t.drop for t in drawn.tasks)
    assert fleet_tasks(tasks, 7, seed=5, agvs=4) == drawn  # the seed decides


def test_plan_options_are_the_simulations_defaults():
    options = plan_options("heuristic", "geometry", False)
    assert (options.method, options.zone_model, options.allow_wait) == (
        "heuristic",
        "geometry",
        False,
    )
    assert not options.diagnose and not plan_options().diagnose


def test_a_trace_line_reads_back_as_its_frame():
    """simulate writes its trace with io.traces.trace_line; parse_frames reads the same format."""
    import numpy as np

    from agvcoord.io.traces import parse_frames, trace_line

    line = trace_line(1.23456789, {"a": np.array([0.1234567, 2.0]), "b": (3.0, -4.5)})
    assert line.endswith("\n") and line.count("\n") == 1
    (frame,) = parse_frames(line + "\n" + trace_line(2.0, {"a": (0.0, 0.0)}), "<test>")[:1]
    assert frame["t"] == pytest.approx(1.234568)
    assert frame["positions"] == {"a": [0.123457, 2.0], "b": [3.0, -4.5]}
