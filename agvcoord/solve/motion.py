"""The motion of AGVs along their paths in time, and the exact distance of two.

Between consecutive breakpoints (segment or polyline vertices, start or end of a wait) every
AGV moves on a straight piece at constant velocity, so the distance of two AGVs is the norm of
a vector linear in time and its minimum on the interval is found in closed form: exact, not
sampled. Many motions are kept in flat arrays (:class:`Motions`), so that the distances of
all pairs are computed at once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from agvcoord.model.snapshot import Snapshot, Vehicle


@dataclass
class Motion:
    """Piecewise linear motion: position ``p0[k] + (p1[k] - p0[k]) (t - t0[k]) / (t1[k] - t0[k])``."""

    t0: np.ndarray
    t1: np.ndarray
    p0: np.ndarray
    p1: np.ndarray

    def end_time(self) -> float:
        return float(self.t1[-1]) if len(self.t1) else 0.0

    def bounding_box(self) -> np.ndarray:
        """``[xmin, ymin, xmax, ymax]`` of every position the motion takes [m]."""
        return Motions.of([self]).bounding_boxes()[0]

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Positions at many times, shape ``(len(times), 2)``; clamped outside the motion."""
        times = np.asarray(times, dtype=float)
        return Motions.of([self]).positions(np.zeros(len(times), dtype=np.int64), times)


@dataclass
class Motions:
    """Many :class:`Motion` in flat arrays: motion ``i`` is the pieces
    ``bounds[i]:bounds[i + 1]``, so that the separation check runs on all at once."""

    t0: np.ndarray
    t1: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    bounds: np.ndarray

    @classmethod
    def of(cls, motions: list[Motion]) -> Motions:
        sizes = [len(m.t0) for m in motions]
        empty = np.zeros(0)
        return cls(
            np.concatenate([empty, *(np.asarray(m.t0, dtype=float) for m in motions)]),
            np.concatenate([empty, *(np.asarray(m.t1, dtype=float) for m in motions)]),
            np.concatenate([np.asarray(m.p0, dtype=float).reshape(-1, 2) for m in motions])
            if motions
            else np.zeros((0, 2)),
            np.concatenate([np.asarray(m.p1, dtype=float).reshape(-1, 2) for m in motions])
            if motions
            else np.zeros((0, 2)),
            np.concatenate(([0], np.cumsum(sizes))).astype(np.int64),
        )

    def __len__(self) -> int:
        return len(self.bounds) - 1

    def motion(self, i: int) -> Motion:
        lo, hi = self.bounds[i], self.bounds[i + 1]
        return Motion(self.t0[lo:hi], self.t1[lo:hi], self.p0[lo:hi], self.p1[lo:hi])

    def end_times(self) -> np.ndarray:
        """:meth:`Motion.end_time` of each [s]."""
        lo, hi = self.bounds[:-1], self.bounds[1:]
        ends = np.zeros(len(self))
        some = hi > lo
        ends[some] = self.t1[hi[some] - 1]
        return ends

    def bounding_boxes(self) -> np.ndarray:
        """:meth:`Motion.bounding_box` of each, shape ``(n, 4)`` [m]."""
        boxes = np.tile([np.inf, np.inf, -np.inf, -np.inf], (len(self), 1))
        lo, hi = self.bounds[:-1], self.bounds[1:]
        some = hi > lo
        if some.any():
            starts = lo[some]
            low = np.minimum(self.p0, self.p1)
            high = np.maximum(self.p0, self.p1)
            boxes[some, :2] = np.minimum.reduceat(low, starts, axis=0)
            boxes[some, 2:] = np.maximum.reduceat(high, starts, axis=0)
        return boxes

    @functools.cached_property
    def breakpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """The times where a piece of each starts or ends, sorted and without repeats, and
        their bounds (motion ``i``'s are ``times[bounds[i]:bounds[i + 1]]``) [s]."""
        owner = np.repeat(np.arange(len(self)), np.diff(self.bounds))
        times = np.concatenate((self.t0, self.t1))
        owner = np.concatenate((owner, owner))
        order = np.lexsort((times, owner))
        times, owner = times[order], owner[order]
        new = np.ones(len(times), dtype=bool)
        new[1:] = (owner[1:] != owner[:-1]) | (times[1:] != times[:-1])
        times, owner = times[new], owner[new]
        return times, np.searchsorted(owner, np.arange(len(self) + 1))

    def positions(self, owner: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The position of motion ``owner[k]`` at ``times[k]`` for every ``k``, shape
        ``(len(times), 2)``; clamped outside the motion, ``(0, 0)`` for a motion without
        pieces [m]."""
        out = np.zeros((len(times), 2))
        order = np.argsort(owner, kind="stable")
        cuts = np.searchsorted(owner[order], np.arange(len(self) + 1))
        for i in np.flatnonzero(np.diff(cuts)).tolist():
            lo, hi = self.bounds[i], self.bounds[i + 1]
            if hi == lo:
                continue
            knots_t = np.concatenate((self.t0[lo : lo + 1], self.t1[lo:hi]))
            knots = np.concatenate((self.p0[lo : lo + 1], self.p1[lo:hi]))
            at = order[cuts[i] : cuts[i + 1]]
            out[at, 0] = np.interp(times[at], knots_t, knots[:, 0])
            out[at, 1] = np.interp(times[at], knots_t, knots[:, 1])
        return out


def motion_of(
    snapshot: Snapshot, vehicle: Vehicle, enter: np.ndarray, wait: np.ndarray, exit_: np.ndarray
) -> Motion:
    """Motion of one AGV from its stated per-segment times (waits at the segment start)."""
    return motions_of(snapshot, [vehicle], enter, wait, exit_).motion(0)


def motions_of(
    snapshot: Snapshot,
    vehicles: list[Vehicle],
    enter: np.ndarray,
    wait: np.ndarray,
    exit_: np.ndarray,
) -> Motions:
    """The motions of many AGVs from their stated per-segment times, computed at once:
    ``enter``, ``wait`` and ``exit_`` hold those of every segment of the first AGV's path,
    then of the second's, ... [s].

    On each segment an AGV stands at its start for its wait, then drives at constant speed
    through the vertices still ahead of it: one piece per wait and per straight stretch.
    """
    segments = snapshot.roadmap.segments
    arcs: list[np.ndarray] = []  # arc length of each vertex ahead, per segment [m]
    points: list[np.ndarray] = []
    lengths: list[float] = []
    starts: list[float] = []  # where each segment's motion starts [m]
    for vehicle in vehicles:
        path = [segments[sid] for sid in vehicle.path]
        first = path[0]
        s0 = vehicle.offset
        if s0 == 0.0:
            # every vertex is ahead (the arc lengths of a segment start at 0 and grow)
            arcs.append(first.cumulative)
            points.append(first.points)
        else:
            ahead = first.cumulative > s0
            arcs.append(np.concatenate(([s0], first.cumulative[ahead])))
            points.append(np.concatenate((first.point_at(s0)[None], first.points[ahead])))
        starts.append(s0)
        lengths.append(first.length)
        for seg in path[1:]:
            arcs.append(seg.cumulative)
            points.append(seg.points)
            starts.append(0.0)
            lengths.append(seg.length)
    counts = np.array([len(s) for s in arcs])
    s_start = np.array(starts)
    length = np.array(lengths) - s_start
    move_start = enter + wait
    duration = exit_ - move_start
    times = np.repeat(move_start, counts) + np.repeat(duration, counts) * (
        np.concatenate(arcs) - np.repeat(s_start, counts)
    ) / np.repeat(length, counts)
    knots = np.concatenate(points)
    # A wait is a piece that stands at the segment's start, from its enter to its drive-off.
    waits = wait > 0
    first_knot = np.cumsum(counts) - counts
    at = first_knot[waits]
    times = np.insert(times, at, enter[waits])
    knots = np.insert(knots, at, knots[at], axis=0)
    counts = counts + waits
    # Pieces join consecutive knots of one segment.
    starts_piece = np.ones(len(times), dtype=bool)
    starts_piece[np.cumsum(counts) - 1] = False
    i0 = np.flatnonzero(starts_piece)
    per_vehicle = np.add.reduceat(counts - 1, np.cumsum([0, *(len(v.path) for v in vehicles)])[:-1])
    return Motions(
        times[i0],
        times[i0 + 1],
        knots[i0],
        knots[i0 + 1],
        np.concatenate(([0], np.cumsum(per_vehicle))).astype(np.int64),
    )


def min_distance(a: Motion, b: Motion) -> tuple[float, float]:
    """Smallest distance of two motions while both exist, and when it happens [m], [s]
    (:func:`min_distances`)."""
    gaps, when = min_distances(Motions.of([a, b]), np.array([[0, 1]]))
    return float(gaps[0]), float(when[0])


def ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(s, s + c) for s, c in zip(starts, counts)])``."""
    total = int(counts.sum())
    shift = np.repeat(starts - (np.cumsum(counts) - counts), counts)
    return shift + np.arange(total)


def min_distances(motions: Motions, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest distance of the motions ``a`` and ``b`` of each row of ``pairs`` while both
    exist, and when it happens [m], [s]; every pair at once.

    Between consecutive breakpoints of either motion both move linearly, so the relative
    position is ``r0 + w u`` for ``u`` in ``[0, 1]`` and its smallest norm is at
    ``u = clip(-r0.w / w.w)``: exact, and vectorised over all intervals of all pairs. Of
    equally close instants of a pair the first counts.
    """
    n = len(pairs)
    gaps, when = np.full(n, np.inf), np.zeros(n)
    if n == 0:
        return gaps, when
    a, b = pairs[:, 0], pairs[:, 1]
    horizon = np.minimum(*motions.end_times()[pairs].T)
    breaks, bounds = motions.breakpoints
    count_a, count_b = bounds[a + 1] - bounds[a], bounds[b + 1] - bounds[b]
    index = np.arange(n)
    # Every pair's instants: 0, its horizon and the breakpoints of both, within [0, horizon].
    times = np.concatenate(
        (
            np.zeros(n),
            horizon,
            breaks[ranges(bounds[a], count_a)],
            breaks[ranges(bounds[b], count_b)],
        )
    )
    pair = np.concatenate((index, index, np.repeat(index, count_a), np.repeat(index, count_b)))
    keep = (times >= 0.0) & (times <= horizon[pair])
    times, pair = times[keep], pair[keep]
    order = np.lexsort((times, pair))
    times, pair = times[order], pair[order]
    new = np.ones(len(times), dtype=bool)
    new[1:] = (pair[1:] != pair[:-1]) | (times[1:] != times[:-1])
    times, pair = times[new], pair[new]
    r = motions.positions(np.concatenate((a[pair], b[pair])), np.concatenate((times, times)))
    r = r[: len(times)] - r[len(times) :]
    # An instant alone: both exist at time 0 only.
    alone = np.flatnonzero(np.bincount(pair, minlength=n) == 1)
    for p in alone.tolist():
        gaps[p] = float(np.linalg.norm(r[np.searchsorted(pair, p)]))
    j = np.flatnonzero(pair[1:] == pair[:-1])  # the intervals [times[j], times[j + 1]]
    if len(j) == 0:
        return gaps, when
    r0, w = r[j], r[j + 1] - r[j]
    ww = np.einsum("ij,ij->i", w, w)
    rw = np.einsum("ij,ij->i", r0, w)
    u = np.where(ww > 0, np.clip(-rw / np.where(ww > 0, ww, 1.0), 0.0, 1.0), 0.0)
    near = np.linalg.norm(r0 + w * u[:, None], axis=1)
    # The first smallest of each pair's intervals (a NaN first, as argmin has it).
    owner = pair[j]
    key = np.where(np.isnan(near), -np.inf, near)
    first = np.flatnonzero(np.concatenate(([True], owner[1:] != owner[:-1])))
    least = np.repeat(np.minimum.reduceat(key, first), np.diff(np.append(first, len(j))))
    hits = np.flatnonzero(key == least)
    hits = hits[np.concatenate(([True], owner[hits[1:]] != owner[hits[:-1]]))]
    k, p = j[hits], owner[hits]
    gaps[p] = near[hits]
    when[p] = times[k] + (times[k + 1] - times[k]) * u[hits]
    return gaps, when
