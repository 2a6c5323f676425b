"""VDA 5050 export: solved samples give orders that pass the official schemas and the rules
the schemas leave out; infeasible, tampered and waiting results are refused."""

from __future__ import annotations

import copy
import json
from datetime import datetime
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from conftest import vda5050_validator

from agvcoord.errors import AgvcoordError
from agvcoord.io.files import read_job
from agvcoord.io.formats import VDA5050_VERSIONS as VERSIONS
from agvcoord.io.vda5050.orders import check_order, orders_to_jsonl, speed_down
from agvcoord.io.vda5050.release import orders_from_result
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = [
    "crossing-4way/two-crossing",
    "crossing-4way/four-cyclic",
    "tjunction/three-movements",
    # Free flow answers the three above; these have AGVs slowed inside segments' speeds.
    "crossing-4way/close-crossing",
    "tjunction/three-movements-close",
]
STAMP = "2024-05-01T12:00:00.000Z"


@cache
def solved(sample: str, method: str = "auto") -> tuple[Snapshot, Result]:
    job = read_job(ROOT / "samples" / f"{sample}.json")
    return job.snapshot, solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method=method))


@cache
def validator(version: str):
    return vda5050_validator(version)


def schema_errors(order: dict, version: str) -> list[str]:
    """The official schema's complaints about an order."""
    return [
        f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
        for e in validator(version).iter_errors(order)
    ]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("sample", SAMPLES)
def test_orders_pass_the_official_schema_and_the_sequence_rules(sample, version):
    snapshot, result = solved(sample)
    orders = orders_from_result(snapshot, result, version=version, timestamp=STAMP)
    assert [o["serialNumber"] for o in orders] == [v.id for v in result.vehicles]
    for order in orders:
        assert schema_errors(order, version) == []
        assert check_order(order, version) == []
        assert order["version"] == version
        assert order["orderUpdateId"] == 0


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("sample", SAMPLES)
def test_orders_follow_the_path_at_the_solved_speeds(sample, version):
    snapshot, result = solved(sample)
    orders = orders_from_result(snapshot, result, version=version, timestamp=STAMP)
    roadmap = snapshot.roadmap
    speed_key = "maximumSpeed" if version.startswith("3.") else "maxSpeed"
    for veh, sched, order in zip(snapshot.vehicles, result.vehicles, orders, strict=True):
        assert veh.id == sched.id
        segments = [roadmap.segments[sid] for sid in veh.path]
        nodes, edges = order["nodes"], order["edges"]
        assert len(nodes) == len(veh.path) + 1
        assert len(edges) == len(veh.path)
        assert [e["edgeId"] for e in edges] == list(veh.path)
        # Rounded down to mm/s, never above the schedule's speed.
        for edge, timing in zip(edges, sched.segments, strict=True):
            assert edge[speed_key] <= timing.velocity
            assert edge[speed_key] > timing.velocity - 1e-3
            assert edge[speed_key] == round(edge[speed_key], 3)
        assert [n["nodeId"] for n in nodes] == [segments[0].start] + [s.end for s in segments]
        assert all(n["released"] is True for n in nodes)
        assert all(e["released"] is True for e in edges)
        # Every node is a roadmap node at its position (to the millimetre): the first is
        # where the AGV stands or the node it last passed (its lastNodeId).
        for node in nodes:
            pos = node["nodePosition"]
            xy = roadmap.nodes[node["nodeId"]]
            assert (pos["x"], pos["y"]) == pytest.approx(xy, abs=5e-4)
            assert pos["x"] == round(pos["x"], 3)
        # An edge's length is start node to end node; what is left of it over its speed is
        # the result's driving time (within the rounding).
        for k, (edge, timing) in enumerate(zip(edges, sched.segments, strict=True)):
            assert edge["length"] == pytest.approx(segments[k].length, abs=5e-4)
            left = edge["length"] - (veh.offset if k == 0 else 0.0)
            driving = timing.exit - timing.enter - timing.wait
            assert left / edge[speed_key] == pytest.approx(driving, rel=2e-3, abs=1e-3)
            assert left / edge[speed_key] >= driving - 1e-3
        if version.startswith("3."):
            assert not any({"startNodeId", "endNodeId", "maxSpeed"} & e.keys() for e in edges)
        else:
            assert "maximumSpeed" not in edges[0]
            for k, edge in enumerate(edges):
                assert edge["startNodeId"] == nodes[k]["nodeId"]
                assert edge["endNodeId"] == nodes[k + 1]["nodeId"]


@pytest.mark.parametrize(
    ("velocity", "speed"), [(1.0, 1.0), (0.7, 0.7), (0.6999, 0.699), (0.12345678, 0.123)]
)
def test_speeds_are_rounded_down_to_mm_per_s(velocity, speed):
    assert speed_down(velocity) == speed
    assert speed_down(velocity) <= velocity


def test_speeds_below_a_mm_per_s_are_refused():
    with pytest.raises(AgvcoordError, match="below 1 mm/s"):
        speed_down(0.0004)


def basis(knots: list[float], i: int, p: int, u: float) -> float:
    """B-spline basis function ``N_{i,p}(u)`` (Cox-de Boor), the last span closed at the end."""
    if p == 0:
        closing = knots[i] < knots[i + 1] == knots[-1] and u == knots[-1]
        return 1.0 if knots[i] <= u < knots[i + 1] or closing else 0.0
    value = 0.0
    if knots[i + p] > knots[i]:
        value += (u - knots[i]) / (knots[i + p] - knots[i]) * basis(knots, i, p - 1, u)
    if knots[i + p + 1] > knots[i + 1]:
        value += (
            (knots[i + p + 1] - u)
            / (knots[i + p + 1] - knots[i + 1])
            * basis(knots, i + 1, p - 1, u)
        )
    return value


def nurbs(trajectory: dict, u: float) -> np.ndarray:
    """A VDA 5050 trajectory at parameter ``u`` in [0, 1] (weights default to 1)."""
    knots, p = trajectory["knotVector"], trajectory.get("degree", 1)
    points = trajectory["controlPoints"]
    w = np.array([pt.get("weight", 1.0) * basis(knots, i, p, u) for i, pt in enumerate(points)])
    xy = np.array([[pt["x"], pt["y"]] for pt in points])
    return (w @ xy) / w.sum()


@pytest.mark.parametrize("version", VERSIONS)
def test_polyline_edges_carry_their_curve(version):
    snapshot, result = solved("tjunction/three-movements")
    orders = orders_from_result(snapshot, result, version=version, timestamp=STAMP)
    roadmap = snapshot.roadmap
    seen = 0
    for order in orders:
        for edge in order["edges"]:
            seg = roadmap.segments[edge["edgeId"]]
            if len(seg.points) == 2:
                assert "trajectory" not in edge
                continue
            seen += 1
            traj = edge["trajectory"]
            n = len(traj["controlPoints"])
            assert len(traj["knotVector"]) == n + traj["degree"] + 1
            # The curve is the whole segment (to the millimetre): compare along it.
            for frac in np.linspace(0.0, 1.0, 11):
                s = frac * seg.length
                assert nurbs(traj, frac) == pytest.approx(seg.point_at(s), abs=2e-3)
    assert seen >= 2


def test_example_order_for_north():
    snapshot, result = solved("crossing-4way/two-crossing")
    orders = orders_from_result(
        snapshot, result, manufacturer="acme", serial_prefix="AGV-", timestamp=STAMP
    )
    north = next(o for o in orders if o["serialNumber"] == "AGV-north")
    veh = next(v for v in snapshot.vehicles if v.id == "north")
    assert veh.offset == 2
    assert north["manufacturer"] == "acme"
    assert north["headerId"] == 0
    assert north["timestamp"] == STAMP
    assert north["orderId"].startswith("two-crossing-north-")
    # 2 m along its first segment n1 it has left N0, its last node: the order starts there.
    assert [n["nodeId"] for n in north["nodes"]] == ["N0", "N1", "N2", "N3", "N4", "N5"]
    x, y = snapshot.roadmap.nodes["N0"]
    assert north["nodes"][0]["nodePosition"] == {"x": x, "y": y, "mapId": "map"}
    assert north["edges"][0]["length"] == pytest.approx(8.0)


def test_orders_are_deterministic_and_ids_follow_the_plan():
    snapshot, result = solved("crossing-4way/two-crossing")
    once = orders_from_result(snapshot, result, timestamp=STAMP)
    assert orders_from_result(snapshot, result, timestamp=STAMP) == once
    assert len({o["orderId"] for o in once}) == len(once)
    # Slowing north down (consistently) is another plan: it must get new order ids.
    data = result.model_dump(mode="json")
    veh = next(v for v in data["vehicles"] if v["id"] == "north")
    last = veh["segments"][-1]
    d = last["velocity"] * (last["exit"] - last["enter"])
    last["velocity"] = 1.0
    last["exit"] = last["enter"] + d
    veh["completion_time"] = last["exit"]
    data["clearing_time"] = max(v["completion_time"] for v in data["vehicles"])
    data["agv_time"] = sum(v["completion_time"] for v in data["vehicles"])
    other = orders_from_result(snapshot, Result.model_validate(data), timestamp=STAMP)
    assert {o["orderId"] for o in other}.isdisjoint(o["orderId"] for o in once)


def test_default_timestamp_is_now_in_utc():
    snapshot, result = solved("crossing-4way/two-crossing")
    before = datetime.now().astimezone()
    stamp = orders_from_result(snapshot, result)[0]["timestamp"]
    after = datetime.now().astimezone()
    assert stamp.endswith("Z")
    when = datetime.fromisoformat(stamp.replace("Z", "+00:00"))
    assert before.replace(microsecond=0) <= when.replace(microsecond=0) <= after


@pytest.mark.parametrize("bad", ["2024-05-01 12:00:00", "2024-13-01T12:00:00Z", "today"])
def test_bad_timestamps_are_refused(bad):
    snapshot, result = solved("crossing-4way/two-crossing")
    with pytest.raises(AgvcoordError, match="ISO 8601 UTC"):
        orders_from_result(snapshot, result, timestamp=bad)


def test_the_schema_check_of_timestamps_is_live():
    # Without a date-time format checker, the schema tests above would not check timestamps.
    snapshot, result = solved("crossing-4way/two-crossing")
    order = orders_from_result(snapshot, result, timestamp=STAMP)[0]
    order["timestamp"] = "yesterday"
    assert any("timestamp" in e for e in schema_errors(order, "2.1.0"))


def test_unsupported_versions_are_refused():
    snapshot, result = solved("crossing-4way/two-crossing")
    with pytest.raises(AgvcoordError, match=r"2\.1\.0, 3\.0\.0"):
        orders_from_result(snapshot, result, version="1.1")


# --- check_order catches what the schema lets through ----------------------------------


@pytest.fixture
def orders_21() -> list[dict]:
    snapshot, result = solved("crossing-4way/two-crossing")
    return orders_from_result(snapshot, result, timestamp=STAMP)


def test_check_order_catches_a_gap_in_sequence_ids(orders_21):
    order = copy.deepcopy(orders_21[0])
    order["nodes"][2]["sequenceId"] = 6
    assert schema_errors(order, "2.1.0") == []
    problems = check_order(order, "2.1.0")
    assert problems and "nodes[2].sequenceId is 6, expected 4" in problems[0]


def test_check_order_catches_a_wrong_edge_count(orders_21):
    order = copy.deepcopy(orders_21[0])
    del order["edges"][-1]
    assert schema_errors(order, "2.1.0") == []
    assert any("6 nodes need 5 edges between them, not 4" in p for p in check_order(order, "2.1.0"))


def test_check_order_catches_wrong_node_ids_and_speeds(orders_21):
    order = copy.deepcopy(orders_21[0])
    order["edges"][1]["startNodeId"] = "E0"
    order["edges"][2]["maxSpeed"] = 0.0
    order["edges"][3]["maxSpeed"] = float("inf")
    problems = check_order(order, "2.1.0")
    assert any("edges[1] ('e2').startNodeId is 'E0', but nodes[1] is 'E1'" in p for p in problems)
    assert any("edges[2] ('e3').maxSpeed is 0.0" in p for p in problems)
    assert any("edges[3] ('e4').maxSpeed is inf" in p for p in problems)


def test_check_order_catches_the_other_versions_names(orders_21):
    # A 2.1.0 order sent as 3.0.0 passes the 3.0 schema, whose AGV would ignore maxSpeed.
    order = copy.deepcopy(orders_21[0])
    order["version"] = "3.0.0"
    assert schema_errors(order, "3.0.0") == []
    problems = check_order(order, "3.0.0")
    assert any("'maxSpeed', which VDA 5050 3.0.0 does not know" in p for p in problems)
    assert any("'startNodeId'" in p for p in problems)


def test_check_order_reports_malformed_orders_without_crashing():
    assert check_order({"version": "2.1.0"}, "2.1.0") == ["nodes and edges must both be lists"]
    problems = check_order({"version": "2.1.0", "nodes": [], "edges": []}, "2.1.0")
    assert problems == ["an order needs at least one node"]


# --- refusals ---------------------------------------------------------------------------


def test_infeasible_results_are_refused():
    snapshot, result = solved("crossing-4way/blocked")
    assert result.status == "infeasible"
    with pytest.raises(AgvcoordError, match="nothing to export: the result is infeasible"):
        orders_from_result(snapshot, result)


def test_tampered_results_are_refused():
    snapshot, result = solved("crossing-4way/two-crossing")
    data = result.model_dump(mode="json")
    data["vehicles"][0]["segments"][2]["velocity"] *= 0.5
    with pytest.raises(AgvcoordError, match=r"does not pass verification.*'e3'.*take"):
        orders_from_result(snapshot, Result.model_validate(data))
    data = result.model_dump(mode="json")
    del data["vehicles"][1]
    with pytest.raises(AgvcoordError, match="vehicle 'north' of the snapshot has no schedule"):
        orders_from_result(snapshot, Result.model_validate(data))


def test_results_of_another_snapshot_are_refused():
    snapshot, _ = solved("crossing-4way/two-crossing")
    _, other = solved("crossing-4way/four-cyclic")
    with pytest.raises(AgvcoordError, match="'west' is not in the snapshot"):
        orders_from_result(snapshot, other)


def test_results_with_waits_are_refused():
    snapshot, result = solved("crossing-4way/close-crossing", "negotiated")
    assert any(t.wait > 0 for v in result.vehicles for t in v.segments)
    with pytest.raises(
        AgvcoordError, match=r"cannot make an AGV stand still.*'east' waits.*--release zones"
    ):
        orders_from_result(snapshot, result)


def test_jsonl_has_one_compact_object_per_line(orders_21):
    text = orders_to_jsonl(orders_21)
    lines = text.splitlines()
    assert text.endswith("\n")
    assert [json.loads(line) for line in lines] == orders_21
    assert all(", " not in line and ": " not in line for line in lines)
    assert orders_to_jsonl([]) == ""
