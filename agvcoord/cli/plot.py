"""`agvcoord plot`: pictures of roadmaps, schedules, coordination spaces and traces."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer

from agvcoord.cli.app import add_group, handle_errors, say
from agvcoord.cli.solve import open_job

plot_app = add_group(
    "plot",
    "Pictures of roadmaps, sectors, collision sets, schedules and simulations (PNG or SVG).",
)

PlotOut = Annotated[
    Path,
    typer.Option("--output", "-o", help="Picture to write: .png or .svg (.gif for an animation)."),
]

SnapshotArg = Annotated[
    str, typer.Argument(help="Snapshot file.", show_default=False, metavar="SNAPSHOT")
]
ResultArg = Annotated[
    str, typer.Argument(help="Result of `solve`.", show_default=False, metavar="RESULT")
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
    from agvcoord.draw import save_figure

    save_figure(fig, output)
    say(f"wrote {output} ({time.perf_counter() - started:.2f} s)")


def _answered_job(snapshot: str, result: str, output: Path) -> tuple[Any, Any]:
    """The job of ``snapshot`` and its ``result``, once ``output`` is known to be a picture
    that overwrites neither (the pictures check that the result answers the snapshot:
    :func:`agvcoord.model.snapshot.check_answers`)."""
    from agvcoord.io.files import read_result

    _picture(output)
    job = open_job(snapshot, None, None, True, {"picture (--output)": output}, result)
    return job, read_result(result)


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
    from agvcoord.draw import plot_roadmap
    from agvcoord.io.cache import default_cache_path
    from agvcoord.io.files import load_or_compute, read_roadmap

    _picture(output)
    _check_picture(output, {"roadmap": roadmap, "cache": cache or default_cache_path(roadmap)})
    started = time.perf_counter()
    rm = read_roadmap(roadmap)
    pre = load_or_compute(rm, roadmap, cache).pre
    from agvcoord.draw.roadmap import PARTS_LIMIT

    if pre.parts is None and len(rm.segments) <= PARTS_LIMIT:
        # A cache keeps no parts; the picture shades them.
        from agvcoord.geometry.parts import roadmap_parts

        pre.parts = roadmap_parts(rm, pre.pairs)
    if segment is not None and segment not in rm.segments:
        raise typer.BadParameter(f"unknown segment {segment!r}", param_hint="--segment")
    _saved(plot_roadmap(rm, pre, segment=segment, labels=labels), output, started)


@plot_app.command("schedule")
@handle_errors
def plot_schedule_cmd(
    snapshot: SnapshotArg,
    result: ResultArg,
    output: PlotOut = Path("schedule.png"),
) -> None:
    """Draw a schedule: the AGVs' paths in the sector, and a time chart of segments coloured by speed with the zone windows outlined."""
    from agvcoord.draw import plot_schedule

    started = time.perf_counter()
    job, parsed = _answered_job(snapshot, result, output)
    _saved(plot_schedule(job.snapshot, parsed), output, started)


@plot_app.command("coordination")
@handle_errors
def plot_coordination_cmd(
    snapshot: SnapshotArg,
    result: ResultArg,
    pair: Annotated[tuple[str, str], typer.Option(help="The two AGVs.", metavar="A B")],
    output: PlotOut = Path("coordination.png"),
) -> None:
    """Draw the coordination space of two AGVs (paper Fig. 4): path abscissa against time, their collision regions and disjoint time windows."""
    from agvcoord.draw import plot_coordination

    started = time.perf_counter()
    job, parsed = _answered_job(snapshot, result, output)
    try:
        fig = plot_coordination(job.snapshot, parsed, pair[0], pair[1])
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
    from agvcoord.draw import animate_trace, plot_trace_frame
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
    say(f"wrote {output} ({time.perf_counter() - started:.2f} s)")
