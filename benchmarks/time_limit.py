"""Does ``--time-limit`` bound the whole solve? Wall time and peak memory of big snapshots.

Usage:
    python benchmarks/time_limit.py [--cases warehouse-40-paper,...] [--timeout 600] [--keep DIR]

Cases (the big ones of issue 13, built at run time into a temporary directory):

- ``warehouse-N-paper``: N AGVs (40, 60) on the whole ``samples/warehouse`` roadmap, each on
  a random walk of ``--walk`` segments (default 30, 60 m) from a random start segment and
  offset, no two starting on the same or colliding segments; ``--method paper --zones
  segment --time-limit 1``.
- ``warehouse-60-auto``: the same 60 AGVs, ``--method auto --zones segment`` at the default
  ``--time-limit 10``.
- ``fleet-2000``: 2,000 AGVs on one segment each, of a roadmap of 2,000 parallel 2 m
  segments 2 m apart (no two collide, so no zones: the cost is building zones and verifying);
  ``--time-limit 1``.

Each case is precomputed first (``agvcoord precompute``, not timed), then solved by a fresh
``python -m agvcoord solve`` process, whose wall time and peak RSS (``wait4``) are printed
with the result's status, ``report.time_limit_reached`` and its own ``timings.total`` (the
solve without loading files and Python's start-up), and the overrun ratios: wall time and
solve time over the limit. A solve still running after ``--timeout`` seconds is killed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WAREHOUSE = ROOT / "samples" / "warehouse" / "roadmap.yaml"
CASES = ("warehouse-40-paper", "warehouse-60-paper", "warehouse-60-auto", "fleet-2000")


def warehouse_snapshot(n: int, walk: int, seed: int) -> dict[str, object]:
    """``n`` AGVs on random walks through the whole warehouse, none in conflict at time 0."""
    from agvcoord.geometry.precompute import precompute
    from agvcoord.io.files import read_roadmap

    roadmap = read_roadmap(WAREHOUSE)
    css = precompute(roadmap).css
    by_start: dict[str, list[str]] = {}
    for sid, seg in roadmap.segments.items():
        by_start.setdefault(seg.start, []).append(sid)
    ids = sorted(roadmap.segments)
    rng = np.random.default_rng(seed)
    taken: list[str] = []
    vehicles = []
    while len(vehicles) < n:
        first = ids[int(rng.integers(len(ids)))]
        if any(first == t or first in css[t] for t in taken):
            continue
        path = [first]
        while len(path) < walk:
            nxt = [
                s for s in sorted(by_start.get(roadmap.segments[path[-1]].end, [])) if s not in path
            ]
            if not nxt:
                break
            path.append(nxt[int(rng.integers(len(nxt)))])
        taken.append(first)
        offset = round(float(rng.uniform(0.0, 0.9)) * roadmap.segments[first].length, 6)
        vehicles.append({"id": f"agv-{len(vehicles) + 1}", "path": path, "offset": offset})
    return {"roadmap": str(WAREHOUSE), "vehicles": vehicles}


def fleet_files(directory: Path, n: int) -> tuple[Path, Path]:
    """A roadmap of ``n`` parallel one-segment lanes and a snapshot with one AGV on each."""
    side = int(np.ceil(np.sqrt(n)))
    nodes, segments, vehicles = [], [], []
    for k in range(n):
        x, y = 4.0 * (k % side), 2.0 * (k // side)
        nodes += [{"id": f"a{k}", "x": x, "y": y}, {"id": f"b{k}", "x": x + 2.0, "y": y}]
        segments.append({"id": f"s{k}", "from": f"a{k}", "to": f"b{k}"})
        vehicles.append({"id": f"agv-{k + 1}", "path": [f"s{k}"], "offset": 0.0})
    roadmap = {
        "name": f"fleet-{n}",
        "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
        "nodes": nodes,
        "segments": segments,
    }
    road = directory / f"fleet-{n}.json"
    road.write_text(json.dumps(roadmap))
    snap = directory / f"fleet-{n}-snapshot.json"
    snap.write_text(json.dumps({"roadmap": road.name, "vehicles": vehicles}))
    return road, snap


def run(command: list[str], timeout: float) -> tuple[float, int, int, bool]:
    """Wall time [s], peak RSS [KB], exit code and whether it was killed at ``timeout``."""
    started = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    killed = False
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() - started > timeout:
            proc.kill()
            _, status, usage = os.wait4(proc.pid, 0)
            killed = True
            break
        time.sleep(0.05)
    seconds = time.perf_counter() - started
    proc.returncode = os.waitstatus_to_exitcode(status)
    return seconds, usage.ru_maxrss, proc.returncode, killed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--walk", type=int, default=30, help="segments per warehouse AGV")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=600.0)
    parser.add_argument("--keep", type=Path, help="write the files here and keep them")
    args = parser.parse_args()
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    for c in cases:
        if c not in CASES:
            raise SystemExit(f"unknown case {c!r}; choose from {', '.join(CASES)}")
    python = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        print(
            f"python {sys.version.split()[0]}, load {os.getloadavg()[0]:.2f}, walk {args.walk}, "
            f"seed {args.seed}"
        )
        head = (
            f"{'case':<20} {'AGVs':>5} {'limit':>6} {'wall s':>8} {'solve s':>8} "
            f"{'RSS MB':>7} {'wall/lim':>8} {'solve/lim':>9} {'status':<11} {'limit hit':<9} exit"
        )
        print(head)
        for case in cases:
            if case.startswith("warehouse"):
                _, n_text, method = case.split("-")
                n = int(n_text)
                snap = work / f"warehouse-{n}.json"
                snap.write_text(json.dumps(warehouse_snapshot(n, args.walk, args.seed)))
                road = WAREHOUSE
                limit = 1.0 if method == "paper" else 10.0
                extra = ["--method", method, "--zones", "segment"]
            else:
                n = int(case.split("-")[1])
                road, snap = fleet_files(work, n)
                limit, extra = 1.0, []
            cache = work / f"{case}.cache.json"
            subprocess.run(
                [python, "-m", "agvcoord", "precompute", str(road), "-o", str(cache), "-q"],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            out = work / f"{case}.result.json"
            out.unlink(missing_ok=True)
            command = [python, "-m", "agvcoord", "solve", str(snap), "--roadmap", str(road)]
            command += ["--cache", str(cache), "-o", str(out), "-q", "--no-diagnose"]
            command += [*extra, "--time-limit", f"{limit:g}"]
            wall, rss, code, killed = run(command, args.timeout)
            status, hit, solve = "killed" if killed else "?", "?", float("nan")
            if out.exists():
                data = json.loads(out.read_text())
                status = data["status"]
                hit = str(data.get("report", {}).get("time_limit_reached", "absent"))
                solve = float(data.get("timings", {}).get("total", float("nan")))
            print(
                f"{case:<20} {n:>5} {limit:>6g} {wall:>8.2f} {solve:>8.2f} {rss / 1024:>7.0f} "
                f"{wall / limit:>8.2f} {solve / limit:>9.2f} {status:<11} {hit:<9} {code}",
                flush=True,
            )
        print(f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
