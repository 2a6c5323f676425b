"""`export vda5050 --release zones` on imported Demo-01: timelines of orders and updates that
the official schemas accept, that release the whole path in the end, hold waiting AGVs at a
node, and continue across exports of one session."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from conftest import DEMO01, vda5050_validator
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.io.files import read_job
from agvcoord.io.vda5050.orders import check_order
from agvcoord.model.result import Result

jsonschema = pytest.importorskip("jsonschema")

DEMO = DEMO01
SCHEMA_DIRS = {"2.1.0": "2.1.0", "3.0.0": "3.0.0-main"}
VERSIONS = tuple(SCHEMA_DIRS)

runner = CliRunner()

#: Four AGVs through the crossovers around Point-0016/0019/0022 of Demo-01 (the snapshot
#: ``demo01-crossover.json`` of the shared cases), written here so that these tests of
#: timelines against the official schemas run on a clone.
CROSSOVER = {
    "roadmap": "demo01.yaml",
    "vehicles": [
        {
            "id": "Vehicle-01",
            "path": [
                "Point-0011 --- Point-0013",
                "Point-0013 --- Point-0018",
                "Point-0018 --- Point-0019",
                "Point-0019 --- Point-0017",
                "Point-0017 --- Point-0020",
            ],
            "offset": 0.0,
        },
        {
            "id": "Vehicle-02",
            "path": [
                "Point-0053 --- Point-0045",
                "Point-0045 --- Point-0016",
                "Point-0016 --- Point-0022",
                "Point-0022 --- Point-0056",
            ],
            "offset": 0.0,
        },
        {
            "id": "Vehicle-03",
            "path": [
                "Point-0018 --- Point-0019",
                "Point-0019 --- Point-0022",
                "Point-0022 --- Point-0056",
            ],
            "offset": 2.0,
        },
        {
            "id": "Vehicle-04",
            "path": [
                "Point-0015 --- Point-0016",
                "Point-0016 --- Point-0046",
                "Point-0046 --- Point-0054",
            ],
            "offset": 1.0,
        },
    ],
}


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@cache
def validator(version: str):
    return vda5050_validator(version)


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    """Imported Demo-01 with the shared 4-AGV case, solved, and a variant that waits."""
    folder = tmp_path_factory.mktemp("demo01")
    done = run("import", "opentcs", DEMO, "-o", folder / "demo01.yaml")
    assert done.exit_code == 0, done.stderr
    (folder / "case.json").write_text(json.dumps(CROSSOVER))
    # AGVs closer together: Vehicle-02 one segment further on, Vehicle-04 at its node.
    case = json.loads((folder / "case.json").read_text())
    case["vehicles"][1]["path"] = case["vehicles"][1]["path"][1:]
    case["vehicles"][3]["offset"] = 0.0
    (folder / "wait.json").write_text(json.dumps(case))
    for name, options in [("case", []), ("wait", ["--allow-wait"])]:
        done = run("solve", folder / f"{name}.json", "-o", folder / f"{name}.result.json", *options)
        assert done.exit_code == 0, done.stderr
    waits = [
        t["wait"]
        for v in json.loads((folder / "wait.result.json").read_text())["vehicles"]
        for t in v["segments"]
    ]
    assert max(waits) > 0, "the variant must really wait"
    return folder


def export(demo: Path, name: str, *options) -> list[dict]:
    done = run(
        "export",
        "vda5050",
        demo / f"{name}.json",
        demo / f"{name}.result.json",
        "--release",
        "zones",
        *options,
    )
    assert done.exit_code == 0, done.stderr
    assert "order updates (a timeline)" in done.stderr
    return [json.loads(line) for line in done.stdout.splitlines()]


def by_agv(lines: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for line in lines:
        out.setdefault(line["message"]["serialNumber"], []).append(line)
    return out


def plan(demo: Path, name: str):
    job = read_job(demo / f"{name}.json")
    result = Result.model_validate_json((demo / f"{name}.result.json").read_text())
    return job.snapshot, result


@pytest.mark.parametrize("name", ["case", "wait"])
@pytest.mark.parametrize("version", VERSIONS)
def test_zones_timeline_is_valid_and_releases_every_path(demo, name, version):
    lines = export(demo, name, "--version", version)
    snapshot, _ = plan(demo, name)
    major = version.split(".")[0]
    assert [line["at"] for line in lines] == sorted(line["at"] for line in lines)
    for line in lines:
        order = line["message"]
        errors = [e.message for e in validator(version).iter_errors(order)]
        assert errors == [], errors
        assert check_order(order, version) == []
        assert line["topic"] == f"uagv/v{major}/agvcoord/{order['serialNumber']}/order"
    agvs = by_agv(lines)
    assert set(agvs) == {v.id for v in snapshot.vehicles}
    assert len(lines) > len(agvs), "the case holds some AGV at a decision point"
    for veh in snapshot.vehicles:
        mine = agvs[veh.id]
        ats = [line["at"] for line in mine]
        assert ats[0] == 0 and ats == sorted(ats)
        orders = [line["message"] for line in mine]
        assert [o["headerId"] for o in orders] == list(range(len(orders)))
        assert [o["orderUpdateId"] for o in orders] == list(range(len(orders)))
        assert len({o["orderId"] for o in orders}) == 1
        released: list[tuple[int, str]] = []
        for k, order in enumerate(orders):
            base = [n for n in order["nodes"] if n["released"]]
            if k:
                # An update starts at the last released node, with its sequence id.
                last = [n for n in orders[k - 1]["nodes"] if n["released"]][-1]
                assert order["nodes"][0]["nodeId"] == last["nodeId"]
                assert order["nodes"][0]["sequenceId"] == last["sequenceId"]
                assert len(base) > 1, "an update releases more"
            released += [(e["sequenceId"], e["edgeId"]) for e in order["edges"] if e["released"]]
        # The union of the bases is the whole path, each edge released once.
        assert released == [(2 * k + 1, sid) for k, sid in enumerate(veh.path)]
        assert orders[-1]["nodes"][-1]["released"] is True
        assert (
            len(orders[-1]["nodes"]) - 1
            == len(veh.path) - orders[-1]["nodes"][0]["sequenceId"] // 2
        )


@pytest.mark.parametrize("name", ["case", "wait"])
def test_updates_follow_the_plan_and_hold_before_zones(demo, name):
    """An update comes no later than the plan has the AGV leave its decision point; before
    it, the base ends before every zone whose first AGV has not left it, unless the plan
    itself has the AGV drive off earlier."""
    snapshot, result = plan(demo, name)
    agvs = by_agv(export(demo, name))
    vehicles = {v.id: v for v in snapshot.vehicles}
    scheds = {s.id: s for s in result.vehicles}

    def position(agv: str, node: int) -> float:
        veh = vehicles[agv]
        return float(np.concatenate(([-veh.offset], np.cumsum(veh.d)))[node])

    def departure(agv: str, node: int) -> float:
        seg = scheds[agv].segments
        return seg[node].enter + seg[node].wait if node < len(seg) else np.inf

    for agv, mine in agvs.items():
        for line in mine[1:]:
            first = line["message"]["nodes"][0]["sequenceId"] // 2
            assert line["at"] <= departure(agv, first) + 1e-9
    checked = 0
    for conflict in result.conflicts:
        second = next(v for v in conflict.vehicles if v != conflict.first)
        entrance = conflict.intervals[second][0]
        owned = conflict.windows[conflict.first][1]
        nodes = range(len(vehicles[second].path) + 1)
        before = [i for i in nodes if position(second, i) <= entrance + 1e-9]
        if vehicles[second].offset > 0:
            before = [i for i in before if i > 0]  # it has left its first node
        if not before:
            continue  # in the zone or on the edge into it at time 0: nothing to hold
        i_dec = before[-1]
        until = min(owned, departure(second, i_dec))
        for line in agvs[second]:
            base_end = [n for n in line["message"]["nodes"] if n["released"]][-1]
            if line["at"] < until - 1e-3:
                assert position(second, base_end["sequenceId"] // 2) <= entrance + 1e-9
                checked += 1
    assert checked > 0


def test_a_waiting_agv_stands_at_its_node_until_the_update(demo):
    snapshot, result = plan(demo, "wait")
    agvs = by_agv(export(demo, "wait"))
    held = 0
    for sched in result.vehicles:
        for k, timing in enumerate(sched.segments):
            if timing.wait <= 0:
                continue
            node = snapshot.roadmap.segments[timing.id].start
            updates = [
                line
                for line in agvs[sched.id]
                if line["message"]["nodes"][0]["nodeId"] == node
                and line["message"]["orderUpdateId"] > 0
            ]
            assert updates, f"{sched.id} is not held at {node}"
            assert updates[0]["at"] == pytest.approx(timing.enter + timing.wait, abs=1e-3)
            assert updates[0]["message"]["nodes"][0]["sequenceId"] == 2 * k
            held += 1
    assert held


def test_release_all_refuses_waits_and_points_to_zones(demo):
    done = run("export", "vda5050", demo / "wait.json", demo / "wait.result.json")
    assert done.exit_code == 1
    assert "--release zones" in done.stderr
    assert done.stdout == ""


def test_merge_pieces_gives_the_layout_segments(demo):
    lines = export(demo, "wait", "--merge-pieces", "--version", "3.0.0")
    snapshot, result = plan(demo, "wait")
    roadmap = snapshot.roadmap
    speeds = {s.id: {t.id: t.velocity for t in s.segments} for s in result.vehicles}
    for line in lines:
        order = line["message"]
        assert [e.message for e in validator("3.0.0").iter_errors(order)] == []
        assert check_order(order, "3.0.0") == []
        for node in order["nodes"]:
            assert "@" not in node["nodeId"], "a cut node stayed"
        for edge in order["edges"]:
            assert "#" not in edge["edgeId"]
            pieces = roadmap.pieces.get(edge["edgeId"])
            if pieces is None:
                continue
            mine = [speeds[order["serialNumber"]].get(p) for p in pieces]
            assert edge["maximumSpeed"] <= min(v for v in mine if v is not None)
            assert edge["length"] == pytest.approx(
                sum(roadmap.segments[p].length for p in pieces), abs=1e-3
            )
    merged = {e["edgeId"] for line in lines for e in line["message"]["edges"]}
    assert merged & set(roadmap.pieces)


def test_two_exports_in_one_session_continue_header_and_update_ids(demo, tmp_path):
    session = tmp_path / "session"
    first = by_agv(export(demo, "case", "--session", session))
    state = json.loads((session / "vda5050-session.json").read_text())
    last = first["Vehicle-01"][-1]["message"]
    assert state["vehicles"]["agvcoord/Vehicle-01"]["order"]["order_id"] == last["orderId"]
    # Vehicle-01 goes on from where its order ends.
    snapshot, _ = plan(demo, "case")
    end = last["nodes"][-1]
    onward = next(s for s in snapshot.roadmap.segments.values() if s.start == end["nodeId"])
    (demo / "onward.json").write_text(
        json.dumps(
            {"roadmap": "demo01.yaml", "vehicles": [{"id": "Vehicle-01", "path": [onward.id]}]}
        )
    )
    done = run("solve", demo / "onward.json", "-o", demo / "onward.result.json")
    assert done.exit_code == 0, done.stderr
    second = export(demo, "onward", "--session", session)
    update = second[0]["message"]
    assert update["orderId"] == last["orderId"]
    assert update["orderUpdateId"] == last["orderUpdateId"] + 1
    assert update["headerId"] == last["headerId"] + 1
    assert update["nodes"][0]["nodeId"] == end["nodeId"]
    assert update["nodes"][0]["sequenceId"] == end["sequenceId"]
    assert check_order(update, "2.1.0") == []
    # The case again: no AGV starts where its order ended, so new orders; headers go on.
    again = by_agv(export(demo, "case", "--session", session))
    for agv, mine in again.items():
        before = first[agv][-1]["message"]
        if agv == "Vehicle-01":
            before = second[-1]["message"]
        order = mine[0]["message"]
        assert order["orderId"] != before["orderId"]
        assert order["orderUpdateId"] == 0
        assert order["nodes"][0]["sequenceId"] == 0
        assert order["headerId"] == before["headerId"] + 1


def test_a_failed_export_leaves_the_session_alone(demo, tmp_path):
    session = tmp_path / "session"
    export(demo, "case", "--session", session)
    kept = (session / "vda5050-session.json").read_text()
    done = run(
        "export", "vda5050", demo / "wait.json", demo / "wait.result.json", "--session", session
    )
    assert done.exit_code == 1
    assert (session / "vda5050-session.json").read_text() == kept


def test_a_damaged_session_is_an_input_error(demo, tmp_path):
    session = tmp_path / "session"
    session.mkdir()
    (session / "vda5050-session.json").write_text('{"vehicles": {"a/b": {"header_ids": 3}}}')
    done = run(
        "export", "vda5050", demo / "case.json", demo / "case.result.json", "--session", session
    )
    assert done.exit_code == 1
    assert "header_ids" in done.stderr


@pytest.mark.parametrize("version", ["2.1.0", "3.0.0"])
def test_a_wait_where_no_node_is_becomes_a_pause(demo, version):
    # Vehicle-04 3 m along its first segment has to wait where it stands: no node holds it.
    case = json.loads((demo / "case.json").read_text())
    case["vehicles"][1]["path"] = case["vehicles"][1]["path"][1:]
    case["vehicles"][1]["offset"] = 4.0
    case["vehicles"][3]["offset"] = 3.0
    (demo / "midway.json").write_text(json.dumps(case))
    done = run("solve", demo / "midway.json", "-o", demo / "midway.result.json", "--allow-wait")
    assert done.exit_code == 0, done.stderr
    result = json.loads((demo / "midway.result.json").read_text())
    first_waits = {
        v["id"]: v["segments"][0]["wait"]
        for v in result["vehicles"]
        if v["segments"][0]["wait"] > 0
    }
    assert "Vehicle-04" in first_waits, "the variant must wait where it stands"
    done = run(
        "export",
        "vda5050",
        demo / "midway.json",
        demo / "midway.result.json",
        "--release",
        "zones",
        "--version",
        version,
    )
    assert done.exit_code == 0, done.stderr
    assert "instant actions (pauses)" in done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    pauses = [line for line in lines if line["topic"].endswith("/instantActions")]
    mine = [p for p in pauses if p["message"]["serialNumber"] == "Vehicle-04"]
    assert [p["message"]["actions"][0]["actionType"] for p in mine] == ["startPause", "stopPause"]
    # Paused from the start, before its order, until the plan has it drive off (to the ms).
    assert mine[0]["at"] == 0.0
    assert lines.index(mine[0]) < min(
        i
        for i, line in enumerate(lines)
        if line["topic"].endswith("/order") and line["message"]["serialNumber"] == "Vehicle-04"
    )
    assert mine[1]["at"] == pytest.approx(first_waits["Vehicle-04"], abs=1e-3)
    assert mine[1]["at"] >= first_waits["Vehicle-04"]
    assert [p["message"]["headerId"] for p in mine] == [0, 1]
    check = vda5050_validator(version, "instantActions")
    for pause in pauses:
        assert list(check.iter_errors(pause["message"])) == []
    orders = validator(version)
    for line in lines:
        if line["topic"].endswith("/order"):
            assert list(orders.iter_errors(line["message"])) == []


def test_a_session_that_cannot_be_written_stops_the_export_before_any_line(demo, tmp_path):
    blocked = tmp_path / "in-the-way"
    blocked.write_text("a file where the session folder should be")
    done = run(
        "export",
        "vda5050",
        demo / "case.json",
        demo / "case.result.json",
        "--release",
        "zones",
        "--session",
        blocked,
    )
    assert done.exit_code == 1
    assert "cannot make the folder" in done.stderr
    assert done.stdout == ""
