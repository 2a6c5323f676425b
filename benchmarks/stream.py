"""Throughput of ``agvcoord stream``: results per second for N-AGV snapshots, on one core.

For each AGV count, seeded random snapshots of AGVs converging on each junction sample
(``plain-crossing``, ``crossing-turns``, ``t-junction``, ``double-lane``; drawn as the
intersection study draws them, :func:`agvcoord.sim.scenarios.random_snapshot`) are written as
JSON lines, one file per sample, and piped through ``agvcoord stream --cache CACHE`` as a
separate process pinned to one core (``taskset -c 0`` where available). The throughput is
measured from outside: the parent reads the result lines as they are flushed and takes
``(results - 1) / (time of the last - time of the first)``, so the process start-up and the
loading of roadmap and cache are not in it (they are reported apart, as ``start [ms]``: the
time to the first result minus that result's own solve time).

``--against DIR`` runs the same snapshot files through another checkout too (``PYTHONPATH=DIR``,
e.g. ``git archive REV agvcoord | tar -x -C DIR``), the two interleaved, ``--rounds`` times
each, and compares the solves line by line: the median solve of each and the median of the
differences of the same line [ms], that as a share of the other's median solve, and the median
``smoothing`` stage of each (the smoothing program's solves, with what wraps them).

Usage::

    python benchmarks/stream.py [--agvs 2,5,8,11,15] [--runs 40] [--zones geometry] [--against DIR [--rounds 3]] [-- extra stream options]

``--zones`` defaults to the library's default model (``geometry``): the throughput of the
answers agvcoord gives by default. Each row has the status mix and the share of results that
are schedules (optimal or feasible) beside the speed, and the median and 95th percentile of
the solve times [ms]; a throughput of answers that are mostly ``infeasible`` measures how fast
agvcoord refuses, not how fast it schedules.

Options after ``--`` go to ``agvcoord stream`` (for example ``--no-diagnose`` or
``--method heuristic``).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap, write_cache
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.options import DEFAULT_ZONE_MODEL

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ("plain-crossing", "crossing-turns", "t-junction", "double-lane")


def snapshot_line(snapshot) -> str:
    return json.dumps(
        {
            "roadmap": "roadmap.yaml",
            "sector": snapshot.sector,
            "vehicles": [
                {"id": v.id, "path": list(v.path), "offset": v.offset} for v in snapshot.vehicles
            ],
        },
        separators=(",", ":"),
    )


def draw(name: str, n_agvs: int, runs: int, seed: int, workdir: Path) -> tuple[Path, Path] | None:
    """Write the sample's roadmap, cache and ``runs`` snapshots; None when they do not fit."""
    folder = workdir / name
    folder.mkdir(exist_ok=True)
    roadmap_path = folder / "roadmap.yaml"
    shutil.copy(ROOT / "samples" / name / "roadmap.yaml", roadmap_path)
    roadmap = read_roadmap(roadmap_path)
    pre = precompute(roadmap)
    cache = folder / "roadmap.agvcache.json"
    write_cache(pre, cache, "roadmap.yaml")
    rng = np.random.default_rng(seed)
    lines = []
    try:
        for _ in range(runs):
            lines.append(snapshot_line(random_snapshot(roadmap, pre, n_agvs, rng)))
    except AgvcoordError:
        return None
    path = folder / f"snapshots-{n_agvs}.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return cache, path


def run_stream(
    cache: Path, snapshots: Path, extra: list[str], checkout: Path | None = None
) -> dict[str, Any]:
    """One ``agvcoord stream`` over ``snapshots``; from ``checkout`` when given."""
    command = [sys.executable, "-m", "agvcoord", "stream", "--cache", str(cache), "-q", *extra]
    env = None if checkout is None else {**os.environ, "PYTHONPATH": str(checkout)}
    if shutil.which("taskset"):
        command = ["taskset", "-c", "0", *command]
    started = time.perf_counter()
    stamps: list[float] = []
    statuses: collections.Counter[str] = collections.Counter()
    solve_seconds: list[float] = []
    smoothing_seconds: list[float] = []
    with snapshots.open() as stdin:
        # The lines name "roadmap.yaml", relative to the current directory: the sample's folder.
        proc = subprocess.Popen(
            command, stdin=stdin, stdout=subprocess.PIPE, text=True, cwd=cache.parent, env=env
        )
        assert proc.stdout is not None
        for line in proc.stdout:
            stamps.append(time.perf_counter())
            data = json.loads(line)
            statuses[data["status"]] += 1
            solve_seconds.append(float(data.get("timings", {}).get("total", 0.0)))
            smoothing_seconds.append(float(data.get("timings", {}).get("smoothing", 0.0)))
        code = proc.wait()
    if code != 0:
        raise SystemExit(f"agvcoord stream exited with {code} on {snapshots}")
    steady = stamps[-1] - stamps[0]
    return {
        "results": len(stamps),
        "steady_seconds": steady,
        "start_seconds": stamps[0] - started - solve_seconds[0],
        "statuses": statuses,
        "median_solve": float(np.median(solve_seconds)),
        "solve_seconds": solve_seconds,
        "smoothing_seconds": smoothing_seconds,
    }


def compare(
    cache: Path, snapshots: Path, extra: list[str], other: Path, rounds: int
) -> dict[str, float]:
    """This checkout against ``other`` on the same lines, interleaved, ``rounds`` each.

    Each line's solve time is the median over the rounds; the difference is taken line by
    line (this minus other), so both solved the same snapshots.
    """
    runs: dict[str, list[dict[str, Any]]] = {"this": [], "other": []}
    for _ in range(rounds):
        runs["this"].append(run_stream(cache, snapshots, extra))
        runs["other"].append(run_stream(cache, snapshots, extra, other))
    per_line = {
        key: np.median([r["solve_seconds"] for r in rs], axis=0) for key, rs in runs.items()
    }
    smooth = {
        key: np.median([r["smoothing_seconds"] for r in rs], axis=0) for key, rs in runs.items()
    }
    if len(per_line["this"]) != len(per_line["other"]):
        raise SystemExit(f"the two checkouts gave different numbers of results on {snapshots}")
    diff = per_line["this"] - per_line["other"]
    # The lines both smoothed (free flow and schedules with nothing to smooth skip it).
    smoothed = (smooth["this"] > 0) & (smooth["other"] > 0)
    out = {
        "results": len(diff),
        "this": float(np.median(per_line["this"])),
        "other": float(np.median(per_line["other"])),
        "diff": float(np.median(diff)),
        "smoothed": int(smoothed.sum()),
        # the status mix (optimal/feasible/infeasible/error) of each, from its first round
        "mix_this": _mix(runs["this"][0]["statuses"]),
        "mix_other": _mix(runs["other"][0]["statuses"]),
    }
    out["share"] = out["diff"] / out["other"]
    if smoothed.any():
        smooth_diff = float(np.median((smooth["this"] - smooth["other"])[smoothed]))
        solve = float(np.median(per_line["other"][smoothed]))
        out.update(
            {
                "smooth_this": float(np.median(smooth["this"][smoothed])),
                "smooth_other": float(np.median(smooth["other"][smoothed])),
                "smooth_diff": smooth_diff,
                "smooth_share": smooth_diff / solve,
            }
        )
    return out


def _mix(statuses: collections.Counter[str]) -> str:
    return "/".join(str(statuses[k]) for k in ("optimal", "feasible", "infeasible", "error"))


def print_comparison(args: argparse.Namespace, counts: list[int], extra: list[str]) -> None:
    print(f"against {args.against}, {args.rounds} interleaved rounds each, times in ms")
    print(
        "solve: median of each and of the line-by-line difference (this - other), as a share "
        "of other's median; smoothing: the same over the lines both smoothed, the difference "
        "as a share of other's median solve of those lines; mix: optimal/feasible/infeasible/"
        "error of other, then this"
    )
    print(
        f"{'AGVs':>4} | {'sample':<15} {'results':>7} {'other':>7} {'this':>7} {'diff':>7} "
        f"{'share':>6} | {'mix other':>11} {'mix this':>11} | {'smoothed':>8} {'other':>7} "
        f"{'this':>7} {'diff':>7} {'share':>6}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for n in counts:
            for name in SAMPLES:
                drawn = draw(name, n, args.runs, args.seed, workdir)
                if drawn is None:
                    print(f"{n:>4} | {name:<15} {'-':>7}   {n} AGVs do not fit on this junction")
                    continue
                out = compare(*drawn, extra, args.against.resolve(), args.rounds)
                line = (
                    f"{n:>4} | {name:<15} {out['results']:>7} {1000 * out['other']:>7.3f} "
                    f"{1000 * out['this']:>7.3f} {1000 * out['diff']:>+7.3f} "
                    f"{100 * out['share']:>+5.1f}% | {out['mix_other']:>11} {out['mix_this']:>11} | "
                    f"{out['smoothed']:>8}"
                )
                if out["smoothed"]:
                    line += (
                        f" {1000 * out['smooth_other']:>7.3f} {1000 * out['smooth_this']:>7.3f}"
                        f" {1000 * out['smooth_diff']:>+7.3f} {100 * out['smooth_share']:>+5.1f}%"
                    )
                print(line)


def _row(
    n: int,
    name: str,
    results: int,
    rate: float,
    statuses: collections.Counter[str],
    solves: list[float],
    start: float | None = None,
) -> str:
    """One line of the table: speed, the share of schedules, solve times, the status mix."""
    schedules = (statuses["optimal"] + statuses["feasible"]) / max(1, sum(statuses.values()))
    mix = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
    started = f"{1000 * start:>8.0f}" if start is not None else f"{'':>8}"
    return (
        f"{n:>4} | {name:<15} {results:>7} {rate:>9.1f} {100 * schedules:>8.0f}% "
        f"{1000 * float(np.median(solves)):>9.2f} {1000 * float(np.percentile(solves, 95)):>8.2f} "
        f"{started} | {mix}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agvs", default="2,5,8,11,15", help="AGV counts, comma-separated")
    parser.add_argument("--runs", type=int, default=40, help="snapshots per sample and count")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--zones", default=DEFAULT_ZONE_MODEL, choices=("pair", "segment", "geometry")
    )
    parser.add_argument(
        "--against", type=Path, help="another checkout to compare with, line by line"
    )
    parser.add_argument("--rounds", type=int, default=3, help="runs of each with --against")
    parser.add_argument("extra", nargs="*", help="options for agvcoord stream (after --)")
    args = parser.parse_args()
    counts = [int(c) for c in args.agvs.split(",")]
    extra = ["--zones", args.zones, *args.extra]
    print(
        f"agvcoord stream {' '.join(extra)}; {args.runs} snapshots per sample and count, "
        f"seed {args.seed}, python {platform.python_version()}, "
        f"{'one core (taskset -c 0)' if shutil.which('taskset') else 'not pinned'}"
    )
    if args.against is not None:
        print_comparison(args, counts, extra)
        return
    print(
        f"{'AGVs':>4} | {'sample':<15} {'results':>7} {'results/s':>9} {'schedules':>9} "
        f"{'median ms':>9} {'p95 ms':>8} {'start ms':>8} | statuses"
    )
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for n in counts:
            total_results = total_time = 0.0
            solves: list[float] = []
            mixes: collections.Counter[str] = collections.Counter()
            for name in SAMPLES:
                drawn = draw(name, n, args.runs, args.seed, workdir)
                if drawn is None:
                    print(f"{n:>4} | {name:<15} {'-':>7}   {n} AGVs do not fit on this junction")
                    continue
                out = run_stream(*drawn, extra)
                rate = (out["results"] - 1) / out["steady_seconds"]
                total_results += out["results"] - 1
                total_time += out["steady_seconds"]
                solves += out["solve_seconds"]
                mixes += out["statuses"]
                print(
                    _row(
                        n,
                        name,
                        out["results"],
                        rate,
                        out["statuses"],
                        out["solve_seconds"],
                        out["start_seconds"],
                    )
                )
            if total_time > 0:
                print(
                    _row(n, "all samples", len(solves), total_results / total_time, mixes, solves)
                )


if __name__ == "__main__":
    main()
