"""The stream benchmark's pure parts: rows from result lines, the verdicts of issue 18, the
table's text and the command line. The benchmark itself (processes, timing) is not run here."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
if not (BENCHMARKS / "stream_figures.py").is_file():  # an sdist has tests but no benchmarks
    pytest.skip("benchmarks/ is not here", allow_module_level=True)
sys.path.insert(0, str(BENCHMARKS))

import stream  # noqa: E402
from stream_figures import (  # noqa: E402
    MAX_GAP,
    MIN_COVERAGE,
    MIN_OPTIMAL,
    MIN_SPEEDUP,
    TARGET_RATES,
    Check,
    Line,
    Run,
    done_when,
    done_when_report,
    header,
    heuristic_figures,
    heuristic_report,
    line_medians,
    parse_line,
    pooled_stats,
    row,
    sample_stats,
    stage_row,
)


def line(status: str = "optimal", agv_time: float | None = 10.0, **timings: float) -> Line:
    return Line(status, agv_time, {"total": 0.01, **timings})


def test_parse_line_keeps_status_agv_time_and_every_timing():
    text = json.dumps(
        {
            "line": 3,
            "status": "feasible",
            "agv_time": 41.5,
            "timings": {"total": 0.02, "search": 0.005, "smoothing": 0.003},
        }
    )
    parsed = parse_line(text)
    assert (parsed.status, parsed.agv_time, parsed.schedule) == ("feasible", 41.5, True)
    assert parsed.total == 0.02 and parsed.timings["search"] == 0.005
    refused = parse_line(json.dumps({"status": "infeasible", "timings": {"total": 0.001}}))
    assert refused.agv_time is None and not refused.schedule


def test_line_medians_take_each_lines_median_and_the_first_rounds_answer():
    rounds = [
        Run([line(total=t, search=t / 2), line("infeasible", None, total=1.0)], 1.0, 0.5)
        for t in (0.3, 0.1, 0.2)
    ]
    rounds[1].lines[1] = line("feasible", 12.0, total=3.0)  # a later round answers otherwise
    first, second = line_medians(rounds)
    assert first.total == pytest.approx(0.2) and first.timings["search"] == pytest.approx(0.1)
    assert second.status == "infeasible" and second.total == pytest.approx(1.0)
    with pytest.raises(ValueError, match="different numbers"):
        line_medians([rounds[0], Run(rounds[0].lines[:1], 1.0, 0.5)])


def test_sample_stats_shares_mix_and_median_rate_over_rounds():
    lines = [line()] * 6 + [line("feasible")] * 2 + [line("infeasible", None)] * 2
    # 10 results, 9 intervals: 9 s, 3 s and 1 s steady give 1, 3 and 9 results/s
    runs = [Run(list(lines), seconds, 0.4) for seconds in (9.0, 3.0, 1.0)]
    stats = sample_stats(runs)
    assert stats.results == 10 and stats.rate == pytest.approx(3.0)
    assert stats.schedules == pytest.approx(0.8)
    assert stats.optimal == pytest.approx(6 / 8)
    assert stats.mix == {"optimal": 6, "feasible": 2, "infeasible": 2}
    assert stats.start == pytest.approx(0.4)
    none = sample_stats([Run([line("infeasible", None)] * 3, 1.0, 0.1)])
    assert none.schedules == 0 and math.isnan(none.optimal)


def test_pooled_rate_is_all_intervals_over_all_steady_time_per_round():
    a = [Run([line()] * 11, seconds, 0.1) for seconds in (1.0, 2.0, 5.0)]  # 10 intervals
    b = [Run([line()] * 5, seconds, 0.1) for seconds in (1.0, 2.0, 1.0)]  # 4 intervals
    stats = pooled_stats([a, b])
    assert stats.results == 16 and stats.start is None
    # the rounds: 14 intervals in 2, 4 and 6 s; their median, not a mean of sample rates
    assert stats.rate == pytest.approx(14 / 4)


def stats_with(rate: float, schedules: int, optimal: int, results: int = 100):
    lines = (
        [line()] * optimal
        + [line("feasible")] * (schedules - optimal)
        + [line("infeasible", None)] * (results - schedules)
    )
    seconds = (results - 1) / rate
    return sample_stats([Run(lines, seconds, 0.1)])


def test_done_when_sets_a_throughput_only_where_the_issue_does():
    assert set(TARGET_RATES) == {8, 11}
    at_8 = done_when(8, stats_with(TARGET_RATES[8], 85, 81))
    assert at_8[0].what == "results/s" and all(c.passed for c in at_8)
    at_5 = done_when(5, stats_with(1.0, 100, 100))
    assert "results/s" not in [c.what for c in at_5] and all(c.passed for c in at_5)


@pytest.mark.parametrize(
    ("rate", "schedules", "optimal", "failing"),
    [
        (99.0, 90, 90, "results/s"),
        (150.0, 84, 84, "schedules"),
        (150.0, 90, 85, "proven optimal of schedules"),  # 85/90 < 95%
        (150.0, 0, 0, "schedules"),  # no schedules: optimal share is nan, fails too
    ],
)
def test_done_when_fails_on_the_figure_below_its_target(rate, schedules, optimal, failing):
    checks = done_when(11, stats_with(rate, schedules, optimal))
    assert failing in [c.what for c in checks if not c.passed]
    text = "; ".join(map(str, checks))
    assert "FAIL" in text and ">=" in text


def test_check_text_says_value_target_and_verdict():
    assert str(Check("results/s", 312.04, 300.0, "/s")) == "results/s 312.0/s (>= 300.0/s PASS)"
    gap = Check("gap", 0.0123, MAX_GAP, "%", at_most=True)
    assert not gap.passed and str(gap) == "gap 1.23% (<= 1.00% FAIL)"
    assert not Check("x", math.nan, 0.0, "x").passed


def test_done_when_report_needs_both_targets_and_all_placements():
    good8, good11 = stats_with(400.0, 90, 90), stats_with(150.0, 90, 90)
    bad11 = stats_with(50.0, 90, 90)
    passing = done_when_report([(8, "random", [good8]), (11, "random", [good11])])
    assert passing[-1] == "Done when: PASS"
    assert passing[1].startswith("  8 AGVs, random: PASS")
    failing = done_when_report(
        [(8, "random", [good8]), (11, "random", [good11]), (11, "queued", [bad11])]
    )
    assert failing[-1] == "Done when: FAIL" and "11 AGVs, queued: FAIL" in failing[3]
    # the verdict is of the last variant (this checkout), not of the other
    assert done_when_report([(8, "random", [bad11, good8]), (11, "random", [bad11, good11])])[
        -1
    ] == ("Done when: PASS")
    assert done_when_report([(8, "random", [good8])])[-1] == "Done when: not measured at 11 AGVs"


def test_heuristic_figures_line_by_line():
    exact = [
        line(agv_time=100.0, total=0.050, search=0.040),
        line(agv_time=200.0, total=0.010, search=0.008),
        line(agv_time=50.0, total=0.030, search=0.020),
        line(agv_time=80.0, total=0.020, search=0.010),
        line("infeasible", None, total=0.5, search=0.4),
    ]
    heuristic = [
        line("feasible", 100.5, total=0.004, search=0.001),
        line("feasible", 201.0, total=0.002, search=0.001),
        line("infeasible", None, total=0.006, search=0.002),  # exact has one: not covered
        line(agv_time=80.0, total=0.005, search=0.003),
        line("feasible", 70.0, total=0.003, search=0.001),  # exact has none: not counted
    ]
    fig = heuristic_figures(exact, heuristic)
    assert fig.median_exact == pytest.approx(0.030) and fig.median_heuristic == 0.004
    assert fig.speedup == pytest.approx(7.5)
    assert fig.search_exact == pytest.approx(0.020) and fig.search_heuristic == 0.001
    assert fig.both == 3 and fig.gap == pytest.approx((0.005 + 0.005 + 0.0) / 3)
    assert (fig.exact_schedules, fig.covered) == (4, 3)
    passed = {c.what: c.passed for c in fig.checks()}
    assert list(passed.values()) == [True, True, False]  # 3/4 covered < 99%
    assert MIN_SPEEDUP == 5 and MIN_COVERAGE == 0.99 and MIN_OPTIMAL == 0.95
    with pytest.raises(ValueError):
        heuristic_figures(exact, heuristic[:-1])


def test_heuristic_report_names_each_count_and_its_verdict():
    exact = sample_stats([Run([line(total=0.05, search=0.04)] * 4, 1.0, 0.1)])
    fast = sample_stats([Run([line(total=0.005, search=0.001)] * 4, 1.0, 0.1)])
    slow = sample_stats([Run([line(total=0.04, search=0.03)] * 4, 1.0, 0.1)])
    lines = heuristic_report([(8, "random", [exact, fast]), (11, "merge", [exact, slow])])
    assert lines[1].startswith("  8 AGVs, random: PASS") and "10.00x (>= 5.00x PASS)" in lines[2]
    assert lines[3].startswith(" 11 AGVs, merge: FAIL") and "1.25x (>= 5.00x FAIL)" in lines[4]


@pytest.mark.parametrize("labels", [["this"], ["other", "this"]])
def test_rows_line_up_with_the_header(labels):
    lines = [line(total=0.01), line("feasible", total=0.02), line("infeasible", None)]
    stats = [sample_stats([Run(lines, 1.0, 0.3)]) for _ in labels]
    top = header(labels)
    text = row(11, "queued", "t-junction", stats)
    assert len(text) == len(top)
    assert [i for i, c in enumerate(text) if c == "|"] == [i for i, c in enumerate(top) if c == "|"]
    assert "1/1/1/0" in text and " 67%" in text and " 50%" in text
    if len(labels) == 2:
        assert "this/other" in top and "+0.00" in text  # the same lines: no difference


def test_stage_row_compares_only_lines_both_spent_time_in():
    other = sample_stats(
        [Run([line(total=0.02, smoothing=0.004), line(total=0.01, smoothing=0.0)], 1.0, 0.1)]
    )
    this = sample_stats(
        [Run([line(total=0.02, smoothing=0.003), line(total=0.01, smoothing=0.002)], 1.0, 0.1)]
    )
    text = stage_row(8, "random", "double-lane", this, other, "smoothing")
    assert text.split()[4:7] == ["1", "4.00", "3.00"]  # one line smoothed in both: other, this
    assert "-1.00" in text and "-5.0%" in text  # -1 ms of other's 20 ms solve


def test_command_line_defaults_quick_and_variants(tmp_path):
    plain = stream.parse_args([])
    assert (plain.agvs, plain.runs, plain.rounds, plain.placements) == (
        "2,5,8,11,15",
        40,
        1,
        "random",
    )
    quick = stream.parse_args(["--quick", "--against", str(tmp_path)])
    assert (quick.agvs, quick.runs, quick.rounds) == ("8,11", 10, 1)
    assert stream.parse_args(["--heuristic"]).rounds == 3
    assert stream.parse_args(["--quick", "--runs", "4"]).runs == 4
    against = stream.variants_of(stream.parse_args(["--against", str(tmp_path)]))
    assert [v.label for v in against] == ["other", "this"]
    assert against[0].checkout == tmp_path.resolve() and against[1].checkout == stream.ROOT
    methods = stream.variants_of(stream.parse_args(["--heuristic", "--", "--time-limit", "2"]))
    assert [v.extra[-2:] for v in methods] == [("--method", "exact"), ("--method", "heuristic")]
    assert all("--time-limit" in v.extra for v in methods)
    with pytest.raises(SystemExit):
        stream.variants_of(stream.parse_args(["--heuristic", "--", "--method", "paper"]))


@pytest.mark.parametrize(
    "argv",
    [["--placements", "random,diagonal"], ["--lines"], ["--heuristic", "--against", "x"]],
)
def test_command_line_refuses(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        stream.parse_args(argv)
    assert stop.value.code == 2 and capsys.readouterr().err


def test_draw_places_and_says_why_not(tmp_path):
    path, unplaced = stream.draw("crossing-turns", 3, 4, 1, tmp_path, "queued")
    rows = [json.loads(text) for text in path.read_text().splitlines()]
    assert len(rows) + unplaced == 4 and rows
    assert all(len(r["vehicles"]) == 3 and r["roadmap"] == "roadmap.yaml" for r in rows)
    assert stream.draw("plain-crossing", 3, 2, 1, tmp_path, "merge") == "no merge on this junction"
    (tmp_path / "b").mkdir()
    again, _ = stream.draw("crossing-turns", 3, 4, 1, tmp_path / "b", "queued")
    assert again.read_text() == path.read_text()  # seeded
