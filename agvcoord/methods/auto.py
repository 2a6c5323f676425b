"""``auto``, the default: the exact search within the time limit; when it cannot prove the
optimum, the better of its best and the heuristic's (which gets what the exact search left)."""

from __future__ import annotations

from agvcoord.methods import exact, heuristic
from agvcoord.model.result import Result
from agvcoord.solve.search import search, search_result
from agvcoord.solve.state import SolveState

TRAITS = exact.TRAITS


def solve(state: SolveState) -> Result:
    """The best orders of the exact search and, if it proved nothing, of the heuristic."""
    return search_result(state, search(state, [exact.order_search, heuristic.order_search]))
