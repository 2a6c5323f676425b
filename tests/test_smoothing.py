"""The smoothing of the optimal face: the program of the boundary times the optimum leaves free.

Without waiting, :func:`agvcoord.solve.smoothing.build_face` keeps only the times the optimum
does not fix and the rows among them that can bind. These tests check it against the
program of every column (:func:`smooth_problem` on :func:`build_problem`), the invariants of
the face (every schedule of the optimum between its least and greatest times, the greatest
times a schedule themselves), and that a unique optimum needs no solve.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES

import agvcoord.solve.search as search
from agvcoord.geometry.precompute import precompute
from agvcoord.io.files import read_job, read_roadmap
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.problem import build_problem
from agvcoord.solve.schedule import columns_value, least_schedule
from agvcoord.solve.smoothing import build_face, smooth_face, smooth_problem
from agvcoord.solve.verification import verify_result

#: Samples whose optimum is not unique: the face leaves some times free.
NOT_UNIQUE = ["crossing-4way/close-crossing", "crossing-4way/slow-leader", "merge/slow-lead"]


def smoothed_inputs(monkeypatch, snapshot, css, options):
    """The (state, orders) of every smoothed schedule of a solve, and the solve's result."""
    seen = []
    real = search.smoothed_schedule

    def spy(state, orders):
        seen.append((state, dict(orders)))
        return real(state, orders)

    monkeypatch.setattr(search, "smoothed_schedule", spy)
    return seen, solve_snapshot(snapshot, css, options)


def random_inputs(monkeypatch, objective):
    """Smoothed schedules of random 6-AGV snapshots on a bundled crossing."""
    roadmap = read_roadmap(SAMPLES / "crossing-turns" / "roadmap.yaml")
    pre = precompute(roadmap)
    rng = np.random.default_rng(3)
    out = []
    for _ in range(6):
        snapshot = random_snapshot(roadmap, pre, 6, rng)
        seen, _ = smoothed_inputs(monkeypatch, snapshot, pre.css, SolveOptions(objective=objective))
        out += seen
    return out


def both_smoothings(state, orders):
    """The face's smoothed columns and those of the program of every column."""
    o = state.options
    x = least_schedule(state, orders)
    value = columns_value(state, x)
    face = build_face(state.variables, state.graph, orders, x, o.objective, o.time_margin)
    lp = build_problem(state.snapshot, state.zones, orders, o.objective, o.time_margin)
    whole = smooth_problem(lp, value)
    return face, smooth_face(face), whole, lp


def smoothness(lp, x):
    """What both programs minimise: ``sum d (phi - phi_min)^2``."""
    n = lp.n_phi
    return float(np.sum(lp.d * (x[:n] - lp.lb[:n]) ** 2))


@pytest.mark.parametrize("objective", ["agv-time", "clearing-time"])
def test_the_face_smooths_as_the_program_of_every_column(monkeypatch, objective):
    inputs = random_inputs(monkeypatch, objective)
    assert inputs
    compared = 0
    for state, orders in inputs:
        face, found, whole, lp = both_smoothings(state, orders)
        assert found.status == whole.status == "optimal"
        n = lp.n_phi
        mine, theirs = found.x[:n], whole.x[:n]
        # The same optimum: the face is exact where the whole program has SMOOTH_RTOL of room.
        assert found.value <= whole.value * (1 + 1e-9)
        assert mine == pytest.approx(theirs, rel=1e-5)
        # As smooth, but for what the whole program's room of SMOOTH_RTOL on the objective
        # buys, and within every row of the program.
        assert smoothness(lp, mine) == pytest.approx(smoothness(lp, theirs), rel=1e-7, abs=1e-9)
        columns = mine if objective == "agv-time" else np.append(mine, found.value)
        assert np.max(lp.G @ columns - lp.h, initial=0.0) <= 1e-9
        compared += len(face.free) > 0
    assert compared  # some of them had times to smooth


@pytest.mark.parametrize("name", NOT_UNIQUE)
def test_every_schedule_of_the_optimum_lies_between_the_face_bounds(monkeypatch, name):
    job = read_job(SAMPLES / f"{name}.json")
    seen, result = smoothed_inputs(monkeypatch, job.snapshot, job.pre.css, SolveOptions())
    assert result.status == "optimal" and verify_result(job.snapshot, result).passed
    ((state, orders),) = seen
    face, found, whole, _ = both_smoothings(state, orders)
    assert len(face.free) > 0
    least, greatest, tol = face.least, face.greatest, 1e-9
    assert np.all(least <= greatest + tol)
    variables = state.variables
    for x in (found.x, whole.x, least_schedule(state, orders)):
        times = np.concatenate(variables.times(x))
        assert np.all(times >= least - tol) and np.all(times <= greatest + 1e-7)
    # The greatest times are a schedule of the optimum themselves: every segment within
    # its speed bounds, every AGV done at its least completion time.
    tail = face.tail
    steps = greatest[tail + 1] - greatest[tail]
    n = variables.n_phi
    assert np.all(steps >= variables.d * variables.lb[:n] - tol)
    assert np.all(steps <= variables.d * variables.ub[:n] + tol)
    assert greatest[face.ends] == pytest.approx(least[face.ends], abs=tol)


def test_a_unique_optimum_is_its_own_smoothing_without_a_solve(monkeypatch):
    job = read_job(SAMPLES / "crossing-4way" / "four-crossing.json")
    seen, result = smoothed_inputs(monkeypatch, job.snapshot, job.pre.css, SolveOptions())
    ((state, orders),) = seen
    x = least_schedule(state, orders)
    face = build_face(state.variables, state.graph, orders, x)
    found = smooth_face(face)
    assert len(face.free) == 0 and found.solves == 0
    assert np.array_equal(found.x, x)
    assert result.status == "optimal" and verify_result(job.snapshot, result).passed


def test_the_face_is_for_programs_without_waiting(load_job):
    job = load_job("crossing-4way", "close-crossing")
    from agvcoord.deadline import Deadline
    from agvcoord.solve.state import prepare

    options = SolveOptions(allow_wait=True)
    state = prepare(job.snapshot, job.pre.css, options, "geometry", Deadline(), 0.0)
    with pytest.raises(ValueError, match="without waiting"):
        build_face(state.variables, state.graph, {}, np.zeros(state.variables.n))
