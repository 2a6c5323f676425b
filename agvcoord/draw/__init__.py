"""Pictures, all on Agg figures of their own, never through matplotlib's state machine.

Every ``plot_*`` function takes the package's objects and returns a
:class:`matplotlib.figure.Figure`; only :func:`save_figure` and :func:`animate_trace` write
files, both through :func:`agvcoord.io.disk.write_atomic`. One module per picture:

- :mod:`~agvcoord.draw.figure`: the Agg figure, layout, saving, colours, labels, limits;
- :mod:`~agvcoord.draw.roadmap`: the roadmap, its sectors and intersection areas, a collision
  set (paper Figs. 1 and 2);
- :mod:`~agvcoord.draw.schedule`: a solved snapshot's paths and time chart;
- :mod:`~agvcoord.draw.coordination`: the coordination space of two AGVs (paper Fig. 4);
- :mod:`~agvcoord.draw.trace`: a simulation trace, one frame or an animated GIF;
- :mod:`~agvcoord.draw.studies`: the studies' figures (paper Figs. 7, 10, 11 and 12).
"""

from agvcoord.draw.coordination import plot_coordination
from agvcoord.draw.figure import save_figure
from agvcoord.draw.roadmap import plot_roadmap
from agvcoord.draw.schedule import plot_schedule
from agvcoord.draw.studies import (
    plot_calculation_time,
    plot_clearing_time,
    plot_total_time,
    plot_waiting_time,
)
from agvcoord.draw.trace import animate_trace, plot_trace_frame

__all__ = [
    "animate_trace",
    "plot_calculation_time",
    "plot_clearing_time",
    "plot_coordination",
    "plot_roadmap",
    "plot_schedule",
    "plot_total_time",
    "plot_trace_frame",
    "plot_waiting_time",
    "save_figure",
]
