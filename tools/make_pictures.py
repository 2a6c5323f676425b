"""Regenerate the pictures of the README in docs/pictures/: `python tools/make_pictures.py`.

Every picture comes from a bundled sample through the same functions as `agvcoord plot`, and
the sectors of openTCS Demo-01 from ``../shared/data`` when that folder is there.
"""

from __future__ import annotations

import io
import time
from pathlib import Path

from agvcoord.draw import (
    plot_coordination,
    plot_roadmap,
    plot_schedule,
    plot_trace_frame,
    save_figure,
)
from agvcoord.geometry.precompute import precompute
from agvcoord.io.disk import read_document
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.io.layout import import_layout
from agvcoord.io.traces import read_frames
from agvcoord.model.document import Document
from agvcoord.model.roadmap import load_roadmap
from agvcoord.model.tasks import load_tasks
from agvcoord.sim.simulation import simulate_warehouse
from agvcoord.solve.coordination import solve_snapshot

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "pictures"


def timed(name: str, make) -> None:
    start = time.perf_counter()
    fig = make()
    save_figure(fig, OUT / name)
    print(f"wrote {OUT / name} in {time.perf_counter() - start:.2f} s")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    samples = ROOT / "samples"
    warehouse = read_roadmap(samples / "warehouse" / "roadmap.yaml")
    warehouse_pre = precompute(warehouse)
    timed("warehouse-roadmap.png", lambda: plot_roadmap(warehouse, warehouse_pre))
    turns = read_roadmap(samples / "crossing-turns" / "roadmap.yaml")
    timed(
        "crossing-turns-css.png", lambda: plot_roadmap(turns, precompute(turns), segment="w_left1")
    )
    job = read_job(samples / "crossing-4way" / "four-crossing.json")
    result = solve_snapshot(job.snapshot, job.pre.css)
    timed("four-crossing-schedule.png", lambda: plot_schedule(job.snapshot, result))
    pair = read_job(samples / "crossing-4way" / "simultaneous.json")
    pair_result = solve_snapshot(pair.snapshot, pair.pre.css)
    timed(
        "simultaneous-coordination.png",
        lambda: plot_coordination(pair.snapshot, pair_result, "east", "north"),
    )
    tasks = load_tasks(read_document(samples / "warehouse" / "tasks.yaml"), warehouse)
    buffer = io.StringIO()
    simulate_warehouse(warehouse, warehouse_pre, tasks, "optimized", trace=buffer)
    trace = OUT / ".warehouse.trace.jsonl"
    trace.write_text(buffer.getvalue())
    frames = read_frames(trace)
    trace.unlink()
    frame = min(frames, key=lambda f: abs(float(f["t"]) - 60.0))
    timed("warehouse-t60.png", lambda: plot_trace_frame(warehouse, frame, warehouse.delta))
    demo = ROOT.parent / "shared" / "data" / "opentcs" / "Demo-01.xml"
    if demo.is_file():
        plant = load_roadmap(Document(import_layout("opentcs", demo).roadmap, str(demo)))
        timed("demo01-sectors.png", lambda: plot_roadmap(plant, precompute(plant), labels=False))
    else:
        print(f"{demo} is not here: demo01-sectors.png left as it is")


if __name__ == "__main__":
    main()
