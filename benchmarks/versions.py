"""This checkout's solve against another one's, on the same snapshots, side by side.

Each case (AGV count, zone model, diagnosis on or off) runs in a fresh process per version,
the two versions one after the other, with the other checkout first on ``sys.path``; each
process solves seeded snapshots on the four junction samples with the default method and
prints the median and mean wall time of ``solve_snapshot`` and the status mix. A zone model
``THIS/THAT`` runs this checkout on ``THIS`` and the other on ``THAT`` (a new model against
an old one). ``--placements`` says how the AGVs stand: ``random`` (converging on the
intersection area, as ``stream.py`` draws them, the default), ``queued`` (1.5 delta apart
along a lane) and ``merge`` (both branches of a merge), drawn in turn. The snapshots are
drawn by each version's own scenario code, the same in both when the other checkout is a
recent one (check with ``git diff OLD -- agvcoord/sim/scenarios.py``).

Usage::

    git worktree add /tmp/old c0bafa5
    python benchmarks/versions.py /tmp/old [--cases "2 pair 0,11 pair 0,11 segment 0,11 pair 1"]
    python benchmarks/versions.py /tmp/old --cases "8 geometry/segment 0" \\
        --placements random,queued,merge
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
try:
    from agvcoord.solve.coordination import solve_snapshot
    from agvcoord.solve.options import SolveOptions
    from agvcoord.io.files import read_roadmap
    from agvcoord.geometry.precompute import precompute
    from agvcoord.sim import scenarios
except ImportError:  # a checkout from before the packages by layer (issue 15)
    from agvcoord.coordination import SolveOptions, solve_snapshot
    from agvcoord.files import read_roadmap
    from agvcoord.precompute import precompute
    from agvcoord import scenarios

n, zones, diagnose, runs = int(sys.argv[2]), sys.argv[3], sys.argv[4] == "1", int(sys.argv[5])
placements = sys.argv[7].split(",")
named = "zone_model" if "zone_model" in SolveOptions.__dataclass_fields__ else "zones"
options = SolveOptions(**{named: zones}, diagnose=diagnose)
times = []
status = {"optimal": 0, "feasible": 0, "infeasible": 0}
for name in ("plain-crossing", "crossing-turns", "t-junction", "double-lane"):
    roadmap = read_roadmap(f"{sys.argv[6]}/samples/{name}/roadmap.yaml")
    pre = precompute(roadmap)
    rng = np.random.default_rng(1)
    snapshots = []
    for r in range(runs):
        draw = placements[r % len(placements)]
        try:
            if draw == "random":
                snapshots.append(scenarios.random_snapshot(roadmap, pre, n, rng))
            elif draw == "queued":
                snapshots.append(
                    scenarios.queued_snapshot(roadmap, pre, n, rng, queues=1 if n < 4 else 2)
                )
            else:
                snapshots.append(scenarios.merge_snapshot(roadmap, pre, n, rng))
        except Exception:
            pass  # a placement that does not fit this layout
    if not snapshots:
        continue
    solve_snapshot(snapshots[0], pre.css, options)  # imports on first use are not the solve
    for snapshot in snapshots:
        started = time.perf_counter()
        result = solve_snapshot(snapshot, pre.css, options)
        times.append(time.perf_counter() - started)
        status[result.status] += 1
mix = "/".join(str(status[k]) for k in ("optimal", "feasible", "infeasible"))
print(f"{1000 * np.median(times):.2f} {1000 * np.mean(times):.2f} {len(times)} {mix}")
"""


def run(
    checkout: Path, n: str, zones: str, diagnose: str, runs: int, placements: str
) -> tuple[float, float, int, str]:
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            CHILD,
            str(checkout),
            n,
            zones,
            diagnose,
            str(runs),
            str(ROOT),
            placements,
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    median, mean, count, mix = done.stdout.split()
    return float(median), float(mean), int(count), mix


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("other", type=Path, help="the other checkout (e.g. a git worktree)")
    parser.add_argument(
        "--cases",
        default="2 pair 0,11 pair 0,11 segment 0,11 pair 1",
        help="comma-separated 'AGVS ZONES DIAGNOSE' cases",
    )
    parser.add_argument("--runs", type=int, default=40, help="snapshots per sample")
    parser.add_argument(
        "--placements", default="random", help="comma-separated: random, queued, merge"
    )
    args = parser.parse_args()
    other = args.other.resolve()
    print(
        f"solve_snapshot, this checkout ({ROOT}) against {other}, default method, "
        f"python {platform.python_version()}; times in ms"
    )
    print(f"placements {args.placements}; status mix: optimal/feasible/infeasible")
    print(
        f"{'AGVs':>4} {'zones':<17} {'diag':>4} {'n':>4} | {'that median':>11} "
        f"{'this median':>11} {'ratio':>6} | {'that mean':>9} {'this mean':>9} {'ratio':>6} | "
        f"{'that mix':>10} {'this mix':>10}"
    )
    for case in args.cases.split(","):
        n, zones, diagnose = case.split()
        mine, _, theirs_zones = zones.partition("/")
        runs = args.runs if diagnose == "0" else max(1, args.runs // 4)
        theirs = run(other, n, theirs_zones or mine, diagnose, runs, args.placements)
        ours = run(ROOT, n, mine, diagnose, runs, args.placements)
        print(
            f"{n:>4} {zones:<17} {diagnose:>4} {ours[2]:>4} | {theirs[0]:11.2f} {ours[0]:11.2f} "
            f"{theirs[0] / ours[0]:6.1f} | {theirs[1]:9.2f} {ours[1]:9.2f} "
            f"{theirs[1] / ours[1]:6.1f} | {theirs[3]:>10} {ours[3]:>10}"
        )


if __name__ == "__main__":
    main()
