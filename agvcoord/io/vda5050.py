"""VDA 5050 orders from a result: one order per AGV, its path with the speeds the solver chose.

An order lists the AGV's nodes and edges (VDA 5050 section 6.6). The first node is where the
AGV stands at time 0: its first segment's start node, or, when it is already ``offset`` metres
along that segment, a node made for the purpose at that point. Then comes the end node of
every path segment. Edge ``k`` is path segment ``k``; its speed limit (``maxSpeed`` in 2.x,
``maximumSpeed`` in 3.0) is the velocity of the result, ``length`` the distance still to drive
on it, and a polyline segment carries its geometry as a degree-1 NURBS ``trajectory`` so that
the AGV drives the curve the collision check assumed rather than the chord.

Everything is released (the whole path is the base; there is no horizon) and no actions are
given. The JSON schemas of VDA 5050 leave the sequence rules out; :func:`check_order` checks
them, and :func:`orders_from_result` refuses to return an order that fails them.

What an order cannot say: VDA 5050 gives an edge a *maximum* speed, not a timetable. The
schedule is collision-free only if every AGV starts at time 0 and drives each edge at that
speed, which the AGV's own acceleration and control may not do exactly. Standing still for
a time has no order field at all, so results with waits are refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Iterable, Mapping
from datetime import datetime, timezone
from pathlib import PurePath
from typing import Any, TypeGuard

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.io.formats import VDA5050_VERSIONS as VERSIONS
from agvcoord.model.result import Result, VehicleSchedule
from agvcoord.model.roadmap import Segment
from agvcoord.model.snapshot import Snapshot, Vehicle
from agvcoord.solve.verification import verify_result

_UTC_TIME = re.compile(r"(\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2})(\.\d+)?Z")


def orders_from_result(
    snapshot: Snapshot,
    result: Result,
    version: str = "2.1.0",
    manufacturer: str = "agvcoord",
    serial_prefix: str = "",
    header_id: int = 0,
    timestamp: str | None = None,
    map_id: str = "map",
) -> list[dict[str, Any]]:
    """One VDA 5050 order per AGV of a verified result, in the result's order.

    Parameters
    ----------
    version
        VDA 5050 version written into the orders, one of :data:`VERSIONS`; 2.x edges name
        their start and end nodes and limit the speed with ``maxSpeed``, 3.0 edges join the
        nodes before and after them by ``sequenceId`` and use ``maximumSpeed``.
    serial_prefix
        Prepended to the AGV id to form the ``serialNumber``.
    header_id
        ``headerId`` of every order: each AGV has its own order topic, so it is per AGV.
    timestamp
        ISO 8601 UTC time ending in ``Z`` (e.g. ``2024-05-01T12:00:00.000Z``); now when None.
    map_id
        ``mapId`` of every node position.

    Returns
    -------
    JSON-ready dicts. ``orderId`` is ``<snapshot name>-<AGV id>-<digest>``, where the digest
    (8 hex digits) depends on the roadmap, the snapshot and the speeds: the same plan gets the
    same ids, a new plan new ones (an AGV ignores an order whose ``orderId`` and
    ``orderUpdateId`` it already has). ``orderUpdateId`` is 0.

    Raises
    ------
    AgvcoordError
        When the result is infeasible, does not pass :func:`verify_result` for this snapshot,
        contains waits, or the arguments are invalid.
    """
    if version not in VERSIONS:
        raise AgvcoordError(
            f"unsupported VDA 5050 version {version!r}; choose one of {', '.join(VERSIONS)}"
        )
    if isinstance(header_id, bool) or not isinstance(header_id, int) or header_id < 0:
        raise AgvcoordError(f"header_id must be an integer >= 0, not {header_id!r}")
    stamp = _timestamp(timestamp)
    if result.status == "infeasible":
        reason = f" ({result.reason})" if result.reason else ""
        raise AgvcoordError(f"nothing to export: the result is infeasible{reason}")
    verification = verify_result(snapshot, result)
    if not verification.passed:
        raise AgvcoordError(
            f"the result does not pass verification against {snapshot.source}, so it is not "
            "exported: " + "; ".join(verification.problems)
        )
    waits = [
        f"{sched.id!r} waits {timing.wait:.6g} s at the start of {timing.id!r}"
        for sched in result.vehicles
        for timing in sched.segments
        if timing.wait > 0
    ]
    if waits:
        raise AgvcoordError(
            "a VDA 5050 order cannot make an AGV stand still for a time, but in this result "
            + "; ".join(waits)
            + "; solve without waiting (no --allow-wait, not the negotiated method)"
        )

    vehicles = {veh.id: veh for veh in snapshot.vehicles}
    prefix = f"{_snapshot_name(snapshot)}-"
    digest = _plan_digest(snapshot, result)
    orders = []
    for sched in result.vehicles:
        nodes, edges = _nodes_and_edges(snapshot, vehicles[sched.id], sched, version, map_id)
        order = {
            "headerId": header_id,
            "timestamp": stamp,
            "version": version,
            "manufacturer": manufacturer,
            "serialNumber": serial_prefix + sched.id,
            "orderId": f"{prefix}{sched.id}-{digest}",
            "orderUpdateId": 0,
            "nodes": nodes,
            "edges": edges,
        }
        problems = check_order(order, version)
        if problems:
            raise AgvcoordError(
                f"bug: the order made for {sched.id!r} breaks the VDA 5050 sequence rules: "
                + "; ".join(problems)
            )
        orders.append(order)
    return orders


def check_order(order: Mapping[str, Any], version: str) -> list[str]:
    """What the order's JSON schema cannot check: sequence ids, edge count, node ids, speeds.

    - ``sequenceId`` runs 0, 1, 2, ... across nodes and edges with no gaps, nodes even and
      edges odd, each list in traversal order;
    - there is one edge fewer than nodes;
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
    for kind, items, first in (("nodes", nodes, 0), ("edges", edges, 1)):
        for i, item in enumerate(items):
            seq = item.get("sequenceId") if isinstance(item, Mapping) else None
            if seq != first + 2 * i or isinstance(seq, bool):
                problems.append(
                    f"{kind}[{i}].sequenceId is {seq!r}, expected {first + 2 * i} (sequence ids "
                    "run 0, 1, 2, ... without gaps, nodes even and edges odd)"
                )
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


def orders_to_jsonl(orders: Iterable[Mapping[str, Any]]) -> str:
    """JSON Lines: one compact JSON object per order, each ending with a newline."""
    return "".join(
        json.dumps(order, separators=(",", ":"), ensure_ascii=False, allow_nan=False) + "\n"
        for order in orders
    )


def _nodes_and_edges(
    snapshot: Snapshot, vehicle: Vehicle, sched: VehicleSchedule, version: str, map_id: str
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    roadmap = snapshot.roadmap
    segments = [roadmap.segments[sid] for sid in vehicle.path]
    first = segments[0]
    if vehicle.offset > 0:
        start_id = _start_node_id(first, vehicle.offset, roadmap.nodes)
        start_xy = first.point_at(vehicle.offset)
    else:
        start_id = first.start
        start_xy = np.asarray(roadmap.nodes[first.start])
    nodes = [_node(start_id, 0, start_xy, map_id)]
    edges = []
    speed_key = "maximumSpeed" if version.startswith("3.") else "maxSpeed"
    for k, (seg, timing) in enumerate(zip(segments, sched.segments, strict=True)):
        nodes.append(_node(seg.end, 2 * k + 2, np.asarray(roadmap.nodes[seg.end]), map_id))
        edge: dict[str, Any] = {"edgeId": seg.id, "sequenceId": 2 * k + 1, "released": True}
        if not version.startswith("3."):
            edge["startNodeId"] = nodes[k]["nodeId"]
            edge["endNodeId"] = seg.end
        edge[speed_key] = float(timing.velocity)
        edge["length"] = float(vehicle.d[k])
        trajectory = _trajectory(seg, vehicle.offset if k == 0 else 0.0)
        if trajectory is not None:
            edge["trajectory"] = trajectory
        edge["actions"] = []
        edges.append(edge)
    return nodes, edges


def _node(node_id: str, sequence_id: int, xy: np.ndarray, map_id: str) -> dict[str, Any]:
    return {
        "nodeId": node_id,
        "sequenceId": sequence_id,
        "released": True,
        "nodePosition": {"x": float(xy[0]), "y": float(xy[1]), "mapId": map_id},
        "actions": [],
    }


def _start_node_id(segment: Segment, offset: float, node_ids: Mapping[str, object]) -> str:
    """Id of the node made where the AGV stands, ``offset`` [m] along ``segment``."""
    name = f"{segment.id}@{offset:g}"
    # Never reuse the id of a roadmap node: the AGV would take it for that node.
    while name in node_ids:
        name += "'"
    return name


def _trajectory(segment: Segment, s_start: float) -> dict[str, Any] | None:
    """The rest of a polyline segment from ``s_start`` [m] as a degree-1 NURBS; None if straight.

    With a clamped knot vector whose inner knots are the vertices' relative arc lengths, a
    degree-1 NURBS passes through every control point and is straight between them: the
    polyline itself.
    """
    ahead = segment.cumulative > s_start
    if np.count_nonzero(ahead) < 2:
        return None
    s = np.concatenate(([s_start], segment.cumulative[ahead]))
    points = [segment.point_at(s_start), *segment.points[ahead]]
    u = (s - s_start) / (s[-1] - s_start)
    return {
        "degree": 1,
        "knotVector": [0.0, *(float(v) for v in u), 1.0],
        "controlPoints": [{"x": float(p[0]), "y": float(p[1])} for p in points],
    }


def _snapshot_name(snapshot: Snapshot) -> str:
    name = PurePath(snapshot.source).stem.strip("<>")
    return name or "snapshot"


def _plan_digest(snapshot: Snapshot, result: Result) -> str:
    plan = {
        "roadmap": snapshot.roadmap.content_hash,
        "vehicles": [[v.id, list(v.path), v.offset] for v in snapshot.vehicles],
        "velocities": {s.id: [t.velocity for t in s.segments] for s in result.vehicles},
    }
    text = json.dumps(plan, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def _timestamp(timestamp: str | None) -> str:
    if timestamp is None:
        now = datetime.now(timezone.utc)
        return now.strftime("%Y-%m-%dT%H:%M:%S.") + f"{now.microsecond // 1000:03d}Z"
    match = _UTC_TIME.fullmatch(timestamp) if isinstance(timestamp, str) else None
    try:
        if match is None:
            raise ValueError
        datetime.strptime(match.group(1), "%Y-%m-%dT%H:%M:%S")
    except ValueError:
        raise AgvcoordError(
            f"timestamp {timestamp!r} is not an ISO 8601 UTC time such as "
            "'2024-05-01T12:00:00.000Z' (VDA 5050 asks for UTC, written with a final Z)"
        ) from None
    return timestamp


def _positive(value: object) -> bool:
    return _finite(value) and value > 0


def _finite(value: object) -> TypeGuard[int | float]:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
