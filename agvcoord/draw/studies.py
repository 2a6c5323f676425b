"""The studies' figures: the paper's Figs. 7, 11 and 12 (intersections) and 10 (warehouse).

Each function takes the rows or the summary of :mod:`agvcoord.sim.study` and returns a
:class:`matplotlib.figure.Figure` on its own Agg canvas, as every picture of
:mod:`agvcoord.draw`; :func:`agvcoord.draw.figure.save_figure` writes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import matplotlib
from matplotlib.figure import Figure

from agvcoord.draw.figure import new_figure

if TYPE_CHECKING:
    from agvcoord.sim.study import StudyRow

#: The colour of each strategy of the studies, in the order they are drawn.
STRATEGY_COLOURS = {"optimized": "tab:blue", "negotiated": "tab:orange"}
#: Resolution of the studies' figures [dots per inch].
STUDY_DPI = 110
#: Resolution the studies' figures are laid out at [dots per inch]: the studies' figures have
#: always been laid out at matplotlib's default and drawn at :data:`STUDY_DPI`, and the
#: layout's rounding depends on it.
LAYOUT_DPI = 100


def plot_clearing_time(summary: Sequence[dict[str, Any]], names: Sequence[str]) -> Figure:
    """Clearing time [s] against the number of AGVs, mean and standard deviation of the runs
    both strategies solved, one panel per intersection of ``names`` (cf. paper Fig. 7)."""
    fig = _study_figure((4.2 * max(1, len(names)), 3.8))
    axes = fig.subplots(1, max(1, len(names)), squeeze=False)
    for ax, name in zip(axes[0], names, strict=False):
        entries = [e for e in summary if e["intersection"] == name and e["both_solved"]]
        for s, colour in STRATEGY_COLOURS.items():
            xs = [e["n_agvs"] for e in entries]
            ys = [e[f"{s}_clearing_mean"] for e in entries]
            es = [e[f"{s}_clearing_std"] for e in entries]
            ax.errorbar(xs, ys, yerr=es, marker="o", capsize=3, label=s, color=colour)
        ax.set_title(name)
        ax.set_xlabel("number of AGVs")
        ax.set_ylabel("clearing time [s]")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle("Clearing time against the number of AGVs (cf. paper Fig. 7)")
    return _laid_out(fig)


def plot_waiting_time(rows: Sequence[StudyRow], names: Sequence[str]) -> Figure:
    """The negotiated strategy's average and worst waiting time per AGV [s] against its
    clearing time [s], a colour per intersection of ``names`` (cf. paper Fig. 11)."""
    fig = _study_figure((6.4, 4.8))
    ax = fig.subplots()
    palette = matplotlib.colormaps["tab10"]
    for k, name in enumerate(names):
        pts = [
            (float(r.clearing_time or 0.0), float(r.avg_wait or 0.0), float(r.worst_wait or 0.0))
            for r in rows
            if r.intersection == name and r.strategy == "negotiated" and r.status != "infeasible"
        ]
        if pts:
            colour = palette(k)
            ax.scatter(
                [p[0] for p in pts],
                [p[1] for p in pts],
                s=14,
                color=colour,
                label=f"{name}: average",
            )
            ax.scatter(
                [p[0] for p in pts],
                [p[2] for p in pts],
                s=16,
                marker="x",
                color=colour,
                label=f"{name}: worst",
            )
    ax.set_xlabel("clearing time of the negotiated strategy [s]")
    ax.set_ylabel("waiting time per AGV [s]")
    ax.set_title("Negotiated strategy: waiting against clearing time (cf. Fig. 11)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _laid_out(fig)


def plot_calculation_time(summary: Sequence[dict[str, Any]], names: Sequence[str]) -> Figure:
    """The optimized strategy's mean calculation time [ms] against the number of AGVs, on a
    log scale, a line per intersection of ``names`` (cf. paper Fig. 12)."""
    fig = _study_figure((6.4, 4.8))
    ax = fig.subplots()
    for name in names:
        entries = [e for e in summary if e["intersection"] == name]
        ax.plot(
            [e["n_agvs"] for e in entries],
            [1e3 * e["optimized_calc_mean"] for e in entries],
            marker="o",
            label=name,
        )
    ax.set_yscale("log")
    ax.set_xlabel("number of AGVs")
    ax.set_ylabel("calculation time of the optimized strategy [ms]")
    ax.set_title("Optimized strategy: calculation time (cf. Fig. 12)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return _laid_out(fig)


def plot_total_time(summary: Sequence[dict[str, Any]]) -> Figure:
    """Total time [s] of the whole-warehouse study against the number of AGVs, mean and
    standard deviation of the runs both strategies finished, one panel per series (cf. paper
    Fig. 10)."""
    names = list(dict.fromkeys(e["series"] for e in summary)) or [""]
    fig = _study_figure((6.0 * len(names), 4.8))
    axes = fig.subplots(1, len(names), squeeze=False, sharey=False)
    for ax, name in zip(axes[0], names, strict=True):
        entries = [e for e in summary if e["series"] == name and e["both_finished"]]
        for s, colour in STRATEGY_COLOURS.items():
            ax.errorbar(
                [e["n_agvs"] for e in entries],
                [e[f"{s}_total_mean"] for e in entries],
                yerr=[e[f"{s}_total_std"] for e in entries],
                marker="o",
                capsize=3,
                label=s,
                color=colour,
            )
        ax.set_xlabel("number of AGVs")
        ax.set_ylabel("total time to finish every task [s]")
        ax.set_title(f"random tasks: {name}" if name else "")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle("Whole warehouse: total time, runs both strategies finished (cf. paper Fig. 10)")
    return _laid_out(fig)


def _study_figure(size: tuple[float, float]) -> Figure:
    """A figure of a study, laid out once by :func:`_laid_out` rather than by constraints."""
    return new_figure(size, dpi=STUDY_DPI, layout=None)


def _laid_out(fig: Figure) -> Figure:
    """Lay the figure out tightly, at :data:`LAYOUT_DPI`."""
    fig.set_dpi(LAYOUT_DPI)
    fig.tight_layout()
    fig.set_dpi(STUDY_DPI)
    return fig
