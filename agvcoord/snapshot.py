"""The snapshot: the AGVs of one sector at time 0 (docs/format.md section 3).

:func:`build_snapshot` checks a parsed snapshot against its roadmap and returns the
:class:`Snapshot` the solver uses: for each AGV its path, the distance ``d`` still to travel on
each path segment (the first one shortened by ``offset``) and the effective speed bounds.
"""

from __future__ import annotations

from collections.abc import Set as AbstractSet
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from agvcoord.documents import Document, validate
from agvcoord.errors import Problem, SnapshotError
from agvcoord.roadmap import MAX_SPEED, MIN_SPEED, Id, Roadmap

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class VehicleState(BaseModel):
    model_config = _STRICT
    id: Id
    path: list[Id] = Field(min_length=1, description="Consecutive segment ids still to travel.")
    offset: float = Field(
        default=0.0,
        ge=0,
        description="Distance already travelled on the first segment [m], in [0, its length).",
    )
    v_min: float | None = Field(
        default=None, ge=MIN_SPEED, le=MAX_SPEED, description="Lower speed bound [m/s]."
    )
    v_max: float | None = Field(
        default=None, ge=MIN_SPEED, le=MAX_SPEED, description="Upper speed bound [m/s]."
    )


class SnapshotFile(BaseModel):
    """Snapshot file (docs/format.md section 3)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, title="Snapshot")
    roadmap: str = Field(min_length=1, description="Roadmap file, relative to the snapshot file.")
    sector: str | None = Field(default=None, min_length=1)
    vehicles: list[VehicleState] = Field(min_length=1)


@dataclass(frozen=True)
class Vehicle:
    """One AGV of a snapshot.

    Attributes
    ----------
    d
        Distance still to travel on each path segment [m] (paper eq. 7).
    v_lo, v_hi
        Effective speed bounds on each path segment [m/s].
    """

    id: str
    path: tuple[str, ...]
    offset: float
    d: np.ndarray
    v_lo: np.ndarray
    v_hi: np.ndarray


@dataclass(frozen=True)
class Snapshot:
    roadmap: Roadmap
    sector: str | None
    vehicles: tuple[Vehicle, ...]
    source: str = "<snapshot>"


def parse_snapshot(doc: Document) -> SnapshotFile:
    return validate(SnapshotFile, doc, SnapshotError)


def build_snapshot(
    spec: SnapshotFile, doc: Document, roadmap: Roadmap, sector_ids: AbstractSet[str] | None = None
) -> Snapshot:
    """Check a parsed snapshot against its roadmap; raise :class:`SnapshotError`."""
    problems: list[Problem] = []
    if spec.sector is not None and sector_ids is not None and spec.sector not in sector_ids:
        problems.append(
            doc.problem(
                ("sector",),
                (f"unknown sector {spec.sector!r}; the roadmap has {_choices(sorted(sector_ids))}"),
            )
        )
    seen: set[str] = set()
    vehicles: list[Vehicle] = []
    for i, veh in enumerate(spec.vehicles):
        loc = ("vehicles", i)
        if veh.id in seen:
            problems.append(doc.problem((*loc, "id"), f"duplicate vehicle id {veh.id!r}"))
        seen.add(veh.id)
        before = len(problems)
        for k, sid in enumerate(veh.path):
            if sid not in roadmap.segments:
                problems.append(
                    doc.problem((*loc, "path", k), (f"vehicle {veh.id!r}: unknown segment {sid!r}"))
                )
        if len(problems) > before:
            continue
        segs = [roadmap.segments[sid] for sid in veh.path]
        for k in range(1, len(segs)):
            if segs[k - 1].end != segs[k].start:
                problems.append(
                    doc.problem(
                        (*loc, "path", k),
                        (
                            f"vehicle {veh.id!r}: segment {segs[k].id!r} starts at node {segs[k].start!r} "
                            f"but the previous segment {segs[k - 1].id!r} ends at {segs[k - 1].end!r}; "
                            "a path must be a chain of connected segments"
                        ),
                    )
                )
        if veh.offset >= segs[0].length:
            problems.append(
                doc.problem(
                    (*loc, "offset"),
                    (
                        f"vehicle {veh.id!r}: offset {veh.offset} is outside the first segment "
                        f"{segs[0].id!r}, whose length is {segs[0].length:.6g}; it must be in [0, length)"
                    ),
                )
            )
        v_lo = veh.v_min if veh.v_min is not None else roadmap.v_min
        v_hi_default = veh.v_max if veh.v_max is not None else roadmap.v_max
        # Say where a bound comes from: a default taken from the roadmap is not in this file.
        lo_name = "v_min" if veh.v_min is not None else "the roadmap's vehicle.v_min"
        if v_lo >= v_hi_default:
            hi_name = "v_max" if veh.v_max is not None else "the roadmap's vehicle.v_max"
            problems.append(
                doc.problem(
                    (*loc, "v_min" if veh.v_min is not None else "v_max"),
                    (
                        f"vehicle {veh.id!r}: {lo_name} {v_lo} must be below {hi_name} {v_hi_default}"
                    ),
                )
            )
        lo_owner = "the vehicle's v_min" if veh.v_min is not None else lo_name
        highs = []
        for k, seg in enumerate(segs):
            hi = min(v_hi_default, seg.v_max) if seg.v_max is not None else v_hi_default
            # Only the segment's own limit is reported here; a vehicle v_max below v_min
            # was reported above, once, rather than again for every segment.
            if seg.v_max is not None and seg.v_max < v_lo:
                problems.append(
                    doc.problem(
                        (*loc, "path", k),
                        (
                            f"vehicle {veh.id!r}: segment {seg.id!r} allows at most {seg.v_max} m/s "
                            f"(its v_max), below {lo_owner} {v_lo}; "
                            "lower the vehicle's v_min or raise the segment's v_max"
                        ),
                    )
                )
            highs.append(hi)
        if len(problems) > before:
            continue
        d = np.array([seg.length for seg in segs], dtype=float)
        d[0] -= veh.offset
        vehicles.append(
            Vehicle(
                id=veh.id,
                path=tuple(veh.path),
                offset=veh.offset,
                d=d,
                v_lo=np.full(len(segs), v_lo),
                v_hi=np.array(highs, dtype=float),
            )
        )
    index = {v.id: i for i, v in enumerate(spec.vehicles)}
    for a, b, gap in _overlaps(roadmap, vehicles):
        va, vb = vehicles[a].id, vehicles[b].id
        problems.append(
            doc.problem(
                ("vehicles", index[vb]),
                f"vehicles {va!r} and {vb!r} overlap at time 0: their centres are "
                f"{gap:.3g} m apart, less than the diameter delta = {roadmap.delta:g} m; "
                "no schedule can separate AGVs that already touch",
            )
        )
    if problems:
        raise SnapshotError(problems)
    return Snapshot(roadmap, spec.sector, tuple(vehicles), doc.source)


def _overlaps(roadmap: Roadmap, vehicles: list[Vehicle]) -> list[tuple[int, int, float]]:
    """Pairs ``(a, b, gap)``, ``a < b``, of vehicles whose centres start closer than delta."""
    if len(vehicles) < 2:
        return []
    starts = np.array([roadmap.segments[v.path[0]].point_at(v.offset) for v in vehicles])
    diff = starts[:, None, :] - starts[None, :, :]
    gaps = np.hypot(diff[..., 0], diff[..., 1])
    close = np.triu(gaps < roadmap.delta, k=1)
    return [(int(a), int(b), float(gaps[a, b])) for a, b in zip(*np.nonzero(close), strict=True)]


def _choices(names: list[str], limit: int = 8) -> str:
    if not names:
        return "no sectors"
    shown = ", ".join(repr(n) for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")
