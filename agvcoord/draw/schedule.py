"""The schedule picture: the AGVs' paths, and a time chart of their segments and zone windows."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from agvcoord.draw.figure import (
    AGV_COLOURS,
    GREY,
    LIGHT_GREY,
    SPEED_CMAP,
    bounds,
    label,
    line_width,
    map_axes,
    new_figure,
    settled,
)
from agvcoord.model.result import Conflict, Result, VehicleSchedule
from agvcoord.model.roadmap import Roadmap
from agvcoord.model.snapshot import Snapshot, Vehicle, check_answers

#: Above this many bars the time chart leaves the segment ids out of its bars.
BAR_LABEL_LIMIT = 60


def plot_schedule(snapshot: Snapshot, result: Result) -> Figure:
    """Draw a solved snapshot: the AGVs' paths, and a time chart of their segments.

    The left panel shows the roadmap in grey and each AGV's path in its colour, with a dot at
    its start position. The right panel has one row per AGV: a bar per segment from the end
    of its wait to its exit, coloured by speed; waits hatched; each conflict-zone window
    outlined (solid for the AGV that goes first, dashed for the second) and joined by an arrow
    from the first's window to the second's.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When the result schedules an AGV the snapshot does not have.
    """
    schedules = vehicle_schedules(snapshot, result)
    fig = new_figure((15.0, max(5.0, 1.2 + 0.9 * len(snapshot.vehicles))), dpi=120)
    ax_map, ax_time = fig.subplots(1, 2, width_ratios=[1.0, 1.6])
    colours = {v.id: AGV_COLOURS[i % len(AGV_COLOURS)] for i, v in enumerate(snapshot.vehicles)}

    _draw_paths(ax_map, snapshot, colours)
    _draw_time_chart(fig, ax_time, snapshot, result, schedules, colours)

    agv_time = f"{result.agv_time:.2f} s" if result.agv_time is not None else "none"
    sector = f" of sector {label(snapshot.sector)}" if snapshot.sector else ""
    fig.suptitle(f"Schedule{sector}: {result.status}, AGV-Time {agv_time}")
    return settled(fig)


def _draw_paths(ax: Axes, snapshot: Snapshot, colours: Mapping[str, Any]) -> None:
    roadmap = snapshot.roadmap
    segments = list(roadmap.segments.values())
    lines = [seg.points for seg in segments]
    ax.add_collection(
        LineCollection(lines, colors=LIGHT_GREY, linewidths=line_width(len(lines)), zorder=1)
    )
    handles: list[Any] = [Line2D([], [], color=LIGHT_GREY, label="roadmap")]
    drawn: list[np.ndarray] = []
    for v in snapshot.vehicles:
        pts = _path_points(roadmap, v)
        drawn.append(pts)
        colour = colours[v.id]
        ax.plot(pts[:, 0], pts[:, 1], color=colour, linewidth=2.0, zorder=3, label=label(v.id))
        ax.plot(*pts[0], "o", color=colour, markersize=7, markeredgecolor="black", zorder=4)
        ax.plot(*pts[-1], ">", color=colour, markersize=6, zorder=4)
        ax.annotate(
            label(v.id),
            pts[0],
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=8,
            color=colour,
        )
    handles += [
        Line2D([], [], color=colours[v.id], linewidth=2, label=label(v.id))
        for v in snapshot.vehicles
    ]
    handles.append(
        Line2D(
            [], [], color="0.3", marker="o", markeredgecolor="black", linestyle="", label="start"
        )
    )
    handles.append(Line2D([], [], color="0.3", marker=">", linestyle="", label="end of path"))
    lo, hi = bounds(drawn)
    pad = max(0.1 * float(np.max(hi - lo)), 2 * roadmap.delta)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    map_axes(ax)
    ax.set_title("paths")
    ax.legend(handles=handles, fontsize=8, loc="best")


def _path_points(roadmap: Roadmap, vehicle: Vehicle) -> np.ndarray:
    """The polyline of a path from the start position (the offset point) to its end [m]."""
    first = roadmap.segments[vehicle.path[0]]
    ahead = first.points[1:][first.cumulative[1:] > vehicle.offset]
    parts = [first.point_at(vehicle.offset)[None, :], ahead]
    parts += [roadmap.segments[sid].points[1:] for sid in vehicle.path[1:]]
    return np.concatenate(parts)


def _draw_time_chart(
    fig: Figure,
    ax: Axes,
    snapshot: Snapshot,
    result: Result,
    schedules: Mapping[str, VehicleSchedule],
    colours: Mapping[str, Any],
) -> None:
    rows = {v.id: i for i, v in enumerate(snapshot.vehicles)}
    lows = [float(v.v_min.min()) for v in snapshot.vehicles]
    highs = [float(v.v_max.max()) for v in snapshot.vehicles]
    speeds = [s.velocity for sched in schedules.values() for s in sched.segments]
    norm = Normalize(min([*lows, *speeds]), max([*highs, *speeds]))
    cmap = matplotlib.colormaps[SPEED_CMAP]
    height = 0.5
    bars = sum(len(s.segments) for s in schedules.values())
    end = max((s.completion_time for s in schedules.values()), default=1.0)

    for vid, sched in schedules.items():
        y = rows[vid]
        for seg in sched.segments:
            start = seg.enter + seg.wait
            if seg.wait > 0:
                ax.add_patch(
                    Rectangle(
                        (seg.enter, y - height / 2),
                        seg.wait,
                        height,
                        facecolor=LIGHT_GREY,
                        edgecolor=GREY,
                        hatch="///",
                        linewidth=0.5,
                        zorder=2,
                    )
                )
            level = float(norm(seg.velocity))
            ax.add_patch(
                Rectangle(
                    (start, y - height / 2),
                    seg.exit - start,
                    height,
                    facecolor=cmap(level),
                    edgecolor="white",
                    linewidth=0.8,
                    zorder=2,
                )
            )
            if bars <= BAR_LABEL_LIMIT and seg.exit - start > 0.04 * end:
                ax.text(
                    (start + seg.exit) / 2,
                    y,
                    label(seg.id),
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if level < 0.6 else "black",
                    zorder=3,
                )

    on_row: dict[str, int] = {}
    for c in result.conflicts:
        second = next(v for v in c.vehicles if v != c.first)
        spans: dict[str, tuple[float, float]] = {}
        for vid, style, rank in ((c.first, "-", "1st"), (second, "--", "2nd")):
            if vid not in rows or vid not in c.windows:
                continue
            w0, w1 = clipped_window(c, vid, end)
            k = on_row.get(vid, 0)
            on_row[vid] = k + 1
            pad = 0.07 + 0.06 * k
            y = rows[vid]
            ax.add_patch(
                Rectangle(
                    (w0, y - height / 2 - pad),
                    w1 - w0,
                    height + 2 * pad,
                    fill=False,
                    edgecolor="black",
                    linestyle=style,
                    linewidth=1.2,
                    zorder=4,
                )
            )
            # Alternate labels above and below the row so that overlapping windows stay legible.
            above = k % 2 == 0
            ax.text(
                w0,
                y - height / 2 - pad - 0.02 if above else y + height / 2 + pad + 0.02,
                f"{label(c.zone or 'zone')} {rank}",
                fontsize=7,
                va="bottom" if above else "top",
                ha="left",
                zorder=5,
            )
            spans[vid] = (w0, w1)
        if c.first in spans and second in spans:
            ax.annotate(
                "",
                xy=(spans[second][0], rows[second]),
                xytext=(spans[c.first][1], rows[c.first]),
                arrowprops={
                    "arrowstyle": "->",
                    "color": "0.35",
                    "linewidth": 0.9,
                    "connectionstyle": "arc3,rad=0.15",
                    "shrinkA": 0,
                    "shrinkB": 0,
                },
                zorder=5,
            )

    if not schedules:
        reason = result.reason or "no reason given"
        ax.text(
            0.5,
            0.5,
            "\n".join(textwrap.wrap(f"no schedule: {reason}", 70)),
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize=9,
        )
    ax.set_xlim(0.0, end * 1.03)
    ax.set_ylim(len(rows) - 0.3, -0.7)
    ax.set_yticks(range(len(rows)), [label(v.id) for v in snapshot.vehicles])
    for tick, v in zip(ax.get_yticklabels(), snapshot.vehicles, strict=True):
        tick.set_color(colours[v.id])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("AGV")
    ax.set_title("time chart: segments by speed, conflict-zone windows outlined")
    ax.grid(axis="x", color="0.92", zorder=0)
    ax.set_axisbelow(True)
    fig.colorbar(ScalarMappable(norm, cmap), ax=ax, label="speed [m/s]", pad=0.01)
    # Below the chart, where the layout engine makes room for it (loc "outside ...").
    fig.legend(
        handles=[
            Patch(facecolor=LIGHT_GREY, edgecolor=GREY, hatch="///", label="wait"),
            Patch(fill=False, edgecolor="black", linestyle="-", label="window, goes first"),
            Patch(fill=False, edgecolor="black", linestyle="--", label="window, goes second"),
            Line2D([], [], color="0.35", marker=">", markersize=4, label="order: first → second"),
        ],
        fontsize=8,
        loc="outside lower right",
        ncols=4,
    )


def vehicle_schedules(snapshot: Snapshot, result: Result) -> dict[str, VehicleSchedule]:
    """The result's schedule of each AGV by its id, once the result is known to answer the
    snapshot (:func:`agvcoord.model.snapshot.check_answers`)."""
    check_answers(snapshot, result)
    return {s.id: s for s in result.vehicles}


def clipped_window(conflict: Conflict, vehicle: str, end: float) -> tuple[float, float]:
    """The AGV's window in the conflict [s], clipped to the schedule's ``[0, end]``: a
    result's windows are not verified, and one of 1e30 s took matplotlib half a minute (1e308:
    overflow warnings) to lay out."""
    w0, w1 = conflict.windows[vehicle]
    return min(max(w0, 0.0), end), min(max(w1, 0.0), end)
