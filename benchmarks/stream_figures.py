"""The numbers of the stream benchmark (``benchmarks/stream.py``), pure: result lines, runs,
the statistics of a row, the verdicts of issue 18 and the table's text.

Nothing here runs a process or touches a file, so it is tested apart
(``tests/test_benchmark_stream.py``).
"""

from __future__ import annotations

import collections
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

STATUSES = ("optimal", "feasible", "infeasible", "error")

#: Issue 18, "Done when": results/s of ``stream`` per AGV count, on one core.
TARGET_RATES = {8: 300.0, 11: 100.0}
#: ... at least this share of the results schedules ...
MIN_SCHEDULES = 0.85
#: ... and at least this share of those proven optimal.
MIN_OPTIMAL = 0.95
#: The heuristic: at least this many times faster than exact at the median solve ...
MIN_SPEEDUP = 5.0
#: ... AGV-Time at most this much above exact's on average ...
MAX_GAP = 0.01
#: ... and a schedule wherever exact has one on at least this share of those snapshots.
MIN_COVERAGE = 0.99

# --- one result line, one run of the stream, the numbers of a row (pure) --------------------


@dataclass(frozen=True)
class Line:
    """What the benchmark keeps of one result line: status, AGV-Time [s], timings [s]."""

    status: str
    agv_time: float | None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def schedule(self) -> bool:
        return self.status in ("optimal", "feasible")

    @property
    def total(self) -> float:
        return self.timings.get("total", 0.0)


def parse_line(text: str) -> Line:
    data = json.loads(text)
    agv_time = data.get("agv_time")
    timings = {k: float(v) for k, v in data.get("timings", {}).items()}
    return Line(data["status"], None if agv_time is None else float(agv_time), timings)


@dataclass
class Run:
    """One ``agvcoord stream`` process over one snapshot file."""

    lines: list[Line]
    steady_seconds: float  # first result to last, as the reader received them
    start_seconds: float  # to the first result, less its own solve


def rate(results: int, seconds: float) -> float:
    """Results per second from the first to the last: ``results - 1`` intervals."""
    return (results - 1) / seconds if results > 1 and seconds > 0 else math.nan


@dataclass
class Stats:
    """One variant's numbers on one row of the table."""

    results: int
    rate: float  # results/s, median over the rounds
    schedules: float  # share of results that are schedules
    optimal: float  # share of schedules proven optimal (nan without schedules)
    median: float  # solve [s], each line's the median over the rounds
    p95: float
    mix: collections.Counter[str]
    start: float | None  # [s], median over the rounds; None on a pooled row
    lines: list[Line]


def line_medians(runs: list[Run]) -> list[Line]:
    """Each line's status and AGV-Time of the first round, its timings the medians over all.

    Raises ``ValueError`` when the rounds gave different numbers of lines.
    """
    counts = {len(r.lines) for r in runs}
    if len(counts) != 1:
        raise ValueError(f"the rounds gave different numbers of results: {sorted(counts)}")
    out = []
    for same in zip(*(r.lines for r in runs), strict=True):
        keys = set().union(*(line.timings for line in same))
        timings = {k: float(np.median([line.timings.get(k, 0.0) for line in same])) for k in keys}
        out.append(Line(same[0].status, same[0].agv_time, timings))
    return out


def stats_of(lines: list[Line], rates: list[float], start: float | None) -> Stats:
    schedules = [line for line in lines if line.schedule]
    solves = [line.total for line in lines] or [math.nan]
    return Stats(
        results=len(lines),
        rate=float(np.median(rates)),
        schedules=len(schedules) / len(lines) if lines else math.nan,
        optimal=(
            sum(line.status == "optimal" for line in schedules) / len(schedules)
            if schedules
            else math.nan
        ),
        median=float(np.median(solves)),
        p95=float(np.percentile(solves, 95)),
        mix=collections.Counter(line.status for line in lines),
        start=start,
        lines=lines,
    )


def sample_stats(runs: list[Run]) -> Stats:
    """A sample's row: the median throughput over the rounds."""
    return stats_of(
        line_medians(runs),
        [rate(len(r.lines), r.steady_seconds) for r in runs],
        float(np.median([r.start_seconds for r in runs])),
    )


def pooled_stats(samples: list[list[Run]]) -> Stats:
    """The "all samples" row: per round, all results over all the steady time; the median
    of those over the rounds. ``samples`` holds each sample's rounds, in the same order."""
    rounds = zip(*samples, strict=True)
    rates = [
        sum(len(r.lines) - 1 for r in runs) / sum(r.steady_seconds for r in runs) for runs in rounds
    ]
    lines = [line for runs in samples for line in line_medians(runs)]
    return stats_of(lines, rates, None)


def line_diff(this: list[Line], other: list[Line], stage: str = "total") -> float:
    """Median over the lines of this line's ``stage`` minus the other's [s]."""
    return float(
        np.median(
            [
                a.timings.get(stage, 0.0) - b.timings.get(stage, 0.0)
                for a, b in zip(this, other, strict=True)
            ]
        )
    )


# --- verdicts (pure) ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """One figure against its target: ``value >= target`` (or ``<=`` with ``at_most``)."""

    what: str
    value: float
    target: float
    unit: str  # "/s", "%" (value and target are shares) or "x"
    at_most: bool = False

    @property
    def passed(self) -> bool:
        if math.isnan(self.value):
            return False
        return self.value <= self.target if self.at_most else self.value >= self.target

    def __str__(self) -> str:
        def show(x: float) -> str:
            if self.unit == "%":
                return f"{100 * x:.2f}%"
            return f"{x:.1f}{self.unit}" if self.unit == "/s" else f"{x:.2f}{self.unit}"

        sign = "<=" if self.at_most else ">="
        verdict = "PASS" if self.passed else "FAIL"
        return f"{self.what} {show(self.value)} ({sign} {show(self.target)} {verdict})"


def done_when(n_agvs: int, stats: Stats) -> list[Check]:
    """Issue 18's "Done when" for one AGV count's pooled row; throughput only where the issue
    sets a target (8 and 11 AGVs)."""
    checks = []
    if n_agvs in TARGET_RATES:
        checks.append(Check("results/s", stats.rate, TARGET_RATES[n_agvs], "/s"))
    checks.append(Check("schedules", stats.schedules, MIN_SCHEDULES, "%"))
    checks.append(Check("proven optimal of schedules", stats.optimal, MIN_OPTIMAL, "%"))
    return checks


@dataclass(frozen=True)
class HeuristicFigures:
    """The heuristic against exact on the same lines."""

    median_exact: float  # solve [s]
    median_heuristic: float
    search_exact: float  # timings.search [s], median
    search_heuristic: float
    both: int  # snapshots both have a schedule for
    gap: float  # mean of heuristic AGV-Time / exact AGV-Time - 1 over those
    exact_schedules: int  # snapshots exact has a schedule for
    covered: int  # of those, the heuristic has one too

    @property
    def speedup(self) -> float:
        return self.median_exact / self.median_heuristic if self.median_heuristic else math.nan

    @property
    def coverage(self) -> float:
        return self.covered / self.exact_schedules if self.exact_schedules else math.nan

    def checks(self) -> list[Check]:
        return [
            Check("exact/heuristic median solve", self.speedup, MIN_SPEEDUP, "x"),
            Check("mean AGV-Time over exact's", self.gap, MAX_GAP, "%", at_most=True),
            Check("heuristic schedule where exact has one", self.coverage, MIN_COVERAGE, "%"),
        ]


def heuristic_figures(exact: list[Line], heuristic: list[Line]) -> HeuristicFigures:
    """Compare two answers to the same snapshots, line by line."""
    if len(exact) != len(heuristic):
        raise ValueError(f"{len(exact)} exact results against {len(heuristic)} heuristic ones")
    pairs = list(zip(exact, heuristic, strict=True))
    gaps = [
        h.agv_time / e.agv_time - 1
        for e, h in pairs
        if e.schedule and h.schedule and e.agv_time and h.agv_time is not None
    ]
    with_exact = [h for e, h in pairs if e.schedule]

    def median(lines: list[Line], stage: str) -> float:
        return float(np.median([line.timings.get(stage, 0.0) for line in lines]))

    return HeuristicFigures(
        median_exact=median(exact, "total"),
        median_heuristic=median(heuristic, "total"),
        search_exact=median(exact, "search"),
        search_heuristic=median(heuristic, "search"),
        both=len(gaps),
        gap=float(np.mean(gaps)) if gaps else math.nan,
        exact_schedules=len(with_exact),
        covered=sum(h.schedule for h in with_exact),
    )


def _verdict(checks: list[Check]) -> str:
    return "PASS" if all(c.passed for c in checks) else "FAIL"


def done_when_report(pooled: list[tuple[int, str, list[Stats]]]) -> list[str]:
    """The "Done when" lines of the last variant (this checkout): one per AGV count and
    placement of ``pooled`` (its "all samples" rows), and the whole verdict, which needs every
    AGV count the issue sets a throughput for."""
    lines = ["Done when (issue 18), all samples:"]
    passed = {n: True for n in TARGET_RATES}
    for n, placement, stats in pooled:
        checks = done_when(n, stats[-1])
        lines.append(
            f"{n:>3} AGVs, {placement}: {_verdict(checks)}; " + "; ".join(map(str, checks))
        )
        if n in passed:
            passed[n] = passed[n] and all(c.passed for c in checks)
    missing = sorted(set(TARGET_RATES) - {n for n, _, _ in pooled})
    if missing:
        lines.append(f"Done when: not measured at {', '.join(map(str, missing))} AGVs")
    else:
        lines.append(f"Done when: {'PASS' if all(passed.values()) else 'FAIL'}")
    return lines


def heuristic_report(pooled: list[tuple[int, str, list[Stats]]]) -> list[str]:
    """The heuristic's lines, one pair per AGV count and placement of ``pooled`` (its "all
    samples" rows, exact first, then the heuristic)."""
    lines = ["The heuristic (issue 18): exact and heuristic on the same lines, all samples"]
    for n, placement, (exact, heur) in pooled:
        fig = heuristic_figures(exact.lines, heur.lines)
        checks = fig.checks()
        lines.append(
            f"{n:>3} AGVs, {placement}: {_verdict(checks)}; median solve exact "
            f"{ms(fig.median_exact, 0)} ms, heuristic {ms(fig.median_heuristic, 0)} ms; median "
            f"search exact {ms(fig.search_exact, 0)} ms, heuristic "
            f"{ms(fig.search_heuristic, 0)} ms; {fig.both} snapshots both schedule, "
            f"{fig.covered} of the {fig.exact_schedules} exact schedules have a heuristic one"
        )
        lines.append("      " + "; ".join(map(str, checks)))
    return lines


# --- the table (pure) ------------------------------------------------------------------------


def mix_text(mix: collections.Counter[str]) -> str:
    return "/".join(str(mix[k]) for k in STATUSES)


def ms(x: float, width: int = 8) -> str:
    return f"{1000 * x:>{width}.2f}"


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{100 * x:.0f}%"


#: The columns each variant has, in groups: title, width, the cell of a row's Stats.
COLUMNS: tuple[tuple[tuple[str, int, Callable[[Stats], str]], ...], ...] = (
    (("r/s", 11, lambda s: f"{s.rate:.1f}"),),
    (("sched", 11, lambda s: _pct(s.schedules)), ("opt", 9, lambda s: _pct(s.optimal))),
    (("med ms", 14, lambda s: ms(s.median, 0)), ("p95 ms", 14, lambda s: ms(s.p95, 0))),
    (("start", 11, lambda s: "" if s.start is None else f"{1000 * s.start:.0f}"),),
    (("mix", 15, lambda s: mix_text(s.mix)),),
)


def header(labels: list[str]) -> str:
    """The table's header for one variant or two (``labels``: other first, then this); two
    add this/other after the throughputs and the line-by-line difference after the times."""
    groups = []
    for i, group in enumerate(COLUMNS):
        text = "".join(f" {f'{t} {label}':>{w}}" for t, w, _ in group for label in labels)
        if len(labels) == 2 and i in (0, 2):
            text += f" {f'{labels[1]}/{labels[0]}':>10}" if i == 0 else f" {'diff ms':>8}"
        groups.append(text)
    return f"{'AGVs':>4} | {'placement':<9} {'sample':<15} {'results':>7} |" + " |".join(groups)


def row(n_agvs: int, placement: str, sample: str, stats: list[Stats]) -> str:
    """One row: the numbers of each variant side by side, as ``header`` names them."""
    groups = []
    for i, group in enumerate(COLUMNS):
        text = "".join(f" {cell(s):>{w}}" for _, w, cell in group for s in stats)
        if len(stats) == 2 and i == 0:
            text += f" {stats[1].rate / stats[0].rate:>10.2f}"
        if len(stats) == 2 and i == 2:
            text += f" {1000 * line_diff(stats[1].lines, stats[0].lines):>+8.2f}"
        groups.append(text)
    head = f"{n_agvs:>4} | {placement:<9} {sample:<15} {stats[0].results:>7} |"
    return head + " |".join(groups)


def stage_row(
    n_agvs: int, placement: str, sample: str, this: Stats, other: Stats, stage: str
) -> str:
    """The line-by-line comparison of one stage, over the lines both spent time in it."""
    both = [
        (a, b)
        for a, b in zip(this.lines, other.lines, strict=True)
        if a.timings.get(stage, 0.0) > 0 and b.timings.get(stage, 0.0) > 0
    ]
    head = f"{n_agvs:>4} | {placement:<9} {sample:<15} {len(both):>7}"
    if not both:
        return head
    mine, theirs = [a for a, _ in both], [b for _, b in both]
    diff = line_diff(mine, theirs, stage)
    solve = float(np.median([b.total for b in theirs]))
    return (
        f"{head} {ms(float(np.median([b.timings[stage] for b in theirs])))}"
        f" {ms(float(np.median([a.timings[stage] for a in mine])))} {1000 * diff:>+8.2f}"
        f" {100 * diff / solve:>+6.1f}%"
    )
