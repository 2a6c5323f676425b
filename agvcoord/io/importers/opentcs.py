"""openTCS plant models (the kernel's XML model files) as agvcoord roadmaps.

A plant model holds points (positions in mm), paths between them (speeds in mm/s), vehicles,
locations and blocks. Every point becomes a node named like the point, in metres. Every path
becomes a segment named like the path, from its source to its destination point at the path's
``maxVelocity``; where ``maxReverseVelocity`` is not 0 the path can also be driven backwards and
gets a second segment ``<name>~rev`` the other way. A path with both speeds 0, a locked path and
a path joining two points at the same position are left out and counted.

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
import re
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.parsers import expat

from agvcoord.errors import InputError, Problem
from agvcoord.io.disk import read_bytes
from agvcoord.io.importers import ImportResult

#: Pieces each cubic Bezier curve is cut into; its polyline is shorter than the curve by about
#: ``(turn / BEZIER_SAMPLES)**2 / 24`` of its length (about 4e-4 for a quarter circle).
BEZIER_SAMPLES = 16
#: A path's ``length`` attribute further than this fraction from its geometry is reported.
LENGTH_TOLERANCE = 0.01
#: Default lower speed bound [m/s], unless 10 % of ``v_max`` is smaller.
DEFAULT_V_MIN = 0.1
#: Millimetres per drawing pixel when the model has no ``visualLayout`` (openTCS's default).
DEFAULT_LAYOUT_SCALE = 50.0
#: Id suffix of the segment that drives a path backwards.
REVERSE_SUFFIX = "~rev"
#: Positions closer than this are the same position [mm] (a layout position is a whole mm).
SAME_POSITION_MM = 0.5
#: Problems of one file listed one by one before the rest are summed up.
MAX_PROBLEMS = 20

SUPPORTED_VERSIONS = "0.0.x, 6.x and 7.x"
_SHAPES = ("DIRECT", "ELBOW", "SLANTED", "POLYPATH", "BEZIER", "BEZIER_3")
_VERSION = re.compile(r"(\d+)\.(\d+)\.(\d+)")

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
    _check_options(source, diameter, v_min, v_max)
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
    _check_options(source, diameter, v_min, v_max)
    root = _parse_xml(data, source)
    _check_model(root, source)
    reader = _Reader(source)
    layout = reader.layout(root)
    points = reader.points(root, layout)
    paths = reader.paths(root, points, layout)
    vehicles = reader.vehicles(root)
    reader.raise_problems()

    warnings = reader.warnings
    skipped: Counter[str] = Counter()
    segments: list[dict[str, Any]] = []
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
    slow = [s["id"] for s in segments if s["v_max"] < vehicle["v_min"]]
    if slow:
        warnings.append(
            f"{len(slow)} segments (first {slow[0]!r}) allow less than v_min "
            f"{vehicle['v_min']:g} m/s; give a lower v_min, or AGVs cannot use them"
        )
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
    return ImportResult(roadmap=roadmap, read=read, skipped=dict(skipped), warnings=warnings)


# --- options ------------------------------------------------------------------------------


def _check_options(
    source: str, diameter: float | None, v_min: float | None, v_max: float | None
) -> None:
    problems = [
        Problem(source, "", f"{what} must be a positive finite number [{unit}], not {value!r}")
        for what, value, unit in (
            ("diameter", diameter, "m"),
            ("v_min", v_min, "m/s"),
            ("v_max", v_max, "m/s"),
        )
        if value is not None and not (math.isfinite(value) and value > 0)
    ]
    if not problems and v_min is not None and v_max is not None and v_min >= v_max:
        problems.append(
            Problem(source, "", f"v_min {v_min:g} m/s must be below v_max {v_max:g} m/s")
        )
    if problems:
        raise InputError(problems)


# --- XML ------------------------------------------------------------------------------------


class _DoctypeFound(Exception):
    pass


class _NoDoctype(ET.TreeBuilder):
    """A tree builder that refuses documents with a document type declaration.

    A DOCTYPE can declare entities whose expansion makes a small file huge (the "billion
    laughs"). ElementTree expands them with expat; expat 2.4.1 and newer caps such
    amplification, but which expat a Python links varies, and defusedxml is not a dependency.
    The parser calls ``doctype`` at the end of the declaration, before the document's content
    and so before any entity is used; openTCS never writes a DOCTYPE, so none is accepted.
    (Input from untrusted sources in general is better parsed with defusedxml.)
    """

    def doctype(self, name: str, pubid: str | None, system: str | None) -> None:
        raise _DoctypeFound(name)


def _parse_xml(data: bytes, source: str) -> ET.Element:
    parser = ET.XMLParser(target=_NoDoctype())
    try:
        parser.feed(data)
        root = parser.close()
    except _DoctypeFound as exc:
        raise InputError(
            [
                Problem(
                    source,
                    "",
                    f"the XML has a document type declaration (<!DOCTYPE {exc}>), which openTCS "
                    "never writes and which is refused for safety; remove it",
                )
            ]
        ) from exc
    except ET.ParseError as exc:
        line, column = exc.position
        raise InputError(
            [
                Problem(
                    source,
                    f"line {line} column {column + 1}",
                    f"not well-formed XML: {_reason(exc)}; expected an openTCS plant model",
                )
            ]
        ) from exc
    # openTCS writes no namespace, but a model that passed through other XML tools may carry
    # a default one (<model xmlns="...">), which ElementTree puts into every tag: read the
    # local names.
    for el in root.iter():
        if isinstance(el.tag, str) and el.tag.startswith("{"):
            el.tag = el.tag.rpartition("}")[2]
    return root


def _reason(exc: ET.ParseError) -> str:
    """What expat found wrong, without the position its message repeats."""
    if isinstance(exc.code, int):
        return expat.ErrorString(exc.code)
    return str(exc).split(": line ")[0]


def _check_model(root: ET.Element, source: str) -> None:
    if root.tag != "model":
        raise InputError(
            [
                Problem(
                    source,
                    "root element",
                    f"the root element is <{root.tag}>, not <model>; this is not an openTCS "
                    "plant model",
                )
            ]
        )
    version = root.get("version")
    match = _VERSION.fullmatch(version.strip()) if version is not None else None
    if match is None:
        raise InputError(
            [
                Problem(
                    source,
                    "model",
                    f"the model's version is {version!r}, not a version like '7.0.0'; "
                    "this is not an openTCS plant model",
                )
            ]
        )
    major, minor = int(match[1]), int(match[2])
    if not ((major == 0 and minor == 0) or major in (6, 7)):
        raise InputError(
            [
                Problem(
                    source,
                    "model",
                    f"model version {version} is not one this importer knows; it reads "
                    f"{SUPPORTED_VERSIONS}",
                )
            ]
        )


# --- reading the model ----------------------------------------------------------------------


@dataclass
class _Point:
    name: str
    position: complex  # [mm]
    layout: complex | None  # where the Plant Overview draws it, if it says so [mm]


@dataclass
class _Path:
    name: str
    where: str
    start: str
    end: str
    length: float  # the file's, 0 when absent [mm]
    forward: float  # [mm/s]
    reverse: float  # [mm/s]
    locked: bool
    shape: str
    controls: list[complex]  # drawing pixels


@dataclass
class _Vehicle:
    name: str
    diameter: float | None  # [mm]
    v_max: float  # 0 when unknown [mm/s]


@dataclass
class _Layout:
    scale_x: float
    scale_y: float
    #: ``visualLayout/modelLayoutElement`` properties by object name (model version 0.0.2/3).
    elements: dict[str, dict[str, str]]


class _Reader:
    """Reads the parts of a model, collecting one problem per fault and the warnings."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.problems: list[Problem] = []
        self.warnings: list[str] = []

    def problem(self, where: str, message: str) -> None:
        self.problems.append(Problem(self.source, where, message))

    def raise_problems(self) -> None:
        if not self.problems:
            return
        shown = self.problems[:MAX_PROBLEMS]
        if len(self.problems) > MAX_PROBLEMS:
            shown.append(
                Problem(
                    self.source, "", f"... and {len(self.problems) - MAX_PROBLEMS} more problems"
                )
            )
        raise InputError(shown)

    def number(
        self,
        el: ET.Element,
        attr: str,
        where: str,
        *,
        default: float | None = None,
        unsigned: bool = False,
    ) -> float:
        """The attribute as a finite number; a problem (and 0) when it is missing or bad."""
        text = el.get(attr)
        if text is None:
            if default is not None:
                return default
            self.problem(where, f"the attribute {attr} is missing")
            return 0.0
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or (unsigned and value < 0):
            kind = "a number of 0 or more" if unsigned else "a finite number"
            self.problem(where, f"{attr}={text[:30]!r} is not {kind}")
            return 0.0
        return value

    def name(self, el: ET.Element, kind: str, index: int) -> tuple[str, str]:
        name = el.get("name")
        if not name:
            where = f"{kind} #{index + 1}"
            self.problem(where, f"the {kind} has no name")
            return "", where
        return name, f'{kind} "{name}"'

    def layout(self, root: ET.Element) -> _Layout:
        layouts = root.findall("visualLayout")
        scale_x = scale_y = DEFAULT_LAYOUT_SCALE
        if layouts:
            where = f'visualLayout "{layouts[0].get("name", "")}"'
            scale_x = self.number(layouts[0], "scaleX", where, default=DEFAULT_LAYOUT_SCALE)
            scale_y = self.number(layouts[0], "scaleY", where, default=DEFAULT_LAYOUT_SCALE)
            for attr, value in (("scaleX", scale_x), ("scaleY", scale_y)):
                if value <= 0:
                    self.problem(where, f"{attr} must be above 0 (mm per pixel), not {value:g}")
        elements: dict[str, dict[str, str]] = {}
        for vl in layouts:
            for el in vl.iter("modelLayoutElement"):
                props = {p.get("name", ""): p.get("value", "") for p in el.findall("property")}
                elements.setdefault(el.get("visualizedObjectName", ""), props)
        return _Layout(scale_x, scale_y, elements)

    def points(self, root: ET.Element, layout: _Layout) -> dict[str, _Point]:
        points: dict[str, _Point] = {}
        for i, el in enumerate(root.findall("point")):
            name, where = self.name(el, "point", i)
            if "positionX" in el.attrib or "xPosition" not in el.attrib:
                x_attr, y_attr = "positionX", "positionY"  # 6.x, 7.x
            else:
                x_attr, y_attr = "xPosition", "yPosition"  # 0.0.x
            x = self.number(el, x_attr, where)
            y = self.number(el, y_attr, where)
            if not name:
                continue
            if name in points:
                self.problem(where, f"the point name {name!r} is used twice; names must be unique")
                continue
            points[name] = _Point(name, complex(x, y), self._point_layout(el, name, layout))
        if not points and not self.problems:
            self.problem("", "the model has no points, so there is no roadmap to import")
        return points

    def _point_layout(self, el: ET.Element, name: str, layout: _Layout) -> complex | None:
        """The drawing position of a point where it is kept apart from the model's (0.0.x, 6.x)."""
        pl = el.find("pointLayout")
        candidates: list[tuple[str, str, Any]] = []
        if pl is not None:
            candidates += [
                ("positionX", "positionY", pl.attrib),
                ("xPosition", "yPosition", pl.attrib),
            ]
        candidates.append(("POSITION_X", "POSITION_Y", layout.elements.get(name, {})))
        for x_key, y_key, values in candidates:
            if x_key in values and y_key in values:
                try:
                    x, y = float(values[x_key]), float(values[y_key])
                except ValueError:
                    return None  # only a drawing hint: the model position serves
                if math.isfinite(x) and math.isfinite(y):
                    return complex(x, y)
        return None

    def paths(self, root: ET.Element, points: dict[str, _Point], layout: _Layout) -> list[_Path]:
        paths: list[_Path] = []
        names: set[str] = set()
        for i, el in enumerate(root.findall("path")):
            name, where = self.name(el, "path", i)
            ends: list[str] = []
            for attr in ("sourcePoint", "destinationPoint"):
                ref = el.get(attr)
                if ref is None:
                    self.problem(where, f"the attribute {attr} is missing")
                elif ref not in points:
                    self.problem(where, f"{attr}={ref!r} names no point of the model")
                else:
                    ends.append(ref)
            length = self.number(el, "length", where, default=0.0, unsigned=True)
            forward = self.number(el, "maxVelocity", where, unsigned=True)
            reverse = self.number(el, "maxReverseVelocity", where, unsigned=True)
            locked_text = (el.get("locked") or "false").strip().lower()
            if locked_text not in ("true", "false", "1", "0"):
                self.problem(where, f"locked={el.get('locked')!r} is neither true nor false")
            shape, controls = self._path_shape(el, name, where, layout)
            if name in names:
                self.problem(where, f"the path name {name!r} is used twice; names must be unique")
            if not name or len(ends) != 2:
                continue
            names.add(name)
            start, end = ends
            paths.append(
                _Path(
                    name=name,
                    where=where,
                    start=start,
                    end=end,
                    length=length,
                    forward=forward,
                    reverse=reverse,
                    locked=locked_text in ("true", "1"),
                    shape=shape,
                    controls=controls,
                )
            )
        return paths

    def _path_shape(
        self, el: ET.Element, name: str, where: str, layout: _Layout
    ) -> tuple[str, list[complex]]:
        """The connection type and the control points [drawing pixels] of a path."""
        pl = el.find("pathLayout")
        controls: list[complex] = []
        if pl is not None:  # 0.0.4 and later
            shape = pl.get("connectionType", "DIRECT")
            for cp in pl.findall("controlPoint"):
                controls.append(complex(self.number(cp, "x", where), self.number(cp, "y", where)))
        elif name in layout.elements:  # 0.0.2, 0.0.3
            props = layout.elements[name]
            shape = props.get("CONN_TYPE", "DIRECT")
            text = props.get("CONTROL_POINTS", "").strip().strip(";")
            for pair in filter(None, (p.strip() for p in text.split(";"))):
                try:
                    x, y = (float(v) for v in pair.split(","))
                except ValueError:
                    self.problem(where, f"the control point {pair[:30]!r} is not 'x,y'")
                    continue
                if not (math.isfinite(x) and math.isfinite(y)):
                    self.problem(where, f"the control point {pair[:30]!r} is not finite")
                    continue
                controls.append(complex(x, y))
        else:
            shape = "DIRECT"
        shape = shape.strip().upper()
        need = {"BEZIER": (1, 2), "BEZIER_3": (5,)}.get(shape)
        if shape not in _SHAPES:
            self.problem(where, f"connection type {shape!r} is not one of {', '.join(_SHAPES)}")
        elif need is not None and len(controls) not in need:
            self.problem(
                where,
                f"a {shape} path needs {' or '.join(map(str, need))} control points, "
                f"this one has {len(controls)}",
            )
        return shape, controls

    def vehicles(self, root: ET.Element) -> list[_Vehicle]:
        vehicles: list[_Vehicle] = []
        squared: list[str] = []
        for i, el in enumerate(root.findall("vehicle")):
            name, where = self.name(el, "vehicle", i)
            box = el.find("boundingBox")
            size: float | None = None
            if box is not None:  # 6.x, 7.x: the box is centred on its reference point, which
                # sits at referenceOffset from the point the vehicle's position names.
                length = self.number(box, "length", where, unsigned=True)
                width = self.number(box, "width", where, unsigned=True)
                dx = abs(self.number(box, "referenceOffsetX", where, default=0.0))
                dy = abs(self.number(box, "referenceOffsetY", where, default=0.0))
                size = 2 * math.hypot(length / 2 + dx, width / 2 + dy)
            elif "length" in el.attrib:  # 0.0.x: a length and no width
                length = self.number(el, "length", where, unsigned=True)
                size = math.sqrt(2) * length
                squared.append(name)
            speed = self.number(el, "maxVelocity", where, default=0.0, unsigned=True)
            vehicles.append(_Vehicle(name, size if size else None, speed))
        if squared:
            self.warnings.append(
                f"{len(squared)} vehicles (first {squared[0]!r}) give a length but no width; "
                "each is taken to be as wide as it is long; give diameter to override"
            )
        return vehicles


# --- geometry -------------------------------------------------------------------------------


def _geometry(
    path: _Path, start: _Point, end: _Point, layout: _Layout, warnings: list[str]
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
    vehicles: list[_Vehicle],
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
    if v_max is None:
        speeds = [v.v_max for v in vehicles if v.v_max > 0]
        if speeds:
            v_max = max(speeds) / 1000
        else:
            v_max = max(segment_speeds)
            warnings.append(
                f"no vehicle gives a maxVelocity; v_max is the fastest path's, {v_max:g} m/s"
            )
    if v_min is None:
        v_min = min(DEFAULT_V_MIN, v_max / 10)
    if v_min >= v_max:
        problems.append(
            Problem(source, "", f"v_min {v_min:g} m/s must be below v_max {v_max:g} m/s")
        )
    if problems:
        raise InputError(problems)
    assert diameter is not None
    return {"diameter": float(diameter), "v_min": float(v_min), "v_max": float(v_max)}
