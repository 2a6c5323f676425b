"""Importing MovingAI grid maps: the benchmark's warehouse maps and small maps made here.

The real maps are read from the shared data folder (never copied into the project); their
tests skip where it is absent. Segment counts are checked against a count of 4-adjacent free
pairs made here with numpy, independently of the importer.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import InputError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.importers.movingai import import_movingai, parse_movingai
from agvcoord.model.document import Document
from agvcoord.model.roadmap import load_roadmap

MOVINGAI = Path(__file__).resolve().parents[2] / "shared" / "data" / "movingai"

#: height, width and free cells: the first two maps as SOURCES.md gives them, the third measured.
REAL_MAPS = {
    "warehouse-10-20-10-2-1": (63, 161, 5_699),
    "warehouse-20-40-10-2-1": (123, 321, 22_599),
    "warehouse-20-40-10-2-2": (164, 340, 38_756),
}

#: 3x3 with an obstacle in the middle: a ring of 8 free cells.
RING = "type octile\nheight 3\nwidth 3\nmap\n...\n.@.\n...\n"


def write(tmp_path: Path, text: str | bytes, name: str = "grid.map") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def real_map(stem: str) -> Path:
    path = MOVINGAI / f"{stem}.map"
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared data folder is not on this machine)")
    return path


def free_grid(path: Path) -> np.ndarray:
    """The free cells of a map file, read here without the importer."""
    lines = path.read_text().splitlines()
    assert lines[0] == "type octile" and lines[3] == "map"
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    grid = np.array([list(row) for row in lines[4 : 4 + height]])
    assert grid.shape == (height, width)
    return np.isin(grid, [".", "G", "S"])


def adjacent_pairs(free: np.ndarray) -> int:
    return int((free[:, 1:] & free[:, :-1]).sum() + (free[1:, :] & free[:-1, :]).sum())


def load(result) -> object:
    return load_roadmap(Document(result.roadmap, "<import>"))


def problems(excinfo: pytest.ExceptionInfo[InputError]) -> list[tuple[str, str]]:
    return [(p.location, p.message) for p in excinfo.value.problems]


# --- the benchmark's maps ----------------------------------------------------------------


@pytest.mark.parametrize("stem", sorted(REAL_MAPS))
def test_real_map_counts(stem):
    path = real_map(stem)
    height, width, n_free = REAL_MAPS[stem]
    free = free_grid(path)
    assert free.shape == (height, width)
    assert int(free.sum()) == n_free

    # Its time is measured by benchmarks/precompute.py, not asserted here (shared machines).
    result = import_movingai(path, aisle_width=1)  # every link; the default: test_aisles
    assert result.read == {
        "rows": height,
        "columns": width,
        "free cells": n_free,
        "obstacle cells": height * width - n_free,
    }
    assert result.skipped == {}  # no free cell of these maps is walled in
    assert result.warnings == []
    assert result.roadmap["name"] == stem
    assert result.roadmap["vehicle"] == {"diameter": 0.8, "v_min": 0.2, "v_max": 1.5}
    assert len(result.roadmap["nodes"]) == n_free
    assert len(result.roadmap["segments"]) == 2 * adjacent_pairs(free)


def test_smallest_real_map_loads_and_precomputes():
    result = import_movingai(real_map("warehouse-10-20-10-2-1"))
    roadmap = load(result)
    assert len(roadmap.segments) == 17_556
    lengths = np.array([seg.length for seg in roadmap.segments.values()])
    np.testing.assert_allclose(lengths, 1.0, atol=1e-9)

    pre = precompute(roadmap)
    assert len(pre.segment_ids) == 17_556
    # Every segment is in exactly one sector.
    in_sectors = [sid for sec in pre.sectors for sid in sec.segments]
    assert sorted(in_sectors) == sorted(roadmap.segments)
    # A disc of 0.8 m on one lane stays clear of the parallel lane one cell away.
    css = pre.css
    for sid, others in css.items():
        a, b = sid.split(">")
        for other in others:
            c, d = other.split(">")
            assert {a, b} & {c, d}, f"{sid} and {other} share no node yet collide"


# --- small maps made here ----------------------------------------------------------------


def test_ring_node_by_node_and_segment_by_segment(tmp_path):
    result = import_movingai(write(tmp_path, RING, "ring.map"))
    assert result.roadmap["name"] == "ring"
    assert result.read == {"rows": 3, "columns": 3, "free cells": 8, "obstacle cells": 1}
    assert result.skipped == {}
    # Centres, first row at the top: row 0 has y = 2.5, row 2 has y = 0.5.
    assert result.roadmap["nodes"] == [
        {"id": "r0c0", "x": 0.5, "y": 2.5},
        {"id": "r0c1", "x": 1.5, "y": 2.5},
        {"id": "r0c2", "x": 2.5, "y": 2.5},
        {"id": "r1c0", "x": 0.5, "y": 1.5},
        {"id": "r1c2", "x": 2.5, "y": 1.5},
        {"id": "r2c0", "x": 0.5, "y": 0.5},
        {"id": "r2c1", "x": 1.5, "y": 0.5},
        {"id": "r2c2", "x": 2.5, "y": 0.5},
    ]
    pairs = [
        ("r0c0", "r0c1"),
        ("r0c0", "r1c0"),
        ("r0c1", "r0c2"),
        ("r0c2", "r1c2"),
        ("r1c0", "r2c0"),
        ("r1c2", "r2c2"),
        ("r2c0", "r2c1"),
        ("r2c1", "r2c2"),
    ]
    expected = []
    for a, b in pairs:
        expected.append({"id": f"{a}>{b}", "from": a, "to": b})
        expected.append({"id": f"{b}>{a}", "from": b, "to": a})
    assert result.roadmap["segments"] == expected
    roadmap = load(result)
    assert roadmap.delta == 0.8
    assert all(seg.length == pytest.approx(1.0) for seg in roadmap.segments.values())


def test_cell_scales_positions_and_diameter(tmp_path):
    result = import_movingai(write(tmp_path, RING), cell=2.0)
    nodes = {n["id"]: (n["x"], n["y"]) for n in result.roadmap["nodes"]}
    assert nodes["r0c0"] == (1.0, 5.0)
    assert nodes["r2c2"] == (5.0, 1.0)
    assert result.roadmap["vehicle"]["diameter"] == pytest.approx(1.6)
    roadmap = load(result)
    assert all(seg.length == pytest.approx(2.0) for seg in roadmap.segments.values())


def test_fractional_cell_gives_round_coordinates(tmp_path):
    result = import_movingai(write(tmp_path, RING), cell=0.1)
    xs = sorted({n["x"] for n in result.roadmap["nodes"]})
    assert xs == [0.05, 0.15, 0.25]


def test_cli_import_with_cell(tmp_path):
    source = write(tmp_path, RING)
    out = tmp_path / "ring.yaml"
    run = CliRunner().invoke(
        app, ["import", "movingai", str(source), "--cell", "2", "-o", str(out)]
    )
    assert run.exit_code == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["nodes"] == 8 and summary["segments"] == 16
    written = yaml.safe_load(out.read_text())
    assert {"id": "r2c2", "x": 5.0, "y": 1.0} in written["nodes"]
    assert load_roadmap(Document(written, str(out))).delta == pytest.approx(1.6)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_import_refuses_a_roadmap_too_large_to_read_back(tmp_path, monkeypatch, suffix):
    """What import writes, precompute must be able to read: over the limit, nothing is written."""
    import agvcoord.io.disk

    source = write(tmp_path, RING)
    out = tmp_path / f"ring{suffix}"
    runner = CliRunner()
    assert runner.invoke(app, ["import", "movingai", str(source), "-o", str(out)]).exit_code == 0
    size = out.stat().st_size
    out.unlink()
    monkeypatch.setattr(agvcoord.io.disk, "MAX_DOCUMENT_BYTES", size - 1)
    run = runner.invoke(app, ["import", "movingai", str(source), "-o", str(out)])
    assert run.exit_code == 1
    assert f"the roadmap would be {size:,} bytes (16 segments)" in run.stderr
    assert "nothing was written" in run.stderr
    assert not out.exists() and run.stdout == ""
    monkeypatch.setattr(agvcoord.io.disk, "MAX_DOCUMENT_BYTES", size)
    assert runner.invoke(app, ["import", "movingai", str(source), "-o", str(out)]).exit_code == 0
    assert runner.invoke(app, ["precompute", str(out), "-q"]).exit_code == 0


def test_isolated_cells_are_skipped_and_counted(tmp_path):
    text = "type octile\nheight 3\nwidth 4\nmap\n..@.\n@@@@\n.@G.\n"
    result = import_movingai(write(tmp_path, text))
    assert [n["id"] for n in result.roadmap["nodes"]] == ["r0c0", "r0c1", "r2c2", "r2c3"]
    assert result.skipped == {"isolated free cells": 2}
    assert result.read["free cells"] == 6
    assert [s["id"] for s in result.roadmap["segments"]] == [
        "r0c0>r0c1",
        "r0c1>r0c0",
        "r2c2>r2c3",
        "r2c3>r2c2",
    ]


def test_every_passable_and_obstacle_character(tmp_path):
    text = "type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n"
    result = import_movingai(write(tmp_path, text))
    assert result.read["free cells"] == 4
    assert [n["id"] for n in result.roadmap["nodes"]] == ["r0c0", "r0c1", "r0c2"]
    assert result.skipped == {"isolated free cells": 1}


def test_windows_line_ends_and_trailing_blanks(tmp_path):
    path = write(tmp_path, RING.replace("\n", " \r\n").encode() + b"\r\n\r\n")
    plain = write(tmp_path, RING, "plain.map")
    assert import_movingai(path).roadmap["nodes"] == import_movingai(plain).roadmap["nodes"]
    assert import_movingai(path).roadmap["segments"] == import_movingai(plain).roadmap["segments"]


def test_options(tmp_path):
    path = write(tmp_path, RING)
    result = import_movingai(path, diameter=0.5, v_min=0.1, v_max=2.0)
    assert result.roadmap["vehicle"] == {"diameter": 0.5, "v_min": 0.1, "v_max": 2.0}
    assert result.warnings == []
    with pytest.raises(InputError) as excinfo:
        import_movingai(path, v_min=1.5)
    assert problems(excinfo) == [
        (
            "",
            "v_min 1.5 m/s (option v_min) must be below v_max 1.5 m/s (the default); "
            "give a lower v_min or a higher v_max",
        )
    ]
    with pytest.raises(
        InputError, match=r"v_min 0\.2 m/s \(the default\) must be below v_max 0\.1 m/s \(option"
    ):
        import_movingai(path, v_max=0.1)
    with pytest.raises(InputError) as excinfo:
        import_movingai(path, cell=0.0)
    assert len(excinfo.value.problems) == 1
    assert "option cell must be a positive finite number [m], not 0.0" in str(excinfo.value)
    with pytest.raises(InputError, match="option diameter must be a positive finite number"):
        import_movingai(path, diameter=float("nan"))


def test_wide_vehicle_warns_and_neighbouring_lanes_collide(tmp_path):
    path = write(tmp_path, "type octile\nheight 2\nwidth 3\nmap\n...\n...\n")
    narrow = import_movingai(path)
    assert narrow.warnings == []
    assert "r1c0>r1c1" not in precompute(load(narrow)).css["r0c0>r0c1"]
    wide = import_movingai(path, diameter=1.0)
    assert len(wide.warnings) == 1
    assert "neighbouring parallel lanes collide" in wide.warnings[0]
    assert "r1c0>r1c1" in precompute(load(wide)).css["r0c0>r0c1"]


def test_other_map_type_warns(tmp_path):
    result = import_movingai(write(tmp_path, RING.replace("octile", "grid")))
    assert result.warnings == [
        "the map's type is 'grid', not 'octile'; it is read as a 4-connected grid anyway"
    ]


# --- bad files ---------------------------------------------------------------------------

BAD = {
    "no header": (".@.\n...\n", "line 1", "no `map` line"),
    "no height": ("type octile\nwidth 3\nmap\n...\n", "line 3", "no `height` line"),
    "height not a number": (
        "type octile\nheight three\nwidth 3\nmap\n...\n",
        "line 2",
        "height must be a positive integer, not 'three'",
    ),
    "zero width": ("type octile\nheight 1\nwidth 0\nmap\n\n", "line 3", "width must be a positive"),
    "unknown header line": (
        "type octile\nheight 1\nwidth 3\ndepth 2\nmap\n...\n",
        "line 4",
        "not a header line: 'depth 2'",
    ),
    "height twice": (
        "type octile\nheight 1\nheight 1\nwidth 3\nmap\n...\n",
        "line 3",
        "`height` is given twice (first on line 2)",
    ),
    "too few rows": (
        "type octile\nheight 3\nwidth 3\nmap\n...\n...\n",
        "line 6",
        "the map has 2 rows after `map`; the header says height 3",
    ),
    "too many rows": (
        "type octile\nheight 1\nwidth 3\nmap\n...\n...\n",
        "line 6",
        "more than the header's height 1",
    ),
    "short row": (
        "type octile\nheight 2\nwidth 3\nmap\n...\n..\n",
        "line 6",
        "the row has 2 characters; the header says width 3",
    ),
    "unknown character": (
        "type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n",
        "line 6",
        "unknown character 'x' at column 2",
    ),
    "no free cell": (
        "type octile\nheight 2\nwidth 2\nmap\n@T\nOW\n",
        "",
        "the map has no free cell",
    ),
    "no two free neighbours": (
        "type octile\nheight 2\nwidth 2\nmap\n.@\n@.\n",
        "",
        "none of the 2 free cells has a free neighbour",
    ),
    "empty file": ("", "line 1", "no `map` line"),
    "not UTF-8": (b"type octile\nheight 1\nwidth 3\nmap\n\xff\xfe.\n", "line 5", "not text"),
    "NUL bytes": (b"\x00\x01\x02\x03", "line 1", "not text"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_file_gives_one_problem(tmp_path, case):
    text, location, phrase = BAD[case]
    path = write(tmp_path, text)
    with pytest.raises(InputError) as excinfo:
        import_movingai(path)
    assert len(excinfo.value.problems) == 1, excinfo.value
    problem = excinfo.value.problems[0]
    assert problem.source == str(path)
    assert problem.location == location
    assert phrase in problem.message


def test_many_bad_rows_are_summed_up(tmp_path):
    rows = "\n".join(["..x"] * 15)
    path = write(tmp_path, f"type octile\nheight 15\nwidth 3\nmap\n{rows}\n")
    with pytest.raises(InputError) as excinfo:
        import_movingai(path)
    found = problems(excinfo)
    assert len(found) == 11
    assert found[0][0] == "line 5"
    assert found[-1] == ("", "... and 5 more rows with unknown characters")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        import_movingai(tmp_path / "absent.map")
    with pytest.raises(InputError, match="is a directory"):
        import_movingai(tmp_path)


# --- random grids ------------------------------------------------------------------------


@settings(max_examples=examples(60))
@given(
    st.integers(1, 7).flatmap(
        lambda w: st.lists(
            st.text(alphabet=".GS@OTW", min_size=w, max_size=w), min_size=1, max_size=7
        )
    ),
    st.sampled_from([0.5, 1.0, 1.7]),
)
def test_random_grid(rows, cell):
    text = f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows)
    free = np.isin(np.array([list(r) for r in rows]), [".", "G", "S"])
    pairs = adjacent_pairs(free)
    if pairs == 0:
        with pytest.raises(InputError):
            parse_movingai(text, "<random>", cell=cell)
        return
    # Every link; the links across aisles left out by default: tests/test_import_movingai_aisles.py
    result = parse_movingai(text, "<random>", cell=cell, aisle_width=1)
    nodes = result.roadmap["nodes"]
    assert len(result.roadmap["segments"]) == 2 * pairs
    assert len(nodes) + result.skipped.get("isolated free cells", 0) == int(free.sum())
    for node in nodes:
        r, c = map(int, node["id"][1:].split("c"))
        assert free[r, c]
        assert node["x"] == pytest.approx((c + 0.5) * cell)
        assert node["y"] == pytest.approx((len(rows) - r - 0.5) * cell)
    roadmap = load_roadmap(Document(result.roadmap, "<random>"))
    assert all(seg.length == pytest.approx(cell) for seg in roadmap.segments.values())


@settings(max_examples=examples(100))
@given(st.text(alphabet="typeoctilhgwdma 0123456789.@T\n\rx", max_size=80))
def test_random_text_raises_only_input_errors(text):
    try:
        result = parse_movingai(text, "<random>")
    except InputError as exc:
        assert all(p.source == "<random>" and p.message for p in exc.problems)
    else:
        load_roadmap(Document(result.roadmap, "<random>"))


@pytest.mark.parametrize("cell", [1e300, 1e308, 4e8, 1e-9, 5e-324])
def test_a_cell_size_the_coordinates_cannot_hold_is_one_input_error(tmp_path, cell):
    # Second sweep of issue 13: --cell 1e300 leaked numpy overflow warnings and gave one
    # "nodes[i].x: must be finite" per node; --cell 1e-9 gave a roadmap of zero-length segments.
    source = write(tmp_path, RING)
    result = CliRunner().invoke(
        app,
        ["import", "movingai", str(source), "-o", str(tmp_path / "r.yaml"), "--cell", repr(cell)],
    )
    assert result.exit_code == 1
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert f"a cell size of {cell:g} m does not fit a 3 x 3 map" in lines[0]
    assert not (tmp_path / "r.yaml").exists()
