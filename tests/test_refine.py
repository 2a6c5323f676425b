"""Splitting segments at area borders: pieces, cut nodes, sectors that follow junctions."""

from __future__ import annotations

import itertools
import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from conftest import DEMO01, ROOT, SHARED_DATA
from test_parts import make_roadmap, two_junctions
from typer.testing import CliRunner

from agvcoord import cli
from agvcoord.errors import RoadmapError
from agvcoord.geometry.precompute import precompute
from agvcoord.geometry.refine import refine
from agvcoord.geometry.sectors import lane_labels
from agvcoord.io.disk import read_document
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.io.layout import import_layout, write_roadmap
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, load_roadmap
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.verification import verify_result

runner = CliRunner()


def document_of(roadmap: Roadmap) -> dict[str, Any]:
    return {
        "vehicle": {"diameter": roadmap.delta, "v_min": roadmap.v_min, "v_max": roadmap.v_max},
        "nodes": [{"id": k, "x": x, "y": y} for k, (x, y) in roadmap.nodes.items()],
        "segments": [{"id": s.id, "from": s.start, "to": s.end} for s in roadmap.segments.values()],
    }


def refined_two_junctions() -> tuple[Roadmap, Roadmap, dict[str, list[str]]]:
    plain = two_junctions()
    result = refine(document_of(plain), plain)
    return plain, load_roadmap(Document(result.document, "<refined>")), result.pieces


def test_the_long_lane_is_cut_past_each_part_and_half_way_between_the_areas() -> None:
    _, refined, pieces = refined_two_junctions()
    # The branches are cut half a delta before their part too: their approach is free.
    assert set(pieces) == {"ab", "ba", "ca", "db", "ea", "bf"}
    assert [refined.segments[p].part_of[1:] for p in pieces["ca"]] == [(0, 2.5), (2.5, 4)]  # type: ignore[index]
    # Parts [0, 1] and [9, 10] of the 10 m lane, delta 1: cuts half a delta past each part
    # and one half-way between the two areas.
    cuts = [refined.segments[p].part_of[2] for p in pieces["ab"][:-1]]  # type: ignore[index]
    assert cuts == [1.5, 5.0, 8.5]
    # The pieces chain from a to b and cover the segment exactly.
    chain = [refined.segments[p] for p in pieces["ab"]]
    assert chain[0].start == "a" and chain[-1].end == "b"
    assert all(x.end == y.start for x, y in itertools.pairwise(chain))
    assert sum(p.length for p in chain) == pytest.approx(10.0)
    # The other direction is cut at the same points, through the same nodes: one lane.
    back = [refined.segments[p] for p in pieces["ba"]]
    assert [p.start for p in back] == [p.end for p in reversed(chain)]
    labels = dict(zip(refined.segments, lane_labels(refined), strict=True))
    assert {labels[p] for p in pieces["ab"][1:-1] + pieces["ba"][1:-1]} == {labels["ab#2"]}


def test_split_junctions_are_two_areas_and_two_sectors() -> None:
    plain, refined, _ = refined_two_junctions()
    before, after = precompute(plain), precompute(refined)
    assert (len(before.areas), len(before.sectors), before.joined()) == (1, 1, 2)
    assert (len(after.areas), len(after.sectors), after.joined()) == (2, 2, 0)
    # Each sector holds one junction, its two branches and half of the lane between them.
    lengths = sorted(row["length"] for row in after.sector_table(refined))
    assert lengths == pytest.approx([18.0, 18.0])


def test_refining_a_refined_roadmap_changes_nothing() -> None:
    _, refined, _ = refined_two_junctions()
    doc = {
        **document_of(refined),
        "segments": [
            {
                "id": s.id,
                "from": s.start,
                "to": s.end,
                "part_of": {"segment": s.part_of[0], "from": s.part_of[1], "to": s.part_of[2]},
            }
            if s.part_of
            else {"id": s.id, "from": s.start, "to": s.end}
            for s in refined.segments.values()
        ],
    }
    again = refine(doc, load_roadmap(Document(doc, "<refined>")))
    assert again.pieces == {} and again.document == doc


def test_a_snapshot_may_name_a_split_segment_and_reads_as_its_pieces(tmp_path: Path) -> None:
    plain, _, pieces = refined_two_junctions()
    result = refine(document_of(plain), plain)
    write_roadmap(result.document, tmp_path / "roadmap.yaml")
    snapshot = {
        "roadmap": "roadmap.yaml",
        "vehicles": [
            {"id": "one", "path": ["ea", "ab", "bf"], "offset": 1.0},
            {"id": "two", "path": ["ab", "bf"], "offset": 6.0},
            {"id": "three", "path": ["db", "bf"], "offset": 0.0},
        ],
    }
    (tmp_path / "snap.json").write_text(json.dumps(snapshot))
    job = read_job(tmp_path / "snap.json")
    one, two, _ = job.snapshot.vehicles
    assert one.path == (*pieces["ea"], *pieces["ab"], *pieces["bf"]) and one.offset == 1.0
    # 6 m along ab is 1 m along its third piece, which runs from 5.0 to 8.5.
    assert two.path == (*pieces["ab"][2:], *pieces["bf"]) and two.offset == pytest.approx(1.0)
    solved = solve_snapshot(job.snapshot, job.pre.css)
    assert solved.status == "optimal"
    assert verify_result(job.snapshot, solved).passed
    assert [s.id for s in solved.vehicles[1].segments] == [*pieces["ab"][2:], *pieces["bf"]]


def test_pieces_that_do_not_fit_their_segment_are_refused() -> None:
    _, refined, _ = refined_two_junctions()
    doc = {
        **document_of(refined),
        "segments": [
            {"id": s.id, "from": s.start, "to": s.end}
            | (
                {"part_of": {"segment": s.part_of[0], "from": s.part_of[1], "to": s.part_of[2]}}
                if s.part_of
                else {}
            )
            for s in refined.segments.values()
        ],
    }
    gap = json.loads(json.dumps(doc))
    gap["segments"][1]["part_of"]["from"] += 0.25
    with pytest.raises(RoadmapError, match=r"piece 'ab#2' of 'ab' starts at 1.75 m"):
        load_roadmap(Document(gap, "<gap>"))
    named = json.loads(json.dumps(doc))
    named["segments"].append({"id": "ab", "from": "a", "to": "b"})
    with pytest.raises(RoadmapError, match=r"is a piece of 'ab', which is a segment itself"):
        load_roadmap(Document(named, "<named>"))


def test_refine_command_writes_the_pieces_and_reports(tmp_path: Path) -> None:
    plain = two_junctions()
    write_roadmap(document_of(plain), tmp_path / "plain.yaml")
    result = runner.invoke(
        cli.app, ["refine", str(tmp_path / "plain.yaml"), "-o", str(tmp_path / "fine.yaml")]
    )
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert (summary["split"], summary["pieces"], summary["nodes_added"]) == (6, 16, 7)
    assert "split 6 of 6 segments into 16 pieces" in result.stderr
    fine = read_roadmap(tmp_path / "fine.yaml")
    assert fine.pieces["ab"] == ("ab#1", "ab#2", "ab#3", "ab#4")
    # precompute of the unsplit roadmap says what refine would do.
    shown = runner.invoke(cli.app, ["precompute", str(tmp_path / "plain.yaml")])
    assert shown.exit_code == 0
    assert "2 segment(s) hold parts of two intersection areas" in shown.stderr
    assert json.loads(shown.stdout)["joined_segments"] == 2


def test_reach_bounds_a_sector_to_its_lanes_near_the_area() -> None:
    # A lane of twenty 1 m segments between two T-junctions, delta 0.5.
    nodes = {f"x{k}": (float(k), 0.0) for k in range(21)}
    nodes |= {"u": (0.0, 3.0), "w": (0.0, -3.0), "v": (20.0, 3.0), "z": (20.0, -3.0)}
    segments = [{"id": f"s{k}", "from": f"x{k}", "to": f"x{k + 1}"} for k in range(20)]
    segments += [{"id": "up", "from": "x0", "to": "u"}, {"id": "down", "from": "x0", "to": "w"}]
    segments += [{"id": "in", "from": "v", "to": "x20"}, {"id": "out", "from": "x20", "to": "z"}]
    roadmap = make_roadmap(nodes, segments, 0.5)
    assert [row["area"] for row in precompute(roadmap).sector_table(roadmap)] == [1, 2]
    rows = precompute(roadmap, reach=3.0).sector_table(roadmap)
    assert [row["area"] for row in rows] == [1, 2, None]
    # Each junction's sector reaches 3 m (and the segment that starts there) along the lane.
    assert rows[0]["length"] == pytest.approx(rows[1]["length"])
    free = sorted(int(sid[1:]) for sid in rows[2]["segments"])
    assert free == list(range(free[0], free[-1] + 1)) and 16 > len(free) > 8


# --- real plants ------------------------------------------------------------------------

DEMO = DEMO01
CASES = ROOT.parent / "shared" / "cases"


def demo() -> Path:
    if not DEMO.is_file():
        pytest.skip(f"{DEMO} is not here (the shared data folder is absent)")
    return DEMO


def test_demo_plant_gets_a_sector_per_junction_cluster_none_over_a_quarter() -> None:
    plain = import_layout("opentcs", demo(), split=False)
    split = import_layout("opentcs", demo())
    unsplit_roadmap = load_roadmap(Document(plain.roadmap, "<plain>"))
    roadmap = load_roadmap(Document(split.roadmap, "<split>"))
    before, after = precompute(unsplit_roadmap), precompute(roadmap)
    assert before.parts is not None and after.parts is not None
    # Every area of the plant's colliding parts is an area, and a sector, of its own.
    assert after.joined() == 0
    assert len(after.areas) == before.parts.count == len(after.sectors)
    assert len(after.areas) > len(before.areas)
    total = sum(s.length for s in roadmap.segments.values())
    assert max(row["length"] for row in after.sector_table(roadmap)) <= total / 4
    # The split keeps the plant's path ids traceable and its length.
    assert set(split.pieces) <= {s["id"] for s in plain.roadmap["segments"]}
    assert total == pytest.approx(sum(s.length for s in unsplit_roadmap.segments.values()))


def test_the_shared_demo_case_solves_on_the_split_plant(tmp_path: Path) -> None:
    case = CASES / "demo01-crossover.json"
    if not case.is_file():
        demo()
        pytest.skip(f"{case} is not here")
    result = import_layout("opentcs", demo())
    write_roadmap(result.roadmap, tmp_path / "demo01.yaml")
    shutil.copy(case, tmp_path / "case.json")
    job = read_job(tmp_path / "case.json")
    solved = solve_snapshot(job.snapshot, job.pre.css)
    assert solved.status == "optimal"
    assert verify_result(job.snapshot, solved).passed
    # Every AGV at top speed is safe here (the case's own full-speed result): the answer.
    full_speed = json.loads((CASES / "demo01-crossover.full-speed.result.json").read_text())
    assert solved.agv_time == pytest.approx(full_speed["agv_time"], rel=1e-4)


def test_import_reports_the_split_and_no_split_keeps_the_paths(tmp_path: Path) -> None:
    demo()
    split = runner.invoke(cli.app, ["import", "opentcs", str(DEMO), "-o", str(tmp_path / "a.yaml")])
    assert split.exit_code == 0, split.stderr
    assert "pieces at intersection-area borders" in split.stderr
    assert json.loads(split.stdout)["split"] > 0
    whole = runner.invoke(
        cli.app, ["import", "opentcs", str(DEMO), "-o", str(tmp_path / "b.yaml"), "--no-split"]
    )
    assert whole.exit_code == 0
    assert json.loads(whole.stdout)["split"] == 0
    assert len(read_document(tmp_path / "b.yaml").data["segments"]) == 75


def test_one_cell_aisles_keep_one_sector_per_crossing() -> None:
    grid = SHARED_DATA / "movingai" / "warehouse-10-20-10-2-1.map"
    if not grid.is_file():
        pytest.skip(f"{grid} is not here")
    result = import_layout("movingai", grid)
    assert result.pieces == {}
    pre = precompute(load_roadmap(Document(result.roadmap, "<grid>")))
    assert (len(pre.areas), len(pre.sectors)) == (191, 191)


def simulated(tmp_path: Path, roadmap: Path, tasks: Path, *options: str) -> dict[str, Any]:
    """Simulate with a trace, check the trace with verify-trace, return the summary."""
    trace = tmp_path / "trace.jsonl"
    command = ["simulate", str(roadmap), str(tasks), "--trace", str(trace), "-o", "-", "-q"]
    run = runner.invoke(cli.app, [*command, *options])
    assert run.exit_code == 0, run.stderr
    checked = runner.invoke(cli.app, ["verify-trace", str(roadmap), str(trace)])
    assert checked.exit_code == 0, checked.stderr
    return json.loads(run.stdout)


# --- Algorithm 1 across a border inside a layout segment ---------------------------------


@pytest.mark.parametrize("strategy", ["optimized", "negotiated"])
def test_a_simulation_hands_agvs_across_a_border_that_cuts_a_segment(
    tmp_path: Path, strategy: str
) -> None:
    plain = two_junctions()
    write_roadmap(refine(document_of(plain), plain).document, tmp_path / "roadmap.yaml")
    # Three AGVs merge at junction a, drive the split lane a-b and merge again at b.
    tasks = {
        "roadmap": "roadmap.yaml",
        "agvs": [
            {"id": "one", "start": "c"},
            {"id": "two", "start": "e"},
            {"id": "three", "start": "d"},
        ],
        "tasks": [
            {"id": "t1", "pick": "b", "drop": "f"},
            {"id": "t2", "pick": "b", "drop": "f", "release": 0.5},
            {"id": "t3", "pick": "b", "drop": "f", "release": 1.0},
        ],
    }
    (tmp_path / "tasks.json").write_text(json.dumps(tasks))
    summary = simulated(
        tmp_path, tmp_path / "roadmap.yaml", tmp_path / "tasks.json", "--strategy", strategy
    )
    assert summary["finished"] and summary["tasks_done"] == 3
    assert summary["min_separation"] >= plain.delta * (1 - 1e-6)
    if strategy == "optimized":
        # Each junction's sector planned its own AGVs: the lane's border between ab#2 and
        # ab#3 handed them from the first sector's queue to the second's.
        roadmap = read_roadmap(tmp_path / "roadmap.yaml")
        sector_of = precompute(roadmap).sector_of()
        assert sector_of["ab#2"] != sector_of["ab#3"]
        assert set(summary["plans"]["by_sector"]) == {sector_of["ab#2"], sector_of["ab#3"]}


def test_stream_serves_snapshots_of_one_sector_of_a_split_roadmap(tmp_path: Path) -> None:
    plain = two_junctions()
    refined = refine(document_of(plain), plain)
    write_roadmap(refined.document, tmp_path / "roadmap.yaml")
    assert (
        runner.invoke(cli.app, ["precompute", str(tmp_path / "roadmap.yaml"), "-q"]).exit_code == 0
    )
    pre = precompute(read_roadmap(tmp_path / "roadmap.yaml"))
    first = pre.sector_of()["ab#1"]
    # Two AGVs merging at junction a, each up to the border half-way along the lane; the
    # second names the split segment by its layout id.
    lines = [
        {
            "sector": first,
            "vehicles": [
                {"id": "one", "path": [*refined.pieces["ca"], "ab#1", "ab#2"], "offset": 0.5},
                {"id": "two", "path": ["ea"], "offset": 1.0},
            ],
        },
        {"sector": first, "vehicles": [{"id": "one", "path": ["ab"], "offset": 0.0}]},
    ]
    text = "".join(json.dumps(line) + "\n" for line in lines)
    result = runner.invoke(
        cli.app, ["stream", "--cache", str(tmp_path / "roadmap.agvcache.json")], input=text
    )
    assert result.exit_code == 0, result.stderr
    out = [json.loads(line) for line in result.stdout.splitlines()]
    assert [d["status"] for d in out] == ["optimal", "optimal"]
    assert [s["id"] for s in out[1]["vehicles"][0]["segments"]] == list(refined.pieces["ab"])


# --- openTCS blocks as sectors ---------------------------------------------------------------


def crossing_plant() -> str:
    """Two paths crossing at right angles in the middle (20 m each), and one path far away."""
    from test_import_opentcs import model, path, point

    points = [point("W", 0, 10000), point("E", 20000, 10000), point("S", 10000, 0)]
    points += [point("N", 10000, 20000), point("F", 40000, 0), point("G", 40000, 20000)]
    paths = [path("W", "E", length=20000), path("S", "N", length=20000)]
    paths.append(path("F", "G", length=20000))
    block = (
        '<block name="Crossing" type="SINGLE_VEHICLE_ONLY">'
        '<member name="W --- E"/><member name="S --- N"/></block>'
    )
    return model(*points, *paths, block)


def test_blocks_that_hold_whole_areas_become_the_plant_s_sectors(tmp_path: Path) -> None:
    (tmp_path / "plant.xml").write_text(crossing_plant(), encoding="utf-8")
    out = tmp_path / "plant.yaml"
    result = runner.invoke(
        cli.app,
        [
            "import",
            "opentcs",
            str(tmp_path / "plant.xml"),
            "-o",
            str(out),
            "-q",
            "--sectors-from-blocks",
        ],
    )
    assert result.exit_code == 0, result.stderr
    sectors = {s["id"]: s["segments"] for s in read_document(out).data["sectors"]}
    # The block holds every piece of its two paths; the far path is a sector of its own.
    assert sorted(sectors) == ["Crossing", "S1"]
    assert sorted(sectors["Crossing"]) == sorted(
        [p for p in read_roadmap(out).segments if p.startswith(("W --- E", "S --- N"))]
    )
    assert sectors["S1"] == ["F --- G"]
    shown = runner.invoke(cli.app, ["precompute", str(out), "-q"])
    assert shown.exit_code == 0, shown.stderr
    summary = json.loads(shown.stdout)
    assert summary["sectors_source"] == "given" and summary["sector_count"] == 2


def test_blocks_that_cut_an_area_are_refused_with_what_they_cut(tmp_path: Path) -> None:
    demo()
    result = runner.invoke(
        cli.app,
        ["import", "opentcs", str(DEMO), "-o", str(tmp_path / "d.yaml"), "--sectors-from-blocks"],
    )
    assert result.exit_code == 1
    assert "is cut by the border between sectors 'Block-0004'" in result.stderr
    assert "import without --sectors-from-blocks" in result.stderr
    assert not (tmp_path / "d.yaml").exists()
    grid = runner.invoke(
        cli.app,
        [
            "import",
            "movingai",
            str(tmp_path / "x.map"),
            "-o",
            str(tmp_path / "g.yaml"),
            "--sectors-from-blocks",
        ],
    )
    assert grid.exit_code == 1 and "for openTCS plants" in grid.stderr


@pytest.mark.parametrize("strategy", ["optimized", "negotiated"])
def test_demo_plant_simulates_with_its_locations_as_stations(tmp_path: Path, strategy: str) -> None:
    demo()
    imported = runner.invoke(
        cli.app,
        [
            "import",
            "opentcs",
            str(DEMO),
            "-o",
            str(tmp_path / "demo01.yaml"),
            "--tasks",
            str(tmp_path / "tasks.yaml"),
            "-q",
        ],
    )
    assert imported.exit_code == 0, imported.stderr
    summary = simulated(
        tmp_path,
        tmp_path / "demo01.yaml",
        tmp_path / "tasks.yaml",
        *("--random-tasks", "8", "--seed", "3", "--strategy", strategy),
    )
    assert summary["finished"] and summary["tasks_done"] == 8
    if strategy == "optimized":
        # Each re-solve is one junction's sector with the AGVs in it, never the whole fleet
        # at once on a plant-wide sector: several sectors planned, each plan small.
        plans = summary["plans"]
        assert plans["sectors"] >= 4
        assert plans["mean_agvs"] < 2.5
        assert summary["resolves"] == sum(plans["by_sector"].values())


def test_a_piece_cut_again_keeps_its_layout_segment_and_sectors_may_name_it() -> None:
    plain = two_junctions()
    doc = refine(document_of(plain), plain).document
    # Join the first two pieces of each direction back by hand: 0 to 5 m, which needs its cut
    # past the junction's part again.
    rows = {seg["id"]: seg for seg in doc["segments"]}
    for first, second in (("ab#1", "ab#2"), ("ba#3", "ba#4")):
        rows[first]["to"] = rows[second]["to"]
        rows[first]["part_of"]["to"] = rows[second]["part_of"]["to"]
    doc["segments"] = [seg for seg in doc["segments"] if seg["id"] not in ("ab#2", "ba#4")]
    again = refine(doc, load_roadmap(Document(doc, "<joined>")))
    assert again.pieces == {"ab#1": ["ab#1#1", "ab#1#2"], "ba#3": ["ba#3#1", "ba#3#2"]}
    fine = load_roadmap(Document(again.document, "<again>"))
    assert fine.pieces["ab"] == ("ab#1#1", "ab#1#2", "ab#3", "ab#4")
    assert [fine.segments[p].part_of[1:] for p in fine.pieces["ab"][:2]] == [(0, 1.5), (1.5, 5)]
    # Given sectors may name the layout's segment; they hold its pieces.
    named = {**again.document, "sectors": [{"id": "all", "segments": ["ab", "ba"]}]}
    named["sectors"][0]["segments"] += [
        s["id"] for s in again.document["segments"] if not s["id"].startswith(("ab#", "ba#"))
    ]
    sectors = load_roadmap(Document(named, "<named>")).sectors
    assert sectors is not None and set(fine.pieces["ab"]) <= set(sectors[0].segments)
