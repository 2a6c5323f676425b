"""VDA 5050 orders of one AGV: its path as nodes and edges, released up to a node.

:func:`order_path` turns an AGV's snapshot path and schedule into the nodes and edges of its
order (VDA 5050 section 6.6), with what the release needs to know about each node: where it
lies along the path and when the plan has the AGV leave it. :func:`order_message` writes the
order (or order update) that releases the path up to a node, the rest as horizon.
:func:`check_order` checks the sequence rules the official JSON schemas leave out.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.model.fleet import FleetVehicle
from agvcoord.model.result import VehicleSchedule
from agvcoord.model.roadmap import Roadmap, Segment
from agvcoord.model.snapshot import Vehicle

#: Decimals of lengths and positions [m]: millimetres.
MM = 3
#: Decimals of a trajectory's knots (a parameter in [0, 1]).
KNOT_DECIMALS = 6


@dataclass(frozen=True)
class Stop:
    """A node of an order.

    Attributes
    ----------
    position
        Along the path [m from where the AGV stood at time 0]; negative for a node behind it.
    departure
        When the plan has the AGV drive off from it [s] (after its wait); inf for the last.
    can_hold
        Whether the AGV can be held here: False for the first node once it has left it.
    wait
        How long the plan has the AGV stand here [s].
    """

    node_id: str
    xy: tuple[float, float]
    position: float
    departure: float
    can_hold: bool
    wait: float


@dataclass(frozen=True)
class Leg:
    """An edge of an order: ``speed`` [m/s] already rounded down, ``length`` [m] start to end
    node, ``points`` the edge's polyline."""

    edge_id: str
    speed: float
    length: float
    points: np.ndarray


@dataclass(frozen=True)
class OrderPath:
    """The nodes of an AGV's order and the edges between them (one fewer)."""

    vehicle: str
    stops: tuple[Stop, ...]
    legs: tuple[Leg, ...]


def speed_down(velocity: float) -> float:
    """``velocity`` [m/s] rounded down to mm/s: never above what the schedule chose."""
    speed = round(velocity, MM)
    if speed > velocity:
        speed = round(speed - 10.0**-MM, MM)
    if speed <= 0:
        raise AgvcoordError(
            f"a speed of {velocity:.6g} m/s is below 1 mm/s, the resolution of an order"
        )
    return speed


def order_path(
    roadmap: Roadmap, vehicle: Vehicle, sched: VehicleSchedule, merge_pieces: bool = False
) -> OrderPath:
    """The nodes and edges of ``vehicle``'s order for its schedule.

    The first node is the start node of the first segment: where the AGV stands when its
    ``offset`` is 0, the node it last passed (VDA 5050 ``lastNodeId``) otherwise. With
    ``merge_pieces`` the pieces of one layout segment (``part_of``) become one edge with the
    layout's id, its nodes, and the lowest speed of its pieces in the path.

    Raises
    ------
    AgvcoordError
        With ``merge_pieces``, when the path ends inside a layout segment or the AGV waits
        inside one.
    """
    segments = [roadmap.segments[sid] for sid in vehicle.path]
    timings = sched.segments
    n = len(segments)
    # Node k of the path is the start of path segment k (k = n: the end of the last).
    position = np.concatenate(([-vehicle.offset], np.cumsum(vehicle.d)))
    runs = _runs(roadmap, segments, merge_pieces)
    if runs[-1][2] is not None and runs[-1][2][1] != len(roadmap.pieces[runs[-1][0]]) - 1:
        last = segments[-1]
        raise AgvcoordError(
            f"the path of {vehicle.id!r} ends at {last.end!r}, inside layout segment "
            f"{runs[-1][0]!r}; with --merge-pieces an order can end only at a layout node "
            "(export without --merge-pieces, or end the path at the segment's end)"
        )
    stops: list[Stop] = []
    legs: list[Leg] = []
    for edge_id, (k0, k1), piece_range in runs:
        inside = [k for k in range(k0 + 1, k1) if timings[k].wait > 0]
        if inside:
            k = inside[0]
            raise AgvcoordError(
                f"{vehicle.id!r} waits {timings[k].wait:.6g} s at {segments[k].start!r}, inside "
                f"layout segment {edge_id!r}, which --merge-pieces makes one edge: an order "
                "holds an AGV only at one of its nodes (export without --merge-pieces)"
            )
        if not stops:
            first = roadmap.segments[roadmap.pieces[edge_id][0]] if piece_range else segments[k0]
            behind = vehicle.offset > 0 or (piece_range is not None and piece_range[0] > 0)
            stops.append(
                Stop(
                    first.start,
                    roadmap.nodes[first.start],
                    float(position[0]),
                    timings[0].enter + timings[0].wait,
                    not behind,
                    timings[0].wait,
                )
            )
        if piece_range is None:
            parts = [segments[k0]]
        else:
            parts = [roadmap.segments[p] for p in roadmap.pieces[edge_id]]
        end = parts[-1].end
        speed = min(speed_down(t.velocity) for t in timings[k0:k1])
        legs.append(Leg(edge_id, speed, round(sum(p.length for p in parts), MM), _polyline(parts)))
        departure = timings[k1].enter + timings[k1].wait if k1 < n else math.inf
        wait = timings[k1].wait if k1 < n else 0.0
        stops.append(Stop(end, roadmap.nodes[end], float(position[k1]), departure, True, wait))
    return OrderPath(vehicle.id, tuple(stops), tuple(legs))


def _runs(
    roadmap: Roadmap, segments: list[Segment], merge_pieces: bool
) -> list[tuple[str, tuple[int, int], tuple[int, int] | None]]:
    """The order's edges as ``(edge id, (first, end) path segments, (first, last) piece index
    of the layout segment or None)``."""
    runs: list[tuple[str, tuple[int, int], tuple[int, int] | None]] = []
    for k, seg in enumerate(segments):
        layout = seg.part_of[0] if merge_pieces and seg.part_of is not None else None
        if layout is None or layout not in roadmap.pieces:
            runs.append((seg.id, (k, k + 1), None))
            continue
        index = roadmap.pieces[layout].index(seg.id)
        if runs and runs[-1][0] == layout and runs[-1][2] is not None:
            k0, _ = runs[-1][1]
            runs[-1] = (layout, (k0, k + 1), (runs[-1][2][0], index))
        else:
            runs.append((layout, (k, k + 1), (index, index)))
    return runs


def _polyline(parts: list[Segment]) -> np.ndarray:
    points = [parts[0].points]
    points += [p.points[1:] for p in parts[1:]]
    return np.concatenate(points)


def order_message(
    path: OrderPath,
    vehicle: FleetVehicle,
    *,
    first: int,
    released: int,
    sequence_start: int,
    header_id: int,
    order_id: str,
    order_update_id: int,
    timestamp: str,
) -> dict[str, Any]:
    """The order (update) of ``path`` from node ``first`` on, released up to node ``released``.

    Node ``i`` of ``path`` gets ``sequenceId`` ``sequence_start + 2 * (i - first)``, edge
    ``i`` (from node ``i`` to ``i + 1``) one more: an update's first node keeps the sequence id
    it had as the last released node of the order it updates.
    """
    version = vehicle.version
    three = version.startswith("3.")
    speed_key = "maximumSpeed" if three else "maxSpeed"
    nodes = []
    for i in range(first, len(path.stops)):
        stop = path.stops[i]
        nodes.append(
            {
                "nodeId": stop.node_id,
                "sequenceId": sequence_start + 2 * (i - first),
                "released": i <= released,
                "nodePosition": {
                    "x": round(float(stop.xy[0]), MM),
                    "y": round(float(stop.xy[1]), MM),
                    "mapId": vehicle.map_id,
                },
                "actions": [],
            }
        )
    edges = []
    for i in range(first, len(path.legs)):
        leg = path.legs[i]
        edge: dict[str, Any] = {
            "edgeId": leg.edge_id,
            "sequenceId": sequence_start + 2 * (i - first) + 1,
            "released": i < released,
        }
        if not three:
            edge["startNodeId"] = path.stops[i].node_id
            edge["endNodeId"] = path.stops[i + 1].node_id
        edge[speed_key] = leg.speed
        edge["length"] = leg.length
        trajectory = _trajectory(leg.points)
        if trajectory is not None:
            edge["trajectory"] = trajectory
        edge["actions"] = []
        edges.append(edge)
    return {
        "headerId": header_id,
        "timestamp": timestamp,
        "version": version,
        "manufacturer": vehicle.manufacturer,
        "serialNumber": vehicle.serial_number,
        "orderId": order_id,
        "orderUpdateId": order_update_id,
        "nodes": nodes,
        "edges": edges,
    }


def _trajectory(points: np.ndarray) -> dict[str, Any] | None:
    """A polyline of more than two vertices as a degree-1 NURBS; None if straight.

    With a clamped knot vector whose inner knots are the vertices' relative arc lengths, a
    degree-1 NURBS passes through every control point and is straight between them: the
    polyline itself.
    """
    if len(points) < 3:
        return None
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))))
    u = s / s[-1]
    return {
        "degree": 1,
        "knotVector": [0.0, *(round(float(v), KNOT_DECIMALS) for v in u), 1.0],
        "controlPoints": [
            {"x": round(float(p[0]), MM), "y": round(float(p[1]), MM)} for p in points
        ],
    }


def check_order(order: Mapping[str, Any], version: str) -> list[str]:
    """What the order's JSON schema cannot check: sequence ids, edge count, node ids, speeds,
    base and horizon.

    - ``sequenceId`` runs on from the first node's without gaps, nodes even and edges odd,
      each list in traversal order; a new order (``orderUpdateId`` 0) starts at 0;
    - there is one edge fewer than nodes;
    - released nodes and edges come first (the base), the horizon after them; the base holds
      the first node and ends with a node: edge ``i`` is released iff node ``i + 1`` is;
    - in 2.x, an edge's ``startNodeId`` and ``endNodeId`` are the ids of the nodes around it;
    - the speed limits (``maxSpeed`` in 2.x, ``maximumSpeed`` in 3.0) are finite and > 0, and
      the other version's names are absent (the schemas allow any extra key, so a 3.0 AGV
      would silently ignore a ``maxSpeed``);
    - positions and lengths are finite numbers, ``version`` is the one asked for.

    Returns
    -------
    One message per problem; empty when the order passes.
    """
    problems: list[str] = []
    if order.get("version") != version:
        problems.append(f"version is {order.get('version')!r}, expected {version!r}")
    nodes = order.get("nodes")
    edges = order.get("edges")
    if not isinstance(nodes, list) or not isinstance(edges, list):
        return [*problems, "nodes and edges must both be lists"]
    if not nodes:
        problems.append("an order needs at least one node")
    elif len(edges) != len(nodes) - 1:
        problems.append(
            f"{len(nodes)} nodes need {len(nodes) - 1} edges between them, not {len(edges)}"
        )
    start = nodes[0].get("sequenceId") if nodes and isinstance(nodes[0], Mapping) else 0
    if not isinstance(start, int) or isinstance(start, bool) or start < 0 or start % 2:
        problems.append(f"nodes[0].sequenceId is {start!r}; it must be an even integer >= 0")
        start = 0
    if order.get("orderUpdateId") == 0 and start != 0:
        problems.append(f"a new order (orderUpdateId 0) starts at sequenceId 0, not {start}")
    for kind, items, first in (("nodes", nodes, start), ("edges", edges, start + 1)):
        for i, item in enumerate(items):
            seq = item.get("sequenceId") if isinstance(item, Mapping) else None
            if seq != first + 2 * i or isinstance(seq, bool):
                problems.append(
                    f"{kind}[{i}].sequenceId is {seq!r}, expected {first + 2 * i} (sequence ids "
                    "run on without gaps, nodes even and edges odd)"
                )
    problems += _base_problems(nodes, edges)
    major = version.split(".", 1)[0]
    speed_key = "maximumSpeed" if major == "3" else "maxSpeed"
    for i, edge in enumerate(edges):
        if not isinstance(edge, Mapping):
            problems.append(f"edges[{i}] is not an object")
            continue
        where = f"edges[{i}] ({edge.get('edgeId')!r})"
        if major == "3":
            for key in ("maxSpeed", "startNodeId", "endNodeId"):
                if key in edge:
                    problems.append(f"{where} has {key!r}, which VDA 5050 {version} does not know")
        else:
            for key, k in (("startNodeId", i), ("endNodeId", i + 1)):
                node = nodes[k] if k < len(nodes) and isinstance(nodes[k], Mapping) else {}
                if edge.get(key) != node.get("nodeId"):
                    problems.append(
                        f"{where}.{key} is {edge.get(key)!r}, but nodes[{k}] is "
                        f"{node.get('nodeId')!r}"
                    )
            if "maximumSpeed" in edge:
                problems.append(
                    f"{where} has 'maximumSpeed', the 3.0 name; {version} uses maxSpeed"
                )
        if speed_key in edge and not _positive(edge[speed_key]):
            problems.append(
                f"{where}.{speed_key} is {edge[speed_key]!r}; it must be finite and > 0"
            )
        if "length" in edge and not _finite(edge["length"]):
            problems.append(f"{where}.length is {edge['length']!r}; it must be finite")
    for i, node in enumerate(nodes):
        position = node.get("nodePosition") if isinstance(node, Mapping) else None
        if isinstance(position, Mapping):
            for key in ("x", "y"):
                if not _finite(position.get(key)):
                    problems.append(
                        f"nodes[{i}].nodePosition.{key} is {position.get(key)!r}; it must be finite"
                    )
    return problems


def _base_problems(nodes: list[Any], edges: list[Any]) -> list[str]:
    """Released nodes and edges first, the base starting at the first node and ending at one."""
    problems: list[str] = []

    def flags(items: list[Any]) -> list[Any]:
        return [item.get("released") if isinstance(item, Mapping) else None for item in items]

    node_flags, edge_flags = flags(nodes), flags(edges)
    for kind, values in (("nodes", node_flags), ("edges", edge_flags)):
        if any(v is not True and v is not False for v in values):
            problems.append(f"every one of the {kind} needs released true or false")
            return problems
        if any(later and not earlier for earlier, later in itertools.pairwise(values)):
            problems.append(
                f"a released one of the {kind} follows one of the horizon: the base (released) "
                "comes first, the horizon after it"
            )
    if node_flags and node_flags[0] is not True:
        problems.append("nodes[0] must be released: the base starts at the first node")
    for i, flag in enumerate(edge_flags):
        if i + 1 < len(node_flags) and flag != node_flags[i + 1]:
            problems.append(
                f"edges[{i}].released is {flag}, but nodes[{i + 1}] after it is "
                f"{node_flags[i + 1]}: the base ends with a node"
            )
    return problems


def orders_to_jsonl(orders: Iterable[Mapping[str, Any]]) -> str:
    """JSON Lines: one compact JSON object per order (or timeline line), each ending with a
    newline."""
    return "".join(
        json.dumps(order, separators=(",", ":"), ensure_ascii=False, allow_nan=False) + "\n"
        for order in orders
    )


def _positive(value: object) -> bool:
    return _finite(value) and value > 0


def _finite(value: object) -> TypeGuard[int | float]:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
