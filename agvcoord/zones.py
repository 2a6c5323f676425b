"""Conflict zones between pairs of AGVs (docs/format.md section 1; paper eqs. 13-14).

For AGVs ``i`` and ``j``, the path positions of both are the nodes of a bipartite graph with an
edge wherever segment ``k`` of ``i`` and segment ``l`` of ``j`` are the same segment or collide.
Each connected component is a conflict zone. In it ``i`` occupies the time window from entering
its first zone segment to leaving its last one (the paper's ``Omega_ij``), and likewise ``j``;
the two windows must be disjoint (eq. 14), so one of the two goes first.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from agvcoord.snapshot import Snapshot


@dataclass(frozen=True)
class Zone:
    """A conflict zone of vehicles ``a < b`` (indices into ``snapshot.vehicles``).

    ``a_positions``/``b_positions`` are the path positions of each inside the zone. A vehicle's
    window starts at the boundary ``first`` (entering that position) and ends at boundary
    ``last + 1`` (leaving that position).
    """

    index: int
    a: int
    b: int
    a_positions: tuple[int, ...]
    b_positions: tuple[int, ...]

    def positions(self, vehicle: int) -> tuple[int, ...]:
        return self.a_positions if vehicle == self.a else self.b_positions

    def enter_boundary(self, vehicle: int) -> int:
        return self.positions(vehicle)[0]

    def exit_boundary(self, vehicle: int) -> int:
        return self.positions(vehicle)[-1] + 1

    def other(self, vehicle: int) -> int:
        return self.b if vehicle == self.a else self.a


def pair_zones(
    path_a: tuple[str, ...], path_b: tuple[str, ...], css: Mapping[str, frozenset[str]]
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Components of the bipartite collision graph of two paths, ordered by position on ``a``."""
    na = len(path_a)
    parent = list(range(na + len(path_b)))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    touched: set[int] = set()
    for k, sa in enumerate(path_a):
        near = css.get(sa, frozenset())
        for m, sb in enumerate(path_b):
            if sb == sa or sb in near:
                ra, rb = find(k), find(na + m)
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
                touched.add(k)
                touched.add(na + m)
    groups: dict[int, tuple[list[int], list[int]]] = {}
    for node in sorted(touched):
        side_a, side_b = groups.setdefault(find(node), ([], []))
        (side_a if node < na else side_b).append(node if node < na else node - na)
    return sorted(((tuple(a), tuple(b)) for a, b in groups.values()), key=lambda ab: ab[0][0])


def segment_zones(
    path_a: tuple[str, ...], path_b: tuple[str, ...], css: Mapping[str, frozenset[str]]
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """One zone per pair of path positions whose segments are the same or collide."""
    out: list[tuple[tuple[int, ...], tuple[int, ...]]] = []
    for k, sa in enumerate(path_a):
        near = css.get(sa, frozenset())
        for m, sb in enumerate(path_b):
            if sb == sa or sb in near:
                out.append(((k,), (m,)))
    return out


ZONE_MODELS = ("pair", "segment")


def build_zones(
    snapshot: Snapshot, css: Mapping[str, frozenset[str]], model: str = "pair"
) -> list[Zone]:
    """All conflict zones of a snapshot, pair by pair in vehicle order.

    Parameters
    ----------
    model
        ``"pair"``: the components of the bipartite collision graph of two paths (the
        paper's one window per pair, docs/format.md section 1). ``"segment"``: one zone per pair
        of colliding segments, which is still sound (two AGVs are never on colliding
        segments at once) and lets an AGV follow another along a lane instead of waiting
        until the one ahead has left the whole shared stretch.
    """
    if model not in ZONE_MODELS:
        raise ValueError(f"zone model must be one of {ZONE_MODELS}, not {model!r}")
    finder = pair_zones if model == "pair" else segment_zones
    zones: list[Zone] = []
    vehicles = snapshot.vehicles
    for a in range(len(vehicles)):
        for b in range(a + 1, len(vehicles)):
            for pa, pb in finder(vehicles[a].path, vehicles[b].path, css):
                zones.append(Zone(len(zones), a, b, pa, pb))
    return zones


def window(zone: Zone, vehicle: int, times: list[np.ndarray]) -> tuple[float, float]:
    """``[enter, exit]`` of ``vehicle`` in ``zone`` given its boundary times [s]."""
    t = times[vehicle]
    return float(t[zone.enter_boundary(vehicle)]), float(t[zone.exit_boundary(vehicle)])
