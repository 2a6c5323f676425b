"""Bad inputs through the command line (docs/format.md section 5).

Every bad input must end with exit code 1, nothing on stdout, and on stderr one line per
problem of the form ``error: FILE: LOCATION: message``, never a traceback. The fixtures are
small documents written into ``tmp_path``; each case asserts the location and a key phrase
of its message, not the whole text, so that wording can improve without breaking them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import agvcoord.io.disk
from agvcoord.cli import app
from agvcoord.errors import MAX_PROBLEMS
from agvcoord.model.snapshot import _overlaps_tree

runner = CliRunner()

#: A line A-B-C (s2 limited to 0.8 m/s) and, far away, a one-segment lane D-E.
ROADMAP = """\
name: line
vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: A, x: 0.0, y: 0.0}
  - {id: B, x: 4.0, y: 0.0}
  - {id: C, x: 8.0, y: 0.0}
  - {id: D, x: 0.0, y: 10.0}
  - {id: E, x: 6.0, y: 10.0}
segments:
  - {id: s1, from: A, to: B}
  - {id: s2, from: B, to: C, v_max: 0.8}
  - {id: t1, from: D, to: E}
"""
ROADMAP_JSON = json.dumps(yaml.safe_load(ROADMAP))

SNAPSHOT = (
    '{"roadmap": "roadmap.yaml", "vehicles": ['
    '{"id": "agv-1", "path": ["s1", "s2"], "offset": 1.0}, '
    '{"id": "agv-2", "path": ["t1"], "offset": 0.5, "v_min": 0.3, "v_max": 1.2}]}'
)
SNAPSHOT_YAML = """\
roadmap: roadmap.yaml
vehicles:
  - {id: agv-1, path: [s1, s2], offset: 1.0}
  - {id: agv-2, path: [t1], offset: 0.5, v_min: 0.3, v_max: 1.2}
"""

#: Two separate crossings, each one intersection area: {h1, v1} and {h2, v2}.
TWO_CROSSINGS = """\
vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: W1, x: -4.0, y: 0.0}
  - {id: E1, x: 4.0, y: 0.0}
  - {id: S1, x: 0.0, y: -4.0}
  - {id: N1, x: 0.0, y: 4.0}
  - {id: W2, x: 16.0, y: 0.0}
  - {id: E2, x: 24.0, y: 0.0}
  - {id: S2, x: 20.0, y: -4.0}
  - {id: N2, x: 20.0, y: 4.0}
segments:
  - {id: h1, from: W1, to: E1}
  - {id: v1, from: S1, to: N1}
  - {id: h2, from: W2, to: E2}
  - {id: v2, from: S2, to: N2}
"""
GOOD_SECTORS = "sectors:\n  - {id: A, segments: [h1, v1]}\n  - {id: B, segments: [h2, v2]}\n"

Expected = list[tuple[str, str]]


def edit(text: str, old: str, new: str) -> str:
    """``text`` with its one occurrence of ``old`` replaced: a typo in a case fails loudly."""
    assert text.count(old) == 1, f"{old!r} must occur once in the fixture"
    return text.replace(old, new)


def run(*args: object, input: str | None = None):
    return runner.invoke(app, [str(a) for a in args], input=input)


def write(folder: Path, name: str, content: str | bytes) -> Path:
    path = folder / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def assert_bad_input(result, source: object, expected: Expected) -> None:
    """Exit 1, empty stdout, and one ``error: SOURCE: WHERE...`` line per expected problem.

    ``expected`` holds ``(where, phrase)`` pairs: some line must start with
    ``error: SOURCE: WHERE`` and contain ``phrase``, and there are no other lines.
    """
    shown = f"stdout={result.stdout!r}\nstderr={result.stderr!r}"
    assert result.exit_code == 1, shown
    # SystemExit is how the exit code travels; any other exception escaped handle_errors.
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert result.stdout == "", shown
    assert "Traceback" not in result.output
    assert "internal error" not in result.stderr, shown
    lines = result.stderr.splitlines()
    assert lines, shown
    for line in lines:
        assert line.startswith(f"error: {source}: "), shown
    for where, phrase in expected:
        prefix = f"error: {source}: {where}"
        assert any(line.startswith(prefix) and phrase in line for line in lines), (
            f"no line starts with {prefix!r} and contains {phrase!r}\n{shown}"
        )
    assert len(lines) == len(expected), shown


@pytest.fixture
def job(tmp_path: Path) -> Path:
    """A folder holding the good roadmap, which every snapshot case refers to."""
    write(tmp_path, "roadmap.yaml", ROADMAP)
    return tmp_path


def test_fixtures_are_good(job: Path) -> None:
    """The bad cases below are one edit away from these inputs, which must pass."""
    assert run("precompute", job / "roadmap.yaml", "-q").exit_code == 0
    for name, text in (("snapshot.json", SNAPSHOT), ("snapshot.yaml", SNAPSHOT_YAML)):
        result = run("solve", write(job, name, text), "-q")
        assert result.exit_code == 0, result.stderr
        assert json.loads(result.stdout)["status"] == "optimal"
    write(job, "roadmap.json", ROADMAP_JSON)
    assert run("precompute", job / "roadmap.json", "-q").exit_code == 0
    write(job, "crossings.yaml", TWO_CROSSINGS + GOOD_SECTORS)
    assert run("precompute", job / "crossings.yaml", "-q").exit_code == 0
    write(job, "bare.yaml", TWO_CROSSINGS)
    sectors = write(job, "sectors.yaml", GOOD_SECTORS)
    assert run("precompute", job / "bare.yaml", "--sectors", sectors, "-q").exit_code == 0


# --------------------------------------------------------------------------------------
# Roadmap: schema, numbers, ids, references, geometry


def _nodes_as_mapping() -> str:
    return ROADMAP[: ROADMAP.index("segments:")] + "segments: {s1: {from: A, to: B}}\n"


ROADMAP_CASES = [
    # unknown keys
    pytest.param(
        edit(ROADMAP, "name: line\n", "name: line\ncolour: red\n"),
        [("colour (line 2)", "unknown key; check its spelling against `agvcoord schema roadmap`")],
        id="unknown-top-level-key",
    ),
    pytest.param(
        edit(ROADMAP, "v_max: 1.5}", "v_max: 1.5, speed: 1.0}"),
        [("vehicle.speed (line 2)", "unknown key")],
        id="unknown-vehicle-key",
    ),
    pytest.param(
        edit(ROADMAP, "{id: A, x: 0.0, y: 0.0}", "{id: A, x: 0.0, y: 0.0, z: 1.0}"),
        [("nodes[0].z (line 4)", "unknown key")],
        id="unknown-node-key",
    ),
    pytest.param(
        edit(ROADMAP, "{id: s1, from: A, to: B}", "{id: s1, from: A, to: B, lenght: 4.0}"),
        [("segments[0].lenght (line 10)", "unknown key")],
        id="unknown-segment-key",
    ),
    # wrong types
    pytest.param(
        edit(ROADMAP, "x: 4.0", 'x: "4.0"'),
        [("nodes[1].x (line 5)", "valid number (got '4.0')")],
        id="string-for-number",
    ),
    pytest.param(
        edit(ROADMAP, "diameter: 1.0", "diameter: yes"),
        [("vehicle.diameter", "valid number (got True)")],
        id="bool-for-number",
    ),
    pytest.param(
        edit(ROADMAP, "{id: B,", "{id: 7,"),
        [("nodes[1].id (line 5)", "valid string (got 7)")],
        id="number-for-node-id",
    ),
    pytest.param(
        edit(ROADMAP, "{id: s1, from: A,", "{id: s1, from: 1,"),
        [("segments[0].from (line 10)", "valid string (got 1)")],
        id="number-for-node-reference",
    ),
    pytest.param(
        edit(ROADMAP, "{id: A,", "{id: null,"),
        [("nodes[0].id", "valid string (got None)")],
        id="null-id",
    ),
    pytest.param(
        edit(ROADMAP, "{id: A,", '{id: "",'),
        [("nodes[0].id", "at least 1 character")],
        id="empty-id",
    ),
    pytest.param(
        edit(
            ROADMAP, "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}", "vehicle: [1.0, 0.2, 1.5]"
        ),
        [("vehicle (line 2)", "mapping of keys to values (got list)")],
        id="list-for-dict",
    ),
    pytest.param(
        _nodes_as_mapping(),
        [("segments (line 9)", "valid list (got dict)")],
        id="dict-for-list",
    ),
    pytest.param(
        edit(ROADMAP, "to: C, v_max: 0.8}", "to: C, via: 5.0}"),
        [("segments[1].via", "valid list (got 5.0)")],
        id="number-for-via-list",
    ),
    pytest.param(
        edit(ROADMAP, "to: C, v_max: 0.8}", "to: C, via: [[5.0, 1.0, 0.0]]}"),
        [("segments[1].via[0]", "at most 2 items")],
        id="via-point-of-three-numbers",
    ),
    pytest.param(
        edit(ROADMAP, "diameter: 1.0, ", ""),
        [("vehicle.diameter (line 2)", "required key is missing")],
        id="missing-key",
    ),
    # numbers out of range, NaN and infinity
    pytest.param(
        edit(ROADMAP, "x: 4.0", "x: .nan"),
        [("nodes[1].x (line 5)", "finite number")],
        id="yaml-nan",
    ),
    pytest.param(
        edit(ROADMAP, "v_max: 1.5", "v_max: .inf"),
        [("vehicle.v_max (line 2)", "finite number")],
        id="yaml-inf",
    ),
    pytest.param(
        edit(ROADMAP, "x: 8.0, y: 0.0", "x: 8.0, y: -.inf"),
        [("nodes[2].y (line 6)", "finite number")],
        id="yaml-minus-inf",
    ),
    pytest.param(
        edit(ROADMAP, "x: 4.0", "x: 1.0e+400"),
        [("nodes[1].x (line 5)", "finite number")],
        id="yaml-overflowing-literal",
    ),
    pytest.param(
        edit(ROADMAP, "diameter: 1.0", "diameter: -1.0"),
        [("vehicle.diameter", "greater than 0")],
        id="negative-diameter",
    ),
    pytest.param(
        edit(ROADMAP, "v_min: 0.2", "v_min: 0"),
        [("vehicle.v_min", "greater than or equal to 0.000001")],
        id="zero-v-min",
    ),
    pytest.param(
        edit(ROADMAP, "v_max: 0.8", "v_max: 0.0"),
        [("segments[1].v_max (line 11)", "greater than or equal to 0.000001")],
        id="zero-segment-v-max",
    ),
    pytest.param(
        edit(ROADMAP, "v_min: 0.2", "v_min: 2e-1"),  # YAML 1.1 reads it as text
        [("vehicle.v_min (line 2)", "(got '2e-1'); YAML reads an exponent without a dot")],
        id="yaml-1.1-exponent-without-a-dot",
    ),
    pytest.param(
        edit(ROADMAP, "{id: A, x: 0.0, y: 0.0}", "{id: A, x: 1e3, y: 0.0}"),
        [("nodes[0].x (line 4)", "as text: write 1000.0")],
        id="yaml-1.1-exponent-of-a-coordinate",
    ),
    pytest.param(
        edit(ROADMAP, "v_min: 0.2", "v_min: 1.0e-320"),
        [("vehicle.v_min", "greater than or equal to 0.000001")],
        id="v-min-whose-inverse-overflows",
    ),
    pytest.param(
        edit(ROADMAP, "v_max: 1.5}", "v_max: 1.0e+308}"),
        [("vehicle.v_max", "less than or equal to 1000000")],
        id="v-max-beyond-any-vehicle",
    ),
    pytest.param(
        edit(ROADMAP, "v_min: 0.2, v_max: 1.5", "v_min: 1.5, v_max: 1.5"),
        [("vehicle.v_min (line 2)", "v_min 1.5 must be below v_max 1.5")],
        id="vehicle-v-min-equals-v-max",
    ),
    pytest.param(
        edit(ROADMAP, "v_min: 0.2, v_max: 1.5", "v_min: 2.0, v_max: 1.5"),
        [("vehicle.v_min (line 2)", "v_min 2.0 must be below v_max 1.5")],
        id="vehicle-v-min-above-v-max",
    ),
    # ids and references
    pytest.param(
        edit(ROADMAP, "  - {id: D,", "  - {id: C, x: 9.0, y: 0.0}\n  - {id: D,"),
        [("nodes[3].id (line 7)", "duplicate node id 'C'")],
        id="duplicate-node-id",
    ),
    pytest.param(
        ROADMAP + "  - {id: s1, from: C, to: A}\n",
        [("segments[3].id (line 13)", "duplicate segment id 's1'")],
        id="duplicate-segment-id",
    ),
    pytest.param(
        edit(ROADMAP, "from: B, to: C", "from: X, to: C"),
        [("segments[1].from (line 11)", "names node 'X', which is not in nodes")],
        id="segment-from-missing-node",
    ),
    pytest.param(
        edit(ROADMAP, "from: A, to: B", "from: A, to: Q"),
        [("segments[0].to (line 10)", "names node 'Q', which is not in nodes")],
        id="segment-to-missing-node",
    ),
    # geometry
    pytest.param(
        ROADMAP + "  - {id: t2, from: E, to: E}\n",
        [("segments[3] (line 13)", "segment 't2' has zero length")],
        id="zero-length-loop",
    ),
    pytest.param(
        edit(ROADMAP, "{id: E, x: 6.0, y: 10.0}", "{id: E, x: 0.0, y: 10.0}"),
        [("segments[2] (line 12)", "segment 't1' has zero length ('D' and 'E' coincide)")],
        id="zero-length-coincident-nodes",
    ),
    pytest.param(
        edit(
            edit(ROADMAP, "{id: A, x: 0.0", "{id: A, x: -1.0e+308"),
            "{id: B, x: 4.0",
            "{id: B, x: 1.0e+308",
        ),
        [
            ("segments[0] (line 10)", "length that overflows"),
            ("segments[1] (line 11)", "at most 20,000 diameters"),
        ],
        id="overflowing-length",
    ),
    # sectors given in the roadmap: references checked while loading
    pytest.param(
        ROADMAP + "sectors:\n  - {id: S1, segments: [s1, s2, s9]}\n  - {id: S2, segments: [t1]}\n",
        [("sectors[0].segments[2] (line 14)", "names segment 's9', which is not in segments")],
        id="sector-unknown-segment",
    ),
    pytest.param(
        ROADMAP + "sectors:\n  - {id: S1, segments: [s1, s2]}\n  - {id: S1, segments: [t1]}\n",
        [("sectors[1].id (line 15)", "duplicate sector id 'S1'")],
        id="duplicate-sector-id",
    ),
    pytest.param(
        ROADMAP + "sectors:\n  - {id: S1, segments: []}\n",
        [("sectors[0].segments (line 14)", "at least 1 item")],
        id="empty-sector",
    ),
    # YAML-level faults
    pytest.param(
        edit(ROADMAP, "{id: A, x: 0.0, y: 0.0}", "{id: A, x: 0.0, x: 1.0, y: 0.0}"),
        [("nodes[0] (line 4)", "duplicate key 'x'")],
        id="duplicate-key-in-node",
    ),
    pytest.param(
        edit(ROADMAP, "name: line\n", "name: line\nname: other\n"),
        [("line 2", "duplicate key 'name'")],
        id="duplicate-top-level-key",
    ),
    pytest.param(
        edit(ROADMAP, "  - {id: A, x: 0.0, y: 0.0}\n", "  - &a {id: A, x: 0.0, y: 0.0}\n  - *a\n"),
        [("line 5 column 5", "aliases")],
        id="yaml-alias",
    ),
    pytest.param(
        edit(
            ROADMAP,
            "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}\n",
            "base: &v {diameter: 1.0, v_min: 0.2, v_max: 1.5}\nvehicle: {<<: *v}\n",
        ),
        [("line 3", "aliases")],
        id="yaml-merge-key-alias",
    ),
    pytest.param(
        edit(ROADMAP, "nodes:\n", "nodes: [\n"),
        [("line", "not valid YAML")],
        id="yaml-syntax-error",
    ),
    pytest.param(
        ROADMAP + "---\nname: other\n",
        [("line 13 column 1", "another document")],
        id="two-yaml-documents",
    ),
    pytest.param(
        edit(ROADMAP, "name: line", "name: !!python/object/apply:os.system [echo hi]"),
        [("line 1", "constructor")],
        id="yaml-python-tag",
    ),
    pytest.param(
        edit(ROADMAP, "name: line", "name: li\x07ne"),
        [("line 1 column 9", "#x0007 is not allowed")],
        id="control-character",
    ),
    pytest.param(
        edit(ROADMAP, "name: line", "name: 2024-13-45"),
        [("", "month must be in 1..12")],
        id="impossible-date",
    ),
    pytest.param(
        edit(ROADMAP, "x: 4.0", "x: " + "9" * 5000),
        [("", "an integer has more than")],
        id="integer-with-too-many-digits",
    ),
    pytest.param(
        edit(ROADMAP, "name: line", "name: " + "[" * 5000 + "]" * 5000),
        [("", "nested too deeply")],
        id="nested-too-deeply",
    ),
]


@pytest.mark.parametrize(("text", "expected"), ROADMAP_CASES)
def test_bad_roadmap(tmp_path: Path, text: str, expected: Expected) -> None:
    path = write(tmp_path, "roadmap.yaml", text)
    assert_bad_input(run("precompute", path), path, expected)
    assert not (tmp_path / "roadmap.agvcache.json").exists()


ROADMAP_JSON_CASES = [
    pytest.param(
        edit(ROADMAP_JSON, '"x": 4.0', '"x": NaN'),
        [("nodes[1].x", "NaN is not a number JSON allows")],
        id="json-nan",
    ),
    pytest.param(
        edit(ROADMAP_JSON, '"diameter": 1.0', '"diameter": Infinity'),
        [("vehicle.diameter", "Infinity is not a number JSON allows")],
        id="json-infinity",
    ),
    pytest.param(
        edit(
            edit(ROADMAP_JSON, '"x": 4.0', '"x": -Infinity'),
            '"y": 10.0}, {"id": "E"',
            '"y": NaN}, {"id": "E"',
        ),
        [
            ("nodes[1].x", "-Infinity is not a number JSON allows"),
            ("nodes[3].y", "NaN is not a number JSON allows"),
        ],
        id="json-two-bad-constants",
    ),
    pytest.param(
        edit(ROADMAP_JSON, '"x": 4.0', '"x": 1e400'),
        [("nodes[1].x", "finite number")],
        id="json-overflowing-literal",
    ),
    pytest.param(
        edit(ROADMAP_JSON, '"id": "A"', '"id": "A", "id": "Z"'),
        [("nodes[0]", "duplicate key 'id'")],
        id="json-duplicate-key",
    ),
    pytest.param(
        edit(ROADMAP_JSON, '{"name": "line", ', '{"name": "line", "name": "other", '),
        [("", "duplicate key 'name'")],
        id="json-duplicate-top-level-key",
    ),
    pytest.param(
        edit(ROADMAP_JSON, '"id": "B"', '"id": 2'),
        [("nodes[1].id", "valid string (got 2)")],
        id="json-number-for-id",
    ),
    pytest.param(
        ROADMAP_JSON[: len(ROADMAP_JSON) // 2],
        [("line 1 column", "not valid JSON")],
        id="json-truncated",
    ),
    pytest.param(
        edit(ROADMAP_JSON, '"to": "E"}]', '"to": "E"},]'),
        [("line 1 column", "not valid JSON")],
        id="json-trailing-comma",
    ),
    pytest.param(
        "[" * 100_000 + "]" * 100_000,
        [("", "nested too deeply")],
        id="json-nested-too-deeply",
    ),
]


@pytest.mark.parametrize(("text", "expected"), ROADMAP_JSON_CASES)
def test_bad_json_roadmap(tmp_path: Path, text: str, expected: Expected) -> None:
    path = write(tmp_path, "roadmap.json", text)
    assert_bad_input(run("precompute", path), path, expected)


# --------------------------------------------------------------------------------------
# Files that are no YAML or JSON document at all, for both commands

FILE_CASES = [
    pytest.param("x.yaml", b"", ("", "the file is empty"), id="empty"),
    pytest.param("x.json", b"", ("", "the file is empty"), id="empty-json"),
    pytest.param("x.yaml", b"  \n\t\n   \n", ("", "the file is empty"), id="whitespace-only"),
    pytest.param("x.yaml", b"# nothing here\n", ("", "holds no YAML document"), id="comment-only"),
    pytest.param(
        "x.yaml",
        b"this is not a roadmap at all\n",
        ("line 1", "mapping of keys to values (got 'this is not a roadmap"),
        id="plain-text",
    ),
    pytest.param(
        "x",
        b"just some words\n",
        ("line 1", "mapping of keys to values"),
        id="plain-text-no-suffix",
    ),
    pytest.param("x.yaml", b"- a\n- b\n", ("line 1", "(got list)"), id="top-level-list"),
    pytest.param("x.yaml", b"42\n", ("line 1", "(got 42)"), id="top-level-number"),
    pytest.param("x.json", b"[1, 2]", ("", "(got list)"), id="json-top-level-list"),
    pytest.param("x.json", b"random words", ("line 1 column 1", "not valid JSON"), id="json-text"),
    pytest.param(
        "x.json",
        b'{"roadmap": "r.yaml", "veh',
        ("line 1 column", "not valid JSON"),
        id="json-truncated",
    ),
    pytest.param("x.yaml", b"\x00\x01\x02\x03PK\x03\x04", ("", "binary data"), id="binary-nul"),
    pytest.param("x.yaml", b"\x89PNG\r\n\x1a\n\x00\x00", ("byte 0", "not UTF-8"), id="binary-png"),
    pytest.param("x.json", b'{"roadmap": "r\xe9.yaml"}', ("byte 14", "not UTF-8"), id="latin-1"),
    pytest.param("x.yaml", "name: x\n".encode("utf-16"), ("byte 0", "not UTF-8"), id="utf-16"),
]


@pytest.mark.parametrize(("name", "content", "expected"), FILE_CASES)
@pytest.mark.parametrize("command", ["precompute", "solve"])
def test_not_a_document(
    tmp_path: Path, command: str, name: str, content: bytes, expected: tuple[str, str]
) -> None:
    path = write(tmp_path, name, content)
    assert_bad_input(run(command, path), path, [expected])


@pytest.mark.parametrize("command", ["precompute", "solve"])
def test_missing_file_and_directory(tmp_path: Path, command: str) -> None:
    assert_bad_input(run(command, tmp_path), tmp_path, [("", "is a directory")])
    missing = tmp_path / "missing.yaml"
    assert_bad_input(run(command, missing), missing, [("", "no such file")])


def test_file_over_the_size_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(agvcoord.io.disk, "MAX_DOCUMENT_BYTES", 100)
    path = write(tmp_path, "roadmap.yaml", ROADMAP)
    assert_bad_input(run("precompute", path), path, [("", "the limit is 100")])


def test_bad_stdin(tmp_path: Path) -> None:
    assert_bad_input(run("solve", "-", input=""), "<stdin>", [("", "the file is empty")])
    assert_bad_input(run("solve", "-", input="{"), "<stdin>", [("line 1 column 2", "not valid")])


# --------------------------------------------------------------------------------------
# Snapshot: schema, numbers, ids, paths, offsets, bounds

SNAPSHOT_CASES = [
    # unknown keys
    pytest.param(
        edit(SNAPSHOT, '{"roadmap"', '{"time": 0.0, "roadmap"'),
        [("time", "unknown key")],
        id="unknown-top-level-key",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": 1.0, "speed": 1.0'),
        [
            (
                "vehicles[0].speed",
                "unknown key; check its spelling against `agvcoord schema snapshot`",
            )
        ],
        id="unknown-vehicle-key",
    ),
    # wrong types
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": "1.0"'),
        [("vehicles[0].offset", "valid number (got '1.0')")],
        id="string-for-number",
    ),
    pytest.param(
        edit(SNAPSHOT, '"id": "agv-2"', '"id": 2'),
        [("vehicles[1].id", "valid string (got 2)")],
        id="number-for-vehicle-id",
    ),
    pytest.param(
        edit(SNAPSHOT, '["t1"]', "[7]"),
        [("vehicles[1].path[0]", "valid string (got 7)")],
        id="number-for-segment-id",
    ),
    pytest.param(
        edit(SNAPSHOT, '["t1"]', '"t1"'),
        [("vehicles[1].path", "valid list (got 't1')")],
        id="string-for-path-list",
    ),
    pytest.param(
        edit(
            SNAPSHOT,
            '{"id": "agv-2", "path": ["t1"], "offset": 0.5, "v_min": 0.3, "v_max": 1.2}',
            '["agv-2", ["t1"]]',
        ),
        [("vehicles[1]", "mapping of keys to values (got list)")],
        id="list-for-dict",
    ),
    pytest.param(
        '{"roadmap": "roadmap.yaml", "vehicles": {"agv-1": {"path": ["s1"]}}}',
        [("vehicles", "valid list (got dict)")],
        id="dict-for-list",
    ),
    pytest.param(
        edit(SNAPSHOT, '"roadmap.yaml"', "5"),
        [("roadmap", "valid string (got 5)")],
        id="number-for-roadmap",
    ),
    pytest.param(
        edit(SNAPSHOT, '"path": ["s1", "s2"], ', ""),
        [("vehicles[0].path", "required key is missing")],
        id="missing-path",
    ),
    pytest.param(
        edit(SNAPSHOT, '"roadmap": "roadmap.yaml", ', ""),
        [("roadmap", "required key is missing")],
        id="missing-roadmap-key",
    ),
    pytest.param(
        '{"roadmap": "roadmap.yaml", "vehicles": []}',
        [("vehicles", "at least 1 item")],
        id="no-vehicles",
    ),
    pytest.param(
        edit(SNAPSHOT, '["t1"]', "[]"),
        [("vehicles[1].path", "at least 1 item")],
        id="empty-path",
    ),
    # NaN and infinity
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": NaN'),
        [("vehicles[0].offset", "NaN is not a number JSON allows")],
        id="json-nan",
    ),
    pytest.param(
        edit(SNAPSHOT, '"v_max": 1.2', '"v_max": Infinity'),
        [("vehicles[1].v_max", "Infinity is not a number JSON allows")],
        id="json-infinity",
    ),
    pytest.param(
        edit(SNAPSHOT, '"v_min": 0.3', '"v_min": -Infinity'),
        [("vehicles[1].v_min", "-Infinity is not a number JSON allows")],
        id="json-minus-infinity",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": 1e999'),
        [("vehicles[0].offset", "finite number")],
        id="json-overflowing-literal",
    ),
    # duplicates
    pytest.param(
        edit(SNAPSHOT, '"id": "agv-1"', '"id": "agv-1", "id": "agv-3"'),
        [("vehicles[0]", "duplicate key 'id'")],
        id="duplicate-key",
    ),
    pytest.param(
        edit(SNAPSHOT, '"id": "agv-2"', '"id": "agv-1"'),
        [("vehicles[1].id", "duplicate vehicle id 'agv-1'")],
        id="duplicate-vehicle-id",
    ),
    # speed bounds
    pytest.param(
        edit(SNAPSHOT, '"v_min": 0.3', '"v_min": -0.3'),
        [("vehicles[1].v_min", "greater than or equal to 0.000001")],
        id="negative-v-min",
    ),
    pytest.param(
        edit(SNAPSHOT, '"v_min": 0.3', '"v_min": 1e-320'),
        [("vehicles[1].v_min", "greater than or equal to 0.000001")],
        id="v-min-whose-inverse-overflows",
    ),
    pytest.param(
        edit(SNAPSHOT, '"v_min": 0.3', '"v_min": 1.2'),
        [("vehicles[1].v_min", "v_min 1.2 must be below v_max 1.2")],
        id="v-min-equals-v-max",
    ),
    pytest.param(
        edit(SNAPSHOT, '"v_min": 0.3', '"v_min": 1.3'),
        [("vehicles[1].v_min", "v_min 1.3 must be below v_max 1.2")],
        id="v-min-above-v-max",
    ),
    pytest.param(
        edit(
            SNAPSHOT,
            '"path": ["t1"], "offset": 0.5, "v_min": 0.3,',
            '"path": ["t1"], "v_min": 1.6,',
        ),
        [("vehicles[1].v_min", "v_min 1.6 must be below v_max 1.2")],
        id="v-min-above-own-v-max",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0}', '"offset": 1.0, "v_min": 1.6}'),
        [
            ("vehicles[0].v_min", "v_min 1.6 must be below the roadmap's vehicle.v_max 1.5"),
            ("vehicles[0].path[1]", "segment 's2' allows at most 0.8 m/s"),
        ],
        id="v-min-above-roadmap-v-max",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0}', '"offset": 1.0, "v_max": 0.1}'),
        [("vehicles[0].v_max", "the roadmap's vehicle.v_min 0.2 must be below v_max 0.1")],
        id="v-max-below-roadmap-v-min",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0}', '"offset": 1.0, "v_min": 1.0}'),
        [
            (
                "vehicles[0].path[1]",
                "segment 's2' allows at most 0.8 m/s (its v_max), below the vehicle's v_min 1.0",
            )
        ],
        id="segment-v-max-below-vehicle-v-min",
    ),
    # paths and offsets
    pytest.param(
        edit(SNAPSHOT, '["s1", "s2"]', '["s2", "s1"]'),
        [
            (
                "vehicles[0].path[1]",
                "segment 's1' starts at node 'A' but the previous segment 's2' ends at 'C'",
            )
        ],
        id="path-backwards",
    ),
    pytest.param(
        edit(SNAPSHOT, '["s1", "s2"]', '["s1", "t1"]'),
        [("vehicles[0].path[1]", "a path must be a chain of connected segments")],
        id="path-gap",
    ),
    pytest.param(
        edit(SNAPSHOT, '["s1", "s2"]', '["s1", "s9"]'),
        [("vehicles[0].path[1]", "unknown segment 's9'")],
        id="unknown-segment",
    ),
    pytest.param(
        edit(SNAPSHOT, '["s1", "s2"]', '["s1", "s22"]'),
        [("vehicles[0].path[1]", "unknown segment 's22' (did you mean 's2'?)")],
        id="unknown-segment-close-to-one",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": 4.0'),
        [("vehicles[0].offset", "offset 4.0 is outside the first segment 's1', whose length is 4")],
        id="offset-equals-length",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": 4.5'),
        [("vehicles[0].offset", "offset 4.5 is outside the first segment 's1'")],
        id="offset-beyond-length",
    ),
    pytest.param(
        edit(SNAPSHOT, '"offset": 1.0', '"offset": -0.1'),
        [("vehicles[0].offset", "greater than or equal to 0")],
        id="offset-negative",
    ),
    # sector
    pytest.param(
        edit(SNAPSHOT, '"roadmap": "roadmap.yaml"', '"roadmap": "roadmap.yaml", "sector": "S9"'),
        [("sector", "unknown sector 'S9'; the roadmap has 'S1', 'S2'")],
        id="unknown-sector",
    ),
    pytest.param(
        edit(SNAPSHOT, '"roadmap": "roadmap.yaml"', '"roadmap": "roadmap.yaml", "sector": ""'),
        [("sector", "at least 1 character")],
        id="empty-sector",
    ),
    # several faults: one line each
    pytest.param(
        edit(edit(SNAPSHOT, '"offset": 1.0', '"offset": 9.0'), '["t1"]', '["t9"]'),
        [
            ("vehicles[0].offset", "outside the first segment"),
            ("vehicles[1].path[0]", "unknown segment 't9'"),
        ],
        id="two-faults",
    ),
]


@pytest.mark.parametrize(("text", "expected"), SNAPSHOT_CASES)
def test_bad_snapshot(job: Path, text: str, expected: Expected) -> None:
    path = write(job, "snapshot.json", text)
    assert_bad_input(run("solve", path), path, expected)


def test_a_long_value_is_quoted_cut_with_its_length(job: Path) -> None:
    path = write(job, "snapshot.json", edit(SNAPSHOT, '"s2"]', '"' + "s" * 5000 + '"]'))
    (line,) = run("solve", path).stderr.splitlines()
    assert len(line) < 300, line  # not the 5,000 characters of the id
    assert "(5,000 characters)" in line


def pile(n: int, segment: str = "s1") -> str:
    """A snapshot of ``n`` AGVs all at the start of one segment: every pair overlaps."""
    vehicles = [{"id": f"agv-{i}", "path": [segment]} for i in range(n)]
    return json.dumps({"roadmap": "roadmap.yaml", "vehicles": vehicles})


@pytest.mark.parametrize("n", [30, 1000])
def test_a_pile_of_agvs_gives_the_first_overlaps_and_a_count(job: Path, n: int) -> None:
    """Issue 13 item 5: every overlapping pair used to be built (n x n) and reported."""
    path = write(job, "snapshot.json", pile(n))
    result = run("solve", path)
    lines = result.stderr.splitlines()
    assert result.exit_code == 1 and result.stdout == ""
    assert len(lines) == MAX_PROBLEMS + 1
    assert all("overlap at time 0" in line for line in lines[:-1])
    assert lines[0].startswith(f"error: {path}: vehicles[1]: vehicles 'agv-0' and 'agv-1'")
    rest = n * (n - 1) // 2 - MAX_PROBLEMS
    assert lines[-1] == f"error: {path}: ... and {rest:,} more overlapping pairs"


def test_many_problems_give_the_first_and_a_count(job: Path) -> None:
    vehicles = [{"id": f"agv-{i}", "path": ["t1"], "offset": 9.0} for i in range(50)]
    path = write(
        job, "snapshot.json", json.dumps({"roadmap": "roadmap.yaml", "vehicles": vehicles})
    )
    lines = run("solve", path).stderr.splitlines()
    assert len(lines) == MAX_PROBLEMS + 1
    assert lines[-1] == f"error: {path}: ... and {50 - MAX_PROBLEMS} more problems"


def brute_force_overlaps(starts: np.ndarray, delta: float) -> list[tuple[int, int]]:
    diff = starts[:, None, :] - starts[None, :, :]
    a, b = np.nonzero(np.triu(np.hypot(diff[..., 0], diff[..., 1]) < delta, k=1))
    return list(zip(a.tolist(), b.tolist(), strict=True))


@pytest.mark.parametrize("seed", range(40))
def test_the_overlap_search_finds_what_comparing_every_pair_finds(seed: int) -> None:
    """The k-d tree search of large snapshots against all pairs: piles, grids, pairs at delta."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 300))
    spots = rng.uniform(0, rng.uniform(0.5, 30), (int(rng.integers(1, n + 1)), 2))
    if seed % 3 == 0:
        spots = np.round(spots * 2) / 2  # on a half-metre grid: many pairs exactly delta apart
    starts = spots[rng.integers(0, len(spots), n)]
    limit = int(rng.integers(0, 30))
    found = _overlaps_tree(starts, 1.0, limit)
    expected = brute_force_overlaps(starts, 1.0)
    assert found.exact and found.total == len(expected)
    assert [(a, b) for a, b, _ in found.pairs] == expected[:limit]
    assert all(gap < 1.0 for _, _, gap in found.pairs)


SNAPSHOT_YAML_CASES = [
    pytest.param(
        edit(SNAPSHOT_YAML, "offset: 1.0", "offset: .nan"),
        [("vehicles[0].offset (line 3)", "finite number")],
        id="yaml-nan",
    ),
    pytest.param(
        edit(SNAPSHOT_YAML, "v_max: 1.2", "v_max: .inf"),
        [("vehicles[1].v_max (line 4)", "finite number")],
        id="yaml-inf",
    ),
    pytest.param(
        edit(SNAPSHOT_YAML, "{id: agv-1,", "{id: agv-1, id: agv-3,"),
        [("vehicles[0] (line 3)", "duplicate key 'id'")],
        id="yaml-duplicate-key",
    ),
    pytest.param(
        edit(SNAPSHOT_YAML, "{id: agv-2,", "{id: agv-1,"),
        [("vehicles[1].id (line 4)", "duplicate vehicle id 'agv-1'")],
        id="yaml-duplicate-vehicle-id",
    ),
    pytest.param(
        edit(SNAPSHOT_YAML, "path: [s1, s2]", "path: &p [s1, s2]") + "  - {id: agv-3, path: *p}\n",
        [("line 5", "aliases")],
        id="yaml-alias",
    ),
    pytest.param(
        edit(SNAPSHOT_YAML, "offset: 1.0", "offset: 4.0"),
        [("vehicles[0].offset (line 3)", "outside the first segment 's1'")],
        id="yaml-offset-equals-length",
    ),
]


@pytest.mark.parametrize(("text", "expected"), SNAPSHOT_YAML_CASES)
def test_bad_yaml_snapshot(job: Path, text: str, expected: Expected) -> None:
    path = write(job, "snapshot.yaml", text)
    assert_bad_input(run("solve", path), path, expected)


def test_segment_limit_below_roadmap_v_min(job: Path) -> None:
    """The effective upper bound falls below the roadmap's default v_min: both numbers named."""
    write(job, "roadmap.yaml", edit(ROADMAP, "v_max: 0.8", "v_max: 0.1"))
    path = write(job, "snapshot.json", SNAPSHOT)
    expected = [
        (
            "vehicles[0].path[1]",
            "allows at most 0.1 m/s (its v_max), below the roadmap's vehicle.v_min 0.2",
        )
    ]
    assert_bad_input(run("solve", path), path, expected)


# --------------------------------------------------------------------------------------
# The files a snapshot leads to: its roadmap, the cache, the output


def test_snapshot_names_a_missing_roadmap(job: Path) -> None:
    path = write(job, "snapshot.json", edit(SNAPSHOT, "roadmap.yaml", "../elsewhere/roadmap.yaml"))
    assert_bad_input(run("solve", path), path, [("roadmap", "does not exist")])


def test_snapshot_names_a_directory_as_roadmap(job: Path) -> None:
    (job / "maps").mkdir()
    path = write(job, "snapshot.json", edit(SNAPSHOT, "roadmap.yaml", "maps"))
    assert_bad_input(run("solve", path), job / "maps", [("", "is a directory")])


def test_snapshot_with_a_bad_roadmap_names_the_roadmap(job: Path) -> None:
    roadmap = write(job, "roadmap.yaml", edit(ROADMAP, "from: B, to: C", "from: X, to: C"))
    path = write(job, "snapshot.json", SNAPSHOT)
    assert_bad_input(run("solve", path), roadmap, [("segments[1].from (line 11)", "'X'")])


def test_roadmap_option_names_a_missing_file(job: Path) -> None:
    path = write(job, "snapshot.json", SNAPSHOT)
    missing = job / "other.yaml"
    assert_bad_input(run("solve", path, "--roadmap", missing), missing, [("", "no such file")])


def test_missing_and_damaged_cache(job: Path) -> None:
    path = write(job, "snapshot.json", SNAPSHOT)
    missing = job / "missing.agvcache.json"
    assert_bad_input(run("solve", path, "--cache", missing), missing, [("", "no such cache file")])
    damaged = write(job, "damaged.agvcache.json", '{"format": "agvcoord-cache", "ver')
    assert_bad_input(run("solve", path, "--cache", damaged), damaged, [("", "damaged cache")])
    stale = job / "stale.agvcache.json"
    assert run("precompute", job / "roadmap.yaml", "-o", stale, "-q").exit_code == 0
    write(job, "roadmap.yaml", edit(ROADMAP, "x: 8.0", "x: 9.0"))
    assert_bad_input(run("solve", path, "--cache", stale), stale, [("", "stale cache")])


@pytest.mark.parametrize("where", ["missing-dir/out.json", "."])
def test_unwritable_output(job: Path, where: str) -> None:
    target = job / where
    result = run("precompute", job / "roadmap.yaml", "-o", target, "-q")
    assert_bad_input(result, target, [("", "cannot write the file")])
    snapshot = write(job, "snapshot.json", SNAPSHOT)
    assert_bad_input(
        run("solve", snapshot, "-o", target, "-q"), target, [("", "cannot write the file")]
    )


# --------------------------------------------------------------------------------------
# Given sectors that break the partition rules (sectors.check_sectors)

SECTOR_RULE_CASES = [
    pytest.param(
        "  - {id: A, segments: [h1, v1]}\n  - {id: B, segments: [v1]}\n  - {id: C, segments: [h2, v2]}\n",
        [("sectors[1]", "segment 'v1' is in sectors 'A' and 'B'")],
        id="segment-in-two-sectors",
    ),
    pytest.param(
        "  - {id: A, segments: [h1, v1, v1]}\n  - {id: B, segments: [h2, v2]}\n",
        [("sectors[0]", "segment 'v1' is listed twice")],
        id="segment-twice-in-one-sector",
    ),
    pytest.param(
        "  - {id: A, segments: [h1, v1]}\n",
        [("sectors", "2 segment(s) are in no sector: 'h2', 'v2'")],
        id="segments-in-no-sector",
    ),
    pytest.param(
        "  - {id: A, segments: [h1, v1, h2, v2]}\n",
        [("sectors[0]", "holds 2 intersection areas")],
        id="sector-with-two-areas",
    ),
    pytest.param(
        "  - {id: A, segments: [h1]}\n  - {id: B, segments: [v1]}\n  - {id: C, segments: [h2, v2]}\n",
        [("sectors", "is cut by the border between sectors 'A', 'B'")],
        id="area-cut-by-border",
    ),
]


@pytest.mark.parametrize(("sectors", "expected"), SECTOR_RULE_CASES)
def test_given_sectors_break_the_rules(tmp_path: Path, sectors: str, expected: Expected) -> None:
    path = write(tmp_path, "roadmap.yaml", TWO_CROSSINGS + "sectors:\n" + sectors)
    assert_bad_input(run("precompute", path), path, expected)
    # solve computes on the fly from the same roadmap and must refuse it the same way
    snapshot = write(
        tmp_path,
        "snapshot.json",
        '{"roadmap": "roadmap.yaml", "vehicles": [{"id": "a", "path": ["h1"]}]}',
    )
    assert_bad_input(run("solve", snapshot), path, expected)


def test_sectors_file_and_sectors_in_roadmap(tmp_path: Path) -> None:
    roadmap = write(tmp_path, "roadmap.yaml", TWO_CROSSINGS + GOOD_SECTORS)
    sectors = write(tmp_path, "sectors.yaml", GOOD_SECTORS)
    result = run("precompute", roadmap, "--sectors", sectors)
    assert_bad_input(result, roadmap, [("sectors (line 17)", f"given both here and in {sectors}")])


SECTORS_FILE_CASES = [
    pytest.param(
        GOOD_SECTORS.replace("[h2, v2]", "[h2, v2, zz]"),
        [("sectors[1].segments[2] (line 3)", "names segment 'zz', which is not in segments")],
        id="unknown-segment",
    ),
    pytest.param(
        GOOD_SECTORS.replace("{id: B,", "{id: A,"),
        [("sectors[1].id (line 3)", "duplicate sector id 'A'")],
        id="duplicate-sector-id",
    ),
    pytest.param(
        GOOD_SECTORS.replace("{id: B,", "{id: B, colour: red,"),
        [
            (
                "sectors[1].colour (line 3)",
                "unknown key; check its spelling against `agvcoord schema sectors`",
            )
        ],
        id="unknown-key",
    ),
    pytest.param(
        "- {id: A, segments: [h1, v1]}\n",
        [("line 1", "mapping of keys to values (got list)")],
        id="bare-list",
    ),
    pytest.param(b"", [("", "the file is empty")], id="empty"),
]


@pytest.mark.parametrize(("text", "expected"), SECTORS_FILE_CASES)
def test_bad_sectors_file(tmp_path: Path, text: str | bytes, expected: Expected) -> None:
    roadmap = write(tmp_path, "roadmap.yaml", TWO_CROSSINGS)
    sectors = write(tmp_path, "sectors.yaml", text)
    assert_bad_input(run("precompute", roadmap, "--sectors", sectors), sectors, expected)


def test_missing_sectors_file(tmp_path: Path) -> None:
    roadmap = write(tmp_path, "roadmap.yaml", TWO_CROSSINGS)
    missing = tmp_path / "sectors.yaml"
    assert_bad_input(
        run("precompute", roadmap, "--sectors", missing), missing, [("", "no such file")]
    )


def test_sector_rules_name_the_sectors_file(tmp_path: Path) -> None:
    roadmap = write(tmp_path, "roadmap.yaml", TWO_CROSSINGS)
    sectors = write(tmp_path, "sectors.yaml", "sectors:\n  - {id: A, segments: [h1, v1, h2, v2]}\n")
    result = run("precompute", roadmap, "--sectors", sectors)
    assert_bad_input(result, sectors, [("sectors", "holds 2 intersection areas")])


# --------------------------------------------------------------------------------------
# verify with a result file that is not a result


RESULT_CASES = [
    pytest.param(b"", ("", "the file is empty"), id="empty"),
    pytest.param(
        b'{"status": "optimal", "agv_', ("line 1 column", "not valid JSON"), id="truncated"
    ),
    pytest.param(b"\xff\xfe\x00\x01", ("byte 0", "not UTF-8"), id="binary"),
    pytest.param(b"[]", ("", "mapping of keys to values (got list)"), id="list"),
    pytest.param(
        b'{"status": "great", "agv_time": 1.0, "clearing_time": 1.0, "vehicles": [], "conflicts": []}',
        ("status", "'optimal', 'feasible' or 'infeasible'"),
        id="unknown-status",
    ),
    pytest.param(
        b'{"status": "optimal", "agv_time": NaN, "clearing_time": 1.0, "vehicles": [], "conflicts": []}',
        ("agv_time", "NaN is not a number JSON allows"),
        id="nan",
    ),
    pytest.param(
        b'{"status": "optimal", "agv_time": 1.0, "clearing_time": 1.0, "vehicles": {}, "conflicts": []}',
        ("vehicles", "valid list (got dict)"),
        id="dict-for-list",
    ),
    pytest.param(
        b'{"status": "optimal", "agv_time": 1.0, "clearing_time": 1.0, "conflicts": []}',
        ("vehicles", "required key is missing"),
        id="missing-vehicles",
    ),
    pytest.param(
        b'{"status": "optimal", "agv_time": 1.0, "clearing_time": 1.0, "conflicts": [], "vehicles": '
        b'[{"id": "agv-1", "completion_time": 1.0, "segments": [{"id": "s1", "velocity": -1.0, '
        b'"enter": 0.0, "exit": 1.0}]}]}',
        ("vehicles[0].segments[0].velocity", "greater than 0"),
        id="negative-velocity",
    ),
]


@pytest.mark.parametrize(("content", "expected"), RESULT_CASES)
def test_verify_malformed_result(job: Path, content: bytes, expected: tuple[str, str]) -> None:
    snapshot = write(job, "snapshot.json", SNAPSHOT)
    result_file = write(job, "result.json", content)
    assert_bad_input(run("verify", snapshot, result_file), result_file, [expected])


def test_verify_missing_result(job: Path) -> None:
    snapshot = write(job, "snapshot.json", SNAPSHOT)
    missing = job / "result.json"
    assert_bad_input(run("verify", snapshot, missing), missing, [("", "no such file")])


# --------------------------------------------------------------------------------------
# Usage errors: exit code 2, a usage message on stderr, nothing on stdout

USAGE_CASES = [
    pytest.param(["precompute"], "Missing argument", id="precompute-without-roadmap"),
    pytest.param(["solve"], "Missing argument", id="solve-without-snapshot"),
    pytest.param(["verify", "snapshot.json"], "Missing argument", id="verify-without-result"),
    pytest.param(
        ["precompute", "roadmap.yaml", "--frobnicate"], "No such option", id="unknown-option"
    ),
    pytest.param(
        ["solve", "snapshot.json", "--objective", "fastest"], "agv-time", id="bad-objective"
    ),
    pytest.param(
        ["solve", "snapshot.json", "--time-limit", "soon"], "--time-limit", id="time-limit-text"
    ),
    pytest.param(
        ["solve", "snapshot.json", "--time-limit", "-1"], "--time-limit", id="negative-time-limit"
    ),
    pytest.param(["verify", "-", "-"], "only one of SNAPSHOT and RESULT", id="verify-two-stdins"),
    pytest.param(["frobnicate"], "No such command", id="unknown-command"),
    pytest.param(
        ["simulate", "roadmap.yaml", "tasks.yaml", "--method", "negotiated"],
        "use --strategy negotiated",
        id="simulate-method-negotiated",
    ),
    pytest.param(["bench", "warehouse", "--agvs", "5..2"], "like 2..5", id="empty-agv-range"),
    pytest.param(["bench", "intersections", "--agvs", "0"], "each at least 1", id="no-agvs"),
    pytest.param(["bench", "intersections", "--agvs", "2..x"], "a range like", id="agvs-text"),
]


@pytest.mark.parametrize(("args", "phrase"), USAGE_CASES)
def test_usage_error(
    job: Path, args: list[str], phrase: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(job)
    write(job, "snapshot.json", SNAPSHOT)
    result = run(*args)
    assert result.exit_code == 2, result.output
    assert result.stdout == ""
    assert "Traceback" not in result.output
    assert phrase in result.stderr
    assert "Usage:" in result.stderr


# --------------------------------------------------------------------------------------
# User mistakes once reported as internal errors or passed over in silence (issue 15)

CROSSING = Path(__file__).resolve().parent.parent / "samples" / "crossing-4way"


def assert_error_line(result, phrase: str) -> None:
    """Exit 1, nothing on stdout, ``error: ...`` lines only, one of them saying ``phrase``."""
    shown = f"stdout={result.stdout!r}\nstderr={result.stderr!r}"
    assert result.exit_code == 1, shown
    assert result.exception is None or isinstance(result.exception, SystemExit), shown
    assert result.stdout == "", shown
    assert "internal error" not in result.stderr and "Traceback" not in result.output, shown
    lines = result.stderr.splitlines()
    assert lines and all(line.startswith("error: ") for line in lines), shown
    assert any(phrase in line for line in lines), shown


@pytest.mark.parametrize("stations", ["[]", "[A]"])
def test_random_tasks_need_two_stations(job: Path, stations: str) -> None:
    tasks = write(job, "tasks.yaml", f"stations: {stations}\nagvs:\n  - {{id: a, start: A}}\n")
    result = run("simulate", job / "roadmap.yaml", tasks, "--random-tasks", 3)
    assert_error_line(result, "at least two stations")


@pytest.fixture
def crossing(tmp_path: Path) -> Path:
    """The crossing sample and the results of two of its snapshots, two-crossing.result.json
    (AGVs east and north) and four-cyclic.result.json (those and west and south)."""
    target = tmp_path / "crossing"
    target.mkdir()
    for name in ("roadmap.yaml", "two-crossing.json", "four-cyclic.json"):
        (target / name).write_bytes((CROSSING / name).read_bytes())
    for name in ("two-crossing", "four-cyclic"):
        result = run("solve", target / f"{name}.json", "-q", "-o", target / f"{name}.result.json")
        assert result.exit_code == 0, result.stderr
    return target


def _other_path(crossing: Path) -> Path:
    """The result of two-crossing with east's path changed (a segment of north's in it)."""
    data = json.loads((crossing / "two-crossing.result.json").read_text(encoding="utf-8"))
    east = next(v for v in data["vehicles"] if v["id"] == "east")
    east["segments"][1]["id"] = "n3"
    return write(crossing, "other-path.result.json", json.dumps(data))


@pytest.mark.parametrize(
    ("snapshot", "result", "phrase"),
    [
        ("two-crossing.json", "four-cyclic.result.json", "which the snapshot does not have"),
        ("four-cyclic.json", "two-crossing.result.json", "no schedule for the snapshot's"),
        ("two-crossing.json", "other-path.result.json", "are not its path in the snapshot"),
    ],
    ids=["more-agvs", "fewer-agvs", "other-path"],
)
@pytest.mark.parametrize("picture", ["schedule", "coordination"])
def test_a_picture_of_another_snapshots_result_is_refused(
    crossing: Path, snapshot: str, result: str, phrase: str, picture: str
) -> None:
    _other_path(crossing)
    output = crossing / "picture.png"
    pair = ["--pair", "east", "north"] if picture == "coordination" else []
    done = run("plot", picture, crossing / snapshot, crossing / result, *pair, "-o", output)
    assert_error_line(done, phrase)
    assert "is it the snapshot's result?" in done.stderr
    assert not output.exists()


def test_a_picture_of_the_snapshots_own_result_is_drawn(crossing: Path) -> None:
    output = crossing / "picture.png"
    done = run(
        "plot", "schedule", crossing / "two-crossing.json", crossing / "two-crossing.result.json",
        "-o", output,
    )  # fmt: skip
    assert done.exit_code == 0, done.stderr
    assert output.stat().st_size > 0


@pytest.mark.parametrize(
    ("diameter", "far", "length", "times"),
    [("1.0e-12", "4.0", "4 m", "4e+12"), ("1.0", "1.0e+12", "1e+12 m", "1e+12")],
    ids=["tiny-delta", "huge-segment"],
)
def test_a_segment_too_long_for_the_cover_is_refused_with_the_limit(
    tmp_path, diameter, far, length, times
):
    """The rows of the geometry model grow with length over delta: a 4 m segment at a delta
    of 1e-12 m passed precompute and asked `solve` for 466 TiB (an internal MemoryError)."""
    roadmap = tmp_path / "roadmap.yaml"
    roadmap.write_text(
        f"vehicle: {{diameter: {diameter}, v_min: 0.2, v_max: 1.5}}\n"
        f"nodes:\n  - {{id: A, x: 0.0, y: 0.0}}\n  - {{id: B, x: {far}, y: 0.0}}\n"
        "segments:\n  - {id: ab, from: A, to: B}\n"
    )
    snapshot = tmp_path / "snap.json"
    snapshot.write_text(
        '{"roadmap": "roadmap.yaml", "vehicles": [{"id": "a", "path": ["ab"], "offset": 0}]}'
    )
    for args in (["precompute", str(roadmap)], ["solve", str(snapshot)]):
        result = runner.invoke(app, args)
        assert result.exit_code == 1, result.stderr
        assert result.stdout == ""
        (line,) = result.stderr.splitlines()
        assert line.startswith(
            f"error: {roadmap}: segments[0] (line 6): segment 'ab' is {length} long"
        )
        assert f"{times} times the vehicle diameter" in line
        assert "at most 20,000 diameters" in line and "internal error" not in line
