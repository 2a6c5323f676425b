"""An openTCS plant beyond its roadmap: blocks, locations as stations, parking positions,
vehicles, and the tasks file `agvcoord import opentcs --tasks` makes of them for `simulate`.

Demo-01 is read from ``../shared/data/opentcs`` (the tests that need it skip where that folder
is absent); the small plants are written here. Expected blocks and stations are read from the
XML independently of the importer.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from test_import_opentcs import model, path, point, run, shared
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import InputError
from agvcoord.io.importers.opentcs import import_opentcs
from agvcoord.io.importers.tasks import DEFAULT_FLEET, plant_tasks
from agvcoord.model.document import Document
from agvcoord.model.roadmap import load_roadmap
from agvcoord.model.tasks import load_tasks

runner = CliRunner()


def plant(*parts: str, vehicles: str | None = None) -> str:
    """A square plant A-B-C-D (10 m sides) with a path back D->A, and ``parts`` after it."""
    corners = [point("A", 0, 0), point("B", 10000, 0), point("C", 10000, 10000)]
    corners.append(point("D", 0, 10000).replace("HALT_POSITION", "PARK_POSITION"))
    paths = [
        path("A", "B", length=10000, rev=500),
        path("B", "C", length=10000),
        path("C", "D", length=10000, locked=True),
        path("D", "A", length=10000),
    ]
    if vehicles is None:
        return model(*corners, *paths, *parts)
    return model(*corners, *paths, *parts, vehicles=vehicles)


def location(name: str, *links: str, locked: bool = False, kind: str = "LT") -> str:
    inner = "".join(f'<link point="{p}"/>' for p in links)
    return (
        f'<location name="{name}" positionX="0" positionY="0" positionZ="0" '
        f'locked="{str(locked).lower()}" type="{kind}">{inner}</location>'
    )


def block(name: str, *members: str) -> str:
    inner = "".join(f'<member name="{m}"/>' for m in members)
    return f'<block name="{name}" type="SINGLE_VEHICLE_ONLY">{inner}</block>'


# --- blocks -----------------------------------------------------------------------------------


def test_demo_blocks_hold_the_segments_of_their_paths() -> None:
    file = shared("Demo-01.xml")
    result = import_opentcs(file)
    root = ET.parse(file).getroot()
    expected = {
        b.get("name"): [m.get("name") for m in b.iter("member")] for b in root.iter("block")
    }
    # Every member of Demo-01's blocks is a one-way path: one segment each, named like it.
    assert {k: sorted(v) for k, v in result.blocks.items()} == {
        k: sorted(v) for k, v in expected.items()
    }
    segment_ids = [s["id"] for s in result.roadmap["segments"]]
    for ids in result.blocks.values():
        assert ids == [s for s in segment_ids if s in ids]  # roadmap order
    assert result.skipped == {}


def test_block_members_paths_points_and_what_is_not_imported(tmp_path: Path) -> None:
    result = run(
        tmp_path,
        plant(
            location("L", "A"),
            # A path driven both ways gives both segments.
            block("both-ways", "A --- B"),
            # Points give the segments between them: B->C, not A->B (A is not a member).
            block("points", "B", "C"),
            # A location, a locked path and a name of nothing: counted and warned about.
            block("mixed", "D --- A", "L", "C --- D", "nowhere"),
            # Nothing of the roadmap: dropped.
            block("empty", "L", "A"),
        ),
    )
    assert result.blocks == {
        "both-ways": ["A --- B", "A --- B~rev"],
        "points": ["B --- C"],
        "mixed": ["D --- A"],
    }
    assert result.skipped == {
        "paths locked": 1,
        "block members not in the roadmap": 4,
        "blocks holding no segment": 1,
    }
    mixed = next(w for w in result.warnings if w.startswith('block "mixed"'))
    assert "'L', a location" in mixed
    assert "'C --- D', a path left out of the roadmap" in mixed
    assert "'nowhere', not in the model" in mixed
    assert any(
        w == 'block "empty" holds no segment of the roadmap, so it is left out'
        for w in result.warnings
    )
    roadmap = load_roadmap(Document(result.roadmap, "<import>"))
    assert all(s in roadmap.segments for ids in result.blocks.values() for s in ids)


# --- stations, parking, vehicles ----------------------------------------------------------------


def test_demo_stations_parking_and_vehicles() -> None:
    file = shared("Demo-01.xml")
    result = import_opentcs(file)
    root = ET.parse(file).getroot()
    expected = [
        {"location": loc.get("name"), "node": link.get("point"), "type": loc.get("type")}
        for loc in root.iter("location")
        for link in loc.iter("link")
    ]
    assert result.stations == expected
    assert len(expected) == 15  # the fire door links to no point
    assert result.parking == [
        p.get("name") for p in root.iter("point") if p.get("type") == "PARK_POSITION"
    ]
    assert len(result.parking) == 5
    assert result.vehicles == [v.get("name") for v in root.iter("vehicle")]
    nodes = {n["id"] for n in result.roadmap["nodes"]}
    assert {s["node"] for s in result.stations} <= nodes and set(result.parking) <= nodes


def test_stations_leave_out_locked_locations_and_links_to_no_point(tmp_path: Path) -> None:
    result = run(
        tmp_path,
        plant(
            location("two", "B", "C", kind="Transfer"),
            location("shut", "A", locked=True),
            location("lost", "Z", "D"),
            location("none"),
        ),
    )
    assert result.stations == [
        {"location": "two", "node": "B", "type": "Transfer"},
        {"location": "two", "node": "C", "type": "Transfer"},
        {"location": "lost", "node": "D", "type": "LT"},
    ]
    assert result.skipped["locations locked"] == 1
    assert result.skipped["location links to no point"] == 1
    assert 'location "shut" is locked, so it is no station; unlock it to import it as one' in (
        result.warnings
    )
    assert result.parking == ["D"] and result.vehicles == ["V1"]


# --- the tasks document ---------------------------------------------------------------------------


def _starts(document: dict) -> list[str]:
    return [a["start"] for a in document["agvs"]]


def test_plant_tasks_start_parking_then_stations_then_other_nodes(tmp_path: Path) -> None:
    vehicles = "".join(
        f'<vehicle name="V{k}" maxVelocity="1000"><boundingBox length="800" width="600" '
        'height="500" referenceOffsetX="0" referenceOffsetY="0"/></vehicle>'
        for k in range(1, 5)
    )
    # C is a station twice (two locations), D a parking position and a station, B a station.
    result = run(
        tmp_path,
        plant(location("c1", "C"), location("d", "D"), location("c2", "C", "B"), vehicles=vehicles),
    )
    made = plant_tasks(result, "roadmap.yaml")
    doc = made.document
    assert doc["roadmap"] == "roadmap.yaml" and doc["tasks"] == []
    assert doc["stations"] == ["C", "D", "B"]
    assert [a["id"] for a in doc["agvs"]] == ["V1", "V2", "V3", "V4"]
    # The parking position first, then the stations in order, then the rest.
    assert _starts(doc) == ["D", "C", "B", "A"]
    assert made.warnings == []
    roadmap = load_roadmap(Document(result.roadmap, "<import>"))
    tasks = load_tasks(Document(doc, "<tasks>"), roadmap)
    assert tasks.stations == ("C", "D", "B") and len(set(tasks.agvs.values())) == 4


def test_plant_tasks_parking_that_is_no_station_comes_first(tmp_path: Path) -> None:
    result = run(tmp_path, plant(location("d", "D")))
    result.parking = ["D", "B"]  # B: a parking position no location links to
    assert _starts(plant_tasks(result, "r.yaml").document) == ["B"]


def test_plant_tasks_without_vehicles_gets_the_default_fleet_and_says_so(tmp_path: Path) -> None:
    # No vehicle to take the diameter from: it is given.
    result = run(tmp_path, plant(location("b", "B"), location("c", "C"), vehicles=""), diameter=1.0)
    assert result.vehicles == []
    made = plant_tasks(result, "r.yaml")
    assert [a["id"] for a in made.document["agvs"]] == [
        f"AGV-{k}" for k in range(1, DEFAULT_FLEET + 1)
    ]
    assert len(set(_starts(made.document))) == DEFAULT_FLEET
    assert any("the plant has no vehicle" in w for w in made.warnings)


def test_plant_tasks_keep_starts_a_diameter_apart(tmp_path: Path) -> None:
    extra = [point(f"P{k}", 10000 + 400 * k, 5000) for k in range(1, 6)]
    result = run(tmp_path, plant(*extra))
    delta = result.roadmap["vehicle"]["diameter"]
    # The P points are 0.4 m apart, P1 and P3 1.2 m: with A to D, six starts at most.
    assert delta == pytest.approx(1.0)
    result.vehicles = ["a", "b", "c", "d", "e", "f"]
    doc = plant_tasks(result, "r.yaml").document
    where = {n["id"]: complex(n["x"], n["y"]) for n in result.roadmap["nodes"]}
    starts = _starts(doc)
    assert len(starts) == 6
    assert min(abs(where[p] - where[q]) for p in starts for q in starts if p != q) >= delta
    result.vehicles = [f"v{k}" for k in range(9)]
    with pytest.raises(InputError, match="9 AGVs need as many start nodes"):
        plant_tasks(result, "r.yaml")


def test_plant_tasks_with_fewer_than_two_stations_warn(tmp_path: Path) -> None:
    made = plant_tasks(run(tmp_path, plant(location("b", "B"))), "r.yaml")
    assert made.document["stations"] == ["B"]
    assert any("simulate --random-tasks needs two" in w for w in made.warnings)


# --- the command ----------------------------------------------------------------------------------


def test_import_demo_with_tasks_then_simulate(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = shared("Demo-01.xml")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plan").mkdir()
    imported = runner.invoke(
        app, ["import", "opentcs", str(source), "-o", "demo01.yaml", "--tasks", "plan/tasks.yaml"]
    )
    assert imported.exit_code == 0, imported.stderr
    summary = json.loads(imported.stdout)
    assert summary["tasks"] == "plan/tasks.yaml"
    assert summary["stations"] == 15 and summary["blocks"] == 2
    assert "wrote plan/tasks.yaml: 15 stations, 4 AGVs" in imported.stderr
    doc = yaml.safe_load((tmp_path / "plan" / "tasks.yaml").read_text())
    assert doc["roadmap"] == "../demo01.yaml"
    roadmap = load_roadmap(Document(yaml.safe_load(Path("demo01.yaml").read_text()), "r"))
    tasks = load_tasks(Document(doc, "plan/tasks.yaml"), roadmap)
    assert len(tasks.agvs) == 4 and len(tasks.stations) == 15

    ran = runner.invoke(
        app,
        ["simulate", "demo01.yaml", "plan/tasks.yaml", "--random-tasks", "6", "--seed", "1", "-q"],
    )
    assert ran.exit_code == 0, ran.stderr
    result = json.loads(ran.stdout)
    assert result["finished"] is True and result["tasks_done"] == result["tasks_total"] == 6
    assert result["min_separation"] >= roadmap.delta - 1e-9


def test_import_json_tasks_file(tmp_path: Path) -> None:
    source = tmp_path / "plant.xml"
    source.write_text(plant(location("b", "B"), location("c", "C")))
    tasks = tmp_path / "tasks.json"
    ran = runner.invoke(
        app,
        ["import", "opentcs", str(source), "-o", str(tmp_path / "r.yaml"), "--tasks", str(tasks)],
    )
    assert ran.exit_code == 0, ran.stderr
    doc = json.loads(tasks.read_text())
    assert doc["roadmap"] == "r.yaml" and doc["stations"] == ["B", "C"]
    assert _starts(doc)[0] == "D"  # the parking position


@pytest.mark.parametrize(
    ("tasks", "message"),
    [
        ("plant.xml", "the tasks (--tasks) is the same file as the layout"),
        ("r.yaml", "the tasks (--tasks) is the same file as the roadmap (--output)"),
    ],
)
def test_import_tasks_never_overwrites_the_source_or_the_roadmap(
    tmp_path: Path, tasks: str, message: str
) -> None:
    source = tmp_path / "plant.xml"
    text = plant(location("b", "B"))
    source.write_text(text)
    ran = runner.invoke(
        app,
        [
            "import",
            "opentcs",
            str(source),
            "-o",
            str(tmp_path / "r.yaml"),
            "--tasks",
            str(tmp_path / tasks),
        ],
    )
    assert ran.exit_code == 1 and message in ran.stderr
    assert source.read_text() == text
    assert ran.stdout == ""


def test_import_tasks_refused_for_movingai(tmp_path: Path) -> None:
    source = tmp_path / "ring.map"
    source.write_text("type octile\nheight 3\nwidth 3\nmap\n...\n.@.\n...\n")
    out, tasks = tmp_path / "r.yaml", tmp_path / "t.yaml"
    ran = runner.invoke(
        app, ["import", "movingai", str(source), "-o", str(out), "--tasks", str(tasks)]
    )
    assert ran.exit_code == 1
    lines = ran.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --tasks is for openTCS plants")
    assert not out.exists() and not tasks.exists() and ran.stdout == ""
