"""What an order search found: orders, their value, a proven bound, and how it got there."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agvcoord.solve.ordering import Orders


@dataclass(frozen=True)
class SearchOutcome:
    """What an order search found.

    ``status`` is ``optimal`` (proven best orders), ``feasible`` (orders with a schedule, not
    proven best), ``infeasible`` (proven: no orders have a schedule), ``bounded`` (with a
    cutoff: no orders better than it) or ``unknown`` (nothing found, nothing proven).
    ``bound`` is a proven lower bound on the objective (``-inf`` when
    the method proves none).
    """

    method: str
    status: str
    orders: Orders | None
    value: float
    bound: float
    seconds: float
    lp_solves: int = 0
    detail: str = ""
    #: the schedule's columns (speeds, waits) when the search solved the timing itself
    x: np.ndarray | None = None

    @property
    def gap(self) -> float:
        if not np.isfinite(self.value) or not np.isfinite(self.bound):
            return float("inf")
        return max(0.0, (self.value - self.bound) / max(abs(self.value), 1e-12))

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            "method": self.method,
            "status": self.status,
            "seconds": self.seconds,
            "lp_solves": self.lp_solves,
        }
        if np.isfinite(self.value):
            out["value"] = self.value
        if np.isfinite(self.bound):
            out["bound"] = self.bound
            out["gap"] = self.gap
        if self.detail:
            out["detail"] = self.detail
        return out
