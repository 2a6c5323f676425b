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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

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
    if fmt is None:
        fmt = "json" if text.lstrip()[:1] in "{[" else "yaml"
    if fmt == "json":
        return _parse_json(text, source)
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
    if kind in ("model_type", "dict_type"):
        # pydantic names the model class here, which means nothing to whoever wrote the file
        msg = "Input should be a mapping of keys to values"
    if "input" in err and kind.endswith("_type"):
        got = err["input"]
        shown = repr(got) if not isinstance(got, (dict, list)) else type(got).__name__
        if len(shown) > 40:
            shown = shown[:37] + "..."
        return f"{msg[0].lower()}{msg[1:]} (got {shown})"
    return msg[0].lower() + msg[1:]


def write_atomic(path: str | Path, text: str | bytes) -> None:
    """Write ``text`` (or bytes) to ``path`` through a temporary file and a rename; ``-`` is stdout.

    A reader never sees a half-written file, and concurrent writers leave one whole file.
    """
    if str(path) == "-":
        if isinstance(text, bytes):
            sys.stdout.flush()
            sys.stdout.buffer.write(text)
            sys.stdout.buffer.flush()
        else:
            sys.stdout.write(text)
            sys.stdout.flush()
        return
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise _write_error(target, exc) from exc
    try:
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        if isinstance(text, bytes):
            with os.fdopen(fd, "wb") as binary:
                binary.write(text)
                binary.flush()
                os.fsync(binary.fileno())
        else:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(text)
                handle.flush()
                os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from exc
        raise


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
def stdout_to_stderr() -> Iterator[None]:
    """Send what native code prints on file descriptor 1 to stderr meanwhile.

    HiGHS prints some diagnostics with printf even when told to be quiet; on stdout they
    would corrupt the JSON a pipeline reads.
    """
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (embedded use): nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()  # what native code buffered belongs to stderr too
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered we can reach
        pass
