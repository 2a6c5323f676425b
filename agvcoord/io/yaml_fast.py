"""The libyaml fast path of the YAML parser: events composed into data and line numbers.

PyYAML's pure-Python parser reads about 0.2 MB/s: the 8 MB roadmap of the largest MovingAI
warehouse took 43 to 56 s. libyaml (``yaml.CSafeLoader``) turns it into events in C in about
a second, but its own composer recurses in C (a deeply nested file crashes the interpreter)
and resolves every scalar through Python anyway. So the events are composed here, without recursion,
straight into the data, the line of every location and the first duplicate key, for the
documents roadmaps are made of: scalars, mappings and sequences, no aliases. Anything else
(an alias, a merge key, an unusual tag, deep nesting, any error of libyaml or of a
constructor) sends the text to the pure-Python path, which then decides, with the very
error message and line/column as before. The result is the same either way; the tests
compare both paths.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from agvcoord.model.document import Location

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
class FastResult:
    data: Any = None
    lines: dict[Location, int] = field(default_factory=dict)
    duplicate: tuple[Location, str, int] | None = None
    empty: bool = False


def parse_yaml_fast(text: str) -> FastResult | None:
    """Parse with libyaml; None when the pure-Python path must decide (see above), or when
    PyYAML was built without libyaml."""
    if _CSafeLoader is None:
        return None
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


def _compose_events(loader: Any, ends_with_break: bool) -> FastResult:
    """Compose libyaml's events into data, lines and the first duplicate key, as
    :meth:`yaml.composer.Composer.get_single_node`, :func:`agvcoord.io.text._duplicate_key`,
    :meth:`~yaml.constructor.SafeConstructor.construct_document` and :func:`agvcoord.io.text._line_map`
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
        return FastResult(empty=True)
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
            value = {} if opens_map else []
        elif kind is mapping_end or kind is sequence_end:
            container, is_map, where, seen, key, key_text, flow = stack.pop()
            continue
        elif kind is events.DocumentEndEvent and not stack:
            break
        else:  # an alias, or anything unexpected
            raise _Fallback
        # A value (a scalar or a new collection): into the open collection, or the root.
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
        if kind is scalar_event:
            if not text and implicit:
                if flow:
                    raise _Fallback  # the two place an empty value in braces differently
                empties.append(loc)
        else:
            stack.append((container, is_map, where, seen, key, key_text, flow))
            if len(stack) > _FAST_MAX_DEPTH:
                raise _Fallback
            container, is_map, where, seen = value, opens_map, loc, set()
            key, key_text, flow = missing, "", bool(event.flow_style)
    end = get()
    end_mark: Any = end.start_mark
    if type(end) is not events.StreamEndEvent:
        raise _Fallback  # a second document: the pure path words the error
    if not ends_with_break:
        for loc in empties:
            if lines[loc] == end_mark.line + 1:
                lines[loc] -= 1
    return FastResult(root, lines, duplicate)
