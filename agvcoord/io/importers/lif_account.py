"""The account of one LIF import: the document read, its faults, the deviations from
``LIF.schema`` it tolerates and what it leaves out, shared by the readers of its parts."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

from agvcoord.errors import InputError, Problem
from agvcoord.model.document import Document, Location, format_location


def is_number(value: Any) -> bool:
    """Whether a JSON value is a number (not a boolean)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class LifAccount:
    """One import: the document, the faults found and the deviations tolerated."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self.problems: list[Problem] = []
        self.warnings: list[str] = []
        # Deviations from LIF.schema that do not matter here: what -> where.
        self.deviations: dict[str, list[str]] = {}
        self.skipped: dict[str, int] = {}

    def fail(self, loc: Location, message: str) -> None:
        self.problems.append(self.doc.problem(loc, message))

    def deviate(self, loc: Location, what: str) -> None:
        self.deviations.setdefault(what, []).append(format_location(loc) or "the file")

    def skip(self, what: str) -> None:
        self.skipped[what] = self.skipped.get(what, 0) + 1

    def check(self) -> None:
        if self.problems:
            raise InputError(self.problems)

    def position(self, pos: Any, loc: Location, what: str) -> tuple[float, float] | None:
        if pos is None:
            self.fail(loc, f"{what} has no position; it needs x and y [m]")
            return None
        if not isinstance(pos, dict):
            self.fail(loc, f"{what}: the position must be an object with x and y [m]")
            return None
        out = []
        for key in ("x", "y"):
            value: Any = pos.get(key)
            if not is_number(value) or not math.isfinite(value):
                got = "missing" if value is None else f"{value!r}"
                self.fail((*loc, key), f"{what}: {key} must be a finite number [m] ({got})")
                return None
            out.append(float(value))
        return out[0], out[1]

    def identified(
        self, items: list[Any], loc: Location, kind: str
    ) -> Iterator[tuple[Location, dict[str, Any], str]]:
        """Each object of the list ``items`` at ``loc`` with its ``<kind>Id`` string, where
        it has one not given before; any other item is a fault, passed over."""
        key = f"{kind}Id"
        seen: set[str] = set()
        for i, item in enumerate(items):
            iloc: Location = (*loc, i)
            if not isinstance(item, dict):
                self.fail(iloc, f"{_a(kind)} must be a JSON object")
                continue
            ident = item.get(key)
            if not isinstance(ident, str) or not ident:
                self.fail((*iloc, key), f"every {kind} needs {_a(f'`{key}`')} string")
                continue
            if ident in seen:
                self.fail((*iloc, key), f"{kind} id {ident!r} is given twice")
                continue
            seen.add(ident)
            yield iloc, item, ident


def _a(word: str) -> str:
    """``word`` after its indefinite article: "a node", "an edge"."""
    return f"{'an' if word.lstrip('`')[:1] in 'aeiou' else 'a'} {word}"
