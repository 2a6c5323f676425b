"""Conflicts from the exact geometry, in arc length (docs/format.md section 1, model ``geometry``).

For two AGVs ``a`` and ``b``, a position ``p`` on ``a``'s path and ``q`` on ``b``'s (metres
from where each stands now, the already-travelled part of its first segment left out)
collide when the two points are within ``delta``. With positive speeds each position is
passed at one instant, so over a connected part of the colliding set the sign of
``T_b(q) - T_a(p)`` cannot change: one of the two goes first over all of it.

The set is covered by rectangles: ``a``'s colliding stretch is cut into rows no wider than
``delta / ROWS_PER_DELTA`` (never across a segment boundary or a polyline vertex, and finer
right at ``a``'s start), and each row gets the exact range of ``q`` that comes within
``delta`` of it (a line through a capsule). Rectangles that touch are one conflict (a
*group*, one decision). ``a`` first over a rectangle ``[p1, p2] x [q1, q2]`` means
``T_a(p2) + margin <= T_b(q1)``, ``b`` first ``T_b(q2) + margin <= T_a(p1)``: the follower
stays a row behind the point the leader has passed, not behind the whole shared stretch.

Times inside a segment are linear in its one speed; to keep the constraints between boundary
times (difference constraints, solved by longest paths), a position inside a segment is
bounded through its nearer-on-the-safe-side boundary at top speed:

    T(p) >= T(start of its segment) + (p - start) / v_max
    T(p) <= T(end of its segment)   - (end - p) / v_max

Both hold for every admissible speed (and any wait at the segment's start), and both are
exact at top speed: every AGV at its top speed satisfies the constraints exactly when it is
safe, up to the row width. The order arc of a rectangle then runs between boundary nodes,
shortened by the two top-speed times: a zone's ``slack``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.snapshot import Snapshot, Vehicle

#: Rows per ``delta`` of path: the follower keeps ``delta`` plus at most a row behind [-].
ROWS_PER_DELTA = 8
#: Rows at an AGV's start, each half the one after it, down to a row of
#: ``delta / (ROWS_PER_DELTA * 2**START_REFINEMENT)``: an AGV counts as inside a conflict at
#: time 0 only when it stands within ``delta`` plus that of the other's path.
START_REFINEMENT = 5
#: Arc length below which two positions are the same [m].
POSITION_TOL = 1e-9

Edges = list[tuple[int, int]]
#: One zone of a pair, see :func:`zone_rows`.
ZoneRow = tuple[int, int, int, int, float, float, float, float, float, float]


class _Path:
    """The straight pieces of an AGV's remaining path, in metres from where it stands."""

    def __init__(self, snapshot: Snapshot, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.boundaries = np.concatenate(([0.0], np.cumsum(vehicle.d)))
        self._pieces: dict[int, tuple[np.ndarray, ...]] = {}
        self._roadmap = snapshot.roadmap

    def pieces(self, position: int) -> tuple[np.ndarray, ...]:
        """``(start, unit direction, path coordinate of the start, length)`` per piece."""
        found = self._pieces.get(position)
        if found is None:
            seg = self._roadmap.segments[self.vehicle.path[position]]
            skip = self.vehicle.offset if position == 0 else 0.0
            cum, pts = seg.cumulative, seg.points
            lo = np.maximum(cum[:-1], skip)
            hi = cum[1:]
            keep = hi - lo > POSITION_TOL
            lo, hi = lo[keep], hi[keep]
            vec = (pts[1:] - pts[:-1])[keep]
            span = (cum[1:] - cum[:-1])[keep]
            unit = vec / span[:, None]
            start = pts[:-1][keep] + unit * (lo - cum[:-1][keep])[:, None]
            coord = self.boundaries[position] + (lo - skip)
            found = (start, unit, coord, hi - lo)
            self._pieces[position] = found
        return found


def _rows(path: _Path, position: int, width: float) -> tuple[np.ndarray, ...]:
    """Rows of one path position: start point, direction, ``p1``, ``p2``."""
    start, unit, coord, length = path.pieces(position)
    starts, units, p1, p2 = [], [], [], []
    for s, u, c, n in zip(start, unit, coord, length, strict=True):
        count = max(1, int(np.ceil(n / width - 1e-9)))
        edges = np.linspace(0.0, n, count + 1)
        if c <= POSITION_TOL:
            first = edges[1]
            fine = first / 2.0 ** np.arange(START_REFINEMENT, 0, -1)
            edges = np.concatenate(([0.0], fine, edges[1:]))
        starts.append(s + edges[:-1, None] * u[None, :])
        units.append(np.repeat(u[None, :], len(edges) - 1, axis=0))
        p1.append(c + edges[:-1])
        p2.append(c + edges[1:])
    return (np.concatenate(starts), np.concatenate(units), np.concatenate(p1), np.concatenate(p2))


def _interval(
    lo: np.ndarray, hi: np.ndarray, f0: np.ndarray, f1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The ``t`` with ``lo <= f0 + t f1 <= hi``, as ``[t_lo, t_hi]`` (empty: ``t_lo > t_hi``)."""
    flat = np.abs(f1) < 1e-12
    safe = np.where(flat, 1.0, f1)
    a, b = (lo - f0) / safe, (hi - f0) / safe
    t_lo, t_hi = np.minimum(a, b), np.maximum(a, b)
    inside = (f0 >= lo) & (f0 <= hi)
    t_lo = np.where(flat, np.where(inside, -np.inf, np.inf), t_lo)
    t_hi = np.where(flat, np.where(inside, np.inf, -np.inf), t_hi)
    return t_lo, t_hi


def _disc(d: np.ndarray, v: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``t`` with ``|d + t v| <= r`` for unit ``v``."""
    beta = np.einsum("ij,ij->i", v, d)
    c = np.einsum("ij,ij->i", d, d) - r * r
    disc = beta * beta - c
    root = np.sqrt(np.maximum(disc, 0.0))
    ok = disc >= 0
    return np.where(ok, -beta - root, np.inf), np.where(ok, -beta + root, -np.inf)


def capsule_ranges(
    a_start: np.ndarray,
    a_unit: np.ndarray,
    a_len: np.ndarray,
    b_start: np.ndarray,
    b_unit: np.ndarray,
    b_len: np.ndarray,
    r: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per pair of pieces, the part ``[t_lo, t_hi]`` of piece ``b`` within ``r`` of piece ``a``.

    The points within ``r`` of a straight piece form a capsule (a rectangle and two half
    discs), which is convex, so a line meets it in one interval: the hull of where it meets
    the two end discs and the rectangle. Empty where ``t_lo > t_hi``.
    """
    d1 = b_start - a_start
    a_end = a_start + a_unit * a_len[:, None]
    lo1, hi1 = _disc(d1, b_unit, r)
    lo2, hi2 = _disc(b_start - a_end, b_unit, r)
    normal = np.stack((-a_unit[:, 1], a_unit[:, 0]), axis=1)
    x_lo, x_hi = _interval(
        np.zeros(len(a_len)),
        a_len,
        np.einsum("ij,ij->i", a_unit, d1),
        np.einsum("ij,ij->i", a_unit, b_unit),
    )
    y_lo, y_hi = _interval(
        np.full(len(a_len), -r),
        np.full(len(a_len), r),
        np.einsum("ij,ij->i", normal, d1),
        np.einsum("ij,ij->i", normal, b_unit),
    )
    s_lo, s_hi = np.maximum(x_lo, y_lo), np.minimum(x_hi, y_hi)
    lows = np.stack((lo1, lo2, s_lo))
    highs = np.stack((hi1, hi2, s_hi))
    empty = lows > highs
    t_lo = np.where(empty, np.inf, lows).min(axis=0)
    t_hi = np.where(empty, -np.inf, highs).max(axis=0)
    return np.maximum(t_lo, 0.0), np.minimum(t_hi, b_len)


class Rectangles:
    """The colliding set of two AGVs covered by rectangles, grouped into connected parts.

    Arrays per rectangle: ``row`` (``a``'s path position), ``p1``, ``p2`` (on ``a``'s path),
    ``q1``, ``q2`` (on ``b``'s), ``group`` (connected part, numbered from 0).
    """

    def __init__(
        self,
        row: np.ndarray,
        p1: np.ndarray,
        p2: np.ndarray,
        q1: np.ndarray,
        q2: np.ndarray,
        group: np.ndarray,
    ) -> None:
        self.row, self.p1, self.p2, self.q1, self.q2, self.group = row, p1, p2, q1, q2, group

    def __len__(self) -> int:
        return len(self.p1)


def pair_rectangles(path_a: _Path, path_b: _Path, edges: Edges, delta: float) -> Rectangles:
    """The rectangles of two AGVs whose path positions ``edges`` ``(k, m)`` may collide."""
    width = delta / ROWS_PER_DELTA
    rows: dict[int, tuple[np.ndarray, ...]] = {}
    for k in sorted({k for k, _ in edges}):
        rows[k] = _rows(path_a, k, width)
    row_index: dict[int, np.ndarray] = {}
    starts, units, p1s, p2s, positions = [], [], [], [], []
    n = 0
    for k, (s, u, p1, p2) in rows.items():
        row_index[k] = np.arange(n, n + len(p1))
        n += len(p1)
        starts.append(s)
        units.append(u)
        p1s.append(p1)
        p2s.append(p2)
        positions.append(np.full(len(p1), k))
    a_start, a_unit = np.concatenate(starts), np.concatenate(units)
    a_p1, a_p2, a_pos = np.concatenate(p1s), np.concatenate(p2s), np.concatenate(positions)
    piece_parts = []
    piece_index: dict[int, np.ndarray] = {}
    m_total = 0
    for m in sorted({m for _, m in edges}):
        pieces = path_b.pieces(m)
        piece_index[m] = np.arange(m_total, m_total + len(pieces[0]))
        m_total += len(pieces[0])
        piece_parts.append(pieces)
    b_start = np.concatenate([p[0] for p in piece_parts])
    b_unit = np.concatenate([p[1] for p in piece_parts])
    b_coord = np.concatenate([p[2] for p in piece_parts])
    b_len = np.concatenate([p[3] for p in piece_parts])
    ri = np.concatenate([np.repeat(row_index[k], len(piece_index[m])) for k, m in edges])
    pi = np.concatenate([np.tile(piece_index[m], len(row_index[k])) for k, m in edges])
    t_lo, t_hi = capsule_ranges(
        a_start[ri], a_unit[ri], a_p2[ri] - a_p1[ri], b_start[pi], b_unit[pi], b_len[pi], delta
    )
    hit = t_lo <= t_hi
    ri, q1, q2 = ri[hit], b_coord[pi[hit]] + t_lo[hit], b_coord[pi[hit]] + t_hi[hit]
    if len(ri) == 0:
        empty = np.zeros(0)
        return Rectangles(empty.astype(int), empty, empty, empty, empty, empty.astype(int))
    # Per row, merge the ranges that touch (consecutive pieces of b's path are contiguous).
    order = np.lexsort((q1, ri))
    ri, q1, q2 = ri[order], q1[order], q2[order]
    reach = _running_max_per_group(q2, ri)
    new = np.ones(len(ri), dtype=bool)
    new[1:] = (ri[1:] != ri[:-1]) | (q1[1:] > reach[:-1] + POSITION_TOL)
    item = np.cumsum(new) - 1
    count = int(item[-1]) + 1
    r_row = ri[new]
    r_q1 = q1[new]
    r_q2 = np.full(count, -np.inf)
    np.maximum.at(r_q2, item, q2)
    # Rectangles in consecutive, contiguous rows whose ranges meet are connected.
    big = float(path_b.boundaries[-1]) + 1.0
    key_lo = r_row * big + r_q1
    key_hi = r_row * big + r_q2
    nxt = r_row + 1
    adjacent = (nxt < n) & (np.abs(a_p1[np.minimum(nxt, n - 1)] - a_p2[r_row]) <= POSITION_TOL)
    adjacent &= a_pos[np.minimum(nxt, n - 1)] >= a_pos[r_row]
    first = np.searchsorted(key_hi, nxt * big + r_q1 - POSITION_TOL, side="left")
    last = np.searchsorted(key_lo, nxt * big + r_q2 + POSITION_TOL, side="right")
    span = np.where(adjacent, np.maximum(last - first, 0), 0)
    src = np.repeat(np.arange(count), span)
    dst = np.concatenate(
        [np.arange(f, f + s) for f, s in zip(first, span, strict=True)] or [np.zeros(0, int)]
    )
    group = _components(count, src, dst.astype(int))
    return Rectangles(a_pos[r_row], a_p1[r_row], a_p2[r_row], r_q1, r_q2, group)


def _running_max_per_group(values: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Running maximum of ``values`` restarting at each new value of sorted ``groups``."""
    out = values.copy()
    start = np.flatnonzero(np.concatenate(([True], groups[1:] != groups[:-1])))
    for s, e in zip(start, np.append(start[1:], len(values)), strict=True):
        out[s:e] = np.maximum.accumulate(values[s:e])
    return out


def _components(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Connected components of ``0..n-1`` under the edges, numbered by smallest member."""
    parent = np.arange(n)

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = int(parent[x])
        return x

    for u, v in zip(src.tolist(), dst.tolist(), strict=True):
        ru, rv = find(u), find(v)
        if ru != rv:
            parent[max(ru, rv)] = min(ru, rv)
    roots = np.array([find(x) for x in range(n)], dtype=int)
    _, label = np.unique(roots, return_inverse=True)
    return label.astype(int)


def zone_rows(rect: Rectangles, path_a: _Path, path_b: _Path) -> list[ZoneRow]:
    """Zones of one pair from its rectangles: rectangles with the same group, ``a`` segment
    and ``b`` segments become one zone, keeping the tightest order arcs.

    Each tuple: ``(group, a position, b first position, b last position, slack a first,
    slack b first, a from, a to, b from, b to)``.
    """
    va, vb = path_a.vehicle, path_b.vehicle
    sa, sb = path_a.boundaries, path_b.boundaries
    pos_a = rect.row
    k_lo = np.clip(np.searchsorted(sb, rect.q1 + POSITION_TOL, side="right") - 1, 0, len(vb.d) - 1)
    k_hi = np.clip(np.searchsorted(sb, rect.q2 - POSITION_TOL, side="left") - 1, 0, len(vb.d) - 1)
    k_hi = np.maximum(k_hi, k_lo)
    # a first: T_a(p2) <= T_a(end of pos_a) - (end - p2) / v_max, T_b(q1) >= T_b(start of k_lo) + ...
    slack_a = (
        np.maximum(sa[pos_a + 1] - rect.p2, 0.0) / va.v_hi[pos_a]
        + np.maximum(rect.q1 - sb[k_lo], 0.0) / vb.v_hi[k_lo]
    )
    # b first: T_b(q2) <= T_b(end of k_hi) - ..., T_a(p1) >= T_a(start of pos_a) + ...
    slack_b = (
        np.maximum(sb[k_hi + 1] - rect.q2, 0.0) / vb.v_hi[k_hi]
        + np.maximum(rect.p1 - sa[pos_a], 0.0) / va.v_hi[pos_a]
    )
    merged: dict[tuple[int, int, int, int], list[float]] = {}
    for g, pos, lo, hi, s_a, s_b, p1, p2, q1, q2 in zip(
        rect.group.tolist(),
        pos_a.tolist(),
        k_lo.tolist(),
        k_hi.tolist(),
        slack_a.tolist(),
        slack_b.tolist(),
        rect.p1.tolist(),
        rect.p2.tolist(),
        rect.q1.tolist(),
        rect.q2.tolist(),
        strict=True,
    ):
        key = (g, pos, lo, hi)
        cur = merged.get(key)
        if cur is None:
            merged[key] = [s_a, s_b, p1, p2, q1, q2]
        else:
            cur[0] = min(cur[0], s_a)
            cur[1] = min(cur[1], s_b)
            cur[2] = min(cur[2], p1)
            cur[3] = max(cur[3], p2)
            cur[4] = min(cur[4], q1)
            cur[5] = max(cur[5], q2)
    out: list[ZoneRow] = []
    for (g, pos, lo, hi), (s_a, s_b, p1, p2, q1, q2) in sorted(merged.items()):
        out.append(
            (g, pos, lo, hi, float(s_a), float(s_b), float(p1), float(p2), float(q1), float(q2))
        )
    return out


def geometry_rows(
    snapshot: Snapshot,
    pairs: Mapping[tuple[int, int], Edges],
    deadline: Deadline | None = None,
    check_every: int = 16,
) -> list[tuple[int, int, ZoneRow]]:
    """``(a, b, zone row)`` for every pair of AGVs and every zone of it (see :func:`zone_rows`)."""
    paths = [_Path(snapshot, v) for v in snapshot.vehicles]
    out: list[tuple[int, int, ZoneRow]] = []
    delta = snapshot.roadmap.delta
    for n, (a, b) in enumerate(sorted(pairs)):
        if deadline is not None and n % check_every == 0:
            deadline.require("zones")
        rect = pair_rectangles(paths[a], paths[b], pairs[a, b], delta)
        if len(rect) == 0:
            continue
        out.extend((a, b, row) for row in zone_rows(rect, paths[a], paths[b]))
    return out
