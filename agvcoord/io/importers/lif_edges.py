"""The edges of a LIF layout as roadmap segments: their nodes, their speed for the chosen
vehicle type and their trajectories (NURBS curves) as ``via`` polylines."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agvcoord.io.importers.lif_account import LifAccount, is_number
from agvcoord.io.importers.nurbs import sample_nurbs
from agvcoord.model.document import Location, format_location
from agvcoord.model.roadmap import MIN_SEGMENT_LENGTH

#: A trajectory whose ends lie farther than this from its edge's nodes is not used [m].
TRAJECTORY_END_TOLERANCE = 0.05
#: Via points are rounded to this many decimals (1 um): readable files, no loss that matters.
_DECIMALS = 6


def read_edges(
    acc: LifAccount,
    edges_raw: list[Any],
    loc: Location,
    nodes: dict[str, tuple[tuple[float, float], set[str] | None]],
    usable: set[str],
    other_nodes: set[str],
    chosen: str,
) -> tuple[list[dict[str, Any]], int]:
    """The segments of the layout's edges that vehicle type ``chosen`` may use, and how many
    trajectories were read; faults go to ``acc`` (one per edge), as do skips and warnings.

    ``nodes`` maps node ids to their position and vehicle types, ``usable`` are the nodes the
    chosen type may use, ``other_nodes`` the nodes of the file's other layouts.
    """
    segments: list[dict[str, Any]] = []
    trajectories = 0
    for eloc, edge, eid in acc.identified(edges_raw, (*loc, "edges"), "edge"):
        ends = _edge_ends(acc, edge, eloc, eid, nodes, other_nodes)
        if ends is None:
            continue
        start, end = ends
        props = edge.get("vehicleTypeEdgeProperties")
        if not isinstance(props, list):
            acc.fail(
                (*eloc, "vehicleTypeEdgeProperties"),
                f"edge {eid!r} has no vehicleTypeEdgeProperties list",
            )
            continue
        mine = [
            k
            for k, p in enumerate(props)
            if isinstance(p, dict) and p.get("vehicleTypeId") == chosen
        ]
        if not mine:
            acc.skip(f"edges not for vehicle type {chosen}")
            continue
        if len(mine) > 1:
            acc.deviate(
                (*eloc, "vehicleTypeEdgeProperties", mine[1]),
                "a second vehicleTypeEdgeProperties entry for the same vehicle type; the first was used",
            )
        ploc: Location = (*eloc, "vehicleTypeEdgeProperties", mine[0])
        prop = props[mine[0]]
        if start not in usable or end not in usable:
            acc.skip(f"edges through nodes not for vehicle type {chosen}")
            continue
        limits = prop.get("loadRestriction")
        if (
            isinstance(limits, dict)
            and limits.get("loaded") is False
            and limits.get("unloaded") is False
        ):
            acc.skip("edges closed to loaded and unloaded vehicles")
            continue
        speed = prop.get("maxSpeed")
        if speed is not None:
            if not is_number(speed) or not math.isfinite(speed) or speed < 0:
                acc.fail(
                    (*ploc, "maxSpeed"),
                    f"edge {eid!r}: maxSpeed must be a number >= 0 [m/s], not {speed!r}",
                )
                continue
            if speed == 0:
                acc.skip("edges with maxSpeed 0")
                continue
        via: list[list[float]] = []
        if "trajectory" in prop:
            trajectories += 1
            curve = _trajectory(acc, prop["trajectory"], (*ploc, "trajectory"), eid)
            if curve is None:
                continue
            a, b = nodes[start][0], nodes[end][0]
            gaps = (math.dist(curve[0], a), math.dist(curve[-1], b))
            if max(gaps) > TRAJECTORY_END_TOLERANCE:
                acc.skip("trajectories not ending at their nodes (edges kept straight)")
                acc.warnings.append(
                    f"{format_location((*ploc, 'trajectory'))}: the trajectory of edge {eid!r} runs from "
                    f"({curve[0][0]:g}, {curve[0][1]:g}) to ({curve[-1][0]:g}, {curve[-1][1]:g}), "
                    f"{gaps[0]:.3g} m and {gaps[1]:.3g} m from its nodes {start!r} {a} and {end!r} {b} "
                    f"(more than {TRAJECTORY_END_TOLERANCE} m); the edge was imported straight"
                )
            else:
                # + 0.0: a coordinate that rounds to zero is written 0.0, never -0.0.
                via = [
                    [round(float(x), _DECIMALS) + 0.0, round(float(y), _DECIMALS) + 0.0]
                    for x, y in curve[1:-1]
                ]
        if _length(nodes[start][0], via, nodes[end][0]) < MIN_SEGMENT_LENGTH:
            acc.skip("edges of zero length")
            acc.warnings.append(
                f"{format_location(eloc)}: edge {eid!r} has zero length ({start!r} and {end!r} coincide); left out"
            )
            continue
        segment: dict[str, Any] = {"id": eid, "from": start, "to": end}
        if via:
            segment["via"] = via
        if speed is not None:
            segment["v_max"] = float(speed)
        segments.append(segment)
    return segments, trajectories


def _edge_ends(
    acc: LifAccount,
    edge: dict[str, Any],
    eloc: Location,
    eid: str,
    nodes: dict[str, Any],
    other_nodes: set[str],
) -> tuple[str, str] | None:
    ok = True
    ends: list[str] = []
    for key in ("startNodeId", "endNodeId"):
        ref = edge.get(key)
        if not isinstance(ref, str):
            acc.fail((*eloc, key), f"edge {eid!r} needs a `{key}` string")
            ok = False
            continue
        ends.append(ref)
        if ref not in nodes and (key == "startNodeId" or ref not in other_nodes):
            where = (
                "is in another layout; an edge must start in its own layout"
                if ref in other_nodes
                else "is not a node of the file"
            )
            acc.fail((*eloc, key), f"edge {eid!r} names node {ref!r}, which {where}")
            ok = False
    if not ok:
        return None
    start, end = ends
    if end not in nodes:
        # LIF lets an edge end in another layout (a level change): not part of this roadmap.
        acc.skip("edges to another layout")
        return None
    return start, end


def _trajectory(acc: LifAccount, traj: Any, loc: Location, eid: str) -> np.ndarray | None:
    if not isinstance(traj, dict):
        acc.fail(loc, f"edge {eid!r}: the trajectory must be an object")
        return None
    degree = traj.get("degree", 1)
    if not is_number(degree) or not math.isfinite(degree) or degree != int(degree) or degree < 1:
        acc.fail((*loc, "degree"), f"edge {eid!r}: degree must be an integer >= 1, not {degree!r}")
        return None
    knots = traj.get("knotVector")
    if not isinstance(knots, list) or not all(is_number(k) for k in knots):
        acc.fail((*loc, "knotVector"), f"edge {eid!r}: knotVector must be a list of numbers")
        return None
    ctrl = traj.get("controlPoints")
    if not isinstance(ctrl, list) or not ctrl:
        acc.fail((*loc, "controlPoints"), f"edge {eid!r}: controlPoints must be a list of points")
        return None
    points, weights = [], []
    for k, cp in enumerate(ctrl):
        xy = acc.position(cp, (*loc, "controlPoints", k), f"edge {eid!r} control point {k}")
        if xy is None:
            return None
        weight = cp.get("weight", 1.0)
        if not is_number(weight):
            acc.fail(
                (*loc, "controlPoints", k, "weight"),
                f"edge {eid!r}: weight must be a number, not {weight!r}",
            )
            return None
        points.append(xy)
        weights.append(float(weight))
    try:
        return sample_nurbs(int(degree), knots, points, weights)
    except ValueError as exc:
        acc.fail(loc, f"edge {eid!r}: the trajectory is not a valid NURBS curve: {exc}")
        return None


def _length(a: tuple[float, float], via: list[list[float]], b: tuple[float, float]) -> float:
    pts = np.array([a, *via, b], dtype=float)
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())
