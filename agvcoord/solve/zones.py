"""Conflict zones between pairs of AGVs (docs/format.md section 1; paper eqs. 13-14).

For AGVs ``i`` and ``j``, the path positions of both are the nodes of a bipartite graph with an
edge wherever segment ``k`` of ``i`` and segment ``l`` of ``j`` are the same segment or collide.
Each connected component is a conflict zone. In it ``i`` occupies the time window from entering
its first zone segment to leaving its last one (the paper's ``Omega_ij``), and likewise ``j``;
the two windows must be disjoint (eq. 14), so one of the two goes first.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from agvcoord.deadline import Deadline
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.options import DEFAULT_ZONE_MODEL, ZONE_MODELS

if TYPE_CHECKING:
    from agvcoord.solve.conflicts import Rectangles


@dataclass(frozen=True)
class Zone:
    """A conflict zone of vehicles ``a < b`` (indices into ``snapshot.vehicles``).

    ``a_positions``/``b_positions`` are the path positions of each inside the zone. A vehicle's
    window starts at the boundary ``first`` (entering that position) and ends at boundary
    ``last + 1`` (leaving that position).

    The ``geometry`` model (:mod:`agvcoord.solve.conflicts`) adds what whole segments do not say:
    ``slack_a``/``slack_b`` [s] shorten the order arc when ``a``/``b`` goes first (the part
    of the boundary segments outside the conflict, at top speed), ``a_span``/``b_span`` are
    the zone's arc-length interval on each path [m from where the AGV stands], and zones of
    one ``group`` (a connected part of the colliding set) must all have the same order.
    """

    index: int
    a: int
    b: int
    a_positions: tuple[int, ...]
    b_positions: tuple[int, ...]
    slack_a: float = 0.0
    slack_b: float = 0.0
    a_span: tuple[float, float] | None = None
    b_span: tuple[float, float] | None = None
    group: int = -1
    #: ``geometry``: the slacks of the relaxation's arcs (negative: longer than the margin),
    #: see :func:`relaxed`
    relax: tuple[float, float] | None = None
    #: explicit ``(a enters, a exits, b enters, b exits)`` boundaries, for relaxed zones
    bounds: tuple[int, int, int, int] | None = None
    _ends: tuple[int, int, int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # (a enters, a exits, b enters, b exits): asked for thousands of times per solve
        ends = self.bounds or (
            self.a_positions[0],
            self.a_positions[-1] + 1,
            self.b_positions[0],
            self.b_positions[-1] + 1,
        )
        object.__setattr__(self, "_ends", ends)

    def positions(self, vehicle: int) -> tuple[int, ...]:
        return self.a_positions if vehicle == self.a else self.b_positions

    def slack(self, first: int) -> float:
        """How much shorter than the margin the order arc is when ``first`` goes first [s]."""
        return self.slack_a if first == self.a else self.slack_b

    def span(self, vehicle: int) -> tuple[float, float] | None:
        return self.a_span if vehicle == self.a else self.b_span

    def inside_at_start(self, vehicle: int) -> bool:
        """Whether ``vehicle`` is in the zone at time 0, so that it must go first."""
        span = self.span(vehicle)
        if span is None:
            return self.positions(vehicle)[0] == 0
        return span[0] <= START_TOL

    def enter_boundary(self, vehicle: int) -> int:
        return self._ends[0] if vehicle == self.a else self._ends[2]

    def exit_boundary(self, vehicle: int) -> int:
        return self._ends[1] if vehicle == self.a else self._ends[3]

    def other(self, vehicle: int) -> int:
        return self.b if vehicle == self.a else self.a


def _zone(
    index: int,
    a: int,
    b: int,
    a_positions: tuple[int, ...],
    b_positions: tuple[int, ...],
    slack_a: float,
    slack_b: float,
    a_span: tuple[float, float] | None,
    b_span: tuple[float, float] | None,
    group: int,
    relax: tuple[float, float] | None,
    bounds: tuple[int, int, int, int] | None = None,
) -> Zone:
    """``Zone(...)`` with every field given, without the dataclass's ``__init__``: a frozen
    dataclass sets each field through ``object.__setattr__``, which takes three times as
    long, and a solve builds hundreds of zones (and the relaxation as many again)."""
    zone = object.__new__(Zone)
    zone.__dict__.update(
        index=index,
        a=a,
        b=b,
        a_positions=a_positions,
        b_positions=b_positions,
        slack_a=slack_a,
        slack_b=slack_b,
        a_span=a_span,
        b_span=b_span,
        group=group,
        relax=relax,
        bounds=bounds,
        _ends=bounds or (a_positions[0], a_positions[-1] + 1, b_positions[0], b_positions[-1] + 1),
    )
    return zone


def zone_name(zone: Zone) -> str:
    """The zone's name in results: ``z1``, ``z2``, ..."""
    return f"z{zone.index + 1}"


def zone_segments(snapshot: Snapshot, zone: Zone, vehicle: int) -> list[str]:
    """The segments of ``vehicle``'s path in ``zone``."""
    path = snapshot.vehicles[vehicle].path
    return [path[k] for k in zone.positions(vehicle)]


Edges = list[tuple[int, int]]


def _components(na: int, edges: Edges) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Components of the bipartite graph of path positions ``k`` of ``a`` and ``m`` of ``b``
    with the edges ``(k, m)``, ordered by their first position on ``a``."""
    parent: dict[int, int] = {}

    def find(x: int) -> int:
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for k, m in edges:
        ra, rb = find(k), find(na + m)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    groups: dict[int, tuple[list[int], list[int]]] = {}
    for node in sorted(parent):
        side_a, side_b = groups.setdefault(find(node), ([], []))
        (side_a if node < na else side_b).append(node if node < na else node - na)
    return sorted(((tuple(a), tuple(b)) for a, b in groups.values()), key=lambda ab: ab[0][0])


def _edges(
    path_a: tuple[str, ...], path_b: tuple[str, ...], css: Mapping[str, frozenset[str]]
) -> Edges:
    """Pairs ``(k, m)`` of path positions whose segments are the same or collide."""
    return [
        (k, m)
        for k, sa in enumerate(path_a)
        for m, sb in enumerate(path_b)
        if sb == sa or sb in css.get(sa, frozenset())
    ]


def pair_zones(
    path_a: tuple[str, ...], path_b: tuple[str, ...], css: Mapping[str, frozenset[str]]
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Components of the bipartite collision graph of two paths, ordered by position on ``a``."""
    return _components(len(path_a), _edges(path_a, path_b, css))


def segment_zones(
    path_a: tuple[str, ...], path_b: tuple[str, ...], css: Mapping[str, frozenset[str]]
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """One zone per pair of path positions whose segments are the same or collide."""
    return [((k,), (m,)) for k, m in _edges(path_a, path_b, css)]


#: A zone starting this close to an AGV's position [m] holds it at time 0.
START_TOL = 1e-9

#: AGVs whose collisions are looked up between two looks at the clock.
CHECK_EVERY = 64


def colliding_positions(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    deadline: Deadline | None = None,
) -> dict[tuple[int, int], Edges]:
    """For every pair of AGVs ``a < b`` whose paths collide, the edges ``(k, m)`` of path
    positions whose segments are the same or collide, sorted.

    Found through an index from segment id to the ``(AGV, position)`` pairs on it, so the
    work grows with the collisions, not with the square of the fleet. Raises
    :class:`TimeLimitReached` past ``deadline``.
    """
    vehicles = snapshot.vehicles
    on: dict[str, list[tuple[int, int]]] = {}
    for b, v in enumerate(vehicles):
        for m, sid in enumerate(v.path):
            on.setdefault(sid, []).append((b, m))
    pairs: dict[tuple[int, int], Edges] = {}
    for a, v in enumerate(vehicles):
        if deadline is not None and a % CHECK_EVERY == 0:
            deadline.require("zones")
        for k, sa in enumerate(v.path):
            near = css.get(sa, frozenset())
            for sb in (sa, *(s for s in near if s != sa)):
                for b, m in on.get(sb, ()):
                    if b > a:
                        pairs.setdefault((a, b), []).append((k, m))
    for edges in pairs.values():
        edges.sort()
    return pairs


def build_zones(
    snapshot: Snapshot,
    css: Mapping[str, frozenset[str]],
    model: str = DEFAULT_ZONE_MODEL,
    deadline: Deadline | None = None,
) -> list[Zone]:
    """All conflict zones of a snapshot, pair by pair in vehicle order.

    Parameters
    ----------
    model
        ``"geometry"``: the colliding parts of two paths in arc length, from the exact
        polylines (:mod:`agvcoord.solve.conflicts`): a conflict starts and ends inside segments,
        the already-travelled part of the first segment is left out, and a follower keeps
        ``delta`` behind its leader instead of waiting for the whole shared stretch.
        ``"pair"``: the components of the bipartite collision graph of two paths (the
        paper's one window per pair, docs/format.md section 1). ``"segment"``: one zone per pair
        of colliding segments, which is still sound (two AGVs are never on colliding
        segments at once) and lets an AGV follow another along a lane instead of waiting
        until the one ahead has left the whole shared stretch.
    deadline
        Past it, :class:`~agvcoord.deadline.TimeLimitReached`: a partial set of zones would
        let colliding AGVs through, so there is no partial answer.
    """
    if model not in ZONE_MODELS:
        raise ValueError(f"zone model must be one of {ZONE_MODELS}, not {model!r}")
    if model == "geometry":
        return build_geometry(snapshot, css, deadline)[0]
    pairs = colliding_positions(snapshot, css, deadline)
    vehicles = snapshot.vehicles
    zones: list[Zone] = []
    for n, (a, b) in enumerate(sorted(pairs)):
        if deadline is not None and n % CHECK_EVERY == 0:
            deadline.require("zones")
        edges = pairs[a, b]
        if model == "pair":
            parts = _components(len(vehicles[a].path), edges)
        else:
            parts = [((k,), (m,)) for k, m in edges]
        for pa, pb in parts:
            zones.append(Zone(len(zones), a, b, pa, pb))
    return zones


def build_geometry(
    snapshot: Snapshot, css: Mapping[str, frozenset[str]], deadline: Deadline | None = None
) -> tuple[list[Zone], Rectangles | None]:
    """The ``geometry`` zones of a snapshot and the rectangles they merge (None: none)."""
    from agvcoord.solve.conflicts import rectangles, zone_rows

    pairs = colliding_positions(snapshot, css, deadline)
    rects = rectangles(snapshot, pairs, deadline)
    geometric: list[Zone] = []
    if rects is not None:
        # a group is a connected part of one pair's colliding set, numbered across pairs
        for a, b, row in zone_rows(snapshot, *rects):
            group, pos, lo, hi, s_a, s_b, p1, p2, q1, q2, r_a, r_b = row
            geometric.append(
                _zone(
                    len(geometric),
                    a,
                    b,
                    (pos,),
                    tuple(range(lo, hi + 1)),
                    s_a,
                    s_b,
                    (p1, p2),
                    (q1, q2),
                    group,
                    (r_a, r_b),
                )
            )
    return geometric, rects


def relaxed(zones: list[Zone]) -> list[Zone]:
    """The relaxation of ``geometry`` zones: the same conflicts, each order bounded through
    the other ends of the segments, so that every schedule of the exact times keeps it.

    ``a`` first in a zone of ``a``'s segment ``l`` and ``b``'s segments ``k_lo..k_hi``
    needs at least an arc from ``a``'s boundary ``l`` to ``b``'s boundary ``k_lo + 1``, and
    ``b`` first one from ``b``'s boundary ``k_hi`` to ``a``'s ``l + 1``, each longer than the
    margin by the top-speed time of the parts inside (docs/format.md section 1). Its least
    AGV-Time over all orders bounds every schedule of the model from below; where it has
    none, neither has the model.
    """
    out = []
    for z in zones:
        if z.relax is None:
            raise ValueError("only geometry zones have a relaxation")
        seg = z.a_positions[0]
        k_lo, k_hi = z.b_positions[0], z.b_positions[-1]
        out.append(
            _zone(
                z.index,
                z.a,
                z.b,
                z.a_positions,
                z.b_positions,
                z.relax[0],
                z.relax[1],
                z.a_span,
                z.b_span,
                z.group,
                z.relax,
                (seg + 1, seg, k_lo + 1, k_hi),
            )
        )
    return out
