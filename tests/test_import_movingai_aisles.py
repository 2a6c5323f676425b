"""MovingAI aisles as parallel lanes: the links across corridors at most ``aisle_width`` wide.

The rule is restated here cell by cell in plain Python (runs counted with ``itertools.groupby``),
independently of the importer's numpy, and connectivity is checked with scipy's
``connected_components`` on the roadmap's own segments. The real maps are read from the shared
data folder and skip where it is absent.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import InputError
from agvcoord.io.importers.movingai import import_movingai, parse_movingai

MOVINGAI = Path(__file__).resolve().parents[2] / "shared" / "data" / "movingai"

Link = tuple[tuple[int, int], tuple[int, int]]

#: A two-cell corridor north-south crossing a two-cell corridor east-west, arms 3 cells long.
PLUS = """\
@@@..@@@
@@@..@@@
@@@..@@@
........
........
@@@..@@@
@@@..@@@
@@@..@@@
"""


def text_of(rows: str) -> str:
    lines = rows.strip("\n").split("\n")
    return f"type octile\nheight {len(lines)}\nwidth {len(lines[0])}\nmap\n" + "\n".join(lines)


def free_of(text: str) -> np.ndarray:
    lines = text.split("\n")
    height = int(lines[1].split()[1])
    return np.array([[ch in ".GS" for ch in row] for row in lines[4 : 4 + height]])


def runs(free: np.ndarray) -> np.ndarray:
    """The length of the free run along each row through each cell, 0 at obstacles."""
    out = np.zeros(free.shape, dtype=int)
    for r, row in enumerate(free.tolist()):
        c = 0
        for is_free, group in itertools.groupby(row):
            n = len(list(group))
            if is_free:
                out[r, c : c + n] = n
            c += n
    return out


def all_links(free: np.ndarray) -> set[Link]:
    height, width = free.shape
    links = set()
    for r in range(height):
        for c in range(width):
            if free[r, c] and c + 1 < width and free[r, c + 1]:
                links.add(((r, c), (r, c + 1)))
            if free[r, c] and r + 1 < height and free[r + 1, c]:
                links.add(((r, c), (r + 1, c)))
    return links


def across(free: np.ndarray, width: int) -> set[Link]:
    """The links of the rule: own run at most ``width``, the other run longer at both cells."""
    rows, cols = runs(free), runs(free.T).T
    out = set()
    for a, b in all_links(free):
        own, other = (rows, cols) if a[0] == b[0] else (cols, rows)
        if own[a] <= width and other[a] > width and other[b] > width:
            out.add((a, b))
    return out


def cell(node: str) -> tuple[int, int]:
    r, c = node[1:].split("c")
    return int(r), int(c)


def links_of(roadmap: dict) -> set[Link]:
    """The cell pairs the roadmap links, checking that every link is two opposite segments."""
    directed = {(cell(s["from"]), cell(s["to"])) for s in roadmap["segments"]}
    assert len(directed) == len(roadmap["segments"])
    assert all((b, a) in directed for a, b in directed)
    return {(a, b) for a, b in directed if a < b}


def parts(free: np.ndarray, links: set[Link]) -> np.ndarray:
    """Component label of every free cell (obstacles: -1) under ``links``."""
    width = free.shape[1]
    a = [ra * width + ca for (ra, ca), _ in links]
    b = [rb * width + cb for _, (rb, cb) in links]
    n = free.size
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    return np.where(free, label.reshape(free.shape), -1)


def same_partition(free: np.ndarray, before: set[Link], after: set[Link]) -> bool:
    """Whether ``after`` (a subset of ``before``) connects every pair ``before`` connects."""
    assert after <= before
    old, new = parts(free, before)[free], parts(free, after)[free]
    return len(set(zip(old.tolist(), new.tolist(), strict=True))) == len(set(old.tolist()))


def linked_cells(links: set[Link]) -> set[tuple[int, int]]:
    return {c for link in links for c in link}


# --- small maps made here ----------------------------------------------------------------


def test_two_wide_corridors_crossing_are_lanes_joined_at_the_crossing():
    text = text_of(PLUS)
    free = free_of(text)
    result = parse_movingai(text, "plus.map")
    links = links_of(result.roadmap)
    every = all_links(free)
    # The rungs across the north-south arms (rows 0-2 and 5-7) and across the east-west arms
    # (columns 0-2 and 5-7) are gone; the 2 x 2 crossing keeps its four links.
    rungs = {((r, 3), (r, 4)) for r in (0, 1, 2, 5, 6, 7)}
    rungs |= {((3, c), (4, c)) for c in (0, 1, 2, 5, 6, 7)}
    assert links == every - rungs
    assert {((3, 3), (3, 4)), ((4, 3), (4, 4)), ((3, 3), (4, 3)), ((3, 4), (4, 4))} <= links
    assert result.skipped == {"links across aisles": 12}
    assert len(result.roadmap["segments"]) == 2 * (len(every) - 12)
    assert len(result.roadmap["nodes"]) == int(free.sum())
    assert same_partition(free, every, links)


def test_aisle_width_one_keeps_every_link():
    text = text_of(PLUS)
    result = parse_movingai(text, "plus.map", aisle_width=1)
    assert links_of(result.roadmap) == all_links(free_of(text))
    assert result.skipped == {}


def test_a_three_wide_corridor_keeps_its_rungs_unless_the_aisle_width_reaches_three():
    # Three rows open from the map's west edge to its east edge, one cell-wide exits north and
    # south at both ends so that the rows do not form a closed box.
    text = text_of(".@@@@@@@.\n.........\n.........\n.........\n.@@@@@@@.\n")
    free = free_of(text)
    every = all_links(free)
    result = parse_movingai(text, "three.map")
    assert links_of(result.roadmap) == every
    assert result.skipped == {}

    wide = parse_movingai(text, "three.map", aisle_width=3)
    links = links_of(wide.roadmap)
    assert links == every - across(free, 3)
    assert wide.skipped == {"links across aisles": len(across(free, 3))} and across(free, 3)
    assert same_partition(free, every, links)


def test_an_open_field_keeps_every_link():
    text = text_of("\n".join(["......"] * 6))
    result = parse_movingai(text, "field.map", aisle_width=5)
    assert links_of(result.roadmap) == all_links(free_of(text))
    assert result.skipped == {}


def test_a_closed_two_wide_box_stays_in_one_piece_through_its_first_rung():
    # Every rung is across the box, and without them its two rows would be apart: the first
    # rung in row-major order is kept.
    text = text_of("@@@@@@@@\n@......@\n@......@\n@@@@@@@@\n")
    free = free_of(text)
    every = all_links(free)
    result = parse_movingai(text, "box.map")
    links = links_of(result.roadmap)
    assert links == every - {((1, c), (2, c)) for c in range(2, 7)}
    assert result.skipped == {"links across aisles": 5}
    assert same_partition(free, every, links)


def test_links_rejoin_every_part_the_cut_would_split():
    # Two closed two-wide boxes side by side and a third under them, each its own part, and a
    # two-wide corridor whose both ends open into a field (it needs no rung back).
    rows = [
        "@@@@@@@@@@@@@@",
        "@.....@@.....@",
        "@.....@@.....@",
        "@@@@@@@@@@@@@@",
        "@@@@.....@@@@@",
        "@@@@.....@@@@@",
        "@@@@@@@@@@@@@@",
        "..............",
        "..............",
        "..............",
        "@@@@@@..@@@@@@",
        "@@@@@@..@@@@@@",
        "@@@@@@..@@@@@@",
        "..............",
        "..............",
        "..............",
    ]
    text = text_of("\n".join(rows))
    free = free_of(text)
    every = all_links(free)
    result = parse_movingai(text, "boxes.map")
    links = links_of(result.roadmap)
    cut = across(free, 2)
    kept_back = links - (every - cut)
    assert links <= every
    assert len(kept_back) == 3  # one rung per box, none in the open corridor
    assert all(a[0] in (1, 4) for a, _ in kept_back)
    assert result.skipped == {"links across aisles": len(cut) - 3}
    assert same_partition(free, every, links)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_an_aisle_width_that_is_not_a_whole_number_of_cells_is_one_input_error(bad):
    with pytest.raises(InputError) as excinfo:
        parse_movingai(text_of(PLUS), "plus.map", aisle_width=bad)
    [problem] = excinfo.value.problems
    assert "aisle width must be a whole number of cells, at least 1" in problem.message


@settings(max_examples=examples(80))
@given(
    st.integers(1, 9).flatmap(
        lambda w: st.lists(st.text(alphabet="..@", min_size=w, max_size=w), min_size=1, max_size=9)
    ),
    st.integers(1, 4),
)
def test_random_grids_keep_every_connection_and_leave_out_only_links_across(rows, width):
    text = text_of("\n".join(rows))
    free = free_of(text)
    every = all_links(free)
    if not every:
        return
    result = parse_movingai(text, "<random>", aisle_width=width)
    links = links_of(result.roadmap)
    assert every - links <= across(free, width)
    assert linked_cells(links) == linked_cells(every)  # no cell loses its last link
    assert same_partition(free, every, links)
    assert result.skipped.get("links across aisles", 0) == len(every - links)


def test_cli_aisle_width(tmp_path):
    source = tmp_path / "plus.map"
    source.write_text(text_of(PLUS))
    runner = CliRunner()
    summaries = {}
    for option in ([], ["--aisle-width", "1"]):
        out = tmp_path / f"plus{len(option)}.yaml"
        result = runner.invoke(app, ["import", "movingai", str(source), "-o", str(out), *option])
        assert result.exit_code == 0, result.stderr
        summaries[len(option)] = json.loads(result.stdout)
        assert out.is_file()
    every = len(all_links(free_of(text_of(PLUS))))
    assert summaries[0]["skipped"] == {"links across aisles": 12}
    assert summaries[0]["segments"] == 2 * (every - 12)
    assert summaries[2]["skipped"] == {}
    assert summaries[2]["segments"] == 2 * every
    result = runner.invoke(app, ["import", "movingai", str(source), "-o", str(tmp_path / "q.yaml")])
    assert "skipped 12 links across aisles" in result.stderr

    bad = runner.invoke(
        app,
        ["import", "movingai", str(source), "-o", str(tmp_path / "x.yaml"), "--aisle-width", "0"],
    )
    assert bad.exit_code == 2
    assert "--aisle-width" in bad.stderr
    assert not (tmp_path / "x.yaml").exists()


# --- the benchmark's maps ----------------------------------------------------------------


def real_map(stem: str) -> Path:
    path = MOVINGAI / f"{stem}.map"
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared data folder is not on this machine)")
    return path


def test_one_cell_aisles_give_the_same_roadmap_as_before():
    path = real_map("warehouse-10-20-10-2-1")
    result = import_movingai(path)
    assert result.roadmap == import_movingai(path, aisle_width=1).roadmap
    assert links_of(result.roadmap) == all_links(free_of(path.read_text()))
    assert result.skipped == {}


@pytest.mark.parametrize("stem", ["warehouse-20-40-10-2-1", "warehouse-20-40-10-2-2"])
def test_real_maps_keep_their_connections(stem):
    path = real_map(stem)
    free = free_of(path.read_text())
    every = all_links(free)
    links = links_of(import_movingai(path).roadmap)
    assert linked_cells(links) == linked_cells(every)
    assert same_partition(free, every, links)


def test_two_cell_aisles_have_no_link_across_them():
    path = real_map("warehouse-20-40-10-2-2")
    free = free_of(path.read_text())
    every = all_links(free)
    cut = across(free, 2)
    result = import_movingai(path)
    links = links_of(result.roadmap)
    assert cut and not links & cut
    assert links == every - cut  # nothing had to be put back on this map
    assert result.skipped == {"links across aisles": len(cut)}
    # Every rung left out is between two cells of a two-cell corridor: walls on both sides.
    for a, b in cut:
        dr, dc = b[0] - a[0], b[1] - a[1]
        before, after = (a[0] - dr, a[1] - dc), (b[0] + dr, b[1] + dc)
        for r, c in (before, after):
            assert not (0 <= r < free.shape[0] and 0 <= c < free.shape[1]) or not free[r, c]
