"""A fleet file for `agvcoord export vda5050` made from an imported plant's vehicles.

openTCS's VDA 5050 driver keeps who a vehicle is to the master control in its properties:
``vda5050:manufacturer``, ``vda5050:serialNumber``, ``vda5050:version``, ``vda5050:mapId``,
``vda5050:interfaceName``. :func:`plant_fleet` turns them into a fleet document
(``schemas/fleet.schema.json``), keyed by the vehicle's name, which is also its AGV id in the
tasks file of ``import opentcs --tasks``. A protocol version the export does not write is
mapped onto the one of its major version it does (``2.0`` -> ``2.1.0``), with a warning.
Vehicles without the properties (the loopback driver's) are left out, with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from agvcoord.errors import InputError, Problem
from agvcoord.io.formats import VDA5050_VERSIONS
from agvcoord.io.importers import ImportResult
from agvcoord.model.document import Document, validate
from agvcoord.model.fleet import FleetFile

#: The properties a vehicle needs to be in the fleet.
REQUIRED = ("manufacturer", "serialNumber")


@dataclass
class PlantFleet:
    """A fleet document and what was assumed making it."""

    document: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


def _version(given: str, vehicle: str, warnings: list[str]) -> str:
    """The export version for a vehicle's ``vda5050:version`` (default the newest 2.x)."""
    if given in VDA5050_VERSIONS:
        return given
    major = given.split(".", 1)[0] if given else "2"
    same = [v for v in VDA5050_VERSIONS if v.split(".", 1)[0] == major]
    if not same:
        raise InputError(
            [
                Problem(
                    vehicle,
                    "vda5050:version",
                    f"VDA 5050 version {given!r}: the export writes {', '.join(VDA5050_VERSIONS)}",
                )
            ]
        )
    chosen = same[-1]
    if given:
        warnings.append(
            f"vehicle {vehicle!r} speaks VDA 5050 {given}; its orders are written as {chosen}"
        )
    return chosen


def plant_fleet(result: ImportResult, source: str = "<fleet>") -> PlantFleet:
    """The fleet document of an imported plant's vehicles that have VDA 5050 properties.

    Raises
    ------
    InputError
        When no vehicle has them, or a version has no major version the export writes.
    """
    warnings: list[str] = []
    vehicles: dict[str, dict[str, str]] = {}
    for name in result.vehicles:
        props = result.vehicle_vda5050.get(name, {})
        missing = [key for key in REQUIRED if not props.get(key)]
        if missing:
            warnings.append(
                f"vehicle {name!r} has no vda5050:{missing[0]} property: left out of the fleet"
            )
            continue
        entry = {
            "manufacturer": props["manufacturer"],
            "serial_number": props["serialNumber"],
            "version": _version(props.get("version", ""), name, warnings),
            "map_id": props.get("mapId") or "map",
        }
        if props.get("interfaceName"):
            entry["interface"] = props["interfaceName"]
        vehicles[name] = entry
    if not vehicles:
        raise InputError(
            [
                Problem(
                    source,
                    "",
                    "no vehicle of the plant has the vda5050:manufacturer and "
                    "vda5050:serialNumber properties of openTCS's VDA 5050 driver; write the "
                    "fleet file by hand (`agvcoord schema fleet`)",
                )
            ]
        )
    document = {"vehicles": vehicles}
    validate(FleetFile, Document(document, source), InputError)
    return PlantFleet(document, warnings)
