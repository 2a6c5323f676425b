"""The options every importer takes (the vehicle disc and its speed bounds), checked one way.

Each importer fills in what the user left out from its own format (a vehicle's size, the
fastest speed the file gives, a fixed default), then checks the bounds it ended with through
:func:`check_speeds`, which names where each bound came from. One message style for all:
``option NAME must be a positive finite number [UNIT], not VALUE`` and ``v_min A m/s (FROM)
must be below v_max B m/s (FROM); ...``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from agvcoord.errors import InputError, Problem, listing

#: Default lower speed bound of a format whose file gives v_max [m/s], unless 10 % of that
#: v_max is smaller (:func:`default_v_min`).
DEFAULT_V_MIN = 0.1

#: Where a bound given on the command line comes from, in messages.
GIVEN_V_MIN = "option v_min"
GIVEN_V_MAX = "option v_max"

_UNITS = {"cell": "m", "diameter": "m", "v_min": "m/s", "v_max": "m/s"}


def check_options(source: str, **options: float | None) -> None:
    """Refuse, before the file is read, options out of range: each one given (not None) a
    positive finite number, and ``v_min`` below ``v_max`` when both are given.

    ``options`` are among ``cell``, ``diameter``, ``v_min`` and ``v_max``, in the order to
    report them.

    Raises
    ------
    InputError
        One problem per option out of range, located at the whole ``source``.
    """
    problems = [
        Problem(
            source,
            "",
            f"option {name} must be a positive finite number [{_UNITS[name]}], not {value!r}",
        )
        for name, value in options.items()
        if value is not None and not (math.isfinite(value) and value > 0)
    ]
    if problems:
        raise InputError(problems)
    v_min, v_max = options.get("v_min"), options.get("v_max")
    if v_min is not None and v_max is not None:
        check_speeds(source, v_min, GIVEN_V_MIN, v_max, GIVEN_V_MAX)


def speed_problems(
    source: str, v_min: float, v_min_from: str, v_max: float, v_max_from: str
) -> list[Problem]:
    """The problem of bounds where ``v_min`` is not below ``v_max`` (none when it is);
    ``*_from`` say where each came from (``"option v_min"``, ``"the default"``, ...)."""
    if v_min < v_max:
        return []
    return [
        Problem(
            source,
            "",
            f"v_min {v_min:g} m/s ({v_min_from}) must be below v_max {v_max:g} m/s "
            f"({v_max_from}); give a lower v_min or a higher v_max",
        )
    ]


def check_speeds(source: str, v_min: float, v_min_from: str, v_max: float, v_max_from: str) -> None:
    """Raise the :func:`speed_problems` of these bounds, if any."""
    problems = speed_problems(source, v_min, v_min_from, v_max, v_max_from)
    if problems:
        raise InputError(problems)


def default_v_min(v_max: float) -> float:
    """The lower speed bound of a format whose file gives the upper one: 0.1 m/s, or 10 % of
    ``v_max`` if that is smaller [m/s]."""
    return min(DEFAULT_V_MIN, v_max / 10)


def slow_segments_warning(segments: Sequence[dict[str, Any]], v_min: float) -> str | None:
    """The warning for segments whose own ``v_max`` is below ``v_min``, which no AGV can use."""
    slow = [s["id"] for s in segments if s.get("v_max", math.inf) < v_min]
    if not slow:
        return None
    if len(slow) == 1:
        what, them = f"segment {slow[0]!r} allows", "it"
    else:
        what, them = f"{len(slow)} segments ({listing(slow, 5)}) allow", "them"
    return (
        f"{what} less than v_min {v_min:g} m/s; AGVs whose paths use {them} are refused: "
        "give a lower v_min"
    )
