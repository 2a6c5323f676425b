"""`agvcoord solve`, `stream` and `verify`: snapshots in, verified results out."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from agvcoord.cli.app import app, err_console, handle_errors, say
from agvcoord.cli.options import (
    DEFAULT_METHOD,
    DEFAULT_OBJECTIVE,
    DEFAULT_QP_SOLVER,
    DEFAULT_ZONES,
    AllowWaitOpt,
    DiagnoseOpt,
    Method,
    MethodOpt,
    Objective,
    ObjectiveOpt,
    QPSolverOpt,
    QuietOpt,
    RoadmapOpt,
    SeedOpt,
    TimeLimitOpt,
    TimeMarginOpt,
    ZoneModel,
    ZonesOpt,
)
from agvcoord.errors import EXIT_ERROR, EXIT_INFEASIBLE


@app.command()
@handle_errors
def solve(
    snapshot: Annotated[
        str,
        typer.Argument(
            help="Snapshot file (JSON or YAML); - reads stdin.",
            show_default=False,
            metavar="SNAPSHOT",
        ),
    ],
    cache: Annotated[
        Path | None,
        typer.Option(
            "--cache",
            "-c",
            help="Cache from `precompute`. Without it, the cache beside the roadmap is used "
            "when current, else everything is computed on the fly.",
        ),
    ] = None,
    roadmap: RoadmapOpt = None,
    output: Annotated[str, typer.Option("--output", "-o", help="Result file; - is stdout.")] = "-",
    table: Annotated[
        bool,
        typer.Option(
            "--table", help="Print the velocity profiles as a table on stdout instead of JSON."
        ),
    ] = False,
    method: MethodOpt = DEFAULT_METHOD,
    objective: ObjectiveOpt = DEFAULT_OBJECTIVE,
    allow_wait: AllowWaitOpt = False,
    zones: ZonesOpt = DEFAULT_ZONES,
    time_margin: TimeMarginOpt = 0.0,
    time_limit: TimeLimitOpt = 10.0,
    seed: SeedOpt = 0,
    diagnose: DiagnoseOpt = True,
    qp_solver: QPSolverOpt = DEFAULT_QP_SOLVER,
    quiet: QuietOpt = False,
) -> None:
    """Solve one sector snapshot: speeds per AGV and segment, verified collision-free.

    Writes the result JSON (exit 0), or an infeasible result with its reason and the AGVs at fault (exit 3).
    """
    from agvcoord.io.disk import write_atomic
    from agvcoord.io.text import dumps_json
    from agvcoord.model.result import result_to_dict
    from agvcoord.solve.coordination import solve_snapshot

    job = open_job(snapshot, roadmap, cache, quiet, {"result (--output)": output})
    options = _solve_options(
        method, objective, time_margin, allow_wait, zones, time_limit, diagnose, seed, qp_solver
    )
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    data = result_to_dict(result)
    data = {
        "snapshot": snapshot,
        "roadmap": str(job.roadmap_path),
        "sector": job.snapshot.sector,
        **data,
    }
    if table:
        from rich.console import Console

        from agvcoord.cli.render import summary

        Console(file=sys.stdout if output == "-" else None, highlight=False).print(summary(result))
        if output != "-":
            write_atomic(output, dumps_json(data))
    else:
        write_atomic(output, dumps_json(data))
    if not quiet and not (table and output == "-"):
        from agvcoord.cli.render import status_line

        err_console().print(status_line(result), soft_wrap=True)
        if result.status == "infeasible":
            from agvcoord.cli.hints import hints

            report: Any = data.get("report", {})
            for text in hints(report):
                say(f"hint: {text}")
    if result.status == "infeasible":
        raise typer.Exit(EXIT_INFEASIBLE)


def _solve_options(
    method: Method,
    objective: Objective,
    time_margin: float,
    allow_wait: bool,
    zones: ZoneModel,
    time_limit: float,
    diagnose: bool,
    seed: int,
    qp_solver: str,
) -> Any:
    """The :class:`SolveOptions` of the options `solve` and `stream` share."""
    from agvcoord.solve.options import SolveOptions

    return SolveOptions(
        method=method.value,
        objective=objective.value,
        time_margin=time_margin,
        allow_wait=allow_wait,
        zone_model=zones.value,
        time_limit=time_limit,
        diagnose=diagnose,
        seed=seed,
        qp_solver=qp_solver,
    )


def open_job(
    snapshot: str,
    roadmap: Path | None,
    cache: Path | None,
    quiet: bool,
    outputs: dict[str, Any] | None = None,
    result: str | None = None,
) -> Any:
    """The job of ``snapshot`` (see :func:`agvcoord.io.files.read_job`), its cache note on stderr.

    ``outputs`` that are one of its files (or ``result``) are refused before anything is read
    further (``plot`` and ``solve`` name theirs).
    """
    from agvcoord.io.cache import default_cache_path
    from agvcoord.io.disk import check_outputs
    from agvcoord.io.files import read_job

    job = read_job(snapshot, roadmap, cache)
    if outputs:
        inputs = {
            "snapshot": snapshot,
            "result": result,
            "roadmap": job.roadmap_path,
            "cache": cache if cache is not None else default_cache_path(job.roadmap_path),
        }
        check_outputs(outputs, inputs)
    if job.cache_note and not quiet:
        say(f"note: {job.cache_note}")
    return job


@app.command()
@handle_errors
def stream(
    cache: Annotated[
        Path,
        typer.Option(
            "--cache",
            "-c",
            help="Cache from `precompute`; the roadmap it was computed for is read once.",
            show_default=False,
        ),
    ],
    roadmap: Annotated[
        Path | None,
        typer.Option(
            "--roadmap",
            "-r",
            help="Roadmap file (default: the one the cache names, beside the cache or as given).",
        ),
    ] = None,
    method: MethodOpt = DEFAULT_METHOD,
    objective: ObjectiveOpt = DEFAULT_OBJECTIVE,
    allow_wait: AllowWaitOpt = False,
    zones: ZonesOpt = DEFAULT_ZONES,
    time_margin: TimeMarginOpt = 0.0,
    time_limit: TimeLimitOpt = 10.0,
    seed: SeedOpt = 0,
    diagnose: DiagnoseOpt = False,
    qp_solver: QPSolverOpt = DEFAULT_QP_SOLVER,
    quiet: QuietOpt = False,
) -> None:
    """Solve snapshots read as JSON lines on stdin; write one result line each on stdout.

    Every non-blank input line is one snapshot of the cache's roadmap (the JSON of a snapshot file, on one line). Its `roadmap` may be left out; when given, it must be the served file (a relative path is taken from the current directory). An optional `id` (a string or a number) comes back on the line's result. Every output line is its result, in input order and flushed at once: the result of `solve` with `line` (the input line number) and `exit_code` (what `solve` would exit with: 0, 1 or 3).

    A bad line gives {"line": N, "status": "error", "exit_code": 1, "errors": [...]} (at most 20 errors and one counting the rest) and the stream goes on. Exits 0 when the input ends, 1 when the cache or roadmap cannot be used. A summary goes to stderr at the end unless --quiet.

    Unlike `solve`, the diagnosis of infeasible snapshots is off unless --diagnose: it costs 50 to 100 times a solve. An infeasible result still gives its reason and the AGVs and zones at fault.
    """
    from agvcoord.io.stream import open_served, run_stream, warm_up

    served = open_served(cache, roadmap)
    options = _solve_options(
        method, objective, time_margin, allow_wait, zones, time_limit, diagnose, seed, qp_solver
    )
    if not quiet:
        say(
            f"stream: serving {served.roadmap_path} ({len(served.roadmap.segments)} segment(s), "
            f"{len(served.pre.sectors)} sector(s)); reading snapshots from stdin, one per line"
        )
    warm_up(options)
    stats = run_stream(sys.stdin, sys.stdout, served, options)
    if not quiet:
        say(stats.summary())


@app.command()
@handle_errors
def verify(
    snapshot: Annotated[
        str,
        typer.Argument(
            help="Snapshot file the result answers.", show_default=False, metavar="SNAPSHOT"
        ),
    ],
    result: Annotated[
        str,
        typer.Argument(
            help="Result file to check; - reads stdin.", show_default=False, metavar="RESULT"
        ),
    ],
    roadmap: RoadmapOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Check a result without trusting the solver: path, speed bounds, times, separation.

    The separation of every two AGVs is computed exactly at every instant (their distance is piecewise the norm of a linear function of time). Prints a JSON report on stdout; exit 0 when the result holds, 1 with one line per failed check when it does not.
    """
    from agvcoord.io.files import read_result
    from agvcoord.solve.verification import verify_result

    if snapshot == "-" and result == "-":
        raise typer.BadParameter("only one of SNAPSHOT and RESULT can be read from stdin")
    job = open_job(snapshot, roadmap, None, True)
    parsed = read_result(result)
    check = verify_result(job.snapshot, parsed)
    print(json.dumps({"result": result, "status": parsed.status, **check.to_dict()}, indent=2))
    if not quiet:
        if check.passed and parsed.status != "infeasible":
            sep = check.min_separation_delta
            shown = "" if sep is None else f"; closest approach {sep:.4f} delta"
            say(f"ok: {parsed.status} result holds{shown}")
        elif check.passed:
            say("ok: infeasible result with a reason; there is no schedule to check")
    if not check.passed:
        for problem in check.problems:
            say(f"error: {result}: {problem}")
        raise typer.Exit(EXIT_ERROR)
