"""Who each AGV of a result is in VDA 5050: the ``--fleet`` file, or defaults for all."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from agvcoord.errors import AgvcoordError, InputError
from agvcoord.io.disk import read_document
from agvcoord.model.document import validate
from agvcoord.model.fleet import FleetFile, FleetVehicle


@dataclass(frozen=True)
class FleetDefault:
    """Who an AGV with no fleet entry is: ``serial_prefix`` + its id from ``manufacturer``."""

    manufacturer: str = "agvcoord"
    serial_prefix: str = ""
    version: str = "2.1.0"
    map_id: str = "map"
    interface: str = "uagv"


def read_fleet(path: str | Path) -> FleetFile:
    """A fleet file (YAML or JSON), validated; :class:`InputError` points at each fault."""
    return validate(FleetFile, read_document(path), InputError)


def fleet_vehicles(
    agv_ids: Iterable[str],
    fleet: FleetFile | None = None,
    default: FleetDefault | None = None,
) -> dict[str, FleetVehicle]:
    """Each AGV id's vehicle: its fleet entry, else the default.

    Raises
    ------
    AgvcoordError
        When an AGV has no entry and there is no default (naming every such AGV), when the
        default makes a serial number VDA 5050 does not allow, or when two AGVs would be the
        same vehicle.
    """
    entries: Mapping[str, FleetVehicle] = fleet.vehicles if fleet is not None else {}
    ids = list(agv_ids)
    missing = [agv for agv in ids if agv not in entries]
    if missing and default is None:
        raise AgvcoordError(
            f"the fleet file has no entry for {', '.join(map(repr, missing))}: add them under "
            "`vehicles`, or give --manufacturer/--serial-prefix for AGVs without one"
        )
    out: dict[str, FleetVehicle] = {}
    for agv in ids:
        if agv in entries:
            out[agv] = entries[agv]
            continue
        assert default is not None
        try:
            out[agv] = FleetVehicle(
                manufacturer=default.manufacturer,
                serial_number=default.serial_prefix + agv,
                version=default.version,  # type: ignore[arg-type]  # checked by the model
                map_id=default.map_id,
                interface=default.interface,
            )
        except ValidationError as exc:
            faults = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
            raise AgvcoordError(
                f"AGV {agv!r} has no fleet entry and the defaults do not make a VDA 5050 "
                f"vehicle of it ({faults}); give it an entry in a --fleet file"
            ) from exc
    seen: dict[tuple[str, str], str] = {}
    for agv, vehicle in out.items():
        key = (vehicle.manufacturer, vehicle.serial_number)
        if key in seen:
            raise AgvcoordError(
                f"AGVs {seen[key]!r} and {agv!r} are both {key[0]}/{key[1]}: every AGV needs "
                "its own manufacturer and serial number"
            )
        seen[key] = agv
    return out
