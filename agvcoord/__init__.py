"""agvcoord: coordinate AGVs on a warehouse roadmap.

The method of Digani, Hsieh, Sabattini and Secchi, "Coordination of multiple AGVs: a
quadratic optimization method", Autonomous Robots (2019): offline collision segment sets and
sectors; online, one constant speed per AGV and segment that minimises the AGV-Time with no
two AGVs ever inside mutually colliding parts of their paths at once.

Typical use::

    from agvcoord import read_job, solve_snapshot, verify_result

    job = read_job("samples/crossing-4way/four-cyclic.json")
    result = solve_snapshot(job.snapshot, job.pre.css)
    assert verify_result(job.snapshot, result).passed
"""

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Where each public name lives. They are imported on first use (PEP 562), so that the
#: command line starts without numpy, scipy, shapely and pydantic when it does not need them.
_LAZY = {
    "SolveOptions": "agvcoord.solve.options",
    "solve_snapshot": "agvcoord.solve.coordination",
    "AgvcoordError": "agvcoord.errors",
    "CacheError": "agvcoord.errors",
    "InputError": "agvcoord.errors",
    "Problem": "agvcoord.errors",
    "ResultError": "agvcoord.errors",
    "RoadmapError": "agvcoord.errors",
    "SnapshotError": "agvcoord.errors",
    "SolverError": "agvcoord.errors",
    "load_or_compute": "agvcoord.io.files",
    "read_job": "agvcoord.io.files",
    "read_result": "agvcoord.io.files",
    "read_roadmap": "agvcoord.io.files",
    "write_cache": "agvcoord.io.files",
    "Precomputed": "agvcoord.geometry.precompute",
    "precompute": "agvcoord.geometry.precompute",
    "Result": "agvcoord.model.result",
    "Verification": "agvcoord.solve.verification",
    "verify_result": "agvcoord.solve.verification",
}

if TYPE_CHECKING:
    from agvcoord.errors import (
        AgvcoordError,
        CacheError,
        InputError,
        Problem,
        ResultError,
        RoadmapError,
        SnapshotError,
        SolverError,
    )
    from agvcoord.geometry.precompute import Precomputed, precompute
    from agvcoord.io.files import load_or_compute, read_job, read_result, read_roadmap, write_cache
    from agvcoord.model.result import Result
    from agvcoord.solve.coordination import solve_snapshot
    from agvcoord.solve.options import SolveOptions
    from agvcoord.solve.verification import Verification, verify_result


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'agvcoord' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "AgvcoordError",
    "CacheError",
    "InputError",
    "Precomputed",
    "Problem",
    "Result",
    "ResultError",
    "RoadmapError",
    "SnapshotError",
    "SolveOptions",
    "SolverError",
    "Verification",
    "__version__",
    "load_or_compute",
    "precompute",
    "read_job",
    "read_result",
    "read_roadmap",
    "solve_snapshot",
    "verify_result",
    "write_cache",
]
