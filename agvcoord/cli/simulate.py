"""`agvcoord simulate` and `verify-trace`: a whole warehouse over time, and its trace checked."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from agvcoord.cli.app import app, err_console, handle_errors, say
from agvcoord.cli.options import (
    DEFAULT_METHOD,
    DEFAULT_QP_SOLVER,
    DEFAULT_STRATEGY,
    SIMULATION_ZONES,
    Method,
    QPSolverOpt,
    QuietOpt,
    Strategy,
    ZoneModel,
)
from agvcoord.errors import EXIT_ERROR, EXIT_INFEASIBLE


@app.command()
@handle_errors
def simulate(
    roadmap: Annotated[
        Path, typer.Argument(help="Roadmap file.", show_default=False, metavar="ROADMAP")
    ],
    tasks: Annotated[
        Path,
        typer.Argument(
            help="Tasks file: AGVs with start nodes, tasks, stations.",
            show_default=False,
            metavar="TASKS",
        ),
    ],
    strategy: Annotated[
        Strategy, typer.Option(help="optimized (Algorithm 1) or negotiated.")
    ] = DEFAULT_STRATEGY,
    method: Annotated[
        Method, typer.Option(help="Solve method of the optimized strategy.")
    ] = DEFAULT_METHOD,
    allow_wait: Annotated[
        bool,
        typer.Option(
            "--allow-wait",
            help="Plans may let AGVs wait at segment starts (see solve --allow-wait).",
        ),
    ] = False,
    zones: Annotated[
        ZoneModel,
        typer.Option(
            help="Zone model of the sector plans (see solve --zones). segment by default: "
            "with geometry plans the simulation's guard still fights close followers and "
            "some dense runs deadlock."
        ),
    ] = SIMULATION_ZONES,
    step: Annotated[float, typer.Option(min=0.01, max=1.0, help="Time step \\[s].")] = 0.1,
    seed: Annotated[int, typer.Option(help="Seed of --random-tasks.")] = 0,
    random_tasks_n: Annotated[
        int | None,
        typer.Option(
            "--random-tasks",
            min=1,
            help="Draw this many random tasks between the file's stations instead.",
        ),
    ] = None,
    agvs: Annotated[int | None, typer.Option(min=1, help="Use only the file's first AGVs.")] = None,
    trace: Annotated[
        Path | None, typer.Option(help="Write positions at every step as JSON lines.")
    ] = None,
    output: Annotated[str, typer.Option("--output", "-o", help="Summary file; - is stdout.")] = "-",
    qp_solver: QPSolverOpt = DEFAULT_QP_SOLVER,
    quiet: QuietOpt = False,
) -> None:
    """Simulate a whole warehouse: tasks along shortest paths, sectors re-planned as AGVs come and go (the paper's Algorithm 1), or the negotiated strategy.

    Writes a JSON summary (completion times, total_time, AGV-Time, waiting, re-solves; min_separation is null when no two AGVs were ever on the floor at once); exit 0 when every task is done, 3 when the run stopped before (a deadlock, named in the summary's deadlock, or tasks no AGV can reach, in unreachable_tasks), 1 on an error (a separation breach is one, and says where). Waiting for a task's release is no deadlock: time jumps to it.
    """
    if method.value == "negotiated":
        raise typer.BadParameter(
            "negotiated is a strategy of the simulation, not a method of its sector plans: "
            "use --strategy negotiated",
            param_hint="--method",
        )
    import contextlib

    from agvcoord.io.cache import default_cache_path
    from agvcoord.io.disk import check_outputs, open_output, read_document, write_atomic
    from agvcoord.io.files import load_or_compute, read_roadmap
    from agvcoord.io.text import dumps_json
    from agvcoord.model.tasks import load_tasks
    from agvcoord.sim.simulation import fleet_tasks, plan_options, simulate_warehouse

    check_outputs(
        {"trace (--trace)": trace, "summary (--output)": output},
        {"roadmap": roadmap, "tasks file": tasks, "cache": default_cache_path(roadmap)},
    )
    rm = read_roadmap(roadmap)
    pre = load_or_compute(rm, roadmap).pre
    fleet = fleet_tasks(load_tasks(read_document(tasks), rm), random_tasks_n, seed, agvs)
    options = plan_options(method.value, zones.value, allow_wait, qp_solver)
    from rich.progress import BarColumn, Progress, TextColumn

    console = err_console()
    trace_output = open_output(trace) if trace is not None else contextlib.nullcontext(None)
    with (
        trace_output as handle,
        Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total} tasks"),
            console=console,
            disable=quiet,
        ) as bar,
    ):
        task_bar = bar.add_task(f"simulate ({strategy.value})", total=len(fleet.tasks))
        result = simulate_warehouse(
            rm,
            pre,
            fleet,
            strategy.value,
            options,
            step,
            handle,
            progress=lambda done, total: bar.update(task_bar, completed=done),
        )
        bar.update(task_bar, completed=result.tasks_done)
    summary = {"roadmap": str(roadmap), "tasks": str(tasks), **result.to_dict()}
    write_atomic(output, dumps_json(summary))
    if not quiet:
        if result.finished:
            state = "finished"
        elif result.stopped == "deadlock":
            state = f"deadlock: {', '.join(result.deadlock)}"
        elif result.stopped == "unreachable":
            state = (
                "stopped: no AGV can reach task(s) "
                f"{', '.join(result.unreachable)} from where it stands"
            )
        else:
            state = f"stopped at the time limit ({result.total_time:.1f} s)"
        closest = (
            "no two AGVs on the floor at once"
            if result.min_separation is None
            else f"closest approach {result.min_separation:.3f} m"
        )
        say(
            f"{strategy.value}: {state}; total time {result.total_time:.1f} s, AGV-Time {result.agv_time:.1f} s, "
            f"{result.tasks_done}/{result.tasks_total} tasks, waiting {sum(result.waiting.values()):.1f} s, "
            f"{result.resolves} re-solves ({result.resolve_seconds:.2f} s), {closest}"
        )
        if result.plan_sizes:
            plans = result.to_dict()["plans"]
            say(
                f"  plans in {plans['sectors']} sectors, {plans['mean_agvs']:.1f} AGVs each on "
                f"average, {plans['largest']} at most"
            )
    if not summary["finished"]:
        raise typer.Exit(EXIT_INFEASIBLE)


@app.command("verify-trace")
@handle_errors
def verify_trace(
    roadmap: Annotated[
        Path,
        typer.Argument(
            help="Roadmap the trace was simulated on (for delta and the segments).",
            show_default=False,
            metavar="ROADMAP",
        ),
    ],
    trace: Annotated[
        Path,
        typer.Argument(help="Trace of `simulate --trace`.", show_default=False, metavar="TRACE"),
    ],
    tolerance: Annotated[
        float,
        typer.Option(
            min=0.0,
            help="How far (in metres) a position may lie from every segment and node of the roadmap.",
        ),
    ] = 1e-3,
) -> None:
    """Check a simulation trace: 2-D positions on the roadmap, times increasing from line to line, every two AGVs at least delta apart at every step.

    Prints a JSON report (min_separation and closest are null when no line holds two AGVs); exit 0 when it all holds, 1 when it does not (one line per problem on stderr, the first 20 and a count) or a line is not a trace line.
    """
    from agvcoord.io.files import read_roadmap
    from agvcoord.io.traces import check_trace

    rm = read_roadmap(roadmap)
    report = check_trace(trace, rm, tolerance)
    print(json.dumps(report, indent=2))
    if not report["passed"]:
        for problem in report["problems"]:
            say(f"error: {trace}: {problem}")
        more = report["problem_count"] - len(report["problems"])
        if more:
            say(f"error: {trace}: and {more} more problem(s) like these")
        raise typer.Exit(EXIT_ERROR)
    closest = (
        "no two AGVs on the floor at once"
        if report["min_separation"] is None
        else f"closest approach {report['min_separation']:.4f} m"
    )
    say(f"ok: {report['steps']} steps, {closest} (delta {rm.delta} m)")
