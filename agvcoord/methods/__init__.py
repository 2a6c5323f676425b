"""The solve methods, one module each, and the registry that names them.

Every method is a module ``agvcoord.methods.<name>`` with one function of one signature,
``solve(state: SolveState) -> Result``: it takes the state that
:func:`agvcoord.solve_snapshot` prepared (:mod:`agvcoord.solve.state`: the snapshot, its
conflict zones, forced and first-come orders, the deadline) after the checks every method
shares (free flow, conflicts at time 0, cycles of forced orders), and returns the verified
result. A module may also set ``TRAITS`` (:class:`Traits`), what the driver and the stream
need to know of it besides. :data:`NAMES` is the one list of the methods: the driver
(:func:`method`), :class:`agvcoord.solve.options.SolveOptions`, the command line's choices
and the stream's warm-up (:func:`preload`) all read it. A new method is one new module and
its name here.

The names are plain strings and nothing here imports a method, so that the command line lists
them without importing numpy.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from agvcoord.model.result import Result
    from agvcoord.solve.state import SolveState

#: Every method :func:`agvcoord.solve_snapshot` knows; ``auto``, the default, first.
NAMES = ("auto", "exact", "milp", "heuristic", "paper", "negotiated")


@dataclass(frozen=True)
class Traits:
    """What the driver and the stream need to know of a method besides its ``solve``."""

    #: Modules a solve by this method imports on first use (the stream imports them ahead).
    preload: tuple[str, ...] = ()
    #: The zone models its program knows (None: all); given another, it runs on the first.
    zone_models: tuple[str, ...] | None = None
    #: Whether every AGV at its top speed answers first when it passes verification (and the
    #: time margin is 0, which verification does not check).
    free_flow_first: bool = True
    #: Whether its own search returns free flow as its optimum when no zone's order is in
    #: doubt, naming the zones' orders (else free flow is checked for every zone).
    searches_free_flow: bool = True


@dataclass(frozen=True)
class Method:
    """A method of the registry: its name, its ``solve`` and its :class:`Traits`."""

    name: str
    solve: Callable[[SolveState], Result]
    traits: Traits


def method(name: str) -> Method:
    """The method called ``name`` (one of :data:`NAMES`), its module imported."""
    if name not in NAMES:
        raise ValueError(f"method must be one of {', '.join(NAMES)}, not {name!r}")
    module = importlib.import_module(f"{__name__}.{name}")
    return Method(name, module.solve, getattr(module, "TRAITS", Traits()))


def preload(name: str) -> list[str]:
    """The modules a solve by method ``name`` imports: its own and those of its ``preload``."""
    found = method(name)
    return [f"{__name__}.{name}", *found.traits.preload]
