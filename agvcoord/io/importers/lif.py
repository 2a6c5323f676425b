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

from agvcoord.errors import listing
from agvcoord.io.disk import read_document
from agvcoord.io.importers import ImportResult
from agvcoord.io.importers.lif_account import LifAccount
from agvcoord.io.importers.lif_edges import read_edges
from agvcoord.io.importers.options import (
    GIVEN_V_MAX,
    GIVEN_V_MIN,
    check_options,
    check_speeds,
    default_v_min,
    slow_segments_warning,
)
from agvcoord.model.document import Document, Location

#: Vehicle disc diameter when none is given: LIF holds no vehicle geometry [m].
DEFAULT_DIAMETER = 1.0
#: Default upper speed bound when no usable edge gives a maxSpeed [m/s].
DEFAULT_V_MAX = 1.0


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


class _LifReader(LifAccount):
    """Reads a LIF document into a roadmap: layouts, nodes, stations, the vehicle."""

    def run(
        self,
        layout: str | None,
        vehicle_type: str | None,
        diameter: float | None,
        v_min: float | None,
        v_max: float | None,
    ) -> ImportResult:
        check_options(self.doc.source, diameter=diameter, v_min=v_min, v_max=v_max)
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
        segments, trajectories = read_edges(
            self, edges_raw, loc, nodes, usable, other_nodes, chosen
        )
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

    # --- top level ---------------------------------------------------------------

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
        for nloc, node, nid in self.identified(nodes_raw, (*loc, "nodes"), "node"):
            xy = self.position(node.get("nodePosition"), (*nloc, "nodePosition"), f"node {nid!r}")
            types = self._node_types(node, nloc)
            # A node without a position is still known, so edges to it are not reported too.
            nodes[nid] = (xy or (math.nan, math.nan), types)
        return nodes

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
            v_max_from = GIVEN_V_MAX
        if v_min is None:
            v_min, v_min_from = default_v_min(v_max), "the default"
            if limits and min(limits) <= v_min:
                # LIF's only speeds are its edges' maxSpeed, and a slow edge (fine positioning
                # at a station) is common: a default v_min stays below every edge rather than
                # shutting AGVs out of it (openTCS keeps its default and warns instead).
                v_min = 0.5 * min(limits)
                self.warnings.append(
                    f"the slowest edge allows {min(limits):g} m/s; v_min is {v_min:g} m/s, below it"
                )
        else:
            v_min_from = GIVEN_V_MIN
        check_speeds(self.doc.source, v_min, v_min_from, v_max, v_max_from)
        slow = slow_segments_warning(segments, v_min)
        if slow:
            self.warnings.append(slow)
        return {"diameter": float(diameter), "v_min": float(v_min), "v_max": float(v_max)}

    def _report_deviations(self) -> None:
        for what, where in self.deviations.items():
            if len(where) == 1:
                self.warnings.append(f"{where[0]}: {what}")
            else:
                self.warnings.append(
                    f"{what} ({len(where)} times: {', '.join(where[:3])}{', ...' if len(where) > 3 else ''})"
                )
