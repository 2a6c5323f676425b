"""The smoothing program: clarabel called directly by default, another backend through qpsolvers.

The schedule of a snapshot is smoothed among its optima by a quadratic program that
:func:`agvcoord.solve.qp.solve_qp` hands to clarabel, or to the qpsolvers backend asked for.
These tests check that the default calls clarabel itself (and agrees with clarabel through
qpsolvers), that a backend not installed is a clean error naming the installed ones, and that
a schedule smoothed by another backend passes the independent verification at the same
AGV-Time.
"""

from __future__ import annotations

import subprocess
import sys

import clarabel
import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
import typer
from conftest import SAMPLES

from agvcoord.cli.app import handle_errors
from agvcoord.errors import AgvcoordError
from agvcoord.io.files import read_job
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.qp import TIGHT, QPSolverNotFound, solve_qp
from agvcoord.solve.verification import verify_result

#: Snapshots whose optimal schedule is smoothed (not free flow, not the exact-times program)
#: and not unique, so that the smoothing has a program to solve.
SMOOTHED = [
    SAMPLES / "crossing-4way" / "close-crossing.json",
    SAMPLES / "crossing-4way" / "slow-leader.json",
    SAMPLES / "merge" / "slow-lead.json",
]

#: A second backend these tests know how to run, if one is installed.
OTHER = next((s for s in ("osqp", "proxqp", "piqp") if s in qpsolvers.available_solvers), None)


@pytest.fixture
def calls(monkeypatch):
    """The backends qpsolvers' ``solve_problem`` is called with; the calls still run."""
    names: list[str] = []
    real = qpsolvers.solve_problem

    def spy(problem, solver, *args, **kwargs):
        names.append(solver)
        return real(problem, solver, *args, **kwargs)

    monkeypatch.setattr(qpsolvers, "solve_problem", spy)
    return names


@pytest.fixture
def clarabel_solvers(monkeypatch):
    """How many of clarabel's own solvers are made; they still solve."""
    made: list[int] = []
    real = clarabel.DefaultSolver

    def spy(*args, **kwargs):
        made.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(clarabel, "DefaultSolver", spy)
    return made


@pytest.mark.parametrize("path", SMOOTHED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_default_smooths_with_clarabel_called_directly(path, calls, clarabel_solvers):
    job = read_job(path)
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(diagnose=False))
    assert result.status == "optimal"
    assert result.timings["smoothing"] > 0 and result.timings["solver"] > 0
    assert clarabel_solvers and not calls  # clarabel itself, not through qpsolvers
    assert result.solver["schedule"].endswith("smoothed among the optima by clarabel")
    assert verify_result(job.snapshot, result).passed


def test_clarabel_directly_and_through_qpsolvers_agree():
    # min sum (x - target)^2 / 2 over a box and a few random rows that bind
    rng = np.random.default_rng(7)
    n = 12
    target = rng.uniform(-2.0, 2.0, n)
    rows = rng.normal(size=(6, n))
    G = sp.csc_matrix(np.vstack((rows, np.eye(n), -np.eye(n))))
    h = np.concatenate((rng.uniform(-1.0, 0.0, 6), np.ones(n), np.ones(n)))
    P, q = sp.identity(n, format="csc"), -target
    direct = solve_qp(P, q, G, h)
    settings = TIGHT["clarabel"]
    through = qpsolvers.solve_problem(qpsolvers.Problem(P, q, G, h), "clarabel", **settings)
    assert direct.status == "optimal" and direct.solver_status == "Solved"
    assert through.found
    assert np.max(G @ direct.x - h) <= 1e-8
    np.testing.assert_allclose(direct.x, through.x, atol=1e-7)


def test_an_unknown_solver_is_a_clean_error_naming_the_installed_ones():
    with pytest.raises(QPSolverNotFound) as caught:
        SolveOptions(qp_solver="no-such-qp")
    error = caught.value
    # One of the option errors (ValueError) and one agvcoord reports as an error line.
    assert isinstance(error, ValueError) and isinstance(error, AgvcoordError)
    assert error.solver == "no-such-qp"
    assert error.available == qpsolvers.available_solvers
    message = str(error)
    assert "'no-such-qp'" in message and "not one qpsolvers supports" in message
    for installed in qpsolvers.available_solvers:
        assert installed in message


def test_a_supported_solver_not_installed_says_how_to_install_it():
    missing = next(
        name
        for name in ("quadprog", "cvxopt", "daqp", "ecos", "scs", "highs", "piqp", "proxqp")
        if name not in qpsolvers.available_solvers
    )
    with pytest.raises(QPSolverNotFound) as caught:
        SolveOptions(qp_solver=missing)
    assert caught.value.known
    assert f"pip install qpsolvers[{missing}]" in str(caught.value)


def test_an_unknown_solver_is_refused_at_the_solve_too():
    P = sp.csc_matrix(np.eye(1))
    G = sp.csc_matrix(np.ones((1, 1)))
    with pytest.raises(QPSolverNotFound):
        solve_qp(P, np.zeros(1), G, np.ones(1), "no-such-qp")


def test_the_cli_reports_an_unknown_solver_as_one_error_line(capsys):
    @handle_errors
    def command() -> None:
        SolveOptions(qp_solver="no-such-qp")

    with pytest.raises(typer.Exit) as caught:
        command()
    assert caught.value.exit_code == 1
    err = capsys.readouterr().err
    assert err.startswith("error: QP solver 'no-such-qp' is not one qpsolvers supports")
    assert "internal error" not in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_options_stay_importable_without_numpy():
    code = (
        "import sys; from agvcoord.solve.options import SolveOptions; "
        "o = SolveOptions(); assert o.qp_solver == 'clarabel'; "
        "assert 'numpy' not in sys.modules and 'qpsolvers' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("solver", ["clarabel", *([OTHER] if OTHER else [])])
def test_an_infeasible_program_is_reported_infeasible(solver):
    # x >= 1 and x <= 0, as G x <= h
    G = sp.csc_matrix(np.array([[-1.0], [1.0]]))
    found = solve_qp(sp.csc_matrix(np.eye(1)), np.zeros(1), G, np.array([-1.0, 0.0]), solver)
    assert found.status == "infeasible" and found.x is None


@pytest.mark.parametrize("path", SMOOTHED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_another_backend_smooths_a_schedule_that_passes_verification(path, calls):
    if OTHER is None:
        pytest.skip("no second QP backend installed (pip install osqp)")
    job = read_job(path)
    by_default = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(diagnose=False))
    options = SolveOptions(diagnose=False, qp_solver=OTHER)
    result = solve_snapshot(job.snapshot, job.pre.css, options)
    assert OTHER in calls
    assert result.status == "optimal"
    assert result.solver["schedule"].endswith(f"smoothed among the optima by {OTHER}")
    assert verify_result(job.snapshot, result).passed
    # The same optimum (the golden answers' tolerance), at nearly the same speeds.
    assert result.agv_time == pytest.approx(by_default.agv_time, rel=1e-7)
    for mine, theirs in zip(result.vehicles, by_default.vehicles, strict=True):
        for a, b in zip(mine.segments, theirs.segments, strict=True):
            assert a.velocity == pytest.approx(b.velocity, rel=1e-5)
            assert a.velocity >= 0 and a.wait >= 0
