"""Library helpers against the code they replaced: task routing and LIF trajectories.

Issue 15 replaced hand-written code by library helpers where measurement shows no loss:
scipy's Dijkstra for the task router (``agvcoord.model.tasks.Router``) and scipy's
``BSpline`` for the NURBS trajectories of LIF edges. This times both here and in another
checkout (``--against DIR``, a ``git worktree`` of an older commit, run with
``PYTHONPATH=DIR``), in fresh processes, interleaved, and says whether the answers agree
(the routes, or the roadmap imported: equal values, a coordinate -0.0 equal to 0.0):

- ``routes``: a Router built and asked for routes, on the warehouse sample (every pair of
  AGV starts and stations) and, when ``../shared/data`` is there, on the MovingAI map
  ``warehouse-20-40-10-2-1`` (300 seeded random node pairs); construction included.
- ``lif grid``: ``import_lif`` in process on a generated LIF grid whose every edge has a
  degree-3 rational trajectory (``--grid N``: N x N nodes).
- ``lif example``: the whole process ``python -m agvcoord import lif`` on the LIF example with
  a trajectory (10.17), when ``../shared/data`` is there: what a small file pays, imports
  included.

Usage::

    python benchmarks/helpers.py --against DIR [--grid 40] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data"
MAP = DATA / "movingai" / "warehouse-20-40-10-2-1.map"
LIF_EXAMPLE = (
    DATA / "lif" / "examples" / "LIF-1.0_example_10.17_edge-with-trajectory-definition.json"
)

# Runs in the checkout under test; it names modules by the packages of issue 15 or, in an
# older checkout, by the flat modules before them. Prints one JSON line.
CHILD = r"""
import hashlib, itertools, json, random, sys, time
from pathlib import Path
try:
    from agvcoord.io.disk import read_document
    from agvcoord.io.files import read_roadmap
    from agvcoord.io.importers.lif import import_lif
    from agvcoord.io.importers.movingai import import_movingai
    from agvcoord.model.document import Document
    from agvcoord.model.roadmap import load_roadmap
    from agvcoord.model.tasks import Router, load_tasks
except ImportError:  # before the packages by layer
    from agvcoord.documents import Document, read_document
    from agvcoord.files import read_roadmap
    from agvcoord.importers.lif import import_lif
    from agvcoord.importers.movingai import import_movingai
    from agvcoord.roadmap import load_roadmap
    from agvcoord.tasks import Router, load_tasks

what, arg, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])

def timed(run):
    seconds, out = [], None
    for _ in range(repeat):
        started = time.perf_counter()
        out = run()
        seconds.append(time.perf_counter() - started)
    return sorted(seconds)[len(seconds) // 2], out

def same_zero(value):  # -0.0 and 0.0 are the same coordinate (== says so, json.dumps not)
    if isinstance(value, float):
        return value + 0.0
    if isinstance(value, dict):
        return {k: same_zero(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [same_zero(v) for v in value]
    return value

def digest(value):
    text = json.dumps(same_zero(value), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]

if what == "routes-sample":
    roadmap = read_roadmap(f"{arg}/roadmap.yaml")
    tasks = load_tasks(read_document(f"{arg}/tasks.yaml"), roadmap)
    ends = sorted(set(tasks.stations) | set(tasks.agvs.values()))
    pairs = list(itertools.permutations(ends, 2))
elif what == "routes-map":
    found = import_movingai(Path(arg), cell=1.0)
    roadmap = load_roadmap(Document(found.roadmap, arg))
    rng = random.Random(5)
    nodes = sorted(roadmap.nodes)
    pairs = [(rng.choice(nodes), rng.choice(nodes)) for _ in range(300)]
if what.startswith("routes"):
    def run():
        router = Router(roadmap)
        return [router.route(a, b) for a, b in pairs]
    seconds, routes = timed(run)
    print(json.dumps({"seconds": seconds, "count": len(pairs), "answer": digest(routes)}))
else:  # lif-grid
    seconds, found = timed(lambda: import_lif(Path(arg), diameter=0.5))
    print(json.dumps({"seconds": seconds, "count": len(found.roadmap["segments"]),
                      "answer": digest(found.roadmap)}))
"""


def lif_grid(n: int, path: Path) -> int:
    """Write a LIF layout of ``n`` x ``n`` nodes 2 m apart, both ways along every grid line,
    each edge a gentle S (a rational degree-3 NURBS); return the number of edges."""
    nodes, edges = [], []
    for r in range(n):
        for c in range(n):
            nodes.append(
                {
                    "nodeId": f"n{r}_{c}",
                    "nodePosition": {"x": 2.0 * c, "y": 2.0 * r},
                    "vehicleTypeNodeProperties": [{"vehicleTypeId": "T"}],
                }
            )
    for r in range(n):
        for c in range(n):
            for r2, c2 in ((r, c + 1), (r + 1, c)):
                if r2 >= n or c2 >= n:
                    continue
                for (ra, ca), (rb, cb) in (((r, c), (r2, c2)), ((r2, c2), (r, c))):
                    ax, ay, bx, by = 2.0 * ca, 2.0 * ra, 2.0 * cb, 2.0 * rb
                    px, py = -(by - ay) * 0.1, (bx - ax) * 0.1  # a tenth of the edge, sideways
                    control = [
                        {"x": ax, "y": ay},
                        {"x": ax + (bx - ax) / 3 + px, "y": ay + (by - ay) / 3 + py, "weight": 0.9},
                        {"x": ax + 2 * (bx - ax) / 3 - px, "y": ay + 2 * (by - ay) / 3 - py, "weight": 1.1},
                        {"x": bx, "y": by},
                    ]  # fmt: skip
                    trajectory = {
                        "degree": 3,
                        "knotVector": [0, 0, 0, 0, 1, 1, 1, 1],
                        "controlPoints": control,
                    }
                    edges.append(
                        {
                            "edgeId": f"e{len(edges)}",
                            "startNodeId": f"n{ra}_{ca}",
                            "endNodeId": f"n{rb}_{cb}",
                            "vehicleTypeEdgeProperties": [
                                {"vehicleTypeId": "T", "maxSpeed": 1.0, "trajectory": trajectory}
                            ],
                        }
                    )
    document = {
        "metaInformation": {
            "projectIdentification": "benchmark",
            "creator": "benchmarks/helpers.py",
            "exportTimestamp": "2026-01-01T00:00:00Z",
            "lifVersion": "1.0.0",
        },
        "layouts": [
            {
                "layoutId": "L",
                "layoutName": "grid",
                "layoutVersion": "1",
                "nodes": nodes,
                "edges": edges,
                "stations": [],
            }
        ],
    }
    path.write_text(json.dumps(document))
    return len(edges)


def child(checkout: Path, what: str, arg: str, repeat: int, cwd: Path) -> dict[str, object]:
    """``CHILD`` run on ``checkout``: from ``cwd``, a folder without a package of its own
    (``python -c`` puts the current folder before ``PYTHONPATH``)."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, what, arg, str(repeat)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{what} in {checkout} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def process_seconds(checkout: Path, source: Path, out: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    command = [sys.executable, "-m", "agvcoord", "import", "lif", str(source), "-o", str(out), "-q"]
    started = time.perf_counter()
    subprocess.run(command, env=env, cwd=out.parent, check=True, capture_output=True)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", type=Path, required=True, help="another checkout")
    parser.add_argument("--grid", type=int, default=40, help="nodes per side of the LIF grid")
    parser.add_argument("--repeat", type=int, default=5, help="runs of each, medians")
    args = parser.parse_args()
    this, other = ROOT, args.against.resolve()
    # Both run from a scratch folder: `python -m` and `python -c` put the current folder
    # first on the path, so from this checkout's root both would run this checkout.
    print(f"this {this} against {other}, python {sys.version.split()[0]}; medians of {args.repeat}")
    print(f"{'case':<44} {'n':>6} {'this ms':>9} {'other ms':>9} {'other/this':>10}  same answer")
    with tempfile.TemporaryDirectory() as tmp:
        grid = Path(tmp) / "grid.json"
        edges = lif_grid(args.grid, grid)
        cases = [
            ("routes, warehouse sample (starts, stations)", "routes-sample", str(ROOT / "samples" / "warehouse")),
            (f"lif grid {args.grid}x{args.grid}, trajectories", "lif-grid", str(grid)),
        ]  # fmt: skip
        if MAP.is_file():
            cases.insert(1, ("routes, MovingAI warehouse-20-40-10-2-1", "routes-map", str(MAP)))
        for label, what, arg in cases:
            mine = child(this, what, arg, args.repeat, Path(tmp))
            theirs = child(other, what, arg, args.repeat, Path(tmp))
            ratio = float(theirs["seconds"]) / float(mine["seconds"])  # type: ignore[arg-type]
            print(
                f"{label:<44} {mine['count']:>6} {1000 * float(mine['seconds']):>9.1f} "  # type: ignore[arg-type]
                f"{1000 * float(theirs['seconds']):>9.1f} {ratio:>10.2f}  "  # type: ignore[arg-type]
                f"{'yes' if mine['answer'] == theirs['answer'] else 'NO'}"
            )
        if LIF_EXAMPLE.is_file():
            out = Path(tmp) / "example.yaml"
            process_seconds(this, LIF_EXAMPLE, out)  # the OS file cache and bytecode, once
            process_seconds(other, LIF_EXAMPLE, out)
            mine_s, theirs_s = [], []
            for _ in range(2 * args.repeat + 1):
                mine_s.append(process_seconds(this, LIF_EXAMPLE, out))
                theirs_s.append(process_seconds(other, LIF_EXAMPLE, out))
            a, b = statistics.median(mine_s), statistics.median(theirs_s)
            print(
                f"{'lif example 10.17, whole import process':<44} {1:>6} {1000 * a:>9.1f} "
                f"{1000 * b:>9.1f} {b / a:>10.2f}"
            )
    print(f"(the LIF grid has {edges} edges, each with a trajectory)")


if __name__ == "__main__":
    main()
