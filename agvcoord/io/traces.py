"""Traces of `agvcoord simulate --trace`: one JSON line per time step, and their check."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import InputError, Problem
from agvcoord.model.roadmap import Roadmap
from agvcoord.solve.verification import SEPARATION_RTOL  # the one of results, for traces too

#: How far a trace position may lie from every segment and node of the roadmap [m]: simulate
#: writes positions on the roadmap rounded to 1e-6 m; recorded traces need a larger one.
OFF_ROAD_TOLERANCE = 1e-3


#: Positions and times in a trace line are rounded to this many decimals [m, s].
TRACE_DECIMALS = 6


def trace_line(t: float, positions: Mapping[str, Any]) -> str:
    """One line of a trace: the time ``t`` [s] and every AGV's ``(x, y)`` [m] (a pair or an
    array of two), as JSON.

    The generating half of the format :func:`parse_frames` reads.
    """
    return (
        json.dumps(
            {
                "t": round(t, TRACE_DECIMALS),
                "positions": {
                    agv: [round(float(xy[0]), TRACE_DECIMALS), round(float(xy[1]), TRACE_DECIMALS)]
                    for agv, xy in positions.items()
                },
            }
        )
        + "\n"
    )


def read_frames(path: Path) -> list[dict[str, Any]]:
    """Every line of the trace file ``path`` as ``{"t": ..., "positions": {...}}``; see
    :func:`parse_frames`."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError([Problem(str(path), "", f"cannot read the trace: {exc}")]) from exc
    return parse_frames(text, str(path))


def parse_frames(text: str, source: str) -> list[dict[str, Any]]:
    """Every line of a trace as ``{"t": ..., "positions": {...}}``; InputError for a bad one.

    ``source`` names the trace in problems.
    """
    frames = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
            float(data["t"])
            dict(data["positions"])
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(
                [Problem(source, f"line {number}", f"not a trace line ({exc})")]
            ) from exc
        frames.append(data)
    if not frames:
        raise InputError([Problem(source, "", "the trace has no frames")])
    return frames


class _Road:
    """Distance from points to the roadmap (every segment and node), by a spatial index."""

    def __init__(self, roadmap: Roadmap) -> None:
        import shapely

        from agvcoord.geometry.collision import segment_geometries

        nodes = shapely.points(np.array(list(roadmap.nodes.values()), dtype=float).reshape(-1, 2))
        self.geoms = np.concatenate([segment_geometries(roadmap), nodes])
        self.tree = shapely.STRtree(self.geoms)

    def off(self, pts: np.ndarray, tolerance: float) -> list[tuple[int, float]]:
        """Index and distance [m] of every point farther than ``tolerance`` from the roadmap."""
        import shapely

        points = shapely.points(pts)
        near, _ = self.tree.query(points, predicate="dwithin", distance=tolerance)
        far = np.setdiff1d(np.arange(len(pts)), near)
        if not len(far):
            return []
        _, dist = self.tree.query_nearest(points[far], return_distance=True, all_matches=False)
        return list(zip(far.tolist(), dist.tolist(), strict=True))


def check_trace(
    path: Path,
    roadmap: Roadmap,
    tolerance: float = OFF_ROAD_TOLERANCE,
    max_problems: int = 20,
) -> dict[str, Any]:
    """Check the trace file at ``path`` against ``roadmap``, line by line as it is read; see
    :func:`check_trace_lines`."""
    try:
        handle = path.open(encoding="utf-8")
    except OSError as exc:
        raise InputError(
            [Problem(str(path), "", f"cannot read the trace: {exc.strerror or exc}")]
        ) from exc
    with handle:
        return check_trace_lines(handle, roadmap, str(path), tolerance, max_problems)


def check_trace_lines(
    lines: Iterable[str],
    roadmap: Roadmap,
    source: str,
    tolerance: float = OFF_ROAD_TOLERANCE,
    max_problems: int = 20,
) -> dict[str, Any]:
    """Check the lines of a trace against ``roadmap``: every line is ``{"t": ..., "positions":
    {id: [x, y]}}``, times increase from line to line, every position is within ``tolerance``
    [m] of a segment or node of the roadmap, and every two AGVs are at least ``delta`` apart.

    Raises :class:`InputError` for a line that is not such a JSON object. Every other fault is
    a problem of the report (``passed`` false): the first ``max_problems`` are given as one
    line each, ``problem_count`` counts them all. ``min_separation`` and ``closest`` are None
    when no line holds two AGVs.
    """
    problems: list[str] = []
    count = 0

    def problem(text: str) -> None:
        nonlocal count
        count += 1
        if len(problems) < max_problems:
            problems.append(text)

    road = _Road(roadmap)
    delta = roadmap.delta
    min_sep, where = np.inf, None
    steps = 0
    last: tuple[float, int] | None = None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
            t = float(data["t"])
            positions = dict(data["positions"])
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(
                [
                    Problem(
                        source,
                        f"line {number}",
                        f'not a trace line {{"t": ..., "positions": {{id: [x, y]}}}} ({exc})',
                    )
                ]
            ) from exc
        steps += 1
        if not np.isfinite(t):
            problem(f"line {number}: t = {t} is not a finite number of seconds")
        elif last is not None and t <= last[0]:
            problem(
                f"line {number}: t = {t:g} s is not after t = {last[0]:g} s of line "
                f"{last[1]}; the times of a trace increase from line to line"
            )
        if np.isfinite(t):
            last = (t, number)
        ids, rows = [], []
        for aid, value in positions.items():
            xy = _position(value)
            if xy is None:
                problem(
                    f"line {number}: the position of {aid!r} is {json.dumps(value)}, "
                    "not [x, y] (two finite numbers, in metres)"
                )
                continue
            ids.append(aid)
            rows.append(xy)
        pts = np.array(rows, dtype=float).reshape(-1, 2)
        for k, dist in road.off(pts, tolerance):
            problem(
                f"line {number}: t = {t:g} s: {ids[k]!r} at ({pts[k, 0]:g}, {pts[k, 1]:g}) "
                f"is {dist:.4g} m off the roadmap (the tolerance is {tolerance:g} m)"
            )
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
        if gaps[i, j] < delta * (1 - SEPARATION_RTOL):
            problem(
                f"line {number}: t = {t:g} s: {ids[i]!r} and {ids[j]!r} are {gaps[i, j]:.4f} m apart, closer than delta = {delta:g} m"
            )
    return {
        "passed": count == 0,
        "steps": steps,
        "min_separation": None if not np.isfinite(min_sep) else min_sep,
        "closest": where,
        "problem_count": count,
        "problems": problems,
    }


def _position(value: Any) -> tuple[float, float] | None:
    """``value`` as (x, y) when it is a list of two finite numbers, else None."""
    if not isinstance(value, list) or len(value) != 2:
        return None
    if not all(isinstance(c, int | float) and not isinstance(c, bool) for c in value):
        return None
    x, y = float(value[0]), float(value[1])
    return (x, y) if np.isfinite(x) and np.isfinite(y) else None
