"""The options of a solve: plain values, importable without numpy (the CLI reads them)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agvcoord.methods import NAMES as METHODS

#: What a solve minimises: the sum of completion times (paper eq. 5) or the latest one.
OBJECTIVES = ("agv-time", "clearing-time")

#: How conflicts are modelled (docs/format.md section 1); the first is the default.
ZONE_MODELS = ("geometry", "pair", "segment")
DEFAULT_ZONE_MODEL = "geometry"

#: Largest time margin [s] (11.6 days). Beyond it, times of a few seconds vanish next to the
#: margin in floating point (the negotiated schedule of a 1e12 s margin failed verification)
#: and the paper's squared windows overflow (1e200 s).
MAX_MARGIN = 1e6

#: The qpsolvers backend of the smoothing program, by default (a dependency of agvcoord).
DEFAULT_QP_SOLVER = "clarabel"


@dataclass(frozen=True)
class SolveOptions:
    """Options of :func:`solve_snapshot` (the same names as ``agvcoord solve``).

    Parameters
    ----------
    method
        ``auto``, ``exact``, ``milp``, ``heuristic``, ``paper`` or ``negotiated`` (see the
        module docstring).
    objective
        ``agv-time`` (sum of completion times, paper eq. 5) or ``clearing-time``.
    margin
        Least time between the windows of two AGVs in a zone [s].
    allow_wait
        Let AGVs stand still at the start of segments: of any segment of their paths with
        ``geometry`` zones, of segments outside every zone with ``pair`` and ``segment``.
        Among the schedules of the optimal objective, the one with the least total waiting
        is chosen, its waits as early on each path as they can be, then the smoothest: an
        AGV only stands still where driving slower cannot lose the same time.
    zone_model
        ``geometry`` (the default: the colliding parts of two paths in arc length, a
        follower ``delta`` behind its leader, docs/format.md section 1), ``pair`` (one window
        of whole segments per zone of a pair, the paper's) or ``segment`` (one window per
        pair of colliding segments). The ``paper`` method always runs on ``pair`` zones when
        given ``geometry``: its program knows windows of whole segments only.
    time_limit
        Wall-clock limit of the whole solve [s]: building the conflict zones, the order
        search (shared between the searches ``auto`` runs), the smoothing of the schedule,
        its verification and the explanation and diagnosis of an infeasible snapshot (see
        :data:`agvcoord.solve.state.SEARCH_SHARE`). Past it the answer is the best verified
        schedule found so far (``feasible``, never ``optimal`` unless proven), or
        ``infeasible`` with ``report.infeasibility_proven`` false (``report.suggestions``: a
        longer limit); ``report.time_limit_reached`` says whether any stage was cut short.
    node_limit
        Largest number of nodes ``exact`` may explore.
    diagnose
        On an infeasible snapshot, look for an irreducible core and fixes (costs extra
        searches, within what is left of ``time_limit``).
    seed
        Seed of the random restarts of the negotiated strategy's priority search.
    free_flow_first
        Answer every AGV at its top speed, ``optimal``, when it passes verification (docs/
        format.md section 1). The simulation turns it off for whole-segment zones: their
        plans keep ``delta``, and free flow that passes at ``delta`` is closer than the
        simulation's guard lets AGVs come (it deadlocked the warehouse sample's fleet).
    qp_solver
        The backend qpsolvers solves the smoothing program with (:mod:`agvcoord.solve.qp`):
        ``clarabel`` (the default) or another one installed, one of
        ``qpsolvers.available_solvers``.
    """

    method: str = "auto"
    objective: str = "agv-time"
    time_margin: float = 0.0
    allow_wait: bool = False
    zone_model: str = DEFAULT_ZONE_MODEL
    time_limit: float = 10.0
    node_limit: int = 200_000
    diagnose: bool = True
    seed: int = 0
    free_flow_first: bool = True
    qp_solver: str = DEFAULT_QP_SOLVER

    def __post_init__(self) -> None:
        for name, value, choices in (
            ("method", self.method, METHODS),
            ("objective", self.objective, OBJECTIVES),
            ("zone_model", self.zone_model, ZONE_MODELS),
        ):
            if value not in choices:
                raise ValueError(f"{name} must be one of {', '.join(choices)}, not {value!r}")
        if not 0 <= self.time_margin <= MAX_MARGIN:
            raise ValueError(
                f"time_margin must be in [0, {MAX_MARGIN:g}] s, not {self.time_margin!r}"
            )
        if not self.time_limit > 0:
            raise ValueError(f"time_limit must be > 0, not {self.time_limit!r}")
        if self.qp_solver != DEFAULT_QP_SOLVER:
            # Only another backend needs the list, which imports numpy and every backend.
            from agvcoord.solve.qp import check_qp_solver

            check_qp_solver(self.qp_solver)

    def summary(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "objective": self.objective,
            "time_margin": self.time_margin,
            "allow_wait": self.allow_wait,
            "zones": self.zone_model,
            "time_limit": self.time_limit,
            "seed": self.seed,
        }
