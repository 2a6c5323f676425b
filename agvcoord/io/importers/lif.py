"""VDMA LIF 1.0 (Layout Interchange Format) layouts as agvcoord roadmaps.

A LIF file holds layouts; each has nodes (``nodeId``, one ``nodePosition`` in metres) and
directed edges (``edgeId``, ``startNodeId`` -> ``endNodeId``) whose per-vehicle-type
properties give a ``maxSpeed`` [m/s] and, optionally, a trajectory as a NURBS curve. One layout
and one vehicle type are imported: nodes become roadmap nodes, the edges that vehicle type may
use become segments, a trajectory becomes the segment's ``via`` polyline.

LIF describes no vehicle geometry (that is in the VDA 5050 factsheet), so the disc diameter is
an option. The file is not validated against ``LIF.schema``: the specification's own examples
break it (``stations`` missing, ``stationHeight`` given as a string), so such deviations are
warnings; only what a roadmap cannot do without (layouts, node positions, edge references,
readable trajectories) raises :class:`~agvcoord.errors.InputError`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from agvcoord.errors import InputError, Problem, listing
from agvcoord.io.disk import read_document
from agvcoord.io.importers import ImportResult
from agvcoord.model.document import Document, format_location
from agvcoord.model.roadmap import MIN_SEGMENT_LENGTH

#: Parameter intervals a trajectory is sampled in; its interior knots are added to them.
TRAJECTORY_SAMPLES = 20
#: A trajectory whose ends lie farther than this from its edge's nodes is not used [m].
TRAJECTORY_END_TOLERANCE = 0.05
#: Vehicle disc diameter when none is given: LIF holds no vehicle geometry [m].
DEFAULT_DIAMETER = 1.0
#: Default upper speed bound when no usable edge gives a maxSpeed [m/s].
DEFAULT_V_MAX = 1.0
#: Via points are rounded to this many decimals (1 um): readable files, no loss that matters.
_DECIMALS = 6

Location = tuple[int | str, ...]


def nurbs_points(
    degree: int, knots: ArrayLike, points: ArrayLike, weights: ArrayLike | None, u: ArrayLike
) -> np.ndarray:
    """Points of a NURBS curve (rational B-spline) at parameters ``u``.

    De Boor's algorithm run on the homogeneous control points ``(w x, w y, w)``, then divided
    by the weight: exact for conics such as circular arcs.

    Parameters
    ----------
    degree
        Polynomial degree p >= 1.
    knots
        Non-decreasing knot vector of length ``len(points) + degree + 1``.
    points
        Control points, shape ``(n, 2)`` [m].
    weights
        Positive weights, shape ``(n,)``; None for all ones (a plain B-spline).
    u
        Parameters in the curve's domain ``[knots[degree], knots[n]]``.

    Returns
    -------
    np.ndarray
        Shape ``(len(u), 2)`` [m].

    Raises
    ------
    ValueError
        When the curve is not well defined; the message says why.
    """
    p = degree
    t = np.asarray(knots, dtype=float)
    ctrl = np.asarray(points, dtype=float)
    n = len(ctrl)
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    _check_nurbs(p, t, ctrl, w)
    homogeneous = np.column_stack([ctrl * w[:, None], w])
    params = np.atleast_1d(np.asarray(u, dtype=float))
    lo, hi = t[p], t[n]
    if np.any((params < lo) | (params > hi)):
        raise ValueError(f"parameters must lie in the curve's domain [{lo:g}, {hi:g}]")
    out = np.empty((len(params), 2))
    for m, x in enumerate(params):
        # The knot span [t[k], t[k+1]) holding x; at the domain's end, the last non-empty one.
        k = min(int(np.searchsorted(t, x, side="right")) - 1, n - 1)
        while t[k + 1] <= t[k]:
            k -= 1
        d = homogeneous[k - p : k + 1].copy()
        for r in range(1, p + 1):
            for j in range(p, r - 1, -1):
                i = j + k - p
                alpha = (x - t[i]) / (t[i + p + 1 - r] - t[i])
                d[j] = (1.0 - alpha) * d[j - 1] + alpha * d[j]
        out[m] = d[p, :2] / d[p, 2]
    return out


def sample_nurbs(
    degree: int,
    knots: ArrayLike,
    points: ArrayLike,
    weights: ArrayLike | None = None,
    samples: int = TRAJECTORY_SAMPLES,
) -> np.ndarray:
    """A polyline through a NURBS curve, from its start to its end.

    The domain is cut into ``samples`` equal parameter intervals and at every interior knot
    too, so that the corners of a degree-1 curve (its control polygon) are kept exactly.

    Returns
    -------
    np.ndarray
        Shape ``(m, 2)`` [m], ``m >= samples + 1``.
    """
    t = np.asarray(knots, dtype=float)
    ctrl = np.asarray(points, dtype=float)
    n = len(ctrl)
    _check_nurbs(degree, t, ctrl, np.ones(n) if weights is None else np.asarray(weights, float))
    lo, hi = t[degree], t[n]
    u = np.union1d(np.linspace(lo, hi, samples + 1), t[(t > lo) & (t < hi)])
    return nurbs_points(degree, t, points, weights, u)


def _check_nurbs(p: int, t: np.ndarray, ctrl: np.ndarray, w: np.ndarray) -> None:
    n = len(ctrl)
    if p < 1:
        raise ValueError(f"degree {p} must be at least 1")
    if ctrl.ndim != 2 or ctrl.shape[1] != 2:
        raise ValueError("control points must be [x, y] pairs")
    if n < p + 1:
        raise ValueError(f"a degree-{p} curve needs at least {p + 1} control points, not {n}")
    if t.ndim != 1 or len(t) != n + p + 1:
        raise ValueError(
            f"the knot vector has {len(t)} values; {n} control points of degree {p} need "
            f"{n + p + 1} (control points + degree + 1)"
        )
    if w.shape != (n,):
        raise ValueError(f"{w.size} weights for {n} control points")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(ctrl)) and np.all(np.isfinite(w))):
        raise ValueError("knots, control points and weights must be finite numbers")
    if np.any(np.diff(t) < 0):
        raise ValueError("the knot vector must be non-decreasing")
    if not t[p] < t[n]:
        raise ValueError(f"the curve's domain [knots[{p}], knots[{n}]] is empty")
    if np.any(w <= 0):
        raise ValueError("weights must be positive")


def import_lif(
    path: Path,
    layout: str | None = None,
    vehicle_type: str | None = None,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
) -> ImportResult:
    """Read a LIF 1.0 JSON file as a roadmap: one layout, as one vehicle type may drive it.

    Parameters
    ----------
    path
        The LIF file.
    layout
        ``layoutId`` of the layout to import; needed when the file holds several.
    vehicle_type
        ``vehicleTypeId`` whose edges and speeds to take; default the first one listed.
    diameter
        Vehicle disc diameter delta [m]; default 1.0 with a warning (LIF has no geometry).
    v_min
        Default lower speed bound [m/s]; default ``min(0.1, 0.1 * v_max)``.
    v_max
        Default upper speed bound [m/s]; default the largest ``maxSpeed`` of the imported
        edges (1.0 when none gives one).

    Raises
    ------
    InputError
        One :class:`~agvcoord.errors.Problem` per fault: unreadable JSON, no layouts, an
        unknown layout or vehicle type, nodes without positions, edges naming unknown nodes,
        unreadable trajectories, bad speed options.
    """
    doc = read_document(path)
    return lif_to_roadmap(
        doc, layout=layout, vehicle_type=vehicle_type, diameter=diameter, v_min=v_min, v_max=v_max
    )


def lif_to_roadmap(
    doc: Document,
    layout: str | None = None,
    vehicle_type: str | None = None,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
) -> ImportResult:
    """The roadmap of a parsed LIF document; :func:`import_lif` without the file."""
    return _LifReader(doc).run(layout, vehicle_type, diameter, v_min, v_max)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _LifReader:
    """One import: the document, the faults found and the deviations tolerated."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self.problems: list[Problem] = []
        self.warnings: list[str] = []
        # Deviations from LIF.schema that do not matter here: what -> where.
        self.deviations: dict[str, list[str]] = {}
        self.skipped: dict[str, int] = {}

    def fail(self, loc: Location, message: str) -> None:
        self.problems.append(self.doc.problem(loc, message))

    def deviate(self, loc: Location, what: str) -> None:
        self.deviations.setdefault(what, []).append(format_location(loc) or "the file")

    def skip(self, what: str) -> None:
        self.skipped[what] = self.skipped.get(what, 0) + 1

    def check(self) -> None:
        if self.problems:
            raise InputError(self.problems)

    def run(
        self,
        layout: str | None,
        vehicle_type: str | None,
        diameter: float | None,
        v_min: float | None,
        v_max: float | None,
    ) -> ImportResult:
        self._check_options(diameter, v_min, v_max)
        data = self.doc.data
        if not isinstance(data, dict):
            self.fail(
                (), "not a LIF file: expected a JSON object with `metaInformation` and `layouts`"
            )
            self.check()
        self._meta(data)
        layouts = data.get("layouts")
        if not isinstance(layouts, list) or not layouts:
            what = (
                "is missing"
                if layouts is None
                else "is empty"
                if layouts == []
                else "must be a list"
            )
            self.fail(("layouts",), f"`layouts` {what}; a LIF file needs at least one layout")
            self.check()
        index = self._choose_layout(layouts, layout)
        loc: Location = ("layouts", index)
        lay = layouts[index]
        other_nodes = self._other_layout_nodes(layouts, index)

        nodes_raw = self._list(lay, loc, "nodes", required=True)
        edges_raw = self._list(lay, loc, "edges", required=True)
        stations = self._list(lay, loc, "stations", required=False)
        self.check()
        nodes = self._nodes(nodes_raw, loc)
        self._stations(stations, loc, nodes)
        chosen, types = self._vehicle_type(edges_raw, loc, vehicle_type)
        if chosen is None:
            self.check()
        assert chosen is not None

        usable = {
            nid
            for nid, (_, types_here) in nodes.items()
            if types_here is None or chosen in types_here
        }
        if len(usable) < len(nodes):
            self.skipped[f"nodes not for vehicle type {chosen}"] = len(nodes) - len(usable)
        segments, trajectories = self._edges(edges_raw, loc, nodes, usable, other_nodes, chosen)
        self.check()
        if not segments:
            skipped = "; ".join(f"{n} {what}" for what, n in self.skipped.items())
            self.fail(
                (*loc, "edges"),
                f"no edge of layout {lay['layoutId']!r} can be used by vehicle type {chosen!r}"
                + (f" (skipped: {skipped})" if skipped else "")
                + "; a roadmap needs at least one segment",
            )
            self.check()

        vehicle = self._vehicle(diameter, v_min, v_max, segments, chosen)
        self._report_deviations()
        name = lay.get("layoutName") if isinstance(lay.get("layoutName"), str) else None
        roadmap = {
            "name": name or lay["layoutId"],
            "vehicle": vehicle,
            "nodes": [
                {"id": nid, "x": xy[0], "y": xy[1]}
                for nid, (xy, _) in nodes.items()
                if nid in usable
            ],
            "segments": segments,
        }
        read = {
            "layouts": len(layouts),
            "nodes": len(nodes_raw),
            "edges": len(edges_raw),
            "stations": len(stations),
            "trajectories": trajectories,
            "vehicle types": len(types),
        }
        return ImportResult(roadmap, read, dict(self.skipped), self.warnings)

    # --- options and top level ---------------------------------------------------------------

    def _check_options(
        self, diameter: float | None, v_min: float | None, v_max: float | None
    ) -> None:
        for name, value, unit in (
            ("diameter", diameter, "m"),
            ("v_min", v_min, "m/s"),
            ("v_max", v_max, "m/s"),
        ):
            if value is not None and not (math.isfinite(value) and value > 0):
                self.problems.append(
                    Problem(
                        self.doc.source,
                        "",
                        f"option {name} must be a positive number [{unit}], not {value}",
                    )
                )
        if v_min is not None and v_max is not None and not self.problems and v_min >= v_max:
            self.problems.append(
                Problem(
                    self.doc.source, "", f"option v_min {v_min} must be below option v_max {v_max}"
                )
            )
        self.check()

    def _meta(self, data: dict[str, Any]) -> None:
        meta = data.get("metaInformation")
        if not isinstance(meta, dict):
            self.deviate(
                ("metaInformation",), "no `metaInformation` object, which LIF.schema requires"
            )
            return
        version = meta.get("lifVersion")
        if not isinstance(version, str) or not version.startswith("1."):
            self.warnings.append(
                f"metaInformation.lifVersion is {version!r}, not 1.x; the file was read as LIF 1.0"
            )

    def _choose_layout(self, layouts: list[Any], wanted: str | None) -> int:
        ids: list[str] = []
        for i, lay in enumerate(layouts):
            if not isinstance(lay, dict):
                self.fail(("layouts", i), "a layout must be a JSON object")
                continue
            lid = lay.get("layoutId")
            if not isinstance(lid, str) or not lid:
                self.fail(("layouts", i, "layoutId"), "every layout needs a `layoutId` string")
                continue
            if lid in ids:
                self.fail(("layouts", i, "layoutId"), f"layoutId {lid!r} is given twice")
            ids.append(lid)
        self.check()
        if wanted is None:
            if len(ids) > 1:
                self.fail(
                    ("layouts",),
                    f"the file holds {len(ids)} layouts ({listing(ids)}); choose one with --layout ID",
                )
                self.check()
            return 0
        if wanted not in ids:
            self.fail(("layouts",), f"no layout {wanted!r}; the file's layouts are {listing(ids)}")
            self.check()
        return ids.index(wanted)

    def _other_layout_nodes(self, layouts: list[Any], index: int) -> set[str]:
        out: set[str] = set()
        for i, lay in enumerate(layouts):
            nodes = lay.get("nodes") if i != index else None
            if isinstance(nodes, list):
                out.update(
                    n["nodeId"]
                    for n in nodes
                    if isinstance(n, dict) and isinstance(n.get("nodeId"), str)
                )
        return out

    def _list(self, lay: dict[str, Any], loc: Location, key: str, required: bool) -> list[Any]:
        value = lay.get(key)
        if value is None:
            if required:
                self.fail((*loc, key), f"the layout has no `{key}` list")
            else:
                self.deviate(
                    (*loc, key), f"no `{key}` list, which LIF.schema requires; read as empty"
                )
            return []
        if not isinstance(value, list):
            self.fail((*loc, key), f"`{key}` must be a list, not {type(value).__name__}")
            return []
        return value

    # --- nodes and stations --------------------------------------------------------------------

    def _nodes(
        self, nodes_raw: list[Any], loc: Location
    ) -> dict[str, tuple[tuple[float, float], set[str] | None]]:
        """Node id -> (position, the vehicle types it is for, None when the file says none)."""
        nodes: dict[str, tuple[tuple[float, float], set[str] | None]] = {}
        if not nodes_raw:
            self.fail((*loc, "nodes"), "the layout has no nodes")
        for i, node in enumerate(nodes_raw):
            nloc: Location = (*loc, "nodes", i)
            if not isinstance(node, dict):
                self.fail(nloc, "a node must be a JSON object")
                continue
            nid = node.get("nodeId")
            if not isinstance(nid, str) or not nid:
                self.fail((*nloc, "nodeId"), "every node needs a `nodeId` string")
                continue
            if nid in nodes:
                self.fail((*nloc, "nodeId"), f"node id {nid!r} is given twice")
                continue
            xy = self._position(node.get("nodePosition"), (*nloc, "nodePosition"), f"node {nid!r}")
            types = self._node_types(node, nloc)
            # A node without a position is still known, so edges to it are not reported too.
            nodes[nid] = (xy or (math.nan, math.nan), types)
        return nodes

    def _position(self, pos: Any, loc: Location, what: str) -> tuple[float, float] | None:
        if pos is None:
            self.fail(loc, f"{what} has no position; it needs x and y [m]")
            return None
        if not isinstance(pos, dict):
            self.fail(loc, f"{what}: the position must be an object with x and y [m]")
            return None
        out = []
        for key in ("x", "y"):
            value: Any = pos.get(key)
            if not _is_number(value) or not math.isfinite(value):
                got = "missing" if value is None else f"{value!r}"
                self.fail((*loc, key), f"{what}: {key} must be a finite number [m] ({got})")
                return None
            out.append(float(value))
        return out[0], out[1]

    def _node_types(self, node: dict[str, Any], loc: Location) -> set[str] | None:
        props = node.get("vehicleTypeNodeProperties")
        if not isinstance(props, list) or not props:
            self.deviate(
                (*loc, "vehicleTypeNodeProperties"),
                "no vehicleTypeNodeProperties, which LIF.schema requires; the node is taken as open to every vehicle type",
            )
            return None
        return {
            p["vehicleTypeId"]
            for p in props
            if isinstance(p, dict) and isinstance(p.get("vehicleTypeId"), str)
        }

    def _stations(self, stations: list[Any], loc: Location, nodes: dict[str, Any]) -> None:
        """Stations are not part of a roadmap: they are counted and their deviations noted."""
        for i, station in enumerate(stations):
            sloc: Location = (*loc, "stations", i)
            if not isinstance(station, dict):
                self.deviate(sloc, "a station that is not a JSON object; ignored")
                continue
            height = station.get("stationHeight")
            if isinstance(height, str):
                self.deviate(
                    (*sloc, "stationHeight"),
                    "stationHeight given as a string, where LIF.schema wants a number",
                )
            ids = station.get("interactionNodeIds")
            if isinstance(ids, list):
                for k, nid in enumerate(ids):
                    if not isinstance(nid, str) or nid not in nodes:
                        self.deviate(
                            (*sloc, "interactionNodeIds", k),
                            "a station names a node that is not in the layout",
                        )

    # --- vehicle types and edges ---------------------------------------------------------------

    def _vehicle_type(
        self, edges_raw: list[Any], loc: Location, wanted: str | None
    ) -> tuple[str | None, list[str]]:
        """The vehicle type to import and all the layout's; None when the choice fails."""
        types: list[str] = []
        for edge in edges_raw:
            props = edge.get("vehicleTypeEdgeProperties") if isinstance(edge, dict) else None
            for prop in props if isinstance(props, list) else []:
                vt = prop.get("vehicleTypeId") if isinstance(prop, dict) else None
                if isinstance(vt, str) and vt not in types:
                    types.append(vt)
        if not types:
            self.fail(
                (*loc, "edges"),
                "no edge has vehicleTypeEdgeProperties with a vehicleTypeId; no vehicle may use any edge",
            )
            return None, types
        if wanted is not None:
            if wanted not in types:
                self.fail(
                    (*loc, "edges"),
                    f"no edge is for vehicle type {wanted!r}; the layout's vehicle types are {listing(types)}",
                )
                return None, types
            return wanted, types
        if len(types) > 1:
            self.warnings.append(
                f"the layout has {len(types)} vehicle types ({listing(types)}); imported the edges "
                f"of the first, {types[0]!r}; choose another with --vehicle-type"
            )
        return types[0], types

    def _edges(
        self,
        edges_raw: list[Any],
        loc: Location,
        nodes: dict[str, tuple[tuple[float, float], set[str] | None]],
        usable: set[str],
        other_nodes: set[str],
        chosen: str,
    ) -> tuple[list[dict[str, Any]], int]:
        segments: list[dict[str, Any]] = []
        seen: set[str] = set()
        trajectories = 0
        for i, edge in enumerate(edges_raw):
            eloc: Location = (*loc, "edges", i)
            if not isinstance(edge, dict):
                self.fail(eloc, "an edge must be a JSON object")
                continue
            eid = edge.get("edgeId")
            if not isinstance(eid, str) or not eid:
                self.fail((*eloc, "edgeId"), "every edge needs an `edgeId` string")
                continue
            if eid in seen:
                self.fail((*eloc, "edgeId"), f"edge id {eid!r} is given twice")
                continue
            seen.add(eid)
            ends = self._edge_ends(edge, eloc, eid, nodes, other_nodes)
            if ends is None:
                continue
            start, end = ends
            props = edge.get("vehicleTypeEdgeProperties")
            if not isinstance(props, list):
                self.fail(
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
                self.skip(f"edges not for vehicle type {chosen}")
                continue
            if len(mine) > 1:
                self.deviate(
                    (*eloc, "vehicleTypeEdgeProperties", mine[1]),
                    "a second vehicleTypeEdgeProperties entry for the same vehicle type; the first was used",
                )
            ploc: Location = (*eloc, "vehicleTypeEdgeProperties", mine[0])
            prop = props[mine[0]]
            if start not in usable or end not in usable:
                self.skip(f"edges through nodes not for vehicle type {chosen}")
                continue
            limits = prop.get("loadRestriction")
            if (
                isinstance(limits, dict)
                and limits.get("loaded") is False
                and limits.get("unloaded") is False
            ):
                self.skip("edges closed to loaded and unloaded vehicles")
                continue
            speed = prop.get("maxSpeed")
            if speed is not None:
                if not _is_number(speed) or not math.isfinite(speed) or speed < 0:
                    self.fail(
                        (*ploc, "maxSpeed"),
                        f"edge {eid!r}: maxSpeed must be a number >= 0 [m/s], not {speed!r}",
                    )
                    continue
                if speed == 0:
                    self.skip("edges with maxSpeed 0")
                    continue
            via: list[list[float]] = []
            if "trajectory" in prop:
                trajectories += 1
                curve = self._trajectory(prop["trajectory"], (*ploc, "trajectory"), eid)
                if curve is None:
                    continue
                a, b = nodes[start][0], nodes[end][0]
                gaps = (math.dist(curve[0], a), math.dist(curve[-1], b))
                if max(gaps) > TRAJECTORY_END_TOLERANCE:
                    self.skip("trajectories not ending at their nodes (edges kept straight)")
                    self.warnings.append(
                        f"{format_location((*ploc, 'trajectory'))}: the trajectory of edge {eid!r} runs from "
                        f"({curve[0][0]:g}, {curve[0][1]:g}) to ({curve[-1][0]:g}, {curve[-1][1]:g}), "
                        f"{gaps[0]:.3g} m and {gaps[1]:.3g} m from its nodes {start!r} {a} and {end!r} {b} "
                        f"(more than {TRAJECTORY_END_TOLERANCE} m); the edge was imported straight"
                    )
                else:
                    via = [
                        [round(float(x), _DECIMALS), round(float(y), _DECIMALS)]
                        for x, y in curve[1:-1]
                    ]
            if _length(nodes[start][0], via, nodes[end][0]) < MIN_SEGMENT_LENGTH:
                self.skip("edges of zero length")
                self.warnings.append(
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
        self,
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
                self.fail((*eloc, key), f"edge {eid!r} needs a `{key}` string")
                ok = False
                continue
            ends.append(ref)
            if ref not in nodes and (key == "startNodeId" or ref not in other_nodes):
                where = (
                    "is in another layout; an edge must start in its own layout"
                    if ref in other_nodes
                    else "is not a node of the file"
                )
                self.fail((*eloc, key), f"edge {eid!r} names node {ref!r}, which {where}")
                ok = False
        if not ok:
            return None
        start, end = ends
        if end not in nodes:
            # LIF lets an edge end in another layout (a level change): not part of this roadmap.
            self.skip("edges to another layout")
            return None
        return start, end

    def _trajectory(self, traj: Any, loc: Location, eid: str) -> np.ndarray | None:
        if not isinstance(traj, dict):
            self.fail(loc, f"edge {eid!r}: the trajectory must be an object")
            return None
        degree = traj.get("degree", 1)
        if (
            not _is_number(degree)
            or not math.isfinite(degree)
            or degree != int(degree)
            or degree < 1
        ):
            self.fail(
                (*loc, "degree"), f"edge {eid!r}: degree must be an integer >= 1, not {degree!r}"
            )
            return None
        knots = traj.get("knotVector")
        if not isinstance(knots, list) or not all(_is_number(k) for k in knots):
            self.fail((*loc, "knotVector"), f"edge {eid!r}: knotVector must be a list of numbers")
            return None
        ctrl = traj.get("controlPoints")
        if not isinstance(ctrl, list) or not ctrl:
            self.fail(
                (*loc, "controlPoints"), f"edge {eid!r}: controlPoints must be a list of points"
            )
            return None
        points, weights = [], []
        for k, cp in enumerate(ctrl):
            xy = self._position(cp, (*loc, "controlPoints", k), f"edge {eid!r} control point {k}")
            if xy is None:
                return None
            weight = cp.get("weight", 1.0)
            if not _is_number(weight):
                self.fail(
                    (*loc, "controlPoints", k, "weight"),
                    f"edge {eid!r}: weight must be a number, not {weight!r}",
                )
                return None
            points.append(xy)
            weights.append(float(weight))
        try:
            return sample_nurbs(int(degree), knots, points, weights)
        except ValueError as exc:
            self.fail(loc, f"edge {eid!r}: the trajectory is not a valid NURBS curve: {exc}")
            return None

    # --- vehicle and warnings ------------------------------------------------------------------

    def _vehicle(
        self,
        diameter: float | None,
        v_min: float | None,
        v_max: float | None,
        segments: list[dict[str, Any]],
        chosen: str,
    ) -> dict[str, float]:
        if diameter is None:
            diameter = DEFAULT_DIAMETER
            self.warnings.append(
                f"LIF describes no vehicle geometry; the vehicle diameter is {DEFAULT_DIAMETER:g} m; "
                "give the real one with --diameter"
            )
        limits = [s["v_max"] for s in segments if "v_max" in s]
        if v_max is None:
            if limits:
                v_max, v_max_from = max(limits), "the largest edge maxSpeed"
            else:
                v_max, v_max_from = DEFAULT_V_MAX, "the default"
                self.warnings.append(
                    f"no imported edge gives a maxSpeed for vehicle type {chosen!r}; v_max is "
                    f"{DEFAULT_V_MAX:g} m/s; give the real one with --v-max"
                )
        else:
            v_max_from = "option v_max"
        if v_min is None:
            v_min = min(0.1, v_max / 10)
            if limits and min(limits) <= v_min:
                # An edge slower than v_min could be used by no AGV; stay below every limit.
                v_min = 0.5 * min(limits)
                self.warnings.append(
                    f"the slowest edge allows {min(limits):g} m/s; v_min is {v_min:g} m/s, below it"
                )
        elif v_min >= v_max:
            raise InputError(
                [
                    Problem(
                        self.doc.source,
                        "",
                        f"option v_min {v_min} must be below v_max {v_max} ({v_max_from}); "
                        "lower v_min or give v_max",
                    )
                ]
            )
        else:
            slow = [s["id"] for s in segments if s.get("v_max", math.inf) < v_min]
            if slow:
                self.warnings.append(
                    f"{'edges' if len(slow) > 1 else 'edge'} {listing(slow, 5)} "
                    f"{'allow' if len(slow) > 1 else 'allows'} less than v_min {v_min:g} m/s; "
                    "AGVs whose paths use them will be refused"
                )
        return {"diameter": float(diameter), "v_min": float(v_min), "v_max": float(v_max)}

    def _report_deviations(self) -> None:
        for what, where in self.deviations.items():
            if len(where) == 1:
                self.warnings.append(f"{where[0]}: {what}")
            else:
                self.warnings.append(
                    f"{what} ({len(where)} times: {', '.join(where[:3])}{', ...' if len(where) > 3 else ''})"
                )


def _length(a: tuple[float, float], via: list[list[float]], b: tuple[float, float]) -> float:
    pts = np.array([a, *via, b], dtype=float)
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())
