"""All solve methods on the same seeded random snapshots, per number of AGVs.

Usage:
    python benchmarks/methods.py [--agvs 2..12] [--runs 20] [--zones pair|segment]
                                 [--methods exact,heuristic,paper] [--seed 1]
                                 [--sample crossing-turns] [--time-limit 10] [--csv FILE]

For every AGV count and run, one snapshot of AGVs converging on the sample's intersection is
drawn (agvcoord.sim.scenarios.random_snapshot, seeded by count and run) and solved by every
method with the default objective, whole `solve_snapshot` calls timed (zones, search, the
final program, verification). Printed per AGV count: the share of snapshots each method
finds a schedule for; AGV-Time over exact's, median and worst; solve time median and 95th
percentile; the ratios of median times heuristic/paper and exact/paper; and the checks of
issue 3: heuristic never worse than paper where both solve, exact solving wherever any does.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def parse_range(text: str) -> list[int]:
    if ".." in text:
        lo, hi = text.split("..")
        return list(range(int(lo), int(hi) + 1))
    return [int(x) for x in text.split(",")]


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agvs", default="2..12")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--zones", default="pair", choices=["pair", "segment"])
    parser.add_argument("--methods", default="exact,heuristic,paper")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sample", default="crossing-turns")
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument("--csv", type=Path)
    args = parser.parse_args()
    methods = args.methods.split(",")
    roadmap = read_roadmap(SAMPLES / args.sample / "roadmap.yaml")
    pre = precompute(roadmap)
    rows = []
    print(
        f"sample {args.sample}, zones {args.zones}, {args.runs} runs per AGV count, seed {args.seed}, "
        f"python {sys.version.split()[0]}",
        flush=True,
    )
    # Warm up imports and solver libraries so the first run is not charged for them.
    warm = random_snapshot(roadmap, pre, 2, np.random.default_rng(0))
    for m in methods:
        solve_snapshot(warm, pre.css, SolveOptions(method=m, zone_model=args.zones, diagnose=False))
    header = (
        f"{'AGVs':>4} | "
        + " ".join(f"{'ok ' + m[:5]:>9}" for m in methods)
        + " | "
        + " ".join(f"{'ratio ' + m[:5]:>15}" for m in methods if m != "exact")
        + " | "
        + " ".join(f"{'ms ' + m[:5]:>15}" for m in methods)
        + " |   heur/paper  exact/paper | heur>paper exact-miss"
    )
    print(header)
    for n in parse_range(args.agvs):
        results: dict[str, list[tuple[str, float | None, float, float]]] = {m: [] for m in methods}
        for run in range(args.runs):
            rng = np.random.default_rng([args.seed, n, run])
            snapshot = random_snapshot(roadmap, pre, n, rng)
            for m in methods:
                options = SolveOptions(
                    method=m, zone_model=args.zones, time_limit=args.time_limit, diagnose=False
                )
                start = time.perf_counter()
                result = solve_snapshot(snapshot, pre.css, options)
                seconds = time.perf_counter() - start
                search = float((result.model_extra or {}).get("timings", {}).get("search", seconds))
                results[m].append((result.status, result.agv_time, seconds, search))
                rows.append(
                    {
                        "n_agvs": n,
                        "run": run,
                        "method": m,
                        "status": result.status,
                        "agv_time": result.agv_time,
                        "seconds": seconds,
                        "search_seconds": search,
                    }
                )
        ok = {m: [r[0] != "infeasible" for r in results[m]] for m in methods}
        share = " ".join(f"{100 * sum(ok[m]) / args.runs:>8.0f}%" for m in methods)
        ratios = []
        for m in methods:
            if m == "exact":
                continue
            both = [
                results[m][k][1] / results["exact"][k][1]
                for k in range(args.runs)
                if ok[m][k] and ok["exact"][k]
            ]
            ratios.append(
                f"{statistics.median(both):>7.3f}/{max(both):>7.3f}" if both else f"{'-':>15}"
            )
        times = {m: [r[2] * 1e3 for r in results[m]] for m in methods}
        timing = " ".join(
            f"{statistics.median(times[m]):>7.1f}/{percentile(times[m], 95):>7.1f}" for m in methods
        )
        rel = ""
        if "paper" in methods:
            paper = statistics.median(times["paper"])
            search = {m: [r[3] for r in results[m]] for m in methods}
            paper_search = statistics.median(search["paper"])
            rel = " ".join(
                f"{statistics.median(times[m]) / paper:>5.2f} ({statistics.median(search[m]) / paper_search:>4.2f})"
                if m in methods
                else f"{'-':>12}"
                for m in ("heuristic", "exact")
            )
        worse = missed = 0
        if {"heuristic", "paper"} <= set(methods):
            worse = sum(
                1
                for k in range(args.runs)
                if ok["heuristic"][k]
                and ok["paper"][k]
                and results["heuristic"][k][1] > results["paper"][k][1] * (1 + 1e-7)
            )
        missed = sum(
            1 for k in range(args.runs) if not ok["exact"][k] and any(ok[m][k] for m in methods)
        )
        print(
            f"{n:>4} | {share} | {' '.join(ratios)} | {timing} | {rel} | {worse:>10} {missed:>11}",
            flush=True,
        )
    print(
        "\nok: share with a schedule; ratio: AGV-Time / exact's, median/worst; ms: solve time median/p95;"
    )
    print(
        "heur/paper, exact/paper: ratio of median solve times (in brackets: of median search times alone,"
    )
    print(
        "without zones, final program and verification); heur>paper: runs where the heuristic's AGV-Time"
    )
    print(
        "is worse than paper's; exact-miss: runs where another method found a schedule and exact did not."
    )
    if args.csv:
        with args.csv.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
