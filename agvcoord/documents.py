"""Reading YAML/JSON documents and writing files atomically: the only module that touches files.

Loading keeps enough of the YAML node tree to point at a line when validation fails, rejects
duplicate keys (both parsers would silently keep the last one) and YAML aliases (which can
expand exponentially), and turns every parser error into a :class:`~agvcoord.errors.Problem`.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from agvcoord.errors import InputError, Problem

Location = tuple[int | str, ...]
M = TypeVar("M", bound=BaseModel)

#: Files larger than this are refused before parsing [bytes].
MAX_DOCUMENT_BYTES = 64 * 1024 * 1024


@dataclass
class Document:
    """A parsed document and a way to find the line of any location in it."""

    data: Any
    source: str
    lines: dict[Location, int] = field(default_factory=dict)

    def where(self, loc: Sequence[int | str]) -> str:
        """Render a location as ``segments[3].from (line 12)``."""
        text = format_location(loc)
        key = tuple(loc)
        while key and key not in self.lines:
            key = key[:-1]
        if key in self.lines:
            text = f"{text} (line {self.lines[key]})" if text else f"line {self.lines[key]}"
        return text

    def problem(self, loc: Sequence[int | str], message: str) -> Problem:
        return Problem(self.source, self.where(loc), message)


def format_location(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


class _StrictLoader(yaml.SafeLoader):
    """Safe YAML loader without aliases and without duplicate keys."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.MarkedYAMLError(
                None, None, "YAML aliases (*name) are not supported", event.start_mark
            )
        return super().compose_node(parent, index)


def _line_map(node: yaml.Node, loc: Location, lines: dict[Location, int]) -> None:
    lines[loc] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            _line_map(value_node, (*loc, key), lines)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_map(item, (*loc, i), lines)


def _duplicate_key(node: yaml.Node, loc: Location) -> tuple[Location, str, int] | None:
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            if key in seen:
                return loc, key, key_node.start_mark.line + 1
            seen.add(key)
            found = _duplicate_key(value_node, (*loc, key))
            if found:
                return found
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            found = _duplicate_key(item, (*loc, i))
            if found:
                return found
    return None


def _reject_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")


def parse_text(text: str, source: str, fmt: str | None = None) -> Document:
    """Parse YAML or JSON text into a :class:`Document`.

    ``fmt`` is ``"json"``, ``"yaml"`` or None to guess: JSON when the text starts with ``{`` or
    ``[``, else YAML.
    """
    if not text.strip():
        raise InputError(
            [Problem(source, "", "the file is empty; expected a YAML or JSON document")]
        )
    if fmt is None:
        fmt = "json" if text.lstrip()[:1] in "{[" else "yaml"
    if fmt == "json":
        try:
            data = json.loads(
                text, object_pairs_hook=_reject_duplicates, parse_constant=_reject_constant
            )
        except json.JSONDecodeError as exc:
            raise InputError(
                [
                    Problem(
                        source,
                        f"line {exc.lineno} column {exc.colno}",
                        f"not valid JSON: {exc.msg}",
                    )
                ]
            ) from exc
        except (ValueError, RecursionError) as exc:
            raise InputError([Problem(source, "", f"not valid JSON: {exc}")]) from exc
        return Document(data, source)
    try:
        loader = _StrictLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                raise InputError([Problem(source, "", "the file holds no YAML document")])
            dup = _duplicate_key(node, ())
            if dup:
                loc, key, line = dup
                where = format_location(loc)
                raise InputError(
                    [
                        Problem(
                            source,
                            f"{where} (line {line})" if where else f"line {line}",
                            f"duplicate key {key!r}; each key may appear once",
                        )
                    ]
                )
            data = loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1} column {mark.column + 1}" if mark else ""
        what = exc.problem or exc.context or "malformed YAML"
        raise InputError([Problem(source, where, f"not valid YAML: {what}")]) from exc
    except (yaml.YAMLError, RecursionError) as exc:
        raise InputError([Problem(source, "", f"not valid YAML: {exc}")]) from exc
    lines: dict[Location, int] = {}
    _line_map(node, (), lines)
    return Document(data, source, lines)


def read_document(path: str | Path) -> Document:
    """Read a YAML or JSON file; ``-`` reads standard input. Raises :class:`InputError`."""
    if str(path) == "-":
        return parse_text(sys.stdin.read(), "<stdin>")
    p = Path(path)
    source = str(path)
    try:
        size = p.stat().st_size
        if p.is_dir():
            raise InputError([Problem(source, "", "is a directory, not a file")])
        if size > MAX_DOCUMENT_BYTES:
            raise InputError(
                [
                    Problem(
                        source, "", f"the file is {size} bytes; the limit is {MAX_DOCUMENT_BYTES}"
                    )
                ]
            )
        raw = p.read_bytes()
    except FileNotFoundError as exc:
        raise InputError([Problem(source, "", "no such file")]) from exc
    except OSError as exc:
        raise InputError([Problem(source, "", f"cannot read the file: {exc.strerror}")]) from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            [
                Problem(
                    source, f"byte {exc.start}", "not UTF-8 text; expected a YAML or JSON document"
                )
            ]
        ) from exc
    if "\x00" in text:
        raise InputError(
            [Problem(source, "", "binary data (NUL bytes); expected a YAML or JSON document")]
        )
    suffix = p.suffix.lower()
    fmt = "json" if suffix == ".json" else "yaml" if suffix in (".yaml", ".yml") else None
    return parse_text(text, source, fmt)


def validate(model: type[M], doc: Document, error: type[InputError] = InputError) -> M:
    """Validate ``doc.data`` against a pydantic model, one :class:`Problem` per error."""
    try:
        return model.model_validate(doc.data)
    except ValidationError as exc:
        problems = [
            doc.problem(tuple(err["loc"]), _message(err)) for err in exc.errors(include_url=False)
        ]
        raise error(problems) from exc


def _message(err: Any) -> str:
    kind = err["type"]
    if kind == "extra_forbidden":
        return "unknown key; check its spelling against the schema in schemas/"
    if kind == "finite_number":
        return "must be a finite number (not NaN or infinity)"
    if kind == "missing":
        return "required key is missing"
    msg: str = err["msg"]
    if "input" in err and kind.endswith("_type"):
        got = err["input"]
        shown = repr(got) if not isinstance(got, (dict, list)) else type(got).__name__
        if len(shown) > 40:
            shown = shown[:37] + "..."
        return f"{msg[0].lower()}{msg[1:]} (got {shown})"
    return msg[0].lower() + msg[1:]


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename; ``-`` is stdout.

    A reader never sees a half-written file, and concurrent writers leave one whole file.
    """
    if str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def dumps_json(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"
