"""This checkout's solve against another one's, on the same snapshots, side by side.

Each case (AGV count, zone model, diagnosis on or off) runs in a fresh process per version,
the two versions one after the other, with the other checkout first on ``sys.path``; each
process solves seeded random snapshots of AGVs converging on the four junction samples
(``random_snapshot``, as ``stream.py`` draws them) with the default method and prints the
median and mean wall time of ``solve_snapshot``. The snapshots are drawn by each version's
own ``random_snapshot``; the scenario code is the same in both when the other checkout is a
recent one (check with ``git diff OLD -- agvcoord/scenarios.py``).

Usage::

    git worktree add /tmp/old c0bafa5
    python benchmarks/versions.py /tmp/old [--cases "2 pair 0,11 pair 0,11 segment 0,11 pair 1"]
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from agvcoord.coordination import SolveOptions, solve_snapshot
from agvcoord.files import read_roadmap
from agvcoord.precompute import precompute
from agvcoord.scenarios import random_snapshot

n, zones, diagnose, runs = int(sys.argv[2]), sys.argv[3], sys.argv[4] == "1", int(sys.argv[5])
options = SolveOptions(zones=zones, diagnose=diagnose)
times = []
for name in ("plain-crossing", "crossing-turns", "t-junction", "double-lane"):
    roadmap = read_roadmap(f"{sys.argv[6]}/samples/{name}/roadmap.yaml")
    pre = precompute(roadmap)
    rng = np.random.default_rng(1)
    snapshots = [random_snapshot(roadmap, pre, n, rng) for _ in range(runs)]
    solve_snapshot(snapshots[0], pre.css, options)  # imports on first use are not the solve
    for snapshot in snapshots:
        started = time.perf_counter()
        solve_snapshot(snapshot, pre.css, options)
        times.append(time.perf_counter() - started)
print(f"{1000 * np.median(times):.2f} {1000 * np.mean(times):.2f} {len(times)}")
"""


def run(checkout: Path, case: str, runs: int) -> tuple[float, float, int]:
    n, zones, diagnose = case.split()
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(checkout), n, zones, diagnose, str(runs), str(ROOT)],
        capture_output=True,
        text=True,
        check=True,
    )
    median, mean, count = done.stdout.split()
    return float(median), float(mean), int(count)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("other", type=Path, help="the other checkout (e.g. a git worktree)")
    parser.add_argument(
        "--cases",
        default="2 pair 0,11 pair 0,11 segment 0,11 pair 1",
        help="comma-separated 'AGVS ZONES DIAGNOSE' cases",
    )
    parser.add_argument("--runs", type=int, default=40, help="snapshots per sample")
    args = parser.parse_args()
    other = args.other.resolve()
    print(
        f"solve_snapshot, this checkout ({ROOT}) against {other}, default method, "
        f"python {platform.python_version()}; times in ms"
    )
    print(
        f"{'AGVs':>4} {'zones':<8} {'diag':>4} {'n':>4} | {'that median':>11} {'this median':>11} "
        f"{'ratio':>6} | {'that mean':>9} {'this mean':>9} {'ratio':>6}"
    )
    for case in args.cases.split(","):
        n, zones, diagnose = case.split()
        runs = args.runs if diagnose == "0" else max(1, args.runs // 4)
        theirs = run(other, case, runs)
        ours = run(ROOT, case, runs)
        print(
            f"{n:>4} {zones:<8} {diagnose:>4} {ours[2]:>4} | {theirs[0]:11.2f} {ours[0]:11.2f} "
            f"{theirs[0] / ours[0]:6.1f} | {theirs[1]:9.2f} {ours[1]:9.2f} "
            f"{theirs[1] / ours[1]:6.1f}"
        )


if __name__ == "__main__":
    main()
