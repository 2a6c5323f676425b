"""The coordination space of two AGVs (paper Fig. 4): their collision regions and disjoint
time windows (eq. 14)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from agvcoord.draw.figure import label, new_figure, settled
from agvcoord.draw.schedule import clipped_window, vehicle_schedules
from agvcoord.errors import AgvcoordError, shorten
from agvcoord.model.result import Conflict, Result, VehicleSchedule
from agvcoord.model.roadmap import Roadmap
from agvcoord.model.snapshot import Snapshot, Vehicle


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
    schedules = vehicle_schedules(snapshot, result)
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

    fig = new_figure((10.0, 6.5), dpi=120)
    ax = fig.add_subplot()
    s_top = max(float(curve[1].max()) for curve in curves.values())
    t_end = max(float(curve[0].max()) for curve in curves.values())
    floor = -0.06 * s_top  # the time windows are drawn on a strip below s = 0

    handles: list[Any] = []
    for name in (a, b):
        t, s = curves[name]
        (line,) = ax.plot(t, s, color=colours[name], linewidth=2.0, label=f"s(t) of {label(name)}")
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
                label=f"collision region of {label(name)}" if k == 0 else None,
            )
            w0, w1 = clipped_window(c, name, t_end)
            ax.axvspan(w0, w1, color=colours[name], alpha=0.1, linewidth=0, zorder=0)
            ax.plot(
                [w0, w1],
                [floor / 2, floor / 2],
                color=colours[name],
                linewidth=6,
                solid_capstyle="butt",
                zorder=3,
                label=f"time window Ω of {label(name)}" if k == 0 else None,
            )
            ax.text(
                w0,
                hi,
                f" {label(c.zone or 'zone')}: {label(name)}",
                fontsize=7,
                va="bottom",
                color=colours[name],
            )
            if k == 0:
                handles.append(band)
        gap = clipped_window(c, second, t_end)[0] - clipped_window(c, c.first, t_end)[1]
        # a geometry conflict's windows may overlap: the two are at different ends of it
        said = f", gap {gap:.2f} s" if not c.intervals else ""
        ax.annotate(
            f"{label(c.zone or 'zone')}: {label(c.first)} first{said}",
            xy=(
                (clipped_window(c, c.first, t_end)[1] + clipped_window(c, second, t_end)[0]) / 2,
                floor / 2,
            ),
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
                label=f"time window Ω of {label(name)}",
            )
            for name in (a, b)
        ]
        kept = "paths apart" if any(c.intervals for c in shared) else "windows disjoint"
        title = (
            f"Coordination space of {label(a)} and {label(b)}: {len(shared)} shared zone"
            f"{'s' if len(shared) > 1 else ''}, {kept}"
        )
    else:
        title = f"Coordination space of {label(a)} and {label(b)}: no shared conflict zone"
    ax.axhline(0.0, color="0.5", linewidth=0.6)
    ax.set_xlim(0.0, t_end * 1.03)
    ax.set_ylim(floor, s_top * 1.08)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("path abscissa $s$ [m]")
    ax.set_title(title)
    ax.grid(color="0.93")
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    return settled(fig)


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
