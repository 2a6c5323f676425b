"""The XML of an openTCS plant model read into its points, paths, vehicles, locations, blocks
and layout.

:func:`parse_xml` parses the bytes (refusing any document type declaration, through
defusedxml), :func:`check_model` checks that they are a plant model of a known version, and a
:class:`PlantReader` reads its parts, one problem per fault. Building the roadmap from them is
:mod:`agvcoord.io.importers.opentcs`'s.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any
from xml.parsers import expat

import defusedxml
import defusedxml.ElementTree

from agvcoord.errors import InputError, Problem

#: Millimetres per drawing pixel when the model has no ``visualLayout`` (openTCS's default).
DEFAULT_LAYOUT_SCALE = 50.0
#: Problems of one file listed one by one before the rest are summed up.
MAX_PROBLEMS = 20

SUPPORTED_VERSIONS = "0.0.x, 6.x and 7.x"
SHAPES = ("DIRECT", "ELBOW", "SLANTED", "POLYPATH", "BEZIER", "BEZIER_3")
_VERSION = re.compile(r"(\d+)\.(\d+)\.(\d+)")


def parse_xml(data: bytes, source: str) -> ET.Element:
    try:
        # A DOCTYPE can declare entities whose expansion makes a small file huge (the
        # "billion laughs") or that read other files; openTCS never writes one.
        root = defusedxml.ElementTree.fromstring(data, forbid_dtd=True)
    except defusedxml.DTDForbidden as exc:
        raise InputError(
            [
                Problem(
                    source,
                    "",
                    f"the XML has a document type declaration (<!DOCTYPE {exc.name}>), which "
                    "openTCS never writes and which is refused for safety; remove it",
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


def check_model(root: ET.Element, source: str) -> None:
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


@dataclass
class PlantPoint:
    name: str
    position: complex  # [mm]
    layout: complex | None  # where the Plant Overview draws it, if it says so [mm]
    kind: str  # the point's type: HALT_POSITION, PARK_POSITION (REPORT_POSITION in 0.0.x)


@dataclass
class PlantPath:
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
class PlantVehicle:
    name: str
    diameter: float | None  # [mm]
    v_max: float  # 0 when unknown [mm/s]
    #: Its ``vda5050:*`` properties, the prefix left out (``manufacturer``, ``serialNumber``).
    vda5050: dict[str, str] = field(default_factory=dict)


@dataclass
class PlantLocation:
    name: str
    where: str
    kind: str  # the location type's name
    locked: bool
    links: list[str]  # names of the points it links to, in file order


@dataclass
class PlantBlock:
    name: str
    where: str
    members: list[str]  # names of points, paths and locations, in file order


@dataclass
class PlantLayout:
    scale_x: float
    scale_y: float
    #: ``visualLayout/modelLayoutElement`` properties by object name (model version 0.0.2/3).
    elements: dict[str, dict[str, str]]


class PlantReader:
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

    def flag(self, el: ET.Element, attr: str, where: str) -> bool:
        """The boolean attribute (false when absent); a problem when it is neither."""
        text = (el.get(attr) or "false").strip().lower()
        if text not in ("true", "false", "1", "0"):
            self.problem(where, f"{attr}={el.get(attr)!r} is neither true nor false")
        return text in ("true", "1")

    def name(self, el: ET.Element, kind: str, index: int) -> tuple[str, str]:
        name = el.get("name")
        if not name:
            where = f"{kind} #{index + 1}"
            self.problem(where, f"the {kind} has no name")
            return "", where
        return name, f'{kind} "{name}"'

    def layout(self, root: ET.Element) -> PlantLayout:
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
        return PlantLayout(scale_x, scale_y, elements)

    def points(self, root: ET.Element, layout: PlantLayout) -> dict[str, PlantPoint]:
        points: dict[str, PlantPoint] = {}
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
            kind = (el.get("type") or "HALT_POSITION").strip().upper()
            points[name] = PlantPoint(
                name, complex(x, y), self._point_layout(el, name, layout), kind
            )
        if not points and not self.problems:
            self.problem("", "the model has no points, so there is no roadmap to import")
        return points

    def _point_layout(self, el: ET.Element, name: str, layout: PlantLayout) -> complex | None:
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

    def paths(
        self, root: ET.Element, points: dict[str, PlantPoint], layout: PlantLayout
    ) -> list[PlantPath]:
        paths: list[PlantPath] = []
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
            locked = self.flag(el, "locked", where)
            shape, controls = self._path_shape(el, name, where, layout)
            if name in names:
                self.problem(where, f"the path name {name!r} is used twice; names must be unique")
            if not name or len(ends) != 2:
                continue
            names.add(name)
            start, end = ends
            paths.append(
                PlantPath(
                    name=name,
                    where=where,
                    start=start,
                    end=end,
                    length=length,
                    forward=forward,
                    reverse=reverse,
                    locked=locked,
                    shape=shape,
                    controls=controls,
                )
            )
        return paths

    def _path_shape(
        self, el: ET.Element, name: str, where: str, layout: PlantLayout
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
        if shape not in SHAPES:
            self.problem(where, f"connection type {shape!r} is not one of {', '.join(SHAPES)}")
        elif need is not None and len(controls) not in need:
            self.problem(
                where,
                f"a {shape} path needs {' or '.join(map(str, need))} control points, "
                f"this one has {len(controls)}",
            )
        return shape, controls

    def vehicles(self, root: ET.Element) -> list[PlantVehicle]:
        vehicles: list[PlantVehicle] = []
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
            vda = {
                p.get("name", "")[len("vda5050:") :].strip(): p.get("value", "").strip()
                for p in el.findall("property")
                if p.get("name", "").startswith("vda5050:")
            }
            vehicles.append(PlantVehicle(name, size if size else None, speed, vda))
        if squared:
            self.warnings.append(
                f"{len(squared)} vehicles (first {squared[0]!r}) give a length but no width; "
                "each is taken to be as wide as it is long; give diameter to override"
            )
        return vehicles

    def locations(self, root: ET.Element) -> list[PlantLocation]:
        """The locations with the points they link to (``<link point=...>``, every version)."""
        locations: list[PlantLocation] = []
        for i, el in enumerate(root.findall("location")):
            name, where = self.name(el, "location", i)
            locked = self.flag(el, "locked", where)
            links = [link.get("point", "") for link in el.findall("link")]
            if not name:
                continue
            kind = el.get("type", "")
            locations.append(PlantLocation(name, where, kind, locked, [p for p in links if p]))
        return locations

    def blocks(self, root: ET.Element) -> list[PlantBlock]:
        """The blocks with the names of their members (``<member name=...>``, every version)."""
        blocks: list[PlantBlock] = []
        for i, el in enumerate(root.findall("block")):
            name, where = self.name(el, "block", i)
            members = [m.get("name", "") for m in el.findall("member")]
            if name:
                blocks.append(PlantBlock(name, where, [m for m in members if m]))
        return blocks
