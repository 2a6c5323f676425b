"""The libyaml fast path of the YAML loader: the same Documents and errors as the pure path.

The pure-Python path (PyYAML's own parser) is the reference: whatever the fast path reads, it
must read into the same data and lines, and whatever it leaves alone must reach the pure path,
which then words the error exactly as before.
"""

from __future__ import annotations

import datetime
from pathlib import Path

import pytest
import yaml
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.errors import InputError
from agvcoord.io import yaml_fast
from agvcoord.io.text import parse_text
from agvcoord.model.document import Document

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(
    not getattr(yaml, "__with_libyaml__", False), reason="PyYAML without libyaml"
)


def outcome(parse: object, text: str) -> tuple[object, ...]:
    """What a parser makes of ``text``: the data and lines, or the error message."""
    try:
        doc = parse(text, "f.yaml")  # type: ignore[operator]
    except InputError as exc:
        return ("error", str(exc))
    assert isinstance(doc, Document)
    return ("ok", repr(doc.data), sorted(doc.lines.items(), key=repr))


def pure(text: str, source: str) -> Document:
    """``parse_text`` as it reads without libyaml."""
    saved = yaml_fast._CSafeLoader
    yaml_fast._CSafeLoader = None
    try:
        return parse_text(text, source, "yaml")
    finally:
        yaml_fast._CSafeLoader = saved


def fast_only(text: str, source: str) -> Document:
    return parse_text(text, source, "yaml")


def assert_same(text: str) -> None:
    assert outcome(fast_only, text) == outcome(pure, text), repr(text)


def yaml_files() -> list[Path]:
    return sorted(
        [*ROOT.glob("samples/*/*.yaml"), *ROOT.glob("tests/corpus/*.yaml")],
        key=str,
    )


@pytest.mark.parametrize("path", yaml_files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_files_read_the_same_on_both_paths(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert_same(text)


@pytest.mark.parametrize("path", sorted(ROOT.glob("samples/*/roadmap.yaml")), ids=str)
def test_sample_roadmaps_take_the_fast_path(path: Path) -> None:
    fast = yaml_fast.parse_yaml_fast(path.read_text(encoding="utf-8"))
    assert fast is not None and not fast.empty and fast.duplicate is None
    doc = pure(path.read_text(encoding="utf-8"), str(path))
    assert fast.data == doc.data
    assert fast.lines == doc.lines


#: Texts the fast path reads itself; each must give what the pure path gives.
FAST = [
    "a: 1\nb: [1, 2.5, -3, 0x1F, 1_000, 0o17, .inf, -.inf, yes, no, ~, null, 2001-12-14]\n",
    "a:\n",  # an empty value
    "a:",  # ... at the very end, without a line break
    "? a\n",  # an explicit key without a value
    "? a",
    "- \n- b\n-",
    "1: one\n01: also one\n",  # different texts, one integer key: the last value wins
    "'q': 1\n\"d\": 2\nplain: 3\n",
    "a: |\n  literal\n  text\nb: >-\n  folded\n\n  text\n",
    "a: !!str 12\nb: !!float 1\nc: !!int '7'\nd: !!binary aGVsbG8=\ne: !!null ''\n",
    "t: 2001-12-14t21:59:43.10-05:00\nd: 2002-12-14\n",
    "&anchor a: &other 1\n",  # anchors without aliases are harmless
    "%YAML 1.1\n---\na: 1\n...\n",
    "a: 1\r\nb:\r\n  - 2\r\n",
    "a: b\u2028c: d\n",
    "a: b\x85c: d\n",
    "nodes:\n- {id: A, x: 0, y: 0}\n- {id: B, x: 1.5, y: -0.0}\n",
    "k: [a, {b: c}, [d, [e]]]\n",
    "é: ü\n'\u00e9x': 1\n",
    "\ufeffa: 1\n",  # a byte order mark at the start
    "[a, b]\n",
    "plain text\n",
    "- - - x\n",
]

#: Texts the fast path leaves to the pure path (which accepts or refuses them as before).
FALLBACK = [
    "a: &x [1, 2]\nb: *x\n",  # alias
    "base: &b {x: 1}\nc:\n  <<: *b\n  y: 2\n",  # merge key through an alias
    "c:\n  <<: {x: 1}\n  y: 2\n",  # merge key without an alias: allowed, flattened
    "a: !!set {x, y}\n",
    "a: !!omap [{x: 1}]\n",
    "a: !custom 1\n",
    "a: !!python/object:os.system x\n",
    "a: ! 1\nb: !\n",
    "a:\tb\n",  # tabs: PyYAML refuses some libyaml accepts
    "a: b\t\n",
    "a: x\ufeffy\n",  # a byte order mark inside the text
    "a: |# comment\n  x\n",
    "[a:\n]\n",  # an empty value in brackets
    "{a:\n}\n",
    "a: 1\n---\nb: 2\n",  # two documents
    "a: &x 1\nb: &x 2\n",  # a duplicate anchor
    "a: [1, 2\n",  # syntax errors
    "a: 'unterminated\n",
    "- a\nb: c\n",
    "a: 2001-13-45\n",  # a timestamp that is no date
    "a: !!bool 'maybe'\n",  # values that do not fit their explicit tag
    "a: !!timestamp 'soon'\n",
    "a: !!int\n",
    "? [a, b]\n: c\n",  # a key that is no scalar
    "= : 1\n",
    "a: *undefined\n",
    "\x07bell: 1\n",
    "[" * 150 + "]" * 150,  # deeper than the fast path goes
    "[" * 100_000 + "]" * 100_000,  # would crash libyaml's own (recursive) composer
]


@pytest.mark.parametrize("text", FAST, ids=repr)
def test_fast_path_reads_these_like_the_pure_path(text: str) -> None:
    assert yaml_fast.parse_yaml_fast(text) is not None
    assert_same(text)


@pytest.mark.parametrize("text", FALLBACK, ids=lambda t: repr(t[:40]))
def test_other_texts_go_to_the_pure_path(text: str) -> None:
    assert yaml_fast.parse_yaml_fast(text) is None
    assert_same(text)


def test_deep_nesting_is_refused_without_a_crash() -> None:
    with pytest.raises(InputError, match="nested too deeply"):
        parse_text("[" * 100_000 + "]" * 100_000, "deep.yaml", "yaml")


@pytest.mark.parametrize(
    "text",
    [
        "a: !!bool 'maybe'\n",
        "a: !!timestamp 'soon'\n",
        "a: !!int\n",  # an empty value: PyYAML's int constructor raised IndexError
        '? ""\n: !!int "0"\n"0": !!int #"0"',  # found by the random documents below
    ],
)
def test_value_that_does_not_fit_its_tag_is_an_input_error(text: str) -> None:
    with pytest.raises(InputError, match="does not fit its explicit tag"):
        parse_text(text, "f.yaml", "yaml")


def test_alias_is_refused_with_the_pure_paths_position() -> None:
    text = "nodes:\n  - &n {id: A, x: 0, y: 0}\n  - *n\n"
    with pytest.raises(InputError) as info:
        parse_text(text, "r.yaml", "yaml")
    assert (
        str(info.value)
        == "r.yaml: line 3 column 5: not valid YAML: YAML aliases (*name) are not supported"
    )


def test_duplicate_key_is_found_on_the_fast_path() -> None:
    text = "name: x\nnodes:\n  - {id: A, x: 0, x: 1}\n  - {id: B, y: 0, y: 1}\n"
    fast = yaml_fast.parse_yaml_fast(text)
    assert fast is not None and fast.duplicate == (("nodes", 0), "x", 3)
    with pytest.raises(InputError) as info:
        parse_text(text, "r.yaml", "yaml")
    assert (
        str(info.value) == "r.yaml: nodes[0] (line 3): duplicate key 'x'; each key may appear once"
    )
    assert outcome(fast_only, text) == outcome(pure, text)


@pytest.mark.parametrize(
    "text",
    [
        "a: 1\na: 2\n",  # top level
        "a: 1\n'a': 2\n",  # the same text, quoted: a duplicate, as before
        "x: {k: 1, k: 2}\ny: {k: 1, k: 2}\n",  # the first one is reported
        "a: 1\na: 2\nb: &x 1\nc: *x\n",  # an alias after it: the alias is reported, as before
        "a: 1\na: 2\nb: [\n",  # a syntax error after it: that is reported, as before
    ],
    ids=repr,
)
def test_duplicate_keys_are_reported_as_before(text: str) -> None:
    assert_same(text)
    assert outcome(fast_only, text)[0] == "error"


def test_without_libyaml_the_pure_path_reads(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(yaml_fast, "_CSafeLoader", None)
    doc = parse_text("a: [1, 2]\n", "f.yaml", "yaml")
    assert doc.data == {"a": [1, 2]} and doc.lines == {(): 1, ("a",): 1, ("a", 0): 1, ("a", 1): 1}


def test_where_points_at_the_same_lines() -> None:
    text = (ROOT / "samples" / "crossing-4way" / "roadmap.yaml").read_text(encoding="utf-8")
    a, b = parse_text(text, "r.yaml", "yaml"), pure(text, "r.yaml")
    for loc in (("segments", 3, "from"), ("nodes", 0), ("vehicle", "diameter"), ("nope",)):
        assert a.where(loc) == b.where(loc)


# --- random documents, dumped in every style and sometimes damaged --------------------------

SCALARS = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=False, width=32),
    st.booleans(),
    st.none(),
    st.dates(min_value=datetime.date(1900, 1, 1), max_value=datetime.date(2100, 1, 1)),
    st.sampled_from(
        ["", "yes", "null", "~", "1:20", "0x1F", "a: b", "- x", "#x", "[x]", "*x", "&y", "<<"]
    ),
    st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8),
)
DATA = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(st.text(max_size=6), st.integers(0, 9)), inner, max_size=4),
    ),
    max_leaves=12,
)


@settings(max_examples=examples(150))
@given(
    data=DATA,
    flow=st.sampled_from([True, False, None]),
    width=st.sampled_from([10, 80, 1000]),
    style=st.sampled_from([None, None, '"', "'", "|"]),
    ending=st.booleans(),
    damage=st.one_of(
        st.none(),
        st.tuples(st.floats(0, 1), st.sampled_from(["\n", " ", ":", "- ", "#", "{", ",", "'"])),
    ),
)
def test_random_documents_read_the_same(
    data: object,
    flow: bool | None,
    width: int,
    style: str | None,
    ending: bool,
    damage: tuple[float, str] | None,
) -> None:
    text = yaml.safe_dump(
        data, default_flow_style=flow, width=width, default_style=style, allow_unicode=True
    )
    if not ending:
        text = text.rstrip("\n")
    if damage is not None:
        at = int(damage[0] * len(text))
        text = text[:at] + damage[1] + text[at:]
    if text.strip():
        assert_same(text)
