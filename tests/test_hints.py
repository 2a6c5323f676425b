"""agvcoord.cli.hints: what the library suggests as data, worded with the command's flags."""

from __future__ import annotations

import subprocess
import sys

from conftest import SAMPLES

from agvcoord.cli.hints import FLAGS, hint, hints
from agvcoord.io.files import read_job
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.options import SolveOptions


def test_every_suggested_option_is_a_solve_option_with_a_flag():
    fields = set(SolveOptions.__dataclass_fields__)
    assert set(FLAGS) <= fields


def test_suggestions_become_sentences_with_flags():
    assert hint({"option": "time_limit", "change": "raise"}) == (
        "a longer --time-limit may give a schedule"
    )
    assert hint({"option": "method", "change": "set", "value": "exact"}) == "try --method exact"
    assert hint({"option": "zone_model", "change": "set", "value": "geometry"}) == (
        "try --zones geometry"
    )
    assert hint({"option": "allow_wait", "change": "set", "value": True}) == "try --allow-wait"
    fix = {
        "option": "time_margin",
        "change": "lower",
        "value": 37.66,
        "text": "a time margin of at most 37.6 s gives a schedule",
    }
    assert hint(fix) == "a time margin of at most 37.6 s gives a schedule (--time-margin)"


def test_hints_of_a_diagnosed_result_name_the_flags():
    """slow-leader on the pair model: the finer zone model would give a schedule."""
    job = read_job(SAMPLES / "crossing-4way" / "slow-leader.json")
    result = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(zone_model="pair"))
    assert result.status == "infeasible"
    assert result.reason and "--" not in result.reason
    said = hints(result.model_extra["report"])
    assert any("(--zones segment)" in h for h in said), said
    assert len(said) == len(set(said))


def test_hints_load_no_numpy():
    code = "import sys, agvcoord.cli.hints; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
