"""Solve every bundled sample snapshot and report status, AGV-Time and solve time.

Usage: python benchmarks/samples.py [--repeat N]

Times are medians over N in-process runs (imports and file reading excluded), so they show
the cost of zones, order search, linear programs, smoothing and verification together.
Precompute time is the median over N runs for each sample roadmap.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.solve.coordination import solve_snapshot

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def median_seconds(func, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, median of {args.repeat} runs\n")
    print(f"{'roadmap':<16} {'segments':>8} {'pairs':>6} {'precompute [ms]':>16}")
    for roadmap in sorted(SAMPLES.glob("*/roadmap.yaml")):
        rm = read_roadmap(roadmap)
        pre = precompute(rm)
        seconds = median_seconds(lambda rm=rm: precompute(rm), args.repeat)
        print(
            f"{roadmap.parent.name:<16} {len(rm.segments):>8} {len(pre.pairs):>6} {seconds * 1e3:>16.3f}"
        )
    print(
        f"\n{'snapshot':<38} {'AGVs':>4} {'zones':>5} {'status':<10} {'AGV-Time [s]':>12} {'LPs':>4} {'solve [ms]':>10}"
    )
    for path in sorted(SAMPLES.glob("*/*.json")):
        job = read_job(path)
        result = solve_snapshot(job.snapshot, job.pre.css)
        seconds = median_seconds(
            lambda job=job: solve_snapshot(job.snapshot, job.pre.css), args.repeat
        )
        extra = result.model_extra or {}
        agv_time = "-" if result.agv_time is None else f"{result.agv_time:.3f}"
        print(
            f"{path.parent.name + '/' + path.stem:<38} {len(job.snapshot.vehicles):>4} "
            f"{extra['report']['zones']:>5} {result.status:<10} {agv_time:>12} "
            f"{extra['solver']['lp_solves']:>4} {seconds * 1e3:>10.2f}"
        )


if __name__ == "__main__":
    main()
