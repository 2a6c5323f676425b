"""Traces of `agvcoord simulate --trace`: one JSON line per time step, and their check."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import InputError, Problem

#: Two AGVs may come closer than delta by this fraction of delta.
SEPARATION_RTOL = 1e-9


def read_frames(path: Path) -> list[dict[str, Any]]:
    """Every line of a trace as ``{"t": ..., "positions": {...}}``; InputError for a bad one."""
    frames = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError([Problem(str(path), "", f"cannot read the trace: {exc}")]) from exc
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
            float(data["t"])
            dict(data["positions"])
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(
                [Problem(str(path), f"line {number}", f"not a trace line ({exc})")]
            ) from exc
        frames.append(data)
    if not frames:
        raise InputError([Problem(str(path), "", "the trace has no frames")])
    return frames


def check_trace(path: Path, delta: float, max_problems: int = 20) -> dict[str, Any]:
    """Every two AGVs at least ``delta`` apart in every line of the trace at ``path``.

    Raises :class:`InputError` for a line that is not ``{"t": ..., "positions": {...}}``.
    """
    problems: list[str] = []
    min_sep, where = np.inf, None
    steps = 0
    try:
        handle = path.open(encoding="utf-8")
    except OSError as exc:
        raise InputError(
            [Problem(str(path), "", f"cannot read the trace: {exc.strerror or exc}")]
        ) from exc
    with handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                data = json.loads(line)
                t = float(data["t"])
                ids = list(data["positions"])
                pts = np.array([data["positions"][i] for i in ids], dtype=float).reshape(-1, 2)
            except (ValueError, KeyError, TypeError) as exc:
                raise InputError(
                    [
                        Problem(
                            str(path),
                            f"line {number}",
                            f'not a trace line {{"t": ..., "positions": {{id: [x, y]}}}} ({exc})',
                        )
                    ]
                ) from exc
            if not np.all(np.isfinite(pts)):
                raise InputError(
                    [Problem(str(path), f"line {number}", "positions must be finite numbers")]
                )
            steps += 1
            if len(ids) < 2:
                continue
            gaps = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
            np.fill_diagonal(gaps, np.inf)
            k = int(np.argmin(gaps))
            i, j = divmod(k, len(ids))
            if gaps[i, j] < min_sep:
                min_sep, where = (
                    float(gaps[i, j]),
                    {"t": t, "vehicles": [ids[i], ids[j]], "line": number},
                )
            if gaps[i, j] < delta * (1 - SEPARATION_RTOL) and len(problems) < max_problems:
                problems.append(
                    f"line {number}: t = {t:g} s: {ids[i]!r} and {ids[j]!r} are {gaps[i, j]:.4f} m apart, closer than delta = {delta:g} m"
                )
    return {
        "passed": not problems,
        "steps": steps,
        "min_separation": None if not np.isfinite(min_sep) else min_sep,
        "closest": where,
        "problems": problems,
    }
