"""Where the time of one snapshot goes, stage by stage, against the solver call alone.

The snapshots are those of ``benchmarks/stream.py`` (seeded random AGVs converging on the
four junction samples), solved in this process as ``agvcoord stream`` solves each line:

- ``parse``: the JSON line to a checked :class:`~agvcoord.model.snapshot.Snapshot` (JSON parser,
  pydantic model, checks against the roadmap);
- ``zones``: conflict zones, columns, forced and first-come orders;
- ``search``: the order search (branch and bound);
- ``explain``: for infeasible snapshots, the reason and the AGVs at fault (a deletion
  filter over the first-come orders; with ``--diagnose`` also the diagnosis);
- ``build``: the smoothing program's matrices;
- ``smoothing`` minus ``solver``: what wraps the solver call (stacking, settings, setup);
- ``solver``: inside clarabel's ``solve()``, the floor;
- ``result``: the result model; ``verification``: the exact independent check;
- ``output``: the result line's JSON.

``total`` is the whole (parse to output); ``total/solver`` its ratio to the solver call,
over the snapshots that have one (those with a schedule).

Usage::

    python benchmarks/split.py [--agvs 2,5,11,20] [--runs 40] [--zones pair|segment] [--diagnose]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.io.text import parse_text
from agvcoord.model.result import result_to_dict
from agvcoord.model.snapshot import build_snapshot, parse_snapshot
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stream import SAMPLES, snapshot_line  # the snapshots of the stream benchmark

ROOT = Path(__file__).resolve().parent.parent
STAGES = (
    "parse",
    "zones",
    "search",
    "explain",
    "build",
    "wrap",
    "solver",
    "result",
    "verification",
    "output",
)


def measure(n_agvs: int, runs: int, seed: int, options: SolveOptions) -> dict[str, list[float]]:
    out: dict[str, list[float]] = defaultdict(list)
    for name in SAMPLES:
        roadmap = read_roadmap(ROOT / "samples" / name / "roadmap.yaml")
        pre = precompute(roadmap)
        css = pre.css
        sectors = {s.id for s in pre.sectors}
        rng = np.random.default_rng(seed)
        try:
            lines = [snapshot_line(random_snapshot(roadmap, pre, n_agvs, rng)) for _ in range(runs)]
        except AgvcoordError:
            continue  # so many AGVs do not fit on this junction
        solve_snapshot(build_snapshot(*_parsed(lines[0]), roadmap, sectors), css, options)
        for text in lines:
            started = time.perf_counter()
            spec, doc = _parsed(text)
            snapshot = build_snapshot(spec, doc, roadmap, sectors)
            parsed = time.perf_counter()
            result = solve_snapshot(snapshot, css, options)
            solved = time.perf_counter()
            json.dumps(result_to_dict(result), separators=(",", ":"), allow_nan=False)
            done = time.perf_counter()
            timings = dict(result.timings)  # type: ignore[attr-defined]
            stage = {
                "parse": parsed - started,
                "zones": timings.get("zones", 0.0),
                "search": timings.get("search", 0.0),
                "explain": timings.get("explanation", 0.0),
                "build": timings.get("build", 0.0),
                "wrap": timings.get("smoothing", 0.0) - timings.get("solver", 0.0),
                "solver": timings.get("solver", 0.0),
                "result": timings.get("result", 0.0),
                "verification": timings.get("verification", 0.0),
                "output": done - solved,
            }
            for key, value in stage.items():
                out[key].append(value)
            out["total"].append(done - started)
            out["scheduled"].append(1.0 if result.status != "infeasible" else 0.0)
    return out


def _parsed(text: str):
    doc = parse_text(text, "<line>", fmt="json")
    return parse_snapshot(doc), doc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agvs", default="2,5,11,20")
    parser.add_argument("--runs", type=int, default=40, help="snapshots per sample and count")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--zones", default="pair", choices=("pair", "segment"))
    parser.add_argument("--diagnose", action="store_true", help="diagnose infeasible ones")
    args = parser.parse_args()
    options = SolveOptions(zone_model=args.zones, diagnose=args.diagnose)
    print(
        f"per-snapshot time split [ms, median], zones {args.zones}, diagnose {args.diagnose}, "
        f"{args.runs} runs per sample, seed {args.seed}, python {platform.python_version()}"
    )
    print(
        f"{'AGVs':>4} {'n':>4} {'sched':>5} | "
        + " ".join(f"{s:>7}" for s in STAGES)
        + f" | {'total':>7} {'tot/solv':>8}"
    )
    for n in [int(c) for c in args.agvs.split(",")]:
        out = measure(n, args.runs, args.seed, options)
        if not out:
            print(f"{n:>4}   no snapshots fit")
            continue
        total = np.array(out["total"])
        solver = np.array(out["solver"])
        with_solver = solver > 0
        ratio = (
            f"{np.median(total[with_solver] / solver[with_solver]):8.1f}"
            if with_solver.any()
            else f"{'-':>8}"
        )
        print(
            f"{n:>4} {len(total):>4} {np.mean(out['scheduled']):>5.0%} | "
            + " ".join(f"{1000 * np.median(out[s]):7.3f}" for s in STAGES)
            + f" | {1000 * np.median(total):7.3f} {ratio}"
        )


if __name__ == "__main__":
    main()
