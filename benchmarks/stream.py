"""Throughput of ``agvcoord stream``: results per second for N-AGV snapshots, on one core.

For each AGV count and placement, seeded snapshots of AGVs converging on each junction sample
(``plain-crossing``, ``crossing-turns``, ``t-junction``, ``double-lane``) are written as JSON
lines, one file per sample, and piped through ``agvcoord stream --cache CACHE`` as a separate
process pinned to one core (``taskset -c 0`` where available). The throughput is measured
from outside: the parent reads the result lines as they are flushed and takes ``(results - 1)
/ (time of the last - time of the first)``, so the process start-up and the loading of
roadmap and cache are not in it (they are reported apart, as ``start``: the time to the first
result minus that result's own solve time).

Placements (``--placements``, the functions of ``benchmarks/model.py``): ``random`` (the
default; AGVs converging on the junction, no two on colliding segments,
:func:`agvcoord.sim.scenarios.random_snapshot`), ``queued`` (one or two queues, AGVs 1.5 delta
apart along the lane) and ``merge`` (both branches of a merge, close to it; only where the
sample has a merge). A snapshot that cannot be placed is left out and counted.

Each row: the results, results/s, the share of results that are schedules (optimal or
feasible), the share of schedules proven optimal, the median and 95th percentile of the
results' own ``timings.total`` [ms], the status mix optimal/feasible/infeasible/error; an ``all
samples`` row pools the samples of an AGV count. Under the table, the "Done when" of issue 18
for each AGV count: 300 results/s at 8 AGVs and 100/s at 11, at least 85% schedules, at least
95% of them proven optimal, PASS or FAIL with the numbers.

``--against DIR`` runs the same lines through another checkout too (``PYTHONPATH=DIR``, e.g.
``git worktree add --detach DIR REV``), the two interleaved (this, other, this, other ...),
``--rounds`` times each; each row shows both side by side, the median throughput over the
rounds, this/other, and the median over the lines of the line-by-line difference of the solve
(this - other; each line's solve the median over the rounds). ``--lines [STAGE]`` adds the
line-by-line comparison of one stage of ``timings`` (default ``smoothing``) over the lines
both spent time in it.

``--heuristic`` runs this checkout with ``--method exact`` and ``--method heuristic`` on the
same lines, interleaved, in the same table, and per AGV count checks the heuristic of issue 18:
median solve at least 5x faster than exact, AGV-Time within 1% of exact's on average over the
snapshots both schedule, and a schedule wherever exact has one on at least 99% of them; with
the median of the order search alone (``timings.search``) of each.

Usage::

    python benchmarks/stream.py [--agvs 2,5,8,11,15] [--runs 40] [--zones geometry]
        [--placements random,queued,merge] [--against DIR [--lines [STAGE]] | --heuristic]
        [--rounds N] [--quick] [-- extra stream options]

Options after ``--`` go to ``agvcoord stream`` (for example ``--no-diagnose``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_roadmap
from agvcoord.sim.scenarios import merge_nodes
from agvcoord.solve.options import DEFAULT_ZONE_MODEL

sys.path.insert(0, str(Path(__file__).resolve().parent))
from model import PLACEMENTS, Layout  # the placements of the model benchmark
from stream_figures import (
    Line,
    Run,
    Stats,
    done_when_report,
    header,
    heuristic_report,
    parse_line,
    pooled_stats,
    row,
    sample_stats,
    stage_row,
)

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ("plain-crossing", "crossing-turns", "t-junction", "double-lane")


# --- drawing the snapshots and running the stream (I/O) --------------------------------------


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


def draw(
    name: str, n_agvs: int, runs: int, seed: int, workdir: Path, placement: str = "random"
) -> tuple[Path, int] | str:
    """Write ``runs`` snapshots of a sample and placement; their file and how many could not
    be placed, or why there are none. ``random`` draws today's snapshots (one generator
    seeded by ``seed`` per sample and count); the others seed by (seed, sample, placement,
    count)."""
    folder = workdir / name
    folder.mkdir(exist_ok=True)
    roadmap_path = folder / "roadmap.yaml"
    if not roadmap_path.exists():
        shutil.copy(ROOT / "samples" / name / "roadmap.yaml", roadmap_path)
    roadmap = read_roadmap(roadmap_path)
    layout = Layout(name, roadmap, precompute(roadmap))
    if placement == "merge" and not merge_nodes(
        roadmap, max(layout.pre.sectors, key=lambda s: len(s.segments)).segments
    ):
        return "no merge on this junction"
    if placement == "random":
        rng = np.random.default_rng(seed)
    else:
        rng = np.random.default_rng(
            [seed, zlib.crc32(name.encode()), zlib.crc32(placement.encode()), n_agvs]
        )
    lines, unplaced = [], 0
    for _ in range(runs):
        try:
            lines.append(snapshot_line(PLACEMENTS[placement](layout, n_agvs, rng)))
        except AgvcoordError:
            unplaced += 1
    if not lines:
        return f"{n_agvs} AGVs do not fit on this junction"
    path = folder / f"snapshots-{placement}-{n_agvs}.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path, unplaced


@dataclass(frozen=True)
class Variant:
    """What one column of the table runs: a checkout and the stream's options."""

    label: str
    checkout: Path
    extra: tuple[str, ...]


def _env(checkout: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(checkout)}


def check_checkout(checkout: Path, cwd: Path) -> str:
    """The agvcoord a ``PYTHONPATH=checkout`` process imports must be the checkout's; its
    commit, for the header. Exits when it is not."""
    found = subprocess.run(
        [sys.executable, "-c", "import agvcoord; print(agvcoord.__file__)"],
        capture_output=True,
        text=True,
        env=_env(checkout),
        cwd=cwd,
        check=False,
    ).stdout.strip()
    if not found or not Path(found).resolve().is_relative_to(checkout):
        raise SystemExit(f"PYTHONPATH={checkout} imports agvcoord from {found!r}, not from it")
    rev = subprocess.run(
        ["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout.strip()
    return rev or "?"


def cache_for(variant: Variant, folder: Path) -> Path:
    """The sample's cache, precomputed by the variant's checkout (its own format), once."""
    cache = (
        folder / f"cache-{variant.checkout.name}-{zlib.crc32(str(variant.checkout).encode())}.json"
    )
    if not cache.exists():
        subprocess.run(
            [sys.executable, "-m", "agvcoord", "precompute", "roadmap.yaml", "-o", cache.name],
            cwd=folder,
            env=_env(variant.checkout),
            check=True,
            capture_output=True,
        )
    return cache


def run_stream(variant: Variant, snapshots: Path) -> Run:
    """One ``agvcoord stream`` of ``variant`` over ``snapshots``, from the sample's folder
    (the lines name ``roadmap.yaml``; ``python -m`` puts that folder, without a package, first
    on the path)."""
    cache = cache_for(variant, snapshots.parent)
    command = [sys.executable, "-m", "agvcoord", "stream", "--cache", cache.name, "-q"]
    command += variant.extra
    if shutil.which("taskset"):
        command = ["taskset", "-c", "0", *command]
    started = time.perf_counter()
    stamps: list[float] = []
    lines: list[Line] = []
    with snapshots.open() as stdin:
        proc = subprocess.Popen(
            command,
            stdin=stdin,
            stdout=subprocess.PIPE,
            text=True,
            cwd=snapshots.parent,
            env=_env(variant.checkout),
        )
        assert proc.stdout is not None
        for text in proc.stdout:
            stamps.append(time.perf_counter())
            lines.append(parse_line(text))
        code = proc.wait()
    if code != 0 or not lines:
        raise SystemExit(f"agvcoord stream ({variant.label}) exited with {code} on {snapshots}")
    return Run(lines, stamps[-1] - stamps[0], stamps[0] - started - lines[0].total)


def interleaved(variants: list[Variant], snapshots: Path, rounds: int) -> list[list[Run]]:
    """Each variant's runs: the last variant (this) first, then the others, ``rounds`` times."""
    runs: list[list[Run]] = [[] for _ in variants]
    for _ in range(rounds):
        for i in reversed(range(len(variants))):
            runs[i].append(run_stream(variants[i], snapshots))
    return runs


# --- the command -----------------------------------------------------------------------------


def variants_of(args: argparse.Namespace) -> list[Variant]:
    """The columns: one, or two with the reference (other, exact) first."""
    extra = ("--zones", args.zones, *args.extra)
    if args.heuristic:
        if "--method" in args.extra:
            raise SystemExit("--heuristic sets --method itself; leave it out of the options")
        return [
            Variant("exact", ROOT, (*extra, "--method", "exact")),
            Variant("heur", ROOT, (*extra, "--method", "heuristic")),
        ]
    if args.against is not None:
        return [Variant("other", args.against.resolve(), extra), Variant("this", ROOT, extra)]
    return [Variant("this", ROOT, extra)]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agvs", help="AGV counts, comma-separated (default 2,5,8,11,15)")
    parser.add_argument("--runs", type=int, help="snapshots per sample and count (default 40)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--zones", default=DEFAULT_ZONE_MODEL, choices=("pair", "segment", "geometry")
    )
    parser.add_argument("--placements", default="random", help=f"of {', '.join(PLACEMENTS)}")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--against", type=Path, help="another checkout, side by side")
    which.add_argument("--heuristic", action="store_true", help="heuristic against exact")
    parser.add_argument(
        "--lines",
        nargs="?",
        const="smoothing",
        metavar="STAGE",
        help="with --against: a stage of timings compared line by line (default smoothing)",
    )
    parser.add_argument("--rounds", type=int, help="runs of each (default 1, two columns 3)")
    parser.add_argument("--quick", action="store_true", help="8,11 AGVs, 10 runs, 1 round")
    parser.add_argument("extra", nargs="*", help="options for agvcoord stream (after --)")
    args = parser.parse_args(argv)
    quick = {"agvs": "8,11", "runs": 10, "rounds": 1} if args.quick else {}
    two = args.against is not None or args.heuristic
    defaults = {"agvs": "2,5,8,11,15", "runs": 40, "rounds": 3 if two else 1}
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, quick.get(key, value))
    unknown = set(args.placements.split(",")) - set(PLACEMENTS)
    if unknown:
        parser.error(
            f"unknown placement(s) {', '.join(sorted(unknown))}; of {', '.join(PLACEMENTS)}"
        )
    if args.lines and args.against is None:
        parser.error("--lines compares with another checkout: give --against DIR")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    counts = [int(c) for c in args.agvs.split(",")]
    placements = args.placements.split(",")
    variants = variants_of(args)
    labels = [v.label for v in variants]
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for v in variants:
            print(
                f"{v.label}: {v.checkout} at {check_checkout(v.checkout, workdir)}, "
                f"agvcoord stream {' '.join(v.extra)}"
            )
        print(
            f"{args.runs} snapshots per sample, placement and count, seed {args.seed}, "
            f"{args.rounds} round(s) interleaved, python {platform.python_version()}, "
            f"{'one core (taskset -c 0)' if shutil.which('taskset') else 'not pinned'}; times "
            "in ms; r/s the median over the rounds; sched the share of schedules, opt of "
            "those proven optimal; mix optimal/feasible/infeasible/error"
            + (
                "; diff the median of the line-by-line differences of the solve"
                if len(variants) == 2
                else ""
            )
        )
        print(header(labels))
        pooled: list[tuple[int, str, list[Stats]]] = []
        stages: list[str] = []
        for n in counts:
            for placement in placements:
                per_sample: list[list[list[Run]]] = []  # sample, variant, round
                for name in SAMPLES:
                    drawn = draw(name, n, args.runs, args.seed, workdir, placement)
                    if isinstance(drawn, str):
                        print(f"{n:>4} | {placement:<9} {name:<15} {'-':>7}   {drawn}")
                        continue
                    snapshots, unplaced = drawn
                    runs = interleaved(variants, snapshots, args.rounds)
                    stats = [sample_stats(r) for r in runs]
                    note = f"   ({unplaced} of {args.runs} not placed)" if unplaced else ""
                    print(row(n, placement, name, stats) + note, flush=True)
                    if args.lines:
                        stages.append(stage_row(n, placement, name, stats[1], stats[0], args.lines))
                    per_sample.append(runs)
                if per_sample:
                    stats = [pooled_stats([s[i] for s in per_sample]) for i in range(len(variants))]
                    print(row(n, placement, "all samples", stats), flush=True)
                    pooled.append((n, placement, stats))
    if stages:
        print(
            f"\n{args.lines}, line by line over the lines both spent time in it: median of "
            "other, this, of the differences (this - other), and that as a share of other's "
            "median solve of those lines"
        )
        print(
            f"{'AGVs':>4} | {'placement':<9} {'sample':<15} {'lines':>7} {'other':>8} "
            f"{'this':>8} {'diff':>8} {'share':>7}"
        )
        print("\n".join(stages))
    print()
    report = heuristic_report if args.heuristic else done_when_report
    print("\n".join(report(pooled)))


if __name__ == "__main__":
    main()
