"""The ``agvcoord`` command line: each command parses, calls one library function, prints.

Machine-readable output goes to stdout (or ``-o``), everything for people to stderr. Exit
codes: 0 success, 1 bad input or another error the tool understands, 2 usage error, 3 the
snapshot is infeasible (the result is still written).
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from agvcoord import __version__
from agvcoord.errors import AgvcoordError, InputError, bounded

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INFEASIBLE = 0, 1, 2, 3


class Method(str, Enum):
    auto = "auto"
    exact = "exact"
    milp = "milp"
    heuristic = "heuristic"
    paper = "paper"
    negotiated = "negotiated"


class Objective(str, Enum):
    agv_time = "agv-time"
    clearing_time = "clearing-time"


class ZoneModel(str, Enum):
    geometry = "geometry"
    pair = "pair"
    segment = "segment"


app = typer.Typer(
    name="agvcoord",
    help=(
        "Coordinate AGVs on a warehouse roadmap (Digani et al., Autonomous Robots 2019).\n\n"
        "Offline, `precompute` finds which segments collide and cuts the roadmap into sectors. "
        "Online, `solve` picks one constant speed per AGV and segment for the AGVs crossing a "
        "sector, so that the sum of their crossing times is smallest and no two AGVs are ever "
        "inside mutually colliding parts of their paths at once. `verify` checks a result "
        "without trusting the solver.\n\n"
        "Exit codes: 0 ok, 1 bad input or error, 2 usage error, 3 infeasible snapshot (for "
        "simulate: the run stopped before every task was done)."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

F = TypeVar("F", bound=Callable[..., Any])


def _console():
    from agvcoord.cli.render import stderr_console

    return stderr_console()


def _say(message: str) -> None:
    print(message, file=sys.stderr)


def handle_errors(func: F) -> F:
    """Turn agvcoord's exceptions into one line per problem and an exit code; the only place."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort, typer.BadParameter):
            # A usage error found inside a command is the framework's to print, with the
            # usage line and exit code 2; it is not an internal error.
            raise
        except InputError as exc:
            for problem in bounded(exc.problems):  # the first 20 and a count of the rest
                _say(f"error: {problem}")
            raise typer.Exit(EXIT_ERROR) from None
        except AgvcoordError as exc:
            _say(f"error: {exc}")
            raise typer.Exit(EXIT_ERROR) from None
        except KeyboardInterrupt:
            _say("interrupted")
            raise typer.Exit(130) from None
        except BrokenPipeError:
            raise typer.Exit(EXIT_ERROR) from None
        except Exception as exc:
            if os.environ.get("AGVCOORD_DEBUG"):
                traceback.print_exc()
            _say(
                f"error: internal error ({type(exc).__name__}: {exc}); this is a bug in agvcoord, "
                "please report it with the input files (set AGVCOORD_DEBUG=1 for a traceback)"
            )
            raise typer.Exit(EXIT_ERROR) from None

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        print(f"agvcoord {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Root options."""


QuietOpt = Annotated[
    bool, typer.Option("--quiet", "-q", help="Print nothing on stderr but errors.")
]


MethodOpt = Annotated[
    Method,
    typer.Option(
        help="Order search: exact (our branch and bound; proves the optimum), milp (the same "
        "as a MILP solved by HiGHS), heuristic (fast local improvement), paper (the paper's "
        "non-convex program by SLSQP), auto (exact, else the better of exact's and the "
        "heuristic's best), negotiated (the strategy the paper compares with: full speed, "
        "stops at zone entrances by optimised priorities).",
    ),
]
ObjectiveOpt = Annotated[
    Objective,
    typer.Option(help="agv-time (sum of completion times) or clearing-time (the last one)."),
]
AllowWaitOpt = Annotated[
    bool,
    typer.Option(
        "--allow-wait",
        help="Let AGVs stand still at the start of segments (with --zones geometry any "
        "segment; with pair or segment only outside every conflict zone). Of the optimal "
        "schedules the one with the least total waiting is chosen: an AGV only stops where "
        "slowing down cannot lose the same time.",
    ),
]
ZonesOpt = Annotated[
    ZoneModel,
    typer.Option(
        help="geometry (the default): the colliding parts of two paths in arc length, from the "
        "exact polylines, so conflicts start and end inside segments and a follower keeps delta "
        "behind its leader; pair: one window of whole segments per conflict zone of two AGVs "
        "(the paper's); segment: one per pair of colliding segments.",
    ),
]
TimeMarginOpt = Annotated[
    float,
    typer.Option(
        "--time-margin",
        min=0.0,
        max=1e6,  # coordination.MAX_MARGIN; not imported, the CLI starts without numpy
        help="Least time between two AGVs' windows in a zone \\[s].",
    ),
]
TimeLimitOpt = Annotated[
    float,
    typer.Option(
        "--time-limit",
        min=0.001,
        help="Wall-clock limit in seconds of the whole solve of a snapshot: conflict zones, order "
        "search (auto splits it between its searches), smoothing, verification, and the "
        "explanation and diagnosis of an infeasible snapshot; reading the input files is "
        "outside it. Past it: the best verified schedule found (feasible), else infeasible "
        "and not proven; report.time_limit_reached says the limit was hit.",
    ),
]
SeedOpt = Annotated[
    int, typer.Option(help="Seed of the negotiated strategy's random priority restarts.")
]
DiagnoseOpt = Annotated[
    bool,
    typer.Option(
        "--diagnose/--no-diagnose",
        help="On an infeasible snapshot, find an irreducible core and what would fix it.",
    ),
]


@app.command()
@handle_errors
def precompute(
    roadmap: Annotated[
        Path,
        typer.Argument(help="Roadmap file (YAML or JSON).", show_default=False, metavar="ROADMAP"),
    ],
    output: Annotated[
        Path | None,
        typer.Option(
            "--output",
            "-o",
            help="Cache file to write (default: ROADMAP.agvcache.json beside the roadmap).",
        ),
    ] = None,
    sectors: Annotated[
        Path | None,
        typer.Option(
            "--sectors", help="Take the sectors from this file (a `sectors:` list) instead."
        ),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Validate a roadmap, compute collision sets, intersection areas and sectors; write the cache.

    Prints a short report on stderr and a JSON summary on stdout.
    """
    from agvcoord.geometry.precompute import precompute as run_precompute
    from agvcoord.io.cache import default_cache_path
    from agvcoord.io.disk import check_outputs
    from agvcoord.io.files import read_roadmap, write_cache

    target = output or default_cache_path(roadmap)
    check_outputs({"cache (--output)": target}, {"roadmap": roadmap, "sectors file": sectors})
    console = _console()
    with _step_progress(console, not quiet) as step:
        step(f"reading {roadmap}")
        rm = read_roadmap(roadmap, sectors)
        pre = run_precompute(rm, progress=step)
        step("writing the cache")
        write_cache(pre, target, str(roadmap))
    if not quiet:
        from agvcoord.cli.render import precompute_table

        console.print(f"precompute {roadmap} -> {target}", soft_wrap=True)
        console.print(precompute_table(pre))
    print(json.dumps({"roadmap": str(roadmap), "cache": str(target), **pre.summary()}))


def _step_progress(console: Any, enabled: bool) -> Any:
    """A context giving ``step(name)``, which shows on a transient bar on stderr which step of
    ``precompute`` is running.

    Only on a terminal: a log file or a pipe gets no bar at all, and ``--quiet`` none either.
    """
    import contextlib

    from agvcoord.geometry.precompute import STEPS

    if not enabled or not console.is_terminal:
        return contextlib.nullcontext(lambda name: None)
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    bar = Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )
    # Reading the roadmap, the steps of precompute, writing the cache.
    task = bar.add_task("precompute", total=len(STEPS) + 2)
    done = [-1]

    def step(name: str) -> None:
        done[0] += 1
        bar.update(task, description=name, completed=done[0])

    @contextlib.contextmanager
    def running() -> Any:
        with bar:
            yield step

    return running()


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
    roadmap: Annotated[
        Path | None,
        typer.Option("--roadmap", "-r", help="Roadmap file, instead of the snapshot's `roadmap`."),
    ] = None,
    output: Annotated[str, typer.Option("--output", "-o", help="Result file; - is stdout.")] = "-",
    table: Annotated[
        bool,
        typer.Option(
            "--table", help="Print the velocity profiles as a table on stdout instead of JSON."
        ),
    ] = False,
    method: MethodOpt = Method.auto,
    objective: ObjectiveOpt = Objective.agv_time,
    allow_wait: AllowWaitOpt = False,
    zones: ZonesOpt = ZoneModel.geometry,
    time_margin: TimeMarginOpt = 0.0,
    time_limit: TimeLimitOpt = 10.0,
    seed: SeedOpt = 0,
    diagnose: DiagnoseOpt = True,
    quiet: QuietOpt = False,
) -> None:
    """Solve one sector snapshot: speeds per AGV and segment, verified collision-free.

    Writes the result JSON (exit 0), or an infeasible result with its reason and the AGVs at fault (exit 3).
    """
    from agvcoord.io.disk import write_atomic
    from agvcoord.io.text import dumps_json
    from agvcoord.model.result import result_to_dict
    from agvcoord.solve.coordination import solve_snapshot

    job = _read_job(snapshot, roadmap, cache, quiet, {"result (--output)": output})
    options = _solve_options(
        method, objective, time_margin, allow_wait, zones, time_limit, diagnose, seed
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

        _console().print(status_line(result), soft_wrap=True)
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
) -> Any:
    """The :class:`SolveOptions` of the options `solve` and `stream` share."""
    from agvcoord.solve.coordination import SolveOptions

    return SolveOptions(
        method=method.value,
        objective=objective.value,
        margin=time_margin,
        allow_wait=allow_wait,
        zones=zones.value,
        time_limit=time_limit,
        diagnose=diagnose,
        seed=seed,
    )


def _read_job(
    snapshot: str,
    roadmap: Path | None,
    cache: Path | None,
    quiet: bool,
    outputs: dict[str, Any] | None = None,
    result: str | None = None,
):
    """Read a job; refuse ``outputs`` that are one of its files (or of ``result``) first."""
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
        _say(f"note: {job.cache_note}")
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
    method: MethodOpt = Method.auto,
    objective: ObjectiveOpt = Objective.agv_time,
    allow_wait: AllowWaitOpt = False,
    zones: ZonesOpt = ZoneModel.geometry,
    time_margin: TimeMarginOpt = 0.0,
    time_limit: TimeLimitOpt = 10.0,
    seed: SeedOpt = 0,
    diagnose: DiagnoseOpt = False,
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
        method, objective, time_margin, allow_wait, zones, time_limit, diagnose, seed
    )
    if not quiet:
        _say(
            f"stream: serving {served.roadmap_path} ({len(served.roadmap.segments)} segment(s), "
            f"{len(served.pre.sectors)} sector(s)); reading snapshots from stdin, one per line"
        )
    warm_up(options)
    stats = run_stream(sys.stdin, sys.stdout, served, options)
    if not quiet:
        _say(stats.summary())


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
    roadmap: Annotated[
        Path | None,
        typer.Option("--roadmap", "-r", help="Roadmap file, instead of the snapshot's `roadmap`."),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Check a result without trusting the solver: path, speed bounds, times, separation.

    The separation of every two AGVs is computed exactly at every instant (their distance is piecewise the norm of a linear function of time). Prints a JSON report on stdout; exit 0 when the result holds, 1 with one line per failed check when it does not.
    """
    from agvcoord.io.files import read_result
    from agvcoord.solve.verification import verify_result

    if snapshot == "-" and result == "-":
        raise typer.BadParameter("only one of SNAPSHOT and RESULT can be read from stdin")
    job = _read_job(snapshot, roadmap, None, True)
    parsed = read_result(result)
    check = verify_result(job.snapshot, parsed)
    print(json.dumps({"result": result, "status": parsed.status, **check.to_dict()}, indent=2))
    if not quiet:
        if check.passed and parsed.status != "infeasible":
            sep = check.min_separation_delta
            shown = "" if sep is None else f"; closest approach {sep:.4f} delta"
            _say(f"ok: {parsed.status} result holds{shown}")
        elif check.passed:
            _say("ok: infeasible result with a reason; there is no schedule to check")
    if not check.passed:
        for problem in check.problems:
            _say(f"error: {result}: {problem}")
        raise typer.Exit(EXIT_ERROR)


@app.command()
@handle_errors
def demo(
    sample: Annotated[str, typer.Option(help="Bundled sample roadmap.")] = "crossing-4way",
    snapshot: Annotated[
        str | None,
        typer.Option(help="Snapshot of that sample (default: four-cyclic-close, or its first)."),
    ] = None,
    list_samples: Annotated[bool, typer.Option("--list", help="List the bundled samples.")] = False,
) -> None:
    """Run the main job on a bundled sample: precompute, solve a snapshot, show the schedule.

    The readable summary goes to stderr, the result JSON to stdout.
    """
    from agvcoord.cli.render import precompute_table, summary
    from agvcoord.geometry.precompute import precompute as run_precompute
    from agvcoord.io.files import read_job, read_roadmap, write_cache
    from agvcoord.io.samples import sample_catalog, sample_path
    from agvcoord.io.text import dumps_json
    from agvcoord.model.result import result_to_dict
    from agvcoord.solve.coordination import solve_snapshot

    if list_samples:
        for name, snaps in sample_catalog().items():
            print(f"{name}: {', '.join(snaps)}")
        return
    roadmap_file, snapshot_file = sample_path(sample, snapshot)
    console = _console()
    with tempfile.TemporaryDirectory(prefix="agvcoord-demo-") as tmp:
        rm = read_roadmap(roadmap_file)
        pre = run_precompute(rm)
        cache_file = Path(tmp) / "roadmap.agvcache.json"
        write_cache(pre, cache_file, str(roadmap_file))
        console.print(f"precompute {sample}/{roadmap_file.name}", soft_wrap=True)
        console.print(precompute_table(pre))
        job = read_job(snapshot_file, roadmap_file, cache_file)
    t0 = time.perf_counter()
    result = solve_snapshot(job.snapshot, job.pre.css)
    console.print(f"\nsolve {sample}/{snapshot_file.name} ({time.perf_counter() - t0:.3f} s)")
    console.print(summary(result), soft_wrap=True)
    sys.stdout.write(dumps_json(result_to_dict(result)))
    if result.status == "infeasible":
        raise typer.Exit(EXIT_INFEASIBLE)


@app.command()
@handle_errors
def schema(
    name: Annotated[
        str | None,
        typer.Argument(
            help="roadmap, sectors, snapshot, result, tasks, stream-line or stream-snapshot.",
            show_default=False,
            metavar="[NAME]",
        ),
    ] = None,
    write: Annotated[
        Path | None,
        typer.Option("--write", help="Write every schema as NAME.schema.json into this folder."),
    ] = None,
) -> None:
    """Print the JSON Schema of a file format, or write all of them with --write DIR."""
    from agvcoord.io.disk import check_outputs, make_directory, write_atomic
    from agvcoord.io.schemas import MODELS, schema_filename, schema_text

    if write is not None:
        if name is not None:
            raise typer.BadParameter("give either NAME or --write, not both")
        check_outputs({f"{each} schema": write / schema_filename(each) for each in MODELS})
        make_directory(write)
        for each in MODELS:
            write_atomic(write / schema_filename(each), schema_text(each))
            _say(f"wrote {write / schema_filename(each)}")
        return
    if name not in MODELS:
        raise typer.BadParameter(f"choose one of {', '.join(MODELS)}", param_hint="NAME")
    sys.stdout.write(schema_text(name))


class LayoutFormat(str, Enum):
    opentcs = "opentcs"
    lif = "lif"
    movingai = "movingai"


@app.command("import")
@handle_errors
def import_layout(
    fmt: Annotated[
        LayoutFormat,
        typer.Argument(
            help="opentcs (plant model XML), lif (VDMA LIF 1.0 JSON) or movingai (grid map).",
            metavar="FORMAT",
        ),
    ],
    source: Annotated[
        Path, typer.Argument(help="The layout file.", show_default=False, metavar="SOURCE")
    ],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Roadmap to write (.yaml or .json).")
    ],
    diameter: Annotated[
        float | None, typer.Option(min=0.0, help="Vehicle disc diameter delta \\[m].")
    ] = None,
    v_min: Annotated[
        float | None, typer.Option("--v-min", min=0.0, help="Default lower speed bound \\[m/s].")
    ] = None,
    v_max: Annotated[
        float | None, typer.Option("--v-max", min=0.0, help="Default upper speed bound \\[m/s].")
    ] = None,
    layout: Annotated[
        str | None, typer.Option(help="lif: the layout to import when there are several.")
    ] = None,
    vehicle_type: Annotated[
        str | None,
        typer.Option(
            "--vehicle-type", help="lif: the vehicle type whose edges and speeds to take."
        ),
    ] = None,
    cell: Annotated[
        float, typer.Option(min=0.0, help="movingai: size of a grid cell \\[m].")
    ] = 1.0,
    quiet: QuietOpt = False,
) -> None:
    """Import a layout from openTCS, VDMA LIF or a MovingAI grid map as an agvcoord roadmap.

    Reports on stderr what was read, skipped and warned about, and a JSON summary on stdout. The roadmap is validated before it is written.
    """
    from agvcoord.errors import InputError, Problem
    from agvcoord.io import disk
    from agvcoord.io.disk import check_outputs, write_atomic
    from agvcoord.model.document import Document
    from agvcoord.model.roadmap import load_roadmap

    check_outputs({"roadmap (--output)": output}, {"layout": source})
    common = {"diameter": diameter, "v_min": v_min, "v_max": v_max}
    if fmt == LayoutFormat.opentcs:
        from agvcoord.io.importers.opentcs import import_opentcs

        result = import_opentcs(source, **common)
    elif fmt == LayoutFormat.lif:
        from agvcoord.io.importers.lif import import_lif

        result = import_lif(source, layout=layout, vehicle_type=vehicle_type, **common)
    else:
        from agvcoord.io.importers.movingai import import_movingai

        result = import_movingai(source, cell=cell, **common)
    load_roadmap(Document(result.roadmap, str(source)))  # a bug if it fails: the importer's
    if output.suffix.lower() == ".json":
        text = json.dumps(result.roadmap, separators=(",", ":")) + "\n"
    else:
        import yaml

        header = f"# Imported by agvcoord {__version__} from {source} ({fmt.value}).\n"
        # libyaml's emitter when there is one: PyYAML's own takes 20 s on a 130,000-segment
        # grid; the text is the same.
        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
        text = header + yaml.dump(
            result.roadmap, Dumper=dumper, sort_keys=False, default_flow_style=None, width=100
        )
    size = len(text.encode("utf-8"))
    if size > disk.MAX_DOCUMENT_BYTES:
        # A roadmap that precompute would refuse to read is no use to write.
        raise InputError(
            [
                Problem(
                    str(output),
                    "",
                    f"the roadmap would be {size:,} bytes ({len(result.roadmap['segments']):,} "
                    f"segments), over the {disk.MAX_DOCUMENT_BYTES:,} bytes agvcoord reads "
                    "back; nothing was written. Import a part of the layout (crop the map) instead",
                )
            ]
        )
    write_atomic(output, text)
    if not quiet:
        read = ", ".join(f"{n} {what}" for what, n in result.read.items())
        _say(f"import {fmt.value}: read {read}")
        for what, n in result.skipped.items():
            _say(f"  skipped {n} {what}")
        for warning in result.warnings[:20]:
            _say(f"warning: {warning}")
        if len(result.warnings) > 20:
            _say(f"warning: ... and {len(result.warnings) - 20} more")
        _say(
            f"wrote {output}: {len(result.roadmap['nodes'])} nodes, {len(result.roadmap['segments'])} segments"
        )
    print(
        json.dumps(
            {
                "format": fmt.value,
                "source": str(source),
                "roadmap": str(output),
                "read": result.read,
                "skipped": result.skipped,
                "warnings": len(result.warnings),
                "nodes": len(result.roadmap["nodes"]),
                "segments": len(result.roadmap["segments"]),
            }
        )
    )


export_app = typer.Typer(
    help="Export schedules to the formats AGVs and their master controls speak.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(export_app, name="export")


class VdaVersion(str, Enum):
    v2 = "2.1.0"
    v3 = "3.0.0"


@export_app.command("vda5050")
@handle_errors
def export_vda5050(
    snapshot: Annotated[
        str,
        typer.Argument(help="Snapshot the result answers.", show_default=False, metavar="SNAPSHOT"),
    ],
    result: Annotated[
        str,
        typer.Argument(help="Result of `agvcoord solve`.", show_default=False, metavar="RESULT"),
    ],
    version: Annotated[
        VdaVersion, typer.Option(help="VDA 5050 version of the orders.")
    ] = VdaVersion.v2,
    manufacturer: Annotated[str, typer.Option(help="Header manufacturer.")] = "agvcoord",
    serial_prefix: Annotated[
        str, typer.Option("--serial-prefix", help="Prefix of each AGV's serialNumber.")
    ] = "",
    map_id: Annotated[str, typer.Option("--map-id", help="mapId of the node positions.")] = "map",
    roadmap: Annotated[
        Path | None, typer.Option("--roadmap", "-r", help="Roadmap, instead of the snapshot's.")
    ] = None,
) -> None:
    """One VDA 5050 order per AGV as JSON lines on stdout: its nodes and edges, each edge's maximum speed the solver's choice.

    The result is verified first; a result that fails verification, or an infeasible one, is not exported (exit 1).
    """
    from agvcoord.io.files import read_result
    from agvcoord.io.vda5050 import orders_from_result, orders_to_jsonl

    job = _read_job(snapshot, roadmap, None, True)
    parsed = read_result(result)
    orders = orders_from_result(
        job.snapshot,
        parsed,
        version=version.value,
        manufacturer=manufacturer,
        serial_prefix=serial_prefix,
        map_id=map_id,
    )
    sys.stdout.write(orders_to_jsonl(orders))
    _say(f"exported {len(orders)} VDA 5050 {version.value} orders")


plot_app = typer.Typer(
    help="Pictures of roadmaps, sectors, collision sets, schedules and simulations (PNG or SVG).",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(plot_app, name="plot")

PlotOut = Annotated[
    Path,
    typer.Option("--output", "-o", help="Picture to write: .png or .svg (.gif for an animation)."),
]


def _picture(output: Path, allowed: tuple[str, ...] = (".png", ".svg")) -> None:
    if output.suffix.lower() not in allowed:
        raise typer.BadParameter(
            f"write {' or '.join(allowed)}, not {output.suffix or 'no suffix'}",
            param_hint="--output",
        )


def _check_picture(output: Path, inputs: dict[str, Any]) -> None:
    from agvcoord.io.disk import check_outputs

    check_outputs({"picture (--output)": output}, inputs)


def _saved(fig: Any, output: Path, started: float) -> None:
    from agvcoord.draw.plots import save_figure

    save_figure(fig, output)
    _say(f"wrote {output} ({time.perf_counter() - started:.2f} s)")


@plot_app.command("roadmap")
@handle_errors
def plot_roadmap_cmd(
    roadmap: Annotated[
        Path, typer.Argument(help="Roadmap file.", show_default=False, metavar="ROADMAP")
    ],
    output: PlotOut = Path("roadmap.png"),
    cache: Annotated[
        Path | None, typer.Option("--cache", "-c", help="Cache from `precompute`.")
    ] = None,
    segment: Annotated[
        str | None, typer.Option(help="Highlight this segment's collision set.")
    ] = None,
    labels: Annotated[
        bool | None, typer.Option("--labels/--no-labels", help="Force segment labels on or off.")
    ] = None,
) -> None:
    """Draw a roadmap: segments with direction, nodes, sectors with their centres, intersection areas shaded."""
    from agvcoord.draw.plots import plot_roadmap
    from agvcoord.io.cache import default_cache_path
    from agvcoord.io.files import load_or_compute, read_roadmap

    _picture(output)
    _check_picture(output, {"roadmap": roadmap, "cache": cache or default_cache_path(roadmap)})
    started = time.perf_counter()
    rm = read_roadmap(roadmap)
    pre = load_or_compute(rm, roadmap, cache).pre
    if segment is not None and segment not in rm.segments:
        raise typer.BadParameter(f"unknown segment {segment!r}", param_hint="--segment")
    _saved(plot_roadmap(rm, pre, segment=segment, labels=labels), output, started)


@plot_app.command("schedule")
@handle_errors
def plot_schedule_cmd(
    snapshot: Annotated[
        str, typer.Argument(help="Snapshot file.", show_default=False, metavar="SNAPSHOT")
    ],
    result: Annotated[
        str, typer.Argument(help="Result of `solve`.", show_default=False, metavar="RESULT")
    ],
    output: PlotOut = Path("schedule.png"),
) -> None:
    """Draw a schedule: the AGVs' paths in the sector, and a time chart of segments coloured by speed with the zone windows outlined."""
    from agvcoord.draw.plots import plot_schedule
    from agvcoord.io.files import read_result

    _picture(output)
    started = time.perf_counter()
    job = _read_job(snapshot, None, None, True, {"picture (--output)": output}, result)
    _saved(plot_schedule(job.snapshot, read_result(result)), output, started)


@plot_app.command("coordination")
@handle_errors
def plot_coordination_cmd(
    snapshot: Annotated[
        str, typer.Argument(help="Snapshot file.", show_default=False, metavar="SNAPSHOT")
    ],
    result: Annotated[
        str, typer.Argument(help="Result of `solve`.", show_default=False, metavar="RESULT")
    ],
    pair: Annotated[tuple[str, str], typer.Option(help="The two AGVs.", metavar="A B")],
    output: PlotOut = Path("coordination.png"),
) -> None:
    """Draw the coordination space of two AGVs (paper Fig. 4): path abscissa against time, their collision regions and disjoint time windows."""
    from agvcoord.draw.plots import plot_coordination
    from agvcoord.io.files import read_result

    _picture(output)
    started = time.perf_counter()
    job = _read_job(snapshot, None, None, True, {"picture (--output)": output}, result)
    try:
        fig = plot_coordination(job.snapshot, read_result(result), pair[0], pair[1])
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--pair") from exc
    _saved(fig, output, started)


@plot_app.command("trace")
@handle_errors
def plot_trace_cmd(
    roadmap: Annotated[
        Path, typer.Argument(help="Roadmap file.", show_default=False, metavar="ROADMAP")
    ],
    trace: Annotated[
        Path,
        typer.Argument(help="Trace of `simulate --trace`.", show_default=False, metavar="TRACE"),
    ],
    output: PlotOut = Path("trace.gif"),
    at: Annotated[
        float | None, typer.Option("--at", help="Draw only the frame nearest this time \\[s].")
    ] = None,
    fps: Annotated[
        int, typer.Option(min=1, max=60, help="Frames per second of the animation.")
    ] = 10,
) -> None:
    """Animate a simulation trace as a GIF, or draw one frame with --at T (PNG or SVG)."""
    from agvcoord.draw.plots import animate_trace, plot_trace_frame
    from agvcoord.io.files import read_roadmap
    from agvcoord.io.traces import read_frames

    _picture(output, (".png", ".svg") if at is not None else (".gif",))
    _check_picture(output, {"roadmap": roadmap, "trace": trace})
    started = time.perf_counter()
    rm = read_roadmap(roadmap)
    frames = read_frames(trace)
    if at is not None:
        frame = min(frames, key=lambda f: abs(float(f["t"]) - at))
        _saved(plot_trace_frame(rm, frame, rm.delta), output, started)
        return
    if output.suffix.lower() != ".gif":
        raise typer.BadParameter(
            "an animation is written as .gif; use --at T for one frame", param_hint="--output"
        )
    animate_trace(rm, frames, rm.delta, output, fps=fps)
    _say(f"wrote {output} ({time.perf_counter() - started:.2f} s)")


class Strategy(str, Enum):
    optimized = "optimized"
    negotiated = "negotiated"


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
    ] = Strategy.optimized,
    method: Annotated[
        Method, typer.Option(help="Solve method of the optimized strategy.")
    ] = Method.auto,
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
    ] = ZoneModel.segment,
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
    quiet: QuietOpt = False,
) -> None:
    """Simulate a whole warehouse: tasks along shortest paths, sectors re-planned as AGVs come and go (the paper's Algorithm 1), or the negotiated strategy.

    Writes a JSON summary (completion times, total_time, AGV-Time, waiting, re-solves; min_separation is null when no two AGVs were ever on the floor at once); exit 0 when every task is done, 3 when the run stopped before (a deadlock, named in the summary's deadlock, or tasks no AGV can reach, in unreachable_tasks), 1 on an error (a separation breach is one, and says where). Waiting for a task's release is no deadlock: time jumps to it.
    """
    import dataclasses

    import numpy as np

    from agvcoord.io.cache import default_cache_path
    from agvcoord.io.disk import check_outputs, open_output, read_document, write_atomic
    from agvcoord.io.files import load_or_compute, read_roadmap
    from agvcoord.io.text import dumps_json
    from agvcoord.model.tasks import load_tasks, random_tasks
    from agvcoord.sim.simulation import simulate_warehouse
    from agvcoord.solve.coordination import SolveOptions

    check_outputs(
        {"trace (--trace)": trace, "summary (--output)": output},
        {"roadmap": roadmap, "tasks file": tasks, "cache": default_cache_path(roadmap)},
    )
    rm = read_roadmap(roadmap)
    pre = load_or_compute(rm, roadmap).pre
    job = load_tasks(read_document(tasks), rm)
    if random_tasks_n is not None:
        job = random_tasks(job, random_tasks_n, np.random.default_rng(seed), agvs)
    elif agvs is not None:
        job = dataclasses.replace(job, agvs=dict(list(job.agvs.items())[:agvs]))
    options = SolveOptions(
        method=method.value if method != Method.negotiated else "auto",
        zones=zones.value,
        allow_wait=allow_wait,
        diagnose=False,
        time_limit=2.0,
    )
    from rich.progress import BarColumn, Progress, TextColumn

    console = _console()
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
        task_bar = bar.add_task(f"simulate ({strategy.value})", total=len(job.tasks))
        result = simulate_warehouse(
            rm,
            pre,
            job,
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
        _say(
            f"{strategy.value}: {state}; total time {result.total_time:.1f} s, AGV-Time {result.agv_time:.1f} s, "
            f"{result.tasks_done}/{result.tasks_total} tasks, waiting {sum(result.waiting.values()):.1f} s, "
            f"{result.resolves} re-solves ({result.resolve_seconds:.2f} s), {closest}"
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
            _say(f"error: {trace}: {problem}")
        more = report["problem_count"] - len(report["problems"])
        if more:
            _say(f"error: {trace}: and {more} more problem(s) like these")
        raise typer.Exit(EXIT_ERROR)
    closest = (
        "no two AGVs on the floor at once"
        if report["min_separation"] is None
        else f"closest approach {report['min_separation']:.4f} m"
    )
    _say(f"ok: {report['steps']} steps, {closest} (delta {rm.delta} m)")


bench_app = typer.Typer(
    help="Studies that rerun the paper's experiments on the bundled samples.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(bench_app, name="bench")


def _int_range(text: str) -> list[int]:
    try:
        if ".." in text:
            lo, hi = text.split("..")
            values = list(range(int(lo), int(hi) + 1))
        else:
            values = [int(x) for x in text.split(",")]
    except ValueError as exc:
        raise typer.BadParameter("give a range like 2..11 or a list like 2,5,8") from exc
    if not values or min(values) < 1:
        raise typer.BadParameter("give at least one AGV count, each at least 1")
    return values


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
    ] = ZoneModel.geometry,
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
) -> None:
    """The paper's intersection study (section 5.1): optimized against negotiated strategy.

    For every intersection, AGV count and run, random paths through the junction are drawn (the same for both strategies) and solved by the default method and by the negotiated strategy. Writes OUT/runs.csv, OUT/summary.json and the figures OUT/fig7_clearing_time.png, OUT/fig11_waiting_time.png and OUT/fig12_calculation_time.png; prints a table with the t-test of Table 1 on stderr.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from agvcoord.cli.render import study_table
    from agvcoord.io.disk import check_outputs, make_directory
    from agvcoord.io.samples import samples_dir
    from agvcoord.sim.study import (
        INTERSECTION_FIGURES,
        INTERSECTIONS,
        plot_figures,
        run_study,
        summarize,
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
    console = _console()
    started = time.perf_counter()
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        console=console,
    ) as bar:
        task = bar.add_task("intersection study", total=len(names) * len(counts) * runs)
        rows = run_study(
            names,
            counts,
            runs,
            seed,
            zones.value,
            time_limit,
            jobs,
            progress=lambda done, total: bar.update(task, completed=done),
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
    figures = plot_figures(rows, summary, out)
    console.print(study_table(summary))
    for path in [out / "runs.csv", out / "summary.json", *figures]:
        _say(f"wrote {path}")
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
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
    from rich.table import Table

    from agvcoord.io.disk import check_outputs, make_directory
    from agvcoord.io.samples import samples_dir
    from agvcoord.sim.study import (
        WAREHOUSE_FIGURE,
        WarehouseSeries,
        plot_warehouse,
        run_warehouse_study,
        summarize_warehouse,
        write_summary,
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
    console = _console()
    started = time.perf_counter()
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        console=console,
    ) as bar:
        task = bar.add_task("warehouse study", total=len(counts) * sum(k.runs for k in series))
        rows = run_warehouse_study(
            counts,
            series,
            seed,
            jobs=jobs,
            progress=lambda done, total: bar.update(task, completed=done),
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
    figure = plot_warehouse(summary, out)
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
    console.print(table)
    for name in [k.name for k in series]:
        group = [e for e in summary if e["series"] == name]
        total = sum(e["runs"] for e in group)
        shares = ", ".join(
            f"{s} {sum(e[f'{s}_deadlocks'] for e in group)}/{total}"
            for s in ("optimized", "negotiated")
        )
        _say(f"{name}: runs that deadlocked: {shares}")
    for path in [out / "runs.csv", out / "summary.json", figure]:
        _say(f"wrote {path}")
    print(json.dumps({"out": str(out), "rows": len(rows), "seconds": meta["seconds"]}))


def main() -> None:
    """Entry point of the ``agvcoord`` script."""
    app()


if __name__ == "__main__":
    main()
