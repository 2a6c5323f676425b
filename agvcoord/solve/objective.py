"""What a solve minimises: the AGV-Time (paper eq. 5) or the clearing time, defined once.

:func:`objective_value` is the value of completion times, whatever computed them (longest
paths, a program's columns, a negotiated run); :func:`objective_vector` is the same objective
as the linear form of a program's columns (:class:`agvcoord.solve.problem.Variables`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from agvcoord.solve.options import OBJECTIVES

if TYPE_CHECKING:
    from agvcoord.solve.problem import Variables


def objective_value(completions: Iterable[float], objective: str) -> float:
    """The objective of these completion times [s]: their sum, the AGV-Time (eq. 5), or their
    largest, the clearing time.

    Summed in order, as the result's ``agv_time`` is: the value a search reports is the one
    its schedule's result says.
    """
    if objective == "agv-time":
        return float(sum(completions))
    if objective == "clearing-time":
        return float(max(completions))
    raise ValueError(f"objective must be one of {OBJECTIVES}, not {objective!r}")


def objective_vector(variables: Variables, objective: str) -> np.ndarray:
    """The objective as a linear form over a program's columns: the AGV-Time ``sum d phi +
    sum w`` (eq. 5), or the extra column ``z`` (the largest completion time) for clearing
    time."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, not {objective!r}")
    if objective == "clearing-time":
        c = np.zeros(variables.n + 1)
        c[-1] = 1.0
        return c
    return np.concatenate((variables.d, np.ones(len(variables.wait_cols))))
