"""The fleet file of `export vda5050 --fleet`: who each AGV is, per-vehicle versions and
topics, clear errors for missing or bad entries; and the sequence rules of base and horizon."""

from __future__ import annotations

import copy
import json
import shutil
from typing import get_args

import pytest
import yaml
from conftest import SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import AgvcoordError
from agvcoord.io.formats import VDA5050_VERSIONS
from agvcoord.io.vda5050.fleet import FleetDefault, fleet_vehicles
from agvcoord.io.vda5050.orders import check_order
from agvcoord.model.fleet import FleetFile, Version

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """The two-crossing sample, solved, in a scratch folder."""
    folder = tmp_path_factory.mktemp("crossing")
    shutil.copytree(SAMPLES / "crossing-4way", folder, dirs_exist_ok=True)
    done = run("solve", folder / "two-crossing.json", "-o", folder / "result.json")
    assert done.exit_code == 0, done.stderr
    return folder


def agv_ids(folder) -> list[str]:
    return [v["id"] for v in json.loads((folder / "two-crossing.json").read_text())["vehicles"]]


def export(folder, *options):
    return run("export", "vda5050", folder / "two-crossing.json", folder / "result.json", *options)


def test_the_fleet_model_knows_the_versions_export_writes():
    assert get_args(Version) == VDA5050_VERSIONS


def test_fleet_entries_set_each_header_and_topic(crossing, tmp_path):
    ids = agv_ids(crossing)
    versions = [VDA5050_VERSIONS[i % 2] for i in range(len(ids))]
    fleet = {
        "vehicles": {
            agv: {
                "manufacturer": "acme",
                "serial_number": f"SN-{i:03d}",
                "version": version,
                "map_id": "hall-1",
                **({"interface": "plant/uagv"} if i else {}),
            }
            for i, (agv, version) in enumerate(zip(ids, versions, strict=True))
        }
    }
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump(fleet))
    done = export(crossing, "--fleet", path, "--release", "zones")
    assert done.exit_code == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    seen = set()
    for line in lines:
        order = line["message"]
        agv = next(
            a for a, e in fleet["vehicles"].items() if e["serial_number"] == order["serialNumber"]
        )
        entry = fleet["vehicles"][agv]
        seen.add(agv)
        assert order["manufacturer"] == "acme"
        assert order["version"] == entry["version"]
        assert {n["nodePosition"]["mapId"] for n in order["nodes"]} == {"hall-1"}
        assert check_order(order, entry["version"]) == []
        prefix = entry.get("interface", "uagv")
        major = entry["version"].split(".")[0]
        assert line["topic"] == f"{prefix}/v{major}/acme/{entry['serial_number']}/order"
    assert seen == set(ids)


def test_an_agv_without_entry_is_named_unless_defaults_are_given(crossing, tmp_path):
    ids = agv_ids(crossing)
    entry = {"manufacturer": "acme", "serial_number": "one", "version": "3.0.0", "map_id": "m"}
    path = tmp_path / "fleet.json"
    path.write_text(json.dumps({"vehicles": {ids[0]: entry}}))
    done = export(crossing, "--fleet", path)
    assert done.exit_code == 1
    assert all(repr(agv) in done.stderr for agv in ids[1:])
    assert repr(ids[0]) not in done.stderr.split("entry for", 1)[1]
    assert done.stdout == ""
    done = export(crossing, "--fleet", path, "--serial-prefix", "fleet-")
    assert done.exit_code == 0, done.stderr
    orders = {o["serialNumber"]: o for o in map(json.loads, done.stdout.splitlines())}
    assert orders["one"]["version"] == "3.0.0"
    assert orders[f"fleet-{ids[1]}"]["manufacturer"] == "agvcoord"
    assert orders[f"fleet-{ids[1]}"]["version"] == "2.1.0"


def test_without_a_fleet_the_options_work_as_before(crossing):
    done = export(crossing, "--manufacturer", "acme", "--serial-prefix", "AGV-", "--map-id", "h")
    assert done.exit_code == 0, done.stderr
    orders = [json.loads(line) for line in done.stdout.splitlines()]
    assert {o["serialNumber"] for o in orders} == {f"AGV-{agv}" for agv in agv_ids(crossing)}
    assert {o["manufacturer"] for o in orders} == {"acme"}
    assert {n["nodePosition"]["mapId"] for o in orders for n in o["nodes"]} == {"h"}


@pytest.mark.parametrize(
    ("change", "where"),
    [
        ({"version": "1.1"}, "version"),
        ({"serial_number": "a/b"}, "serial_number"),
        ({"manufacturer": "x#"}, "manufacturer"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_a_bad_fleet_entry_is_an_input_error_at_its_key(crossing, tmp_path, change, where):
    ids = agv_ids(crossing)
    entry = {"manufacturer": "acme", "serial_number": "S1", "version": "2.1.0", "map_id": "m"}
    bad = copy.deepcopy(entry) | change
    path = tmp_path / "fleet.yaml"
    path.write_text(yaml.safe_dump({"vehicles": {ids[0]: bad}}))
    done = export(crossing, "--fleet", path, "--manufacturer", "acme")
    assert done.exit_code == 1
    assert f"vehicles.{ids[0]}.{where}" in done.stderr
    assert "Traceback" not in done.stderr


def test_two_agvs_may_not_be_one_vehicle():
    fleet = FleetFile.model_validate(
        {
            "vehicles": {
                agv: {"manufacturer": "m", "serial_number": "S", "version": "2.1.0", "map_id": "x"}
                for agv in ("a", "b")
            }
        }
    )
    with pytest.raises(AgvcoordError, match="'a' and 'b' are both m/S"):
        fleet_vehicles(["a", "b"], fleet)


def test_defaults_that_make_no_serial_number_are_refused():
    with pytest.raises(AgvcoordError, match="'agv 1' has no fleet entry"):
        fleet_vehicles(["agv 1"], None, FleetDefault())


def test_the_schema_command_prints_the_fleet_schema():
    done = run("schema", "fleet")
    assert done.exit_code == 0, done.stderr
    schema = json.loads(done.stdout)
    vehicle = schema["$defs"]["FleetVehicle"]
    assert set(vehicle["required"]) == {"manufacturer", "serial_number", "version", "map_id"}
    assert vehicle["properties"]["version"]["enum"] == list(VDA5050_VERSIONS)


# --- base and horizon in check_order ----------------------------------------------------


def order(released: list[bool], start: int = 0, update: int = 0) -> dict:
    n = len(released)
    return {
        "version": "3.0.0",
        "orderUpdateId": update,
        "nodes": [
            {"nodeId": f"N{i}", "sequenceId": start + 2 * i, "released": released[i]}
            for i in range(n)
        ],
        "edges": [
            {"edgeId": f"e{i}", "sequenceId": start + 2 * i + 1, "released": released[i + 1]}
            for i in range(n - 1)
        ],
    }


def test_a_base_then_a_horizon_passes():
    assert check_order(order([True, True, False, False]), "3.0.0") == []
    assert check_order(order([True, False], start=8, update=3), "3.0.0") == []


def test_a_released_node_after_the_horizon_is_caught():
    problems = check_order(order([True, False, True]), "3.0.0")
    assert any("the base (released) comes first" in p for p in problems)


def test_an_edge_released_beyond_the_base_is_caught():
    bad = order([True, True, False])
    bad["edges"][1]["released"] = True
    problems = check_order(bad, "3.0.0")
    assert any("edges[1].released is True, but nodes[2] after it is False" in p for p in problems)


def test_a_new_order_starts_at_sequence_id_0_and_an_update_anywhere_even():
    problems = check_order(order([True, True], start=4), "3.0.0")
    assert any("a new order (orderUpdateId 0) starts at sequenceId 0, not 4" in p for p in problems)
    problems = check_order(order([True, True], start=3, update=1), "3.0.0")
    assert any("must be an even integer" in p for p in problems)
    assert check_order(order([False, False]), "3.0.0") != []
