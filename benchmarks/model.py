"""Answer quality of the conflict models: every answer against free flow and the best found.

Usage:
    python benchmarks/model.py [--runs 280] [--quick] [--models pair,segment] [--seed 1]
                               [--time-limit 10] [--layouts NAME,...] [--placements NAME,...]
                               [--shared DIR] [--out FILE.csv]

For every layout (the junction samples plain-crossing, crossing-turns, t-junction and
double-lane, the warehouse sample, and the openTCS plant Demo-01 imported from
``samples/opentcs-demo01``) and every
placement, ``--runs`` snapshots of 2 to 8 AGVs (``2 + run % 7``) are drawn, seeded by
``(seed, layout, placement, run)``:

- ``random``: AGVs converging on the intersection area, no two on colliding segments
  (:func:`agvcoord.sim.scenarios.random_snapshot`);
- ``queued``: one queue, or from 4 AGVs on two on different approaches, AGVs 1.5 delta apart
  along the lane (:func:`agvcoord.sim.scenarios.queued_snapshot`);
- ``merge``: AGVs on both branches of a merge, within 10 delta of it, where the layout has
  merges (:func:`agvcoord.sim.scenarios.merge_snapshot`);
- ``queued-1.0``, ``queued-1.05``, ``queued-1.1``, ``queued-1.2`` (named in
  ``--placements``): as ``queued``, the AGVs 1.001, 1.05, 1.1 or 1.2 delta apart.

Besides the models' answers, every AGV at one speed (the least top speed of all) is a
schedule that uses no cover; where it passes verification, it counts for the best too.

On Demo-01 the intersection area holds most of the sector, so there AGVs may start inside
it (``start_inside``). Snapshots that cannot be placed are counted and left out. The
four-AGV case ``../shared/cases/demo01-crossover.json`` is one more, named row.

For each snapshot, the free-flow schedule (every AGV at its top speed,
:func:`agvcoord.solve.free_flow.free_flow_result`) is checked by ``verify_result``: "full speed
safe". Then each model of ``MODELS`` solves it with the default method (``auto``), the time
limit and no diagnosis, the whole ``solve_snapshot`` call timed. Reported per model: the
share answered infeasible where full speed is safe; the share with a schedule worse than
full speed there (AGV-Time above free flow by more than 1e-6 relative); AGV-Time over free
flow and over the best verified schedule of that snapshot (any model's, or free flow where
safe), mean and worst over the snapshots the model has a schedule for; the status mix; solve
time median and 95th percentile. A markdown table goes to stdout, ``--out`` writes a CSV row
per snapshot and model.

``--models geometry,geometry+wait`` adds the geometry model with waiting allowed
(``--allow-wait``; not run unless named): its schedules count for the best too, and a line
says how many of the snapshots infeasible with ``geometry`` it has a schedule for.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import Precomputed, precompute
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.model.result import Result
from agvcoord.model.roadmap import Roadmap
from agvcoord.model.snapshot import Snapshot
from agvcoord.sim.scenarios import merge_nodes, merge_snapshot, queued_snapshot, random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.free_flow import free_flow_result
from agvcoord.solve.verification import verify_result

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"

#: The conflict models compared, by name: the options of ``solve_snapshot`` that select
#: each. A new model is one more entry (and its name in ``--models``).
MODELS: dict[str, dict[str, Any]] = {
    "geometry": {"zone_model": "geometry"},
    "pair": {"zone_model": "pair"},
    "segment": {"zone_model": "segment"},
    # not in the default --models: waiting changes the problem, not the model
    "geometry+wait": {"zone_model": "geometry", "allow_wait": True},
}
#: The models ``--models`` compares unless told otherwise.
DEFAULT_MODELS = ("geometry", "pair", "segment")

#: AGV-Time above free flow by more than this fraction is "worse than full speed".
WORSE_RTOL = 1e-6


@dataclass
class Layout:
    name: str
    roadmap: Roadmap
    pre: Precomputed
    start_inside: bool = False


def place_random(layout: Layout, n: int, rng: np.random.Generator) -> Snapshot:
    return random_snapshot(layout.roadmap, layout.pre, n, rng, start_inside=layout.start_inside)


def place_queued(layout: Layout, n: int, rng: np.random.Generator) -> Snapshot:
    queues = 1 + int(rng.integers(2)) if n >= 4 else 1
    return queued_snapshot(
        layout.roadmap, layout.pre, n, rng, queues=queues, start_inside=layout.start_inside
    )


def place_close(spacing: float) -> Callable[[Layout, int, np.random.Generator], Snapshot]:
    """Queues as ``queued``, the AGVs ``spacing`` delta apart (close followers)."""

    def place(layout: Layout, n: int, rng: np.random.Generator) -> Snapshot:
        queues = 1 + int(rng.integers(2)) if n >= 4 else 1
        return queued_snapshot(
            layout.roadmap,
            layout.pre,
            n,
            rng,
            queues=queues,
            start_inside=layout.start_inside,
            spacing=spacing * layout.roadmap.delta,
        )

    return place


def place_merge(layout: Layout, n: int, rng: np.random.Generator) -> Snapshot:
    return merge_snapshot(layout.roadmap, layout.pre, n, rng)


PLACEMENTS: dict[str, Callable[[Layout, int, np.random.Generator], Snapshot]] = {
    "random": place_random,
    "queued": place_queued,
    "merge": place_merge,
    # close followers; "1.0" is 1.001 delta (the discs may not touch)
    "queued-1.0": place_close(1.001),
    "queued-1.05": place_close(1.05),
    "queued-1.1": place_close(1.1),
    "queued-1.2": place_close(1.2),
}


def draw(layout: Layout, placement: str, run: int, seed: int) -> Snapshot:
    """Snapshot ``run`` of a layout and placement: ``2 + run % 7`` AGVs, seeded by ``(seed,
    layout, placement, run)``. Raises :class:`AgvcoordError` when it cannot be placed."""
    rng = np.random.default_rng(
        [seed, zlib.crc32(layout.name.encode()), zlib.crc32(placement.encode()), run]
    )
    return PLACEMENTS[placement](layout, 2 + run % 7, rng)


@dataclass
class Answer:
    status: str  # optimal, feasible, infeasible, or error (an exception of solve_snapshot)
    agv_time: float | None
    seconds: float
    reason: str = ""


@dataclass
class Case:
    """One snapshot, its free-flow schedule and every model's answer."""

    layout: str
    placement: str
    run: int
    n_agvs: int
    free_flow: float
    safe: bool
    closest_delta: float | None
    answers: dict[str, Answer] = field(default_factory=dict)

    #: AGV-Time of every AGV at one speed, the least top speed of all (a schedule that uses
    #: no cover: queues keep their gaps), where it passes verification, else None.
    one_speed: float | None = None

    @property
    def best(self) -> float | None:
        """The least AGV-Time of a verified schedule of this snapshot, or None."""
        times = [a.agv_time for a in self.answers.values() if a.agv_time is not None]
        if self.safe:
            times.append(self.free_flow)
        if self.one_speed is not None:
            times.append(self.one_speed)
        return min(times) if times else None


def one_speed_result(snapshot: Snapshot) -> Result:
    """Every AGV at the least top speed of any AGV on any of its segments, the whole way."""
    speed = float(min(v.v_max.min() for v in snapshot.vehicles))
    vehicles = []
    for v in snapshot.vehicles:
        exits = np.cumsum(v.d) / speed
        enters = np.concatenate(([0.0], exits[:-1]))
        segments = [
            {"id": sid, "velocity": speed, "enter": float(a), "exit": float(b)}
            for sid, a, b in zip(v.path, enters, exits, strict=True)
        ]
        vehicles.append({"id": v.id, "completion_time": float(exits[-1]), "segments": segments})
    times = [x["completion_time"] for x in vehicles]
    return Result.model_validate(
        {
            "status": "feasible",
            "agv_time": sum(times),
            "clearing_time": max(times),
            "vehicles": vehicles,
            "conflicts": [],
        }
    )


def measure(
    layout: str, placement: str, run: int, snapshot: Snapshot, css: Any, options: dict[str, Any]
) -> Case:
    flow = free_flow_result(snapshot)
    check = verify_result(snapshot, flow)
    assert flow.agv_time is not None
    case = Case(
        layout,
        placement,
        run,
        len(snapshot.vehicles),
        flow.agv_time,
        check.passed,
        check.min_separation_delta,
    )
    slow = one_speed_result(snapshot)
    if verify_result(snapshot, slow).passed:
        case.one_speed = slow.agv_time
    for name, extra in MODELS.items():
        if name not in options["models"]:
            continue
        opts = SolveOptions(time_limit=options["time_limit"], diagnose=False, **extra)
        started = time.perf_counter()
        try:
            result = solve_snapshot(snapshot, css, opts)
        except AgvcoordError as exc:  # a crash of the model is a finding, not the end of the run
            seconds = time.perf_counter() - started
            case.answers[name] = Answer("error", None, seconds, str(exc))
            continue
        seconds = time.perf_counter() - started
        agv_time = result.agv_time if result.status != "infeasible" else None
        case.answers[name] = Answer(result.status, agv_time, seconds, result.reason or "")
    return case


def load_layouts(
    names: Iterable[str], shared: Path, work: Path
) -> tuple[list[Layout], list[str], Path | None]:
    """The layouts, the notes on those skipped, and the crossover case's snapshot if present."""
    layouts, notes = [], []
    case: Path | None = None
    for name in names:
        if name != "demo01":
            roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
            layouts.append(Layout(name, roadmap, precompute(roadmap)))
            continue
        plant = SAMPLES / "opentcs-demo01" / "Demo-01.xml"
        target = work / "demo01.yaml"
        subprocess.run(
            [sys.executable, "-m", "agvcoord", "import", "opentcs", str(plant), "-o", str(target)],
            check=True,
            capture_output=True,
        )
        roadmap = read_roadmap(target)
        layouts.append(Layout(name, roadmap, precompute(roadmap), start_inside=True))
        crossover = shared / "cases" / "demo01-crossover.json"
        if crossover.is_file():
            case = work / crossover.name
            shutil.copyfile(crossover, case)
        else:
            notes.append(f"the crossover case is skipped: {crossover} is absent")
    return layouts, notes, case


def share(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.0f}%)" if n else "-"


def mean_worst(values: list[float]) -> str:
    return f"{np.mean(values):.3f} / {max(values):.3f}" if values else "-"


def summary_row(cases: list[Case], model: str) -> list[str]:
    answers = [(c, c.answers[model]) for c in cases]
    safe = [(c, a) for c, a in answers if c.safe]
    infeasible_safe = sum(a.status == "infeasible" for _, a in safe)
    worse_safe = sum(
        a.agv_time is not None and a.agv_time > c.free_flow * (1 + WORSE_RTOL) for c, a in safe
    )
    over_flow = [a.agv_time / c.free_flow for c, a in answers if a.agv_time is not None]
    over_best = [
        a.agv_time / best
        for c, a in answers
        if a.agv_time is not None and (best := c.best) is not None
    ]
    mix = [sum(a.status == s for _, a in answers) for s in ("optimal", "feasible", "infeasible")]
    errors = sum(a.status == "error" for _, a in answers)
    ms = [a.seconds * 1e3 for _, a in answers]
    return [
        str(len(cases)),
        share(len(safe), len(cases)),
        share(infeasible_safe, len(safe)),
        share(worse_safe, len(safe)),
        mean_worst(over_flow),
        mean_worst(over_best),
        f"{100 * (mix[0] + mix[1]) / len(cases):.0f}%",
        "/".join(map(str, mix)) + (f" +{errors} err" if errors else ""),
        f"{np.median(ms):.1f} / {np.percentile(ms, 95):.1f}",
    ]


HEADER = [
    "layout",
    "placement",
    "model",
    "snapshots",
    "full speed safe",
    "infeasible where safe",
    "worse where safe",
    "AGV-Time / free flow, mean / worst",
    "AGV-Time / best, mean / worst",
    "schedule",
    "opt/feas/inf",
    "solve ms, median / p95",
]


def table(groups: list[tuple[str, str, list[Case]]], models: list[str]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for layout, placement, cases in groups:
        if not cases:
            continue
        for model in models:
            lines.append(
                "| " + " | ".join([layout, placement, model, *summary_row(cases, model)]) + " |"
            )
    return "\n".join(lines)


def write_csv(path: Path, cases: list[Case], models: list[str]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "layout",
                "placement",
                "run",
                "n_agvs",
                "free_flow_agv_time",
                "full_speed_safe",
                "free_flow_closest_delta",
                "best_agv_time",
                "model",
                "status",
                "agv_time",
                "seconds",
                "reason",
            ]
        )
        for c in cases:
            for model in models:
                a = c.answers[model]
                writer.writerow(
                    [
                        c.layout,
                        c.placement,
                        c.run,
                        c.n_agvs,
                        f"{c.free_flow:.9g}",
                        c.safe,
                        "" if c.closest_delta is None else f"{c.closest_delta:.6g}",
                        "" if c.best is None else f"{c.best:.9g}",
                        model,
                        a.status,
                        "" if a.agv_time is None else f"{a.agv_time:.9g}",
                        f"{a.seconds:.6f}",
                        a.reason,
                    ]
                )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=280, help="snapshots per layout and placement")
    parser.add_argument("--quick", action="store_true", help="7 runs (one per AGV count)")
    parser.add_argument("--models", default=",".join(DEFAULT_MODELS))
    parser.add_argument(
        "--layouts",
        default="plain-crossing,crossing-turns,t-junction,double-lane,warehouse,demo01",
    )
    parser.add_argument("--placements", default="random,queued,merge")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument(
        "--shared", type=Path, default=ROOT.parent / "shared", help="the shared data folder"
    )
    parser.add_argument("--out", type=Path, help="CSV file: one row per snapshot and model")
    args = parser.parse_args()
    runs = 7 if args.quick else args.runs
    models = args.models.split(",")
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        parser.error(f"unknown model(s) {', '.join(unknown)}; choose from {', '.join(MODELS)}")
    placements = args.placements.split(",")
    options = {"models": models, "time_limit": args.time_limit}
    started = time.perf_counter()
    print(
        f"benchmarks/model.py: {runs} runs per layout and placement, seed {args.seed}, "
        f"time limit {args.time_limit:g} s, models {', '.join(models)}; "
        f"{datetime.date.today()}, python {sys.version.split()[0]}, {platform.machine()}, "
        f"{os.cpu_count()} cores",
        flush=True,
    )
    with tempfile.TemporaryDirectory(prefix="agvcoord-model-") as tmp:
        layouts, notes, crossover = load_layouts(args.layouts.split(","), args.shared, Path(tmp))
        for note in notes:
            print(f"note: {note}")
        # Warm up imports and solver libraries so the first run is not charged for them.
        warm = random_snapshot(layouts[0].roadmap, layouts[0].pre, 2, np.random.default_rng(0))
        measure("warm-up", "-", 0, warm, layouts[0].pre.css, options)
        cases: list[Case] = []
        groups: list[tuple[str, str, list[Case]]] = []
        for layout in layouts:
            for placement in placements:
                if placement == "merge" and not merge_nodes(
                    layout.roadmap, max(layout.pre.sectors, key=lambda s: len(s.segments)).segments
                ):
                    continue  # no merge in this layout's sector
                group: list[Case] = []
                unplaced = 0
                for run in range(runs):
                    try:
                        snapshot = draw(layout, placement, run, args.seed)
                    except AgvcoordError:
                        unplaced += 1
                        continue
                    group.append(
                        measure(layout.name, placement, run, snapshot, layout.pre.css, options)
                    )
                if unplaced:
                    print(
                        f"note: {layout.name}/{placement}: {unplaced} of {runs} snapshots "
                        "could not be placed"
                    )
                groups.append((layout.name, placement, group))
                cases += group
        named: list[Case] = []
        if crossover is not None:
            job = read_job(crossover)
            named.append(measure("demo01", "crossover case", 0, job.snapshot, job.pre.css, options))
    totals = [
        ("all", placement, [c for c in cases if c.placement == placement])
        for placement in placements
    ]
    totals.append(("all", "all", cases))
    print("\nAll layouts, and the Demo-01 crossover case:\n")
    print(table([*totals, ("demo01", "crossover case", named)], models))
    print("\nPer layout and placement:\n")
    print(table(groups, models))
    for c in named:
        answers = ", ".join(
            f"{m} {c.answers[m].status} {c.answers[m].agv_time or float('nan'):.1f} s"
            for m in models
        )
        print(
            f"\ncrossover case: free flow {c.free_flow:.1f} s "
            f"({'safe' if c.safe else 'not safe'}, closest {c.closest_delta:.2f} delta); {answers}"
        )
    print()
    for m in models:
        infeasible = [c.answers[m] for c in cases if c.answers[m].status == "infeasible"]
        at_start = sum(a.reason.startswith("already in conflict at time 0") for a in infeasible)
        errors = [c for c in cases if c.answers[m].status == "error"]
        print(
            f"{m}: {at_start} of {len(infeasible)} infeasible answers say 'already in conflict "
            f"at time 0'; {len(errors)} errors"
        )
        for c in errors:
            print(f"  error on {c.layout}/{c.placement} run {c.run}: {c.answers[m].reason}")
        plain = m.removesuffix("+wait")
        if plain != m and plain in models:
            stuck = [c for c in cases if c.answers[plain].status == "infeasible"]
            solved = sum(c.answers[m].agv_time is not None for c in stuck)
            print(f"  {m} has a schedule for {solved} of the {len(stuck)} infeasible with {plain}")
    print(f"\n{len(cases)} snapshots, {time.perf_counter() - started:.0f} s")
    if args.out:
        write_csv(args.out, cases + named, models)


if __name__ == "__main__":
    main()
