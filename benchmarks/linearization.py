"""What the geometry model's top-speed bound of in-segment times costs, for the orders it picks.

Usage:
    python benchmarks/linearization.py [--runs 70] [--layouts NAME,...] [--shared DIR]

The ``geometry`` model bounds a time inside a segment through the segment's ends at top speed
(docs/format.md section 1), so that the order search runs on difference constraints. With
one speed per segment the time at an inside position is exactly linear in ``phi = 1/v``
too, so for fixed orders an exact linear program exists: every rectangle ``[p1, p2] x
[q1, q2]`` of a conflict, with its order, is the row ``T_first(exit) + margin <=
T_second(enter)`` with the times written exactly. This benchmark takes the orders of each
``geometry`` answer that is not free flow (the ``first`` of each conflict), solves that exact
program with HiGHS (scipy's ``linprog``), verifies its schedule with ``verify_result``, and
reports how much lower its AGV-Time is: what searching on the exact program would gain at
most for those orders. Snapshots as in ``benchmarks/model.py`` (same layouts, placements and
seeds), 2 to 8 AGVs.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_matrix

sys.path.insert(0, str(Path(__file__).resolve().parent))

from model import PLACEMENTS, draw, load_layouts

from agvcoord.errors import AgvcoordError
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.conflicts import rectangles
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import build_zones, colliding_positions


def exact_program(
    snapshot: Snapshot, css: Any, firsts: dict[tuple[str, str, int], str]
) -> tuple[float, np.ndarray] | None:
    """The least AGV-Time of one speed per segment with every rectangle's order exact.

    ``firsts`` maps ``(a id, b id, group)`` to who goes first. None when HiGHS finds no
    schedule (the orders need the bound's slack somewhere, which cannot happen: the
    geometry answer itself satisfies the exact rows).
    """
    pairs = colliding_positions(snapshot, css)
    found = rectangles(snapshot, pairs)
    vehicles = snapshot.vehicles
    offsets = np.concatenate(([0], np.cumsum([len(v.d) for v in vehicles]))).astype(int)
    n = int(offsets[-1])
    d = np.concatenate([v.d for v in vehicles])
    bounds = list(
        zip(
            np.concatenate([1 / v.v_max for v in vehicles]),
            np.concatenate([1 / v.v_min for v in vehicles]),
            strict=True,
        )
    )
    at = [np.concatenate(([0.0], np.cumsum(v.d))) for v in vehicles]
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []

    def time_at(i: int, p: float, sign: float, row: int) -> None:
        """Append ``sign * T_i(p)``: the segments before ``p`` whole, its own in part."""
        k = int(np.clip(np.searchsorted(at[i], p, side="right") - 1, 0, len(vehicles[i].d) - 1))
        for j in range(k):
            rows.append(row)
            cols.append(int(offsets[i]) + j)
            vals.append(sign * float(vehicles[i].d[j]))
        rows.append(row)
        cols.append(int(offsets[i]) + k)
        vals.append(sign * max(0.0, p - float(at[i][k])))

    count = 0
    if found is not None:
        table, pair_keys, i_pair, i_row, q1, q2, group = found
        names = [v.id for v in vehicles]
        for pair, row, lo, hi, g in zip(i_pair, i_row, q1, q2, group, strict=True):
            a, b = pair_keys[int(pair)]
            first = firsts.get((names[a], names[b], int(g)))
            if first is None:
                continue
            p1, p2 = float(table.row_p1[row]), float(table.row_p2[row])
            if first == names[a]:  # T_a(p2) - T_b(q1) <= 0
                time_at(a, p2, 1.0, count)
                time_at(b, float(lo), -1.0, count)
            else:  # T_b(q2) - T_a(p1) <= 0
                time_at(b, float(hi), 1.0, count)
                time_at(a, p1, -1.0, count)
            count += 1
    A = csr_matrix((vals, (rows, cols)), shape=(count, n)) if count else None
    out = linprog(d, A_ub=A, b_ub=np.zeros(count) if count else None, bounds=bounds, method="highs")
    if out.status != 0:
        return None
    return float(out.fun), out.x


def result_of(snapshot: Snapshot, phi: np.ndarray) -> Result:
    vehicles, k = [], 0
    for v in snapshot.vehicles:
        t, segs = 0.0, []
        for j, sid in enumerate(v.path):
            dt = float(v.d[j] * phi[k + j])
            segs.append(
                {"id": sid, "velocity": 1 / phi[k + j], "enter": t, "exit": t + dt, "wait": 0.0}
            )
            t += dt
        k += len(v.path)
        vehicles.append({"id": v.id, "completion_time": t, "segments": segs})
    total = sum(v["completion_time"] for v in vehicles)
    return Result.model_validate(
        {
            "status": "feasible",
            "agv_time": total,
            "clearing_time": max(v["completion_time"] for v in vehicles),
            "vehicles": vehicles,
            "conflicts": [],
        }
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=70, help="snapshots per layout and placement")
    parser.add_argument(
        "--layouts", default="plain-crossing,crossing-turns,t-junction,double-lane,warehouse,demo01"
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--shared", type=Path, default=Path(__file__).resolve().parent.parent.parent / "shared"
    )
    args = parser.parse_args()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        layouts, notes, _ = load_layouts(args.layouts.split(","), args.shared, Path(work))
        for note in notes:
            print(note, file=sys.stderr)
        ratios: list[float] = []
        counted = {"free flow": 0, "infeasible": 0, "compared": 0, "exact failed verify": 0}
        for layout in layouts:
            for placement in PLACEMENTS:
                for run in range(args.runs):
                    try:
                        snapshot = draw(layout, placement, run, args.seed)
                    except AgvcoordError:
                        continue
                    answer = solve_snapshot(snapshot, layout.pre.css, SolveOptions(diagnose=False))
                    extra = answer.model_extra or {}
                    if answer.status == "infeasible":
                        counted["infeasible"] += 1
                        continue
                    if extra.get("report", {}).get("free_flow"):
                        counted["free flow"] += 1
                        continue
                    # A conflict is named after the first zone of its group.
                    first_of = {c.zone: c.first for c in answer.conflicts}
                    names = [v.id for v in snapshot.vehicles]
                    firsts: dict[tuple[str, str, int], str] = {}
                    for z in build_zones(snapshot, layout.pre.css, "geometry"):
                        key = (names[z.a], names[z.b], z.group)
                        if key not in firsts and f"z{z.index + 1}" in first_of:
                            firsts[key] = first_of[f"z{z.index + 1}"]
                    exact = exact_program(snapshot, layout.pre.css, firsts)
                    assert answer.agv_time is not None
                    if exact is None:
                        counted["exact failed verify"] += 1
                        continue
                    value, phi = exact
                    if not verify_result(snapshot, result_of(snapshot, phi)).passed:
                        counted["exact failed verify"] += 1
                        continue
                    counted["compared"] += 1
                    ratios.append(answer.agv_time / value)
    r = np.array(ratios)
    print(
        f"benchmarks/linearization.py: {args.runs} runs per layout and placement, seed "
        f"{args.seed}, python {platform.python_version()}, {time.perf_counter() - started:.0f} s"
    )
    print(", ".join(f"{k}: {v}" for k, v in counted.items()))
    if len(r):
        print(
            f"geometry AGV-Time over the exact program's, same orders: mean {r.mean():.4f}, "
            f"median {np.median(r):.4f}, p95 {np.percentile(r, 95):.4f}, worst {r.max():.4f}; "
            f"{int((r > 1 + 1e-6).sum())} of {len(r)} above 1"
        )


if __name__ == "__main__":
    main()
