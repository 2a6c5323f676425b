"""Reading VDA 5050 ``state`` messages: where each vehicle stands and the order it still drives.

A states file holds ``state`` messages (VDA 5050 2.x or 3.0, by their ``version``) as JSON
lines, or as one JSON document: a message or a list of them. The fields read go through
:class:`StateMessage` (strict on those fields, any other field allowed), so that a broken
message is one problem per fault, located by its line; with an official ``state.schema`` file,
every message is validated against it too (by jsonschema, imported only then).

Of several messages of one vehicle (``manufacturer`` and ``serialNumber``) the newest by
``timestamp`` counts (of equal ones the last in the file). Each becomes an
:class:`~agvcoord.model.placement.OrderRequest`: the AGV id is the ``serialNumber``; the edges
are its ``edgeStates`` in ``sequenceId`` order, to end at the last of its ``nodeStates``; it
stands at ``agvPosition`` (2.x; ``mobileRobotPosition`` in 3.0) when the vehicle is localised,
else at ``lastNodeId``.
"""

from __future__ import annotations

import json
import re
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from agvcoord.errors import InputError, Problem, SnapshotError, quote
from agvcoord.io.disk import read_bytes
from agvcoord.io.text import parse_text
from agvcoord.model.document import Document, Location, validate
from agvcoord.model.placement import OrderRequest

#: The versions read: 2.x and 3.0 (``major.minor.patch``).
_VERSION = re.compile(r"(2\.\d+|3\.0)\.\d+")

_TIME = re.compile(
    r"(\d{4})-(\d{2})-(\d{2})T(\d{2}):(\d{2}):(\d{2})(\.\d+)?(Z|[+-]\d{2}:\d{2})?", re.IGNORECASE
)

#: Strict on the fields read, any other field allowed: a state carries many more.
_READ = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)


class Position(BaseModel):
    """``agvPosition`` (2.x) or ``mobileRobotPosition`` (3.0): map coordinates [m]."""

    model_config = _READ
    x: float
    y: float
    positionInitialized: bool | None = Field(default=None, description="2.x")
    localized: bool | None = Field(default=None, description="3.0")


class NodeState(BaseModel):
    model_config = _READ
    nodeId: str
    #: VDA 5050 counts sequence ids up from 0 along an order (its schema says only integer).
    sequenceId: int = Field(ge=0)


class EdgeState(BaseModel):
    model_config = _READ
    edgeId: str
    sequenceId: int = Field(ge=0)


class StateMessage(BaseModel):
    """The fields of a VDA 5050 ``state`` message that ``agvcoord snapshot`` reads."""

    model_config = _READ
    headerId: int
    timestamp: str
    version: str
    manufacturer: str
    serialNumber: str = Field(min_length=1)
    lastNodeId: str
    nodeStates: list[NodeState]
    edgeStates: list[EdgeState]
    agvPosition: Position | None = None
    mobileRobotPosition: Position | None = None


def read_states(
    path: str | Path, schema: str | Path | None = None
) -> tuple[list[OrderRequest], list[str]]:
    """The order requests of a states file, and notes for a person; see :func:`parse_states`."""
    source = str(path)
    text = _text(read_bytes(Path(path)), source)
    checker = _schema_checker(Path(schema)) if schema is not None else None
    return parse_states(text, source, checker)


def parse_states(
    text: str, source: str, schema: Any | None = None
) -> tuple[list[OrderRequest], list[str]]:
    """The order requests of the newest message per vehicle in ``text``, and notes.

    Parameters
    ----------
    schema
        A jsonschema validator of the official state schema, or None.

    Raises
    ------
    agvcoord.errors.SnapshotError
        One problem per fault of a message (not JSON, not valid against the schema, a field
        missing or of the wrong type, an unknown version, a timestamp that is no date-time).
    """
    docs = _documents(text, source)
    problems: list[Problem] = []
    newest: dict[tuple[str, str], tuple[datetime, int, Document, StateMessage]] = {}
    for k, doc in enumerate(docs):
        if schema is not None:
            error = _schema_error(schema, doc.data)
            if error is not None:
                location, message = error
                problems.append(doc.problem(location, f"not a valid state message: {message}"))
                continue
        try:
            msg = validate(StateMessage, doc, SnapshotError)
        except SnapshotError as exc:
            problems += exc.problems
            continue
        if not _VERSION.fullmatch(msg.version):
            problems.append(
                doc.problem(
                    ("version",),
                    f"version {quote(msg.version)}: VDA 5050 2.x and 3.0 states are read",
                )
            )
            continue
        when = _timestamp(msg.timestamp)
        if when is None:
            problems.append(
                doc.problem(
                    ("timestamp",),
                    f"{quote(msg.timestamp)} is no ISO 8601 date-time (YYYY-MM-DDTHH:mm:ss.fffZ)",
                )
            )
            continue
        key = (msg.manufacturer, msg.serialNumber)
        if key not in newest or (when, k) >= newest[key][:2]:
            newest[key] = (when, k, doc, msg)
    if problems:
        raise SnapshotError(problems)
    notes: list[str] = []
    requests = []
    for _, _, doc, msg in sorted(newest.values(), key=lambda item: item[1]):
        requests.append(_request(doc, msg, notes))
    return requests, notes


def _request(doc: Document, msg: StateMessage, notes: list[str]) -> OrderRequest:
    if msg.version.startswith("3."):
        key, pos = "mobileRobotPosition", msg.mobileRobotPosition
        known = pos is not None and pos.localized is not False
    else:
        key, pos = "agvPosition", msg.agvPosition
        known = pos is not None and pos.positionInitialized is not False
    if pos is not None and not known:
        notes.append(
            f"{doc.source}: {doc.where((key,))}: AGV {quote(msg.serialNumber)} is not "
            "localised; it stands at lastNodeId"
        )
    edges = sorted(enumerate(msg.edgeStates), key=lambda e: e[1].sequenceId)
    nodes = sorted(enumerate(msg.nodeStates), key=lambda n: n[1].sequenceId)
    return OrderRequest(
        id=msg.serialNumber,
        doc=doc,
        edges=tuple((e.edgeId, ("edgeStates", i, "edgeId")) for i, e in edges),
        end=(nodes[-1][1].nodeId, ("nodeStates", nodes[-1][0], "nodeId")) if nodes else None,
        position=(pos.x, pos.y) if pos is not None and known else None,
        position_location=(key,),
        last_node=msg.lastNodeId,
        last_node_location=("lastNodeId",),
    )


def _text(raw: bytes, source: str) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            [Problem(source, f"byte {exc.start}", "not UTF-8 text; expected JSON")]
        ) from exc


def _documents(text: str, source: str) -> list[Document]:
    """The messages of ``text``: one JSON document (a message or a list), else JSON lines."""
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    try:
        whole = parse_text(text, source, "json")
    except InputError:
        if len(lines) < 2:
            raise
    else:
        if isinstance(whole.data, list):
            return [Document(item, f"{source}[{i}]") for i, item in enumerate(whole.data)]
        at: dict[Location, int] = {(): lines[0][0]} if len(lines) == 1 else {}
        return [Document(whole.data, source, at)]
    docs: list[Document] = []
    problems: list[Problem] = []
    for n, line in lines:
        try:
            docs.append(Document(parse_text(line, source, "json").data, source, {(): n}))
        except InputError as exc:
            problems += [Problem(source, f"line {n}", p.message) for p in exc.problems]
    if problems:
        raise SnapshotError(problems)
    return docs


def _timestamp(text: str) -> datetime | None:
    m = _TIME.fullmatch(text)
    if m is None:
        return None
    year, month, day, hour, minute, second = (int(g) for g in m.groups()[:6])
    zone = m[8] or "Z"
    offset = (
        timedelta(0)
        if zone.upper() == "Z"
        else (1 if zone[0] == "+" else -1) * timedelta(hours=int(zone[1:3]), minutes=int(zone[4:]))
    )
    try:
        when = datetime(year, month, day, hour, minute, second, tzinfo=timezone(offset))
    except ValueError:
        return None
    return when + timedelta(seconds=float(m[7] or 0))


def _schema_checker(path: Path) -> Any:
    """A jsonschema validator of the schema file at ``path``.

    jsonschema is imported here only: reading states without a schema, and every other
    command, do without it.
    """
    import jsonschema

    source = str(path)
    try:
        schema = json.loads(_text(read_bytes(path), source))
    except json.JSONDecodeError as exc:
        raise InputError(
            [Problem(source, f"line {exc.lineno}", f"not a JSON schema: {exc.msg}")]
        ) from exc
    cls = jsonschema.validators.validator_for(schema)
    try:
        cls.check_schema(schema)
    except jsonschema.SchemaError as exc:
        raise InputError([Problem(source, "", f"not a JSON schema: {exc.message}")]) from exc
    return cls(schema, format_checker=cls.FORMAT_CHECKER)


def _schema_error(validator: Any, data: Any) -> tuple[tuple[int | str, ...], str] | None:
    """Where and why ``data`` fails the schema (the most relevant error), or None."""
    import jsonschema

    error = jsonschema.exceptions.best_match(validator.iter_errors(data))
    if error is None:
        return None
    return tuple(error.absolute_path), error.message
