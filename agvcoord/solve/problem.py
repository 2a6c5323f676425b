"""The linear program of one sector for a fixed choice of zone orders (paper eqs. 9-11, 14).

Variables are ``phi = 1/v``, one per (AGV, path segment) (eq. 9), bounded by the inverse speed
bounds (eq. 11), and, when waiting is allowed, one wait per segment where standing still is
safe (:func:`waitable_positions`: every segment with ``geometry`` zones). The time AGV ``i`` passes boundary ``b`` of its path is linear in them:
``T_i(b) = sum_{k<b} (w_ik + d_ik phi_ik)``. For a zone where ``f`` goes first and ``s`` second the
paper's disjointness of windows (eq. 14) becomes ``T_f(exit) + margin <= T_s(enter)``, with the
second's enter time after any wait at the start of that segment.

The objective is the AGV-Time ``sum d phi`` (eq. 5; the paper's eq. 10 prints a minus sign,
a typo that would maximise travel time), plus the waits, or the clearing time, the largest completion time,
through one extra variable ``z`` with ``T_i(M_i) <= z``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.objective import objective_vector
from agvcoord.solve.zones import Zone


@dataclass(frozen=True)
class Variables:
    """The columns of every program of a snapshot, and the times they imply.

    ``x[:n_phi]`` is ``phi``, vehicle ``i`` owning ``x[offsets[i]:offsets[i + 1]]``; then one
    wait [s] per ``(vehicle, position)`` in ``wait_cols`` when waiting is allowed. The time
    AGV ``i`` passes boundary ``b`` of its path is ``T_i(b) = sum_{k<b} (w_ik + d_ik phi_ik)``.
    """

    offsets: np.ndarray
    n_phi: int
    wait_cols: dict[tuple[int, int], int]
    d: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    @property
    def n(self) -> int:
        return self.n_phi + len(self.wait_cols)

    @functools.cached_property
    def wait_column(self) -> np.ndarray:
        """Per ``phi`` column, the column of the wait at the start of its segment, or -1."""
        out = np.full(self.n_phi, -1)
        for (vehicle, k), col in self.wait_cols.items():
            out[int(self.offsets[vehicle]) + k] = col
        return out

    def time_row(self, vehicle: int, boundary: int) -> tuple[list[int], list[float]]:
        """Columns and coefficients of ``T_vehicle(boundary)``."""
        cols: list[int] = []
        vals: list[float] = []
        base = int(self.offsets[vehicle])
        for k in range(boundary):
            cols.append(base + k)
            vals.append(float(self.d[base + k]))
            col = self.wait_cols.get((vehicle, k))
            if col is not None:
                cols.append(col)
                vals.append(1.0)
        return cols, vals

    def depart_row(self, vehicle: int, boundary: int) -> tuple[list[int], list[float]]:
        """Columns and coefficients of ``D_vehicle(boundary)``, when it drives off from there:
        ``T_vehicle(boundary)`` plus any wait at the start of segment ``boundary``."""
        cols, vals = self.time_row(vehicle, boundary)
        col = self.wait_cols.get((vehicle, boundary))
        if col is not None:
            cols.append(col)
            vals.append(1.0)
        return cols, vals

    def phi(self, x: np.ndarray) -> np.ndarray:
        return x[: self.n_phi]

    def waits(self, x: np.ndarray, vehicle: int) -> np.ndarray:
        m = int(self.offsets[vehicle + 1] - self.offsets[vehicle])
        out = np.zeros(m)
        for k in range(m):
            col = self.wait_cols.get((vehicle, k))
            if col is not None:
                out[k] = max(0.0, float(x[col]))
        return out

    def times(self, x: np.ndarray) -> list[np.ndarray]:
        """``T_i(b)`` for every AGV and boundary of its path [s]."""
        out = []
        for i in range(len(self.offsets) - 1):
            lo, hi = int(self.offsets[i]), int(self.offsets[i + 1])
            steps = self.d[lo:hi] * x[lo:hi] + self.waits(x, i)
            out.append(np.concatenate(([0.0], np.cumsum(steps))))
        return out


def waitable_positions(snapshot: Snapshot, zones: list[Zone]) -> list[list[int]]:
    """Per AGV, the path positions at whose start it may stand still safely.

    With ``geometry`` zones (:mod:`agvcoord.solve.conflicts`), every position. Their order rows
    bound the time ``T(p)`` of a point inside a segment through the segment's boundary times
    at top speed: from below by ``D(start) + (p - start) / v_max``, ``D`` the time the AGV
    drives off from the start after any wait there, and from above by
    ``T(end) - (end - p) / v_max``; both hold for every admissible speed and wait. The point
    where a wait happens, a segment's start, is the first point of that segment's own rows,
    whose rectangles touch the previous segment's and so are in the same group (one order):
    an AGV standing there is covered by the rows of the segment that begins there, whose
    exit comes after the wait, and a window that begins at that start begins after it
    (see :mod:`agvcoord.solve.timing`).

    With whole-segment zones (``pair``, ``segment``), only the positions outside every zone,
    as before: standing at the start of such a segment is standing on it, and it collides
    with no segment of any other AGV's path, so every other AGV stays farther than ``delta``
    away. Those models are kept to reproduce the paper and to compare against, so their
    answers stay what they were; a wait inside one of their zones is most likely safe too (a
    window runs from entering the zone's first segment to leaving its last, so it contains
    the waits at its positions), but that is not checked here.
    """
    busy: list[set[int]] = [set() for _ in snapshot.vehicles]
    for z in zones:
        if z.a_span is not None and z.b_span is not None:
            continue  # geometry: safe anywhere, see above
        busy[z.a].update(z.a_positions)
        busy[z.b].update(z.b_positions)
    return [
        [k for k in range(len(v.path)) if k not in busy[i]] for i, v in enumerate(snapshot.vehicles)
    ]


def horizon(snapshot: Snapshot, zones: list[Zone], time_margin: float) -> float:
    """An upper bound on every time of an optimal schedule [s].

    One AGV after the other, each at its slowest, is always a schedule when waiting is
    allowed, and no optimal schedule ends later than it.
    """
    return float(
        sum(np.sum(v.d / v.v_min) for v in snapshot.vehicles) + time_margin * (len(zones) + 1)
    )


def build_variables(
    snapshot: Snapshot, zones: list[Zone], allow_wait: bool = False, time_margin: float = 0.0
) -> Variables:
    offsets = np.concatenate(([0], np.cumsum([len(v.path) for v in snapshot.vehicles]))).astype(int)
    n_phi = int(offsets[-1])
    d = np.concatenate([v.d for v in snapshot.vehicles])
    lb = np.concatenate([1.0 / v.v_max for v in snapshot.vehicles])
    ub = np.concatenate([1.0 / v.v_min for v in snapshot.vehicles])
    wait_cols: dict[tuple[int, int], int] = {}
    if allow_wait:
        for i, positions in enumerate(waitable_positions(snapshot, zones)):
            for k in positions:
                wait_cols[(i, k)] = n_phi + len(wait_cols)
        cap = horizon(snapshot, zones, time_margin)
        lb = np.concatenate((lb, np.zeros(len(wait_cols))))
        ub = np.concatenate((ub, np.full(len(wait_cols), cap)))
    return Variables(offsets, n_phi, wait_cols, d, lb, ub)


@dataclass(frozen=True)
class LinearProgram:
    """``min c x  s.t.  G x <= h,  lb <= x <= ub``; row ``r`` of ``G`` is zone ``row_zone[r]``.

    The columns are those of ``variables``; with the clearing-time objective one more,
    ``z``, the largest completion time, whose rows have ``row_zone == -1``.
    """

    c: np.ndarray
    G: sp.csc_matrix
    h: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    row_zone: np.ndarray
    variables: Variables
    objective: str

    @property
    def n_phi(self) -> int:
        return self.variables.n_phi

    @property
    def d(self) -> np.ndarray:
        return self.variables.d


def order_row(variables: Variables, zone: Zone, first: int) -> tuple[list[int], list[float]]:
    """Coefficients of ``T_first(exit) - D_second(enter)``, which must be ``<= -margin``.

    ``D`` is when the second drives off from the start of its window's first segment: a wait
    there is before the window (see :mod:`agvcoord.solve.timing`).
    """
    second = zone.other(first)
    cols, vals = variables.time_row(first, zone.exit_boundary(first))
    c2, v2 = variables.depart_row(second, zone.enter_boundary(second))
    return cols + c2, vals + [-v for v in v2]


def build_problem(
    snapshot: Snapshot,
    zones: list[Zone],
    orders: Mapping[int, int],
    objective: str = "agv-time",
    time_margin: float = 0.0,
    variables: Variables | None = None,
) -> LinearProgram:
    """Build the linear program for the given orders (zone index -> first vehicle index).

    Parameters
    ----------
    margin
        Least time between the window of the first and the second AGV of a zone [s].
    variables
        The columns (see :func:`build_variables`); by default, speeds only, no waiting.
    """
    variables = variables or build_variables(snapshot, zones)
    c = objective_vector(variables, objective)
    lb, ub = variables.lb, variables.ub
    # Zones whose order arcs join the same two boundaries need one row, the tightest (the
    # least slack); the geometry model has many such.
    tightest: dict[tuple[int, int, int, int], tuple[int, float]] = {}
    for zi, first in sorted(orders.items()):
        zone = zones[zi]
        second = zone.other(first)
        key = (first, zone.exit_boundary(first), second, zone.enter_boundary(second))
        slack = zone.slack(first)
        kept = tightest.get(key)
        if kept is None or slack < kept[1]:
            tightest[key] = (zi, slack)
    kept_rows = sorted((zi, key, slack) for key, (zi, slack) in tightest.items())
    ends = np.array([key for _, key, _ in kept_rows], dtype=int).reshape(-1, 4)
    # T_first(exit) - D_second(enter) <= slack - margin (see order_row)
    r1, c1, v1 = time_rows(variables, ends[:, 0], ends[:, 1])
    r2, c2, v2 = time_rows(variables, ends[:, 2], ends[:, 3], depart=True)
    rows, cols, vals = [r1, r2], [c1, c2], [v1, -v2]
    h = [np.array([slack for *_, slack in kept_rows]) - time_margin]
    row_zone = [np.array([zi for zi, *_ in kept_rows], dtype=int)]
    if objective == "clearing-time":
        # T_i(M_i) - z <= 0 for every AGV
        vehicles = np.arange(len(snapshot.vehicles))
        rc, cc, vc = time_rows(variables, vehicles, np.diff(variables.offsets))
        rows += [rc + len(ends), vehicles + len(ends)]
        cols += [cc, np.full(len(vehicles), variables.n)]
        vals += [vc, -np.ones(len(vehicles))]
        h.append(np.zeros(len(vehicles)))
        row_zone.append(np.full(len(vehicles), -1))
        lb = np.append(lb, 0.0)
        ub = np.append(ub, horizon(snapshot, zones, time_margin) * len(snapshot.vehicles))
    height = sum(len(part) for part in h)
    G = csc_of(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (height, len(c)))
    return LinearProgram(
        c=c,
        G=G,
        h=np.concatenate(h),
        lb=lb,
        ub=ub,
        row_zone=np.concatenate(row_zone),
        variables=variables,
        objective=objective,
    )


def time_rows(
    variables: Variables, vehicles: np.ndarray, boundaries: np.ndarray, depart: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entries (row, column, coefficient) of ``T_vehicles[r](boundaries[r])``, row ``r`` for
    each, as :meth:`Variables.time_row` gives them; with ``depart``, of ``D`` instead
    (:meth:`Variables.depart_row`): plus any wait at the start of segment ``boundaries[r]``.
    """
    counts = np.asarray(boundaries, dtype=int)
    row = np.repeat(np.arange(len(counts)), counts)
    first = np.cumsum(counts) - counts
    col = np.repeat(variables.offsets[vehicles], counts) + np.arange(len(row)) - first[row]
    waits = variables.wait_column
    parts = [(row, col, variables.d[col])]
    if variables.wait_cols:
        waited = waits[col] >= 0
        parts.append((row[waited], waits[col][waited], np.ones(int(waited.sum()))))
        if depart:
            at = variables.offsets[vehicles] + counts  # the segment it drives off onto
            inside = counts < np.diff(variables.offsets)[vehicles]
            there = np.where(inside, waits[np.minimum(at, variables.n_phi - 1)], -1)
            on = there >= 0
            parts.append((np.flatnonzero(on), there[on], np.ones(int(on.sum()))))
    return (
        np.concatenate([p[0] for p in parts]),
        np.concatenate([p[1] for p in parts]),
        np.concatenate([p[2] for p in parts]),
    )


def csc_of(
    row: np.ndarray, col: np.ndarray, val: np.ndarray, shape: tuple[int, int]
) -> sp.csc_matrix:
    """The CSC matrix of these entries (no two at one place), sorted with numpy: scipy's
    ``coo`` route costs more than the solve on programs this small."""
    order = np.lexsort((row, col))
    indptr = np.zeros(shape[1] + 1, dtype=np.int32)
    np.cumsum(np.bincount(col, minlength=shape[1]), out=indptr[1:])
    # int32 indices: scipy would check int64 ones for whether they fit, at a cost
    return sp.csc_matrix((val[order], row[order].astype(np.int32), indptr), shape=shape)
