"""The paper's intersection study (section 5.1), as a function: both strategies, many runs.

For every intersection sample, number of AGVs and run, one snapshot of AGVs converging on the
junction is drawn (the same for both strategies) and solved by the optimized strategy (the
default method) and by the negotiated one. The rows go to ``runs.csv``; the summary per
intersection and AGV count (mean and standard deviation of the clearing time of each
strategy, the negotiated worst and average wait, the optimized calculation time, and the
result ``h`` of a two-sample t-test at the 5% level, as in the paper's Table 1) to
``summary.json``; the figures like the paper's Figs. 7, 11 and 12 to PNG files.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.io.disk import write_atomic
from agvcoord.sim import STRATEGIES
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.options import DEFAULT_QP_SOLVER, DEFAULT_ZONE_MODEL

_Case = TypeVar("_Case")
_Row = TypeVar("_Row")

#: The four junctions of the study, in order of complexity.
INTERSECTIONS = ("plain-crossing", "crossing-turns", "t-junction", "double-lane")
COLUMNS = (
    "intersection",
    "n_agvs",
    "run",
    "strategy",
    "status",
    "clearing_time",
    "agv_time",
    "worst_wait",
    "avg_wait",
    "calc_time",
)


@dataclass(frozen=True)
class StudyRow:
    """One strategy on one snapshot. Times in seconds; waits are totals per AGV."""

    intersection: str
    n_agvs: int
    run: int
    strategy: str
    status: str
    clearing_time: float | None
    agv_time: float | None
    worst_wait: float | None
    avg_wait: float | None
    calc_time: float
    wait_share_avg: float | None = None
    wait_share_worst: float | None = None


@dataclass(frozen=True)
class Case:
    intersection: str
    n_agvs: int
    run: int
    seed: int
    zones: str
    time_limit: float
    qp_solver: str = DEFAULT_QP_SOLVER


_LOADED: dict[str, Any] = {}

#: What the intersection study writes into its folder besides runs.csv and summary.json.
INTERSECTION_FIGURES = (
    "fig7_clearing_time.png",
    "fig11_waiting_time.png",
    "fig12_calculation_time.png",
)
#: The figure of the whole-warehouse study.
WAREHOUSE_FIGURE = "fig10_total_time.png"


def _load(intersection: str) -> Any:
    """Roadmap and precomputation of a sample, once per process."""
    if intersection not in _LOADED:
        from agvcoord.geometry.precompute import precompute
        from agvcoord.io.files import read_roadmap
        from agvcoord.io.samples import samples_dir
        from agvcoord.sim.scenarios import random_snapshot

        roadmap = read_roadmap(samples_dir() / intersection / "roadmap.yaml")
        pre = precompute(roadmap)
        # One solve of each strategy first, so that no run is charged for imports.
        warm = random_snapshot(roadmap, pre, 2, np.random.default_rng(0))
        for method in ("auto", "negotiated"):
            solve_snapshot(warm, pre.css, SolveOptions(method=method, diagnose=False))
        _LOADED[intersection] = (roadmap, pre)
    return _LOADED[intersection]


def run_case(case: Case) -> list[StudyRow]:
    """Both strategies on the case's snapshot; no rows when the AGVs do not fit the junction."""
    from agvcoord.sim.scenarios import random_snapshot

    roadmap, pre = _load(case.intersection)
    rng = np.random.default_rng(
        [case.seed, INTERSECTIONS.index(case.intersection), case.n_agvs, case.run]
    )
    try:
        snapshot = random_snapshot(roadmap, pre, case.n_agvs, rng)
    except AgvcoordError:
        return []
    rows = []
    for strategy in STRATEGIES:
        method = "negotiated" if strategy == "negotiated" else "auto"
        options = SolveOptions(
            method=method,
            zone_model=case.zones,
            time_limit=case.time_limit,
            diagnose=False,
            seed=case.run,
            qp_solver=case.qp_solver,
        )
        start = time.perf_counter()
        result = solve_snapshot(snapshot, pre.css, options)
        calc = time.perf_counter() - start
        waits = worst = avg = share_avg = share_worst = None
        if result.status != "infeasible":
            waits = [sum(s.wait for s in v.segments) for v in result.vehicles]
            shares = [
                w / v.completion_time
                for w, v in zip(waits, result.vehicles, strict=True)
                if v.completion_time > 0
            ]
            worst, avg = max(waits), statistics.fmean(waits)
            share_avg, share_worst = statistics.fmean(shares), max(shares)
        rows.append(
            StudyRow(
                case.intersection,
                case.n_agvs,
                case.run,
                strategy,
                result.status,
                result.clearing_time,
                result.agv_time,
                worst,
                avg,
                calc,
                share_avg,
                share_worst,
            )
        )
    return rows


def _run_cases(
    run: Callable[[_Case], list[_Row]],
    cases: list[_Case],
    jobs: int,
    progress: Callable[[int, int], None] | None,
    chunksize: int = 1,
) -> list[_Row]:
    """The rows of every case in order, in ``jobs`` processes when ``jobs > 1`` (``run`` and
    the cases must pickle); ``progress(done, total)`` after each case."""
    rows: list[_Row] = []
    if jobs <= 1:
        for k, case in enumerate(cases):
            rows.extend(run(case))
            if progress:
                progress(k + 1, len(cases))
        return rows
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for k, part in enumerate(pool.map(run, cases, chunksize=chunksize)):
            rows.extend(part)
            if progress:
                progress(k + 1, len(cases))
    return rows


def run_study(
    intersections: Iterable[str],
    agvs: Iterable[int],
    runs: int,
    seed: int = 1,
    zones: str = DEFAULT_ZONE_MODEL,
    time_limit: float = 10.0,
    jobs: int = 1,
    qp_solver: str = DEFAULT_QP_SOLVER,
    progress: Callable[[int, int], None] | None = None,
) -> list[StudyRow]:
    """All cases, in parallel processes when ``jobs > 1``; ``progress(done, total)`` per case."""
    cases = [
        Case(name, n, r, seed, zones, time_limit, qp_solver)
        for name in intersections
        for n in agvs
        for r in range(runs)
    ]
    return _run_cases(run_case, cases, jobs, progress, chunksize=2)


def _both(by: dict[str, dict[int, _Row]], ok: Callable[[_Row], bool]) -> list[int]:
    """The runs of ``by`` (strategy -> run -> row) that both strategies have, each ``ok``."""
    optimized, negotiated = by["optimized"], by["negotiated"]
    return [
        run for run in optimized if run in negotiated and ok(optimized[run]) and ok(negotiated[run])
    ]


def _mean_std(values: list[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def summarize(rows: list[StudyRow]) -> list[dict[str, Any]]:
    """One entry per intersection and AGV count (see the module docstring)."""
    from scipy.stats import ttest_ind

    groups: dict[tuple[str, int], list[StudyRow]] = {}
    for row in rows:
        groups.setdefault((row.intersection, row.n_agvs), []).append(row)
    out = []
    for (name, n), group in sorted(
        groups.items(),
        key=lambda kv: (
            INTERSECTIONS.index(kv[0][0]) if kv[0][0] in INTERSECTIONS else 99,
            kv[0][1],
        ),
    ):
        by = {s: {r.run: r for r in group if r.strategy == s} for s in STRATEGIES}
        both = _both(by, lambda r: r.status != "infeasible")
        entry: dict[str, Any] = {
            "intersection": name,
            "n_agvs": n,
            "runs": len(by["optimized"]),
            "both_solved": len(both),
        }
        for s in STRATEGIES:
            solved = [r for r in by[s].values() if r.status != "infeasible"]
            entry[f"{s}_solved"] = len(solved)
            mean, std = _mean_std([float(by[s][run].clearing_time or 0.0) for run in both])
            entry[f"{s}_clearing_mean"], entry[f"{s}_clearing_std"] = mean, std
            entry[f"{s}_calc_mean"] = (
                statistics.fmean([r.calc_time for r in by[s].values()]) if by[s] else None
            )
        negotiated = [by["negotiated"][run] for run in both]
        entry["negotiated_worst_wait"] = max(
            (r.worst_wait or 0.0 for r in negotiated), default=None
        )
        entry["negotiated_avg_wait"] = (
            statistics.fmean([r.avg_wait or 0.0 for r in negotiated]) if negotiated else None
        )
        entry["negotiated_wait_share_avg"] = (
            statistics.fmean([r.wait_share_avg or 0.0 for r in negotiated]) if negotiated else None
        )
        entry["negotiated_wait_share_worst"] = max(
            (r.wait_share_worst or 0.0 for r in negotiated), default=None
        )
        a = [float(by["optimized"][run].clearing_time or 0.0) for run in both]
        b = [float(by["negotiated"][run].clearing_time or 0.0) for run in both]
        h, p = None, None
        if len(both) >= 2 and (np.std(a) > 0 or np.std(b) > 0):
            # MATLAB's ttest2 (pooled variance), as the paper's Table 1 reports h at 5%.
            test = ttest_ind(a, b, equal_var=True)
            p = float(test.pvalue)
            h = int(p < 0.05) if math.isfinite(p) else None
        elif len(both) >= 2:
            h, p = 0, 1.0
        entry["t_test_h"], entry["t_test_p"] = h, p
        out.append(entry)
    return out


def write_csv(rows: Iterable[dict[str, Any]], columns: tuple[str, ...], path: Path) -> None:
    """Rows as CSV (floats to 6 significant digits, None as empty), written atomically."""
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        cells = [row.get(c) for c in columns]
        writer.writerow(
            ["" if v is None else (f"{v:.6g}" if isinstance(v, float) else v) for v in cells]
        )
    write_atomic(path, buffer.getvalue())


def write_rows(rows: list[StudyRow], path: Path) -> None:
    write_csv((asdict(row) for row in rows), COLUMNS, path)


def write_summary(summary: list[dict[str, Any]], meta: dict[str, Any], path: Path) -> None:
    write_atomic(path, json.dumps({**meta, "groups": summary}, indent=2) + "\n")


def write_figures(rows: list[StudyRow], summary: list[dict[str, Any]], out: Path) -> list[Path]:
    """Figs. 7, 11 and 12 of the paper, from our runs, as the PNG files
    :data:`INTERSECTION_FIGURES` in ``out``."""
    from agvcoord.draw import (
        plot_calculation_time,
        plot_clearing_time,
        plot_waiting_time,
        save_figure,
    )

    names = [n for n in INTERSECTIONS if any(e["intersection"] == n for e in summary)]
    figures = (
        plot_clearing_time(summary, names),
        plot_waiting_time(rows, names),
        plot_calculation_time(summary, names),
    )
    return [
        save_figure(fig, out / name)
        for fig, name in zip(figures, INTERSECTION_FIGURES, strict=True)
    ]


# --- the whole-warehouse study (section 5.2, Fig. 10, Table 1) ---------------------------

WAREHOUSE_COLUMNS = (
    "series",
    "n_agvs",
    "run",
    "strategy",
    "finished",
    "deadlocked",
    "total_time",
    "agv_time",
    "waiting_time",
    "tasks_done",
    "tasks_total",
    "resolves",
    "resolve_failures",
    "resolve_seconds",
    "guard_stops",
    "min_separation",
    "wall_seconds",
)


@dataclass(frozen=True)
class WarehouseSeries:
    """Random task sets of one kind: ``tasks`` per AGV (``per_agv``) or ``tasks`` in all."""

    tasks: int
    per_agv: bool
    runs: int

    @property
    def name(self) -> str:
        return f"{self.tasks} per AGV" if self.per_agv else f"{self.tasks} tasks"


@dataclass(frozen=True)
class WarehouseCase:
    n_agvs: int
    run: int
    seed: int
    series: WarehouseSeries
    step: float


def run_warehouse_case(case: WarehouseCase) -> list[dict[str, Any]]:
    """Both strategies on the same random tasks in the sample warehouse."""
    from agvcoord.io.disk import read_document
    from agvcoord.io.samples import samples_dir
    from agvcoord.model.tasks import load_tasks, random_tasks
    from agvcoord.sim.simulation import simulate_warehouse

    key = "warehouse"
    if key not in _LOADED:
        from agvcoord.geometry.precompute import precompute
        from agvcoord.io.files import read_roadmap

        roadmap = read_roadmap(samples_dir() / "warehouse" / "roadmap.yaml")
        base = load_tasks(read_document(samples_dir() / "warehouse" / "tasks.yaml"), roadmap)
        _LOADED[key] = (roadmap, precompute(roadmap), base)
    roadmap, pre, base = _LOADED[key]
    series = case.series
    if series.per_agv:
        # The seeds of the per-AGV series are those of the study before it had two series.
        rng = np.random.default_rng([case.seed, case.n_agvs, case.run])
        n_tasks = series.tasks * case.n_agvs
    else:
        rng = np.random.default_rng([case.seed, case.n_agvs, case.run, series.tasks])
        n_tasks = series.tasks
    tasks = random_tasks(base, n_tasks, rng, case.n_agvs)
    rows = []
    for strategy in STRATEGIES:
        result = simulate_warehouse(roadmap, pre, tasks, strategy, step=case.step).to_dict()
        result["deadlocked"] = bool(result["deadlock"])
        rows.append(
            {
                "series": series.name,
                "n_agvs": case.n_agvs,
                "run": case.run,
                **{k: result[k] for k in WAREHOUSE_COLUMNS if k in result},
            }
        )
    return rows


def run_warehouse_study(
    agvs: Iterable[int],
    series: Iterable[WarehouseSeries],
    seed: int = 1,
    step: float = 0.1,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Every series for every AGV count, in parallel processes when ``jobs > 1``."""
    counts = list(agvs)
    cases = [
        WarehouseCase(n, r, seed, kind, step)
        for kind in series
        for n in counts
        for r in range(kind.runs)
    ]
    return _run_cases(run_warehouse_case, cases, jobs, progress)


def summarize_warehouse(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per series and AGV count: how many runs each strategy finished and how many stopped
    in a deadlock (and their share), the total time of each strategy (mean, std over the
    runs both finished), the waiting time and the t-test."""
    from scipy.stats import ttest_ind

    out = []
    names = list(dict.fromkeys(r["series"] for r in rows))
    for name in names:
        for n in sorted({r["n_agvs"] for r in rows if r["series"] == name}):
            group = [r for r in rows if r["n_agvs"] == n and r["series"] == name]
            by = {s: {r["run"]: r for r in group if r["strategy"] == s} for s in STRATEGIES}
            both = _both(by, lambda r: bool(r["finished"]))
            entry: dict[str, Any] = {
                "series": name,
                "n_agvs": n,
                "runs": len(by["optimized"]),
                "both_finished": len(both),
            }
            for s in STRATEGIES:
                runs = list(by[s].values())
                entry[f"{s}_finished"] = sum(1 for r in runs if r["finished"])
                entry[f"{s}_deadlocks"] = sum(1 for r in runs if r["deadlocked"])
                entry[f"{s}_deadlock_share"] = entry[f"{s}_deadlocks"] / len(runs) if runs else None
                values = [float(by[s][run]["total_time"]) for run in both]
                entry[f"{s}_total_mean"], entry[f"{s}_total_std"] = _mean_std(values)
                entry[f"{s}_waiting_mean"] = (
                    statistics.fmean([float(by[s][run]["waiting_time"]) for run in both])
                    if both
                    else None
                )
                seps = [r["min_separation"] for r in runs if r["min_separation"] is not None]
                entry[f"{s}_min_separation"] = min(seps, default=None)
            a = [float(by["optimized"][run]["total_time"]) for run in both]
            b = [float(by["negotiated"][run]["total_time"]) for run in both]
            h = p = None
            if len(both) >= 2 and (np.std(a) > 0 or np.std(b) > 0):
                test = ttest_ind(a, b, equal_var=True)
                p = float(test.pvalue)
                h = int(p < 0.05) if math.isfinite(p) else None
            entry["t_test_h"], entry["t_test_p"] = h, p
            out.append(entry)
    return out


def write_warehouse_rows(rows: list[dict[str, Any]], path: Path) -> None:
    write_csv(rows, WAREHOUSE_COLUMNS, path)


def write_warehouse_figure(summary: list[dict[str, Any]], out: Path) -> Path:
    """Fig. 10 of the paper, from our runs, as the PNG file :data:`WAREHOUSE_FIGURE` in ``out``."""
    from agvcoord.draw import plot_total_time, save_figure

    return save_figure(plot_total_time(summary), out / WAREHOUSE_FIGURE)
