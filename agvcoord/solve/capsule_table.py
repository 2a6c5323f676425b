"""What the ``geometry`` conflicts of a roadmap need of the roadmap alone, found once per roadmap.

A stream solves thousands of snapshots on one roadmap, and most of the exact geometry
(:mod:`agvcoord.solve.conflicts`) of each is the same from one to the next: a path position
past an AGV's start is a whole segment, cut into the same rows every time, and a row of
segment ``s`` meets the capsules of the pieces of segment ``t`` in the same ranges whoever
drives them. :class:`CapsuleTable` keeps the straight pieces, every segment's rows and, per
ordered pair of segments asked for so far, the ranges of ``t``'s pieces within ``delta`` of
``s``'s rows; :func:`capsule_table` keeps one table per roadmap content, delta and row width.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable

import numpy as np

from agvcoord.geometry.capsule import POSITION_TOL, Pieces, blocks, capsule_ranges
from agvcoord.model.roadmap import Roadmap

#: Roadmaps whose tables are kept (the least recently used one goes first).
TABLES_KEPT = 8

#: A range shorter than this (or empty by less) is a touch [m]: whether it is one, and where,
#: turns on the last bits of the row's length, which the table's rows have a little apart from
#: a path's (theirs is a difference of path coordinates), so it is computed again per path.
TOUCH_TOL = 1e-5

#: ``(row of s, piece of t, t_lo, t_hi, touch)`` of every range that is not empty or is a
#: touch (``touch`` 1: see :data:`TOUCH_TOL`), the row and piece counted from the segment's
#: first; one array per ordered pair of segments.
Hits = np.ndarray


def _csr(owner: np.ndarray, n: int) -> np.ndarray:
    """``first`` with the items of owner ``s`` at ``first[s]:first[s + 1]`` (owner sorted)."""
    return np.searchsorted(owner, np.arange(n + 1))


class CapsuleTable:
    """The pieces and rows of every segment of a roadmap as a path position past an AGV's
    start has them, and the capsule ranges between them, per pair of segments on demand.

    ``start``/``unit``/``length`` are the pieces of segment ``s`` at ``piece_first[s]:
    piece_first[s + 1]``, ``row_start``/``row_unit``/``row_length`` its rows at
    ``row_first[s]:row_first[s + 1]`` (no row wider than ``width``), both exactly as
    :class:`agvcoord.solve.conflicts._Table` cuts a whole segment of a path.
    """

    def __init__(self, roadmap: Roadmap, width: float) -> None:
        self.pieces = lib = Pieces(roadmap)
        self.delta = roadmap.delta
        n = len(roadmap.segments)
        owner = np.repeat(np.arange(n), np.diff(lib.first))
        # the arithmetic of a path position that starts at the segment's start
        lo = np.maximum(lib.at, 0.0)
        hi = lib.at + lib.length
        keep = hi - lo > POSITION_TOL
        self.start = (lib.start + lib.unit * (lo - lib.at)[:, None])[keep]
        self.unit = lib.unit[keep]
        self.length = (hi - lo)[keep]
        self.piece_first = _csr(owner[keep], n)
        parts = np.maximum(1, np.ceil(self.length / width - 1e-9).astype(int))
        piece = np.repeat(np.arange(len(self.length)), parts)
        part = np.arange(int(parts.sum())) - np.repeat(np.cumsum(parts) - parts, parts)
        e1 = self.length[piece] * part / parts[piece]
        e2 = self.length[piece] * (part + 1) / parts[piece]
        self.row_start = self.start[piece] + self.unit[piece] * e1[:, None]
        self.row_unit = self.unit[piece]
        self.row_length = e2 - e1
        self.row_first = _csr(owner[keep][piece], n)
        self._hits: dict[tuple[int, int], Hits] = {}

    def hits(self, pairs: Iterable[tuple[int, int]]) -> list[Hits]:
        """The ranges (:data:`Hits`) of every ordered pair ``(s, t)`` of segment indices, those
        not asked for before computed now, all in one pass."""
        pairs = list(pairs)
        known = self._hits
        try:
            return [known[p] for p in pairs]
        except KeyError:  # the first snapshots of a roadmap
            self._compute(sorted({p for p in pairs if p not in known}))
            return [known[p] for p in pairs]

    def _compute(self, missing: list[tuple[int, int]]) -> None:
        s = np.array([p[0] for p in missing], dtype=int)
        t = np.array([p[1] for p in missing], dtype=int)
        ri, pi, block = blocks(
            self.row_first[s],
            self.row_first[s + 1] - self.row_first[s],
            self.piece_first[t],
            self.piece_first[t + 1] - self.piece_first[t],
        )
        t_lo, t_hi = capsule_ranges(
            self.row_start[ri],
            self.row_unit[ri],
            self.row_length[ri],
            self.start[pi],
            self.unit[pi],
            self.length[pi],
            self.delta,
        )
        touch = np.abs(t_hi - t_lo) < TOUCH_TOL
        hit = (t_lo <= t_hi) | touch
        found = np.column_stack(
            (
                ri - self.row_first[s][block],
                pi - self.piece_first[t][block],
                t_lo,
                t_hi,
                touch,
            )
        )[hit]
        cut = np.searchsorted(block[hit], np.arange(len(missing) + 1))
        for n, pair in enumerate(missing):
            self._hits[pair] = found[cut[n] : cut[n + 1]]


_TABLES: OrderedDict[tuple[str, float, float, int], CapsuleTable] = OrderedDict()


def capsule_table(roadmap: Roadmap, width: float) -> CapsuleTable:
    """The :class:`CapsuleTable` of a roadmap and row width, kept for the next snapshot.

    Keyed by content (hash, ``delta``, width and segment count): a copy of a roadmap with a
    larger ``delta`` (the simulation's plans) or fewer segments has a table of its own.
    """
    key = (roadmap.content_hash, roadmap.delta, width, len(roadmap.segments))
    table = _TABLES.get(key)
    if table is None:
        table = CapsuleTable(roadmap, width)
        _TABLES[key] = table
        while len(_TABLES) > TABLES_KEPT:
            _TABLES.popitem(last=False)
    else:
        _TABLES.move_to_end(key)
    return table
