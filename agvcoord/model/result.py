"""The result of ``solve`` (docs/format.md section 4), as pydantic models for the schema and
``verify``.

The required fields are those of docs/format.md; the others report how the result was found and
checked. Parsing allows unknown keys so that ``verify`` reads results of newer versions.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    RootModel,
    WithJsonSchema,
    model_validator,
)
from pydantic_core import PydanticCustomError

from agvcoord.errors import MAX_PROBLEMS

_OPEN = ConfigDict(extra="allow", allow_inf_nan=False)

Status = Literal["optimal", "feasible", "infeasible"]


class SegmentTiming(BaseModel):
    model_config = _OPEN
    id: str
    velocity: float = Field(gt=0, description="Constant speed on the segment [m/s].")
    enter: float = Field(description="Time the AGV enters the segment [s] (0 on the first).")
    exit: float = Field(description="Time the AGV leaves the segment [s].")
    wait: float = Field(default=0.0, ge=0, description="Standing still at the segment's start [s].")
    bound: Literal["v_min", "v_max"] | None = Field(
        default=None, description="Which speed bound the velocity sits on, if any."
    )


class VehicleSchedule(BaseModel):
    model_config = _OPEN
    id: str
    completion_time: float = Field(description="Exit time of the last segment [s].")
    segments: list[SegmentTiming]


#: A time window ``[enter, exit]`` [s].
Window = Annotated[list[float], Field(min_length=2, max_length=2)]


class Conflict(BaseModel):
    model_config = _OPEN
    vehicles: list[str] = Field(min_length=2, max_length=2)
    first: str = Field(description="The AGV the schedule has pass the conflict first.")
    windows: dict[str, Window] = Field(description="[enter, exit] of each AGV [s].")
    zone: str | None = None
    segments: dict[str, list[str]] | None = Field(
        default=None, description="The zone's path segments of each AGV."
    )
    slack: float | None = Field(
        default=None,
        description=(
            "How late the first may run before the order binds [s]: the least, over the "
            "conflict's rows, of the second's planned time at its side (when it reaches it) "
            "minus the first's planned time at its side (when it leaves it). A geometry row "
            "is a rectangle [p1, p2] x [q1, q2] of arc lengths within delta (first on p: "
            "the second reaches q1, the first leaves p2); a whole-segment zone's one row is "
            "its window (the second drives in after any wait, the first leaves). At least "
            "the time margin for a schedule of the model; a free-flow answer, checked "
            "against the exact distances only, may have it negative."
        ),
    )
    intervals: dict[str, Window] | None = Field(
        default=None,
        description=(
            "Geometry conflicts: [from, to] of each AGV's path in the conflict [m from where it "
            "stood at time 0]."
        ),
    )
    forced: bool | None = Field(
        default=None, description="True when the start positions decide it."
    )

    @model_validator(mode="after")
    def _two_agvs_one_first(self) -> Conflict:
        # Readers of a result (plots, verify) take `first` and "the other one" from here.
        if self.vehicles[0] == self.vehicles[1]:
            raise PydanticCustomError(
                "conflict_vehicles", "a conflict is between two different AGVs, not one twice"
            )
        if self.first not in self.vehicles:
            raise PydanticCustomError(
                "conflict_first", "`first` must be one of the conflict's two `vehicles`"
            )
        if set(self.windows) != set(self.vehicles):
            raise PydanticCustomError(
                "conflict_windows", "`windows` must hold one window for each of the two `vehicles`"
            )
        return self


class Fault(BaseModel):
    model_config = _OPEN
    vehicles: list[str]
    zones: list[str]


class Suggestion(BaseModel):
    """A change of one solve option that may give a schedule (the command line words it)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    option: str = Field(
        description="The option, by its name in SolveOptions: time_limit, method, "
        "zone_model (--zones), allow_wait or time_margin."
    )
    change: Literal["set", "raise", "lower"] = Field(
        description="set: to value; raise or lower: beyond the value used, to at most value "
        "when given."
    )
    value: str | float | bool | None = Field(default=None, description="The value to try.")


class Report(BaseModel):
    """The ``report`` of a result: how it was found and checked (more keys than these)."""

    model_config = ConfigDict(extra="allow", title="Report")
    time_limit_reached: bool = Field(
        description="True when --time-limit cut a stage of the solve short. The answer is "
        "then the best schedule found, verified (optimal only if proven), or infeasible: "
        "proven only when a search proved it before the limit."
    )
    time_limit_stages: list[str] | None = Field(
        default=None,
        description="When time_limit_reached, the stages it cut short: zones, search, "
        "smoothing, verification, explanation, diagnosis, hint.",
    )
    time_limit_overrun: float | None = Field(
        default=None,
        description="Present when the result was finished past the time limit: by how much "
        "[s]. A schedule found is verified to the end even then, never thrown away.",
    )
    time_limit_overrun_stage: str | None = Field(
        default=None,
        description="With time_limit_overrun: the first stage that ended past the limit "
        "(zones, free_flow, search, smoothing, explanation, result, verification).",
    )
    infeasibility_proven: bool | None = Field(
        default=None, description="For an infeasible result: whether no schedule exists."
    )
    suggestions: list[Suggestion] | None = Field(
        default=None,
        description="For an infeasible result: changes of the solve's options that may give "
        "a schedule.",
    )
    free_flow_agv_time: float | None = Field(
        default=None,
        description="AGV-Time with every AGV alone at its top speed [s]: a lower bound of "
        "every schedule's, whatever the model.",
    )
    agv_time_over_free_flow: float | None = Field(
        default=None,
        description="agv_time / free_flow_agv_time, for a schedule: what coordination costs "
        "(1 when nobody is slowed).",
    )


def _document_report(schema: dict[str, Any]) -> None:
    """Put :class:`Report` into the schema; ``report`` stays an extra key of the model, a
    plain dict to read and fill, as results of other versions may carry other keys."""
    report = Report.model_json_schema()
    defs = report.pop("$defs", {})

    def inline(node: Any) -> Any:  # its models' refs would point into the result's $defs
        if isinstance(node, dict):
            ref = node.get("$ref", "")
            if ref.startswith("#/$defs/"):
                return inline(defs[ref.removeprefix("#/$defs/")])
            return {k: inline(v) for k, v in node.items()}
        return [inline(v) for v in node] if isinstance(node, list) else node

    schema.setdefault("properties", {})["report"] = inline(report)


class Result(BaseModel):
    """Result file (docs/format.md section 4)."""

    model_config = ConfigDict(
        extra="allow", allow_inf_nan=False, title="Result", json_schema_extra=_document_report
    )
    status: Status
    agv_time: float | None = Field(description="Sum of completion times [s] (paper eq. 5).")
    clearing_time: float | None = Field(description="Largest completion time [s].")
    vehicles: list[VehicleSchedule]
    conflicts: list[Conflict]
    reason: str | None = Field(default=None, description="Why there is no schedule (infeasible).")
    at_fault: Fault | None = Field(
        default=None, description="AGVs and zones that cause infeasibility."
    )


def result_to_dict(result: Result) -> dict[str, object]:
    """JSON-ready dict: optional fields that are unset are left out, required ones kept."""
    data = result.model_dump(mode="json", exclude_none=True)
    for key in ("agv_time", "clearing_time"):
        data.setdefault(key, None)
    return data


def result_json(result: Result) -> str:
    """:func:`result_to_dict` as compact JSON text (``,`` and ``:`` without spaces), written
    by pydantic's serializer in one pass: the same JSON value as ``json.dumps`` of the dict,
    several times faster (numbers may be spelled ``1e-6`` for ``1e-06``, and characters
    beyond ASCII are written as UTF-8 rather than escaped). A number that is not finite is
    ``null`` in both.
    """
    if result.agv_time is None or result.clearing_time is None:
        # result_to_dict puts the unset required fields last
        return json.dumps(result_to_dict(result), separators=(",", ":"), allow_nan=False)
    return result.model_dump_json(exclude_none=True)


#: Characters of a stream line's ``id``: it comes back on the result line, which stays small.
MAX_LINE_ID = 256


def _is_unicode(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _line_id(value: object) -> str | int | float:
    # One message for a bad id, not one per member of a union.
    if isinstance(value, bool):
        fine = False  # JSON true is no number, though Python counts it as an int
    elif isinstance(value, str):
        # A lone surrogate (an escaped UTF-16 half in the JSON) would come back in the result
        # line, which strict JSON readers refuse.
        fine = len(value) <= MAX_LINE_ID and _is_unicode(value)
    elif isinstance(value, float):
        fine = math.isfinite(value)
    else:
        fine = isinstance(value, int)
    if not fine:
        raise PydanticCustomError(
            "line_id", f"must be a string of at most {MAX_LINE_ID} characters, or a number"
        )
    return value  # type: ignore[return-value]


#: A stream line's ``id``: any JSON string (up to :data:`MAX_LINE_ID` characters) or number.
LineId = Annotated[
    str | int | float,
    PlainValidator(_line_id),
    WithJsonSchema({"anyOf": [{"type": "string", "maxLength": MAX_LINE_ID}, {"type": "number"}]}),
]

_LINE_ID_ECHO = (
    "The `id` of the input line, as given; absent when it had none or it was unreadable."
)


class StreamResult(Result):
    """A line of ``agvcoord stream`` for a snapshot it solved: the result of ``solve``."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False, title="StreamResult")
    line: int = Field(ge=1, description="The input line this result answers (1-based).")
    id: LineId | None = Field(default=None, description=_LINE_ID_ECHO)
    exit_code: Literal[0, 3] = Field(
        description="What `solve` would exit with: 0 a schedule, 3 infeasible."
    )
    sector: str | None = Field(default=None, description="The snapshot's sector, if named.")


class StreamProblem(BaseModel):
    model_config = ConfigDict(extra="forbid")
    source: str = Field(description="`<stdin>:LINE`.")
    location: str = Field(description="Where in the line's snapshot, e.g. `vehicles[0].path[2]`.")
    message: str


class StreamError(BaseModel):
    """A line of ``agvcoord stream`` for an input line it could not solve."""

    model_config = ConfigDict(extra="forbid", title="StreamError")
    line: int = Field(ge=1, description="The input line (1-based).")
    id: LineId | None = Field(default=None, description=_LINE_ID_ECHO)
    status: Literal["error"]
    exit_code: Literal[1] = Field(description="What `solve` would exit with: 1.")
    errors: list[StreamProblem] = Field(
        min_length=1,
        description=(
            f"At most {MAX_PROBLEMS} problems, then one that counts the rest; long values are cut."
        ),
    )


class StreamLine(RootModel[StreamResult | StreamError]):
    """One output line of ``agvcoord stream``: a result, or the errors of a bad input line."""

    model_config = ConfigDict(title="StreamLine")
