"""The session of ``export vda5050 --session DIR``: what a master control remembers between
exports, so that the next export continues header ids and updates running orders.

VDA 5050 section 6.2: ``headerId`` is per topic and increases by one with every message;
section 6.6: an order update keeps the ``orderId``, increases ``orderUpdateId`` by one and its
first node is the last released (base) node of the order it updates, with the same
``sequenceId``. The session file holds, per vehicle (``manufacturer/serialNumber``), the last
header id used per topic and the running order as the export left it, every message of the
export counted as sent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from agvcoord.errors import InputError
from agvcoord.io.disk import make_directory, read_document, write_atomic
from agvcoord.model.document import validate

#: The session's file in ``--session DIR``.
SESSION_FILE = "vda5050-session.json"

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class RunningOrder(BaseModel):
    """A vehicle's order as the last export left it."""

    model_config = _STRICT
    order_id: str = Field(min_length=1)
    order_update_id: int = Field(ge=0)
    last_node_id: str = Field(min_length=1, description="Its last released (base) node.")
    last_sequence_id: int = Field(ge=0, description="The sequenceId of that node.")
    orders: int = Field(default=1, ge=1, description="Orders this vehicle was given.")


class SessionVehicle(BaseModel):
    model_config = _STRICT
    header_ids: dict[str, int] = Field(
        default_factory=dict, description="Last headerId sent, per topic."
    )
    order: RunningOrder | None = None


class Session(BaseModel):
    """Session file (``vda5050-session.json`` in the ``--session`` folder)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, title="Session")
    format: Literal["agvcoord-vda5050-session"] = "agvcoord-vda5050-session"
    vehicles: dict[str, SessionVehicle] = Field(
        default_factory=dict, description="By `manufacturer/serialNumber`."
    )


def vehicle_key(manufacturer: str, serial_number: str) -> str:
    """How the session names a vehicle: VDA 5050 identifies it by these two."""
    return f"{manufacturer}/{serial_number}"


def read_session(folder: str | Path) -> Session:
    """The session kept in ``folder``; an empty one when the folder or its file is new."""
    path = Path(folder) / SESSION_FILE
    if not path.exists():
        return Session()
    return validate(Session, read_document(path), InputError)


def write_session(folder: str | Path, session: Session) -> None:
    """Write the session atomically into ``folder`` (made if missing)."""
    make_directory(folder)
    text = session.model_dump_json(indent=1, exclude_none=True) + "\n"
    write_atomic(Path(folder) / SESSION_FILE, text)
