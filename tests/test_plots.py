"""agvcoord.draw: every picture renders to PNG and SVG, SVG is reproducible, bad ids raise."""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, SAMPLES
from matplotlib.collections import LineCollection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from agvcoord.draw import (
    animate_trace,
    plot_coordination,
    plot_roadmap,
    plot_schedule,
    plot_trace_frame,
    save_figure,
)
from agvcoord.io.files import Job, load_or_compute, read_roadmap
from agvcoord.model.result import Result
from agvcoord.model.tasks import Task, Tasks
from agvcoord.sim.simulation import simulate_warehouse
from agvcoord.solve.coordination import SolveOptions, solve_snapshot

WAREHOUSE = SAMPLES / "warehouse" / "roadmap.yaml"

#: A trace of two AGVs crossing the 4-way sample, written by hand.
HAND_TRACE = [
    {"t": 0.0, "positions": {"east": [-10.0, -1.5], "north": [1.5, -10.0]}},
    {"t": 1.0, "positions": {"east": [-8.5, -1.5], "north": [1.5, -8.5]}},
    {"t": 2.0, "positions": {"east": [-7.0, -1.5], "north": [1.5, -7.0]}},
]


def png_size(data: bytes) -> tuple[int, int]:
    """Width and height [px] from a PNG's IHDR chunk, after checking the signature."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def legend_texts(fig: Figure) -> list[str]:
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
    return [t.get_text() for legend in legends for t in legend.get_texts()]


def check_renders(fig: Figure, tmp_path: Path, name: str) -> None:
    """PNG of a plausible size, and SVG whose bytes are the same when written twice."""
    png = save_figure(fig, tmp_path / f"{name}.png")
    width, height = png_size(png.read_bytes())
    assert width > 300 and height > 300
    first = save_figure(fig, tmp_path / f"{name}.svg").read_bytes()
    second = save_figure(fig, tmp_path / f"{name}-again.svg").read_bytes()
    assert first.startswith(b"<?xml") and b"<svg" in first[:1000]
    assert first == second
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        assert ax.get_title() or fig.get_suptitle()
        assert "[" in ax.get_xlabel() and ("[" in ax.get_ylabel() or ax.get_ylabel() == "AGV")
    assert fig.legends or all(ax.get_legend() for ax in fig.axes if ax.get_label() != "<colorbar>")
    assert not list(tmp_path.glob(".*.tmp")), "a temporary file was left behind"


@pytest.fixture(scope="module")
def solved() -> dict[str, tuple[Job, Result]]:
    from agvcoord.io.files import read_job

    # Snapshots where full speed is not safe, so the results have conflicts to draw (at
    # two-crossing and four-cyclic the answer is free flow, without any).
    out = {}
    for name in ("close-crossing", "four-cyclic-close"):
        job = read_job(SAMPLES / "crossing-4way" / f"{name}.json")
        out[name] = (job, solve_snapshot(job.snapshot, job.pre.css))
    return out


@pytest.fixture(scope="module")
def warehouse():
    roadmap = read_roadmap(WAREHOUSE)
    return roadmap, load_or_compute(roadmap, WAREHOUSE).pre


def test_roadmap_plot_with_sectors_and_areas(warehouse, tmp_path):
    roadmap, pre = warehouse
    fig = plot_roadmap(roadmap, pre)
    check_renders(fig, tmp_path, "roadmap")
    ax = fig.axes[0]
    legend = legend_texts(fig)
    assert "intersection area" in legend and "sector centre" in legend
    assert any(text.startswith("sectors (9") for text in legend)
    # 312 segments: past the label limit, so no labels unless asked for.
    assert not ax.texts
    labelled = plot_roadmap(roadmap, pre, labels=True).axes[0]
    assert len(labelled.texts) == len(roadmap.segments)
    # On a map past the label limit the highlighted segment is ringed and named.
    segment = pre.segment_ids[pre.areas[0][0]]
    ringed = plot_roadmap(roadmap, pre, segment=segment)
    assert [t.get_text() for t in ringed.axes[0].texts] == [segment]
    check_renders(ringed, tmp_path, "ringed")


def test_roadmap_plot_refuses_a_foreign_precomputation(warehouse, solved):
    job, _ = solved["close-crossing"]
    with pytest.raises(ValueError, match="does not belong to this roadmap"):
        plot_roadmap(warehouse[0], job.pre)


def test_roadmap_plot_highlights_a_collision_set(solved, tmp_path):
    job, _ = solved["close-crossing"]
    roadmap, pre = job.snapshot.roadmap, job.pre
    fig = plot_roadmap(roadmap, pre, segment="e3")
    check_renders(fig, tmp_path, "css")
    legend = legend_texts(fig)
    css = pre.css["e3"] - {"e3"}
    assert f"CSS of e3 ({len(css)} segments)" in legend and "segment e3" in legend
    red = [
        c
        for c in fig.axes[0].collections
        if isinstance(c, LineCollection) and to_hex(c.get_colors()[0]) == "#ff0000"
    ]
    assert len(red) == 1 and len(red[0].get_segments()) == len(css)
    # A small map is labelled by default, and labels=False turns that off.
    assert {t.get_text() for t in fig.axes[0].texts} >= set(roadmap.segments)
    assert not plot_roadmap(roadmap, pre, labels=False).axes[0].texts
    with pytest.raises(ValueError, match=r"unknown segment 'nowhere'.*'e1'"):
        plot_roadmap(roadmap, pre, segment="nowhere")


@pytest.mark.parametrize("name", ["close-crossing", "four-cyclic-close"])
def test_schedule_plot(solved, name, tmp_path):
    job, result = solved[name]
    fig = plot_schedule(job.snapshot, result)
    check_renders(fig, tmp_path, name)
    assert result.status in fig.get_suptitle() and "AGV-Time" in fig.get_suptitle()
    colorbars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(colorbars) == 1 and colorbars[0].get_ylabel() == "speed [m/s]"
    chart = fig.axes[1]
    zones = {t.get_text() for t in chart.texts}
    for c in result.conflicts:
        assert {f"{c.zone} 1st", f"{c.zone} 2nd"} <= zones


def test_the_same_input_gives_the_same_svg(solved, tmp_path):
    job, result = solved["four-cyclic-close"]
    first = save_figure(plot_schedule(job.snapshot, result), tmp_path / "a.svg").read_bytes()
    second = save_figure(plot_schedule(job.snapshot, result), tmp_path / "b.svg").read_bytes()
    assert first == second


def test_schedule_plot_with_waits_and_without_a_schedule(solved, tmp_path):
    job, _ = solved["four-cyclic-close"]
    negotiated = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method="negotiated"))
    assert any(s.wait > 0 for v in negotiated.vehicles for s in v.segments)
    check_renders(plot_schedule(job.snapshot, negotiated), tmp_path, "waits")
    infeasible = Result(
        status="infeasible",
        agv_time=None,
        clearing_time=None,
        vehicles=[],
        conflicts=[],
        reason="a made-up reason",
    )
    fig = plot_schedule(job.snapshot, infeasible)
    assert "infeasible" in fig.get_suptitle()
    assert any("a made-up reason" in t.get_text() for t in fig.axes[1].texts)
    check_renders(fig, tmp_path, "infeasible")


def test_coordination_plot_shows_the_conflict(solved, tmp_path):
    job, result = solved["close-crossing"]
    fig = plot_coordination(job.snapshot, result, "east", "north")
    check_renders(fig, tmp_path, "coordination")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time [s]" and "[m]" in ax.get_ylabel()
    shared = [c for c in result.conflicts if set(c.vehicles) == {"east", "north"}]
    # geometry conflicts keep the paths apart; their windows may overlap (different ends)
    plural = "s" if len(shared) > 1 else ""
    assert f"{len(shared)} shared zone{plural}, paths apart" in ax.get_title()
    assert any("collision region of east" in t for t in legend_texts(fig))
    # The curves start at the offset and end at the path's length.
    east = next(v for v in job.snapshot.vehicles if v.id == "east")
    s_east = ax.get_lines()[0].get_ydata()
    assert s_east[0] == pytest.approx(east.offset)
    assert s_east[-1] == pytest.approx(east.offset + east.d.sum())


def test_coordination_plot_of_agvs_without_a_shared_zone(solved, tmp_path):
    job, result = solved["four-cyclic-close"]
    assert not [c for c in result.conflicts if set(c.vehicles) == {"east", "west"}]
    fig = plot_coordination(job.snapshot, result, "east", "west")
    assert "no shared conflict zone" in fig.axes[0].get_title()
    check_renders(fig, tmp_path, "no-zone")


def test_coordination_plot_refuses_unknown_agvs(solved):
    job, result = solved["four-cyclic-close"]
    with pytest.raises(ValueError, match=r"unknown AGV 'ghost'.*'east', 'north', 'west', 'south'"):
        plot_coordination(job.snapshot, result, "east", "ghost")
    with pytest.raises(ValueError, match="two different AGVs"):
        plot_coordination(job.snapshot, result, "east", "east")


def test_trace_frame_and_animation_by_hand(solved, tmp_path):
    job, _ = solved["close-crossing"]
    roadmap = job.snapshot.roadmap
    fig = plot_trace_frame(roadmap, HAND_TRACE[1], roadmap.delta)
    check_renders(fig, tmp_path, "frame")
    ax = fig.axes[0]
    assert ax.get_title().startswith("t = 1.00 s")
    assert {t.get_text() for t in ax.texts if t.get_visible()} == {"east", "north"}
    gif = animate_trace(roadmap, HAND_TRACE, roadmap.delta, tmp_path / "trace.gif", fps=5)
    assert gif.read_bytes()[:4] == b"GIF8"
    with pytest.raises(ValueError, match=r"\.gif"):
        animate_trace(roadmap, HAND_TRACE, roadmap.delta, tmp_path / "trace.mp4")
    with pytest.raises(ValueError, match="trace frame"):
        plot_trace_frame(roadmap, {"t": 0.0}, roadmap.delta)


def test_animation_of_a_simulated_trace(warehouse, tmp_path):
    roadmap, pre = warehouse
    tasks = Tasks(
        {"a": "J21J22N5", "b": "J32J22N3"},
        (
            Task("t1", "J21J22N7", "J22J23N4", 0.0, "a"),
            Task("t2", "J32J22N5", "J22J12N4", 0.0, "b"),
        ),
    )
    handle = io.StringIO()
    simulate_warehouse(roadmap, pre, tasks, trace=handle, step=0.5)
    frames = [json.loads(line) for line in handle.getvalue().splitlines()]
    assert len(frames) > 8
    gif = animate_trace(roadmap, frames, roadmap.delta, tmp_path / "sim.gif", max_frames=8)
    data = gif.read_bytes()
    assert data[:4] == b"GIF8"
    # Subsampled to at most max_frames: a GIF frame starts with an image descriptor.
    from PIL import Image

    with Image.open(gif) as image:
        assert 2 <= image.n_frames <= 8


def test_save_figure_refuses_other_formats(tmp_path):
    fig = Figure()
    fig.add_subplot().plot([0, 1])
    with pytest.raises(ValueError, match=r"\.png or \.svg"):
        save_figure(fig, tmp_path / "picture.jpg")
    assert not list(tmp_path.iterdir())


#: Draws every study figure, saves one, and says whether pyplot was loaded and the backend.
NO_PYPLOT = """
import sys
from pathlib import Path
import matplotlib
from agvcoord.draw import plot_calculation_time, plot_clearing_time, plot_total_time
from agvcoord.draw import plot_waiting_time, save_figure
from agvcoord.sim.study import StudyRow, summarize
rows = [
    StudyRow("plain-crossing", 2, r, s, "feasible", 10.0 + r, 20.0, 1.0, 0.5, 0.01)
    for r in range(3)
    for s in ("optimized", "negotiated")
]
summary = summarize(rows)
figures = [
    plot_clearing_time(summary, ["plain-crossing"]),
    plot_waiting_time(rows, ["plain-crossing"]),
    plot_calculation_time(summary, ["plain-crossing"]),
    plot_total_time([]),
]
save_figure(figures[0], Path(sys.argv[1]))
loaded = "matplotlib.pyplot" in sys.modules
print(loaded, matplotlib.get_backend())  # asking for the backend loads pyplot: last
"""


def test_drawing_never_loads_pyplot_nor_changes_the_backend(tmp_path):
    out = tmp_path / "fig7.png"
    # The studies' figures called matplotlib.use("Agg"), which switched a user's backend.
    proc = subprocess.run(
        [sys.executable, "-c", NO_PYPLOT, str(out)],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "MPLBACKEND": "svg"},
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "svg"]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_module_uses_pyplot_or_sets_the_backend():
    # Figures are made on their own Agg canvas (agvcoord.draw.figure); naming the state
    # machine anywhere, even in a comment, is how a second figure system creeps back in.
    offenders = [
        str(path.relative_to(ROOT))
        for path in ROOT.glob("agvcoord/**/*.py")
        if "pyplot" in (text := path.read_text(encoding="utf-8")) or "matplotlib.use(" in text
    ]
    assert offenders == []


def test_study_figures_are_of_the_study_resolution(tmp_path):
    from agvcoord.draw.studies import STUDY_DPI, plot_calculation_time, plot_waiting_time
    from agvcoord.sim.study import StudyRow, summarize

    rows = [
        StudyRow(name, n, r, s, "feasible", 10.0 + r + n, 30.0, 2.0, 1.0, 0.01)
        for name in ("plain-crossing", "t-junction")
        for n in (2, 4)
        for r in range(2)
        for s in ("optimized", "negotiated")
    ]
    summary = summarize(rows)
    names = ["plain-crossing", "t-junction"]
    for name, fig in (
        ("fig11", plot_waiting_time(rows, names)),
        ("fig12", plot_calculation_time(summary, names)),
    ):
        width, height = png_size(save_figure(fig, tmp_path / f"{name}.png").read_bytes())
        assert (width, height) == (round(6.4 * STUDY_DPI), round(4.8 * STUDY_DPI))
        (ax,) = fig.axes
        assert ax.get_title() and ax.get_legend()
        assert {t.get_text() for t in ax.get_legend().get_texts()} >= set(
            [f"{n}: average" for n in names] if name == "fig11" else names
        )
