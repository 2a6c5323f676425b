"""YAML and JSON text to :class:`~agvcoord.model.document.Document`, and data to JSON text.

Parsing keeps enough of the YAML node tree to point at a line when validation fails, rejects
duplicate keys (both parsers would silently keep the last one) and YAML aliases (which can
expand exponentially), and turns every parser error into a :class:`~agvcoord.errors.Problem`.
Text in, document out: reading the files is :mod:`agvcoord.io.disk`'s.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Any

import yaml

from agvcoord.errors import InputError, Problem
from agvcoord.io.yaml_fast import parse_yaml_fast
from agvcoord.model.document import Document, Location, format_location

_TOO_DEEP = "the document is nested too deeply"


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


class _DuplicateKey(dict[str, Any]):
    """Stands in for a JSON object with a repeated key until the object's location is known.

    The json hooks see neither positions nor parents, so the parse goes on with placeholders
    and :func:`_json_faults` finds where they ended up.
    """

    def __init__(self, key: str) -> None:
        super().__init__()
        self.key = key


@dataclass(frozen=True)
class _BadConstant:
    """Stands in for ``NaN``, ``Infinity`` or ``-Infinity``, which JSON does not allow."""

    name: str


def _json_faults(data: Any, loc: Location, out: list[tuple[Location, str]]) -> None:
    if isinstance(data, _DuplicateKey):
        out.append((loc, f"duplicate key {data.key!r}; each key may appear once"))
    elif isinstance(data, _BadConstant):
        out.append((loc, f"{data.name} is not a number JSON allows; write a finite number"))
    elif isinstance(data, dict):
        for key, value in data.items():
            _json_faults(value, (*loc, key), out)
    elif isinstance(data, list):
        for i, item in enumerate(data):
            _json_faults(item, (*loc, i), out)


def _parse_json(text: str, source: str) -> Document:
    placeholders = False

    def pairs_hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        nonlocal placeholders
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                placeholders = True
                return _DuplicateKey(key)
            out[key] = value
        return out

    def constant_hook(name: str) -> _BadConstant:
        nonlocal placeholders
        placeholders = True
        return _BadConstant(name)

    try:
        data = json.loads(text, object_pairs_hook=pairs_hook, parse_constant=constant_hook)
        faults: list[tuple[Location, str]] = []
        if placeholders:
            _json_faults(data, (), faults)
    except json.JSONDecodeError as exc:
        raise InputError(
            [Problem(source, f"line {exc.lineno} column {exc.colno}", f"not valid JSON: {exc.msg}")]
        ) from exc
    except RecursionError as exc:
        raise InputError([Problem(source, "", f"not valid JSON: {_TOO_DEEP}")]) from exc
    except ValueError as exc:
        raise InputError([Problem(source, "", f"not valid JSON: {_value_error(exc)}")]) from exc
    if faults:
        raise InputError(
            [
                Problem(source, format_location(loc), f"not valid JSON: {what}")
                for loc, what in faults
            ]
        )
    return Document(data, source)


def _yaml_problem(exc: yaml.YAMLError, text: str, source: str) -> Problem:
    """One line for a PyYAML error, whose own text can span several lines."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1} column {mark.column + 1}" if mark else ""
        return Problem(
            source, where, f"not valid YAML: {exc.problem or exc.context or 'malformed'}"
        )
    if isinstance(exc, yaml.reader.ReaderError):
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - text.rfind("\n", 0, exc.position)
        return Problem(
            source,
            f"line {line} column {column}",
            f"not valid YAML: character #x{exc.character:04x} is not allowed ({exc.reason})",
        )
    return Problem(source, "", f"not valid YAML: {_one_line(exc)}")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _value_error(exc: ValueError) -> str:
    """What a parser's ValueError (a value it could not convert) means for the user."""
    text = _one_line(exc)
    # Python refuses to convert huge integers (a denial-of-service guard); its hint is for
    # programmers, not for whoever wrote the file.
    if "integer string conversion" in text:
        return f"an integer has more than {sys.get_int_max_str_digits()} digits"
    return text


def parse_text(text: str, source: str, fmt: str | None = None) -> Document:
    """Parse YAML or JSON text into a :class:`Document`.

    ``fmt`` is ``"json"``, ``"yaml"`` or None to guess: JSON when the text starts with ``{`` or
    ``[``, else YAML.
    """
    if not text.strip():
        raise InputError(
            [Problem(source, "", "the file is empty; expected a YAML or JSON document")]
        )
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        # Standard input decodes bytes that are not UTF-8 as lone surrogates; the YAML
        # reader crashed on them and JSON passed them on into ids and results.
        raise InputError(
            [
                Problem(
                    source,
                    f"character {exc.start + 1}",
                    "not UTF-8 text; expected a YAML or JSON document",
                )
            ]
        ) from None
    if fmt is None:
        fmt = "json" if text.lstrip()[:1] in "{[" else "yaml"
    if fmt == "json":
        return _parse_json(text, source)
    fast = parse_yaml_fast(text)
    if fast is None:
        return _parse_yaml_pure(text, source)
    if fast.empty:
        raise InputError([Problem(source, "", "the file holds no YAML document")])
    if fast.duplicate:
        raise _duplicate_key_error(source, fast.duplicate)
    return Document(fast.data, source, fast.lines)


def _duplicate_key_error(source: str, dup: tuple[Location, str, int]) -> InputError:
    loc, key, line = dup
    where = format_location(loc)
    return InputError(
        [
            Problem(
                source,
                f"{where} (line {line})" if where else f"line {line}",
                f"duplicate key {key!r}; each key may appear once",
            )
        ]
    )


def _parse_yaml_pure(text: str, source: str) -> Document:
    """The reference YAML path: PyYAML's pure-Python parser, whose errors are the ones shown."""
    try:
        loader = _StrictLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                raise InputError([Problem(source, "", "the file holds no YAML document")])
            dup = _duplicate_key(node, ())
            if dup:
                raise _duplicate_key_error(source, dup)
            data = _construct(loader, node, source)
        finally:
            loader.dispose()
        lines: dict[Location, int] = {}
        _line_map(node, (), lines)
    except yaml.YAMLError as exc:
        raise InputError([_yaml_problem(exc, text, source)]) from exc
    except RecursionError as exc:
        raise InputError([Problem(source, "", f"not valid YAML: {_TOO_DEEP}")]) from exc
    except ValueError as exc:  # a constructor could not convert a scalar, e.g. a bad date
        raise InputError(
            [Problem(source, "", f"not valid YAML: cannot read a value: {_value_error(exc)}")]
        ) from exc
    return Document(data, source, lines)


def _construct(loader: _StrictLoader, node: yaml.Node, source: str) -> Any:
    try:
        return loader.construct_document(node)
    except (KeyError, AttributeError, TypeError, IndexError) as exc:
        # PyYAML's constructors trust that a value fits its tag; with an explicit tag
        # (`!!bool "maybe"`, `!!timestamp "soon"`, an empty `!!int`) that need not be so.
        raise InputError(
            [
                Problem(
                    source,
                    "",
                    "not valid YAML: cannot read a value: it does not fit its explicit tag "
                    "(such as !!bool or !!timestamp); remove the tag or fix the value",
                )
            ]
        ) from exc


def dumps_json(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"
