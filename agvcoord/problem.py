"""The linear program of one sector for a fixed choice of zone orders (paper eqs. 9-11, 14).

Variables are ``phi = 1/v``, one per (AGV, path segment) (eq. 9), bounded by the inverse speed
bounds (eq. 11). The time AGV ``i`` passes boundary ``b`` of its path is linear in ``phi``:
``T_i(b) = sum_{k<b} d_ik phi_ik``. For a zone where ``f`` goes first and ``s`` second the
paper's disjointness of windows (eq. 14) becomes ``T_f(exit) + margin <= T_s(enter)``.

The objective is the AGV-Time ``sum d phi`` (eq. 5; the paper's eq. 10 prints a minus sign,
a typo that would maximise travel time) or the clearing time, the largest completion time,
through one extra variable ``z`` with ``T_i(M_i) <= z``.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from agvcoord.errors import SolverError
from agvcoord.snapshot import Snapshot
from agvcoord.zones import Zone

OBJECTIVES = ("agv-time", "clearing-time")


@dataclass(frozen=True)
class LinearProgram:
    """``min c x  s.t.  G x <= h,  lb <= x <= ub``; row ``r`` of ``G`` is zone ``row_zone[r]``.

    ``x[:n_phi]`` is ``phi``; vehicle ``i`` owns ``x[offsets[i]:offsets[i + 1]]``. With the
    clearing-time objective ``x[n_phi]`` is ``z``; its rows have ``row_zone == -1``.
    """

    c: np.ndarray
    G: sp.csc_matrix
    h: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    row_zone: np.ndarray
    offsets: np.ndarray
    n_phi: int
    objective: str
    d: np.ndarray


def variable_offsets(snapshot: Snapshot) -> np.ndarray:
    return np.concatenate(([0], np.cumsum([len(v.path) for v in snapshot.vehicles]))).astype(int)


def _time_row(
    snapshot: Snapshot,
    offsets: np.ndarray,
    vehicle: int,
    boundary: int,
    sign: float,
    cols: list[int],
    vals: list[float],
) -> None:
    d = snapshot.vehicles[vehicle].d
    for k in range(boundary):
        cols.append(int(offsets[vehicle] + k))
        vals.append(sign * float(d[k]))


def build_problem(
    snapshot: Snapshot,
    zones: list[Zone],
    orders: Mapping[int, int],
    objective: str = "agv-time",
    margin: float = 0.0,
) -> LinearProgram:
    """Build the linear program for the given orders (zone index -> first vehicle index).

    Parameters
    ----------
    margin
        Least time between the window of the first and the second AGV of a zone [s].
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, not {objective!r}")
    offsets = variable_offsets(snapshot)
    n_phi = int(offsets[-1])
    d_all = np.concatenate([v.d for v in snapshot.vehicles])
    lb = np.concatenate([1.0 / v.v_hi for v in snapshot.vehicles])
    ub = np.concatenate([1.0 / v.v_lo for v in snapshot.vehicles])
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    h: list[float] = []
    row_zone: list[int] = []
    for zi, first in sorted(orders.items()):
        zone = zones[zi]
        second = zone.other(first)
        start = len(cols)
        _time_row(snapshot, offsets, first, zone.exit_boundary(first), 1.0, cols, vals)
        _time_row(snapshot, offsets, second, zone.enter_boundary(second), -1.0, cols, vals)
        rows.extend([len(h)] * (len(cols) - start))
        h.append(-margin)
        row_zone.append(zi)
    n = n_phi
    if objective == "clearing-time":
        n = n_phi + 1
        for i, v in enumerate(snapshot.vehicles):
            start = len(cols)
            _time_row(snapshot, offsets, i, len(v.path), 1.0, cols, vals)
            cols.append(n_phi)
            vals.append(-1.0)
            rows.extend([len(h)] * (len(cols) - start))
            h.append(0.0)
            row_zone.append(-1)
        c = np.zeros(n)
        c[n_phi] = 1.0
        worst = float(max(np.sum(v.d / v.v_lo) for v in snapshot.vehicles))
        lb = np.append(lb, 0.0)
        ub = np.append(ub, worst)
    else:
        c = d_all
    G = sp.csc_matrix((vals, (rows, cols)), shape=(len(h), n))
    return LinearProgram(
        c=c,
        G=G,
        h=np.array(h),
        lb=lb,
        ub=ub,
        row_zone=np.array(row_zone, dtype=int),
        offsets=offsets,
        n_phi=n_phi,
        objective=objective,
        d=d_all,
    )


@dataclass(frozen=True)
class LPSolution:
    """``status`` is ``"optimal"`` or ``"infeasible"``; ``x`` is None when infeasible."""

    status: str
    x: np.ndarray | None
    value: float
    seconds: float
    solver_status: str


def solve_problem(lp: LinearProgram) -> LPSolution:
    """Solve with clarabel through qpsolvers. Raise :class:`SolverError` unless solved or infeasible."""
    start = time.perf_counter()
    if lp.G.shape[0] == 0:
        # Only bounds, and the objective has no negative weight: everyone at top speed.
        x = lp.lb.copy()
        return LPSolution("optimal", x, float(lp.c @ x), time.perf_counter() - start, "bounds only")
    P = sp.csc_matrix((len(lp.c), len(lp.c)))
    return _clarabel(P, lp.c, lp.G, lp.h, lp, start)


#: Tighter than clarabel's defaults (1e-8): these programs are small and well scaled, and
#: reported times should be right to about a nanosecond.
CLARABEL_SETTINGS: dict[str, Any] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}

#: Relative loss of objective the smoothing step may take [-].
SMOOTH_RTOL = 1e-9


def smooth_problem(lp: LinearProgram, value: float) -> LPSolution:
    """Among the optima of ``lp``, the schedule closest to top speed, weighted by distance.

    An optimal linear program is often degenerate: an AGV that must lose two seconds before
    a zone may lose them on any of the segments before it. This second stage picks the one
    answer that spreads the slowdown evenly, minimising ``sum d (phi - phi_min)^2`` subject to
    the same constraints and an objective within ``SMOOTH_RTOL`` of ``value``.
    """
    start = time.perf_counter()
    n = len(lp.c)
    weight = np.zeros(n)
    weight[: lp.n_phi] = lp.d
    P = sp.diags(2.0 * weight, format="csc")
    q = -2.0 * weight * lp.lb
    G = sp.vstack([lp.G, sp.csc_matrix(lp.c.reshape(1, -1))], format="csc")
    h = np.append(lp.h, value + SMOOTH_RTOL * max(1.0, abs(value)))
    return _clarabel(P, q, G, h, lp, start)


def _clarabel(
    P: sp.csc_matrix,
    q: np.ndarray,
    G: sp.csc_matrix,
    h: np.ndarray,
    lp: LinearProgram,
    start: float,
) -> LPSolution:
    import clarabel
    import qpsolvers

    problem = qpsolvers.Problem(P, q, G, h, lb=lp.lb, ub=lp.ub)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sol = qpsolvers.solve_problem(
                problem, solver="clarabel", verbose=False, **CLARABEL_SETTINGS
            )
        except Exception as exc:
            raise SolverError(f"clarabel failed: {exc}") from exc
    seconds = time.perf_counter() - start
    status = sol.extras.get("status")
    if sol.found and sol.x is not None:
        x = np.clip(sol.x, lp.lb, lp.ub)
        return LPSolution("optimal", x, float(lp.c @ x), seconds, str(status))
    if status in (
        clarabel.SolverStatus.PrimalInfeasible,
        clarabel.SolverStatus.AlmostPrimalInfeasible,
    ):
        return LPSolution("infeasible", None, float("inf"), seconds, str(status))
    raise SolverError(f"clarabel stopped with status {status}; the schedule is not trusted")
