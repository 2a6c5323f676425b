"""Reading YAML/JSON documents and writing files atomically: the only module that touches files.

Loading keeps enough of the YAML node tree to point at a line when validation fails, rejects
duplicate keys (both parsers would silently keep the last one) and YAML aliases (which can
expand exponentially), and turns every parser error into a :class:`~agvcoord.errors.Problem`.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import json
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from agvcoord.errors import AgvcoordError, InputError, Problem

Location = tuple[int | str, ...]
M = TypeVar("M", bound=BaseModel)

#: Files larger than this are refused before parsing [bytes].
MAX_DOCUMENT_BYTES = 64 * 1024 * 1024

_TOO_DEEP = "the document is nested too deeply"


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


# --- the libyaml fast path ------------------------------------------------------------------
#
# PyYAML's pure-Python parser reads about 0.2 MB/s: the 8 MB roadmap of the largest MovingAI
# warehouse took 43 to 56 s. libyaml (``yaml.CSafeLoader``) turns it into events in C in about
# a second, but its own composer recurses in C (a deeply nested file crashes the interpreter)
# and resolves every scalar through Python anyway. So the events are composed here, without recursion,
# straight into the data, the line of every location and the first duplicate key, for the
# documents roadmaps are made of: scalars, mappings and sequences, no aliases. Anything else
# (an alias, a merge key, an unusual tag, deep nesting, any error of libyaml or of a
# constructor) sends the text to the pure-Python path, which then decides, with the very
# error message and line/column as before. The result is the same either way; the tests
# compare both paths.

_CSafeLoader: Any = getattr(yaml, "CSafeLoader", None)

#: Deeper documents go to the pure-Python path, which reads them (or refuses them as too deep)
#: as before; roadmaps nest four levels.
_FAST_MAX_DEPTH = 100

_STR_TAG = "tag:yaml.org,2002:str"
_COMMENT_AFTER_HEADER = re.compile(r"[|>][-+0-9]*#")
#: What PyYAML's reader counts as the end of a line.
_LINE_BREAKS = ("\n", "\r", "\x85", "\u2028", "\u2029")
#: Scalar tags whose SafeConstructor function is a plain function of the scalar's text and
#: returns an immutable value (so equal texts may share one object).
_SCALAR_TAGS = frozenset(
    "tag:yaml.org,2002:" + name
    for name in ("str", "null", "bool", "int", "float", "timestamp", "binary")
)
_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"


class _Fallback(Exception):
    """The fast path met something it leaves to the pure-Python path."""


@dataclass
class _FastResult:
    data: Any = None
    lines: dict[Location, int] = field(default_factory=dict)
    duplicate: tuple[Location, str, int] | None = None
    empty: bool = False


def _parse_yaml_fast(text: str) -> _FastResult | None:
    """Parse with libyaml; None when the pure-Python path must decide (see above)."""
    if "\t" in text or text.find("\ufeff", 1) != -1 or _COMMENT_AFTER_HEADER.search(text):
        # PyYAML's own scanner refuses tabs in places libyaml accepts (after a plain scalar,
        # say) and a comment right after a block scalar's `|` or `>`, and keeps a byte order
        # mark inside the text where libyaml drops it; the pure path reads these as before.
        return None
    loader = _CSafeLoader(text)
    try:
        return _compose_events(loader, text.endswith(_LINE_BREAKS))
    except Exception:  # whatever went wrong, the reference parser decides
        return None
    finally:
        loader.dispose()


def _compose_events(loader: Any, ends_with_break: bool) -> _FastResult:
    """Compose libyaml's events into data, lines and the first duplicate key, as
    :meth:`yaml.composer.Composer.get_single_node`, :func:`_duplicate_key`,
    :meth:`~yaml.constructor.SafeConstructor.construct_document` and :func:`_line_map`
    would together; raise :class:`_Fallback` for what it does not handle.

    ``ends_with_break`` says whether the text ends with a line break: libyaml moves the end of
    a text that does not to the next line, PyYAML does not, and an empty value at the very end
    takes its line from there.
    """
    if loader.yaml_path_resolvers:
        raise _Fallback
    events = yaml.events
    scalar_event, mapping_start, sequence_start = (
        events.ScalarEvent,
        events.MappingStartEvent,
        events.SequenceStartEvent,
    )
    mapping_end, sequence_end = events.MappingEndEvent, events.SequenceEndEvent
    get = loader.get_event
    if type(get()) is not events.StreamStartEvent:
        raise _Fallback
    first = get()
    if type(first) is events.StreamEndEvent:
        return _FastResult(empty=True)
    if type(first) is not events.DocumentStartEvent:
        raise _Fallback

    resolvers = loader.yaml_implicit_resolvers
    wildcard = None in resolvers
    constructors = loader.yaml_constructors
    resolve = loader.resolve
    scalar_node = yaml.ScalarNode
    plain: dict[str, Any] = {}  # plain scalar text -> its value
    tagged: dict[tuple[str, str], Any] = {}  # (explicit tag, text) -> value
    missing = object()

    def construct(tag: str, event: Any) -> Any:
        if tag == _STR_TAG:
            return event.value
        if tag not in _SCALAR_TAGS:
            raise _Fallback
        node = scalar_node(tag, event.value, event.start_mark, event.end_mark, event.style)
        return constructors[tag](loader, node)

    def scalar(event: Any) -> Any:
        tag = event.tag
        value = event.value
        if tag is None:
            if not event.implicit[0]:
                # Not plain: resolve() gives the default tag, str, without path resolvers.
                return value
            if not wildcard and value[:1] not in resolvers:
                return value
            got = plain.get(value, missing)
            if got is missing:
                got = plain[value] = construct(resolve(scalar_node, value, event.implicit), event)
            return got
        got = tagged.get((tag, value), missing)
        if got is missing:
            got = tagged[(tag, value)] = construct(tag, event)
        return got

    lines: dict[Location, int] = {}
    duplicate: tuple[Location, str, int] | None = None
    anchors: set[str] = set()
    empties: list[Location] = []  # empty plain scalars: their line may be the end's
    plain_only = not wildcard
    root: Any = None
    # The open collection (None at the top level) and its state: a mapping's keys so far, the
    # value and text of a key waiting for its value, in braces or brackets; the enclosing
    # collections' states on a stack. Locals, as this loop runs once per event.
    container: Any = None
    is_map = False
    where: Location = ()
    seen: set[str] = set()
    key: Any = missing
    key_text = ""
    flow = False
    stack: list[tuple[Any, bool, Location, set[str], Any, str, bool]] = []
    while True:
        event = get()
        kind = type(event)
        if kind is scalar_event:
            if event.anchor is not None:
                if event.anchor in anchors:
                    raise _Fallback  # a duplicate anchor: the pure path words the error
                anchors.add(event.anchor)
            text = event.value
            implicit = event.implicit[0]
            if event.tag is None and (not implicit or (plain_only and text[:1] not in resolvers)):
                value = text  # a string (resolve() would say so)
            else:
                value = scalar(event)
            if is_map and key is missing:  # a mapping key
                if duplicate is None:
                    if text in seen:
                        duplicate = (where, text, event.start_mark.line + 1)
                    seen.add(text)
                key, key_text = value, text
                continue
            if container is None:
                loc: Location = ()
                root = value
            elif is_map:
                loc = (*where, key_text)
                container[key] = value
                key = missing
            else:
                loc = (*where, len(container))
                container.append(value)
            lines[loc] = event.start_mark.line + 1
            if not text and implicit:
                if flow:
                    raise _Fallback  # the two place an empty value in braces differently
                empties.append(loc)
        elif kind is mapping_start or kind is sequence_start:
            if event.anchor is not None:
                if event.anchor in anchors:
                    raise _Fallback
                anchors.add(event.anchor)
            if is_map and key is missing:
                raise _Fallback  # a key that is no scalar
            opens_map = kind is mapping_start
            tag = event.tag
            if tag is not None and tag != "!" and tag != (_MAP_TAG if opens_map else _SEQ_TAG):
                raise _Fallback
            new: Any = {} if opens_map else []
            if container is None:
                loc = ()
                root = new
            elif is_map:
                loc = (*where, key_text)
                container[key] = new
                key = missing
            else:
                loc = (*where, len(container))
                container.append(new)
            lines[loc] = event.start_mark.line + 1
            stack.append((container, is_map, where, seen, key, key_text, flow))
            if len(stack) > _FAST_MAX_DEPTH:
                raise _Fallback
            container, is_map, where, seen = new, opens_map, loc, set()
            key, key_text, flow = missing, "", bool(event.flow_style)
        elif kind is mapping_end or kind is sequence_end:
            container, is_map, where, seen, key, key_text, flow = stack.pop()
        elif kind is events.DocumentEndEvent and not stack:
            break
        else:  # an alias, or anything unexpected
            raise _Fallback
    end = get()
    end_mark: Any = end.start_mark
    if type(end) is not events.StreamEndEvent:
        raise _Fallback  # a second document: the pure path words the error
    if not ends_with_break:
        for loc in empties:
            if lines[loc] == end_mark.line + 1:
                lines[loc] -= 1
    return _FastResult(root, lines, duplicate)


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
    fast = _parse_yaml_fast(text) if _CSafeLoader is not None else None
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


def read_bytes(path: Path) -> bytes:
    """A file's bytes, refused with an :class:`InputError` when missing, a folder, or too big."""
    source = str(path)
    try:
        if path.is_dir():
            raise InputError([Problem(source, "", "is a directory, not a file")])
        size = path.stat().st_size
        if size > MAX_DOCUMENT_BYTES:
            raise InputError(
                [
                    Problem(
                        source, "", f"the file is {size} bytes; the limit is {MAX_DOCUMENT_BYTES}"
                    )
                ]
            )
        return path.read_bytes()
    except FileNotFoundError as exc:
        raise InputError([Problem(source, "", "no such file")]) from exc
    except OSError as exc:
        raise InputError([Problem(source, "", f"cannot read the file: {exc.strerror}")]) from exc


def read_document(path: str | Path) -> Document:
    """Read a YAML or JSON file; ``-`` reads standard input. Raises :class:`InputError`."""
    if str(path) == "-":
        return parse_text(sys.stdin.read(), "<stdin>")
    p = Path(path)
    source = str(path)
    raw = read_bytes(p)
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
        name = _schema_name(model)
        problems = [
            doc.problem(tuple(err["loc"]), _message(err, name))
            for err in exc.errors(include_url=False)
        ]
        raise error(problems) from exc


def _schema_name(model: type[BaseModel]) -> str | None:
    """The name ``agvcoord schema NAME`` prints this format under, if it has one."""
    from agvcoord.io.schemas import MODELS  # not at the top: the models import this module

    return next((name for name, m in MODELS.items() if m is model), None)


def _message(err: Any, schema: str | None = None) -> str:
    kind = err["type"]
    if kind == "extra_forbidden":
        where = (
            f"`agvcoord schema {schema}`" if schema else "the format's schema (`agvcoord schema`)"
        )
        return f"unknown key; check its spelling against {where}"
    if kind == "finite_number":
        return "must be a finite number (not NaN or infinity)"
    if kind == "missing":
        return "required key is missing"
    msg: str = err["msg"]
    if kind in ("model_type", "dict_type"):
        # pydantic names the model class here, which means nothing to whoever wrote the file
        msg = "Input should be a mapping of keys to values"
    if "input" in err and kind.endswith("_type"):
        got = err["input"]
        shown = repr(got) if not isinstance(got, (dict, list)) else type(got).__name__
        if len(shown) > 40:
            shown = shown[:37] + "..."
        hint = _yaml11_number_hint(got) if kind in ("float_type", "int_type") else ""
        return f"{msg[0].lower()}{msg[1:]} (got {shown}){hint}"
    return msg[0].lower() + msg[1:]


#: A number with an exponent as YAML 1.2 and JSON write it; YAML 1.1 (PyYAML) takes it for a
#: float only with a dot and a signed exponent (``1.0e-3``), and reads ``1e-3`` as text.
_EXPONENT_NUMBER = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)[eE][-+]?\d+")
_YAML11_FLOAT = re.compile(r"[-+]?(?:\d[\d_]*)?\.[\d._]*(?:[eE][-+]\d+)?")


def _yaml11_number_hint(got: Any) -> str:
    """Why ``1e-3`` came out as text, and how to write it, for a number that YAML 1.1 reads
    as a string; empty for anything else."""
    if not isinstance(got, str) or not _EXPONENT_NUMBER.fullmatch(got):
        return ""
    if _YAML11_FLOAT.fullmatch(got):
        return ""
    mantissa, _, exponent = repr(float(got)).partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    if exponent and exponent[0] not in "+-":
        exponent = "+" + exponent
    written = f"{mantissa}e{exponent}" if exponent else mantissa
    return f"; YAML reads an exponent without a dot and a sign as text: write {written}"


def check_outputs(
    outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None] | None = None
) -> None:
    """Refuse, before anything is written, an output that is an input or another output.

    ``outputs`` and ``inputs`` map what to call each file in the message (``"result
    (--output)"``, ``"roadmap"``) to its path; None is skipped. Two paths are the same file
    when they name one inode (through symlinks, ``./x`` or ``x``, hard links), or, for a file
    that does not exist yet, when they resolve to one path. ``-`` is stdin among the inputs and
    stdout among the outputs, as are ``/dev/stdin`` and ``/dev/stdout``. Devices and FIFOs
    (``/dev/null``) are not files to protect: any number of outputs may go there.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        Naming the output and the file it would destroy.
    """
    read: list[tuple[tuple[Any, ...], str, str]] = []
    for label, path in (inputs or {}).items():
        key = None if path is None else _file_identity(path, reading=True)
        if key is not None and key[0] != "missing":
            read.append((key, label, str(path)))
    written: list[tuple[tuple[Any, ...], str, str]] = []
    for label, path in outputs.items():
        key = None if path is None else _file_identity(path, reading=False)
        if key is None:
            continue
        for other, other_label, other_path in read:
            if key == other:
                raise AgvcoordError(
                    f"{path}: the {label} is the same file as the {other_label} "
                    f"{other_path!r}, which this command reads; write it to another path"
                )
        for other, other_label, other_path in written:
            if key == other and key[0] == "descriptor":
                stream = {1: "standard output", 2: "standard error"}.get(key[1])
                raise AgvcoordError(
                    f"{path}: the {label} and the {other_label} would both go to "
                    f"{stream or f'file descriptor {key[1]}'}; give each its own path"
                )
            if key == other:
                raise AgvcoordError(
                    f"{path}: the {label} is the same file as the {other_label} "
                    f"{other_path!r}; give each its own path"
                )
        written.append((key, label, str(path)))


def _file_identity(path: str | Path, reading: bool) -> tuple[Any, ...] | None:
    """What makes two paths the same file; None for what is not a file to protect."""
    name = str(path)
    fd = (0 if reading else 1) if name == "-" else _descriptor(name)
    if fd is not None:
        return ("descriptor", fd)
    try:
        st = os.stat(name)
    except FileNotFoundError:
        return ("missing", os.path.realpath(name))
    except OSError:
        return None  # unreadable or a loop: reading or writing it will say so
    if stat.S_ISREG(st.st_mode):
        return ("file", st.st_dev, st.st_ino)
    return None


def make_directory(path: str | Path) -> None:
    """Create the folder ``path`` (and its parents) for outputs; an existing folder is fine.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When it cannot be made (a file in the way, no permission); it says which and why.
    """
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AgvcoordError(
            f"{path}: cannot make the folder: {exc.strerror or exc}"
            + (" (a file of that name is in the way)" if isinstance(exc, FileExistsError) else "")
        ) from exc


def write_atomic(path: str | Path, text: str | bytes) -> None:
    """Write ``text`` (or bytes) to ``path`` so that no reader ever sees half a file.

    A regular file (or a new one) is written as a temporary file beside it and renamed into
    place, so concurrent writers leave one whole file and a failed write leaves the old one. A
    symlink is followed: the file it names is replaced that way and the link stays. Special
    files, which a rename would replace, are written directly: ``-`` and ``/dev/stdout`` (or
    ``/dev/stderr``, ``/dev/fd/N``) are that stream of this process; a character device such
    as ``/dev/null``, a FIFO or a socket is opened and written. Temporaries of earlier writers
    of the same file that were killed are removed (see :func:`open_output`).

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When the file cannot be written; it says which file and why.
    """
    with open_output(path, binary=isinstance(text, bytes)) as handle:
        handle.write(text)


#: A temporary nobody holds that has not changed for this long is stale, whatever its pid [s].
STALE_TEMPORARY_SECONDS = 600.0

_fcntl: Any = importlib.import_module("fcntl") if os.name == "posix" else None
_DESCRIPTOR_NAMES = {"/dev/stdin": 0, "/dev/stdout": 1, "/dev/stderr": 2}
_DESCRIPTOR_PATH = re.compile(r"/(?:dev/fd|proc/(?:self|thread-self|\d+)/fd)/(\d+)")


def _descriptor(path: str) -> int | None:
    """The file descriptor a name like ``/dev/stdout`` or ``/dev/fd/3`` means, if it is one."""
    name = os.path.normpath(os.path.abspath(path))
    if name in _DESCRIPTOR_NAMES:
        return _DESCRIPTOR_NAMES[name]
    found = _DESCRIPTOR_PATH.fullmatch(name)
    if found is None:
        return None
    owner = name.split("/")[2]
    if name.startswith("/proc/") and owner.isdigit() and int(owner) != os.getpid():
        return None  # another process's descriptor: an ordinary path to follow
    return int(found.group(1))


@contextlib.contextmanager
def open_output(path: str | Path, binary: bool = False) -> Iterator[IO[Any]]:
    """A handle to write ``path`` piece by piece, with the guarantees of :func:`write_atomic`.

    For a regular file the content lands when the block ends without an exception; on an
    exception the temporary file is removed and the old file stays. Text is UTF-8.

    The temporary is named ``.NAME.PID.RANDOM.tmp`` and locked while it is written. Before
    making its own, a writer removes the temporaries of the same file that no process holds
    locked and whose process is gone, or that have not changed for
    :data:`STALE_TEMPORARY_SECONDS`: those a killed writer left. A live writer's is kept.
    """
    name = str(path)
    fd = 1 if name == "-" else _descriptor(name)
    if fd is not None:
        with _descriptor_output(Path(name), fd, binary) as handle:
            yield handle
        return
    target = Path(path)
    try:
        st: os.stat_result | None = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise _write_error(target, exc) from exc
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise _write_error(target, IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR)))
    if st is not None and not stat.S_ISREG(st.st_mode):
        # A device, a FIFO or a socket: a rename would put a plain file in its place.
        with _direct_output(target, binary) as handle:
            yield handle
        return
    real = Path(os.path.realpath(target)) if os.path.islink(target) else target
    with _atomic_output(target, real, binary) as handle:
        yield handle


@contextlib.contextmanager
def _descriptor_output(target: Path, fd: int, binary: bool) -> Iterator[IO[Any]]:
    """Write to a descriptor of this process; 1 and 2 through ``sys.stdout``/``sys.stderr``,
    so that the text keeps its place among what else the process prints there."""
    stream = sys.stdout if fd == 1 else sys.stderr if fd == 2 else None
    try:
        if stream is not None:
            stream.flush()
            handle: IO[Any] = stream.buffer if binary else stream
            yield handle
            handle.flush()
            return
        with os.fdopen(os.dup(fd), "wb" if binary else "w", encoding=_encoding(binary)) as own:
            yield own
    except OSError as exc:
        raise _write_error(target, exc) from exc


@contextlib.contextmanager
def _direct_output(target: Path, binary: bool) -> Iterator[IO[Any]]:
    try:
        with open(target, "wb" if binary else "w", encoding=_encoding(binary)) as handle:
            yield handle
    except OSError as exc:
        raise _write_error(target, exc) from exc


@contextlib.contextmanager
def _atomic_output(target: Path, real: Path, binary: bool) -> Iterator[IO[Any]]:
    """Write ``real`` through a locked temporary beside it; errors name ``target``."""
    directory = real.parent if str(real.parent) else Path(".")
    _remove_stale_temporaries(directory, real.name)
    try:
        fd, tmp = _locked_temporary(directory, real.name)
    except OSError as exc:
        raise _write_error(target, exc) from exc
    try:
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        handle = os.fdopen(fd, "wb" if binary else "w", encoding=_encoding(binary))
    except BaseException as exc:
        os.close(fd)
        _discard(tmp)
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from exc
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
            # Renamed while still open, so the lock holds until the file is in place.
            os.replace(tmp, real)
    except BaseException as exc:
        _discard(tmp)
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from exc
        raise


def _locked_temporary(directory: Path, name: str) -> tuple[int, str]:
    """A new temporary for ``name`` in ``directory``, locked; its descriptor and path."""
    while True:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.{os.getpid()}.", suffix=".tmp", dir=directory)
        if _fcntl is None:
            return fd, tmp
        try:
            _fcntl.flock(fd, _fcntl.LOCK_EX)
            if os.fstat(fd).st_nlink > 0:
                return fd, tmp
        except OSError:  # a file system without locks: the pid and the age still decide
            return fd, tmp
        # Another writer took it for stale between its creation and the lock: make another.
        os.close(fd)


def _remove_stale_temporaries(directory: Path, name: str) -> None:
    """Remove the temporaries of ``name`` that writers killed before their rename left."""
    pattern = re.compile(rf"\.{re.escape(name)}\.(\d+)\.[^.]+\.tmp")
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return  # the write itself will say what is wrong with the directory
    for entry in entries:
        found = pattern.fullmatch(entry.name)
        if found is None:
            continue
        with contextlib.suppress(OSError):
            if not entry.is_file(follow_symlinks=False):
                continue
            fd = os.open(entry.path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
            try:
                if _fcntl is not None:
                    try:
                        _fcntl.flock(fd, _fcntl.LOCK_EX | _fcntl.LOCK_NB)
                    except BlockingIOError:
                        continue  # a live writer holds it
                age = time.time() - os.fstat(fd).st_mtime
                if age > STALE_TEMPORARY_SECONDS or not _process_alive(int(found.group(1))):
                    os.unlink(entry.path)
            finally:
                os.close(fd)


def _process_alive(pid: int) -> bool:
    if os.name != "posix":
        return True  # no way to ask without side effects: let the age decide
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's process, or not a pid we can judge
    return True


def _discard(tmp: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)


def _encoding(binary: bool) -> str | None:
    return None if binary else "utf-8"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_error(target: Path, exc: OSError) -> AgvcoordError:
    # An unwritable output (missing directory, a directory in the way, no permission) is
    # the user's to fix, not a bug: say which file and why.
    reason = exc.strerror or str(exc)
    if isinstance(exc, FileNotFoundError):
        reason += f" (the directory {str(target.parent)!r} must exist)"
    return AgvcoordError(f"{target}: cannot write the file: {reason}")


def dumps_json(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


@contextlib.contextmanager
def native_stdout_silenced() -> Iterator[None]:
    """Drop what native code prints on file descriptor 1 meanwhile.

    HiGHS prints some diagnostics with printf even when told to be quiet (such as
    ``HighsMipSolverData::transformNewIntegerFeasibleSolution tmpSolver.run();``). On stdout
    they would corrupt the JSON a pipeline reads; on stderr they broke ``--quiet`` and told
    a person nothing: the library does not print, and a failed solve says so by its status.
    """
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (embedded use): nothing to protect
        yield
        return
    try:
        sink = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        sink = 2  # no /dev/null to write to: stderr, as the lesser harm
    try:
        os.dup2(sink, 1)
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()  # what native code buffered goes with the rest
        os.dup2(saved, 1)
        os.close(saved)
        if sink != 2:
            os.close(sink)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered we can reach
        pass
