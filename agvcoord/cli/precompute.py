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
    reach: Annotated[
        float | None,
        typer.Option(
            min=0.0,
            help=(
                "Bound the computed sectors: a segment joins the sector of the nearest "
                "intersection area only if its nearer end is within this path length of the "
                "area \\[m]; the rest form sectors without an area (default: no bound)."
            ),
        ),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Validate a roadmap, compute collision sets, intersection areas and sectors; write the cache.

    Prints a report on stderr (counts and lengths) and a JSON summary on stdout that lists
    every sector: `{"id", "area", "segments", "length", "area_length"}` (`area` numbers the
    intersection area it holds, from 1, or is null).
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
        if reach is not None and rm.sectors is not None:
            from agvcoord.errors import InputError, Problem

            raise InputError(
                [
                    Problem(
                        str(sectors or roadmap),
                        "sectors",
                        "--reach bounds computed sectors, and these sectors are given; "
                        "drop one of the two",
                    )
                ]
            )
        pre = run_precompute(rm, progress=step, reach=reach)
        step("writing the cache")
        write_cache(pre, target, str(roadmap))
    sector_rows = pre.sector_table(rm)
    joined = pre.joined()
    if not quiet:
        from agvcoord.cli.render import precompute_table

        console.print(f"precompute {roadmap} -> {target}", soft_wrap=True)
        console.print(precompute_table(pre, rm, sector_rows))
        if joined:
            console.print(
                f"note: {joined} segment(s) hold parts of two intersection areas and join "
                f"them into one; `agvcoord refine {roadmap} -o REFINED` splits them at the "
                "areas' borders (`agvcoord import` does it by default)",
                soft_wrap=True,
                highlight=False,
            )
    summary = {"roadmap": str(roadmap), "cache": str(target), **pre.summary()}
    summary["sector_count"] = summary.pop("sectors")
    summary["joined_segments"] = joined
    summary["sectors"] = sector_rows
    print(json.dumps(summary))


@app.command()
@handle_errors
def refine(
    roadmap: Annotated[
        Path,
        typer.Argument(help="Roadmap file (YAML or JSON).", show_default=False, metavar="ROADMAP"),
    ],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Refined roadmap to write (.yaml or .json).")
    ],
    quiet: QuietOpt = False,
) -> None:
    """Split segments where an intersection area's border falls inside them.

    Piece k of segment S becomes the segment `S#k` with `part_of: {segment: S, from, to}`;
    cuts are new nodes `T@x` (x metres along T). Snapshots may still name S. `agvcoord
    import` does this by default; this command does it for a roadmap written by hand.
    Prints what was split on stderr and a JSON summary on stdout.
    """
    from agvcoord.geometry.refine import refine as run_refine
    from agvcoord.io.disk import check_outputs, read_document
    from agvcoord.io.layout import write_roadmap
    from agvcoord.model.roadmap import load_roadmap

    check_outputs({"roadmap (--output)": output}, {"roadmap": roadmap})
    doc = read_document(roadmap)
    rm = load_roadmap(doc)
    result = run_refine(doc.data, rm)
    write_roadmap(result.document, output)
    count = sum(len(p) for p in result.pieces.values())
    if not quiet:
        err_console().print(
            f"refine {roadmap} -> {output}: split {len(result.pieces)} of "
            f"{len(rm.segments)} segments into {count} pieces, {result.nodes_added} new nodes",
            soft_wrap=True,
            highlight=False,
        )
    print(
        json.dumps(
            {
                "roadmap": str(roadmap),
                "output": str(output),
                "segments": len(result.document["segments"]),
                "split": len(result.pieces),
                "pieces": count,
                "nodes_added": result.nodes_added,
            }
        )
    )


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
