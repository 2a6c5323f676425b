"""The command line: exit codes, stdout for machines, stderr for people."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
from conftest import SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.io.files import read_roadmap

runner = CliRunner()


def run(*args, input=None):
    return runner.invoke(app, [str(a) for a in args], input=input)


@pytest.fixture
def crossing(tmp_path):
    """A copy of the crossing sample in a scratch folder, so caches land there."""
    target = tmp_path / "crossing"
    shutil.copytree(SAMPLES / "crossing-4way", target)
    return target


def test_precompute_writes_cache_and_reports(crossing):
    result = run("precompute", crossing / "roadmap.yaml")
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["segments"] == 20
    assert summary["intersection_areas"] == 1
    assert summary["sector_count"] == 1
    # Every sector listed, with its area, its segments and their length: a script can check
    # the partition without reading the cache.
    roadmap = read_roadmap(crossing / "roadmap.yaml")
    (sector,) = summary["sectors"]
    assert sector["area"] == 1
    assert sorted(sector["segments"]) == sorted(roadmap.segments)
    assert sector["length"] == pytest.approx(sum(s.length for s in roadmap.segments.values()))
    assert 0 < sector["area_length"] <= sector["length"]
    assert summary["joined_segments"] == 0
    assert (crossing / "roadmap.agvcache.json").is_file()
    assert "colliding segment pairs" in result.stderr
    assert "sector length, largest" in result.stderr


def test_solve_uses_cache_silently_and_verifies(crossing):
    assert run("precompute", crossing / "roadmap.yaml").exit_code == 0
    result = run("solve", crossing / "two-crossing.json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["status"] == "optimal"
    assert data["report"]["verification"]["passed"] is True
    assert data["report"]["verification"]["min_separation_delta"] >= 1.0
    assert "on the fly" not in result.stderr
    assert "optimal" in result.stderr


def test_solve_without_cache_says_so(crossing):
    result = run("solve", crossing / "two-crossing.json")
    assert result.exit_code == 0
    assert "on the fly" in result.stderr
    assert json.loads(result.stdout)["status"] == "optimal"


def test_solve_to_file_then_verify(crossing, tmp_path):
    out = tmp_path / "result.json"
    result = run("solve", crossing / "four-cyclic.json", "-o", out, "--quiet")
    assert result.exit_code == 0
    assert result.stdout == "" and result.stderr == ""
    check = run("verify", crossing / "four-cyclic.json", out)
    assert check.exit_code == 0, check.stderr
    report = json.loads(check.stdout)
    assert report["passed"] is True
    assert "ok: optimal result holds" in check.stderr


def test_solve_reads_stdin(crossing):
    text = (
        (crossing / "two-crossing.json")
        .read_text()
        .replace('"roadmap.yaml"', json.dumps(str(crossing / "roadmap.yaml")))
    )
    result = run("solve", "-", input=text)
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["status"] == "optimal"


def test_infeasible_exits_3_and_still_writes_the_result(crossing, tmp_path):
    out = tmp_path / "r.json"
    result = run("solve", crossing / "too-slow-close.json", "-o", out)
    assert result.exit_code == 3
    data = json.loads(out.read_text())
    assert data["status"] == "infeasible"
    assert data["reason"]
    assert sorted(data["at_fault"]["vehicles"]) == ["east", "south"]
    assert "infeasible" in result.stderr
    assert run("verify", crossing / "too-slow-close.json", out).exit_code == 0


def test_verify_fails_a_tampered_result(crossing, tmp_path):
    out = tmp_path / "r.json"
    assert run("solve", crossing / "two-crossing.json", "-o", out, "-q").exit_code == 0
    data = json.loads(out.read_text())
    data["vehicles"][0]["segments"][0]["velocity"] = 9.0
    out.write_text(json.dumps(data))
    check = run("verify", crossing / "two-crossing.json", out)
    assert check.exit_code == 1
    assert json.loads(check.stdout)["passed"] is False
    assert "velocity 9 outside" in check.stderr


def test_table_output(crossing):
    result = run("solve", crossing / "close-crossing.json", "--table")
    assert result.exit_code == 0
    assert "Velocity profiles" in result.stdout
    assert "who goes first" in result.stdout
    with pytest.raises(json.JSONDecodeError):
        json.loads(result.stdout)


def test_objective_and_margin_options(crossing):
    result = run(
        "solve",
        crossing / "two-crossing.json",
        "--objective",
        "clearing-time",
        "--time-margin",
        "0.5",
    )
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["options"]["objective"] == "clearing-time"
    assert data["options"]["time_margin"] == 0.5
    assert data["options"]["allow_wait"] is False


def test_demo_prints_summary_and_json():
    result = run("demo")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["status"] == "optimal"
    assert len(data["vehicles"]) == 4
    assert "Velocity profiles" in result.stderr
    # four-cyclic is free flow: nobody has to go first. In four-cyclic-close somebody does.
    result = run("demo", "--snapshot", "four-cyclic-close")
    assert result.exit_code == 0, result.stderr
    assert "who goes first" in result.stderr


def test_demo_of_another_sample_solves_its_first_snapshot():
    """--sample alone used to ask for crossing-4way's four-cyclic in every sample."""
    result = run("demo", "--sample", "merge")
    assert result.exit_code in (0, 3), result.stderr
    assert json.loads(result.stdout)["status"] in ("optimal", "feasible", "infeasible")
    assert "solve merge/follower.json" in result.stderr


def test_demo_of_a_sample_without_snapshots_names_those_with():
    result = run("demo", "--sample", "double-lane")
    assert result.exit_code == 1
    assert result.stderr.strip() == (
        "error: sample 'double-lane' has no snapshot to solve (it is a roadmap for studies); "
        "these have: crossing-4way, merge, tjunction"
    )


def test_demo_lists_samples():
    result = run("demo", "--list")
    assert result.exit_code == 0
    assert "crossing-4way: " in result.stdout and "merge: " in result.stdout


def test_help_and_version():
    assert run("--help").exit_code == 0
    assert "Exit codes" in run("--help").stdout
    assert run("--version").stdout.startswith("agvcoord ")
    for command in ("precompute", "solve", "verify", "demo"):
        assert run(command, "--help").exit_code == 0


def test_module_entry_point_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "agvcoord", "--version"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0
    assert proc.stdout.startswith("agvcoord ")


@pytest.mark.parametrize("method", ["exact", "milp", "heuristic", "paper", "auto"])
def test_every_method_from_the_cli(crossing, method, tmp_path):
    """close-crossing on the pair model: north first, 92/3 s (see test_coordination)."""
    out = tmp_path / "r.json"
    snapshot = crossing / "close-crossing.json"
    result = run("solve", snapshot, "--method", method, "--zones", "pair", "-o", out, "-q")
    assert result.exit_code == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["solver"]["method"] == method
    assert data["agv_time"] == pytest.approx(92 / 3, rel=1e-6)
    # the heuristic proves it too: its depth-first search runs out of nodes within its budget
    assert data["status"] == ("feasible" if method == "paper" else "optimal")
    assert run("verify", snapshot, out).exit_code == 0


@pytest.mark.parametrize("method", ["exact", "milp", "heuristic", "paper", "auto", "negotiated"])
def test_every_method_from_the_cli_on_the_default_model(crossing, method, tmp_path):
    out = tmp_path / "r.json"
    snapshot = crossing / "close-crossing.json"
    result = run("solve", snapshot, "--method", method, "-o", out, "-q")
    assert result.exit_code == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["solver"]["method"] == method
    assert run("verify", snapshot, out).exit_code == 0
    exact = run("solve", snapshot, "--method", "exact", "-o", tmp_path / "e.json", "-q")
    assert exact.exit_code == 0
    best = json.loads((tmp_path / "e.json").read_text())["agv_time"]
    free_flow = data["report"]["free_flow_agv_time"]
    assert free_flow < best <= data["agv_time"] * (1 + 1e-7)
    if method in ("milp", "auto"):
        assert data["status"] == "optimal"
        assert data["agv_time"] == pytest.approx(best, rel=1e-6)


def test_allow_wait_from_the_cli_and_verify_reads_it(crossing, tmp_path):
    out = tmp_path / "r.json"
    assert run("solve", crossing / "too-slow-close.json", "-o", out, "-q").exit_code == 3
    result = run("solve", crossing / "too-slow-close.json", "--allow-wait", "-o", out, "-q")
    assert result.exit_code == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["options"]["allow_wait"] is True
    assert max(s["wait"] for v in data["vehicles"] for s in v["segments"]) > 0
    assert run("verify", crossing / "too-slow-close.json", out).exit_code == 0


def test_zones_segment_from_the_cli(crossing):
    pair = run("solve", crossing / "slow-leader.json", "--zones", "pair")
    assert pair.exit_code == 3
    fixes = json.loads(pair.stdout)["report"]["diagnosis"]["fixes"]
    assert any(f.get("option") == "zone_model" and f.get("value") == "segment" for f in fixes)
    segment = run("solve", crossing / "slow-leader.json", "--zones", "segment")
    assert segment.exit_code == 0, segment.stderr
    default = run("solve", crossing / "slow-leader.json")
    assert default.exit_code == 0, default.stderr
    assert json.loads(default.stdout)["agv_time"] < json.loads(segment.stdout)["agv_time"]


@pytest.mark.parametrize(
    "args",
    [["--method", "magic"], ["--zones", "lanes"], ["--objective", "speed"], ["--time-limit", "0"]],
)
def test_bad_option_values_are_usage_errors(crossing, args):
    result = run("solve", crossing / "two-crossing.json", *args)
    assert result.exit_code == 2
    assert "Traceback" not in result.stderr


def test_no_diagnose_skips_the_core(crossing):
    result = run("solve", crossing / "too-slow-close.json", "--no-diagnose")
    assert result.exit_code == 3
    assert "diagnosis" not in json.loads(result.stdout)["report"]


def _commands(group, path=()):
    """Every command of the CLI with the words that call it."""
    for name, command in group.commands.items():
        if hasattr(command, "commands"):
            yield from _commands(command, (*path, name))
        else:
            yield (*path, name), command


def test_help_keeps_the_units():
    """rich reads ``[m]`` as markup and drops it: every unit of an option's help must show."""
    import re

    import typer

    units = re.compile(r"\[(?:m|s|m/s|-|%)\]")
    checked = 0
    for words, command in _commands(typer.main.get_command(app)):
        wanted = [u for p in command.params for u in units.findall(getattr(p, "help", "") or "")]
        if not wanted:
            continue
        shown = runner.invoke(app, [*words, "--help"], env={"COLUMNS": "250"}, color=False)
        assert shown.exit_code == 0, shown.output
        for unit in wanted:
            assert unit in shown.output, (words, unit)
        checked += 1
    assert checked >= 5


@pytest.mark.parametrize("time_margin", ["inf", "1e300", "1e12"])
def test_a_time_margin_beyond_the_bound_is_a_usage_error(tmp_path, time_margin):
    # Second sweep of issue 13: --time-margin inf was an internal error (ValueError), 1e200 leaked
    # numpy overflow warnings from the paper's method, and 1e12 made the negotiated schedule fail
    # its own verification (seconds lost next to the margin in floating point).
    snapshot = SAMPLES / "crossing-4way" / "two-crossing.json"
    for command in (["solve", str(snapshot), "-o", str(tmp_path / "r.json")], ["stream"]):
        extra = ["--cache", str(tmp_path / "none.cache")] if command == ["stream"] else []
        result = runner.invoke(app, [*command, *extra, "--time-margin", time_margin], input="")
        assert result.exit_code == 2, result.stderr
        assert "internal error" not in result.stderr
        assert "--time-margin" in result.stderr
    assert not (tmp_path / "r.json").exists()


def test_solve_options_refuse_a_margin_beyond_max_margin():
    from agvcoord.solve.options import MAX_MARGIN, SolveOptions

    assert SolveOptions(time_margin=MAX_MARGIN).time_margin == MAX_MARGIN
    with pytest.raises(ValueError, match="margin must be in"):
        SolveOptions(time_margin=MAX_MARGIN * 10)


def test_quiet_milp_solve_prints_nothing_even_from_highs(tmp_path):
    # Second sweep of issue 13: HiGHS printf()s "HighsMipSolverData::
    # transformNewIntegerFeasibleSolution tmpSolver.run();" on this snapshot; it was sent to
    # stderr, so `solve -q` was not quiet. Native output is dropped now (a subprocess: the
    # print goes to file descriptor 1, which CliRunner does not capture).
    roadmap = SAMPLES / "double-lane" / "roadmap.yaml"
    vehicles = [
        ("v0", ["s2_straight1", "s2_straight2"], 0.5),
        ("v1", ["w1_in7", "w1_straight1", "w1_straight2", "w1_straight3"], None),
        ("v2", ["s1_in5", "s1_in6", "s1_in7", "s1_straight1", "s1_straight2"], None),
        ("v3", ["e1_in7", *(f"e1_straight{k}" for k in range(1, 5)), "w1_out1"], 0.5),
    ]
    snapshot = {
        "roadmap": str(roadmap),
        "vehicles": [
            {"id": i, "path": p, "offset": 0.0, **({"v_max": v} if v else {})}
            for i, p, v in vehicles
        ],
    }
    path = tmp_path / "s.json"
    path.write_text(json.dumps(snapshot))
    proc = subprocess.run(
        [sys.executable, "-m", "agvcoord", "solve", str(path), "--method", "milp", "-q", "-o", "-"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert json.loads(proc.stdout)["status"] == "optimal"


@pytest.mark.parametrize("command", ["solve", "verify"])
def test_stdin_that_is_not_utf8_is_one_input_error(command):
    # Second sweep of issue 13: `solve -` and `verify SNAPSHOT -` crashed on such bytes
    # ("internal error (UnicodeEncodeError: ... surrogates not allowed)") in the YAML reader.
    snapshot = SAMPLES / "crossing-4way" / "two-crossing.json"
    args = ["solve", "-", "-r", str(SAMPLES / "crossing-4way" / "roadmap.yaml"), "-o", "-"]
    if command == "verify":
        args = ["verify", str(snapshot), "-"]
    proc = subprocess.run(
        [sys.executable, "-m", "agvcoord", *args],
        input=b"a: \xff\xfe",
        capture_output=True,
        check=False,
        env={**os.environ, "LC_ALL": "C.UTF-8"},
    )
    assert proc.returncode == 1
    assert (
        proc.stderr.decode()
        == "error: <stdin>: character 4: not UTF-8 text; expected a YAML or JSON document\n"
    )
    assert proc.stdout == b""


# --------------------------------------------------------------------------------------
# Start-up: the command line imports the library only when a command runs

HEAVY = ("numpy", "scipy", "pydantic", "matplotlib")

#: What the command line may load of agvcoord before a command runs: itself, and the light
#: modules of the names its choices list.
LIGHT = {
    "agvcoord",
    "agvcoord.errors",
    "agvcoord.io",
    "agvcoord.io.formats",
    "agvcoord.methods",
    "agvcoord.sim",
    "agvcoord.solve",
    "agvcoord.solve.options",
}

#: Run in a fresh interpreter: after importing agvcoord.cli and, when argv is given, running
#: the app with it, the last line of stderr is the JSON of the heavy modules loaded, of the
#: agvcoord modules loaded, and of whether typer itself loaded pydantic (typer >= 0.2x
#: converts parameters with pydantic in typer._adapters, for --help too).
PROBE = """\
import json, sys
heavy = {heavy!r}
import agvcoord.cli
argv = {argv!r}
if argv is not None:
    sys.argv = ["agvcoord", *argv]
    try:
        agvcoord.cli.main()
    except SystemExit as done:
        assert done.code in (0, None), done.code
loaded = sorted(m for m in sys.modules if m.split(".")[0] in heavy and "." not in m)
ours = sorted(m for m in sys.modules if m.split(".")[0] == "agvcoord")
print(json.dumps([loaded, ours, "typer._adapters" in sys.modules]), file=sys.stderr)
"""


@pytest.mark.parametrize(
    "argv", [None, ["--help"], ["solve", "--help"], ["simulate", "--help"]], ids=str
)
def test_the_command_line_starts_without_the_heavy_libraries(argv):
    proc = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY, argv=argv)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    if argv is not None:
        assert "Usage:" in proc.stdout
    heavy, ours, typer_uses_pydantic = json.loads(proc.stderr.splitlines()[-1])
    assert heavy == (["pydantic"] if typer_uses_pydantic else [])
    library = [m for m in ours if m not in LIGHT and not m.startswith("agvcoord.cli")]
    assert library == []
    assert "agvcoord.cli.render" not in ours  # rich's tables wait for a command to print


def test_the_choices_are_the_librarys_names():
    from agvcoord.cli.options import (
        LayoutFormat,
        Method,
        Objective,
        Strategy,
        VdaVersion,
        ZoneModel,
    )
    from agvcoord.io.formats import LAYOUT_FORMATS, VDA5050_VERSIONS
    from agvcoord.sim import STRATEGIES
    from agvcoord.solve.options import METHODS, OBJECTIVES, ZONE_MODELS

    for choice, names in (
        (Method, METHODS),
        (Objective, OBJECTIVES),
        (ZoneModel, ZONE_MODELS),
        (Strategy, STRATEGIES),
        (LayoutFormat, LAYOUT_FORMATS),
        (VdaVersion, VDA5050_VERSIONS),
    ):
        assert tuple(c.value for c in choice) == names
    result = run("solve", "-h")
    assert all(name in result.stdout for name in METHODS)


def test_a_bug_is_one_internal_error_line_and_exit_1(crossing, monkeypatch):
    import agvcoord.cli.solve

    def bug(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(agvcoord.cli.solve, "open_job", bug)
    result = run("solve", crossing / "two-crossing.json")
    assert result.exit_code == 1
    assert result.stdout == ""
    assert result.stderr.splitlines() == [
        "error: internal error (RuntimeError: boom); this is a bug in agvcoord, please report "
        "it with the input files (set AGVCOORD_DEBUG=1 for a traceback)"
    ]


def test_an_infeasible_solve_prints_the_fixes_as_hints_with_their_flags(crossing):
    """The library says what would fix it as data; the command words it with its flags."""
    result = run("solve", crossing / "blocked.json")
    assert result.exit_code == 3, result.stderr
    data = json.loads(result.stdout)
    assert "--" not in data["reason"]  # no flag in the library's reason
    fixes = data["report"]["diagnosis"]["fixes"]
    assert any(f.get("option") == "allow_wait" for f in fixes)
    hints = [line for line in result.stderr.splitlines() if line.startswith("hint: ")]
    assert any(line.endswith("(--allow-wait)") for line in hints), result.stderr
    # and the hint's advice holds: waiting gives a schedule that passes verify
    waited = run("solve", crossing / "blocked.json", "--allow-wait", "-o", crossing / "w.json")
    assert waited.exit_code == 0, waited.stderr
    checked = run("verify", crossing / "blocked.json", crossing / "w.json")
    assert checked.exit_code == 0, checked.stderr


def test_qp_solver_picks_the_smoothing_backend(crossing):
    pytest.importorskip("osqp")
    result = run("solve", crossing / "four-crossing.json", "--qp-solver", "osqp", "-q")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["solver"]["schedule"].endswith("by osqp")
    out = crossing / "osqp.json"
    out.write_text(result.stdout)
    assert run("verify", crossing / "four-crossing.json", out).exit_code == 0


def test_an_unknown_qp_solver_is_one_error_line(crossing):
    result = run("solve", crossing / "four-crossing.json", "--qp-solver", "no-such-solver")
    assert result.exit_code == 1
    assert result.stdout == ""
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "no-such-solver" in errors[0], result.stderr
    assert "internal error" not in result.stderr
