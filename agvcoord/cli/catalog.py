"""`agvcoord demo` and `schema`: what agvcoord ships, its samples and the schemas of its formats."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer

from agvcoord.cli.app import app, err_console, handle_errors, say
from agvcoord.errors import EXIT_INFEASIBLE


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
    console = err_console()
    with tempfile.TemporaryDirectory(prefix="agvcoord-demo-") as tmp:
        rm = read_roadmap(roadmap_file)
        pre = run_precompute(rm)
        cache_file = Path(tmp) / "roadmap.agvcache.json"
        write_cache(pre, cache_file, str(roadmap_file))
        console.print(f"precompute {sample}/{roadmap_file.name}", soft_wrap=True)
        console.print(precompute_table(pre, rm))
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
            say(f"wrote {write / schema_filename(each)}")
        return
    if name not in MODELS:
        raise typer.BadParameter(f"choose one of {', '.join(MODELS)}", param_hint="NAME")
    sys.stdout.write(schema_text(name))
