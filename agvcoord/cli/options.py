"""The choices and options several commands share, as ``Annotated`` types.

The choices are the library's own name tuples (of methods, objectives, zone models,
strategies, formats), so that a name added there is a choice here; those tuples import
without numpy, and so does this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, TypeAlias

import typer

from agvcoord.io.formats import LAYOUT_FORMATS, VDA5050_VERSIONS
from agvcoord.sim import SIMULATION_ZONE_MODEL, STRATEGIES
from agvcoord.solve.options import (
    DEFAULT_QP_SOLVER,
    DEFAULT_ZONE_MODEL,
    MAX_MARGIN,
    METHODS,
    OBJECTIVES,
    ZONE_MODELS,
)


def choices(name: str, values: Sequence[str]) -> type[Enum]:
    """An enumeration of ``values`` for typer (member names and values are the names)."""
    return Enum(name, [(value, value) for value in values], type=str)  # type: ignore[return-value]


if TYPE_CHECKING:  # to mypy a choice is an Enum; its members are known at run time only
    Method: TypeAlias = Enum
    Objective: TypeAlias = Enum
    ZoneModel: TypeAlias = Enum
    Strategy: TypeAlias = Enum
    LayoutFormat: TypeAlias = Enum
    VdaVersion: TypeAlias = Enum
else:
    Method = choices("Method", METHODS)
    Objective = choices("Objective", OBJECTIVES)
    ZoneModel = choices("ZoneModel", ZONE_MODELS)
    Strategy = choices("Strategy", STRATEGIES)
    LayoutFormat = choices("LayoutFormat", LAYOUT_FORMATS)
    VdaVersion = choices("VdaVersion", VDA5050_VERSIONS)

# The defaults, the library's: the first name of each tuple but for the zone models.
DEFAULT_METHOD = Method(METHODS[0])
DEFAULT_OBJECTIVE = Objective(OBJECTIVES[0])
DEFAULT_ZONES = ZoneModel(DEFAULT_ZONE_MODEL)
SIMULATION_ZONES = ZoneModel(SIMULATION_ZONE_MODEL)
DEFAULT_STRATEGY = Strategy(STRATEGIES[0])
DEFAULT_VDA_VERSION = VdaVersion(VDA5050_VERSIONS[0])

QuietOpt = Annotated[
    bool, typer.Option("--quiet", "-q", help="Print nothing on stderr but errors.")
]
MethodOpt = Annotated[
    Method,
    typer.Option(
        help="Order search: exact (our branch and bound; proves the optimum), milp (the same "
        "as a MILP solved by HiGHS), heuristic (fast local improvement), paper (the paper's "
        "non-convex program by SLSQP), auto (exact, else the better of exact's and the "
        "heuristic's best), negotiated (the strategy the paper compares with: full speed, "
        "stops at zone entrances by optimised priorities).",
    ),
]
ObjectiveOpt = Annotated[
    Objective,
    typer.Option(help="agv-time (sum of completion times) or clearing-time (the last one)."),
]
AllowWaitOpt = Annotated[
    bool,
    typer.Option(
        "--allow-wait",
        help="Let AGVs stand still at the start of segments (with --zones geometry any "
        "segment; with pair or segment only outside every conflict zone). Of the optimal "
        "schedules the one with the least total waiting is chosen: an AGV only stops where "
        "slowing down cannot lose the same time.",
    ),
]
ZonesOpt = Annotated[
    ZoneModel,
    typer.Option(
        help="geometry (the default): the colliding parts of two paths in arc length, from the "
        "exact polylines, so conflicts start and end inside segments and a follower keeps delta "
        "behind its leader; pair: one window of whole segments per conflict zone of two AGVs "
        "(the paper's); segment: one per pair of colliding segments.",
    ),
]
TimeMarginOpt = Annotated[
    float,
    typer.Option(
        "--time-margin",
        min=0.0,
        max=MAX_MARGIN,
        help="Least time between two AGVs' windows in a zone \\[s].",
    ),
]
TimeLimitOpt = Annotated[
    float,
    typer.Option(
        "--time-limit",
        min=0.001,
        help="Wall-clock limit in seconds of the whole solve of a snapshot: conflict zones, order "
        "search (auto splits it between its searches), smoothing, verification, and the "
        "explanation and diagnosis of an infeasible snapshot; reading the input files is "
        "outside it. Past it: the best verified schedule found (feasible), else infeasible "
        "and not proven; report.time_limit_reached says the limit was hit.",
    ),
]
SeedOpt = Annotated[
    int, typer.Option(help="Seed of the negotiated strategy's random priority restarts.")
]
DiagnoseOpt = Annotated[
    bool,
    typer.Option(
        "--diagnose/--no-diagnose",
        help="On an infeasible snapshot, find an irreducible core and what would fix it.",
    ),
]
QPSolverOpt = Annotated[
    str,
    typer.Option(
        "--qp-solver",
        help="QP solver (a qpsolvers backend) that smooths the schedule among the optimal ones: "
        f"{DEFAULT_QP_SOLVER} by default, or another installed one.",
    ),
]
RoadmapOpt = Annotated[
    Path | None,
    typer.Option("--roadmap", "-r", help="Roadmap file, instead of the snapshot's `roadmap`."),
]
