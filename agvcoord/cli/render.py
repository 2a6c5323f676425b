"""Readable renderings of precompute reports and results (rich), for people on stderr."""

from __future__ import annotations

import sys
from typing import Any

from rich.console import Console, Group
from rich.table import Table
from rich.text import Text

from agvcoord.geometry.precompute import Precomputed
from agvcoord.model.result import Result
from agvcoord.model.roadmap import Roadmap


def precompute_table(
    pre: Precomputed, roadmap: Roadmap, sectors: list[dict[str, Any]] | None = None
) -> Table:
    """Counts, and the sectors' lengths against the roadmap's path length; ``sectors`` is
    ``pre.sector_table(roadmap)`` when the caller has it already."""
    table = Table(show_header=False)
    table.add_column("what")
    table.add_column("count", justify="right")
    summary = pre.summary()
    if sectors is None:
        sectors = pre.sector_table(roadmap)
    total = sum(seg.length for seg in roadmap.segments.values())
    lengths = sorted(float(s["length"]) for s in sectors)  # type: ignore[arg-type]
    table.add_row("segments", str(summary["segments"]))
    table.add_row("path length", f"{total:,.1f} m")
    table.add_row("colliding segment pairs", str(summary["collision_pairs"]))
    table.add_row("intersection areas", str(summary["intersection_areas"]))
    with_area = sum(1 for s in sectors if s["area"] is not None)
    table.add_row(
        f"sectors ({summary['sectors_source']})",
        f"{summary['sectors']} ({with_area} with an area)",
    )
    if lengths:
        median = lengths[len(lengths) // 2]
        share = lengths[-1] / total if total else 0.0
        table.add_row("sector length, median", f"{median:,.1f} m")
        table.add_row("sector length, largest", f"{lengths[-1]:,.1f} m ({share:.1%} of the paths)")
    table.add_row("time", f"{pre.seconds * 1000:.1f} ms")
    return table


def profile_table(result: Result) -> Table:
    """Per AGV its segments with speed, enter/exit times and, where any AGV waits, waits."""
    waits = any(seg.wait > 0 for veh in result.vehicles for seg in veh.segments)
    table = Table(title="Velocity profiles", title_justify="left")
    columns = [
        ("AGV", "left"),
        ("segment", "left"),
        ("speed [m/s]", "right"),
        ("enter [s]", "right"),
    ]
    if waits:
        columns.append(("wait [s]", "right"))
    columns += [("exit [s]", "right"), ("bound", "left")]
    for name, justify in columns:
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for veh in result.vehicles:
        for k, seg in enumerate(veh.segments):
            cells = [veh.id if k == 0 else "", seg.id, f"{seg.velocity:.3f}", f"{seg.enter:.3f}"]
            if waits:
                cells.append(f"{seg.wait:.3f}" if seg.wait > 0 else "")
            cells += [f"{seg.exit:.3f}", seg.bound or ""]
            table.add_row(*cells)
        table.add_section()
    return table


def conflict_table(result: Result) -> Table:
    """Who goes first in each conflict: its windows, and the slack of whole-segment zones or
    the arc-length intervals of geometry conflicts."""
    table = Table(title="Conflict zones: who goes first", title_justify="left")
    geometry = any(c.intervals for c in result.conflicts)
    last = "intervals [m]" if geometry else "slack [s]"
    for name in ("zone", "AGVs", "first", "windows [s]", last):
        table.add_column(name)
    for c in result.conflicts:
        second = c.vehicles[1] if c.first == c.vehicles[0] else c.vehicles[0]
        w1, w2 = c.windows[c.first], c.windows[second]
        windows = f"{c.first} {w1[0]:.2f}-{w1[1]:.2f}, {second} {w2[0]:.2f}-{w2[1]:.2f}"
        if c.intervals:
            i1, i2 = c.intervals[c.first], c.intervals[second]
            tail = f"{c.first} {i1[0]:.2f}-{i1[1]:.2f}, {second} {i2[0]:.2f}-{i2[1]:.2f}"
        else:
            tail = "" if c.slack is None else f"{c.slack:.3f}"
        first = c.first + (" (forced)" if c.forced else "")
        table.add_row(c.zone or "", " / ".join(c.vehicles), first, windows, tail)
    return table


def status_line(result: Result) -> Text:
    extra = result.model_extra or {}
    timings = extra.get("timings", {})
    total_ms = 1000 * float(timings.get("total", 0.0))
    style = {"optimal": "bold green", "feasible": "bold yellow", "infeasible": "bold red"}
    text = Text()
    text.append(result.status, style=style[result.status])
    if result.status == "infeasible":
        text.append(f": {result.reason}")
    else:
        check = extra.get("report", {}).get("verification", {})
        sep = check.get("min_separation_delta")
        text.append(
            f"  AGV-Time {result.agv_time:.3f} s, clearing time {result.clearing_time:.3f} s"
        )
        if sep is not None:
            text.append(f", closest approach {sep:.3f} delta")
        text.append(", verified" if check.get("passed") else "")
    solver = extra.get("solver", {})
    report = extra.get("report", {})
    vehicles = int(report.get("vehicles", len(result.vehicles)))
    zones = int(report.get("zones", len(result.conflicts)))
    text.append(
        f"  ({_count(vehicles, 'AGV')}, {_count(zones, 'zone')}, "
        f"{solver.get('method', '?')} search, {total_ms:.1f} ms)"
    )
    return text


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def summary(result: Result) -> Group:
    parts: list[Table | Text] = []
    if result.vehicles:
        parts.append(profile_table(result))
    if result.conflicts:
        parts.append(conflict_table(result))
    parts.append(status_line(result))
    return Group(*parts)


def study_table(summary: list[dict[str, object]]) -> Table:
    """The intersection study per junction and AGV count, like the paper's Table 1."""
    table = Table(
        title="Intersection study: clearing time \\[s], mean ± std over the runs both strategies solved",
        title_justify="left",
    )
    for name, justify in (
        ("intersection", "left"),
        ("AGVs", "right"),
        ("runs", "right"),
        ("optimized", "right"),
        ("negotiated", "right"),
        ("neg. worst wait", "right"),
        ("neg. avg wait", "right"),
        ("opt. calc \\[ms]", "right"),
        ("h", "right"),
    ):
        table.add_column(name, justify=justify)  # type: ignore[arg-type]

    def ms(mean: object, std: object) -> str:
        return "-" if mean is None else f"{mean:.1f} ± {std:.1f}"

    for e in summary:
        table.add_row(
            str(e["intersection"]),
            str(e["n_agvs"]),
            f"{e['both_solved']}/{e['runs']}",
            ms(e["optimized_clearing_mean"], e["optimized_clearing_std"]),
            ms(e["negotiated_clearing_mean"], e["negotiated_clearing_std"]),
            "-" if e["negotiated_worst_wait"] is None else f"{e['negotiated_worst_wait']:.1f}",
            "-" if e["negotiated_avg_wait"] is None else f"{e['negotiated_avg_wait']:.1f}",
            "-"
            if e["optimized_calc_mean"] is None
            else f"{1e3 * float(e['optimized_calc_mean']):.1f}",  # type: ignore[arg-type]
            "-" if e["t_test_h"] is None else str(e["t_test_h"]),
        )
    return table


def warehouse_table(summary: list[dict[str, Any]]) -> Table:
    """The whole-warehouse study per series and AGV count: total times, waiting, deadlocks."""
    table = Table(
        title="Whole warehouse: total time \\[s], mean ± std over runs both finished",
        title_justify="left",
    )
    for name in (
        "tasks",
        "AGVs",
        "runs",
        "optimized",
        "negotiated",
        "opt. waiting",
        "neg. waiting",
        "deadlocks opt/neg",
        "h",
    ):
        table.add_column(name, justify="right")
    for e in summary:

        def ms(s: str, e: dict[str, Any] = e) -> str:
            return (
                "-"
                if e[f"{s}_total_mean"] is None
                else f"{e[f'{s}_total_mean']:.1f} ± {e[f'{s}_total_std']:.1f}"
            )

        table.add_row(
            e["series"],
            str(e["n_agvs"]),
            f"{e['both_finished']}/{e['runs']}",
            ms("optimized"),
            ms("negotiated"),
            "-" if e["optimized_waiting_mean"] is None else f"{e['optimized_waiting_mean']:.1f}",
            "-" if e["negotiated_waiting_mean"] is None else f"{e['negotiated_waiting_mean']:.1f}",
            f"{e['optimized_deadlocks']}/{e['negotiated_deadlocks']}",
            "-" if e["t_test_h"] is None else str(e["t_test_h"]),
        )
    return table


def stderr_console() -> Console:
    # Not a terminal (a log file, a CI job): wide enough that tables do not fold.
    width = None if sys.stderr.isatty() else 160
    return Console(stderr=True, highlight=False, width=width)
