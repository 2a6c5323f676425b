"""How the solve scales with the number of AGVs in one sector, 2 to 40, for every method.

Usage:
    python benchmarks/scaling.py [--agvs 2,5,10,15,20,25,30,35,40] [--runs 4]
                                 [--methods auto,exact,milp,heuristic,paper,negotiated]
                                 [--zones segment|pair] [--time-limit 2] [--reach 60]
                                 [--skip-factor 5] [--seed 1] [--jobs 2]
                                 [--png benchmarks/scaling.png] [--csv FILE]

Workload. The junction samples have 20 m approaches: random_snapshot, which keeps AGVs off
colliding segments at time 0, places 15 AGVs on samples/crossing-turns but not 20 (30 but not
35 on double-lane). So the script builds, at run time and into a temporary directory, the
`crossing-turns` junction of tools/make_intersections.py (four arms, one-way lanes, straight,
right and left through a box of 8 m) with longer approaches: `--reach 60` m from the centre,
i.e. 28 inbound segments of 2 m per arm (248 segments, one intersection area, one sector);
random_snapshot placed 35, 40, 45 and 50 AGVs on it in each of 20 draws tried. That is the
generator of the samples, loaded from tools/ with its REACH and output directory replaced;
nothing is written to the checkout. Every snapshot has AGVs converging on the box, as in benchmarks/methods.py: routes
from the end of an arm, cut one segment after the box, starts at a random segment and offset
before the box, no two AGVs on colliding segments at time 0. The snapshot of AGV count n and
run r is drawn with numpy default_rng([seed, n, r]), the same for every method.

Zones. The default is `--zones segment`. With pair zones (the paper's model) two AGVs on one
approach share the whole stretch from the follower to the box and beyond, and the follower
cannot be slow enough to wait until the leader has left all of it. Measured with the other
defaults (2026-12-15): every snapshot of 10 AGVs or more was proven infeasible with pair zones
(1 of 4 at 5 AGVs), against 75 to 100% with a schedule with segment zones at every count (the
rest proven infeasible); with pair zones there would be nothing to scale but infeasibility
proofs. See benchmarks/README.md.

Solves. Every method gets the same SolveOptions: default objective (AGV-Time), no waiting,
`time_limit` (default 2 s) and diagnose=False (the search for an infeasible core would add up
to another time limit to infeasible snapshots). The time of a run is the wall time of the
whole solve_snapshot call: zones, order search, the final program and its smoothing, the
verification, and for infeasible snapshots the explanation (a deletion filter over the
first-come orders, which at thousands of zones can cost more than the search). The time limit
bounds the whole solve of every method (auto splits one budget between exact and the
heuristic; paper's SLSQP is stopped at it), see benchmarks/time_limit.py.

Skipping. A method whose search took more than `--skip-factor` times the time limit (default
5 x 2 s = 10 s) in every run of one AGV count is not run at higher counts; the table says so.
Only `paper` can get there, the others stop their searches at the limit: its SLSQP on dense
matrices (one row per zone, one column per path segment) grows far faster than the rest. The
rule looks at the search and not the whole solve, since exact and milp also spend seconds on
the final program or the explanation of an infeasible snapshot, but stop searching in time.

Parallelism. `--jobs` worker processes (default 2, the reference machine's cores), each with
one BLAS thread, run one solve each at a time; every solve is timed inside its worker. The
work is distributed by AGV count: all runs and methods of one count, then the next. The
default run took 5 minutes on the 2-core reference machine at commit db5fb43 (7 at c0bafa5,
whose explanation of infeasible snapshots took up to 27 s at 40 AGVs). Searches stopped by
the clock do less on a busy machine, so results near the limit vary with the load; the load
average is printed at the start and end.

Printed per AGV count and method: runs; how they ended (opt: optimal, feas: a schedule not
proven optimal, inf: proven infeasible, none: no schedule and nothing proven, err: SolverError
or another exception, printed below the table); lim: runs in which a search of the method ran
into the time limit (for paper: SLSQP took longer than the limit); ok%: share with a schedule;
opt%: share proven optimal; solve time median and 95th percentile and median search time
alone [s]; AGV-Time over the best found by the speed-only methods (auto, exact, milp,
heuristic, paper) on the same snapshot, median and worst, where both exist. The negotiated
strategy stands still at zone entrances, a model with more freedom (it can come below 1).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib.util
import io
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import AgvcoordError, SolverError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.options import METHODS, SolveOptions

ROOT = Path(__file__).resolve().parent.parent
#: Methods that choose speeds only (no waiting): the best of these is the reference.
SPEED_ONLY = ("auto", "exact", "milp", "heuristic", "paper")
NAME = "long-crossing-turns"
#: Order in which one count's tasks are handed out: the slow ones first.
LONGEST_FIRST = ("paper", "auto", "exact", "milp", "heuristic", "negotiated")
COLUMNS = (
    "n_agvs",
    "run",
    "method",
    "status",
    "proven",
    "agv_time",
    "seconds",
    "search_seconds",
    "zones",
    "time_limited",
    "error",
)
#: Colours of the methods in the plot (tab10, as agvcoord.draw.figure).
COLOURS = {m: f"C{k}" for k, m in enumerate(METHODS)}


def parse_agvs(text: str) -> list[int]:
    if ".." in text:
        lo, hi = text.split("..")
        return list(range(int(lo), int(hi) + 1))
    return [int(x) for x in text.split(",")]


def build_roadmap(directory: Path, reach: float) -> Path:
    """`crossing-turns` with approaches of ``reach`` metres, written into ``directory``."""
    path = ROOT / "tools" / "make_intersections.py"
    spec = importlib.util.spec_from_file_location("make_intersections", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load {path}")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.ROOT = directory
    gen.REACH = reach
    everything = {"straight", "right", "left"}
    comment = [
        f"crossing-turns with {reach:g} m approaches, written by benchmarks/scaling.py through",
        "tools/make_intersections.py: inbound <arm>_in1.., box, outbound <arm>_out1..",
    ]
    with contextlib.redirect_stdout(io.StringIO()):
        gen.single_lane(NAME, gen.ARMS, {a: everything for a in gen.ARMS}, comment)
    return directory / NAME / "roadmap.yaml"


@dataclass(frozen=True)
class Task:
    n: int
    run: int
    method: str
    seed: int
    zones: str
    time_limit: float


_STATE: dict[str, Any] = {}


def _init(roadmap_path: str, zones: str) -> None:
    """Load the roadmap once per worker and warm up every method (imports, solver set-up)."""
    roadmap = read_roadmap(Path(roadmap_path))
    pre = precompute(roadmap)
    warm = random_snapshot(roadmap, pre, 2, np.random.default_rng(0))
    for method in METHODS:
        solve_snapshot(warm, pre.css, SolveOptions(method=method, zone_model=zones, diagnose=False))
    _STATE.update(roadmap=roadmap, pre=pre)


def run_task(task: Task) -> dict[str, Any]:
    """One method on one snapshot: a CSV row."""
    roadmap, pre = _STATE["roadmap"], _STATE["pre"]
    row: dict[str, Any] = {
        "n_agvs": task.n,
        "run": task.run,
        "method": task.method,
        "status": "",
        "proven": "",
        "agv_time": "",
        "seconds": "",
        "search_seconds": "",
        "zones": "",
        "time_limited": "",
        "error": "",
    }
    try:
        snapshot = random_snapshot(
            roadmap, pre, task.n, np.random.default_rng([task.seed, task.n, task.run])
        )
    except AgvcoordError as exc:
        return {**row, "status": "nofit", "error": str(exc)}
    options = SolveOptions(
        method=task.method, zone_model=task.zones, time_limit=task.time_limit, diagnose=False
    )
    start = time.perf_counter()
    try:
        result = solve_snapshot(snapshot, pre.css, options)
    except SolverError as exc:
        seconds = time.perf_counter() - start
        return {**row, "status": "error", "seconds": seconds, "error": f"SolverError: {exc}"}
    except Exception as exc:  # anything else is a bug in agvcoord: count it, say it, go on
        seconds = time.perf_counter() - start
        return {
            **row,
            "status": "error",
            "seconds": seconds,
            "error": f"{type(exc).__name__}: {exc}",
        }
    seconds = time.perf_counter() - start
    extra = result.model_extra or {}
    searches = extra.get("solver", {}).get("searches", [])
    search = float(extra.get("timings", {}).get("search", seconds))
    if task.method == "paper":
        limited = seconds > task.time_limit
    else:
        limited = any(float(s.get("seconds", 0.0)) >= 0.99 * task.time_limit for s in searches)
    report = extra.get("report", {})
    return {
        **row,
        "status": result.status,
        "proven": bool(report.get("infeasibility_proven")) if result.status == "infeasible" else "",
        "agv_time": result.agv_time if result.agv_time is not None else "",
        "seconds": seconds,
        "search_seconds": search,
        "zones": int(report.get("zones", 0)),
        "time_limited": limited,
    }


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def summarize(rows: list[dict[str, Any]], n: int, methods: list[str]) -> dict[str, dict[str, Any]]:
    """Per method at count ``n``: counts, shares, times, ratios to the best found."""
    here = [r for r in rows if r["n_agvs"] == n and r["status"] != "nofit"]
    best: dict[int, float] = {}
    for r in here:
        if r["method"] in SPEED_ONLY and r["status"] in ("optimal", "feasible"):
            best[r["run"]] = min(best.get(r["run"], np.inf), float(r["agv_time"]))
    out: dict[str, dict[str, Any]] = {}
    for m in methods:
        mine = [r for r in here if r["method"] == m]
        if not mine:
            continue
        runs = len(mine)
        count = {
            "opt": sum(r["status"] == "optimal" for r in mine),
            "feas": sum(r["status"] == "feasible" for r in mine),
            "inf": sum(r["status"] == "infeasible" and r["proven"] is True for r in mine),
            "none": sum(r["status"] == "infeasible" and r["proven"] is not True for r in mine),
            "err": sum(r["status"] == "error" for r in mine),
            "lim": sum(r["time_limited"] is True for r in mine),
        }
        seconds = [float(r["seconds"]) for r in mine]
        search = [float(r["search_seconds"]) for r in mine if r["search_seconds"] != ""]
        ratios = [
            float(r["agv_time"]) / best[r["run"]]
            for r in mine
            if r["status"] in ("optimal", "feasible") and r["run"] in best
        ]
        out[m] = {
            "runs": runs,
            **count,
            "ok": (count["opt"] + count["feas"]) / runs,
            "optimal": count["opt"] / runs,
            "median": statistics.median(seconds),
            "p95": percentile(seconds, 95),
            "search": statistics.median(search) if search else float("nan"),
            "ratio": statistics.median(ratios) if ratios else None,
            "worst": max(ratios) if ratios else None,
            "zones": statistics.median([int(r["zones"]) for r in mine if r["zones"] != ""] or [0]),
        }
    return out


HEADER = (
    f"{'AGVs':>4} {'zones':>6}  {'method':<10} {'runs':>4} {'opt':>4} {'feas':>4} {'inf':>4} "
    f"{'none':>4} {'err':>4} {'lim':>4} {'ok%':>5} {'opt%':>5} {'median s':>9} {'p95 s':>8} "
    f"{'search s':>9} {'ratio':>6} {'worst':>6}"
)


def format_row(n: int | None, zones: float | None, m: str, s: dict[str, Any]) -> str:
    head = f"{n:>4} {zones:>6.0f}" if n is not None and zones is not None else f"{'':>4} {'':>6}"
    ratio = (
        f"{s['ratio']:>6.3f} {s['worst']:>6.3f}" if s["ratio"] is not None else f"{'-':>6} {'-':>6}"
    )
    return (
        f"{head}  {m:<10} {s['runs']:>4} {s['opt']:>4} {s['feas']:>4} {s['inf']:>4} "
        f"{s['none']:>4} {s['err']:>4} {s['lim']:>4} {100 * s['ok']:>5.0f} "
        f"{100 * s['optimal']:>5.0f} {s['median']:>9.3f} {s['p95']:>8.3f} {s['search']:>9.3f} "
        f"{ratio}"
    )


def plot(
    summary: dict[int, dict[str, dict[str, Any]]],
    infeasible: dict[int, float],
    skipped: dict[str, int],
    methods: list[str],
    time_limit: float,
    title: str,
    path: Path,
) -> None:
    """Median solve time (log) with a band up to the 95th percentile; shares solved/optimal."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    counts = sorted(summary)
    fig = Figure(figsize=(12.5, 5.4), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax_time, ax_share = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.25, 1]})
    step = min(np.diff(counts)) if len(counts) > 1 else 1
    ax_share.bar(
        counts,
        [100 * infeasible.get(n, 0.0) for n in counts],
        width=0.6 * step,
        color="0.88",
        label="snapshots proven infeasible",
        zorder=0,
    )
    for k, m in enumerate(methods):
        ns = [n for n in counts if m in summary[n]]
        if not ns:
            continue
        colour = COLOURS.get(m, "0.3")
        med = [summary[n][m]["median"] for n in ns]
        p95 = [summary[n][m]["p95"] for n in ns]
        ax_time.plot(ns, med, "-o", color=colour, lw=1.6, ms=4, label=m, zorder=3)
        ax_time.plot(ns, p95, linestyle="none", marker="_", color=colour, ms=9, mew=1.6)
        ax_time.fill_between(ns, med, p95, color=colour, alpha=0.10, lw=0)
        if m in skipped:
            ax_time.annotate(
                "skipped\nbeyond",
                (ns[-1], med[-1]),
                xytext=(6, -4),
                textcoords="offset points",
                fontsize=7,
                color=colour,
                va="top",
            )
        # Lines of equal share would hide each other: each method a little to the side.
        dx = (k - (len(methods) - 1) / 2) * 0.09 * step
        xs = [n + dx for n in ns]
        ok = [100 * summary[n][m]["ok"] for n in ns]
        ax_share.plot(xs, ok, "-o", color=colour, lw=1.5, ms=4, label=f"{m}: schedule", zorder=3)
        if m in ("auto", "exact", "milp"):
            opt = [100 * summary[n][m]["optimal"] for n in ns]
            ax_share.plot(
                xs, opt, "--s", color=colour, lw=1.1, ms=3, label=f"{m}: proven optimal", zorder=3
            )
    ax_time.axhline(time_limit, color="0.3", lw=0.8, ls=":")
    ax_time.annotate(
        f"time limit {time_limit:g} s",
        (0.99, time_limit),
        xycoords=("axes fraction", "data"),
        xytext=(0, -3),
        textcoords="offset points",
        ha="right",
        va="top",
        fontsize=8,
        color="0.3",
    )
    ax_time.set_yscale("log")
    ax_time.set_ylabel("solve time [s]")
    ax_time.set_title(
        "Wall time of solve_snapshot: median (line), 95th percentile (bar, band)", fontsize=10
    )
    ax_time.grid(True, which="major", color="0.9")
    ax_time.legend(fontsize=8, loc="upper left", ncols=2)
    ax_share.set_ylim(-3, 103)
    ax_share.set_ylabel("share of runs [%]")
    ax_share.set_title("With a schedule (solid) and proven optimal (dashed)", fontsize=10)
    ax_share.grid(True, color="0.9")
    ax_share.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=3)
    for ax in (ax_time, ax_share):
        ax.set_xticks(counts)
        ax.set_xlabel("AGVs in the sector")
    fig.suptitle(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agvs", default="2,5,10,15,20,25,30,35,40")
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--zones", default="segment", choices=["segment", "pair"])
    parser.add_argument("--time-limit", type=float, default=2.0)
    parser.add_argument("--reach", type=float, default=60.0, help="approach length [m]")
    parser.add_argument("--skip-factor", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--png", type=Path, default=ROOT / "benchmarks" / "scaling.png")
    parser.add_argument("--csv", type=Path)
    args = parser.parse_args()
    methods = args.methods.split(",")
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        parser.error(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    steps = (args.reach - 4.0) / 2.0
    if args.reach <= 6.0 or steps != int(steps):
        parser.error(
            "--reach must be an even number of metres above 6 (2 m segments from a box of 8 m)"
        )
    counts = parse_agvs(args.agvs)
    skip_after = args.skip_factor * args.time_limit
    # One BLAS thread per worker, so that --jobs solves share the cores without oversubscribing.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []
    summary: dict[int, dict[str, dict[str, Any]]] = {}
    skipped: dict[str, int] = {}  # method -> the count whose runs all took too long
    with tempfile.TemporaryDirectory(prefix="agvcoord-scaling-") as tmp:
        roadmap_path = build_roadmap(Path(tmp), args.reach)
        roadmap = read_roadmap(roadmap_path)
        pre = precompute(roadmap)
        area = sum(len(a) for a in pre.areas)
        title = (
            f"crossing-turns with {args.reach:g} m approaches ({len(roadmap.segments)} segments, "
            f"{area} in the intersection area), zones {args.zones}, time limit "
            f"{args.time_limit:g} s, {args.runs} runs per count, seed {args.seed}"
        )
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(
            title + f", {args.jobs} jobs, python {sys.version.split()[0]}, load {load:.2f}",
            flush=True,
        )
        print(
            f"(a method is skipped above a count where its search took more than {skip_after:g} s "
            "in every run)\n"
        )
        print(HEADER)
        print("-" * len(HEADER), flush=True)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=args.jobs,
            mp_context=context,
            initializer=_init,
            initargs=(str(roadmap_path), args.zones),
        ) as pool:
            for n in counts:
                active = [m for m in methods if m not in skipped]
                order = sorted(active, key=lambda m: LONGEST_FIRST.index(m))
                tasks = [
                    Task(n, run, m, args.seed, args.zones, args.time_limit)
                    for m in order
                    for run in range(args.runs)
                ]
                got = list(pool.map(run_task, tasks))
                rows.extend(got)
                nofit = {r["run"] for r in got if r["status"] == "nofit"}
                summary[n] = summarize(rows, n, methods)
                first = True
                zones = (
                    statistics.median(s["zones"] for s in summary[n].values()) if summary[n] else 0
                )
                for m in methods:
                    if m in summary[n]:
                        print(
                            format_row(
                                n if first else None, zones if first else None, m, summary[n][m]
                            )
                        )
                        first = False
                    elif m in skipped:
                        head = f"{n:>4} {'':>6}" if first else f"{'':>4} {'':>6}"
                        print(
                            f"{head}  {m:<10} skipped: its search took > {skip_after:g} s in every run at "
                            f"{skipped[m]} AGVs"
                        )
                        first = False
                if nofit:
                    print(f"{'':>12}{len(nofit)} run(s) could not place {n} AGVs and are left out")
                print(flush=True)
                for m in active:
                    mine = [
                        float(r["search_seconds"])
                        for r in got
                        if r["method"] == m and r["search_seconds"] != ""
                    ]
                    if mine and min(mine) > skip_after:
                        skipped[m] = n
    elapsed = time.perf_counter() - started
    errors = [r for r in rows if r["status"] == "error"]
    print(
        "ok%: share with a schedule; opt%: share proven optimal; lim: runs whose search reached the\n"
        "time limit (paper: whose SLSQP took longer than it; paper has no limit); median s, p95 s:\n"
        "wall time of solve_snapshot; search s: median of the order search alone; ratio, worst:\n"
        "AGV-Time over the best of auto/exact/milp/heuristic/paper on the same snapshot, median and\n"
        "worst (negotiated waits at zone entrances, so it can come below 1); zones: median count."
    )
    if errors:
        print(f"\n{len(errors)} solve(s) raised:")
        for r in errors:
            print(f"  {r['n_agvs']} AGVs, run {r['run']}, {r['method']}: {r['error']}")
    else:
        print("\nNo solve raised an exception.")
    infeasible = {
        n: len({r["run"] for r in rows if r["n_agvs"] == n and r["proven"] is True})
        / max(1, len({r["run"] for r in rows if r["n_agvs"] == n and r["status"] != "nofit"}))
        for n in summary
    }
    plot(summary, infeasible, skipped, methods, args.time_limit, title, args.png)
    print(f"plot: {args.png}")
    if args.csv:
        with args.csv.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(COLUMNS))
            writer.writeheader()
            writer.writerows(rows)
        print(f"runs: {args.csv}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"total wall time {elapsed:.0f} s, load average at the end {load:.2f}")


if __name__ == "__main__":
    main()
