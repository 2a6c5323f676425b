"""The roadmap picture (paper Figs. 1 and 2): sectors in colours, their centres as red dots,
intersection areas shaded, and optionally one segment's collision set."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch
from matplotlib.path import Path as MplPath

from agvcoord.draw.figure import (
    GREY,
    RASTER_LIMIT,
    SECTOR_COLOURS,
    count,
    figure_legend,
    label,
    line_width,
    map_axes,
    map_figure,
    settled,
)
from agvcoord.errors import listing
from agvcoord.geometry.precompute import Precomputed
from agvcoord.model.roadmap import Roadmap, Segment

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
#: Up to this many segments the areas are shaded as their colliding parts (computed for the
#: picture when a cache, which keeps none, is drawn); beyond, as whole segments, which at that
#: scale look the same and cost seconds less.
PARTS_LIMIT = 20000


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
            f"unknown segment {segment!r}; the roadmap has {listing(ids, 8)} ({len(ids)} segments)"
        )
    segments = list(roadmap.segments.values())
    n = len(segments)
    lines = [seg.points for seg in segments]
    mids, tangents = _midpoints(segments)
    lw = line_width(n)
    index = roadmap.segment_index()

    fig, ax = map_figure(lines, extra_width=3.0)
    handles: list[Any] = []
    handle_labels: dict[int, str] = {}

    # Intersection areas, below everything else: the colliding parts of their segments where
    # they are known, else the whole segments.
    for shapes in _area_shapes(roadmap, pre, lines):
        _draw_area(ax, shapes, roadmap.delta, lw)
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
                    label=f"sector {label(sector.id)}",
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
            Line2D([], [], color="black", linewidth=2, label=f"segment {label(segment)}")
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
                label(segment),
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
                label=f"CSS of {label(segment)} ({count(len(css), 'segment')})",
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
                label(sid),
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
        f"Roadmap {label(name)}: {count(n, 'segment')}, {count(len(pre.sectors), 'sector')}, "
        f"{count(len(pre.areas), 'intersection area')}"
    )
    if segment is not None:
        title += f"\ncollision set of {label(segment)}"
    ax.set_title(title)
    map_axes(ax)
    figure_legend(fig, handles, handle_labels, loc="outside right upper", fontsize=8)
    return settled(fig)


def _area_shapes(
    roadmap: Roadmap, pre: Precomputed, lines: list[np.ndarray]
) -> list[list[np.ndarray]]:
    """Per intersection area the polylines to shade: its parts, or its whole segments."""
    if pre.parts is None or len(pre.parts.segment) == 0:
        return [[lines[i] for i in area] for area in pre.areas]
    from agvcoord.geometry.parts import part_lines

    parts = pre.parts
    area_of = {m: a for a, members in enumerate(pre.areas) for m in members}
    shapes: list[list[np.ndarray]] = [[] for _ in pre.areas]
    drawn = part_lines(roadmap, parts.segment, parts.lo, parts.hi)
    for k, line in enumerate(drawn):
        shapes[area_of[int(parts.segment[k])]].append(np.asarray(line.coords))
    return shapes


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
