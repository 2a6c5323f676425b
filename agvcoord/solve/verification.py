"""Independent check of a result: it trusts neither the solver nor the conflict zones.

It uses only the roadmap geometry, the snapshot and the numbers in the result. Between two
consecutive breakpoints (segment or polyline vertices, start or end of a wait) every AGV moves
on a straight piece at constant velocity, so the distance of two AGVs is the norm of a vector
linear in time and its minimum on the interval is found in closed form: the separation check
is exact, not sampled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agvcoord.deadline import Deadline
from agvcoord.model.result import Result, VehicleSchedule
from agvcoord.model.snapshot import Snapshot, Vehicle
from agvcoord.solve.motion import Motions, min_distances, motions_of, ranges

#: Times in a result may differ from lengths/speeds by this much [s], relative to the time.
TIME_TOL = 1e-6
#: Speeds may exceed their bounds by this fraction.
SPEED_RTOL = 1e-9
#: Two AGVs may come closer than ``delta`` by this fraction of ``delta``.
SEPARATION_RTOL = 1e-6
#: The problem said when a deadline stops the check before its end.
NOT_VERIFIED = (
    "verification stopped at the time limit before it had checked everything: the schedule "
    "is not verified"
)


@dataclass
class Verification:
    """Outcome of :func:`verify_result`. ``min_separation`` is in metres, ``None`` below two AGVs."""

    passed: bool
    problems: list[str] = field(default_factory=list)
    #: False when a deadline stopped the check before the end: then it did not pass.
    complete: bool = True
    min_separation: float | None = None
    min_separation_delta: float | None = None
    closest_pair: tuple[str, str] | None = None
    closest_time: float | None = None

    def to_dict(self) -> dict[str, object]:
        return {
            "passed": self.passed,
            "complete": self.complete,
            "problems": self.problems,
            "min_separation": self.min_separation,
            "min_separation_delta": self.min_separation_delta,
            "closest_pair": list(self.closest_pair) if self.closest_pair else None,
            "closest_time": self.closest_time,
            "tolerances": {
                "time_s": TIME_TOL,
                "speed_rel": SPEED_RTOL,
                "separation_rel_delta": SEPARATION_RTOL,
            },
        }


#: Times beyond this are no motion to check the separation of [s] (about 30,000 years; a
#: time of 1e308 s overflows the arithmetic of positions).
MAX_MOTION_TIME = 1e12


def _stated_checks(
    vehicles: list[Vehicle],
    bounds: np.ndarray,
    stated: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    allow_wait: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """For each AGV (its segments ``bounds[i]:bounds[i + 1]`` of the stated velocity,
    enter, wait and exit times): whether :func:`_segment_problems` finds nothing, and
    whether the times describe a motion; every AGV at once.

    Times describe a motion when they are finite, not too large and never go back. A
    schedule whose speeds or totals are wrong still has a motion whose separation is worth
    reporting; one whose clock runs backwards or overflows has none (an exit at -1 s left
    no instant to compare and crashed the check).
    """
    v, enter, wait, exit_ = stated
    starts = bounds[:-1]
    v_min = np.concatenate([veh.v_min for veh in vehicles])
    v_max = np.concatenate([veh.v_max for veh in vehicles])
    d = np.concatenate([veh.d for veh in vehicles])
    # Absurd times (1e308 s) overflow to infinity, which fails the checks; fmax is the
    # max of Python, which takes 1 over a NaN.
    with np.errstate(all="ignore"):
        bad = ~((v_min * (1 - SPEED_RTOL) <= v) & (v <= v_max * (1 + SPEED_RTOL)))
        if not allow_wait:
            bad |= wait > 0
        expected = np.empty_like(exit_)
        expected[1:] = exit_[:-1]
        expected[starts] = 0.0
        bad |= np.abs(enter - expected) > TIME_TOL * np.fmax(1.0, np.abs(expected))
        travel = d / v
        bad |= np.abs(exit_ - enter - wait - travel) > TIME_TOL * np.fmax(1.0, travel)
        passes = ~np.logical_or.reduceat(bad, starts)
        times = np.stack((enter, enter + wait, exit_), axis=1).ravel()
        fine = np.abs(times) <= MAX_MOTION_TIME
        forward = np.ones(len(times), dtype=bool)
        forward[:-1] = np.diff(times) >= -TIME_TOL * np.maximum(1.0, np.abs(times[1:]))
        forward[3 * bounds[1:] - 1] = True  # from one AGV's last time to the next one's first
        ok = fine.reshape(-1, 3).all(axis=1) & forward.reshape(-1, 3).all(axis=1) & (wait >= 0)
        moves = np.logical_and.reduceat(ok, starts)
    return passes, moves


def _box_gaps(boxes: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance between the boxes ``a[k]`` and ``b[k]`` (``[xmin, ymin, xmax, ymax]``, 0 if
    they meet) for every ``k`` [m]."""
    ba, bb = boxes[a], boxes[b]
    zero = np.zeros(len(a))
    dx = np.maximum(zero, np.maximum(ba[:, 0] - bb[:, 2], bb[:, 0] - ba[:, 2]))
    dy = np.maximum(zero, np.maximum(ba[:, 1] - bb[:, 3], bb[:, 1] - ba[:, 3]))
    return np.hypot(dx, dy)


#: Pairs of boxes compared in one vectorised step of :func:`close_pairs`.
SWEEP_CHUNK = 1 << 20


def close_pairs(
    boxes: np.ndarray, reach: float, deadline: Deadline | None = None
) -> np.ndarray | None:
    """Pairs ``(a, b)``, ``a < b``, of boxes at most ``reach`` apart, sorted; shape ``(n, 2)``.

    A sweep along x: with the boxes sorted by ``xmin``, box ``p`` is only compared with the
    boxes after it whose ``xmin`` is within ``reach`` of its ``xmax``; those pairs are then
    kept by the exact gap of :func:`_box_gaps`. None when ``deadline`` passes first.
    """
    n = len(boxes)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    order = np.argsort(boxes[:, 0], kind="stable")
    xs = boxes[order, 0]
    # A hair wider than reach, so that rounding cannot drop a pair the exact test keeps.
    hi = np.searchsorted(xs, boxes[order, 2] + reach * (1 + 1e-9) + 1e-12, side="right")
    counts = np.maximum(hi - np.arange(n) - 1, 0)
    ends = np.cumsum(counts)
    found: list[np.ndarray] = []
    first = 0
    while first < n:
        if deadline is not None and deadline.check("verification"):
            return None
        # As many sorted boxes as give about SWEEP_CHUNK pairs (at least one box).
        base = int(ends[first - 1]) if first else 0
        last = max(first + 1, int(np.searchsorted(ends, base + SWEEP_CHUNK, side="right")))
        last = min(last, n)
        rows = np.arange(first, last)
        c = counts[first:last]
        if c.sum():
            p = np.repeat(rows, c)
            starts = np.repeat(np.cumsum(c) - c, c)
            q = p + 1 + (np.arange(int(c.sum())) - starts)
            a, b = order[p], order[q]
            keep = _box_gaps(boxes, a, b) <= reach
            a, b = a[keep], b[keep]
            found.append(np.column_stack((np.minimum(a, b), np.maximum(a, b))))
        first = last
    pairs = np.concatenate(found) if found else np.zeros((0, 2), dtype=np.int64)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


#: Exact distances of pairs computed between two looks at the clock.
CHECK_EVERY = 256

Closest = tuple[float | None, tuple[str, str] | None, float | None]


def _separation(
    ids: list[str], motions: Motions, delta: float, deadline: Deadline | None
) -> tuple[list[tuple[tuple[str, str], tuple[float, float]]], Closest] | None:
    """The exact distance of every two AGVs that can come within ``2 delta``, and the
    closest two AGVs of all: ``([((a, b), (gap, when)), ...], (gap, pair, when))``.

    ``motions`` are those of ``ids``, in that order. Two AGVs whose motions stay in boxes
    farther apart than ``reach`` are never closer than that (the box gap is a lower bound
    of their distance), so only the pairs of :func:`close_pairs` need
    :func:`min_distances`, first with ``reach = 2 delta``. When the closest of those is
    farther apart than ``reach`` (or there are none), ``reach`` grows until it is not: the
    closest pair is then exact too. Pairs come in the order ``a < b`` of ``ids``; of
    equally close pairs the first is the closest. None when ``deadline`` passes before
    every needed pair was checked.
    """
    n = len(ids)
    boxes = motions.bounding_boxes()
    done: dict[tuple[int, int], tuple[float, float]] = {}
    reach = 2 * delta
    total = n * (n - 1) // 2
    while True:
        pairs = close_pairs(boxes, reach, deadline)
        if pairs is None:
            return None
        fresh = [(a, b) for a, b in pairs.tolist() if (a, b) not in done]
        for first in range(0, len(fresh), CHECK_EVERY):
            if deadline is not None and deadline.check("verification"):
                return None
            part = fresh[first : first + CHECK_EVERY]
            gaps, whens = min_distances(motions, np.array(part, dtype=np.int64))
            done.update(zip(part, zip(gaps.tolist(), whens.tolist(), strict=True), strict=True))
        nearest = min((g for g, _ in done.values()), default=np.inf)
        if nearest <= reach or len(done) >= total:
            break
        # Doubling at least; straight to the box gap of the nearest pair not yet checked
        # would need all of them.
        reach = max(2 * reach, float(nearest)) if np.isfinite(nearest) else 2 * reach
        if not np.isfinite(reach) or reach > 1e300:
            reach = np.inf
    ordered = sorted(done.items())
    closest: Closest = (None, None, None)
    best = np.inf
    for (a, b), (gap, when) in ordered:
        if closest[0] is None or gap < best:
            best, closest = gap, (gap, (ids[a], ids[b]), when)
    near = [((ids[a], ids[b]), gw) for (a, b), gw in ordered if gw[0] <= 2 * delta]
    return near, closest


def _segment_problems(
    vehicle: Vehicle,
    v: np.ndarray,
    enter: np.ndarray,
    wait: np.ndarray,
    exit_: np.ndarray,
    allow_wait: bool,
) -> list[str]:
    """What is wrong with the stated speed and times of each segment of one AGV's path."""
    problems: list[str] = []
    veh = vehicle
    # Absurd times (1e308 s) overflow to infinity, which fails the checks below.
    with np.errstate(over="ignore", invalid="ignore"):
        for k, sid in enumerate(veh.path):
            where = f"vehicle {veh.id!r} segment {sid!r}"
            in_bounds = veh.v_min[k] * (1 - SPEED_RTOL) <= v[k] <= veh.v_max[k] * (1 + SPEED_RTOL)
            if not in_bounds:
                problems.append(
                    f"{where}: velocity {v[k]:.9g} outside [{veh.v_min[k]:.9g}, "
                    f"{veh.v_max[k]:.9g}] m/s"
                )
            if wait[k] > 0 and not allow_wait:
                problems.append(f"{where}: waits {wait[k]:.9g} s, but waiting was not allowed")
            expected_enter = 0.0 if k == 0 else exit_[k - 1]
            if abs(enter[k] - expected_enter) > TIME_TOL * max(1.0, abs(expected_enter)):
                problems.append(
                    f"{where}: enters at {enter[k]:.9g} s, expected {expected_enter:.9g} s"
                )
            if not in_bounds:
                continue  # its travel time means nothing (d / v overflows at 1e-308 m/s)
            travel = veh.d[k] / v[k]
            stated = exit_[k] - enter[k] - wait[k]
            if abs(stated - travel) > TIME_TOL * max(1.0, travel):
                problems.append(
                    f"{where}: {veh.d[k]:.9g} m at {v[k]:.9g} m/s take {travel:.9g} s, "
                    f"the result says {stated:.9g} s"
                )
    return problems


def verify_result(
    snapshot: Snapshot,
    result: Result,
    allow_wait: bool | None = None,
    deadline: Deadline | None = None,
) -> Verification:
    """Check a result against its snapshot: path, bounds, timing, and separation >= delta.

    Parameters
    ----------
    allow_wait
        Whether standing still is allowed; None reads it from the result's ``options``.
    deadline
        Past it the check stops unfinished: ``passed`` and ``complete`` are then False,
        whatever was found so far (a schedule is only verified by a whole check).
    """
    problems: list[str] = []
    if allow_wait is None:
        options = getattr(result, "options", None) or {}
        allow_wait = bool(options.get("allow_wait", False)) if isinstance(options, dict) else False
    if result.status == "infeasible":
        if not result.reason:
            problems.append("an infeasible result must give a reason")
        return Verification(passed=not problems, problems=problems)

    by_id: dict[str, int] = {}
    for n, vs in enumerate(result.vehicles):
        if vs.id in by_id:
            problems.append(f"vehicle {vs.id!r} appears twice in the result")
        by_id[vs.id] = n
    expected = {v.id for v in snapshot.vehicles}
    for vid in sorted(expected - by_id.keys()):
        problems.append(f"vehicle {vid!r} of the snapshot has no schedule")
    for vid in sorted(by_id.keys() - expected):
        problems.append(f"vehicle {vid!r} is not in the snapshot")

    # The schedules that follow their AGV's path, or what is wrong with the path, in order.
    rows: list[tuple[Vehicle, VehicleSchedule] | str] = []
    for n, veh in enumerate(snapshot.vehicles):
        if n % 64 == 0 and deadline is not None and deadline.check("verification"):
            return Verification(
                passed=False,
                problems=[*problems, NOT_VERIFIED],
                complete=False,
            )
        if veh.id not in by_id:
            continue
        sched = result.vehicles[by_id[veh.id]]
        ids = [s.id for s in sched.segments]
        if ids != list(veh.path):
            rows.append(
                f"vehicle {veh.id!r}: segments {ids} differ from the snapshot path {list(veh.path)}"
            )
            continue
        rows.append((veh, sched))
    followed = [row for row in rows if not isinstance(row, str)]
    vehicles = [veh for veh, _ in followed]
    bounds = np.cumsum([0, *(len(veh.path) for veh in vehicles)])
    table = np.array(
        [(s.velocity, s.enter, s.wait, s.exit) for _, sched in followed for s in sched.segments]
    ).reshape(-1, 4)
    v, enter, wait, exit_ = (np.ascontiguousarray(c) for c in table.T)
    stated = (v, enter, wait, exit_)
    empty = np.zeros(0, dtype=bool)
    passes, moves = (
        _stated_checks(vehicles, bounds, stated, allow_wait) if followed else (empty, empty)
    )
    completions: list[float] = []
    moving: list[int] = []
    i = 0
    for row in rows:
        if isinstance(row, str):
            problems.append(row)
            continue
        veh, sched = row
        lo, hi = bounds[i], bounds[i + 1]
        found = len(problems)
        if not passes[i]:
            problems += _segment_problems(
                veh, v[lo:hi], enter[lo:hi], wait[lo:hi], exit_[lo:hi], allow_wait
            )
        last = exit_[hi - 1]
        if abs(sched.completion_time - last) > TIME_TOL * max(1.0, last):
            problems.append(
                f"vehicle {veh.id!r}: completion_time {sched.completion_time:.9g} s is "
                f"not the exit of its last segment, {last:.9g} s"
            )
        completions.append(float(last))
        if moves[i]:
            moving.append(i)
        elif len(problems) == found:
            problems.append(f"vehicle {veh.id!r}: its times do not describe a motion")
        i += 1
    if len(moving) < len(followed):
        at = np.array(moving, dtype=np.int64)
        rows_of = ranges(bounds[at], bounds[at + 1] - bounds[at])
        enter, wait, exit_ = enter[rows_of], wait[rows_of], exit_[rows_of]

    if completions and len(completions) == len(snapshot.vehicles):
        total, last = sum(completions), max(completions)
        if result.agv_time is None or abs(result.agv_time - total) > TIME_TOL * max(1.0, total):
            problems.append(
                f"agv_time {result.agv_time} is not the sum of completion times, {total:.9g}"
            )
        if result.clearing_time is None or abs(result.clearing_time - last) > TIME_TOL * max(
            1.0, last
        ):
            problems.append(
                f"clearing_time {result.clearing_time} is not the largest completion "
                f"time, {last:.9g}"
            )

    delta = snapshot.roadmap.delta
    out = Verification(passed=False, problems=problems)
    movers = [vehicles[i] for i in moving]
    motions = motions_of(snapshot, movers, enter, wait, exit_) if movers else Motions.of([])
    separation = _separation([veh.id for veh in movers], motions, delta, deadline)
    if separation is None:
        out.complete = False
        problems.append(NOT_VERIFIED)
    else:
        gaps, (out.min_separation, out.closest_pair, out.closest_time) = separation
        for (a, b), (gap, when) in gaps:
            if gap < delta * (1 - SEPARATION_RTOL):
                problems.append(
                    f"vehicles {a!r} and {b!r} come {gap:.6g} m apart at "
                    f"t = {when:.6g} s, closer than delta = {delta:g} m"
                )
    if out.min_separation is not None:
        out.min_separation_delta = out.min_separation / delta
    out.passed = not problems
    return out
