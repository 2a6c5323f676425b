"""Does ``--time-limit`` bound the whole solve? Wall time and peak memory of big snapshots.

Usage:
    python benchmarks/time_limit.py [--cases warehouse-40-paper,...] [--timeout 600] [--keep DIR]
    python benchmarks/time_limit.py --campaign [--limits 0.2,1] [--runs 2] [--seed 1]
    python benchmarks/time_limit.py --calibrate [--runs 2] [--seed 1]

``--campaign``: 15 to 40 AGVs (every 5) on Demo-01 (imported from
``samples/opentcs-demo01``) and on ``samples/warehouse``, ``--runs`` seeded snapshots of each,
built at run time by :func:`campaign_vehicles` (random routes over the whole roadmap, a third
of the AGVs queued 1.0-1.5 delta apart on lanes, a sixth just before merges, the rest spread
out, no two discs closer than delta), each solved in this process (the method's modules
loaded first, as the CLI does) with and without ``--allow-wait`` at each limit. The table
gives, per limit and waiting, ``timings.total`` over the limit (median and worst), the status
mix, how many found schedules were dropped (an ``infeasible`` answer after a search found
orders) and the verdict against the target: median at most the limit x 1.1, worst at most
the limit + 0.1 s, nothing dropped.

``--calibrate`` measures, on the same snapshots at a 2 s limit, what the verification
reserve (:func:`agvcoord.solve.state.verification_reserve`) has to cover: building the
result and verifying it (``timings.result`` + ``timings.verification``), against the reserve.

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
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WAREHOUSE = ROOT / "samples" / "warehouse" / "roadmap.yaml"
CASES = ("warehouse-40-paper", "warehouse-60-paper", "warehouse-60-auto", "fleet-2000")
DEMO01 = ROOT / "samples" / "opentcs-demo01" / "Demo-01.xml"
#: The campaign's sizes [AGVs].
SIZES = (15, 20, 25, 30, 35, 40)
#: Segments of each campaign AGV's route.
ROUTE_SEGMENTS = 14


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


def campaign_vehicles(
    roadmap: Any, n: int, rng: np.random.Generator, walk: int = ROUTE_SEGMENTS, tries: int = 400
) -> list[dict[str, object]] | None:
    """``n`` AGVs on random routes of ``walk`` segments over the whole roadmap: a third queued
    in groups of 2-4 at 1.0-1.5 delta apart along a route, a sixth 0.5-1.5 delta before a
    merge on its branches, the rest spread out; no two centres closer than delta. None when
    they do not fit in ``tries`` draws (the caller draws again)."""
    delta = roadmap.delta
    segs = roadmap.segments
    ids = sorted(segs)
    by_start: dict[str, list[str]] = {}
    by_end: dict[str, list[str]] = {}
    for sid, seg in segs.items():
        by_start.setdefault(seg.start, []).append(sid)
        by_end.setdefault(seg.end, []).append(sid)
    merges = sorted(node for node, ins in by_end.items() if len(ins) >= 2 and node in by_start)

    def forward(first: str) -> list[str]:
        route = [first]
        while len(route) < walk:
            nxt = [s for s in sorted(by_start.get(segs[route[-1]].end, [])) if s not in route]
            if not nxt:
                break
            route.append(nxt[int(rng.integers(len(nxt)))])
        return route

    def backward(last: str, length: float) -> list[str] | None:
        route, back = [last], 0.0
        while back < length:
            prev = [s for s in sorted(by_end.get(segs[route[0]].start, [])) if s not in route]
            if not prev:
                return None
            route.insert(0, prev[int(rng.integers(len(prev)))])
            back += segs[route[0]].length
        return route

    def at(route: list[str], s: float) -> tuple[list[str], float] | None:
        for k, sid in enumerate(route):
            if s < segs[sid].length:
                return route[k:], s
            s -= segs[sid].length
        return None

    placed: list[tuple[list[str], float, np.ndarray]] = []

    def place(path: list[str], offset: float) -> bool:
        centre = segs[path[0]].point_at(offset)
        if any(np.hypot(*(centre - c)) < delta * (1 + 1e-6) for _, _, c in placed):
            return False
        placed.append((path, round(offset, 6), centre))
        return True

    queued, merging = n // 3, n // 6
    for _ in range(tries):
        if len(placed) >= queued:
            break
        size = int(rng.integers(2, 5))
        route = forward(ids[int(rng.integers(len(ids)))])
        gaps = rng.uniform(1.0, 1.5, size - 1) * delta
        ahead = float(rng.uniform(0.0, 2.0)) + np.concatenate(([0.0], np.cumsum(gaps)))
        for s in ahead[::-1]:  # the leader first
            spot = at(route, float(s))
            if spot is None or len(placed) >= queued or not place(*spot):
                break
    for _ in range(tries):
        if len(placed) >= queued + merging or not merges:
            break
        node = merges[int(rng.integers(len(merges)))]
        for branch in sorted(by_end[node]):
            before = float(rng.uniform(0.5, 1.5)) * delta
            lead = backward(branch, before)
            if lead is None or len(placed) >= queued + merging:
                continue
            tail = forward(by_start[node][int(rng.integers(len(by_start[node])))])
            route = lead + [s for s in tail if s not in lead]
            spot = at(route, sum(segs[s].length for s in lead) - before)
            if spot is not None:
                place(*spot)
    for _ in range(tries * 10):
        if len(placed) >= n:
            break
        first = ids[int(rng.integers(len(ids)))]
        place(forward(first), float(rng.uniform(0.0, 0.95)) * segs[first].length)
    if len(placed) < n:
        return None
    return [{"id": f"agv-{k + 1}", "path": p, "offset": o} for k, (p, o, _) in enumerate(placed)]


@dataclass
class Layout:
    name: str
    path: Path
    roadmap: Any
    css: Any


def campaign_layouts(work: Path) -> list[Layout]:
    """Demo-01 (imported into ``work``) and the warehouse sample, precomputed."""
    from agvcoord.geometry.precompute import precompute
    from agvcoord.io.files import read_roadmap

    demo = work / "demo01.yaml"
    subprocess.run(
        [sys.executable, "-m", "agvcoord", "import", "opentcs", str(DEMO01), "-o", str(demo)],
        check=True,
        capture_output=True,
    )
    out = []
    for name, path in (("demo01", demo), ("warehouse", WAREHOUSE)):
        roadmap = read_roadmap(path)
        out.append(Layout(name, path, roadmap, precompute(roadmap).css))
    return out


def campaign_snapshots(layouts: list[Layout], runs: int, seed: int) -> list[tuple[str, Any]]:
    """``runs`` snapshots of each size in :data:`SIZES` on each layout: ``(name, Snapshot)``."""
    from agvcoord.model.document import Document
    from agvcoord.model.snapshot import SnapshotFile, build_snapshot

    out = []
    for layout in layouts:
        for n in SIZES:
            for run in range(runs):
                rng = np.random.default_rng([seed, n, run, zlib.crc32(layout.name.encode())])
                vehicles = None
                while vehicles is None:
                    vehicles = campaign_vehicles(layout.roadmap, n, rng)
                spec = SnapshotFile.model_validate(
                    {"roadmap": str(layout.path), "vehicles": vehicles}
                )
                doc = Document(spec.model_dump(), f"<{layout.name}-{n}-{run}>")
                out.append((f"{layout.name}-{n}-{run}", build_snapshot(spec, doc, layout.roadmap)))
    return out


def solve_timed(snapshot: Any, css: Any, limit: float, wait: bool) -> dict[str, Any]:
    """One solve (the default method): the result as JSON data."""
    from agvcoord.solve.coordination import solve_snapshot
    from agvcoord.solve.options import SolveOptions

    result = solve_snapshot(snapshot, css, SolveOptions(allow_wait=wait, time_limit=limit))
    return result.model_dump(mode="json")


def dropped(data: dict[str, Any]) -> bool:
    """Whether a search found orders (a finite value; the relaxation's are no schedule) and
    the answer has none."""
    searches = data.get("solver", {}).get("searches", [])
    found = any("value" in s and s.get("zones") != "relaxation" for s in searches)
    return data["status"] == "infeasible" and found


def campaign(args: argparse.Namespace, work: Path) -> None:
    from agvcoord.methods import preload

    for module in preload("auto"):
        importlib.import_module(module)
    layouts = campaign_layouts(work)
    snaps = campaign_snapshots(layouts, args.runs, args.seed)
    css = {layout.name: layout.css for layout in layouts}
    limits = [float(x) for x in args.limits.split(",")]
    solve_timed(snaps[0][1], css[snaps[0][0].split("-")[0]], 1.0, True)  # warm-up
    print(
        f"python {sys.version.split()[0]}, load {os.getloadavg()[0]:.2f}, {len(snaps)} snapshots "
        f"({', '.join(str(n) for n in SIZES)} AGVs x {args.runs} runs on demo01 and warehouse), "
        f"seed {args.seed}"
    )
    print(
        f"{'limit':>5} {'wait':<4} {'median s':>8} {'med/lim':>7} {'worst s':>8} {'worst case':<18} "
        f"{'opt':>4} {'feas':>4} {'inf':>4} {'dropped':>7} {'overrun':>7}  verdict"
    )
    for limit in limits:
        for wait in (False, True):
            totals, statuses, lost, late, worst = [], [], 0, 0, ("", 0.0)
            for name, snap in snaps:
                data = solve_timed(snap, css[name.split("-")[0]], limit, wait)
                total = float(data["timings"]["total"])
                totals.append(total)
                statuses.append(data["status"])
                lost += dropped(data)
                late += "time_limit_overrun" in data.get("report", {})
                if total > worst[1]:
                    worst = (name, total)
                if args.verbose:
                    rep = data.get("report", {})
                    print(
                        f"  {name:<16} {total:7.3f} {data['status']:<10} "
                        f"{rep.get('time_limit_overrun_stage', '')} "
                        f"{ {k: round(v, 3) for k, v in data['timings'].items()} }",
                        flush=True,
                    )
            median = float(np.median(totals))
            ok = median <= limit * 1.1 and worst[1] <= limit + 0.1 and lost == 0
            print(
                f"{limit:>5g} {'yes' if wait else 'no':<4} {median:>8.3f} {median / limit:>7.2f} "
                f"{worst[1]:>8.3f} {worst[0]:<18} {statuses.count('optimal'):>4} "
                f"{statuses.count('feasible'):>4} {statuses.count('infeasible'):>4} {lost:>7} "
                f"{late:>7}  {'meets' if ok else 'misses'} the target",
                flush=True,
            )
    print(f"load {os.getloadavg()[0]:.2f}")


def calibrate(args: argparse.Namespace, work: Path) -> None:
    from agvcoord.solve.state import verification_reserve
    from agvcoord.solve.zones import build_geometry

    layouts = campaign_layouts(work)
    snaps = campaign_snapshots(layouts, args.runs, args.seed)
    css = {layout.name: layout.css for layout in layouts}
    print(f"load {os.getloadavg()[0]:.2f}")
    print(
        f"{'case':<16} {'wait':<4} {'AGVs':>4} {'segs':>5} {'zones':>6} {'result+verif s':>14} "
        f"{'reserve s':>9} {'ratio':>6}"
    )
    worst = 0.0
    for name, snap in snaps:
        zones, _ = build_geometry(snap, css[name.split("-")[0]])
        reserve = verification_reserve(snap, zones)
        for wait in (False, True):
            data = solve_timed(snap, css[name.split("-")[0]], 2.0, wait)
            if data["status"] == "infeasible":
                continue
            t = data["timings"]
            cost = t.get("result", 0.0) + t.get("verification", 0.0)
            worst = max(worst, cost / reserve)
            print(
                f"{name:<16} {'yes' if wait else 'no':<4} {len(snap.vehicles):>4} "
                f"{sum(len(v.path) for v in snap.vehicles):>5} {len(zones):>6} {cost:>14.4f} "
                f"{reserve:>9.4f} {cost / reserve:>6.2f}",
                flush=True,
            )
    print(f"worst measured/reserve {worst:.2f}; load {os.getloadavg()[0]:.2f}")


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
    parser.add_argument("--campaign", action="store_true", help="the 15-40 AGV campaign")
    parser.add_argument("--calibrate", action="store_true", help="measure the reserve")
    parser.add_argument("--limits", default="0.2,1", help="campaign time limits [s]")
    parser.add_argument("--runs", type=int, default=2, help="campaign snapshots per size")
    parser.add_argument("--verbose", action="store_true", help="one line per campaign solve")
    args = parser.parse_args()
    if args.campaign or args.calibrate:
        with tempfile.TemporaryDirectory() as tmp:
            work = args.keep or Path(tmp)
            work.mkdir(parents=True, exist_ok=True)
            (calibrate if args.calibrate else campaign)(args, work)
        return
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
