"""openTCS plant models (the kernel's XML model files) as agvcoord roadmaps.

A plant model holds points (positions in mm), paths between them (speeds in mm/s), vehicles,
locations and blocks. Every point becomes a node named like the point, in metres. Every path
becomes a segment named like the path, from its source to its destination point at the path's
``maxVelocity``; where ``maxReverseVelocity`` is not 0 the path can also be driven backwards and
gets a second segment ``<name>~rev`` the other way. A path with both speeds 0, a locked path and
a path joining two points at the same position are left out and counted.

The plant's other parts come along in the :class:`ImportResult`: its blocks as the segments
they hold (a path member gives its segments, point members the segments between points of the
block; members that are locations or paths left out are counted and warned about), its
locations as stations (one per location and point it links to; locked locations are left
out), its parking positions and the names of its vehicles.

Path shapes come from the path's layout: ``BEZIER`` (a cubic curve shaped by two control
points), ``BEZIER_3`` (two cubic curves shaped by five control points, joined at the third) and
``POLYPATH`` (a polyline through the control points). Control points are in the Plant
Overview's drawing coordinates: pixels of ``scaleX`` x ``scaleY`` mm (the model's
``visualLayout``; 50 when absent), with the y axis pointing down. Curves become polylines of
:data:`BEZIER_SAMPLES` pieces per cubic. ``DIRECT``, ``ELBOW`` and ``SLANTED`` paths are straight
(the Plant Overview draws the last two bent, in a way the model does not record).

Model versions 6.x and 7.x (``positionX`` on points, ``boundingBox`` on vehicles) and the older
0.0.x layouts (``xPosition`` on points, a vehicle ``length`` only, path shapes in a
``pathLayout`` or in ``visualLayout/modelLayoutElement`` properties) are read.

:func:`parse_opentcs` builds the roadmap from the file's bytes; :func:`import_opentcs` reads the
file.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Collection
from pathlib import Path
from typing import Any

from agvcoord.errors import InputError, Problem
from agvcoord.io.disk import read_bytes
from agvcoord.io.importers import ImportResult
from agvcoord.io.importers.opentcs_xml import (
    PlantBlock,
    PlantLayout,
    PlantLocation,
    PlantPath,
    PlantPoint,
    PlantReader,
    PlantVehicle,
    check_model,
    parse_xml,
)
from agvcoord.io.importers.options import (
    GIVEN_V_MAX,
    GIVEN_V_MIN,
    check_options,
    default_v_min,
    slow_segments_warning,
    speed_problems,
)

#: Pieces each cubic Bezier curve is cut into; its polyline is shorter than the curve by about
#: ``(turn / BEZIER_SAMPLES)**2 / 24`` of its length (about 4e-4 for a quarter circle).
BEZIER_SAMPLES = 16
#: A path's ``length`` attribute further than this fraction from its geometry is reported.
LENGTH_TOLERANCE = 0.01
#: Id suffix of the segment that drives a path backwards.
REVERSE_SUFFIX = "~rev"
#: Positions closer than this are the same position [mm] (a layout position is a whole mm).
SAME_POSITION_MM = 0.5


_SKIP_NO_DIRECTION = "paths with no allowed direction"
_SKIP_LOCKED = "paths locked"
_SKIP_SAME_POSITION = "paths joining points at the same position"


def import_opentcs(
    path: Path,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
) -> ImportResult:
    """Read an openTCS plant model (``.xml``, model version 0.0.x, 6.x or 7.x) as a roadmap.

    Parameters
    ----------
    path
        The plant model file; the model's ``name`` attribute names the roadmap.
    diameter
        Vehicle disc diameter delta [m]; default: the disc, centred on a vehicle's position,
        that encloses the largest vehicle's bounding box (its diagonal when the box is centred
        there; a 0.0.x vehicle gives only a length and is taken to be square).
    v_min
        Default lower speed bound [m/s]; default 0.1, or 10 % of ``v_max`` if that is smaller.
    v_max
        Default upper speed bound [m/s]; default: the fastest vehicle's ``maxVelocity``.

    Raises
    ------
    InputError
        When an option is out of range, or the file is unreadable, not XML, not an openTCS
        plant model, or a model whose points and paths cannot make a roadmap.
    """
    source = str(path)
    check_options(source, diameter=diameter, v_min=v_min, v_max=v_max)
    raw = read_bytes(Path(path))
    return parse_opentcs(raw, source, diameter=diameter, v_min=v_min, v_max=v_max)


def parse_opentcs(
    data: bytes,
    source: str,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
) -> ImportResult:
    """Build the roadmap of an openTCS plant model given as bytes; see :func:`import_opentcs`.

    ``source`` names the data in problems and warnings.
    """
    check_options(source, diameter=diameter, v_min=v_min, v_max=v_max)
    root = parse_xml(data, source)
    check_model(root, source)
    reader = PlantReader(source)
    layout = reader.layout(root)
    points = reader.points(root, layout)
    paths = reader.paths(root, points, layout)
    vehicles = reader.vehicles(root)
    locations = reader.locations(root)
    blocks = reader.blocks(root)
    reader.raise_problems()

    warnings = reader.warnings
    skipped: Counter[str] = Counter()
    segments: list[dict[str, Any]] = []
    of_path: dict[str, list[str]] = {}  # path name -> its segments' ids
    used: set[str] = set()
    refitted: list[str] = []
    for path in paths:
        if path.locked:
            skipped[_SKIP_LOCKED] += 1
            warnings.append(f"{path.where} is locked, so it is left out; unlock it to import it")
            continue
        if path.forward == 0 and path.reverse == 0:
            skipped[_SKIP_NO_DIRECTION] += 1
            continue
        start, end = points[path.start], points[path.end]
        if abs(start.position - end.position) < SAME_POSITION_MM:
            skipped[_SKIP_SAME_POSITION] += 1
            warnings.append(
                f"{path.where} joins {path.start!r} and {path.end!r}, which are at the same "
                "position; it would be a segment of length 0, so it is left out"
            )
            continue
        line, refit = _geometry(path, start, end, layout, warnings)
        if refit:
            refitted.append(path.name)
        length = sum(abs(q - p) for p, q in itertools.pairwise(line))
        if path.length and abs(path.length - length) > LENGTH_TOLERANCE * length:
            off = (path.length - length) / length
            warnings.append(
                f"{path.where}: its length attribute, {path.length:g} mm, is {abs(off):.1%} "
                f"{'longer' if off > 0 else 'shorter'} than its geometry, {length:.0f} mm; the "
                "roadmap uses the geometry"
            )
        via = [[round(z.real / 1000, 6), round(z.imag / 1000, 6)] for z in line[1:-1]]
        for sid, frm, to, speed, pts in (
            (path.name, path.start, path.end, path.forward, via),
            (path.name + REVERSE_SUFFIX, path.end, path.start, path.reverse, via[::-1]),
        ):
            if speed == 0:
                continue
            if sid in used:
                raise InputError(
                    [
                        Problem(
                            source,
                            path.where,
                            f"the segment id {sid!r} is taken by another path; rename one of them",
                        )
                    ]
                )
            used.add(sid)
            segment: dict[str, Any] = {"id": sid, "from": frm, "to": to}
            if pts:
                segment["via"] = pts
            segment["v_max"] = speed / 1000
            segments.append(segment)
            of_path.setdefault(path.name, []).append(sid)
    if refitted:
        warnings.append(
            f"{len(refitted)} curved paths (first {refitted[0]!r}) are drawn between layout "
            "positions other than their points' positions; their shapes were moved, turned and "
            "scaled onto the points"
        )
    if not segments:
        reasons = ", ".join(f"{n} {why}" for why, n in skipped.items()) or "the model has none"
        raise InputError(
            [Problem(source, "", f"no path can become a segment ({reasons}); nothing to import")]
        )

    speeds = [s["v_max"] for s in segments]
    vehicle = _vehicle(source, vehicles, speeds, diameter, v_min, v_max, warnings)
    slow = slow_segments_warning(segments, vehicle["v_min"])
    if slow:
        warnings.append(slow)
    roadmap: dict[str, Any] = {
        "name": root.get("name") or None,
        "vehicle": vehicle,
        "nodes": [
            {
                "id": pt.name,
                "x": round(pt.position.real / 1000, 6),
                "y": round(pt.position.imag / 1000, 6),
            }
            for pt in points.values()
        ],
        "segments": segments,
    }
    if roadmap["name"] is None:
        del roadmap["name"]
    read = {
        "points": len(points),
        "paths": len(paths),
        "vehicles": len(vehicles),
        "locations": len(root.findall("location")),
        "blocks": len(root.findall("block")),
    }
    others = {p.name: "a path left out of the roadmap" for p in paths if p.name not in of_path}
    others.update((loc.name, "a location") for loc in locations)
    held = _blocks(blocks, of_path, segments, points, others, skipped, warnings)
    stations = _stations(locations, points, skipped, warnings)
    return ImportResult(
        roadmap=roadmap,
        read=read,
        skipped=dict(skipped),
        warnings=warnings,
        blocks=held,
        stations=stations,
        parking=[pt.name for pt in points.values() if pt.kind == "PARK_POSITION"],
        vehicles=[v.name for v in vehicles],
        vehicle_vda5050={v.name: v.vda5050 for v in vehicles if v.vda5050},
    )


# --- blocks and stations ----------------------------------------------------------------------

_SKIP_MEMBER = "block members not in the roadmap"
_SKIP_BLOCK = "blocks holding no segment"
_SKIP_LOCATION_LOCKED = "locations locked"
_SKIP_LINK = "location links to no point"


def _blocks(
    blocks: list[PlantBlock],
    of_path: dict[str, list[str]],
    segments: list[dict[str, Any]],
    points: Collection[str],
    left_out_of_roadmap: dict[str, str],
    skipped: Counter[str],
    warnings: list[str],
) -> dict[str, list[str]]:
    """Each block's segments, in roadmap order: those of its paths, and those that start and
    end at its points; ``skipped`` and ``warnings`` get the rest.

    ``of_path`` maps each imported path to its segments' ids, ``points`` are the points (each
    a node) and ``left_out_of_roadmap`` names what the model's other names are (a path left
    out, a location).
    """
    out: dict[str, list[str]] = {}
    for block in blocks:
        held: set[str] = set()
        block_points: set[str] = set()
        left_out: list[str] = []
        for member in block.members:
            if member in of_path:
                held.update(of_path[member])
            elif member in points:
                block_points.add(member)
            else:
                left_out.append(
                    f"{member!r}, {left_out_of_roadmap.get(member, 'not in the model')}"
                )
        held.update(
            s["id"] for s in segments if s["from"] in block_points and s["to"] in block_points
        )
        if left_out:
            skipped[_SKIP_MEMBER] += len(left_out)
            more = ", ..." if len(left_out) > 5 else ""
            are = "member is" if len(left_out) == 1 else "members are"
            warnings.append(
                f"{block.where}: {len(left_out)} {are} no part of the roadmap "
                f"({'; '.join(left_out[:5])}{more}); the block holds the rest"
            )
        if not held:
            skipped[_SKIP_BLOCK] += 1
            warnings.append(f"{block.where} holds no segment of the roadmap, so it is left out")
            continue
        out[block.name] = [s["id"] for s in segments if s["id"] in held]
    return out


def _stations(
    locations: list[PlantLocation],
    points: dict[str, PlantPoint],
    skipped: Counter[str],
    warnings: list[str],
) -> list[dict[str, str]]:
    """One station per location and point it links to, in file order; locked locations and
    links to no point are left out, counted in ``skipped`` and warned about."""
    stations: list[dict[str, str]] = []
    for loc in locations:
        if loc.locked and loc.links:
            skipped[_SKIP_LOCATION_LOCKED] += 1
            warnings.append(
                f"{loc.where} is locked, so it is no station; unlock it to import it as one"
            )
            continue
        for node in loc.links:
            if node not in points:
                skipped[_SKIP_LINK] += 1
                warnings.append(f"{loc.where} links to {node!r}, which is no point of the model")
                continue
            stations.append({"location": loc.name, "node": node, "type": loc.kind})
    return stations


# --- geometry -------------------------------------------------------------------------------


def _geometry(
    path: PlantPath, start: PlantPoint, end: PlantPoint, layout: PlantLayout, warnings: list[str]
) -> tuple[list[complex], bool]:
    """The path as a polyline [mm] from start to end, and whether its drawing was refitted."""
    a, b = start.position, end.position
    if path.shape in ("ELBOW", "SLANTED"):
        warnings.append(
            f"{path.where} is drawn {path.shape}; it is taken as the straight line between its "
            "points"
        )
    if path.shape in ("DIRECT", "ELBOW", "SLANTED") or not path.controls:
        return [a, b], False
    # Drawing pixels to millimetres: the screen's y axis points down, the model's up.
    controls = [complex(c.real * layout.scale_x, -c.imag * layout.scale_y) for c in path.controls]
    a_drawn = a if start.layout is None else start.layout
    b_drawn = b if end.layout is None else end.layout
    refit = abs(a_drawn - a) >= SAME_POSITION_MM or abs(b_drawn - b) >= SAME_POSITION_MM
    if refit:
        # Older models keep a drawing position apart from each point's position; the curve was
        # drawn between the former. The similarity that takes the drawn ends onto the points
        # keeps its shape.
        if abs(b_drawn - a_drawn) < SAME_POSITION_MM:
            warnings.append(
                f"{path.where} is drawn between two points at the same place in the layout; it "
                "is taken as the straight line between its points"
            )
            return [a, b], False
        k = (b - a) / (b_drawn - a_drawn)
        controls = [a + (c - a_drawn) * k for c in controls]
    if path.shape == "POLYPATH":
        return [a, *controls, b], refit
    if path.shape == "BEZIER":
        if len(controls) == 1:  # a quadratic curve, as a cubic
            c1 = a + (controls[0] - a) * (2 / 3)
            c2 = b + (controls[0] - b) * (2 / 3)
        else:
            c1, c2 = controls
        return [a, *_cubic(a, c1, c2, b), b], refit
    # BEZIER_3: two cubic curves, joined at the third control point (openTCS PathConnection)
    c = controls
    return [a, *_cubic(a, c[0], c[1], c[2]), c[2], *_cubic(c[2], c[3], c[4], b), b], refit


def _cubic(p0: complex, p1: complex, p2: complex, p3: complex) -> list[complex]:
    """Points of a cubic Bezier curve at ``t = i / BEZIER_SAMPLES``, both ends left out."""
    out = []
    for i in range(1, BEZIER_SAMPLES):
        t = i / BEZIER_SAMPLES
        u = 1 - t
        out.append(u * u * u * p0 + 3 * u * u * t * p1 + 3 * u * t * t * p2 + t * t * t * p3)
    return out


# --- vehicle ----------------------------------------------------------------------------------


def _vehicle(
    source: str,
    vehicles: list[PlantVehicle],
    segment_speeds: list[float],
    diameter: float | None,
    v_min: float | None,
    v_max: float | None,
    warnings: list[str],
) -> dict[str, float]:
    """The roadmap's vehicle [m, m/s], defaults taken from the model's vehicles."""
    problems: list[Problem] = []
    if diameter is None:
        sizes = [v.diameter for v in vehicles if v.diameter]
        if sizes:
            # Rounded up to a micrometre, so that the disc still encloses every vehicle.
            diameter = math.ceil(max(sizes) * 1e3 - 1e-6) / 1e6
        else:
            problems.append(
                Problem(
                    source,
                    "",
                    "the model has no vehicle with a size (a boundingBox, or a length in models "
                    "0.0.x) to take the AGV diameter from; give diameter",
                )
            )
    v_max_from = GIVEN_V_MAX
    if v_max is None:
        speeds = [v.v_max for v in vehicles if v.v_max > 0]
        if speeds:
            v_max, v_max_from = max(speeds) / 1000, "the fastest vehicle's maxVelocity"
        else:
            v_max, v_max_from = max(segment_speeds), "the fastest path's maxVelocity"
            warnings.append(
                f"no vehicle gives a maxVelocity; v_max is the fastest path's, {v_max:g} m/s"
            )
    v_min_from = GIVEN_V_MIN
    if v_min is None:
        # A default that stays above slow paths (warned about), unlike LIF's: a plant model
        # gives the vehicles' own maximum, and its paths' limits are its own business.
        v_min, v_min_from = default_v_min(v_max), "the default"
    problems += speed_problems(source, v_min, v_min_from, v_max, v_max_from)
    if problems:
        raise InputError(problems)
    assert diameter is not None
    return {"diameter": float(diameter), "v_min": float(v_min), "v_max": float(v_max)}
