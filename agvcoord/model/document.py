"""A parsed YAML or JSON document that remembers where each value was, and its validation.

The models of the file formats (roadmap, snapshot, tasks, result) are validated from a
:class:`Document` by :func:`validate`, whose messages point at the key and line of each fault
(one :class:`~agvcoord.errors.Problem` per pydantic error). Nothing here reads a file: the
parsers of :mod:`agvcoord.io.text` make documents from text.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from agvcoord.errors import InputError, Problem

Location = tuple[int | str, ...]
M = TypeVar("M", bound=BaseModel)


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
    from agvcoord.model.formats import MODELS  # not at the top: the models import this module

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
