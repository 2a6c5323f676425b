"""Pictures of a simulation trace: one frame, or an animated GIF of many."""

from __future__ import annotations

import json
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from agvcoord.draw.figure import (
    AGV_COLOURS,
    LIGHT_GREY,
    label,
    line_width,
    map_axes,
    map_figure,
    settled,
)
from agvcoord.io.disk import write_atomic
from agvcoord.model.roadmap import Roadmap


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
    return settled(scene.fig)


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
    settled(scene.fig)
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
        self.fig, self.ax = map_figure(lines, extra_width=2.0)
        self.fig.set_dpi(100)
        self.ax.add_collection(
            LineCollection(lines, colors=LIGHT_GREY, linewidths=line_width(len(lines)), zorder=1)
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
                0, 0, label(vid), fontsize=7, ha="left", va="bottom", zorder=4, visible=False
            )
            for vid in ids
        }
        self.delta = delta
        map_axes(self.ax)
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
        for vid, text in self.labels.items():
            text.set_visible(vid in positions)
            if vid in positions:
                x, y = positions[vid]
                text.set_position((x + self.delta / 2, y + self.delta / 2))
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
