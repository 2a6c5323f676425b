"""The smoothing: among the optimal schedules of fixed orders, the one that spreads slowdowns.

Longest paths give the orders' optimum (:mod:`agvcoord.solve.timing`); it is often degenerate:
an AGV that must lose two seconds before a zone may lose them on any of the segments before
it, at the same AGV-Time. The smoothing picks one answer by quadratic programs
(:func:`agvcoord.solve.qp.solve_qp`):

- :func:`build_face` and :func:`smooth_face`, without waiting: the least ``sum d (phi -
  phi_min)^2`` over the optimal face, as a program of the boundary times the face leaves
  free. Its rows are differences of two times, and most times are fixed by the optimum.
- :func:`smooth_problem`, with waiting: lexicographic stages over the whole linear program
  of :func:`agvcoord.solve.problem.build_problem`, least waiting first.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from agvcoord.errors import SolverError
from agvcoord.solve.objective import objective_value
from agvcoord.solve.options import DEFAULT_QP_SOLVER
from agvcoord.solve.problem import LinearProgram, Variables, csc_of
from agvcoord.solve.qp import solve_qp
from agvcoord.solve.timing import ConstraintGraph


@dataclass(frozen=True)
class LPSolution:
    """``status`` is ``"optimal"`` or ``"infeasible"``; ``x`` is None when infeasible."""

    status: str
    x: np.ndarray | None
    value: float
    seconds: float
    #: Of ``seconds``, the time inside the solvers' own solve calls: the floor of the cost.
    solver_seconds: float = 0.0
    #: Solver calls it took (the stages of :func:`smooth_problem`).
    solves: int = 1


#: Relative loss of objective the smoothing step may take [-]; also what each tie-break
#: stage may lose of the total it fixed before the next.
SMOOTH_RTOL = 1e-9
#: Least total wait [s] at or below which there is no wait to place: the smoothing then
#: drops the wait columns (clarabel's optimum of zero is a few 1e-10 s, not a wait).
NO_WAIT = 1e-7


def smooth_problem(
    lp: LinearProgram,
    value: float,
    time_limit: float | None = None,
    qp_solver: str = DEFAULT_QP_SOLVER,
) -> LPSolution:
    """Among the optima of ``lp``: the least total waiting, the earliest waits, the smoothest.

    An optimal linear program is often degenerate: an AGV that must lose two seconds before
    a zone may lose them on any of the segments before it, by driving slower or by standing
    still, at the same AGV-Time. Lexicographic stages pick one answer, each a solve by
    ``qp_solver`` (:func:`agvcoord.solve.qp.solve_qp`, clarabel by default) under the
    constraints of ``lp``, an objective within ``SMOOTH_RTOL`` of ``value`` and what the
    stages before it fixed (each total within ``SMOOTH_RTOL`` of its least):

    1. With wait columns, the least total wait ``sum w`` (a linear program): nobody stands
       still where slowing down does the same. When it is none (``NO_WAIT``), the wait
       columns are dropped and the last stage runs as without waiting.
    2. Otherwise the waits that remain as early on each path as they can be, the least
       ``sum (k + 1) w_k`` (``k`` the path position): one stop, where the AGV stands now if
       it can, rather than a few short ones on its way.
    3. The smoothest schedule: the least ``sum d (phi - phi_min)^2``, which spreads the
       slowdown evenly (with ``sum w^2`` added, which keeps the program strictly convex).

    ``time_limit`` bounds the solver's time over all stages [s]; past it, :class:`SolverError`.
    """
    start = time.perf_counter()
    n = len(lp.c)
    n_waits = lp.variables.n - lp.n_phi
    rows = [lp.c]
    bounds = [value + SMOOTH_RTOL * max(1.0, abs(value))]
    keep = np.ones(n, dtype=bool)
    stages: list[LPSolution] = []

    def stage(P: sp.csc_matrix, q: np.ndarray, columns: np.ndarray | None = None) -> LPSolution:
        G = lp.G if columns is None else lp.G[:, columns]
        extra = rows if columns is None else [row[columns] for row in rows]
        left = _left(time_limit, start)
        found = _solve(P, q, G, lp.h, lp, start, extra, bounds, left, columns, qp_solver)
        stages.append(found)
        return dataclasses.replace(
            found,
            solver_seconds=sum(s.solver_seconds for s in stages),
            solves=len(stages),
        )

    if n_waits:
        zero = _diagonal(np.zeros(n))
        waits = np.zeros(n)
        waits[lp.n_phi : lp.variables.n] = 1.0
        least = stage(zero, waits)
        if least.x is None:
            return least
        total = float(waits @ least.x)
        if total <= NO_WAIT:
            keep[lp.n_phi : lp.variables.n] = False
        else:
            rows.append(waits)
            bounds.append(total + SMOOTH_RTOL * max(1.0, total))
            rank = np.zeros(n)
            for (_, k), col in lp.variables.wait_cols.items():
                rank[col] = k + 1.0
            early = stage(zero, rank)
            if early.x is None:
                return early
            placed = float(rank @ early.x)
            rows.append(rank)
            bounds.append(placed + SMOOTH_RTOL * max(1.0, placed))
    weight = np.zeros(n)
    weight[: lp.n_phi] = lp.d
    weight[lp.n_phi : lp.variables.n] = 1.0
    if keep.all():
        return stage(_diagonal(2.0 * weight), -2.0 * weight * lp.lb)
    # No wait is needed: the same program without the wait columns, the waits zero.
    found = stage(_diagonal(2.0 * weight[keep]), -2.0 * (weight * lp.lb)[keep], keep)
    if found.x is None:
        return found
    x = np.zeros(n)
    x[keep] = found.x
    return dataclasses.replace(found, x=x, value=float(lp.c @ x))


def _left(time_limit: float | None, start: float) -> float | None:
    """What is left of ``time_limit`` [s] since ``start``; None for no limit."""
    if time_limit is None:
        return None
    return max(time_limit - (time.perf_counter() - start), 1e-3)


def _diagonal(values: np.ndarray) -> sp.csc_matrix:
    n = len(values)
    index = np.arange(n + 1, dtype=np.int64)
    return sp.csc_matrix((values, index[:-1], index), shape=(n, n))


def _constraint_matrix(G: sp.csc_matrix, extra_rows: list[np.ndarray]) -> sp.csc_matrix:
    """``[G; extra_rows; I; -I]`` in CSC, assembled column by column with numpy.

    scipy's ``vstack`` and ``identity`` cost several times the solve on programs this small.
    """
    G = G.tocsc()
    m, n = G.shape
    per_col = np.diff(G.indptr)
    cols = [np.repeat(np.arange(n), per_col)]
    rows = [G.indices.astype(np.int64)]
    vals = [G.data.astype(float)]
    height = m
    for extra in extra_rows:
        nz = np.flatnonzero(extra)
        cols.append(nz)
        rows.append(np.full(len(nz), height, dtype=np.int64))
        vals.append(extra[nz].astype(float))
        height += 1
    diagonal = np.arange(n)
    cols += [diagonal, diagonal]
    rows += [height + diagonal, height + n + diagonal]
    vals += [np.ones(n), -np.ones(n)]
    col, row, val = np.concatenate(cols), np.concatenate(rows), np.concatenate(vals)
    order = np.lexsort((row, col))
    indptr = np.concatenate(([0], np.cumsum(np.bincount(col, minlength=n)))).astype(np.int64)
    return sp.csc_matrix((val[order], row[order], indptr), shape=(height + 2 * n, n))


def _solve(
    P: sp.csc_matrix,
    q: np.ndarray,
    G: sp.csc_matrix,
    h: np.ndarray,
    lp: LinearProgram,
    start: float,
    extra_rows: list[np.ndarray] | None = None,
    extra_bounds: list[float] | None = None,
    time_limit: float | None = None,
    columns: np.ndarray | None = None,
    qp_solver: str = DEFAULT_QP_SOLVER,
) -> LPSolution:
    """Solve ``min x'Px/2 + q'x`` s.t. ``G x <= h``, ``lb <= x <= ub`` by :func:`solve_qp`.

    ``extra_rows`` are more rows of ``G``, ``extra_bounds`` their bounds; ``P`` is diagonal
    or zero. The bounds go to the solver as rows of ``G`` too: assembled here at once, they
    cost less than qpsolvers' conversion (scipy's ``vstack`` and ``eye``), and every backend
    takes them. ``columns`` (a mask of ``lp``'s columns) says which of them ``G`` holds, for
    their bounds; by default all. The solution's ``value`` is then over those columns only.
    """
    lb, ub, c = lp.lb, lp.ub, lp.c
    if columns is not None:
        lb, ub, c = lb[columns], ub[columns], c[columns]
    A = _constraint_matrix(G, list(extra_rows or []))
    b = np.concatenate((h, np.asarray(extra_bounds or [], dtype=float), ub, -lb))
    found = solve_qp(P, q, A, b, qp_solver, time_limit)
    seconds = time.perf_counter() - start
    if found.x is None:
        return LPSolution("infeasible", None, float("inf"), seconds, found.solver_seconds)
    x = np.clip(found.x, lb, ub)
    return LPSolution("optimal", x, float(c @ x), seconds, found.solver_seconds)


#: Room [s, relative to max(1, |T|)] under which the optimal face fixes a boundary time: the
#: least and the greatest time of the face differ by round-off there.
FACE_RTOL = 1e-9
#: Relative fall of a greatest time under which the passes count it as round-off [-].
FALL_RTOL = 1e-12


@dataclass(frozen=True)
class FaceProgram:
    """The smoothing program of fixed orders without waiting, over the optimal face.

    ``min s'Ps/2 + q's  s.t.  G s <= h`` over the delays ``s = T - least`` of the boundary
    times ``free`` (nodes of the :class:`~agvcoord.solve.timing.ConstraintGraph`) that the
    face does not fix: every other time stays at its least, ``least``. Its value, but for a
    constant, is ``sum d (phi - phi_min)^2``, ``d phi`` the time between two boundaries, as
    in :func:`smooth_problem`'s last stage; ``least <= T <= greatest`` on the face.
    """

    P: sp.csc_matrix
    q: np.ndarray
    G: sp.csc_matrix
    h: np.ndarray
    free: np.ndarray
    least: np.ndarray
    greatest: np.ndarray
    #: the least schedule's columns, and which of them have a free boundary
    columns: np.ndarray
    moved: np.ndarray
    #: per column (segment), the node of its start boundary; its end is the next node
    tail: np.ndarray
    #: per AGV, the node of its last boundary
    ends: np.ndarray
    variables: Variables
    objective: str


def build_face(
    variables: Variables,
    graph: ConstraintGraph,
    orders: Mapping[int, int],
    x: np.ndarray,
    objective: str = "agv-time",
    time_margin: float = 0.0,
) -> FaceProgram:
    """The smoothing program of the orders' optimal face, from the least schedule ``x``.

    With the orders fixed and no waiting, every constraint is a difference of two boundary
    times (:mod:`agvcoord.solve.timing`), and the least schedule's times ``t`` are the least
    of every schedule. A schedule of the least AGV-Time thus ends every AGV at its least
    completion time, one of the least clearing time every AGV by it: bounds from above on
    the last boundaries. Longest paths back from those give the greatest time of every
    boundary on the face (:func:`greatest_times`); where it is the least, the time is fixed.
    What is left are the times between, in ``[least, greatest]``, and only the rows among
    them that can bind: a row with a fixed end, or one that even the extremes of the face
    keep, holds for every time in those boxes.
    """
    if variables.wait_cols:
        raise ValueError(
            "the face program is for programs without waiting; smooth_problem smooths those"
        )
    n_phi = variables.n_phi
    offsets = variables.offsets
    d = variables.d
    lo = d * variables.lb[:n_phi]  # least time on each segment [s]
    hi = d * variables.ub[:n_phi]  # most time on each segment [s]
    m = np.diff(offsets)
    owner = np.repeat(np.arange(len(m)), m)
    tail = graph.base[owner] + (np.arange(n_phi) - offsets[owner])
    head = tail + 1
    ends = graph.base + m
    steps = np.cumsum(d * x[:n_phi])
    before = np.concatenate(([0.0], steps))[offsets[:-1]]
    t = np.zeros(graph.size)
    t[head] = steps - before[owner]
    top = t[ends] if objective == "agv-time" else np.full(len(m), t[ends].max(initial=0.0))
    src, dst, w = graph.order_arcs(*graph.as_arrays(orders), time_margin)
    u = greatest_times(offsets, lo, hi, top, src, dst, w)
    u = np.maximum(u, t)
    tol = FACE_RTOL * np.maximum(1.0, np.abs(t))
    fixed = u - t <= tol
    fixed[graph.base] = True
    free = np.flatnonzero(~fixed)
    col = np.full(graph.size, -1)
    col[free] = np.arange(len(free))
    # Columns s = T - t, the delay behind the least times, so that the program's value is
    # about the smoothing's and the solver's relative gap is one of it, not of the times':
    # sum (s_head - s_tail + t_head - t_tail - lo)^2 / d over the segments with a free end.
    moved = ~(fixed[tail] & fixed[head])
    ca, cb = col[tail[moved]], col[head[moved]]
    weight = 2.0 / d[moved]
    lost = weight * (t[head[moved]] - t[tail[moved]] - lo[moved])
    on_a, on_b, both = ca >= 0, cb >= 0, (ca >= 0) & (cb >= 0)
    nf = len(free)
    diagonal = np.bincount(ca[on_a], weight[on_a], nf) + np.bincount(cb[on_b], weight[on_b], nf)
    P = csc_of(
        np.concatenate((np.arange(nf), ca[both])),
        np.concatenate((np.arange(nf), cb[both])),
        np.concatenate((diagonal, -weight[both])),
        (nf, nf),
    )
    q = np.bincount(cb[on_b], lost[on_b], nf) - np.bincount(ca[on_a], lost[on_a], nf)
    # rows  T_plus - T_minus <= bound  between two free times that can bind, then the boxes
    a, b = tail[moved][both], head[moved][both]
    lo_m, hi_m = lo[moved][both], hi[moved][both]
    slow = u[b] - t[a] > hi_m - tol[b]
    fast = t[b] - u[a] < lo_m + tol[b]
    order = (col[src] >= 0) & (col[dst] >= 0) & (u[src] + w > t[dst] - tol[dst])
    plus = np.concatenate((b[slow], a[fast], src[order]))
    minus = np.concatenate((a[slow], b[fast], dst[order]))
    bound = np.concatenate((hi_m[slow], -lo_m[fast], -w[order])) - t[plus] + t[minus]
    pairs = np.arange(len(plus))
    boxes = np.arange(nf)
    G = csc_of(
        np.concatenate((pairs, pairs, len(pairs) + boxes, len(pairs) + nf + boxes)),
        np.concatenate((col[plus], col[minus], boxes, boxes)),
        np.concatenate((np.ones(len(pairs)), -np.ones(len(pairs)), np.ones(nf), -np.ones(nf))),
        (len(pairs) + 2 * nf, nf),
    )
    h = np.concatenate((bound, u[free] - t[free], np.zeros(nf)))
    return FaceProgram(P, q, G, h, free, t, u, x.copy(), moved, tail, ends, variables, objective)


def greatest_times(
    offsets: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    top: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    w: np.ndarray,
) -> np.ndarray:
    """The greatest boundary times of every schedule that ends AGV ``i`` by ``top[i]`` [s].

    AGV ``i`` has the segments ``offsets[i]:offsets[i + 1]``, each taking from ``lo`` to
    ``hi`` [s]; its boundary ``b`` is node ``offsets[i] + i + b`` (as in
    :class:`~agvcoord.solve.timing.ConstraintGraph` without waiting), and ``T[dst] >=
    T[src] + w`` for the order arcs. Longest paths backwards, as the constraint graph finds
    the least times forwards: along each AGV's row of a padded array one running minimum
    from the end (``T[b] <= T[b+1] - lo``) and one from the start (``T[b+1] <= T[b] + hi``),
    then the order arcs, in rounds until nothing falls; each order arc is on a longest
    path at most once, so there are at most as many rounds as order arcs, plus one.

    Raises :class:`SolverError` when they do not settle (a positive cycle: no schedule).
    """
    segments = np.diff(offsets)
    rows, width = len(segments), int(segments.max(initial=0)) + 1
    owner = np.repeat(np.arange(rows), segments)
    heads = owner * width + (np.arange(len(lo)) - offsets[owner]) + 1
    cells = np.concatenate((np.arange(rows) * width, heads))
    cells.sort()  # node j of the graph is cell cells[j]
    lo_sum, hi_sum = np.zeros(rows * width), np.zeros(rows * width)
    lo_sum[heads], hi_sum[heads] = lo, hi
    lo_grid = np.cumsum(lo_sum.reshape(rows, width), axis=1)  # padding continues flat
    hi_grid = np.cumsum(hi_sum.reshape(rows, width), axis=1)
    grid = np.full(rows * width, np.inf)
    grid[np.arange(rows) * width] = 0.0
    grid[np.arange(rows) * width + segments] = top
    pad = np.ones(rows * width, dtype=bool)
    pad[cells] = False
    frm, to = cells[src], cells[dst]
    by_src = np.argsort(frm, kind="stable")
    frm, to, w = frm[by_src], to[by_src], w[by_src]
    first = np.flatnonzero(np.concatenate(([True], frm[1:] != frm[:-1]))) if len(frm) else frm
    tails = frm[first]
    t = grid.reshape(rows, width)
    for _ in range(len(src) + 2):
        t[:] = lo_grid + np.minimum.accumulate((t - lo_grid)[:, ::-1], axis=1)[:, ::-1]
        t[:] = hi_grid + np.minimum.accumulate(t - hi_grid, axis=1)
        grid[pad] = np.inf  # what ran into the padding is not a boundary
        if len(tails) == 0:
            break
        best = np.minimum.reduceat(grid[to] - w, first)
        current = grid[tails]
        falling = best < current - FALL_RTOL * np.maximum(1.0, np.abs(current))
        if not falling.any():
            break
        grid[tails[falling]] = best[falling]
    else:
        raise SolverError("the orders' times do not settle: they close a cycle")
    return grid[cells]


def smooth_face(
    face: FaceProgram, time_limit: float | None = None, qp_solver: str = DEFAULT_QP_SOLVER
) -> LPSolution:
    """The smoothest schedule of the optimal face: :class:`FaceProgram` solved by
    ``qp_solver``, the columns of its times; the least schedule when the face fixes every
    time (no solve then)."""
    start = time.perf_counter()
    x = face.columns.copy()
    completions = face.least[face.ends]
    if len(face.free) == 0:
        value = objective_value(completions, face.objective)
        return LPSolution("optimal", x, value, time.perf_counter() - start, 0.0, 0)
    found = solve_qp(face.P, face.q, face.G, face.h, qp_solver, time_limit)
    seconds = time.perf_counter() - start
    if found.x is None:
        return LPSolution("infeasible", None, float("inf"), seconds, found.solver_seconds)
    times = face.least.copy()
    free = face.free
    times[free] += np.clip(found.x, 0.0, face.greatest[free] - face.least[free])
    v = face.variables
    n_phi = v.n_phi
    tail = face.tail[face.moved]
    phi = (times[tail + 1] - times[tail]) / v.d[face.moved]
    x[:n_phi][face.moved] = np.clip(phi, v.lb[:n_phi][face.moved], v.ub[:n_phi][face.moved])
    value = objective_value(times[face.ends], face.objective)
    return LPSolution("optimal", x, value, seconds, found.solver_seconds)
