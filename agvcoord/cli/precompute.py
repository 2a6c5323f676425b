"""`agvcoord precompute`: the offline step, collision sets and sectors into a cache."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from agvcoord.cli.app import app, err_console, handle_errors
from agvcoord.cli.options import QuietOpt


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
    console = err_console()
    with step_progress(console, not quiet) as step:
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


def step_progress(console: Any, enabled: bool) -> Any:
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
