"""When each stretch of an AGV's path is released, and the timeline of messages that says so.

``release="all"`` releases every AGV's whole path at time 0: one order each. ``"zones"``
holds an AGV at a *decision point*, the last node of its order before the entrance of a
conflict zone it does not own yet, and releases the stretch after it by an order update:

- an AGV owns a zone it goes through first from the start, and one it goes through second
  once the first has left it (the first's window end, ``conflicts[].windows``);
- where the zone starts along the AGV's path is ``conflicts[].intervals`` (geometry zones,
  [m from where the AGV stood at time 0]), else the start of its first zone segment
  (``conflicts[].segments``), else where the schedule has it at its window's start;
- a wait of the schedule (``wait`` > 0 at a segment's start) holds the AGV at that node until
  the plan has it drive off: the AGV stands at the decision point until the update comes;
- an update is never later than the plan has the AGV leave the decision point: for a
  follower, whose window overlaps its leader's, and for a decision point well before the
  zone, the plan's departure comes first. A timeline that followed the plan to the letter
  thus never holds an AGV longer than the plan does; it holds AGVs that run early;
- a wait where the AGV stands at time 0, part-way along its first edge, has no node to hold
  it at: the timeline pauses it there, instant actions ``startPause`` at 0 and ``stopPause``
  when the plan has it drive off (topic ``.../instantActions``);
- a zone whose entrance lies before the first node the AGV can stop at (it is in it or on the
  edge into it at time 0) is released at once: the start positions decide it.

Each stretch of the path is released once every hold before it is over: the releases of an
AGV come at non-decreasing times, the first at 0, and the last releases the path's end.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import PurePath
from typing import Any, Literal

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.io.formats import VDA5050_VERSIONS
from agvcoord.io.vda5050.fleet import FleetDefault, fleet_vehicles
from agvcoord.io.vda5050.orders import OrderPath, check_order, order_message, order_path
from agvcoord.io.vda5050.session import RunningOrder, Session, SessionVehicle, vehicle_key
from agvcoord.model.fleet import FleetVehicle
from agvcoord.model.result import Conflict, Result, VehicleSchedule
from agvcoord.model.snapshot import Snapshot, Vehicle
from agvcoord.solve.verification import verify_result

Release = Literal["all", "zones"]
RELEASES = ("all", "zones")

#: A node lies before a zone's entrance when it is less than this beyond it [m].
ENTRANCE_TOLERANCE = 1e-9

_UTC_TIME = re.compile(r"(\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2})(\.\d+)?Z")


@dataclass(frozen=True)
class Export:
    """What ``export vda5050`` sends and the session after it.

    ``lines`` are ``{"at": [s], "topic": ..., "message": order}`` in order of ``at`` (and of
    the result's AGVs at one time); ``session`` counts every one of them as sent.
    """

    lines: list[dict[str, Any]]
    session: Session

    @property
    def orders(self) -> list[dict[str, Any]]:
        """The orders and order updates, without the instant actions."""
        return [line["message"] for line in self.lines if line["topic"].endswith("/order")]

    @property
    def pauses(self) -> int:
        """How many instant actions (``startPause``/``stopPause``) the timeline holds."""
        return sum(1 for line in self.lines if line["topic"].endswith("/instantActions"))


def export_vda5050(
    snapshot: Snapshot,
    result: Result,
    vehicles: Mapping[str, FleetVehicle],
    release: Release = "all",
    session: Session | None = None,
    timestamp: str | None = None,
    merge_pieces: bool = False,
) -> Export:
    """The VDA 5050 messages of a verified result: per AGV an order and its updates.

    Parameters
    ----------
    vehicles
        Each AGV id's vehicle (:func:`~agvcoord.io.vda5050.fleet.fleet_vehicles`).
    release
        ``all``: the whole path released at once; ``zones``: up to the next conflict zone the
        AGV does not own yet, the rest as horizon, extended by updates (module docstring).
    session
        What earlier exports sent; an AGV whose path starts at the last released node of its
        running order gets an update of it, any other a new order.
    timestamp
        ISO 8601 UTC time ending in ``Z`` of every message; now when None.

    Raises
    ------
    AgvcoordError
        When the result is infeasible or fails :func:`verify_result` for this snapshot, when
        it waits and ``release`` is ``all``, or when an AGV has no vehicle.
    """
    if release not in RELEASES:
        raise AgvcoordError(f"unknown release {release!r}; choose one of {', '.join(RELEASES)}")
    stamp = _timestamp(timestamp)
    _check_result(snapshot, result, release)
    missing = [s.id for s in result.vehicles if s.id not in vehicles]
    if missing:
        raise AgvcoordError(f"no VDA 5050 vehicle given for {', '.join(map(repr, missing))}")
    state = (session or Session()).model_copy(deep=True)
    by_id = {veh.id: veh for veh in snapshot.vehicles}
    base_id = f"{_snapshot_name(snapshot)}-"
    digest = _plan_digest(snapshot, result)
    lines: list[dict[str, Any]] = []
    for sched in result.vehicles:
        path = order_path(snapshot.roadmap, by_id[sched.id], sched, merge_pieces)
        if release == "zones":
            holds = zone_holds(path, by_id[sched.id], sched, result.conflicts)
        else:
            holds = []
        steps = release_steps(path, holds)
        lines += pause_lines(path, vehicles[sched.id], state, stamp)
        lines += _messages(
            path, vehicles[sched.id], steps, state, base_id + sched.id, digest, stamp
        )
    lines.sort(key=lambda line: line["at"])
    return Export(lines, state)


def orders_from_result(
    snapshot: Snapshot,
    result: Result,
    version: str = VDA5050_VERSIONS[0],
    manufacturer: str = "agvcoord",
    serial_prefix: str = "",
    timestamp: str | None = None,
    map_id: str = "map",
) -> list[dict[str, Any]]:
    """One order per AGV with its whole path released, every AGV the same ``manufacturer``
    and ``serialNumber`` ``serial_prefix`` + its id: :func:`export_vda5050` without a fleet.

    Raises
    ------
    AgvcoordError
        As :func:`export_vda5050`, and for an unsupported ``version``.
    """
    if version not in VDA5050_VERSIONS:
        raise AgvcoordError(
            f"unsupported VDA 5050 version {version!r}; choose one of {', '.join(VDA5050_VERSIONS)}"
        )
    default = FleetDefault(manufacturer, serial_prefix, version, map_id)
    vehicles = fleet_vehicles([s.id for s in result.vehicles], None, default)
    return export_vda5050(snapshot, result, vehicles, timestamp=timestamp).orders


def topic(vehicle: FleetVehicle, name: str = "order") -> str:
    """The MQTT topic of a vehicle's messages: ``interface/vMAJOR/manufacturer/serial/name``."""
    major = vehicle.version.split(".", 1)[0]
    return f"{vehicle.interface}/v{major}/{vehicle.manufacturer}/{vehicle.serial_number}/{name}"


def zone_holds(
    path: OrderPath, vehicle: Vehicle, sched: VehicleSchedule, conflicts: list[Conflict]
) -> list[tuple[int, float]]:
    """Where and until when the AGV is held: ``(node index of the order, release [s])``.

    A wait where it stands at time 0, past the start node of its first segment, is no hold
    at a node: :func:`pause_lines` carries it.
    """
    holds: list[tuple[int, float]] = []
    for i, stop in enumerate(path.stops):
        if stop.wait <= 0:
            continue
        if not stop.can_hold:
            continue  # it stands part-way along its first edge: a pause holds it (pause_lines)
        holds.append((i, _floor_ms(stop.departure)))
    for conflict in conflicts:
        if vehicle.id not in conflict.vehicles or conflict.first == vehicle.id:
            continue
        entrance = _entrance(conflict, vehicle, sched)
        before = [
            i
            for i, stop in enumerate(path.stops)
            if stop.can_hold and stop.position <= entrance + ENTRANCE_TOLERANCE
        ]
        if not before:
            continue  # in the zone, or on the edge into it, at time 0
        i = before[-1]
        owned = conflict.windows[conflict.first][1]
        holds.append((i, _floor_ms(min(owned, path.stops[i].departure))))
    return holds


def pause_lines(
    path: OrderPath, vehicle: FleetVehicle, session: Session, stamp: str
) -> list[dict[str, Any]]:
    """A wait where the AGV stands at time 0, part-way along its first edge, where no node
    is to hold it at: instant actions ``startPause`` at 0 and ``stopPause`` when the plan has
    it drive off (rounded up to the ms, so it never moves before its plan). None otherwise.
    """
    first = path.stops[0]
    if first.can_hold or first.wait <= 0:
        return []
    key = vehicle_key(vehicle.manufacturer, vehicle.serial_number)
    known = session.vehicles.setdefault(key, SessionVehicle())
    name = topic(vehicle, "instantActions")
    header = known.header_ids.get(name, -1) + 1
    # 3.0 makes every instant action NONE-blocking; in 2.x a pause stops driving: HARD.
    blocking = "NONE" if vehicle.version.startswith("3.") else "HARD"
    lines = []
    for j, (at, action) in enumerate(
        ((0.0, "startPause"), (math.ceil(first.departure * 1000.0) / 1000.0, "stopPause"))
    ):
        message = {
            "headerId": header + j,
            "timestamp": stamp,
            "version": vehicle.version,
            "manufacturer": vehicle.manufacturer,
            "serialNumber": vehicle.serial_number,
            "actions": [
                {
                    "actionType": action,
                    "actionId": f"{path.vehicle}-{action}-{header + j}",
                    "blockingType": blocking,
                    "actionParameters": [],
                }
            ],
        }
        lines.append({"at": at, "topic": name, "message": message})
    known.header_ids[name] = header + 1
    return lines


def release_steps(path: OrderPath, holds: list[tuple[int, float]]) -> list[tuple[float, int]]:
    """The releases of an order: ``(time [s], last released node index)``, the first at 0.

    Node ``i`` is released once every hold at a node before it is over.
    """
    n = len(path.stops) - 1
    ready = [max((at for j, at in holds if j < i), default=0.0) for i in range(n + 1)]
    return [(ready[i], i) for i in range(n + 1) if i == n or ready[i + 1] != ready[i]]


def _messages(
    path: OrderPath,
    vehicle: FleetVehicle,
    steps: list[tuple[float, int]],
    session: Session,
    order_name: str,
    digest: str,
    stamp: str,
) -> list[dict[str, Any]]:
    """The timeline lines of one AGV; ``session`` is brought up to date with them."""
    key = vehicle_key(vehicle.manufacturer, vehicle.serial_number)
    known = session.vehicles.setdefault(key, SessionVehicle())
    running = known.order
    name = topic(vehicle)
    if running is not None and running.last_node_id == path.stops[0].node_id:
        order_id, update, sequence, count = (
            running.order_id,
            running.order_update_id + 1,
            running.last_sequence_id,
            running.orders,
        )
    else:
        count = running.orders + 1 if running is not None else 1
        order_id = f"{order_name}-{digest}" + (f"-{count}" if count > 1 else "")
        update, sequence = 0, 0
    header = known.header_ids.get(name, -1) + 1
    lines = []
    first = 0
    for j, (at, last) in enumerate(steps):
        message = order_message(
            path,
            vehicle,
            first=first,
            released=last,
            sequence_start=sequence + 2 * first,
            header_id=header + j,
            order_id=order_id,
            order_update_id=update + j,
            timestamp=stamp,
        )
        problems = check_order(message, vehicle.version)
        if problems:
            raise AgvcoordError(
                f"bug: the order made for {path.vehicle!r} breaks the VDA 5050 sequence rules: "
                + "; ".join(problems)
            )
        lines.append({"at": at, "topic": name, "message": message})
        first = last
    known.header_ids[name] = header + len(steps) - 1
    known.order = RunningOrder(
        order_id=order_id,
        order_update_id=update + len(steps) - 1,
        last_node_id=path.stops[-1].node_id,
        last_sequence_id=sequence + 2 * (len(path.stops) - 1),
        orders=count,
    )
    return lines


def _entrance(conflict: Conflict, vehicle: Vehicle, sched: VehicleSchedule) -> float:
    """Where the conflict starts along the AGV's path [m from where it stood at time 0]."""
    if conflict.intervals is not None and vehicle.id in conflict.intervals:
        return float(conflict.intervals[vehicle.id][0])
    starts = np.concatenate(([-vehicle.offset], np.cumsum(vehicle.d)))
    if conflict.segments is not None and conflict.segments.get(vehicle.id):
        zone = set(conflict.segments[vehicle.id])
        k = next(k for k, sid in enumerate(vehicle.path) if sid in zone)
        return float(starts[k])
    # Only the window: where the schedule has the AGV when it enters.
    t = conflict.windows[vehicle.id][0]
    for k, timing in enumerate(sched.segments):
        if t <= timing.exit:
            driving = max(0.0, t - timing.enter - timing.wait)
            return float(max(starts[k], 0.0) + driving * timing.velocity)
    return float(starts[-1])


def _check_result(snapshot: Snapshot, result: Result, release: str) -> None:
    if result.status == "infeasible":
        reason = f" ({result.reason})" if result.reason else ""
        raise AgvcoordError(f"nothing to export: the result is infeasible{reason}")
    verification = verify_result(snapshot, result)
    if not verification.passed:
        raise AgvcoordError(
            f"the result does not pass verification against {snapshot.source}, so it is not "
            "exported: " + "; ".join(verification.problems)
        )
    waits = [
        f"{sched.id!r} waits {timing.wait:.6g} s at the start of {timing.id!r}"
        for sched in result.vehicles
        for timing in sched.segments
        if timing.wait > 0
    ]
    if waits and release == "all":
        raise AgvcoordError(
            "an order that releases the whole path cannot make an AGV stand still for a time, "
            "but in this result " + "; ".join(waits) + "; release by zones (--release zones), "
            "which holds an AGV at its last released node until an order update comes"
        )


def _floor_ms(seconds: float) -> float:
    """``seconds`` rounded down to the millisecond (a release never comes later)."""
    return math.floor(seconds * 1000.0 + 1e-6) / 1000.0


def _snapshot_name(snapshot: Snapshot) -> str:
    name = PurePath(snapshot.source).stem.strip("<>")
    return name or "snapshot"


def _plan_digest(snapshot: Snapshot, result: Result) -> str:
    plan = {
        "roadmap": snapshot.roadmap.content_hash,
        "vehicles": [[v.id, list(v.path), v.offset] for v in snapshot.vehicles],
        "velocities": {s.id: [t.velocity for t in s.segments] for s in result.vehicles},
    }
    text = json.dumps(plan, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def _timestamp(timestamp: str | None) -> str:
    if timestamp is None:
        now = datetime.now(timezone.utc)
        return now.strftime("%Y-%m-%dT%H:%M:%S.") + f"{now.microsecond // 1000:03d}Z"
    match = _UTC_TIME.fullmatch(timestamp) if isinstance(timestamp, str) else None
    try:
        if match is None:
            raise ValueError
        datetime.strptime(match.group(1), "%Y-%m-%dT%H:%M:%S")
    except ValueError:
        raise AgvcoordError(
            f"timestamp {timestamp!r} is not an ISO 8601 UTC time such as "
            "'2024-05-01T12:00:00.000Z' (VDA 5050 asks for UTC, written with a final Z)"
        ) from None
    return timestamp
