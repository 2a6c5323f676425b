"""The intersection study end to end, in its quick form, and its statistics."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.sim.study import COLUMNS, StudyRow, run_study, summarize

PNG = b"\x89PNG\r\n\x1a\n"


def test_quick_study_writes_everything(tmp_path):
    out = tmp_path / "study"
    result = CliRunner().invoke(
        app,
        [
            "bench",
            "intersections",
            "--quick",
            "--intersections",
            "plain-crossing,t-junction",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.stderr
    assert (
        json.loads(result.stdout)["rows"] == 2 * 3 * 3 * 2
    )  # samples x counts x runs x strategies
    with (out / "runs.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == COLUMNS
    assert {r["strategy"] for r in rows} == {"optimized", "negotiated"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 3 and summary["agvs"] == [2, 4, 6]
    assert {g["intersection"] for g in summary["groups"]} == {"plain-crossing", "t-junction"}
    for name in ("fig7_clearing_time.png", "fig11_waiting_time.png", "fig12_calculation_time.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG)
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        assert width > 400 and height > 300
    assert "Intersection study" in result.stderr


def test_same_paths_for_both_strategies_and_deterministic(tmp_path):
    from agvcoord.sim.study import Case, run_case

    case = Case("crossing-turns", 4, 0, 1, "segment", 10.0)
    first, second = run_case(case), run_case(case)
    assert [(r.strategy, r.status, r.agv_time) for r in first] == [
        (r.strategy, r.status, r.agv_time) for r in second
    ]
    optimized, negotiated = first
    if optimized.status != "infeasible" and negotiated.status != "infeasible":
        # The optimized strategy minimises the AGV-Time over all orders; the negotiated one
        # is limited to priority orders but may stand still: neither can be far apart here.
        assert optimized.agv_time <= negotiated.agv_time * 1.5


def row(strategy, run, clearing, n=4):
    return StudyRow(
        "plain-crossing",
        n,
        run,
        strategy,
        "feasible",
        clearing,
        clearing * 3,
        1.0,
        0.5,
        0.01,
        0.1,
        0.2,
    )


def test_t_test_says_h_1_for_clearly_different_means():
    rows = [row("optimized", r, 10 + 0.1 * r) for r in range(10)] + [
        row("negotiated", r, 20 + 0.1 * r) for r in range(10)
    ]
    (entry,) = summarize(rows)
    assert entry["t_test_h"] == 1 and entry["t_test_p"] < 1e-6
    assert entry["optimized_clearing_mean"] == pytest.approx(10.45)
    assert entry["negotiated_clearing_std"] == pytest.approx(0.302765, rel=1e-5)


def test_t_test_says_h_0_for_equal_samples():
    rows = [row("optimized", r, 10 + r % 3) for r in range(10)] + [
        row("negotiated", r, 10 + r % 3) for r in range(10)
    ]
    (entry,) = summarize(rows)
    assert entry["t_test_h"] == 0


def warehouse_row(strategy, run, total, n=8, series="2 per AGV"):
    return {
        "series": series,
        "n_agvs": n,
        "run": run,
        "strategy": strategy,
        "finished": True,
        "deadlocked": False,
        "total_time": total,
        "waiting_time": 1.0,
        "min_separation": 1.2,
    }


def test_warehouse_figure_has_a_panel_per_series(tmp_path):
    from agvcoord.sim.study import WAREHOUSE_FIGURE, summarize_warehouse, write_warehouse_figure

    rows = [
        warehouse_row(s, r, 100.0 + r + n + (5 if s == "negotiated" else 0), n, series)
        for series in ("2 per AGV", "40 tasks")
        for n in (8, 14)
        for r in range(2)
        for s in ("optimized", "negotiated")
    ]
    path = write_warehouse_figure(summarize_warehouse(rows), tmp_path)
    assert path == tmp_path / WAREHOUSE_FIGURE
    data = path.read_bytes()
    assert data.startswith(PNG)
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    # Two panels of 6 x 4.8 inches at 110 dots per inch.
    assert (width, height) == (1320, 528)
    assert [p.name for p in tmp_path.iterdir()] == [WAREHOUSE_FIGURE]  # no temporary left


def test_the_study_smooths_with_the_qp_solver_it_is_given():
    """--qp-solver reaches every solve of the study: an unknown one is refused, not ignored."""
    from agvcoord.solve.qp import QPSolverNotFound

    with pytest.raises(QPSolverNotFound, match="no-such-solver"):
        run_study(["plain-crossing"], [2], 1, qp_solver="no-such-solver")
