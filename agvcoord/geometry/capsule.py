"""Where a straight piece of path comes within a distance of another: capsules.

The points within ``r`` of a straight piece form a capsule (a rectangle and two half discs).
The exact conflict geometry (:mod:`agvcoord.solve.conflicts`) and the intersection areas of
:mod:`agvcoord.geometry.parts` both ask which part of one piece lies in the capsule of another.
"""

from __future__ import annotations

import numpy as np

from agvcoord.model.roadmap import Roadmap

#: Arc length below which two positions are the same [m].
POSITION_TOL = 1e-9


class Pieces:
    """The straight pieces of every segment of a roadmap, flat: piece ``j`` of segment ``s``
    is row ``first[s] + j``, with its start point, unit direction, start arc length on the
    segment and length (pieces shorter than :data:`POSITION_TOL` left out)."""

    def __init__(self, roadmap: Roadmap) -> None:
        segments = list(roadmap.segments.values())
        self.index = {sid: i for i, sid in enumerate(roadmap.segments)}
        if not segments:
            self.start, self.unit = np.zeros((0, 2)), np.zeros((0, 2))
            self.at, self.length = np.zeros(0), np.zeros(0)
            self.first = np.zeros(1, dtype=int)
            return
        # Every segment's vertices and arc lengths in one array; a piece runs from each
        # vertex to the next one of the same segment.
        points = np.concatenate([seg.points for seg in segments])
        cumulative = np.concatenate([seg.cumulative for seg in segments])
        sizes = np.fromiter((len(seg.points) for seg in segments), dtype=int, count=len(segments))
        ends = np.cumsum(sizes)
        owner = np.repeat(np.arange(len(segments)), sizes - 1)
        head = np.delete(np.arange(len(points)), ends - 1)  # every vertex but a segment's last
        span = cumulative[head + 1] - cumulative[head]
        keep = span > POSITION_TOL
        head, span, owner = head[keep], span[keep], owner[keep]
        self.start = points[head]
        self.unit = (points[head + 1] - points[head]) / span[:, None]
        self.at = cumulative[head]
        self.length = span
        self.first = np.searchsorted(owner, np.arange(len(segments) + 1))


def _interval(
    lo: np.ndarray | float, hi: np.ndarray | float, f0: np.ndarray, f1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The ``t`` with ``lo <= f0 + t f1 <= hi``, as ``[t_lo, t_hi]`` (empty: ``t_lo > t_hi``)."""
    flat = np.abs(f1) < 1e-12
    safe = np.where(flat, 1.0, f1)
    a, b = (lo - f0) / safe, (hi - f0) / safe
    t_lo, t_hi = np.minimum(a, b), np.maximum(a, b)
    if flat.any():
        inside = (f0 >= lo) & (f0 <= hi)
        t_lo[flat] = np.where(inside, -np.inf, np.inf)[flat]
        t_hi[flat] = np.where(inside, np.inf, -np.inf)[flat]
    return t_lo, t_hi


def _disc(
    dx: np.ndarray, dy: np.ndarray, vx: np.ndarray, vy: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """The ``t`` with ``|d + t v| <= r`` for unit ``v``, empty as ``(inf, -inf)``."""
    beta = vx * dx + vy * dy
    disc = beta * beta - ((dx * dx + dy * dy) - r * r)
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
    ux, uy = a_unit[:, 0], a_unit[:, 1]
    vx, vy = b_unit[:, 0], b_unit[:, 1]
    dx, dy = b_start[:, 0] - a_start[:, 0], b_start[:, 1] - a_start[:, 1]
    lo1, hi1 = _disc(dx, dy, vx, vy, r)
    ex, ey = (
        b_start[:, 0] - (a_start[:, 0] + ux * a_len),
        b_start[:, 1] - (a_start[:, 1] + uy * a_len),
    )
    lo2, hi2 = _disc(ex, ey, vx, vy, r)
    x_lo, x_hi = _interval(0.0, a_len, ux * dx + uy * dy, ux * vx + uy * vy)
    y_lo, y_hi = _interval(-r, r, -uy * dx + ux * dy, -uy * vx + ux * vy)
    s_lo, s_hi = np.maximum(x_lo, y_lo), np.minimum(x_hi, y_hi)
    # the hull of the three, each left out where it is empty
    t_lo = np.minimum(lo1, lo2)  # an empty disc is (inf, -inf) already
    t_hi = np.maximum(hi1, hi2)
    side = s_lo <= s_hi
    t_lo = np.where(side, np.minimum(t_lo, s_lo), t_lo)
    t_hi = np.where(side, np.maximum(t_hi, s_hi), t_hi)
    return np.maximum(t_lo, 0.0), np.minimum(t_hi, b_len)


def blocks(
    first_a: np.ndarray, count_a: np.ndarray, first_b: np.ndarray, count_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ``(i, j)`` of the blocks ``first_a[e] + [0, count_a[e])`` x ``first_b[e] + ...``,
    with the block ``e`` of each."""
    size = count_a * count_b
    block = np.repeat(np.arange(len(size)), size)
    local = np.arange(int(size.sum())) - np.repeat(np.cumsum(size) - size, size)
    return first_a[block] + local // count_b[block], first_b[block] + local % count_b[block], block
