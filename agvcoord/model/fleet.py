"""The fleet file of ``export vda5050``: who each AGV of a result is to a master control.

VDA 5050 addresses a vehicle by ``manufacturer`` and ``serialNumber`` under a topic prefix
(``interfaceName``) and the protocol's major version; the nodes of its orders lie on a map
(``mapId``). A fleet file gives these for every AGV id of the snapshots (docs/format.md
section 8).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from agvcoord.model.roadmap import Id

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

#: The versions ``export vda5050`` writes (agvcoord.io.formats.VDA5050_VERSIONS; a test keeps
#: the two equal, as the model layer imports nothing of agvcoord.io).
Version = Literal["2.1.0", "3.0.0"]

#: What VDA 5050 allows in a serial number (it is a level of the MQTT topic).
SERIAL_PATTERN = r"^[A-Za-z0-9_.:-]+$"
#: A level of an MQTT topic: no separator, no wildcard.
TOPIC_LEVEL = r"^[^/+#]+$"


class FleetVehicle(BaseModel):
    """One vehicle as VDA 5050 knows it."""

    model_config = _STRICT
    manufacturer: str = Field(pattern=TOPIC_LEVEL, description="Header and topic manufacturer.")
    serial_number: str = Field(
        pattern=SERIAL_PATTERN,
        description="Header and topic serialNumber (letters, digits, `_ . : -`).",
    )
    version: Version = Field(description="VDA 5050 protocol version the vehicle speaks.")
    map_id: str = Field(min_length=1, description="mapId of the node positions.")
    interface: str = Field(
        default="uagv",
        pattern=r"^[^+#]+$",
        description="Topic prefix (VDA 5050 interfaceName), before the major version.",
    )


class FleetFile(BaseModel):
    """Fleet file of ``agvcoord export vda5050 --fleet``."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, title="Fleet")
    vehicles: dict[Id, FleetVehicle] = Field(
        min_length=1, description="Each AGV id of the snapshots and who it is in VDA 5050."
    )
