"""The linear program of fixed orders: its rows assembled at once match those of one row each."""

from __future__ import annotations

import numpy as np
import pytest

from agvcoord.solve.problem import build_variables, csc_of, time_rows
from agvcoord.solve.zones import build_zones


def dense(variables, vehicle, boundary, depart):
    row = np.zeros(variables.n)
    cols, vals = (variables.depart_row if depart else variables.time_row)(vehicle, boundary)
    np.add.at(row, cols, vals)
    return row


@pytest.mark.parametrize("allow_wait", [False, True])
@pytest.mark.parametrize("depart", [False, True])
def test_time_rows_are_the_rows_of_time_row_and_depart_row(load_job, allow_wait, depart):
    job = load_job("crossing-4way", "four-crossing")
    zones = build_zones(job.snapshot, job.pre.css, "geometry")
    variables = build_variables(job.snapshot, zones, allow_wait)
    assert bool(variables.wait_cols) == allow_wait
    rng = np.random.default_rng(5)
    lengths = np.diff(variables.offsets)
    vehicles = rng.integers(0, len(lengths), 40)
    boundaries = np.array([rng.integers(0, lengths[i] + 1) for i in vehicles])
    row, col, val = time_rows(variables, vehicles, boundaries, depart)
    got = csc_of(row, col, val, (len(vehicles), variables.n)).toarray()
    for r, (i, b) in enumerate(zip(vehicles, boundaries, strict=True)):
        np.testing.assert_array_equal(got[r], dense(variables, int(i), int(b), depart))
