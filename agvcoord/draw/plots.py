"""Pictures of roadmaps, schedules, coordination spaces and simulation traces.

Every ``plot_*`` function takes the package's objects and returns a
:class:`matplotlib.figure.Figure`; only :func:`save_figure` and :func:`animate_trace` write
files. Figures are made with ``Figure`` and an Agg canvas directly, never through
``pyplot``: nothing is registered in pyplot's list of open figures and the process's
backend is left as it was, so the functions work headless and in a notebook alike, and a
figure is freed when it is no longer referenced.

The pictures follow the paper (Digani et al. 2019): :func:`plot_roadmap` is Fig. 1 and 2
(sectors in colours, their centres as red dots, intersection areas shaded),
:func:`plot_coordination` is Fig. 4 (the coordination space of two AGVs with their collision
regions and disjoint time windows, eq. 14).
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import textwrap
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import shapely
from matplotlib.animation import PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import Normalize, to_rgba
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch, Rectangle
from matplotlib.path import Path as MplPath

from agvcoord.errors import AgvcoordError, shorten
from agvcoord.geometry.precompute import Precomputed
from agvcoord.io.disk import write_atomic
from agvcoord.model.result import Conflict, Result, VehicleSchedule
from agvcoord.model.roadmap import Roadmap, Segment
from agvcoord.model.snapshot import Snapshot, Vehicle

#: Above this many segments no direction arrows are drawn: they would only darken the map.
ARROW_LIMIT = 2000
#: Above this many segments no labels are drawn unless asked for.
LABEL_LIMIT = 200
#: Above this many nodes no node dots are drawn.
NODE_LIMIT = 5000
#: Intersection areas of at most this many segments are drawn as the union of their
#: segments buffered by delta/2; larger ones as thick translucent lines (the union of
#: 100,000 discs-swept segments takes longer than the rest of the picture).
AREA_POLYGON_LIMIT = 5000
#: Above this many segments the roadmap's lines are rasterised inside an SVG.
RASTER_LIMIT = 5000
#: Above this many bars the time chart leaves the segment ids out of its bars.
BAR_LABEL_LIMIT = 60

#: Qualitative sector colours: tab10 without its red (kept for centres and collision sets)
#: and its grey (kept for segments outside every sector).
SECTOR_COLOURS = tuple(matplotlib.colormaps["tab10"](k) for k in range(10) if k not in (3, 7))
#: AGV colours, in snapshot order.
AGV_COLOURS = tuple(matplotlib.colormaps["tab10"](k) for k in range(10))
SPEED_CMAP = "viridis"
GREY = "0.6"
LIGHT_GREY = "0.85"

_SUFFIXES = {".png": "png", ".svg": "svg"}


# --- roadmap ---------------------------------------------------------------------------------


def plot_roadmap(
    roadmap: Roadmap,
    pre: Precomputed,
    segment: str | None = None,
    labels: bool | None = None,
) -> Figure:
    """Draw a roadmap with its sectors, intersection areas and, optionally, one CSS.

    Parameters
    ----------
    roadmap
        The roadmap.
    pre
        Its precomputation (collision sets, intersection areas, sectors).
    segment
        Highlight this segment (black) and its collision set CSS (paper eq. 1, red).
    labels
        Segment ids beside the segments: ``None`` draws them up to ``LABEL_LIMIT`` segments,
        ``True`` always, ``False`` never.

    Raises
    ------
    ValueError
        When ``segment`` is not in the roadmap, or ``pre`` belongs to another roadmap.
    """
    ids = list(roadmap.segments)
    if pre.segment_ids != ids:
        raise ValueError(
            "the precomputation does not belong to this roadmap (its segments differ); "
            "compute it again with agvcoord.geometry.precompute.precompute(roadmap)"
        )
    if segment is not None and segment not in roadmap.segments:
        raise ValueError(
            f"unknown segment {segment!r}; the roadmap has {_choices(ids)} ({len(ids)} segments)"
        )
    segments = list(roadmap.segments.values())
    n = len(segments)
    lines = [seg.points for seg in segments]
    mids, tangents = _midpoints(segments)
    lw = _line_width(n)
    index = roadmap.segment_index()

    fig, ax = _map_figure(lines, extra_width=3.0)
    handles: list[Any] = []
    handle_labels: dict[int, str] = {}

    # Intersection areas, below everything else.
    for area in pre.areas:
        _draw_area(ax, [lines[i] for i in area], roadmap.delta, lw)
    if pre.areas:
        handles.append(Patch(facecolor="tab:orange", alpha=0.3, label="intersection area"))

    # Segments coloured by sector: the colour changes mark the sectors' borders.
    faded = segment is not None
    colours = np.tile(np.array(to_rgba(GREY)), (n, 1))
    for k, sector in enumerate(pre.sectors):
        colour = SECTOR_COLOURS[k % len(SECTOR_COLOURS)]
        rows = [index[sid] for sid in sector.segments if sid in index]
        colours[rows] = colour
    if faded:
        colours[:, 3] = 0.35
    ax.add_collection(
        LineCollection(lines, colors=colours, linewidths=lw, rasterized=n > RASTER_LIMIT, zorder=2)
    )
    in_sector = {sid for sector in pre.sectors for sid in sector.segments}
    if len(pre.sectors) <= 8:
        for k, sector in enumerate(pre.sectors):
            handles.append(
                Line2D(
                    [],
                    [],
                    color=SECTOR_COLOURS[k % len(SECTOR_COLOURS)],
                    label=f"sector {_label(sector.id)}",
                )
            )
    elif pre.sectors:
        # One entry for all the sector colours: a few of them side by side.
        swatches = tuple(Line2D([], [], color=c, linewidth=2) for c in SECTOR_COLOURS[:5])
        handles.append(swatches)
        handle_labels[len(handles) - 1] = f"sectors ({len(pre.sectors)}, one colour each)"
    if len(in_sector) < n:
        handles.append(Line2D([], [], color=GREY, label="segment outside every sector"))

    if n <= ARROW_LIMIT:
        # Arrows about a third of the typical segment long, pointing along the segment.
        length = 0.35 * float(np.median([seg.length for seg in segments]))
        uv = tangents * length
        ax.quiver(
            mids[:, 0],
            mids[:, 1],
            uv[:, 0],
            uv[:, 1],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            pivot="mid",
            color="0.4",
            width=0.0025,
            headwidth=4,
            headlength=4,
            headaxislength=3.5,
            zorder=3,
        )
        handles.append(
            Line2D([], [], color="0.4", marker=">", linestyle="", markersize=5, label="direction")
        )

    if len(roadmap.nodes) <= NODE_LIMIT:
        xy = np.array(list(roadmap.nodes.values()), dtype=float).reshape(-1, 2)
        size = 5.0 if len(roadmap.nodes) <= 500 else 1.5
        ax.scatter(xy[:, 0], xy[:, 1], s=size, color="0.2", linewidths=0, zorder=4)
        handles.append(
            Line2D([], [], color="0.2", marker="o", linestyle="", markersize=3, label="node")
        )

    if segment is not None:
        css = sorted(pre.css.get(segment, frozenset()) - {segment}, key=index.__getitem__)
        ax.add_collection(
            LineCollection(
                [lines[index[sid]] for sid in css],
                colors="red",
                linewidths=max(3 * lw, 1.5),
                zorder=5,
            )
        )
        ax.add_collection(
            LineCollection(
                [lines[index[segment]]], colors="black", linewidths=max(4 * lw, 2.0), zorder=6
            )
        )
        handles.append(
            Line2D([], [], color="black", linewidth=2, label=f"segment {_label(segment)}")
        )
        if n > LABEL_LIMIT:
            # On a large map a few red segments are a speck: ring them and name the segment.
            mid = mids[index[segment]]
            ax.scatter(
                mid[0],
                mid[1],
                s=400,
                facecolors="none",
                edgecolors="black",
                linewidths=1.2,
                zorder=6,
            )
            ax.annotate(
                _label(segment),
                mid,
                xytext=(12, 12),
                textcoords="offset points",
                fontsize=8,
                bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8},
                zorder=9,
            )
        handles.append(
            Line2D(
                [],
                [],
                color="red",
                linewidth=2,
                label=f"CSS of {_label(segment)} ({_count(len(css), 'segment')})",
            )
        )

    if pre.sectors:
        centres = np.array([_sector_centre(sec.segments, index, mids) for sec in pre.sectors])
        ax.scatter(
            centres[:, 0],
            centres[:, 1],
            s=30,
            color="red",
            edgecolors="white",
            linewidths=0.6,
            zorder=7,
        )
        handles.append(
            Line2D(
                [], [], color="red", marker="o", linestyle="", markersize=5, label="sector centre"
            )
        )

    if labels or (labels is None and n <= LABEL_LIMIT):
        size = 6 if n <= LABEL_LIMIT else 3
        # Beside the segment, on its left, so that the label does not hide the arrow.
        normals = np.column_stack((-tangents[:, 1], tangents[:, 0])) * 4.0
        for sid, mid, normal in zip(ids, mids, normals, strict=True):
            ax.annotate(
                _label(sid),
                mid,
                xytext=tuple(normal),
                textcoords="offset points",
                fontsize=size,
                ha="center",
                va="center",
                color="0.1",
                zorder=8,
                annotation_clip=True,
            )

    name = roadmap.name or Path(roadmap.source).stem
    title = (
        f"Roadmap {_label(name)}: {_count(n, 'segment')}, {_count(len(pre.sectors), 'sector')}, "
        f"{_count(len(pre.areas), 'intersection area')}"
    )
    if segment is not None:
        title += f"\ncollision set of {_label(segment)}"
    ax.set_title(title)
    _map_axes(ax)
    _legend(fig, handles, handle_labels, loc="outside right upper", fontsize=8)
    return _settled(fig)


def _draw_area(ax: Axes, lines: list[np.ndarray], delta: float, lw: float) -> None:
    """Shade one intersection area: its segments buffered by delta/2, or thick lines."""
    colour = "tab:orange"
    if len(lines) <= AREA_POLYGON_LIMIT:
        shape = shapely.union_all(
            shapely.buffer([shapely.LineString(pts) for pts in lines], delta / 2, quad_segs=4)
        )
        path = _shape_path(shape)
        if path is not None:
            ax.add_patch(PathPatch(path, facecolor=colour, edgecolor="none", alpha=0.3, zorder=1))
            return
    ax.add_collection(
        LineCollection(
            lines, colors=colour, linewidths=6 * lw, alpha=0.3, zorder=1, rasterized=True
        )
    )


def _shape_path(shape: Any) -> MplPath | None:
    """A matplotlib path of a shapely (multi)polygon, holes included."""
    polygons = getattr(shape, "geoms", [shape])
    vertices: list[np.ndarray] = []
    codes: list[np.ndarray] = []
    for polygon in polygons:
        if polygon.is_empty or polygon.geom_type != "Polygon":
            continue
        for ring in (polygon.exterior, *polygon.interiors):
            xy = np.asarray(ring.coords)
            ring_codes = np.full(len(xy), MplPath.LINETO, dtype=MplPath.code_type)
            ring_codes[0] = MplPath.MOVETO
            ring_codes[-1] = MplPath.CLOSEPOLY
            vertices.append(xy)
            codes.append(ring_codes)
    if not vertices:
        return None
    return MplPath(np.concatenate(vertices), np.concatenate(codes))


def _sector_centre(
    segment_ids: Iterable[str], index: Mapping[str, int], mids: np.ndarray
) -> np.ndarray:
    """Mean of the midpoints of a sector's segments [m]."""
    rows = [index[sid] for sid in segment_ids if sid in index]
    return mids[rows].mean(axis=0) if rows else np.array([np.nan, np.nan])


def _midpoints(segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Point at half the arc length of every segment [m], and the unit tangent there."""
    mids = np.empty((len(segments), 2))
    tangents = np.empty((len(segments), 2))
    for i, seg in enumerate(segments):
        pts, cum = seg.points, seg.cumulative
        if len(pts) == 2:
            mids[i] = (pts[0] + pts[1]) / 2
            tangents[i] = (pts[1] - pts[0]) / cum[-1]
            continue
        half = cum[-1] / 2
        k = min(int(np.searchsorted(cum, half, side="right")) - 1, len(pts) - 2)
        step = pts[k + 1] - pts[k]
        piece = cum[k + 1] - cum[k]
        mids[i] = pts[k] + step * (half - cum[k]) / piece
        tangents[i] = step / piece
    return mids, tangents


def _line_width(n: int) -> float:
    """Line width [pt] for a map of ``n`` segments: thinner as the map fills up."""
    return float(np.clip(1.6 * np.sqrt(200.0 / max(n, 1)), 0.15, 1.6))


def _map_figure(lines: Sequence[np.ndarray], extra_width: float = 0.0) -> tuple[Figure, Axes]:
    """A figure sized to the map's aspect, larger for larger maps."""
    lo, hi = _bounds(lines)
    w, h = max(hi[0] - lo[0], 1e-9), max(hi[1] - lo[1], 1e-9)
    width = float(np.clip(6.0 + np.sqrt(len(lines)) / 10.0, 7.0, 16.0))
    height = float(np.clip(width * h / w, 4.0, 16.0)) + 0.8
    fig = _figure((width + extra_width, height), dpi=120 if len(lines) <= RASTER_LIMIT else 150)
    ax = fig.add_subplot()
    pad = 0.03 * max(w, h)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    return fig, ax


def _bounds(lines: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate(list(lines)) if lines else np.zeros((1, 2))
    return pts.min(axis=0), pts.max(axis=0)


def _map_axes(ax: Axes) -> None:
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


# --- schedule --------------------------------------------------------------------------------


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
    schedules = _schedules(snapshot, result)
    fig = _figure((15.0, max(5.0, 1.2 + 0.9 * len(snapshot.vehicles))), dpi=120)
    ax_map, ax_time = fig.subplots(1, 2, width_ratios=[1.0, 1.6])
    colours = {v.id: AGV_COLOURS[i % len(AGV_COLOURS)] for i, v in enumerate(snapshot.vehicles)}

    _draw_paths(ax_map, snapshot, colours)
    _draw_time_chart(fig, ax_time, snapshot, result, schedules, colours)

    agv_time = f"{result.agv_time:.2f} s" if result.agv_time is not None else "none"
    sector = f" of sector {_label(snapshot.sector)}" if snapshot.sector else ""
    fig.suptitle(f"Schedule{sector}: {result.status}, AGV-Time {agv_time}")
    return _settled(fig)


def _draw_paths(ax: Axes, snapshot: Snapshot, colours: Mapping[str, Any]) -> None:
    roadmap = snapshot.roadmap
    segments = list(roadmap.segments.values())
    lines = [seg.points for seg in segments]
    ax.add_collection(
        LineCollection(lines, colors=LIGHT_GREY, linewidths=_line_width(len(lines)), zorder=1)
    )
    handles: list[Any] = [Line2D([], [], color=LIGHT_GREY, label="roadmap")]
    drawn: list[np.ndarray] = []
    for v in snapshot.vehicles:
        pts = _path_points(roadmap, v)
        drawn.append(pts)
        colour = colours[v.id]
        ax.plot(pts[:, 0], pts[:, 1], color=colour, linewidth=2.0, zorder=3, label=_label(v.id))
        ax.plot(*pts[0], "o", color=colour, markersize=7, markeredgecolor="black", zorder=4)
        ax.plot(*pts[-1], ">", color=colour, markersize=6, zorder=4)
        ax.annotate(
            _label(v.id),
            pts[0],
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=8,
            color=colour,
        )
    handles += [
        Line2D([], [], color=colours[v.id], linewidth=2, label=_label(v.id))
        for v in snapshot.vehicles
    ]
    handles.append(
        Line2D(
            [], [], color="0.3", marker="o", markeredgecolor="black", linestyle="", label="start"
        )
    )
    handles.append(Line2D([], [], color="0.3", marker=">", linestyle="", label="end of path"))
    lo, hi = _bounds(drawn)
    pad = max(0.1 * float(np.max(hi - lo)), 2 * roadmap.delta)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    _map_axes(ax)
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
    lows = [float(v.v_lo.min()) for v in snapshot.vehicles]
    highs = [float(v.v_hi.max()) for v in snapshot.vehicles]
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
                    _label(seg.id),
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
            w0, w1 = _window(c, vid, end)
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
                f"{_label(c.zone or 'zone')} {rank}",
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
    ax.set_yticks(range(len(rows)), [_label(v.id) for v in snapshot.vehicles])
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


def _schedules(snapshot: Snapshot, result: Result) -> dict[str, VehicleSchedule]:
    known = {v.id for v in snapshot.vehicles}
    unknown = [s.id for s in result.vehicles if s.id not in known]
    if unknown:
        # The two files do not belong together: an input error, not a choice of --pair.
        raise AgvcoordError(
            shorten(
                f"the result schedules {_choices(unknown)}, which the "
                f"snapshot does not have (it has {_choices(sorted(known))}); is it "
                "the snapshot's result?"
            )
        )
    return {s.id: s for s in result.vehicles}


# --- coordination space ----------------------------------------------------------------------


def plot_coordination(snapshot: Snapshot, result: Result, a: str, b: str) -> Figure:
    """Draw the coordination space of AGVs ``a`` and ``b`` (paper Fig. 4).

    The path abscissae ``s_a(t)`` and ``s_b(t)`` [m] against time [s] share the vertical axis
    (the paper's abuse of notation); each shared conflict zone adds, for each AGV, the band of
    its abscissae inside the zone (its collision region, eq. 13) and the time window it
    spends there (``Omega``), shaded on the time axis: the windows are disjoint (eq. 14).

    Raises
    ------
    ValueError
        When ``a`` or ``b`` is not an AGV of the result's schedule, or they are the same.
    agvcoord.errors.AgvcoordError
        When the result is not one of the snapshot (other AGVs, other paths).
    """
    schedules = _schedules(snapshot, result)
    available = ", ".join(repr(v.id) for v in snapshot.vehicles if v.id in schedules)
    if not schedules:
        raise ValueError(
            f"the result has no schedule (status {result.status!r}): there is no coordination "
            "space to draw"
        )
    for name in (a, b):
        if name not in schedules:
            raise ValueError(f"unknown AGV {name!r}; the schedule has {available}")
    if a == b:
        raise ValueError(f"pick two different AGVs, not {a!r} twice; the schedule has {available}")
    vehicles = {v.id: v for v in snapshot.vehicles}
    colours = {a: "tab:red", b: "tab:blue"}
    curves = {
        name: _abscissa_curve(snapshot.roadmap, vehicles[name], schedules[name]) for name in (a, b)
    }
    shared = [c for c in result.conflicts if set(c.vehicles) == {a, b}]

    fig = _figure((10.0, 6.5), dpi=120)
    ax = fig.add_subplot()
    s_top = max(float(curve[1].max()) for curve in curves.values())
    t_end = max(float(curve[0].max()) for curve in curves.values())
    floor = -0.06 * s_top  # the time windows are drawn on a strip below s = 0

    handles: list[Any] = []
    for name in (a, b):
        t, s = curves[name]
        (line,) = ax.plot(t, s, color=colours[name], linewidth=2.0, label=f"s(t) of {_label(name)}")
        handles.append(line)
    for k, c in enumerate(shared):
        second = b if c.first == a else a
        for name in (a, b):
            lo, hi = _zone_band(snapshot.roadmap, vehicles[name], c, curves[name])
            band = ax.axhspan(
                lo,
                hi,
                color=colours[name],
                alpha=0.12,
                linewidth=0,
                zorder=0,
                label=f"collision region of {_label(name)}" if k == 0 else None,
            )
            w0, w1 = _window(c, name, t_end)
            ax.axvspan(w0, w1, color=colours[name], alpha=0.1, linewidth=0, zorder=0)
            ax.plot(
                [w0, w1],
                [floor / 2, floor / 2],
                color=colours[name],
                linewidth=6,
                solid_capstyle="butt",
                zorder=3,
                label=f"time window Ω of {_label(name)}" if k == 0 else None,
            )
            ax.text(
                w0,
                hi,
                f" {_label(c.zone or 'zone')}: {_label(name)}",
                fontsize=7,
                va="bottom",
                color=colours[name],
            )
            if k == 0:
                handles.append(band)
        gap = _window(c, second, t_end)[0] - _window(c, c.first, t_end)[1]
        # a geometry conflict's windows may overlap: the two are at different ends of it
        said = f", gap {gap:.2f} s" if not c.intervals else ""
        ax.annotate(
            f"{_label(c.zone or 'zone')}: {_label(c.first)} first{said}",
            xy=((_window(c, c.first, t_end)[1] + _window(c, second, t_end)[0]) / 2, floor / 2),
            xytext=(0, 14 + 12 * k),
            textcoords="offset points",
            ha="center",
            fontsize=8,
            arrowprops={"arrowstyle": "-", "color": "0.4", "linewidth": 0.6},
        )
    if shared:
        handles += [
            Line2D(
                [],
                [],
                color=colours[name],
                linewidth=6,
                label=f"time window Ω of {_label(name)}",
            )
            for name in (a, b)
        ]
        kept = "paths apart" if any(c.intervals for c in shared) else "windows disjoint"
        title = (
            f"Coordination space of {_label(a)} and {_label(b)}: {len(shared)} shared zone"
            f"{'s' if len(shared) > 1 else ''}, {kept}"
        )
    else:
        title = f"Coordination space of {_label(a)} and {_label(b)}: no shared conflict zone"
    ax.axhline(0.0, color="0.5", linewidth=0.6)
    ax.set_xlim(0.0, t_end * 1.03)
    ax.set_ylim(floor, s_top * 1.08)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("path abscissa $s$ [m]")
    ax.set_title(title)
    ax.grid(color="0.93")
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    return _settled(fig)


def _abscissa_curve(
    roadmap: Roadmap, vehicle: Vehicle, schedule: VehicleSchedule
) -> tuple[np.ndarray, np.ndarray]:
    """Knots ``(t, s)`` of the piecewise linear ``s(t)`` of one AGV, from its offset [s], [m]."""
    timed = [s.id for s in schedule.segments]
    if timed != list(vehicle.path):
        raise AgvcoordError(
            shorten(
                f"the result's segments of {vehicle.id!r} ({', '.join(timed)}) are not its "
                f"path in the snapshot ({', '.join(vehicle.path)}); is it the snapshot's result?"
            )
        )
    starts = _path_starts(roadmap, vehicle)
    t: list[float] = []
    s: list[float] = []
    for k, seg in enumerate(schedule.segments):
        s_in = vehicle.offset if k == 0 else starts[k]
        t += [seg.enter, seg.enter + seg.wait, seg.exit]
        s += [s_in, s_in, starts[k + 1]]
    return np.array(t), np.array(s)


def _path_starts(roadmap: Roadmap, vehicle: Vehicle) -> np.ndarray:
    """Abscissa of the start of each path segment, and of the path's end [m]."""
    lengths = [roadmap.segments[sid].length for sid in vehicle.path]
    return np.concatenate(([0.0], np.cumsum(lengths)))


def _zone_band(
    roadmap: Roadmap, vehicle: Vehicle, conflict: Conflict, curve: tuple[np.ndarray, np.ndarray]
) -> tuple[float, float]:
    """The abscissae [m] of one AGV's path inside a zone: its arc-length interval for a
    geometry conflict, else from its zone segments if given."""
    if conflict.intervals and vehicle.id in conflict.intervals:
        lo, hi = conflict.intervals[vehicle.id]  # from where it stood, which is its offset
        return float(vehicle.offset + lo), float(vehicle.offset + hi)
    names = (conflict.segments or {}).get(vehicle.id)
    positions = [k for k, sid in enumerate(vehicle.path) if names and sid in names]
    if positions:
        starts = _path_starts(roadmap, vehicle)
        return float(starts[min(positions)]), float(starts[max(positions) + 1])
    # Older results do not name the segments: where the AGV is at the window's ends.
    w0, w1 = conflict.windows[vehicle.id]
    t, s = curve
    return float(np.interp(w0, t, s)), float(np.interp(w1, t, s))


# --- traces ----------------------------------------------------------------------------------


def plot_trace_frame(roadmap: Roadmap, frame: Mapping[str, Any], delta: float) -> Figure:
    """Draw one line of a simulation trace: the roadmap, and each AGV as a disc of diameter delta.

    ``frame`` is ``{"t": t [s], "positions": {id: [x, y] [m]}}``.

    Raises
    ------
    ValueError
        When the frame is not of that form.
    """
    t, positions = _frame(frame)
    scene = _TraceScene(roadmap, list(positions), delta)
    scene.show(t, positions)
    return _settled(scene.fig)


def animate_trace(
    roadmap: Roadmap,
    frames: Sequence[Mapping[str, Any]],
    delta: float,
    path: Path,
    fps: int = 10,
    max_frames: int = 300,
) -> Path:
    """Write a simulation trace as an animated GIF, at most ``max_frames`` evenly chosen frames.

    Raises
    ------
    ValueError
        When ``path`` does not end in ``.gif``, there are no frames, or a frame is malformed.
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"{path}: an animation is written as a .gif file, not {path.suffix!r}")
    if not frames:
        raise ValueError("the trace has no frames")
    if fps < 1 or max_frames < 1:
        raise ValueError(f"fps and max_frames must be at least 1, not {fps} and {max_frames}")
    chosen = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round())
    parsed = [_frame(frames[int(k)]) for k in chosen]
    ids = list(dict.fromkeys(vid for _, positions in parsed for vid in positions))
    scene = _TraceScene(roadmap, ids, delta)
    scene.show(*parsed[0])
    # One layout for all frames, so that they do not shift as the title changes.
    _settled(scene.fig)
    writer = PillowWriter(fps=fps)
    with tempfile.TemporaryDirectory() as tmp:
        movie = Path(tmp) / "trace.gif"
        with writer.saving(scene.fig, str(movie), dpi=scene.fig.dpi):
            for t, positions in parsed:
                scene.show(t, positions)
                writer.grab_frame()
        write_atomic(path, movie.read_bytes())
    return path


class _TraceScene:
    """The roadmap drawn once, and discs and labels moved from frame to frame."""

    def __init__(self, roadmap: Roadmap, ids: list[str], delta: float) -> None:
        lines = [seg.points for seg in roadmap.segments.values()]
        self.fig, self.ax = _map_figure(lines, extra_width=2.0)
        self.fig.set_dpi(100)
        self.ax.add_collection(
            LineCollection(lines, colors=LIGHT_GREY, linewidths=_line_width(len(lines)), zorder=1)
        )
        self.colours = {vid: AGV_COLOURS[i % len(AGV_COLOURS)] for i, vid in enumerate(ids)}
        self.discs = EllipseCollection(
            widths=delta,
            heights=delta,
            angles=0.0,
            units="xy",
            offsets=np.zeros((0, 2)),
            offset_transform=self.ax.transData,
            edgecolors="black",
            linewidths=0.5,
            zorder=3,
        )
        self.ax.add_collection(self.discs)
        self.labels = {
            vid: self.ax.text(
                0, 0, _label(vid), fontsize=7, ha="left", va="bottom", zorder=4, visible=False
            )
            for vid in ids
        }
        self.delta = delta
        _map_axes(self.ax)
        self.fig.legend(
            handles=[
                Line2D([], [], color=LIGHT_GREY, label="roadmap"),
                Line2D(
                    [],
                    [],
                    marker="o",
                    linestyle="",
                    color="tab:blue",
                    markeredgecolor="black",
                    label=f"AGV, a disc of diameter δ = {delta:g} m",
                ),
            ],
            loc="outside right upper",
            fontsize=8,
        )

    def show(self, t: float, positions: Mapping[str, np.ndarray]) -> None:
        ids = [vid for vid in positions if vid in self.labels]
        xy = np.array([positions[vid] for vid in ids], dtype=float).reshape(-1, 2)
        self.discs.set_offsets(xy)
        self.discs.set_facecolor([self.colours[vid] for vid in ids])
        for vid, label in self.labels.items():
            label.set_visible(vid in positions)
            if vid in positions:
                x, y = positions[vid]
                label.set_position((x + self.delta / 2, y + self.delta / 2))
        self.ax.set_title(f"t = {t:.2f} s, {len(ids)} AGVs")


def _frame(frame: Mapping[str, Any]) -> tuple[float, dict[str, np.ndarray]]:
    try:
        t = float(frame["t"])
        positions = {
            str(vid): np.asarray(xy, dtype=float).reshape(2)
            for vid, xy in frame["positions"].items()
        }
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        shown = json.dumps(frame, default=str)[:80]
        raise ValueError(
            f'a trace frame must be {{"t": seconds, "positions": {{id: [x, y]}}}}, not {shown} ({exc})'
        ) from exc
    return t, positions


# --- files -----------------------------------------------------------------------------------


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure as PNG or SVG, by the suffix of ``path``, atomically.

    The same figure gives the same bytes: SVG is written without a date and with a fixed
    hash salt for its element ids.

    Raises
    ------
    ValueError
        When the suffix is neither ``.png`` nor ``.svg``.
    agvcoord.errors.AgvcoordError
        When the file cannot be written.
    """
    path = Path(path)
    fmt = _SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(
            f"{path}: cannot tell the picture format from {path.suffix or 'no suffix'!r}; "
            "name the file .png or .svg"
        )
    buffer = io.BytesIO()
    metadata = {"Date": None} if fmt == "svg" else None
    with matplotlib.rc_context({"svg.hashsalt": "agvcoord"}), _missing_glyphs_unsaid():
        fig.savefig(buffer, format=fmt, metadata=metadata)
    write_atomic(path, buffer.getvalue())
    return path


# --- helpers ---------------------------------------------------------------------------------


def _figure(size: tuple[float, float], dpi: float) -> Figure:
    """A figure outside pyplot, with its own Agg canvas."""
    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


@contextlib.contextmanager
def _missing_glyphs_unsaid() -> Iterator[None]:
    """Silence matplotlib's "Glyph N missing from font(s)" warnings meanwhile.

    An id in a script the bundled font lacks (Japanese, Fraktur) is drawn as boxes; the
    warning, one per character and draw, told the person on stderr nothing they could act on.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", r"Glyph \d+ .*missing from font", UserWarning)
        yield


def _settled(fig: Figure) -> Figure:
    """Lay the figure out once and keep that layout.

    Constrained layout starts from the positions of the last draw and, with equal-aspect
    axes, does not settle: left on, every save would move the axes a little, and the same
    figure would not give the same SVG twice.
    """
    with _missing_glyphs_unsaid():
        fig.draw_without_rendering()
    fig.set_layout_engine("none")
    return fig


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _window(conflict: Conflict, vehicle: str, end: float) -> tuple[float, float]:
    """The AGV's window in the conflict [s], clipped to the schedule's ``[0, end]``: a
    result's windows are not verified, and one of 1e30 s took matplotlib half a minute (1e308:
    overflow warnings) to lay out."""
    w0, w1 = conflict.windows[vehicle]
    return min(max(w0, 0.0), end), min(max(w1, 0.0), end)


def _choices(names: Sequence[str], limit: int = 8) -> str:
    shown = ", ".join(repr(n) for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


#: Characters of an id that a picture shows; a longer one is cut. matplotlib lays out every
#: character, and a 100,000-character AGV id took minutes to draw.
MAX_LABEL = 40


def _label(text: str) -> str:
    """An id as a picture shows it: cut to :data:`MAX_LABEL` characters, and its dollar signs
    escaped, so that matplotlib never reads part of an id as mathtext (``a$b$`` or ``\\b``
    made the label unparsable)."""
    if len(text) > MAX_LABEL:
        text = text[: MAX_LABEL - 1] + "…"
    return text.replace("$", r"\$")


def _legend(fig: Figure, handles: list[Any], labels: Mapping[int, str], **kwargs: Any) -> None:
    """A figure legend whose tuple entries (several swatches in one) are labelled from ``labels``."""
    texts = [labels.get(i) or h.get_label() for i, h in enumerate(handles)]
    fig.legend(handles, texts, handler_map={tuple: HandlerTuple(ndivide=None)}, **kwargs)
