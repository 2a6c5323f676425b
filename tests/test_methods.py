"""The order-search methods, waiting, the segment zone model and the diagnosis."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import SAMPLES, sample_snapshots
from lp_oracle import solve_lp

from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.ordering import is_acyclic
from agvcoord.solve.problem import build_problem, build_variables
from agvcoord.solve.verification import verify_result
from agvcoord.solve.zones import build_zones

# Every AGV at top speed passes verification in these: every method but the paper's answers
# free flow, whatever the zone model.
FREE_FLOW_SAMPLES = [
    ("crossing-4way", "two-crossing"),
    ("crossing-4way", "four-cyclic"),
    ("tjunction", "left-turn-and-straight"),
    ("tjunction", "three-movements"),
    ("merge", "simultaneous"),
    ("merge", "three"),
]
# The same junctions with the AGVs starting where full speed is not safe: the search decides.
FEASIBLE_SAMPLES = [
    ("crossing-4way", "close-crossing"),
    ("crossing-4way", "four-cyclic-close"),
    ("tjunction", "three-movements-close"),
    ("merge", "three-close"),
]


def enumerate_best(
    snapshot, css, objective="agv-time", zones_model="pair", allow_wait=False, time_margin=0.0
):
    """Best LP value over every cycle-free order, by brute force; inf when none is feasible.

    Zones of one group (``geometry`` model) share their order, so it is chosen per group.
    """
    zones = build_zones(snapshot, css, zones_model)
    variables = build_variables(snapshot, zones, allow_wait, time_margin)
    keys = sorted({(z.a, z.b, z.group if z.group >= 0 else -1 - z.index) for z in zones})
    best = np.inf
    for choice in itertools.product(*[(a, b) for a, b, _ in keys]):
        first = dict(zip(keys, choice, strict=True))
        orders = {
            z.index: first[z.a, z.b, z.group if z.group >= 0 else -1 - z.index] for z in zones
        }
        if not is_acyclic(snapshot, zones, orders):
            continue
        sol = solve_lp(build_problem(snapshot, zones, orders, objective, time_margin, variables))
        if sol.status == "optimal":
            best = min(best, sol.value)
    return best


def value_of(result, objective):
    return result.agv_time if objective == "agv-time" else result.clearing_time


@pytest.mark.parametrize(("sample", "snapshot"), FEASIBLE_SAMPLES)
@pytest.mark.parametrize("method", ["exact", "milp"])
@pytest.mark.parametrize("objective", ["agv-time", "clearing-time"])
@pytest.mark.parametrize("zones", ["geometry", "pair"])
def test_exact_methods_match_brute_force(load_job, sample, snapshot, method, objective, zones):
    job = load_job(sample, snapshot)
    options = SolveOptions(method=method, objective=objective, zone_model=zones)
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == "optimal"
    assert "free_flow" not in result.model_extra["report"]
    assert value_of(result, objective) == pytest.approx(
        enumerate_best(job.snapshot, job.pre.css, objective, zones), rel=1e-7
    )
    assert verify_result(job.snapshot, result).passed


@pytest.mark.parametrize(("sample", "snapshot"), FEASIBLE_SAMPLES)
def test_the_default_model_is_never_worse_than_the_pair_model(load_job, sample, snapshot):
    job = load_job(sample, snapshot)
    geometry = solve_snapshot(job.snapshot, job.pre.css)
    pair = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
    report = geometry.model_extra["report"]
    assert report["free_flow_agv_time"] < geometry.agv_time <= pair.agv_time * (1 + 1e-9)


@pytest.mark.parametrize(("sample", "snapshot"), FREE_FLOW_SAMPLES)
@pytest.mark.parametrize("method", ["exact", "milp", "heuristic", "auto", "negotiated"])
@pytest.mark.parametrize("zones", ["geometry", "pair", "segment"])
def test_free_flow_is_the_answer_where_full_speed_is_safe(
    load_job, sample, snapshot, method, zones
):
    job = load_job(sample, snapshot)
    result = solve_snapshot(
        job.snapshot, job.pre.css, SolveOptions(method=method, zone_model=zones)
    )
    report = result.model_extra["report"]
    assert result.status == "optimal" and report["free_flow"] is True
    assert result.agv_time == pytest.approx(report["free_flow_agv_time"], rel=1e-12)
    assert all(
        s.velocity == pytest.approx(s_hi, rel=1e-12)
        for v, veh in zip(result.vehicles, job.snapshot.vehicles, strict=True)
        for s, s_hi in zip(v.segments, veh.v_max, strict=True)
    )
    assert verify_result(job.snapshot, result).passed


@pytest.mark.parametrize(("sample", "snapshot"), FEASIBLE_SAMPLES)
def test_exact_with_waiting_and_segment_zones_matches_brute_force(load_job, sample, snapshot):
    job = load_job(sample, snapshot)
    options = SolveOptions(method="exact", zone_model="segment", allow_wait=True)
    zones = build_zones(job.snapshot, job.pre.css, "segment")
    if len(zones) > 10:
        pytest.skip("too many segment zones to enumerate")
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    best = enumerate_best(job.snapshot, job.pre.css, zones_model="segment", allow_wait=True)
    assert result.agv_time == pytest.approx(best, rel=1e-7)
    assert verify_result(job.snapshot, result, allow_wait=True).passed


@pytest.mark.parametrize(("sample", "snapshot"), FEASIBLE_SAMPLES)
@pytest.mark.parametrize("method", ["heuristic", "paper"])
def test_local_methods_are_valid_and_never_beat_exact(load_job, sample, snapshot, method):
    job = load_job(sample, snapshot)
    exact = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method="exact"))
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method=method))
    if method == "paper" and result.status == "infeasible":
        # A local solver may get stuck; it must then say that nothing is proven.
        assert result.model_extra["report"]["infeasibility_proven"] is False
        return
    assert result.status in ("feasible", "optimal")
    assert result.agv_time >= exact.agv_time * (1 - 1e-7)
    assert verify_result(job.snapshot, result).passed
    if method == "paper":
        assert result.status == "feasible"  # SLSQP proves nothing


def test_heuristic_finds_the_optimum_where_fcfs_is_cyclic(load_job):
    job = load_job("crossing-4way", "four-cyclic-close")
    options = SolveOptions(method="heuristic", zone_model="pair")
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    # its depth-first search ran out of nodes to try within its budget: a proof
    assert result.status == "optimal"
    search = result.model_extra["solver"]["searches"][0]
    assert search["detail"].startswith("depth first") and "stopped" not in search["detail"]
    assert result.model_extra["report"]["fcfs_cyclic"] is True
    exact = solve_snapshot(
        job.snapshot, job.pre.css, SolveOptions(method="exact", zone_model="pair")
    )
    assert result.agv_time == pytest.approx(exact.agv_time, rel=1e-7)


def test_paper_method_reproduces_the_hand_optimum(load_job):
    job = load_job("crossing-4way", "two-crossing")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method="paper"))
    assert result.status == "feasible"
    assert result.agv_time == pytest.approx(92 / 3, rel=1e-6)


def test_waiting_makes_the_blocked_snapshot_feasible(load_job):
    # too-slow-close, not too-slow-to-clear: there south passes first at top speed.
    job = load_job("crossing-4way", "too-slow-close")
    pair = SolveOptions(zone_model="pair")
    assert solve_snapshot(job.snapshot, job.pre.css, pair).status == "infeasible"
    options = SolveOptions(zone_model="pair", allow_wait=True)
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == "optimal"
    south = next(v for v in result.vehicles if v.id == "south")
    # south (v_min 1.0, 0.5 m from its zone) stands on s2 until east has left at 35/3 s.
    assert south.segments[0].wait == pytest.approx(35 / 3 - 0.5, abs=1e-6)
    assert all(s.wait == 0.0 for s in south.segments[1:])
    assert result.conflicts[0].windows["south"][0] == pytest.approx(35 / 3, abs=1e-6)
    assert verify_result(job.snapshot, result).passed  # the result records allow_wait
    # The default model needs less waiting: south waits only until east is past its lane.
    assert solve_snapshot(job.snapshot, job.pre.css).status == "infeasible"
    geometry = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(allow_wait=True))
    assert geometry.status == "optimal"
    assert geometry.agv_time <= result.agv_time + 1e-9
    assert verify_result(job.snapshot, geometry).passed


@pytest.mark.parametrize("model", ["pair", "segment"])
def test_whole_segment_models_wait_only_outside_zones(load_job, model):
    # (with geometry zones every segment start is a place to wait: tests/test_waiting.py)
    job = load_job("crossing-4way", "four-cyclic")
    zones = build_zones(job.snapshot, job.pre.css, model)
    variables = build_variables(job.snapshot, zones, allow_wait=True)
    assert variables.wait_cols
    for vehicle, position in variables.wait_cols:
        assert all(position not in z.positions(vehicle) for z in zones if vehicle in (z.a, z.b))


def test_only_the_finer_models_let_the_follower_follow(load_job):
    # slow-leader: the leader drives at most 0.5 m/s, so the follower (v_min 0.5) must follow
    # it (in crossing-4way/follower the leader is away at top speed: free flow).
    job = load_job("crossing-4way", "slow-leader")
    pair = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
    assert pair.status == "infeasible"
    fixes = pair.model_extra["report"]["diagnosis"]["fixes"]
    assert any(f.get("option") == "zone_model" and f.get("value") == "segment" for f in fixes)
    segment = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="segment"))
    assert segment.status == "optimal"
    check = verify_result(job.snapshot, segment)
    assert check.passed and check.min_separation >= job.snapshot.roadmap.delta
    # The default model keeps the follower delta behind, not a segment behind.
    geometry = solve_snapshot(job.snapshot, job.pre.css)
    assert geometry.status == "optimal" and geometry.agv_time < segment.agv_time
    check = verify_result(job.snapshot, geometry)
    assert check.passed and check.min_separation >= job.snapshot.roadmap.delta


def test_time_zero_conflict_hints_at_the_segment_model(tmp_path):
    snap = tmp_path / "s.json"
    snap.write_text(
        json.dumps(
            {
                "roadmap": str(SAMPLES / "crossing-4way" / "roadmap.yaml"),
                "vehicles": [
                    {"id": "leader", "path": ["e3", "e4", "e5"], "offset": 0.0},
                    {"id": "follower", "path": ["e1", "e2", "e3", "e4", "e5"], "offset": 0.0},
                ],
            }
        )
    )
    from agvcoord.io.files import read_job

    job = read_job(snap)
    # Not at time 0 in either model: e1 and e3 do not collide. Both models solve it.
    assert solve_snapshot(job.snapshot, job.pre.css).status == "optimal"
    # merge/slow-lead: lead on m2 at most 0.5 m/s, follow on m1; m1 and m2 touch at M1, so
    # on the pair and segment models both stand in one zone (merge/follower is free flow).
    job2 = read_job(SAMPLES / "merge" / "slow-lead.json")
    result = solve_snapshot(job2.snapshot, job2.pre.css, SolveOptions(zone_model="pair"))
    assert "already in conflict at time 0" in result.reason
    assert "the exact geometry" in result.reason and "--zones" not in result.reason
    suggestions = result.model_extra["report"]["suggestions"]
    assert suggestions == [{"option": "zone_model", "change": "set", "value": "geometry"}]
    geometry = solve_snapshot(job2.snapshot, job2.pre.css)
    assert geometry.status == "optimal"
    assert verify_result(job2.snapshot, geometry).passed


def test_margin_diagnosis_finds_the_largest_margin(load_job):
    job = load_job("crossing-4way", "two-crossing")
    options = SolveOptions(time_margin=1000.0, zone_model="pair")
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status == "infeasible"
    fixes = result.model_extra["report"]["diagnosis"]["fixes"]
    (margin_fix,) = [f for f in fixes if f.get("option") == "time_margin"]
    # north first: east may enter e3 at most at 9 m / 0.2 m/s = 45 s; north leaves at 22/3 s.
    assert margin_fix["value"] == pytest.approx(45 - 22 / 3, rel=1e-4)
    assert margin_fix["value"] <= 45 - 22 / 3
    options = SolveOptions(time_margin=margin_fix["value"], zone_model="pair")
    ok = solve_snapshot(job.snapshot, job.pre.css, options)
    assert ok.status == "optimal"
    # The default model's diagnosis finds its own largest margin, which solves too.
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(time_margin=1000.0))
    assert result.status == "infeasible"
    fixes = result.model_extra["report"]["diagnosis"]["fixes"]
    (margin_fix,) = [f for f in fixes if f.get("option") == "time_margin"]
    ok = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(time_margin=margin_fix["value"]))
    assert ok.status == "optimal" and verify_result(job.snapshot, ok).passed


def test_auto_reports_what_it_searched(load_job):
    job = load_job("tjunction", "three-movements-close")
    result = solve_snapshot(job.snapshot, job.pre.css)
    searches = result.model_extra["solver"]["searches"]
    assert searches[0]["method"] == "exact" and searches[0]["status"] == "optimal"


@pytest.mark.parametrize("zones", ["pair", "segment"])
def test_node_limit_stops_exact_honestly(load_job, zones):
    # (geometry's exact search goes on to the exact-times program, which has no node limit)
    job = load_job("crossing-4way", "four-cyclic-close")
    options = SolveOptions(method="exact", node_limit=1, zone_model=zones)
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert result.status in ("feasible", "infeasible")
    if result.status == "feasible":
        report = result.model_extra["report"]
        assert report["bound"] <= result.agv_time + 1e-9
    else:
        assert result.model_extra["report"]["infeasibility_proven"] is False


@pytest.mark.parametrize("path", sample_snapshots(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_method_on_every_sample_is_honest(path):
    from agvcoord.io.files import read_job

    job = read_job(path)
    exact = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(method="exact", diagnose=False))
    for method in ("heuristic", "paper", "milp"):
        result = solve_snapshot(
            job.snapshot, job.pre.css, SolveOptions(method=method, diagnose=False)
        )
        if result.status != "infeasible":
            assert exact.status == "optimal", f"{method} found a schedule that exact missed"
            assert result.agv_time >= exact.agv_time * (1 - 1e-7)
            assert verify_result(job.snapshot, result).passed


def test_options_are_checked():
    with pytest.raises(ValueError, match="method"):
        SolveOptions(method="magic")
    with pytest.raises(ValueError, match="zone_model"):
        SolveOptions(zone_model="lanes")
    with pytest.raises(ValueError, match="margin"):
        SolveOptions(time_margin=-1.0)


@pytest.mark.parametrize("zones_model", ["geometry", "pair", "segment"])
def test_two_exact_methods_agree_on_random_snapshots(zones_model):
    """Our branch and bound and HiGHS's MILP are independent; they must prove the same optimum."""
    from agvcoord.geometry.precompute import precompute
    from agvcoord.io.files import read_roadmap
    from agvcoord.sim.scenarios import random_snapshot

    roadmap = read_roadmap(SAMPLES / "crossing-turns" / "roadmap.yaml")
    pre = precompute(roadmap)
    agreed = 0
    for run in range(12):
        rng = np.random.default_rng([7, run])
        snapshot = random_snapshot(roadmap, pre, 2 + run % 6, rng)
        results = {
            m: solve_snapshot(
                snapshot, pre.css, SolveOptions(method=m, zone_model=zones_model, diagnose=False)
            )
            for m in ("exact", "milp")
        }
        assert results["exact"].status == results["milp"].status
        if results["exact"].status == "optimal":
            assert results["exact"].agv_time == pytest.approx(results["milp"].agv_time, rel=1e-6)
            agreed += 1
    assert agreed >= 4


# --- the registry ---------------------------------------------------------------------------


def test_the_registry_names_every_method_module_and_only_those():
    """One list of methods (agvcoord.methods.NAMES), "auto" first, and one module of one shape
    per name: ``solve(state) -> Result``."""
    import inspect
    import pkgutil

    import agvcoord.methods as methods

    assert methods.NAMES[0] == "auto"
    modules = {m.name for m in pkgutil.iter_modules(methods.__path__) if not m.name.startswith("_")}
    assert modules == set(methods.NAMES)
    for name in methods.NAMES:
        found = methods.method(name)
        assert list(inspect.signature(found.solve).parameters) == ["state"]
        assert found.name == name and isinstance(found.traits, methods.Traits)
    with pytest.raises(ValueError, match="auto, exact, milp"):
        methods.method("magic")


@pytest.mark.parametrize("method", ["auto", "exact", "milp", "heuristic", "paper", "negotiated"])
def test_the_stream_warm_up_imports_what_the_method_needs(method):
    """The warm-up imports the registry's modules of the method: a solve afterwards imports
    no module of the package that was not loaded."""
    code = (
        "import sys\n"
        "from agvcoord.io.files import read_job\n"
        "from agvcoord.io.stream import warm_up\n"
        "from agvcoord.solve.coordination import SolveOptions, solve_snapshot\n"
        f"options = SolveOptions(method={method!r}, zone_model='pair', diagnose=False)\n"
        f"job = read_job({str(SAMPLES / 'crossing-4way' / 'close-crossing.json')!r})\n"
        "warm_up(options)\n"
        "before = {m for m in sys.modules if m.startswith('agvcoord')}\n"
        "solve_snapshot(job.snapshot, job.pre.css, options)\n"
        "print(sorted({m for m in sys.modules if m.startswith('agvcoord')} - before))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
