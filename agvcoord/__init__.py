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

from agvcoord.coordination import SolveOptions, solve_snapshot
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
from agvcoord.files import load_or_compute, read_job, read_result, read_roadmap, write_cache
from agvcoord.precompute import Precomputed, precompute
from agvcoord.result import Result
from agvcoord.verification import Verification, verify_result

__version__ = "0.1.0"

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
