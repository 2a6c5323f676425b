"""`agvcoord bench`: the paper's studies rerun on the bundled samples."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from agvcoord import __version__
from agvcoord.cli.app import add_group, err_console, handle_errors, say
from agvcoord.cli.options import DEFAULT_QP_SOLVER, DEFAULT_ZONES, QPSolverOpt, ZoneModel

bench_app = add_group("bench", "Studies that rerun the paper's experiments on the bundled samples.")


def _int_range(text: str) -> list[int]:
    """The AGV counts of ``--agvs``: a range ``2..11`` (both ends in) or a list ``2,5,8``."""
    try:
        if ".." in text:
            lo, hi = text.split("..")
            values = list(range(int(lo), int(hi) + 1))
            if not values:
                raise typer.BadParameter(
                    f"the range {text} is empty: give the smaller count first, like {hi}..{lo}",
                    param_hint="--agvs",
                )
        else:
            values = [int(x) for x in text.split(",")]
    except ValueError as exc:
        raise typer.BadParameter(
            "give a range like 2..11 or a list like 2,5,8", param_hint="--agvs"
        ) from exc
    if not values or min(values) < 1:
        raise typer.BadParameter(
            "give at least one AGV count, each at least 1", param_hint="--agvs"
        )
    return values


@contextmanager
def _progress(console: Any, label: str, total: int) -> Iterator[Callable[[int, int], None]]:
    """A progress bar of ``total`` cases on ``console`` while the block runs; it yields the
    ``progress(done, total)`` callback of the studies."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        console=console,
    ) as bar:
        task = bar.add_task(label, total=total)
        yield lambda done, total: bar.update(task, completed=done)


@bench_app.command("intersections")
@handle_errors
def bench_intersections(
    runs: Annotated[
        int, typer.Option(min=1, help="Random runs per intersection and AGV count.")
    ] = 10,
    agvs: Annotated[str, typer.Option(help="AGV counts: a range 2..11 or a list 2,5,8.")] = "2..11",
    seed: Annotated[
        int, typer.Option(help="Seed of the random paths (the same for both strategies).")
    ] = 1,
    jobs: Annotated[int, typer.Option(min=1, help="Parallel worker processes.")] = 1,
    out: Annotated[
        Path, typer.Option(help="Folder for runs.csv, summary.json and the figures.")
    ] = Path("intersection-study"),
    zones: Annotated[
        ZoneModel,
        typer.Option(
            help="Zone model of both strategies (see solve --zones; pair, the paper's, has no "
            "schedules for dense traffic)."
        ),
    ] = DEFAULT_ZONES,
    quick: Annotated[
        bool,
        typer.Option("--quick", help="3 runs of 2, 4 and 6 AGVs: a check in well under a minute."),
    ] = False,
    time_limit: Annotated[
        float,
        typer.Option(
            "--time-limit",
            min=0.001,
            help="Seconds per solve, for the whole solve as in `solve --time-limit`.",
        ),
    ] = 10.0,
    intersections: Annotated[
        str | None,
        typer.Option(help="Comma-separated samples (default: the four of the study)."),
    ] = None,
    qp_solver: QPSolverOpt = DEFAULT_QP_SOLVER,
) -> None:
    """The paper's intersection study (section 5.1): optimized against negotiated strategy.

    For every intersection, AGV count and run, random paths through the junction are drawn (the same for both strategies) and solved by the default method and by the negotiated strategy. Writes OUT/runs.csv, OUT/summary.json and the figures OUT/fig7_clearing_time.png, OUT/fig11_waiting_time.png and OUT/fig12_calculation_time.png; prints a table with the t-test of Table 1 on stderr.
    """
    from agvcoord.cli.render import study_table
    from agvcoord.io.disk import check_outputs, make_directory
    from agvcoord.io.samples import samples_dir
    from agvcoord.sim.study import (
        INTERSECTION_FIGURES,
        INTERSECTIONS,
        run_study,
        summarize,
        write_figures,
        write_rows,
        write_summary,
    )

    counts = [2, 4, 6] if quick else _int_range(agvs)
    runs = 3 if quick else runs
    names = [n.strip() for n in intersections.split(",")] if intersections else list(INTERSECTIONS)
    unknown = [n for n in names if n not in INTERSECTIONS]
    if unknown:
        raise typer.BadParameter(
            f"unknown intersection {unknown[0]!r}; choose from {', '.join(INTERSECTIONS)}"
        )
    check_outputs(
        {name: out / name for name in ("runs.csv", "summary.json", *INTERSECTION_FIGURES)},
        {f"{name} roadmap": samples_dir() / name / "roadmap.yaml" for name in names},
    )
    make_directory(out)
    console = err_console()
    started = time.perf_counter()
    with _progress(console, "intersection study", len(names) * len(counts) * runs) as progress:
        rows = run_study(
            names, counts, runs, seed, zones.value, time_limit, jobs, qp_solver, progress=progress
        )
    summary = summarize(rows)
    meta = {
        "runs": runs,
        "agvs": counts,
        "seed": seed,
        "zones": zones.value,
        "jobs": jobs,
        "intersections": names,
        "seconds": time.perf_counter() - started,
        "version": __version__,
    }
    write_rows(rows, out / "runs.csv")
    write_summary(summary, meta, out / "summary.json")
    figures = write_figures(rows, summary, out)
    console.print(study_table(summary))
    for path in [out / "runs.csv", out / "summary.json", *figures]:
        say(f"wrote {path}")
    print(
        json.dumps(
            {"out": str(out), "rows": len(rows), "groups": len(summary), "seconds": meta["seconds"]}
        )
    )


@bench_app.command("warehouse")
@handle_errors
def bench_warehouse(
    agvs: Annotated[
        str, typer.Option(help="AGV counts: a range 8..20 or a list 8,14,20.")
    ] = "8..20",
    runs: Annotated[
        int, typer.Option(min=1, help="Random task sets per AGV count, --tasks-per-agv each.")
    ] = 10,
    seed: Annotated[
        int, typer.Option(help="Seed of the random tasks (the same for both strategies).")
    ] = 1,
    tasks_per_agv: Annotated[
        int, typer.Option("--tasks-per-agv", min=1, help="Random tasks per AGV.")
    ] = 2,
    tasks: Annotated[
        int,
        typer.Option(
            "--tasks",
            min=0,
            help="Also run task sets of this many tasks whatever the fleet size (0: none).",
        ),
    ] = 40,
    tasks_runs: Annotated[
        int, typer.Option("--tasks-runs", min=1, help="Task sets of --tasks per AGV count.")
    ] = 20,
    jobs: Annotated[int, typer.Option(min=1, help="Parallel worker processes.")] = 1,
    out: Annotated[
        Path, typer.Option(help="Folder for runs.csv, summary.json and the figure.")
    ] = Path("warehouse-study"),
    quick: Annotated[
        bool,
        typer.Option(
            "--quick", help="8 and 14 AGVs: 2 task sets per AGV count, 1 of --tasks tasks."
        ),
    ] = False,
) -> None:
    """The paper's whole-warehouse comparison (section 5.2): both strategies on the same random tasks in samples/warehouse.

    Two series: --runs task sets of --tasks-per-agv tasks per AGV, and --tasks-runs sets of --tasks tasks in all, for every AGV count. Writes OUT/runs.csv, OUT/summary.json (per series and AGV count: runs finished, deadlocks and their share per strategy, the t-test as in Table 1) and OUT/fig10_total_time.png; prints a table on stderr.
    """
    from agvcoord.cli.render import warehouse_table
    from agvcoord.io.disk import check_outputs, make_directory
    from agvcoord.io.samples import samples_dir
    from agvcoord.sim.study import (
        WAREHOUSE_FIGURE,
        WarehouseSeries,
        run_warehouse_study,
        summarize_warehouse,
        write_summary,
        write_warehouse_figure,
        write_warehouse_rows,
    )

    counts = [8, 14] if quick else _int_range(agvs)
    runs = 2 if quick else runs
    warehouse = samples_dir() / "warehouse"
    check_outputs(
        {name: out / name for name in ("runs.csv", "summary.json", WAREHOUSE_FIGURE)},
        {"roadmap": warehouse / "roadmap.yaml", "tasks file": warehouse / "tasks.yaml"},
    )
    tasks_runs = 1 if quick else tasks_runs
    series = [WarehouseSeries(tasks_per_agv, True, runs)]
    if tasks:
        series.append(WarehouseSeries(tasks, False, tasks_runs))
    make_directory(out)
    console = err_console()
    started = time.perf_counter()
    with _progress(
        console, "warehouse study", len(counts) * sum(k.runs for k in series)
    ) as progress:
        rows = run_warehouse_study(
            counts,
            series,
            seed,
            jobs=jobs,
            progress=progress,
        )
    summary = summarize_warehouse(rows)
    meta = {
        "agvs": counts,
        "series": [
            {"name": k.name, "tasks": k.tasks, "per_agv": k.per_agv, "runs": k.runs} for k in series
        ],
        "seed": seed,
        "jobs": jobs,
        "seconds": time.perf_counter() - started,
        "version": __version__,
    }
    write_warehouse_rows(rows, out / "runs.csv")
    write_summary(summary, meta, out / "summary.json")
    figure = write_warehouse_figure(summary, out)
    console.print(warehouse_table(summary))
    for name in [k.name for k in series]:
        group = [e for e in summary if e["series"] == name]
        total = sum(e["runs"] for e in group)
        shares = ", ".join(
            f"{s} {sum(e[f'{s}_deadlocks'] for e in group)}/{total}"
            for s in ("optimized", "negotiated")
        )
        say(f"{name}: runs that deadlocked: {shares}")
    for path in [out / "runs.csv", out / "summary.json", figure]:
        say(f"wrote {path}")
    print(json.dumps({"out": str(out), "rows": len(rows), "seconds": meta["seconds"]}))
