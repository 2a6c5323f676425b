"""`import opentcs --fleet`: the fleet file of `export vda5050` from the plant's own vehicles."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from conftest import DEMO01
from test_import_opentcs import model, path, point
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.model.fleet import FleetFile

DEMO = DEMO01
runner = CliRunner()


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args])


def demo() -> Path:
    if not DEMO.is_file():
        pytest.skip(f"{DEMO} is not here (the shared data folder is absent)")
    return DEMO


def test_demo_vehicles_with_vda5050_properties_make_the_fleet(tmp_path: Path) -> None:
    done = run(
        "import", "opentcs", demo(), "-o", tmp_path / "d.yaml", "--fleet", tmp_path / "f.yaml"
    )
    assert done.exit_code == 0, done.stderr
    fleet = FleetFile.model_validate(yaml.safe_load((tmp_path / "f.yaml").read_text()))
    # Demo-01's first vehicle runs openTCS's VDA 5050 driver (protocol 2.0), the others the
    # loopback driver.
    (name,) = fleet.vehicles
    vehicle = fleet.vehicles[name]
    assert name == "Vehicle-01-VDA5050-2.0"
    assert (vehicle.manufacturer, vehicle.serial_number, vehicle.map_id) == ("acme", "1", "map")
    assert (vehicle.version, vehicle.interface) == ("2.1.0", "uagv")
    assert "speaks VDA 5050 2.0; its orders are written as 2.1.0" in done.stderr
    assert done.stderr.count("left out of the fleet") == 3
    assert json.loads(done.stdout)["fleet"] == str(tmp_path / "f.yaml")


def test_the_plant_fleet_names_the_vehicle_in_its_orders(tmp_path: Path) -> None:
    imported = run(
        "import", "opentcs", demo(), "-o", tmp_path / "demo01.yaml", "--fleet", tmp_path / "f.yaml"
    )
    assert imported.exit_code == 0
    snapshot = tmp_path / "s.json"
    made = run(
        "snapshot",
        tmp_path / "demo01.yaml",
        "--agv",
        "Vehicle-01-VDA5050-2.0",
        "Point-0011",
        "Point-0020",
        "--agv",
        "Vehicle-02",
        "Point-0015",
        "Point-0020",
        "-o",
        snapshot,
    )
    assert made.exit_code == 0, made.stderr
    assert run("solve", snapshot, "-o", tmp_path / "r.json").exit_code == 0
    done = run(
        "export",
        "vda5050",
        snapshot,
        tmp_path / "r.json",
        "--fleet",
        tmp_path / "f.yaml",
        "--manufacturer",
        "loopback",
    )
    assert done.exit_code == 0, done.stderr
    orders = {o["serialNumber"]: o for o in map(json.loads, done.stdout.splitlines())}
    assert orders["1"]["manufacturer"] == "acme" and orders["1"]["version"] == "2.1.0"
    assert orders["Vehicle-02"]["manufacturer"] == "loopback"


def test_a_plant_without_vda5050_vehicles_has_no_fleet(tmp_path: Path) -> None:
    plant = model(point("A", 0, 0), point("B", 10000, 0), path("A", "B", length=10000))
    (tmp_path / "p.xml").write_text(plant, encoding="utf-8")
    done = run(
        "import",
        "opentcs",
        tmp_path / "p.xml",
        "-o",
        tmp_path / "p.yaml",
        "--fleet",
        tmp_path / "f.yaml",
    )
    assert done.exit_code == 1
    assert "no vehicle of the plant has the vda5050:manufacturer" in done.stderr
    assert not (tmp_path / "p.yaml").exists() and not (tmp_path / "f.yaml").exists()
    grid = run(
        "import",
        "movingai",
        tmp_path / "x.map",
        "-o",
        tmp_path / "g.yaml",
        "--fleet",
        tmp_path / "f.yaml",
    )
    assert grid.exit_code == 1 and "--fleet is for openTCS plants" in grid.stderr
