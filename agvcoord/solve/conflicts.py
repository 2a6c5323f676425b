"""Conflicts from the exact geometry, in arc length (docs/format.md section 1, model ``geometry``).

For two AGVs ``a`` and ``b``, a position ``p`` on ``a``'s path and ``q`` on ``b``'s (metres
from where each stands now, the already-travelled part of its first segment left out)
collide when the two points are within ``delta``. With positive speeds each position is
passed at one instant, so over a connected part of the colliding set the sign of
``T_b(q) - T_a(p)`` cannot change: one of the two goes first over all of it.

The set is covered by rectangles: ``a``'s colliding stretch is cut into rows no wider than
``delta / ROWS_PER_DELTA`` (never across a segment boundary or a polyline vertex, finer
right at ``a``'s start, and graded from it where ``a`` stands just beyond ``delta`` of
another AGV or its path: :func:`_graded`), and each row gets the exact range of ``q`` that comes within
``delta`` of it (a line through a capsule). Rectangles that touch are one conflict (a
*group*, one decision). ``a`` first over a rectangle ``[p1, p2] x [q1, q2]`` means
``T_a(p2) + margin <= T_b(q1)``, ``b`` first ``T_b(q2) + margin <= T_a(p1)``: the follower
stays a row behind the point the leader has passed, not behind the whole shared stretch.

Times inside a segment are linear in its one speed, so the model is a mixed-integer
program with exact times (:func:`agvcoord.methods.milp.solve_geometry_milp`). To keep the order
search on difference constraints between boundary times (longest paths), a position inside
a segment is bounded through one of the segment's ends at top speed, both ways:

    restriction:  T(p) >= T(start) + (p - start) / v_max    (a reaching time)
                  T(p) <= T(end)   - (end - p) / v_max      (a leaving time)
    relaxation:   the other two ends

The restriction holds for every admissible speed (and any wait at the segment's start), so
its schedules are the model's, and it is exact at top speed: every AGV at its top speed
satisfies it exactly when the model does. The relaxation is kept by every schedule of the
model. A zone's ``slack`` shortens its restriction arc by the two top-speed times, its
``relax`` lengthens the relaxation's (:func:`agvcoord.solve.zones.relaxed`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.geometry.capsule import POSITION_TOL, blocks, capsule_ranges
from agvcoord.model.roadmap import nearest_on_pieces
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.capsule_table import CapsuleTable, capsule_table

#: Rows per ``delta`` of path: the follower keeps ``delta`` plus at most a row behind [-].
ROWS_PER_DELTA = 8
#: Rows at an AGV's start, each half the one after it, down to a row of
#: ``delta / (ROWS_PER_DELTA * 2**START_REFINEMENT)``: an AGV counts as inside a conflict at
#: time 0 only when it stands within ``delta`` plus that of the other's path.
START_REFINEMENT = 5
#: Rows are graded from the start of an AGV that stands less than this many rows beyond
#: ``delta`` of another AGV or its path (:func:`_graded`) [-].
CLOSE_ROWS = 2.0
#: How fast graded rows widen along the path: a row at ``x`` metres from the start is
#: ``excess / 2 + GRADE * x`` wide [-].
GRADE = 1.0 / 16
#: The narrowest graded row [m]: an AGV 1e-9 m beyond ``delta`` still gets a few hundred rows.
MIN_ROW = 1e-9
#: Ranges of one row closer than this are merged into one [m].
MERGE_TOL = 1e-6

Edges = list[tuple[int, int]]
#: ``(group, a position, b first position, b last position, slack a first, slack b first,
#: a from, a to, b from, b to, relaxed slack a first, relaxed slack b first)``: one zone (see
#: :func:`zone_rows`).
ZoneRow = tuple[int, int, int, int, float, float, float, float, float, float, float, float]


class _Table:
    """Straight pieces of the (vehicle, path position)s that may collide, in path coordinates
    (metres from where the vehicle stands), and the rows cut from them.

    A ``plain`` (vehicle, position) is a whole segment past the vehicle's start: its pieces
    and rows are the segment's in ``lib`` (:class:`CapsuleTable`), in the same order.
    """

    def __init__(
        self,
        snapshot: Snapshot,
        vehicle: np.ndarray,
        position: np.ndarray,
        width: float,
        lib: CapsuleTable,
        excess: np.ndarray | None = None,
    ) -> None:
        vehicles = snapshot.vehicles
        # how far each vehicle's rows are graded from its start (path coordinate [m]; 0: not)
        graded_to = np.zeros(len(vehicles))
        if excess is not None:
            close = excess < width * CLOSE_ROWS
            graded_to[close] = (width - excess[close] / 2) / GRADE
        self.boundaries = [np.concatenate(([0.0], np.cumsum(v.d))) for v in vehicles]
        # every vehicle's path positions in one flat array, the vehicles one after the other
        index = lib.pieces.index
        first = np.cumsum([0] + [len(v.path) for v in vehicles])[:-1]
        flat = first[vehicle] + position
        seg = np.fromiter((index[sid] for v in vehicles for sid in v.path), dtype=int)[flat]
        start_of = np.concatenate([bd[:-1] for bd in self.boundaries])
        base = start_of[flat]
        offset = np.where(position == 0, np.array([v.offset for v in vehicles])[vehicle], 0.0)
        self.segment = seg
        # a graded stretch has rows of its own, not the roadmap table's
        self.plain = (position > 0) & (base > POSITION_TOL) & (base >= graded_to[vehicle])
        n = len(vehicle)
        pieces = lib.pieces
        count = pieces.first[seg + 1] - pieces.first[seg]
        owner = np.repeat(np.arange(n), count)
        local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        j = pieces.first[seg][owner] + local
        lo = np.maximum(pieces.at[j], offset[owner])
        hi = pieces.at[j] + pieces.length[j]
        keep = hi - lo > POSITION_TOL
        owner, j, lo, hi = owner[keep], j[keep], lo[keep], hi[keep]
        # pieces: start point, direction, path coordinate of the start, length, owner
        self.unit = pieces.unit[j]
        self.start = pieces.start[j] + self.unit * (lo - pieces.at[j])[:, None]
        self.coord = base[owner] + (lo - offset[owner])
        self.length = hi - lo
        self.owner = owner
        self.piece_range = np.searchsorted(owner, np.arange(n + 1))
        # rows: pieces cut into equal parts no wider than ``width``, the first part of a
        # vehicle's path cut again into halves towards its start
        parts = np.maximum(1, np.ceil(self.length / width - 1e-9).astype(int))
        piece = np.repeat(np.arange(len(self.length)), parts)
        part = np.arange(int(parts.sum())) - np.repeat(np.cumsum(parts) - parts, parts)
        e1 = self.length[piece] * part / parts[piece]
        e2 = self.length[piece] * (part + 1) / parts[piece]
        graded = self.coord[piece] < graded_to[vehicle[owner[piece]]]
        if graded.any():
            assert excess is not None
            piece, e1, e2 = _graded(
                piece, e1, e2, graded, self.coord, self.length, excess[vehicle[owner]], width
            )
            graded = self.coord[piece] < graded_to[vehicle[owner[piece]]]
        at_start = (self.coord[piece] <= POSITION_TOL) & (e1 <= POSITION_TOL) & ~graded
        if at_start.any():
            halves = 2.0 ** -np.arange(START_REFINEMENT, -1, -1)  # 1/32 ... 1/2, 1
            extra_piece = np.repeat(piece[at_start], len(halves))
            extra_hi = (e2[at_start][:, None] * halves[None, :]).ravel()
            by_row = extra_hi.reshape(-1, len(halves))
            extra_lo = np.column_stack((np.zeros(len(by_row)), by_row[:, :-1])).ravel()
            piece = np.concatenate((piece[~at_start], extra_piece))
            e1 = np.concatenate((e1[~at_start], extra_lo))
            e2 = np.concatenate((e2[~at_start], extra_hi))
            # by piece, then along it: the halves come before the piece's other parts
            later = np.concatenate((np.ones(int((~at_start).sum()), dtype=int), 0 * extra_piece))
            order = np.argsort(2 * piece + later, kind="stable")
            piece, e1, e2 = piece[order], e1[order], e2[order]
        self.row_piece = piece
        self.row_start = self.start[piece] + self.unit[piece] * e1[:, None]
        self.row_unit = self.unit[piece]
        self.row_p1 = self.coord[piece] + e1
        self.row_p2 = self.coord[piece] + e2
        self.row_owner = owner[piece]
        self.row_range = np.searchsorted(self.row_owner, np.arange(n + 1))
        self.position = position
        self.vehicle = vehicle


def _graded(
    piece: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    graded: np.ndarray,
    coord: np.ndarray,
    length: np.ndarray,
    excess: np.ndarray,
    width: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of the pieces marked ``graded`` cut anew from their vehicle's start: at path
    coordinate ``x`` a row is ``excess / 2 + GRADE * x`` wide, up to ``width``, then the rest
    of the piece in equal parts of at most ``width``.

    Why: a row ``[p1, p2]`` of an AGV next to another AGV ``excess`` metres beyond ``delta``
    (a queue, a merge) asks the one ahead to have passed the row's far end before the other
    reaches the near one. A first row wider than ``excess`` made two AGVs just over ``delta``
    apart "in each other's way at time 0" (no schedule, claimed proven), and rows of
    ``delta / 8`` close to the start let a follower drive its first segment at about half its
    leader's speed. With these rows the first row never reaches the other AGV, and a follower
    may keep ``1 / (1 + GRADE)`` of its leader's speed; past ``(width - excess / 2) / GRADE``
    the rows are the usual ones.
    """
    keep = ~graded
    new_piece, new_e1, new_e2 = [piece[keep]], [e1[keep]], [e2[keep]]
    for pc in np.unique(piece[graded]).tolist():
        start, end = float(coord[pc]), float(coord[pc] + length[pc])
        first = max(float(excess[pc]) / 2, MIN_ROW)
        cuts = [start]
        x = start
        while x < end - POSITION_TOL:
            w = first + GRADE * x
            if w >= width:  # graded far enough: the rest in equal parts
                parts = max(1, int(np.ceil((end - x) / width - 1e-9)))
                cuts += list(x + (end - x) * np.arange(1, parts + 1) / parts)
                break
            x = min(x + w, end)
            cuts.append(x)
        cuts[-1] = end
        edges = np.asarray(cuts) - start
        new_piece.append(np.full(len(edges) - 1, pc))
        new_e1.append(edges[:-1])
        new_e2.append(edges[1:])
    piece, e1, e2 = np.concatenate(new_piece), np.concatenate(new_e1), np.concatenate(new_e2)
    order = np.lexsort((e1, piece))
    return piece[order], e1[order], e2[order]


def start_excess(snapshot: Snapshot) -> np.ndarray:
    """How far beyond ``delta`` each AGV stands from the nearest other AGV or from the nearest
    remaining path of another that does not already come within ``delta`` of it [m] (inf for
    an AGV alone).

    An AGV whose position is within ``delta`` of another's path is in that path's way at
    time 0 (a true conflict, decided by the zones); one just beyond ``delta`` of it, or of the
    other AGV itself, needs its rows graded (:func:`_graded`).
    """
    vehicles = snapshot.vehicles
    delta = snapshot.roadmap.delta
    n = len(vehicles)
    out = np.full(n, np.inf)
    if n < 2:
        return out
    segments = snapshot.roadmap.segments
    here = np.array([segments[v.path[0]].point_at(v.offset) for v in vehicles])
    gaps = np.hypot(*(here[:, None, :] - here[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    nearest = gaps.min(axis=1) - delta
    for b, v in enumerate(vehicles):
        # b's remaining path as straight pieces, the first cut where b stands
        points = [here[b]]
        first = segments[v.path[0]]
        points += [p for p, s in zip(first.points, first.cumulative, strict=True) if s > v.offset]
        for sid in v.path[1:]:
            points += list(segments[sid].points[1:])
        pts = np.asarray(points, dtype=float)
        clearance = nearest_on_pieces(here, pts[:-1], pts[1:])[1].min(axis=1) - delta
        clearance[b] = np.inf
        beyond = clearance > POSITION_TOL
        out[beyond] = np.minimum(out[beyond], clearance[beyond])
    return np.minimum(out, np.where(nearest > 0, nearest, np.inf))


def components(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The connected part of each of ``n`` nodes joined by the edges ``src[e] - dst[e]``,
    numbered in the order of their first node (as scipy's ``connected_components``).

    Every node takes the least label of its neighbours, then the label of its label until
    that is its own, and again until no label changes: each part ends up labelled by its
    first node. Rectangles touch only their neighbours in the next row, so it takes a few
    rounds, without building a sparse matrix.
    """
    label = np.arange(n)
    while True:
        least = np.minimum(label[src], label[dst])
        new = label.copy()
        np.minimum.at(new, src, least)
        np.minimum.at(new, dst, least)
        jumped = new[new]
        while not np.array_equal(jumped, new):
            new, jumped = jumped, jumped[jumped]
        if np.array_equal(new, label):
            break
        label = new
    first = label == np.arange(n)
    return (np.cumsum(first) - 1)[label]


Rectangles = tuple[
    "_Table", list[tuple[int, int]], np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]


def rectangles(
    snapshot: Snapshot,
    pairs: Mapping[tuple[int, int], Edges],
    deadline: Deadline | None = None,
) -> Rectangles | None:
    """Every rectangle of every pair of AGVs ``a < b``: ``(table, pairs, pair, row, q1, q2,
    group)``, one array entry per rectangle (``pairs[pair]`` is ``(a, b)``; the row's
    ``table.row_p1``/``row_p2`` on ``a``'s path, its position ``table.position[
    table.row_owner[row]]``; ``[q1, q2]`` on ``b``'s; ``group`` its connected part). None
    when no two paths come within ``delta``.

    All pairs at once: the rows of ``a``'s colliding path positions against the pieces of
    ``b``'s (``pairs`` says which positions may collide), the exact ranges, the rectangles
    per row (ranges of consecutive pieces that touch are one) and the connected parts.
    """
    delta = snapshot.roadmap.delta
    pair_keys = sorted(pairs)
    counts = [len(pairs[key]) for key in pair_keys]
    if not sum(counts):
        return None
    km = np.array([e for key in pair_keys for e in pairs[key]], dtype=int)
    edge_pair = np.repeat(np.arange(len(pair_keys)), counts)
    ab = np.array(pair_keys, dtype=int)[edge_pair]
    # (vehicle, position)s by number, in the order of vehicle, then position
    size = max(len(v.path) for v in snapshot.vehicles)
    fa, fb = ab[:, 0] * size + km[:, 0], ab[:, 1] * size + km[:, 1]
    needed = np.unique(np.concatenate((fa, fb)))
    sa, sb = np.searchsorted(needed, fa), np.searchsorted(needed, fb)
    width = delta / ROWS_PER_DELTA
    lib = capsule_table(snapshot.roadmap, width)
    table = _Table(snapshot, needed // size, needed % size, width, lib, start_excess(snapshot))
    if deadline is not None:
        deadline.require("zones")
    # Whole segments on both sides: the ranges of the roadmap's table, but for touches; the
    # others (an AGV's first segment, cut where it stands) and the touches computed here.
    plain = table.plain[sa] & table.plain[sb]
    known = np.flatnonzero(plain)
    ka, kb = sa[known], sb[known]
    found = lib.hits(zip(table.segment[ka].tolist(), table.segment[kb].tolist(), strict=True))
    each = np.repeat(np.arange(len(known)), [len(h) for h in found])
    cached = np.concatenate(found) if found else np.zeros((0, 5))
    k_ri = table.row_range[ka][each] + cached[:, 0].astype(int)
    k_pi = table.piece_range[kb][each] + cached[:, 1].astype(int)
    touch = cached[:, 4] > 0
    fresh = np.flatnonzero(~plain)
    ri, pi, block = blocks(
        table.row_range[sa[fresh]],
        table.row_range[sa[fresh] + 1] - table.row_range[sa[fresh]],
        table.piece_range[sb[fresh]],
        table.piece_range[sb[fresh] + 1] - table.piece_range[sb[fresh]],
    )
    ri = np.concatenate((ri, k_ri[touch]))
    pi = np.concatenate((pi, k_pi[touch]))
    edge = np.concatenate((fresh[block], known[each[touch]]))
    t_lo, t_hi = capsule_ranges(
        table.row_start[ri],
        table.row_unit[ri],
        table.row_p2[ri] - table.row_p1[ri],
        table.start[pi],
        table.unit[pi],
        table.length[pi],
        delta,
    )
    hit = t_lo <= t_hi
    whole = ~touch
    ri = np.concatenate((ri[hit], k_ri[whole]))
    pi = np.concatenate((pi[hit], k_pi[whole]))
    edge = np.concatenate((edge[hit], known[each[whole]]))
    t_lo = np.concatenate((t_lo[hit], cached[whole, 2]))
    t_hi = np.concatenate((t_hi[hit], cached[whole, 3]))
    if not len(ri):
        return None
    pair = edge_pair[edge]
    q1, q2 = table.coord[pi] + t_lo, table.coord[pi] + t_hi
    if deadline is not None:
        deadline.require("zones")
    # Per pair and row, the ranges in order along b's path, merged where they touch: a
    # running maximum of their ends per row (the rows shifted apart, so that one running
    # maximum serves all; the shift costs a few nanometres, and ranges closer than
    # MERGE_TOL are merged, which only makes a rectangle cover a little more).
    n_rows = len(table.row_p1)
    cell = pair.astype(np.int64) * n_rows + ri
    # in a row, b's ranges lie in the order of its pieces
    order = np.argsort(cell * len(table.length) + pi, kind="stable")
    cell, q1, q2, ri, pair = cell[order], q1[order], q2[order], ri[order], pair[order]
    first_of_cell = np.concatenate(([True], cell[1:] != cell[:-1]))
    rank = np.cumsum(first_of_cell) - 1
    shift = rank * (float(max(bd[-1] for bd in table.boundaries)) + 1.0)
    reach = np.maximum.accumulate(q2 + shift)
    new = first_of_cell.copy()
    new[1:] |= q1[1:] + shift[1:] > reach[:-1] + MERGE_TOL
    item = np.cumsum(new) - 1
    count = int(item[-1]) + 1
    i_cell, i_row, i_pair, i_q1 = cell[new], ri[new], pair[new], q1[new]
    i_q2 = np.full(count, -np.inf)
    np.maximum.at(i_q2, item, q2)
    # Rectangles in consecutive, contiguous rows of one vehicle whose ranges meet touch.
    nxt = np.minimum(i_row + 1, n_rows - 1)
    contiguous = (
        (i_row + 1 < n_rows)
        & (table.row_owner[nxt] >= 0)
        & (table.vehicle[table.row_owner[nxt]] == table.vehicle[table.row_owner[i_row]])
        & (np.abs(table.row_p1[nxt] - table.row_p2[i_row]) <= POSITION_TOL)
    )
    lo = np.searchsorted(i_cell, i_cell + 1, side="left")
    hi = np.searchsorted(i_cell, i_cell + 1, side="right")
    span = np.where(contiguous, hi - lo, 0)
    src = np.repeat(np.arange(count), span)
    dst = np.repeat(lo, span) + (
        np.arange(int(span.sum())) - np.repeat(np.cumsum(span) - span, span)
    )
    touch = (i_q1[dst] <= i_q2[src] + POSITION_TOL) & (i_q1[src] <= i_q2[dst] + POSITION_TOL)
    group = components(count, src[touch], dst[touch])
    return table, pair_keys, i_pair, i_row, i_q1, i_q2, group


def zone_rows(
    snapshot: Snapshot,
    table: _Table,
    pair_keys: list[tuple[int, int]],
    i_pair: np.ndarray,
    i_row: np.ndarray,
    q1: np.ndarray,
    q2: np.ndarray,
    group: np.ndarray,
) -> list[tuple[int, int, ZoneRow]]:
    """The rectangles as zones: one per connected part, ``a`` segment and ``b`` segments."""
    vehicles = snapshot.vehicles
    keys = np.asarray(pair_keys, dtype=int)
    a, b = keys[i_pair, 0], keys[i_pair, 1]
    owner = table.row_owner[i_row]
    seg = table.position[owner]
    p1, p2 = table.row_p1[i_row], table.row_p2[i_row]
    # b's segment of q1 and of q2, through one sorted array of every vehicle's boundaries
    # shifted apart by vehicle
    lengths = np.array([bd[-1] for bd in table.boundaries])
    shift = np.concatenate(([0.0], np.cumsum(lengths + 1.0)))[:-1]
    flat = np.concatenate([bd + s for bd, s in zip(table.boundaries, shift, strict=True)])
    first = np.concatenate(([0], np.cumsum([len(bd) for bd in table.boundaries])))[:-1]
    n_seg = np.array([len(v.d) for v in vehicles], dtype=int)
    k_lo = np.searchsorted(flat, q1 + shift[b] + POSITION_TOL, side="right") - 1 - first[b]
    k_hi = np.searchsorted(flat, q2 + shift[b] - POSITION_TOL, side="left") - 1 - first[b]
    k_lo = np.clip(k_lo, 0, n_seg[b] - 1)
    k_hi = np.clip(np.maximum(k_hi, k_lo), 0, n_seg[b] - 1)
    bound_a = flat[first[a] + seg], flat[first[a] + seg + 1]
    s_a0, s_a1 = bound_a[0] - shift[a], bound_a[1] - shift[a]
    s_b_lo = flat[first[b] + k_lo] - shift[b]
    s_b_hi = flat[first[b] + k_hi + 1] - shift[b]
    v_max = np.concatenate([v.v_max for v in vehicles])
    seg_first = np.concatenate(([0], np.cumsum(n_seg)))[:-1]
    va = v_max[seg_first[a] + seg]
    vb_lo = v_max[seg_first[b] + k_lo]
    vb_hi = v_max[seg_first[b] + k_hi]
    # a first: T_a(p2) <= T_a(end of l) - (end - p2) / v_max; T_b(q1) >= T_b(start of k_lo) + ..
    slack_a = np.maximum(s_a1 - p2, 0.0) / va + np.maximum(q1 - s_b_lo, 0.0) / vb_lo
    # b first: T_b(q2) <= T_b(end of k_hi) - ...; T_a(p1) >= T_a(start of l) + ...
    slack_b = np.maximum(s_b_hi - q2, 0.0) / vb_hi + np.maximum(p1 - s_a0, 0.0) / va
    # The relaxation, through the other ends: a first needs at least
    # T_a(start of l) + (p2 - start) / v_max + margin <= T_b(end of k_lo) - (end - q1) / v_max
    # (an arc from a's boundary l to b's boundary k_lo + 1, longer than the margin), b first
    # T_b(start of k_hi) + (q2 - start) / v_max + margin <= T_a(end of l) - (end - p1) / v_max.
    s_b_lo_end = flat[first[b] + k_lo + 1] - shift[b]
    s_b_hi_start = flat[first[b] + k_hi] - shift[b]
    relax_a = -(np.maximum(p2 - s_a0, 0.0) / va + np.maximum(s_b_lo_end - q1, 0.0) / vb_lo)
    relax_b = -(np.maximum(q2 - s_b_hi_start, 0.0) / vb_hi + np.maximum(s_a1 - p1, 0.0) / va)
    # merge rectangles of one part, a segment and b segments
    size = int(max(len(v.d) for v in vehicles)) + 1
    order = np.argsort(((group * size + seg) * size + k_lo) * size + k_hi, kind="stable")
    g, seg, k_lo, k_hi = group[order], seg[order], k_lo[order], k_hi[order]
    starts = np.flatnonzero(
        np.concatenate(
            (
                [True],
                (g[1:] != g[:-1])
                | (seg[1:] != seg[:-1])
                | (k_lo[1:] != k_lo[:-1])
                | (k_hi[1:] != k_hi[:-1]),
            )
        )
    )
    least = np.minimum.reduceat
    most = np.maximum.reduceat
    out_a, out_b = a[order][starts], b[order][starts]
    fields = (
        g[starts],
        seg[starts],
        k_lo[starts],
        k_hi[starts],
        least(slack_a[order], starts),
        least(slack_b[order], starts),
        least(p1[order], starts),
        most(p2[order], starts),
        least(q1[order], starts),
        most(q2[order], starts),
        least(relax_a[order], starts),
        least(relax_b[order], starts),
    )
    # in the order of the pair, then of the row's first four fields: the groups are numbered
    # by their first rectangle, and rectangles are in the order of their pair
    rows = zip(*(f.tolist() for f in fields), strict=True)
    return list(zip(out_a.tolist(), out_b.tolist(), rows, strict=True))


def passing_times(
    snapshot: Snapshot,
    who: np.ndarray,
    p: np.ndarray,
    times: list[np.ndarray],
    waits: list[np.ndarray],
    leaving: bool,
) -> np.ndarray:
    """When AGV ``who[n]`` passes position ``p[n]`` of its path in a schedule [s].

    ``times`` are each AGV's boundary times, ``waits`` its waits at each segment's start [s].
    Inside a segment the time is linear in its one speed and the drive starts after the
    wait: ``T(p) = T(k) + w_k + (p - start) (T(k+1) - T(k) - w_k) / d_k``. As in the
    program with exact times (:func:`agvcoord.methods.milp.solve_geometry_milp`), a point
    is left (``leaving``) when the AGV drives past it, and reached when it first gets there:
    a segment's start is reached at its boundary time, before any wait.
    """
    vehicles = snapshot.vehicles
    out = np.zeros(len(p))
    for i in np.unique(who).tolist():
        mine = np.flatnonzero(who == i)
        d, t = vehicles[i].d, times[i]
        w = np.asarray(waits[i], dtype=float)
        at = np.concatenate(([0.0], np.cumsum(d)))
        pi = p[mine]
        tol = -POSITION_TOL if leaving else POSITION_TOL
        k = np.clip(np.searchsorted(at, pi + tol, side="right") - 1, 0, len(d) - 1)
        inside = np.maximum(pi - at[k], 0.0)
        drive = (t[k + 1] - t[k] - w[k]) / d[k]
        waited = w[k] if leaving else np.where(inside > POSITION_TOL, w[k], 0.0)
        out[mine] = t[k] + waited + inside * drive
    return out


def row_slacks(
    snapshot: Snapshot, rects: Rectangles, times: list[np.ndarray], waits: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Per rectangle ``[p1, p2] x [q1, q2]`` of :func:`rectangles`, the time from the first
    leaving its side to the second reaching its own, with ``a`` first (``T_b(q1) -
    T_a(p2)``) and with ``b`` first (``T_a(p1) - T_b(q2)``) [s]: how late the first may run
    before the order binds (:func:`passing_times`). A schedule of the model keeps the order's
    one at least the time margin; the other way round is then negative.
    """
    table, pair_keys, i_pair, i_row, q1, q2, _ = rects
    keys = np.asarray(pair_keys, dtype=int).reshape(-1, 2)
    a, b = keys[i_pair, 0], keys[i_pair, 1]
    p1, p2 = table.row_p1[i_row], table.row_p2[i_row]
    a_first = passing_times(snapshot, b, q1, times, waits, False) - passing_times(
        snapshot, a, p2, times, waits, True
    )
    b_first = passing_times(snapshot, a, p1, times, waits, False) - passing_times(
        snapshot, b, q2, times, waits, True
    )
    return a_first, b_first
