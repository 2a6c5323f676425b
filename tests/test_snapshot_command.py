"""`agvcoord snapshot`: snapshots from routes (--agv) and from VDA 5050 states (--vda5050).

The small roadmap here has a split segment, a two-way lane and a lane no route reaches; the
Demo-01 tests read ``../shared/data`` and skip where it is absent, as do the tests that check
a state message against the official VDA 5050 schemas.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import DEMO01
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.io.vda5050.official import shipped_schema
from agvcoord.model.tasks import Router

runner = CliRunner()

#: A - L (split at L@4 into L#1, L#2) - B, a two-way lane B <-> C, C -> D; E -> F apart.
ROADMAP = """\
vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: A, x: 0.0, y: 0.0}
  - {id: L@4, x: 4.0, y: 0.0}
  - {id: B, x: 10.0, y: 0.0}
  - {id: C, x: 10.0, y: 10.0}
  - {id: D, x: 0.0, y: 10.0}
  - {id: E, x: 50.0, y: 50.0}
  - {id: F, x: 60.0, y: 50.0}
segments:
  - {id: "L#1", from: A, to: L@4, part_of: {segment: L, from: 0.0, to: 4.0}}
  - {id: "L#2", from: L@4, to: B, part_of: {segment: L, from: 4.0, to: 10.0}}
  - {id: BC, from: B, to: C}
  - {id: CB, from: C, to: B}
  - {id: CD, from: C, to: D}
  - {id: EF, from: E, to: F}
"""


def run(*args, input=None):
    return runner.invoke(app, [str(a) for a in args], input=input)


@pytest.fixture
def roadmap(tmp_path):
    path = tmp_path / "roadmap.yaml"
    path.write_text(ROADMAP, encoding="utf-8")
    return path


def snapshot_of(roadmap, *agvs, extra=()):
    """The snapshot document `snapshot --agv ...` writes to stdout, and the run."""
    args = [a for agv in agvs for a in ("--agv", *agv)]
    result = run("snapshot", roadmap, *args, *extra)
    assert result.exit_code == 0, result.stderr
    return json.loads(result.stdout), result


def paths(doc):
    return {v["id"]: (v["path"], v["offset"]) for v in doc["vehicles"]}


# --------------------------------------------------------------------------------------
# --agv ID FROM TO


def test_routes_from_nodes_are_the_routers_shortest_paths(roadmap, tmp_path):
    out = tmp_path / "sub" / "snap.json"
    out.parent.mkdir()
    result = run("snapshot", roadmap, "--agv", "V1", "A", "D", "--agv", "V2", "C", "B", "-o", out)
    assert result.exit_code == 0, result.stderr
    assert result.stdout == ""
    doc = json.loads(out.read_text())
    assert doc["roadmap"] == "../roadmap.yaml"  # relative to the snapshot file
    router = Router(read_roadmap(roadmap))
    assert paths(doc) == {"V1": (router.route("A", "D"), 0.0), "V2": (["CB"], 0.0)}
    job = read_job(out)  # what solve reads
    assert [v.id for v in job.snapshot.vehicles] == ["V1", "V2"]
    lines = result.stderr.splitlines()
    v1 = next(line for line in lines if line.startswith("V1:"))
    assert "30 m to drive on 4 segment(s), in sector" in v1
    assert f"wrote a snapshot of 2 AGV(s) to {out}" in lines[-1]


def test_segment_at_offset_starts_on_that_segment_and_reads_a_split_one_as_pieces(roadmap):
    doc, _ = snapshot_of(roadmap, ("V1", "L@7", "D"), ("V2", "L#1@1.5", "B"), ("V3", "BC@2", "C"))
    assert doc["roadmap"] == str(roadmap)  # on stdout: as given
    assert paths(doc) == {
        "V1": (["L#2", "BC", "CD"], 3.0),
        "V2": (["L#1", "L#2"], 1.5),
        "V3": (["BC"], 2.0),
    }


def test_a_node_id_with_an_at_sign_is_a_node(roadmap):
    doc, _ = snapshot_of(roadmap, ("V1", "L@4", "B"))
    assert paths(doc) == {"V1": (["L#2"], 0.0)}


def test_a_point_snaps_onto_the_nearest_segment_and_says_how_far(roadmap):
    doc, result = snapshot_of(roadmap, ("V1", "6,0.3", "D"))
    assert paths(doc) == {"V1": (["L#2", "BC", "CD"], 2.0)}
    assert "V1: snapped 0.3 m onto segment 'L#2' at 2 m" in result.stderr


def test_a_point_on_a_two_way_lane_drives_the_way_to_its_target(roadmap):
    up, _ = snapshot_of(roadmap, ("V1", "10.2,4", "D"))
    down, _ = snapshot_of(roadmap, ("V1", "10.2,4", "B"))
    assert paths(up) == {"V1": (["BC", "CD"], 4.0)}
    assert paths(down) == {"V1": (["CB"], 6.0)}


def test_a_point_on_a_node_stands_at_that_node(roadmap):
    doc, result = snapshot_of(roadmap, ("V1", "10,0", "D"))
    assert paths(doc) == {"V1": (["BC", "CD"], 0.0)}
    assert "(node 'B')" in result.stderr


def test_a_negative_coordinate_is_a_value_not_an_option(roadmap):
    doc, _ = snapshot_of(roadmap, ("V1", "5,-0.2", "B"))
    assert paths(doc) == {"V1": (["L#2"], 1.0)}


def test_a_point_past_the_tolerance_is_refused_unless_it_is_raised(roadmap):
    result = run("snapshot", roadmap, "--agv", "V1", "5,2", "B")
    assert result.exit_code == 1
    assert result.stderr.splitlines() == [
        "error: --agv V1: FROM: (5, 2) is 2 m from the nearest segment 'L#2', more than the "
        "snap tolerance 0.5 m; give a point on the roadmap or raise the tolerance"
    ]
    doc, _ = snapshot_of(roadmap, ("V1", "5,2", "B"), extra=("--snap-tolerance", "2.5"))
    assert paths(doc) == {"V1": (["L#2"], 1.0)}


@pytest.mark.parametrize(
    ("agvs", "wanted"),
    [
        ([("V1", "Q", "B")], ["unknown node 'Q'", "FROM is a node id, SEGMENT@OFFSET"]),
        ([("V1", "A", "CC")], ["TO: unknown node 'CC' (did you mean 'C'?)"]),
        ([("V1", "LL@2", "B")], ["unknown segment 'LL' (did you mean 'L'?)"]),
        ([("V1", "L@10", "B")], ["offset 10 is outside segment 'L'", "length is 10 m"]),
        ([("V1", "A", "E")], ["no path from 'A' to 'E' on the directed roadmap"]),
        ([("V1", "B", "B")], ["already there", "'B'"]),
        ([("V1", "A", "B"), ("V1", "C", "D")], ["--agv V1: duplicate AGV id 'V1'"]),
        (
            [("V1", "A", "B"), ("V2", "0.5,0", "B")],
            ["vehicles 'V1' and 'V2' overlap at time 0", "delta = 1 m"],
        ),
    ],
    ids=["node", "target", "segment", "offset", "no-path", "there", "duplicate", "overlap"],
)
def test_bad_routes_are_one_clear_error_each(roadmap, tmp_path, agvs, wanted):
    out = tmp_path / "snap.json"
    args = [a for agv in agvs for a in ("--agv", *agv)]
    result = run("snapshot", roadmap, *args, "-o", out)
    assert result.exit_code == 1
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    for text in wanted:
        assert text in lines[0]
    assert not out.exists()


def test_every_bad_agv_is_reported(roadmap):
    result = run("snapshot", roadmap, "--agv", "V1", "Q", "B", "--agv", "V2", "A", "R")
    assert result.exit_code == 1
    assert [line.split(":")[1] for line in result.stderr.splitlines()] == [" --agv V1", " --agv V2"]


def test_an_agv_lacking_its_values_is_a_usage_error(roadmap):
    result = run("snapshot", roadmap, "--agv", "V1", "A", "-o", "x.json")
    assert result.exit_code == 2
    assert "needs three values: ID FROM TO" in result.stderr


def test_agv_and_vda5050_are_one_or_the_other(roadmap, tmp_path):
    neither = run("snapshot", roadmap)
    both = run("snapshot", roadmap, "--agv", "V1", "A", "B", "--vda5050", tmp_path / "s.json")
    for result in (neither, both):
        assert result.exit_code == 1
        assert "either as --agv ID FROM TO" in result.stderr


# --------------------------------------------------------------------------------------
# --per-sector, for stream


def test_per_sector_lines_are_what_stream_solves(roadmap, tmp_path):
    cache = tmp_path / "roadmap.cache.json"
    assert run("precompute", roadmap, "-o", cache).exit_code == 0
    agvs = [("V1", "A", "D"), ("V2", "E", "F"), ("V3", "10.2,6", "D")]
    whole, _ = snapshot_of(roadmap, *agvs, extra=("--cache", cache))
    result = run(
        "snapshot", roadmap, *[a for agv in agvs for a in ("--agv", *agv)], "--per-sector",
        "--cache", cache,
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    sectors = json.loads(run("precompute", roadmap, "-o", tmp_path / "again.json").stdout)
    sector_of = {sid: s["id"] for s in sectors["sectors"] for sid in s["segments"]}
    full = paths(whole)
    seen = []
    for line in lines:
        assert set(line) == {"roadmap", "sector", "vehicles"}
        for v in line["vehicles"]:
            path, offset = full[v["id"]]
            assert v["offset"] == offset
            assert path[: len(v["path"])] == v["path"]  # the route up to where it leaves
            assert {sector_of[sid] for sid in v["path"]} == {line["sector"]}
            rest = path[len(v["path"]) :]
            assert not rest or sector_of[rest[0]] != line["sector"]
            seen.append(v["id"])
    assert sorted(seen) == ["V1", "V2", "V3"]
    streamed = run("stream", "--cache", cache, input=result.stdout)
    assert streamed.exit_code == 0, streamed.stderr
    answers = [json.loads(line) for line in streamed.stdout.splitlines()]
    assert [a["exit_code"] for a in answers] == [0] * len(lines)
    assert [a["sector"] for a in answers] == [line["sector"] for line in lines]


# --------------------------------------------------------------------------------------
# --vda5050: state messages


def state_message(version, serial, route, *, position=None, last_node="", roadmap=None):
    """A VDA 5050 ``state`` of ``version`` with every field its schema requires: the AGV
    ``serial`` still drives the edges ``route`` (ids, each with its end node), standing at
    ``position`` (x, y) or else at ``last_node``."""
    edges = [
        {"edgeId": eid, "sequenceId": 2 * k + 1, "released": True}
        for k, (eid, _) in enumerate(route)
    ]
    nodes = [
        {"nodeId": end, "sequenceId": 2 * k + 2, "released": True}
        for k, (_, end) in enumerate(route)
    ]
    msg = {
        "headerId": 7,
        "timestamp": "2024-05-01T12:00:00.000Z",
        "version": version,
        "manufacturer": "acme",
        "serialNumber": serial,
        "orderId": "order-1",
        "orderUpdateId": 0,
        "lastNodeId": last_node,
        "lastNodeSequenceId": 0,
        "nodeStates": nodes,
        "edgeStates": edges[::-1],  # read in sequenceId order, whatever the list's
        "driving": position is not None,
        "actionStates": [],
        "operatingMode": "AUTOMATIC",
        "errors": [],
    }
    if version.startswith("2."):
        msg["batteryState"] = {"batteryCharge": 80.0, "charging": False}
        msg["safetyState"] = {"eStop": "NONE", "fieldViolation": False}
        pose = {"positionInitialized": True}
        key = "agvPosition"
    else:
        msg["instantActionStates"] = []
        msg["powerSupply"] = {"stateOfCharge": 80.0, "charging": False}
        msg["safetyState"] = {"activeEmergencyStop": "NONE", "fieldViolation": False}
        pose = {"localized": True}
        key = "mobileRobotPosition"
    if position is not None:
        msg[key] = {"x": position[0], "y": position[1], "theta": 0.0, "mapId": "map", **pose}
    return msg


def write_states(path, *messages, lines=True):
    text = "".join(json.dumps(m) + "\n" for m in messages) if lines else json.dumps(messages)
    path.write_text(text, encoding="utf-8")
    return path


def from_states(roadmap, states, *extra):
    result = run("snapshot", roadmap, "--vda5050", states, *extra)
    assert result.exit_code == 0, result.stderr
    return json.loads(result.stdout), result


@pytest.mark.parametrize("version", ["2.1.0", "3.0.0"])
def test_a_state_gives_the_snapshot_of_its_remaining_edges(roadmap, tmp_path, version):
    on_lane = state_message(version, "V1", [("L", "B"), ("BC", "C")], position=(7.0, 0.1))
    at_node = state_message(version, "V2", [("CD", "D")], last_node="C")
    got, _ = from_states(roadmap, write_states(tmp_path / "s.jsonl", on_lane, at_node))
    wanted, _ = snapshot_of(roadmap, ("V1", "L@7", "C"), ("V2", "C", "D"))
    assert got == wanted


def test_states_as_one_json_list_and_the_newest_per_vehicle(roadmap, tmp_path):
    old = state_message("2.1.0", "V1", [("L", "B")], last_node="A")
    new = state_message("2.1.0", "V1", [("BC", "C")], position=(10.0, 3.0))
    new["timestamp"] = "2024-05-01T12:00:05.5+00:00"
    got, _ = from_states(roadmap, write_states(tmp_path / "s.json", new, old, lines=False))
    assert paths(got) == {"V1": (["BC"], 3.0)}


def test_an_agv_with_no_order_is_left_out_with_a_note(roadmap, tmp_path):
    idle = state_message("2.1.0", "V1", [], last_node="A")
    busy = state_message("3.0.0", "V2", [("CD", "D")], last_node="C")
    got, result = from_states(roadmap, write_states(tmp_path / "s.jsonl", idle, busy))
    assert paths(got) == {"V2": (["CD"], 0.0)}
    assert "AGV 'V1': no order to drive" in result.stderr
    alone = run("snapshot", roadmap, "--vda5050", write_states(tmp_path / "i.jsonl", idle))
    assert alone.exit_code == 1
    assert "no AGV has an order to drive" in alone.stderr


def test_a_vehicle_at_the_end_of_its_last_edge_has_nothing_to_drive(roadmap, tmp_path):
    done = state_message("2.1.0", "V1", [("CD", "D")], position=(0.0, 10.0))
    busy = state_message("2.1.0", "V2", [("L", "B")], position=(1.0, 0.0))
    got, result = from_states(roadmap, write_states(tmp_path / "s.jsonl", done, busy))
    assert paths(got) == {"V2": (["L#1", "L#2"], 1.0)}
    assert "AGV 'V1': no order to drive" in result.stderr


def test_two_vehicles_of_one_serial_number_are_an_error(roadmap, tmp_path):
    one = state_message("2.1.0", "V1", [("CD", "D")], last_node="C")
    other = dict(state_message("2.1.0", "V1", [("L", "B")], last_node="A"), manufacturer="b")
    states = write_states(tmp_path / "s.jsonl", one, other)
    result = run("snapshot", roadmap, "--vda5050", states)
    assert result.exit_code == 1
    assert result.stderr.splitlines() == [
        f"error: {states}: line 2: AGV 'V1': duplicate AGV id 'V1'; give each AGV its own"
    ]


def test_a_vehicle_not_localised_stands_at_its_last_node(roadmap, tmp_path):
    msg = state_message("3.0.0", "V1", [("BC", "C")], position=(10.0, 3.0), last_node="B")
    msg["mobileRobotPosition"]["localized"] = False
    got, result = from_states(roadmap, write_states(tmp_path / "s.jsonl", msg))
    assert paths(got) == {"V1": (["BC"], 0.0)}
    assert "is not localised; it stands at lastNodeId" in result.stderr


def broken(field, value):
    def change(msg):
        if value is None:
            del msg[field]
        else:
            msg[field] = value
        return msg

    return change


@pytest.mark.parametrize(
    ("change", "wanted"),
    [
        (broken("serialNumber", None), "serialNumber (line 2): required key is missing"),
        (broken("edgeStates", [{"edgeId": 3, "sequenceId": 1}]), "edgeStates[0].edgeId (line 2)"),
        (broken("version", "1.1.0"), "version (line 2): version '1.1.0': VDA 5050 2.x and 3.0"),
        (broken("timestamp", "yesterday"), "timestamp (line 2): 'yesterday' is no ISO 8601"),
        (
            broken("edgeStates", [{"edgeId": "BCX", "sequenceId": 1, "released": True}]),
            "edgeStates[0].edgeId (line 2): AGV 'V2': unknown edge 'BCX' (did you mean 'BC'?)",
        ),
        (
            broken("nodeStates", [{"nodeId": "D", "sequenceId": 2, "released": True}]),
            "nodeStates[0].nodeId (line 2): AGV 'V2': the last edge ends at node 'C', not at",
        ),
        (broken("lastNodeId", "C"), "edgeStates[0].edgeId (line 2): AGV 'V2': no position"),
    ],
    ids=["missing", "type", "version", "timestamp", "edge", "end", "last-node"],
)
def test_a_broken_state_is_an_error_at_its_line(roadmap, tmp_path, change, wanted):
    good = state_message("2.1.0", "V1", [("CD", "D")], last_node="C")
    bad = change(state_message("2.1.0", "V2", [("BC", "C")], last_node="B"))
    states = write_states(tmp_path / "states.jsonl", good, bad)
    result = run("snapshot", roadmap, "--vda5050", states)
    assert result.exit_code == 1
    lines = result.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"error: {states}: {wanted}"), lines[0]


def test_a_line_that_is_no_json_is_an_error_at_its_line(roadmap, tmp_path):
    good = json.dumps(state_message("2.1.0", "V1", [("CD", "D")], last_node="C"))
    states = tmp_path / "s.jsonl"
    states.write_text(f"{good}\n\n{{oops\n", encoding="utf-8")
    result = run("snapshot", roadmap, "--vda5050", states)
    assert result.exit_code == 1
    assert result.stderr.startswith(f"error: {states}: line 3: not valid JSON")


def official_schema(version):
    return shipped_schema(version, "state")


def check_against(schema_path, message):
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(schema_path.read_text(encoding="utf-8"))
    cls = jsonschema.validators.validator_for(schema)
    errors = [
        e.message for e in cls(schema, format_checker=cls.FORMAT_CHECKER).iter_errors(message)
    ]
    assert errors == []
    assert set(schema["required"]) <= set(message)


@pytest.mark.parametrize("named_by", ["file", "version"])
@pytest.mark.parametrize("version", ["2.1.0", "3.0.0"])
def test_the_schema_option_refuses_a_message_the_official_schema_refuses(
    roadmap, tmp_path, version, named_by
):
    """``--schema`` names the official schema by its file, or by its version (shipped)."""
    good = state_message(version, "V1", [("CD", "D")], last_node="C")
    check_against(official_schema(version), good)
    schema = official_schema(version) if named_by == "file" else version
    ok, _ = from_states(roadmap, write_states(tmp_path / "ok.jsonl", good), "--schema", schema)
    assert paths(ok) == {"V1": (["CD"], 0.0)}
    bad = dict(good, operatingMode="DANCING")
    states = write_states(tmp_path / "bad.jsonl", good, bad)
    result = run("snapshot", roadmap, "--vda5050", states, "--schema", schema)
    assert result.exit_code == 1
    assert result.stderr.startswith(
        f"error: {states}: operatingMode (line 2): not a valid state message: 'DANCING' is not one of"
    )


def test_schema_needs_vda5050(roadmap, tmp_path):
    result = run("snapshot", roadmap, "--agv", "V1", "A", "B", "--schema", tmp_path / "x")
    assert result.exit_code == 1
    assert "--schema validates the messages of --vda5050" in result.stderr


# --------------------------------------------------------------------------------------
# Start-up: jsonschema only with --schema

PROBE = """\
import json, sys
import agvcoord.cli
sys.argv = ["agvcoord", *{argv!r}]
try:
    agvcoord.cli.main()
except SystemExit as done:
    assert done.code in (0, None), done.code
print(json.dumps(sorted(m for m in ("jsonschema", "numpy", "scipy") if m in sys.modules)), file=sys.stderr)
"""


def loaded_by(argv):
    proc = subprocess.run(
        [sys.executable, "-c", PROBE.format(argv=[str(a) for a in argv])],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stderr.splitlines()[-1])


def test_snapshot_help_is_light_and_states_without_a_schema_need_no_jsonschema(roadmap, tmp_path):
    assert loaded_by(["snapshot", "--help"]) == []
    states = write_states(
        tmp_path / "s.jsonl", state_message("2.1.0", "V1", [("CD", "D")], last_node="C")
    )
    assert "jsonschema" not in loaded_by(["snapshot", roadmap, "--vda5050", states])


# --------------------------------------------------------------------------------------
# Demo-01 (openTCS), imported


#: Four AGVs whose routes cross at Demo-01's crossovers between the two southern lanes
#: (Point-0016 -> Point-0017 and Point-0019 -> Point-0022) and merge towards Point-0020.
DEMO_AGVS = [
    ("V1", "Point-0011", "Point-0020"),
    ("V2", "Point-0015", "Point-0020"),
    ("V3", "Point-0018", "Point-0056"),
    ("V4", "Point-0045", "Point-0022"),
]


@pytest.fixture(scope="module")
def demo01(tmp_path_factory):
    plant = DEMO01
    folder = tmp_path_factory.mktemp("demo01")
    roadmap = folder / "demo01.yaml"
    result = run("import", "opentcs", plant, "-o", roadmap)
    assert result.exit_code == 0, result.stderr
    assert run("precompute", roadmap).exit_code == 0
    return roadmap


@pytest.mark.parametrize("allow_wait", [False, True], ids=["speeds", "allow-wait"])
def test_demo01_snapshot_is_solved_and_verified(demo01, allow_wait):
    snap = demo01.parent / f"snap-{allow_wait}.json"
    agvs = [a for agv in DEMO_AGVS for a in ("--agv", *agv)]
    made = run("snapshot", demo01, *agvs, "-o", snap)
    assert made.exit_code == 0, made.stderr
    doc = json.loads(snap.read_text())
    assert doc["roadmap"] == "demo01.yaml"
    assert any("#" in sid for v in doc["vehicles"] for sid in v["path"])  # pieces
    out = snap.with_suffix(".result.json")
    solved = run("solve", snap, "-o", out, *(["--allow-wait"] if allow_wait else []))
    assert solved.exit_code == 0, solved.stderr
    result = json.loads(out.read_text())
    assert result["status"] in ("optimal", "feasible")
    assert result["conflicts"]  # the routes do cross
    verified = run("verify", snap, out)
    assert verified.exit_code == 0, verified.stderr
    assert json.loads(verified.stdout)["passed"] is True


def layout_route(rm, path):
    """The route ``path`` (roadmap segments) as a plant names it: each run of pieces as the
    layout segment they were cut from, with its end node."""
    out: list[tuple[str, str]] = []
    for sid in path:
        seg = rm.segments[sid]
        name = seg.part_of[0] if seg.part_of else sid
        if out and out[-1][0] == name:
            out[-1] = (name, seg.end)
        else:
            out.append((name, seg.end))
    return out


@pytest.mark.parametrize("version", ["2.1.0", "3.0.0"])
def test_demo01_states_valid_by_the_official_schema_give_the_agv_snapshot(
    demo01, tmp_path, version
):
    schema = official_schema(version)
    rm = read_roadmap(demo01)
    router = Router(rm)
    # V1 is 3 m along the layout path Point-0011 --- Point-0013 (on its second piece), V2
    # stands at Point-0015; the plant names the layout's paths and points, V2's state the
    # pieces and cut nodes of the import.
    layout = "Point-0011 --- Point-0013"
    first = rm.pieces[layout]
    on_v1 = [*first, *router.route(rm.segments[first[-1]].end, "Point-0020")]
    at_3m = rm.segments[first[1]].point_at(3.0 - rm.segments[first[0]].length)
    v1 = state_message(
        version, "V1", layout_route(rm, on_v1), position=(float(at_3m[0]), float(at_3m[1]))
    )
    on_v2 = router.route("Point-0015", "Point-0020")
    v2 = state_message(
        version, "V2", [(sid, rm.segments[sid].end) for sid in on_v2], last_node="Point-0015"
    )
    for msg in (v1, v2):
        check_against(schema, msg)
    states = write_states(tmp_path / "states.jsonl", v1, v2)
    got, _ = from_states(demo01, states, "--schema", schema)
    wanted, _ = snapshot_of(
        demo01, ("V1", f"{layout}@3", "Point-0020"), ("V2", "Point-0015", "Point-0020")
    )
    assert got == wanted
    assert got["vehicles"][0]["path"][0] == first[1]


def test_a_version_of_which_no_schema_is_shipped_is_refused_with_the_choices(roadmap, tmp_path):
    good = state_message("2.1.0", "V1", [("CD", "D")], last_node="C")
    states = write_states(tmp_path / "ok.jsonl", good)
    result = run("snapshot", roadmap, "--vda5050", states, "--schema", "2.0.0")
    assert result.exit_code == 1
    assert result.stderr.startswith(
        "error: no VDA 5050 schemas of version '2.0.0' are shipped; choose 2.1.0 or 3.0.0"
    ), result.stderr


def test_an_offset_on_a_cut_of_a_split_path_stands_on_the_next_piece(demo01, tmp_path):
    """Point-0001 --- Point-0002 is cut at 3.205179 and 4.088418 m: an AGV given exactly at a
    cut (as the roadmap writes it) stands at the start of the next piece, not at the end of
    the one before (which was refused: its offset rounded to the piece's length)."""
    path = "Point-0001 --- Point-0002"
    for offset, piece, along in [
        ("4.088418", "#3", 0.0),
        ("3.205179", "#2", 0.0),
        ("4.0884", "#2", 0.8832),
        ("0", "#1", 0.0),
    ]:
        snap = tmp_path / f"cut-{offset}.json"
        made = run("snapshot", demo01, "--agv", "V1", f"{path}@{offset}", "Point-0020", "-o", snap)
        assert made.exit_code == 0, made.stderr
        vehicle = json.loads(snap.read_text())["vehicles"][0]
        assert vehicle["path"][0] == path + piece
        assert vehicle["offset"] == pytest.approx(along, abs=1e-4)
        solved = run("solve", snap, "-o", tmp_path / "r.json", "-q")
        assert solved.exit_code == 0, solved.stderr


@pytest.mark.parametrize("states", ["edgeStates", "nodeStates"])
def test_a_negative_sequence_id_is_refused(roadmap, tmp_path, states):
    msg = state_message("2.1.0", "V1", [("CD", "D")], last_node="C")
    msg[states][0]["sequenceId"] = -1
    result = run("snapshot", roadmap, "--vda5050", write_states(tmp_path / "s.jsonl", msg))
    assert result.exit_code == 1
    assert f"{states}[0].sequenceId" in result.stderr
    assert "greater than or equal to 0" in result.stderr, result.stderr


def test_a_point_near_the_largest_float_is_refused_without_a_warning(demo01):
    """A whole process, as a user runs it: numpy's overflow warning reached stderr."""
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "agvcoord",
            "snapshot",
            str(demo01),
            "--agv",
            "V1",
            "1e308,1e308",
            "Point-0020",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 1
    assert done.stderr.startswith("error: --agv V1: FROM: (1e+308, 1e+308) is 1.41e+308 m")
    assert "Warning" not in done.stderr, done.stderr
