"""Properties on random roadmaps and snapshots: every answer verified, exact never beaten.

A random case is a junction of random lanes (straight or bent, random directions, all passing
near the centre so that they cross) and random AGVs converging on it, or a random merge
(two or three branches, straight or bent, into one lane), or one of the samples with
polyline turns (``tjunction``, ``merge``). For every case, every zone model and every
method: a schedule passes `verify`, or the answer is `infeasible` with a reason; no AGV-Time
is below free flow (every AGV alone at top speed); wherever free flow itself passes
`verify`, every method but `paper` returns it, ``optimal``; `exact` (and `milp`) is never
worse than another method on the same model and finds a schedule wherever one does; the same
input gives the same answer. Where there are few order decisions, every claim of a proof is
checked against all orders by HiGHS, with none of the order code: an ``optimal`` value is the
least over them (or free flow, when free flow is safe), and ``infeasibility_proven`` means
that none has a schedule.

`paper` runs on ``pair`` zones when given ``geometry`` (its program knows whole segments
only), so on ``geometry`` it is compared with free flow only. `negotiated` is held to the
same as `milp` and `heuristic` on ``geometry`` where its schedule never stands still; where it
does, `exact --allow-wait` is asked too. On ``geometry``, a proof of infeasibility is also
tried against the exact interpolated programs of all orders (the time inside a segment is
linear in its one speed): a verified schedule from one refutes it, and fails the test (the
order search's top-speed bound alone once gave such false proofs; the exact-times program
now decides where the two bounds do not meet). ``exact --allow-wait`` on ``geometry`` must
never prove infeasible what ``negotiated`` schedules by standing still; on ``pair`` and
``segment``, where AGVs wait only outside every zone, such cases are counted
(``WAITING_REFUTED``, printed by the campaign).

AGVs are placed before the intersection area, or anywhere up to its end (``start_inside``,
so that some already stand inside conflict zones and mid-segment); queued one behind another
1.5 delta apart (:func:`agvcoord.sim.scenarios.queued_snapshot`); on the branches of a merge
(:func:`agvcoord.sim.scenarios.merge_snapshot`); and as swaps, two AGVs each starting inside its
zone with the other's path (the placements that found a false proof of infeasibility, issue
13).

CI runs a few hundred cases. The long campaign: `AGVCOORD_CAMPAIGN=10000 python -m pytest
tests/test_properties.py -k campaign -s` checks 10,000 snapshots, most on the default model
``geometry`` with every kind of placement (every third random junction also on ``pair`` or
``segment``; random cases in which the AGVs cannot be placed are drawn again) and prints
the counts.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable
from functools import cache

import numpy as np
import pytest
from conftest import SAMPLES, examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.errors import AgvcoordError
from agvcoord.geometry.precompute import Precomputed, precompute
from agvcoord.io.files import read_roadmap
from agvcoord.model.document import Document
from agvcoord.model.result import Result
from agvcoord.model.roadmap import Roadmap, load_roadmap
from agvcoord.model.snapshot import Snapshot, SnapshotFile, build_snapshot
from agvcoord.sim.scenarios import merge_snapshot, queued_snapshot, random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.free_flow import free_flow_result
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import Zone, build_zones

METHODS = ("exact", "milp", "heuristic", "paper", "negotiated")
#: Methods whose schedules ``exact`` must never lose to, per zone model: on ``geometry``,
#: ``paper`` runs on ``pair`` zones, another model.
COMPARED = {
    "geometry": ("milp", "heuristic", "negotiated"),
    "pair": ("milp", "heuristic", "paper"),
    "segment": ("milp", "heuristic", "paper"),
}
#: Placements of AGVs: name -> draw(roadmap, precomputed, n_agvs, rng).
PLACEMENTS: dict[str, Callable[[Roadmap, Precomputed, int, np.random.Generator], Snapshot]] = {
    "random": lambda r, p, n, rng: random_snapshot(r, p, n, rng, max_tries=20),
    "inside": lambda r, p, n, rng: random_snapshot(r, p, n, rng, max_tries=20, start_inside=True),
    "queued": lambda r, p, n, rng: queued_snapshot(
        r, p, n, rng, max_tries=20, queues=1 + int(rng.integers(min(n, 3)))
    ),
    "merge": lambda r, p, n, rng: merge_snapshot(r, p, n, rng, max_tries=20),
    # close followers: queued just over delta apart, where the rows at a start matter most
    "close": lambda r, p, n, rng: queued_snapshot(
        r,
        p,
        n,
        rng,
        max_tries=20,
        queues=1 + int(rng.integers(min(n, 3))),
        spacing=r.delta * float(rng.uniform(1.0005, 1.2)),
    ),
}
#: Samples with polyline turns (``via``) and merges.
CURVED_SAMPLES = ("tjunction", "merge")


def random_junction(rng: np.random.Generator, n_lanes: int, bent: bool) -> dict:
    nodes, segments = [], []
    for lane in range(n_lanes):
        angle = rng.uniform(0, np.pi)
        offset = rng.uniform(-2.5, 2.5)
        direction = np.array([np.cos(angle), np.sin(angle)])
        normal = np.array([-direction[1], direction[0]])
        sign = 1 if rng.random() < 0.5 else -1
        stations = np.linspace(-14, 14, int(rng.integers(5, 9)))
        pts = [sign * s * direction + offset * normal for s in stations]
        for k, p in enumerate(pts):
            nodes.append(
                {"id": f"L{lane}N{k}", "x": round(float(p[0]), 4), "y": round(float(p[1]), 4)}
            )
        for k in range(len(pts) - 1):
            seg = {"id": f"L{lane}s{k}", "from": f"L{lane}N{k}", "to": f"L{lane}N{k + 1}"}
            if bent and rng.random() < 0.4:
                mid = (pts[k] + pts[k + 1]) / 2 + rng.uniform(-0.8, 0.8) * normal
                seg["via"] = [[round(float(mid[0]), 4), round(float(mid[1]), 4)]]
            segments.append(seg)
    return {
        "name": "random",
        "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
        "nodes": nodes,
        "segments": segments,
    }


def random_merge(rng: np.random.Generator, bent: bool) -> dict:
    """Two or three branches from random directions into node ``M``, one lane on from it.

    A bent segment is a polyline through one point off its chord, as the turns of a plant
    are; the branches' last segments end at ``M`` from directions at least 25 degrees apart.
    """
    out = rng.uniform(0, 2 * np.pi)
    n_branches = int(rng.integers(2, 4))
    spread = np.sort(rng.uniform(-1.3, 1.3, n_branches))
    while np.any(np.diff(spread) < 0.45):
        spread = np.sort(rng.uniform(-1.3, 1.3, n_branches))
    nodes = [{"id": "M", "x": 0.0, "y": 0.0}]
    segments = []

    def lane(name: str, pts: list[np.ndarray], ids: list[str]) -> None:
        for k in range(len(pts) - 1):
            seg = {"id": f"{name}{k}", "from": ids[k], "to": ids[k + 1]}
            if bent and rng.random() < 0.5:
                chord = pts[k + 1] - pts[k]
                normal = np.array([-chord[1], chord[0]]) / np.hypot(*chord)
                mid = (pts[k] + pts[k + 1]) / 2 + rng.uniform(-0.2, 0.2) * np.hypot(*chord) * normal
                seg["via"] = [[round(float(mid[0]), 4), round(float(mid[1]), 4)]]
            segments.append(seg)

    def points(angle: float, stations: np.ndarray, prefix: str) -> tuple[list, list[str]]:
        direction = np.array([np.cos(angle), np.sin(angle)])
        pts, ids = [], []
        for k, s in enumerate(stations):
            if s == 0:
                pts.append(np.zeros(2))
                ids.append("M")
                continue
            p = s * direction
            pts.append(p)
            ids.append(f"{prefix}N{k}")
            nodes.append({"id": ids[-1], "x": round(float(p[0]), 4), "y": round(float(p[1]), 4)})
        return pts, ids

    pts, ids = points(out, np.linspace(0, 14, int(rng.integers(3, 7))), "X")
    lane("x", pts, ids)
    for b, turn in enumerate(spread):
        pts, ids = points(out + np.pi + turn, np.linspace(14, 0, int(rng.integers(3, 7))), f"B{b}")
        lane(f"b{b}_", pts, ids)
    return {
        "name": "random-merge",
        "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
        "nodes": nodes,
        "segments": segments,
    }


#: Up to this many order decisions (zones, or groups of zones on ``geometry``), every proof
#: is checked against all 2**decisions orders.
BRUTE_FORCE_ZONES = 8


def order_decisions(zones: list[Zone]) -> list[list[Zone]]:
    """The independent order choices: one per zone, or per group where zones have one
    (``geometry``: the zones of a connected part of the colliding set share their order)."""
    decisions: dict[tuple[str, int], list[Zone]] = {}
    for z in zones:
        decisions.setdefault(("group", z.group) if z.group >= 0 else ("zone", z.index), []).append(
            z
        )
    for members in decisions.values():
        assert len({(z.a, z.b) for z in members}) == 1, "a group of zones of two pairs"
    return list(decisions.values())


def order_program(
    snapshot: Snapshot, decisions: list[list[Zone]], firsts: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``c, G, h, bounds`` of the linear program in ``phi`` for these orders, built here.

    The time AGV ``i`` passes boundary ``b`` is ``sum_{k<b} d_ik phi_ik``. ``first`` before
    ``second`` in a zone is ``T_first(exit) - slack(first) <= T_second(enter)`` (margin 0):
    the ``geometry`` zone's slack is the part of its boundary segments outside the conflict,
    at top speed (zero on the other models).
    """
    vehicles = snapshot.vehicles
    offsets = np.concatenate(([0], np.cumsum([len(v.path) for v in vehicles]))).astype(int)
    d = np.concatenate([v.d for v in vehicles])
    rows, h = [], []
    for members, first in zip(decisions, firsts, strict=True):
        for z in members:
            second = z.other(first)
            row = np.zeros(len(d))
            lo = offsets[first]
            row[lo : lo + z.exit_boundary(first)] += d[lo : lo + z.exit_boundary(first)]
            lo = offsets[second]
            row[lo : lo + z.enter_boundary(second)] -= d[lo : lo + z.enter_boundary(second)]
            rows.append(row)
            h.append(z.slack(first))
    bounds = np.column_stack(
        (
            np.concatenate([1 / v.v_max for v in vehicles]),
            np.concatenate([1 / v.v_min for v in vehicles]),
        )
    )
    return d, np.array(rows).reshape(len(rows), len(d)), np.array(h), bounds


def rectangle_program(
    snapshot: Snapshot, css: dict, decisions: list[list[Zone]], firsts: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``geometry`` model itself for these orders, built here: per rectangle of
    ``agvcoord.solve.conflicts.rectangles``, ``T_first(its exit) <= T_second(its entry)`` with the
    time at a position inside a segment exact (``sum d phi`` before it, ``(p - start) phi``
    in it), no waiting."""
    from agvcoord.solve.conflicts import rectangles
    from agvcoord.solve.zones import colliding_positions

    vehicles = snapshot.vehicles
    offsets = np.concatenate(([0], np.cumsum([len(v.path) for v in vehicles]))).astype(int)
    d = np.concatenate([v.d for v in vehicles])
    at = [np.concatenate(([0.0], np.cumsum(v.d))) for v in vehicles]
    first_of = {m[0].group: f for m, f in zip(decisions, firsts, strict=True)}

    def time_row(i: int, p: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(at[i], p, side="right") - 1, 0, len(vehicles[i].d) - 1))
        row = np.zeros(len(d))
        lo = offsets[i]
        row[lo : lo + k] = d[lo : lo + k]
        row[lo + k] = max(p - at[i][k], 0.0)
        return row

    table, pairs, pair, rowi, q1, q2, group = rectangles(
        snapshot, colliding_positions(snapshot, css)
    )
    rows = []
    for k, r, lo, hi, g in zip(pair, rowi, q1, q2, group, strict=True):
        a, b = pairs[k]
        if first_of[int(g)] == a:
            rows.append(time_row(a, float(table.row_p2[r])) - time_row(b, float(lo)))
        else:
            rows.append(time_row(b, float(hi)) - time_row(a, float(table.row_p1[r])))
    bounds = np.column_stack(
        (
            np.concatenate([1 / v.v_max for v in vehicles]),
            np.concatenate([1 / v.v_min for v in vehicles]),
        )
    )
    return d, np.array(rows).reshape(len(rows), len(d)), np.zeros(len(rows)), bounds


def least_over_all_orders(snapshot: Snapshot, built: list[Zone], css: dict | None = None) -> float:
    """The least AGV-Time over every order of every decision, each a linear program for HiGHS.

    Nothing of the order search takes part: orders that close a cycle are simply infeasible
    programs. Infinity when no order has a schedule. ``geometry`` zones (with ``css``): the
    model's own rectangles with exact times (:func:`rectangle_program`).
    """
    from scipy.optimize import linprog

    decisions = order_decisions(built)
    geometry = css is not None and bool(built) and built[0].a_span is not None
    best = np.inf
    for bits in range(2 ** len(decisions)):
        firsts = [m[0].a if bits >> k & 1 else m[0].b for k, m in enumerate(decisions)]
        if geometry:
            assert css is not None
            c, G, h, bounds = rectangle_program(snapshot, css, decisions, firsts)
        else:
            c, G, h, bounds = order_program(snapshot, decisions, firsts)
        if G.shape[0] == 0:
            return float(c @ bounds[:, 0])
        res = linprog(c, A_ub=G, b_ub=h, bounds=bounds, method="highs")
        if res.status == 0:
            best = min(best, float(res.fun))
        else:
            assert res.status == 2, res.message  # infeasible, nothing else
    return best


def interpolated_program(
    snapshot: Snapshot, decisions: list[list[Zone]], firsts: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`order_program`, with the time at a position inside a segment exact.

    ``T_i(p) = T_i(start of p's segment) + (p - start) phi`` is linear in ``phi`` too, so
    ``first`` before ``second`` over a zone of arc-length spans is ``T_first(its exit) <=
    T_second(its entry)`` exactly, where the product bounds both through top speed (the
    zone's slack, exact only at top speed). Only for zones with spans (``geometry``).
    """
    vehicles = snapshot.vehicles
    offsets = np.concatenate(([0], np.cumsum([len(v.path) for v in vehicles]))).astype(int)
    d = np.concatenate([v.d for v in vehicles])

    def time_row(vehicle: int, position: int, at: float) -> np.ndarray:
        row = np.zeros(len(d))
        lo = offsets[vehicle]
        row[lo : lo + position] = d[lo : lo + position]
        start = float(np.sum(vehicles[vehicle].d[:position]))
        row[lo + position] = min(max(at - start, 0.0), d[lo + position])
        return row

    rows = []
    for members, first in zip(decisions, firsts, strict=True):
        for z in members:
            second = z.other(first)
            f_span, s_span = z.span(first), z.span(second)
            assert f_span is not None and s_span is not None
            leave = time_row(first, z.positions(first)[-1], f_span[1])
            enter = time_row(second, z.positions(second)[0], s_span[0])
            rows.append(leave - enter)
    bounds = np.column_stack(
        (
            np.concatenate([1 / v.v_max for v in vehicles]),
            np.concatenate([1 / v.v_min for v in vehicles]),
        )
    )
    return d, np.array(rows).reshape(len(rows), len(d)), np.zeros(len(rows)), bounds


def schedule_of(snapshot: Snapshot, phi: np.ndarray) -> Result:
    """The result of these inverse speeds, one per AGV and segment, no waiting."""
    vehicles, k = [], 0
    for v in snapshot.vehicles:
        t, segments = 0.0, []
        for sid, d in zip(v.path, v.d, strict=True):
            segments.append({"id": sid, "velocity": 1 / phi[k], "enter": t, "exit": t + d * phi[k]})
            t += d * phi[k]
            k += 1
        vehicles.append({"id": v.id, "completion_time": t, "segments": segments})
    completions = [v["completion_time"] for v in vehicles]
    return Result.model_validate(
        {
            "status": "feasible",
            "agv_time": sum(completions),
            "clearing_time": max(completions),
            "vehicles": vehicles,
            "conflicts": [],
        }
    )


def refuting_schedule(snapshot: Snapshot, built: list[Zone]) -> Result | None:
    """A schedule that passes `verify`, from some order of the exact interpolated programs
    (or None): it refutes any proof that the snapshot has no schedule without waiting."""
    from scipy.optimize import linprog

    decisions = order_decisions(built)
    for bits in range(2 ** len(decisions)):
        firsts = [m[0].a if bits >> k & 1 else m[0].b for k, m in enumerate(decisions)]
        c, G, h, bounds = interpolated_program(snapshot, decisions, firsts)
        res = linprog(c, A_ub=G, b_ub=h, bounds=bounds, method="highs")
        if res.status == 0:
            result = schedule_of(snapshot, np.clip(res.x, bounds[:, 0], bounds[:, 1]))
            if verify_result(snapshot, result).passed:
                return result
    return None


#: Snapshots where ``exact --allow-wait`` proves infeasible what ``negotiated`` schedules
#: by standing AGVs still inside zones, as ``(zones, seed)`` (see :func:`check_waiting`).
WAITING_REFUTED: list[tuple[str, int]] = []


def check_proofs(
    snapshot: Snapshot,
    css: dict,
    zones: str,
    results: dict,
    free_flow: float,
    seed: int,
    tally: Counter,
) -> None:
    """Every ``optimal`` and every proven ``infeasible`` against all orders by HiGHS."""
    built = build_zones(snapshot, css, zones)
    if len(order_decisions(built)) > BRUTE_FORCE_ZONES:
        return
    least = least_over_all_orders(snapshot, built, css)
    tally["proofs checked"] += 1
    assert least >= free_flow * (1 - 1e-9)
    for method, result in results.items():
        if method == "paper" and zones == "geometry":
            continue  # on pair zones: another model
        report = result.model_extra["report"]
        if result.status == "optimal" and report.get("free_flow"):
            # free flow passed verify: its own proof, below every order of the model
            assert result.agv_time == pytest.approx(free_flow, rel=1e-9), method
            assert result.agv_time <= least * (1 + 1e-6), method
        elif result.status == "optimal":
            assert result.agv_time == pytest.approx(least, rel=1e-6), (method, zones)
        elif result.status == "infeasible" and report.get("infeasibility_proven"):
            assert least == np.inf, (method, zones, result.reason, least)
    proven = [
        m
        for m, r in results.items()
        if r.status == "infeasible"
        and r.model_extra["report"].get("infeasibility_proven")
        and not (m == "paper" and zones == "geometry")
    ]
    if zones == "geometry" and proven:
        tally["geometry proofs of infeasibility checked for a schedule"] += 1
        refuted = refuting_schedule(snapshot, built) is not None
        assert not refuted, ("a verified schedule refutes the proof", proven, seed)


def swap_case(rng: np.random.Generator) -> dict:
    """Two lanes that each start beside the other's end: lane A straight along x, lane B
    from beside A's far end over an arc back to beside A's start."""
    lengths = rng.uniform(2.0, 5.0, int(rng.integers(2, 4)))
    xs = np.concatenate(([0.0], np.cumsum(lengths)))
    side = 1 if rng.random() < 0.5 else -1
    near = lambda: side * float(rng.uniform(0.1, 0.95))  # noqa: E731
    b_start = (float(rng.uniform(xs[-2], xs[-1] - 0.3)), near())
    b_end = (float(rng.uniform(xs[0] + 0.3, xs[1])), near())
    apexes = [
        (float(x), side * float(rng.uniform(1.8, 4.0)))
        for x in np.sort(rng.uniform(b_end[0], b_start[0], int(rng.integers(1, 3))))[::-1]
    ]
    nodes = [{"id": f"A{k}", "x": round(float(x), 4), "y": 0.0} for k, x in enumerate(xs)]
    b_points = [b_start, *apexes, b_end]
    nodes += [
        {"id": f"B{k}", "x": round(x, 4), "y": round(y, 4)} for k, (x, y) in enumerate(b_points)
    ]
    segments = [{"id": f"a{k}", "from": f"A{k}", "to": f"A{k + 1}"} for k in range(len(xs) - 1)]
    segments += [
        {"id": f"b{k}", "from": f"B{k}", "to": f"B{k + 1}"} for k in range(len(b_points) - 1)
    ]
    return {
        "name": "swap",
        "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
        "nodes": nodes,
        "segments": segments,
    }


def check_swap(seed: int, zones: str, tally: Counter) -> None:
    rng = np.random.default_rng(seed)
    try:
        roadmap = load_roadmap(Document(swap_case(rng), "<swap>"))
    except AgvcoordError:
        tally["roadmap rejected"] += 1
        return
    pre = precompute(roadmap)
    a = sorted((s for s in roadmap.segments if s.startswith("a")), key=lambda s: int(s[1:]))
    b = sorted((s for s in roadmap.segments if s.startswith("b")), key=lambda s: int(s[1:]))
    start_a = int(rng.integers(len(a) - 1))
    vehicles = [{"id": "v1", "path": a[start_a:]}, {"id": "v2", "path": b}]
    for v in vehicles:
        v["offset"] = round(float(rng.uniform(0, 0.9)) * roadmap.segments[v["path"][0]].length, 6)
    if vehicles[1]["path"][0] in pre.css[vehicles[0]["path"][0]]:
        tally["no snapshot"] += 1
        return
    spec = SnapshotFile.model_validate({"roadmap": "<swap>", "vehicles": vehicles})
    snapshot = build_snapshot(
        spec, Document(spec.model_dump(), "<swap>"), roadmap, {s.id for s in pre.sectors}
    )
    check_snapshot(snapshot, pre, zones, seed, tally)


def check_case(
    seed: int,
    n_lanes: int,
    n_agvs: int,
    bent: bool,
    zones: str,
    tally: Counter,
    start_inside: bool = False,
    placement: str | None = None,
) -> None:
    """A random junction of ``n_lanes`` lanes; AGVs placed by ``placement`` (default:
    ``inside`` with ``start_inside``, else ``random``)."""
    rng = np.random.default_rng(seed)
    try:
        roadmap = load_roadmap(Document(random_junction(rng, n_lanes, bent), "<random>"))
    except AgvcoordError:
        tally["roadmap rejected"] += 1  # e.g. two nodes of different lanes coincide
        return
    placement = placement or ("inside" if start_inside else "random")
    place(roadmap, precompute(roadmap), placement, n_agvs, rng, zones, seed, tally)


def check_merge(seed: int, n_agvs: int, bent: bool, zones: str, tally: Counter) -> None:
    """A random merge, AGVs on its branches (every third case queued instead)."""
    rng = np.random.default_rng(seed)
    try:
        roadmap = load_roadmap(Document(random_merge(rng, bent), "<random-merge>"))
    except AgvcoordError:
        tally["roadmap rejected"] += 1
        return
    placement = "queued" if seed % 3 == 0 else "merge"
    place(roadmap, precompute(roadmap), placement, n_agvs, rng, zones, seed, tally)


@cache
def sample(name: str) -> tuple[Roadmap, Precomputed]:
    roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
    return roadmap, precompute(roadmap)


def check_sample(
    seed: int, name: str, placement: str, n_agvs: int, zones: str, tally: Counter
) -> None:
    """AGVs on a sample with polyline turns, placed by ``placement``."""
    roadmap, pre = sample(name)
    place(roadmap, pre, placement, n_agvs, np.random.default_rng(seed), zones, seed, tally)


def place(
    roadmap: Roadmap,
    pre: Precomputed,
    placement: str,
    n_agvs: int,
    rng: np.random.Generator,
    zones: str,
    seed: int,
    tally: Counter,
) -> None:
    try:
        snapshot = PLACEMENTS[placement](roadmap, pre, n_agvs, rng)
    except AgvcoordError:
        tally["no snapshot"] += 1
        return
    tally[f"placement {placement}"] += 1
    if any(v.offset > 0 for v in snapshot.vehicles):
        tally["AGVs mid-segment"] += 1
    check_snapshot(snapshot, pre, zones, seed, tally)


def total_wait(result: Result) -> float:
    return sum(seg.wait for v in result.vehicles for seg in v.segments)


def check_waiting(
    snapshot: Snapshot, pre, zones: str, seed: int, method: str, tally: Counter
) -> None:
    """A verified schedule that stands AGVs still: exact with waiting must not prove that
    there is none, once AGVs may wait inside zones (issue 14, item 5); today they wait only
    outside every zone (README, --allow-wait), so such a proof is counted, not failed."""
    exact = solve_snapshot(
        snapshot,
        pre.css,
        SolveOptions(
            method="exact", zone_model=zones, diagnose=False, allow_wait=True, time_limit=5.0
        ),
    )
    tally[f"{zones} exact --allow-wait {exact.status}"] += 1
    if exact.status == "infeasible":
        if exact.model_extra["report"]["infeasibility_proven"]:
            # geometry lets AGVs wait at the start of any segment: no excuse there
            assert zones != "geometry", ("--allow-wait proves infeasible", method, seed)
            tally[f"{zones} exact --allow-wait proves infeasible what {method} schedules"] += 1
            WAITING_REFUTED.append((zones, seed))
    else:
        assert verify_result(snapshot, exact).passed, (zones, seed)


def check_snapshot(snapshot: Snapshot, pre, zones: str, seed: int, tally: Counter) -> None:
    free_flow = free_flow_result(snapshot)
    free_flow_safe = verify_result(snapshot, free_flow).passed
    tally[f"{zones} snapshots"] += 1
    tally[f"{zones} free flow safe"] += free_flow_safe
    results = {}
    for method in METHODS:
        options = SolveOptions(method=method, zone_model=zones, diagnose=False, time_limit=5.0)
        result = solve_snapshot(snapshot, pre.css, options)
        results[method] = result
        tally[f"{zones} {method} {result.status}"] += 1
        report = result.model_extra["report"]
        # the lower bound every answer reports is free flow's
        assert report["free_flow_agv_time"] == pytest.approx(free_flow.agv_time, rel=1e-12)
        if result.status == "infeasible":
            assert result.reason, method
        else:
            check = verify_result(snapshot, result)
            assert check.passed, (method, zones, seed, check.problems)
            # nobody is faster than alone at top speed
            assert result.agv_time >= free_flow.agv_time * (1 - 1e-9), (method, zones, seed)
        if free_flow_safe and method != "paper":
            # where full speed is safe, nothing else is an answer
            assert result.status == "optimal", (method, zones, seed, result.reason)
            assert result.agv_time == pytest.approx(free_flow.agv_time, rel=1e-9), (
                method,
                zones,
                seed,
            )
    exact = results["exact"]
    for method in COMPARED[zones]:
        other = results[method]
        if other.status != "infeasible" and total_wait(other) > 0:
            # negotiated stands AGVs still, which exact (without --allow-wait) may not
            tally[f"{zones} {method} waits"] += 1
            check_waiting(snapshot, pre, zones, seed, method, tally)
        elif other.status != "infeasible":
            assert exact.status != "infeasible", (
                f"{method} found a schedule that exact missed ({zones}, seed {seed})"
            )
            assert exact.agv_time <= other.agv_time * (1 + 1e-6) + 1e-9, (method, zones, seed)
    milp = results["milp"]
    if exact.status == "optimal" and milp.status == "infeasible":
        # HiGHS may stop on a solve error; that is allowed only when milp says so honestly.
        assert milp.model_extra["report"]["infeasibility_proven"] is False, seed
        tally["milp solver error"] += 1
    elif exact.status == "optimal" and milp.status == "feasible":
        # HiGHS's time limit stopped it where the exact search proved: its schedule may not
        # beat the optimum, and its bound must not be above it
        assert milp.model_extra["report"]["time_limit_reached"], (zones, seed)
        assert milp.agv_time >= exact.agv_time * (1 - 1e-6), (zones, seed)
        assert milp.model_extra["report"]["bound"] <= exact.agv_time * (1 + 1e-6), (zones, seed)
        tally["milp stopped by its time limit"] += 1
    elif exact.status == "optimal":
        assert milp.status == "optimal", (zones, seed)
        assert milp.agv_time == pytest.approx(exact.agv_time, rel=1e-6), (zones, seed)
    again = solve_snapshot(
        snapshot, pre.css, SolveOptions(method="exact", zone_model=zones, diagnose=False)
    )
    assert again.status == exact.status and again.agv_time == exact.agv_time
    assert [c.first for c in again.conflicts] == [c.first for c in exact.conflicts]
    check_proofs(snapshot, pre.css, zones, results, free_flow.agv_time, seed, tally)


@settings(max_examples=examples(60))
@given(
    seed=st.integers(0, 10**6),
    n_lanes=st.integers(2, 4),
    n_agvs=st.integers(2, 5),
    bent=st.booleans(),
    zones=st.sampled_from(["geometry", "pair", "segment"]),
    placement=st.sampled_from(["random", "inside", "queued", "close"]),
)
def test_random_cases(
    seed: int, n_lanes: int, n_agvs: int, bent: bool, zones: str, placement: str
) -> None:
    check_case(seed, n_lanes, n_agvs, bent, zones, Counter(), placement=placement)


@pytest.mark.parametrize("cases", [30, pytest.param(150, marks=pytest.mark.slow)])
def test_swaps_are_never_proven_infeasible_falsely(cases: int) -> None:
    tally: Counter = Counter()
    for seed in range(cases):
        check_swap(seed, ("geometry", "pair", "segment")[seed % 3], tally)
    # the seeds hold both kinds of answer, and the check ran on most of them
    assert tally["geometry exact optimal"] >= 10 * cases // 150, tally
    assert tally["proofs checked"] >= 100 * cases // 150, tally


@pytest.mark.parametrize(
    ("cases", "least_solved", "least_proofs"),
    [(40, 5, 15), pytest.param(200, 30, 100, marks=pytest.mark.slow)],
)
def test_a_few_hundred_seeded_cases(cases: int, least_solved: int, least_proofs: int) -> None:
    tally: Counter = Counter()
    for seed in range(cases):
        check_case(
            seed,
            2 + seed % 3,
            2 + seed % 4,
            seed % 2 == 0,
            ("geometry", "pair", "segment")[seed % 3],
            tally,
            start_inside=seed // 3 % 3 == 1,
        )
    solved = tally["geometry exact optimal"] + tally["geometry exact infeasible"]
    assert solved >= least_solved, tally
    assert tally["proofs checked"] >= least_proofs, tally


@pytest.mark.parametrize("cases", [3, pytest.param(60, marks=pytest.mark.slow)])
def test_queued_merging_and_curved_placements_on_geometry(cases: int) -> None:
    """Queues 1.5 delta apart and just over delta apart, merges, polyline turns and AGVs
    mid-segment, on the default."""
    tally: Counter = Counter()
    for seed in range(cases):
        check_case(
            seed, 2 + seed % 3, 2 + seed % 4, seed % 2 == 0, "geometry", tally, placement="queued"
        )
        check_case(
            seed, 2 + seed % 3, 2 + seed % 4, seed % 2 == 1, "geometry", tally, placement="close"
        )
        check_merge(seed, 2 + seed % 3, seed % 2 == 1, "geometry", tally)
        name = CURVED_SAMPLES[seed % 2]
        placement = ("queued", "merge", "inside")[seed % 3]
        check_sample(seed, name, placement, 2 + seed % 3, "geometry", tally)
    assert tally["placement queued"] >= 50 * cases // 60, tally
    assert tally["placement close"] >= 45 * cases // 60, tally
    assert tally["placement merge"] >= 50 * cases // 60, tally
    assert tally["placement inside"] >= 5 * cases // 60, tally
    assert tally["AGVs mid-segment"] >= 100 * cases // 60, tally
    # free flow is often safe for queued AGVs, and not always
    assert 0 < tally["geometry free flow safe"] < tally["geometry snapshots"], tally
    assert tally["proofs checked"] >= 60 * cases // 60, tally


#: Two AGVs on the two branches of a merge (a campaign case, seed 11 of check_merge, cut
#: down): agv-1 1.33 m before the merge node M, agv-2 2.02 m before it on the other branch.
MERGE_ROADMAP = {
    "name": "merge-two",
    "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
    "nodes": [
        {"id": "A", "x": -4.1665, "y": -2.1019},
        {"id": "B", "x": -1.208, "y": -2.526},
        {"id": "M", "x": 0.0, "y": 0.0},
        {"id": "X1", "x": 3.225, "y": 3.373},
        {"id": "X2", "x": 6.45, "y": 6.746},
    ],
    "segments": [
        {"id": "a", "from": "A", "to": "M"},
        {"id": "b", "from": "B", "to": "M"},
        {"id": "x1", "from": "M", "to": "X1"},
        {"id": "x2", "from": "X1", "to": "X2"},
    ],
}
MERGE_VEHICLES = [
    {"id": "agv-1", "path": ["a", "x1", "x2"], "offset": 3.3374},
    {"id": "agv-2", "path": ["b", "x1", "x2"], "offset": 0.7778},
]


@pytest.fixture(scope="module")
def merge_two() -> tuple[Snapshot, Precomputed]:
    roadmap = load_roadmap(Document(MERGE_ROADMAP, "<merge-two>"))
    pre = precompute(roadmap)
    spec = SnapshotFile.model_validate({"roadmap": "<merge-two>", "vehicles": MERGE_VEHICLES})
    snapshot = build_snapshot(
        spec, Document(spec.model_dump(), "<merge-two>"), roadmap, {s.id for s in pre.sectors}
    )
    return snapshot, pre


def test_a_slowed_agv_keeps_delta_at_the_merge(merge_two) -> None:
    """agv-2 at its v_min on its first segment, everyone else at top speed: verified."""
    snapshot, _ = merge_two
    phi = np.concatenate([1 / v.v_max for v in snapshot.vehicles])
    phi[len(snapshot.vehicles[0].path)] = 1 / snapshot.vehicles[1].v_min[0]
    assert not verify_result(snapshot, free_flow_result(snapshot)).passed
    assert verify_result(snapshot, schedule_of(snapshot, phi)).passed


@pytest.mark.parametrize("allow_wait", [False, True])
def test_geometry_does_not_prove_the_merge_infeasible(merge_two, allow_wait: bool) -> None:
    """The order search's top-speed bound alone once proved this infeasible (slowing down on
    the segment an AGV stands on could not make way); the exact-times program decides."""
    snapshot, pre = merge_two
    options = SolveOptions(
        method="exact", zone_model="geometry", diagnose=False, allow_wait=allow_wait
    )
    result = solve_snapshot(snapshot, pre.css, options)
    assert result.status != "infeasible", result.reason
    assert verify_result(snapshot, result).passed


@pytest.mark.skipif(
    "AGVCOORD_CAMPAIGN" not in os.environ, reason="set AGVCOORD_CAMPAIGN=N for the long campaign"
)
def test_campaign() -> None:
    """Draw random cases until N snapshots have been solved by every method and checked."""
    n = int(os.environ["AGVCOORD_CAMPAIGN"])
    tally: Counter = Counter()
    seed = 0
    placements = ("random", "inside", "queued")
    while sum(v for k, v in tally.items() if k.endswith("snapshots")) < n:
        case = 10**6 + seed
        check_case(
            case,
            2 + seed % 4,
            2 + seed % 6,
            seed % 2 == 0,
            "geometry",
            tally,
            placement=placements[seed % 3],
        )
        if seed % 3 == 0:
            other = "pair" if seed % 6 else "segment"
            check_case(
                case,
                2 + seed % 4,
                2 + seed % 6,
                seed % 2 == 0,
                other,
                tally,
                placement=placements[seed // 3 % 3],
            )
        if seed % 2 == 0:
            check_merge(case, 2 + seed % 5, seed % 4 == 0, "geometry", tally)
        if seed % 4 == 1:
            name = CURVED_SAMPLES[seed // 4 % 2]
            placement = ("queued", "merge", "inside", "random")[seed // 8 % 4]
            check_sample(case, name, placement, 2 + seed % 5, "geometry", tally)
        if seed % 4 == 0:
            check_swap(case, ("geometry", "pair", "segment")[seed // 4 % 3], tally)
        seed += 1
    print(f"\ncampaign: {n} snapshots checked, from {seed} random cases:")
    for key, count in sorted(tally.items()):
        print(f"  {key}: {count}")
    print(f"  refuted --allow-wait proofs (zones, seed): {WAITING_REFUTED}")


def test_the_heuristic_searches_exact_times_where_the_restriction_has_no_schedule(
    merge_two,
) -> None:
    """The restriction has no schedule here, the exact-times model has one: the heuristic
    finds it with a few nodes of the search with exact times, and claims no proof."""
    snapshot, pre = merge_two
    result = solve_snapshot(snapshot, pre.css, SolveOptions(method="heuristic", diagnose=False))
    assert result.status == "feasible"
    assert verify_result(snapshot, result).passed
    searches = result.model_extra["solver"]["searches"]
    # the restriction has none (proven for it), then the exact times have one
    assert searches[0]["zones"] == "restriction" and searches[0]["status"] == "infeasible"
    assert searches[-1]["detail"].startswith("exact times:")
    exact = solve_snapshot(snapshot, pre.css, SolveOptions(method="exact", diagnose=False))
    assert result.agv_time >= exact.agv_time * (1 - 1e-9)
