"""What would fix an infeasible result, worded for the command line.

The library says it as data: ``report.suggestions`` and the fixes of ``report.diagnosis``
name options by their :class:`~agvcoord.solve.options.SolveOptions` names (``option``,
``change`` and ``value``; a fix has its ``text`` too). Here they become flags and sentences;
nothing here imports numpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: The command line's flag of every option a suggestion may name.
FLAGS = {
    "time_limit": "--time-limit",
    "method": "--method",
    "zone_model": "--zones",
    "allow_wait": "--allow-wait",
    "time_margin": "--time-margin",
    "objective": "--objective",
}


def flag(suggestion: Mapping[str, Any]) -> str:
    """The flag a suggestion means, with its value when it sets one: ``--zones segment``."""
    option = str(suggestion["option"])
    name = FLAGS.get(option, "--" + option.replace("_", "-"))
    value = suggestion.get("value")
    if suggestion.get("change", "set") != "set" or value is None or value is True:
        return name
    return f"{name} {value}"


def hint(suggestion: Mapping[str, Any]) -> str:
    """One suggestion or fix as a sentence with its flag.

    >>> hint({"option": "time_limit", "change": "raise"})
    'a longer --time-limit may give a schedule'
    >>> hint({"option": "method", "change": "set", "value": "exact"})
    'try --method exact'
    >>> hint({"option": "time_margin", "change": "lower", "value": 37.6, "text": "a time margin of at most 37.6 s gives a schedule"})
    'a time margin of at most 37.6 s gives a schedule (--time-margin)'
    """
    if "text" in suggestion:
        return f"{suggestion['text']} ({flag(suggestion)})"
    change = suggestion.get("change", "set")
    if change == "raise":
        if suggestion["option"] == "time_limit":
            return f"a longer {flag(suggestion)} may give a schedule"
        return f"try a larger {flag(suggestion)}"
    if change == "lower":
        return f"try a smaller {flag(suggestion)}"
    if suggestion.get("value") is False:
        return f"try without {flag(suggestion)}"
    return f"try {flag(suggestion)}"


def hints(report: Mapping[str, Any]) -> list[str]:
    """Every hint of a result's ``report``: its suggestions, then the diagnosis's fixes of
    options (a fix of an AGV's ``v_min`` is a change of the snapshot: its text says it)."""
    fixes = report.get("diagnosis", {}).get("fixes", [])
    out: list[str] = []
    for suggestion in [*report.get("suggestions", []), *(f for f in fixes if "option" in f)]:
        text = hint(suggestion)
        if text not in out:
            out.append(text)
    return out
