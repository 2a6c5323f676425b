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
from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot, Vehicle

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
class Motion:
    """Piecewise linear motion: position ``p0[k] + (p1[k] - p0[k]) (t - t0[k]) / (t1[k] - t0[k])``."""

    t0: np.ndarray
    t1: np.ndarray
    p0: np.ndarray
    p1: np.ndarray

    def end_time(self) -> float:
        return float(self.t1[-1]) if len(self.t1) else 0.0

    def bounding_box(self) -> np.ndarray:
        """``[xmin, ymin, xmax, ymax]`` of every position the motion takes [m]."""
        if len(self.t0) == 0:
            return np.array([np.inf, np.inf, -np.inf, -np.inf])
        pts = np.concatenate((self.p0, self.p1))
        return np.concatenate((pts.min(axis=0), pts.max(axis=0)))

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Positions at many times, shape ``(len(times), 2)``; clamped outside the motion."""
        if len(self.t0) == 0:
            return np.zeros((len(times), 2))
        knots_t = np.concatenate((self.t0[:1], self.t1))
        knots = np.concatenate((self.p0[:1], self.p1))
        return np.column_stack(
            (np.interp(times, knots_t, knots[:, 0]), np.interp(times, knots_t, knots[:, 1]))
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


def motion_of(
    snapshot: Snapshot, vehicle: Vehicle, enter: np.ndarray, wait: np.ndarray, exit_: np.ndarray
) -> Motion:
    """Motion of one AGV from its stated per-segment times (waits at the segment start)."""
    t0: list[float] = []
    t1: list[float] = []
    p0: list[np.ndarray] = []
    p1: list[np.ndarray] = []
    for k, sid in enumerate(vehicle.path):
        seg = snapshot.roadmap.segments[sid]
        s_start = vehicle.offset if k == 0 else 0.0
        start_point = seg.point_at(s_start)
        move_start = enter[k] + wait[k]
        if wait[k] > 0:
            t0.append(enter[k])
            t1.append(move_start)
            p0.append(start_point)
            p1.append(start_point)
        length = seg.length - s_start
        duration = exit_[k] - move_start
        # Arc lengths of the vertices still ahead, and the piece boundaries between them.
        ahead = seg.cumulative > s_start
        s_knots = np.concatenate(([s_start], seg.cumulative[ahead]))
        pts = [start_point, *seg.points[ahead]]  # the vertices ahead are where they are
        for a in range(len(s_knots) - 1):
            ta = move_start + duration * (s_knots[a] - s_start) / length
            tb = move_start + duration * (s_knots[a + 1] - s_start) / length
            t0.append(ta)
            t1.append(tb)
            p0.append(pts[a])
            p1.append(pts[a + 1])
    return Motion(
        np.array(t0), np.array(t1), np.array(p0).reshape(-1, 2), np.array(p1).reshape(-1, 2)
    )


#: Times beyond this are no motion to check the separation of [s] (about 30,000 years; a
#: time of 1e308 s overflows the arithmetic of positions).
MAX_MOTION_TIME = 1e12


def _is_motion(enter: np.ndarray, wait: np.ndarray, exit_: np.ndarray) -> bool:
    """Whether stated times describe a motion: finite, not too large, never going back.

    A schedule whose speeds or totals are wrong still has a motion whose separation is worth
    reporting; one whose clock runs backwards or overflows has none (an exit at -1 s left no
    instant to compare and crashed the check).
    """
    with np.errstate(over="ignore", invalid="ignore"):  # 1e308 + 1e308 is no motion either
        times = np.stack((enter, enter + wait, exit_), axis=1).ravel()
    return bool(
        np.all(np.abs(times) <= MAX_MOTION_TIME)
        and np.all(wait >= 0)
        and np.all(np.diff(times) >= -TIME_TOL * np.maximum(1.0, np.abs(times[1:])))
    )


def min_distance(a: Motion, b: Motion) -> tuple[float, float]:
    """Smallest distance of two motions while both exist, and when it happens [m], [s].

    Between consecutive breakpoints of either motion both move linearly, so the relative
    position is ``r0 + w u`` for ``u`` in ``[0, 1]`` and its smallest norm is at
    ``u = clip(-r0.w / w.w)``: exact, and vectorised over all intervals.
    """
    horizon = min(a.end_time(), b.end_time())
    times = np.unique(np.concatenate(([0.0, horizon], a.t0, a.t1, b.t0, b.t1)))
    times = times[(times >= 0.0) & (times <= horizon)]
    r = a.positions(times) - b.positions(times)
    if len(times) == 1:
        return float(np.linalg.norm(r[0])), 0.0
    r0, w = r[:-1], r[1:] - r[:-1]
    ww = np.einsum("ij,ij->i", w, w)
    rw = np.einsum("ij,ij->i", r0, w)
    u = np.where(ww > 0, np.clip(-rw / np.where(ww > 0, ww, 1.0), 0.0, 1.0), 0.0)
    gaps = np.linalg.norm(r0 + w * u[:, None], axis=1)
    k = int(np.argmin(gaps))
    return float(gaps[k]), float(times[k] + (times[k + 1] - times[k]) * u[k])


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
CHECK_EVERY = 32

Closest = tuple[float | None, tuple[str, str] | None, float | None]


def _separation(
    ids: list[str], motions: dict[str, Motion], delta: float, deadline: Deadline | None
) -> tuple[list[tuple[tuple[str, str], tuple[float, float]]], Closest] | None:
    """The exact distance of every two AGVs that can come within ``2 delta``, and the
    closest two AGVs of all: ``([((a, b), (gap, when)), ...], (gap, pair, when))``.

    Two AGVs whose motions stay in boxes farther apart than ``reach`` are never closer
    than that (the box gap is a lower bound of their distance), so only the pairs of
    :func:`close_pairs` need :func:`min_distance`, first with ``reach = 2 delta``. When the
    closest of those is farther apart than ``reach`` (or there are none), ``reach`` grows
    until it is not: the closest pair is then exact too. Pairs come in the order ``a < b``
    of ``ids``; of equally close pairs the first is the closest. None when ``deadline``
    passes before every needed pair was checked.
    """
    n = len(ids)
    boxes = np.array([motions[vid].bounding_box() for vid in ids]).reshape(-1, 4)
    done: dict[tuple[int, int], tuple[float, float]] = {}
    reach = 2 * delta
    total = n * (n - 1) // 2
    while True:
        pairs = close_pairs(boxes, reach, deadline)
        if pairs is None:
            return None
        for count, (a, b) in enumerate(pairs.tolist()):
            if (a, b) in done:
                continue
            if count % CHECK_EVERY == 0 and deadline is not None and deadline.check("verification"):
                return None
            done[a, b] = min_distance(motions[ids[a]], motions[ids[b]])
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

    motions: dict[str, Motion] = {}
    completions: list[float] = []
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
            problems.append(
                f"vehicle {veh.id!r}: segments {ids} differ from the snapshot path {list(veh.path)}"
            )
            continue
        v = np.array([s.velocity for s in sched.segments])
        enter = np.array([s.enter for s in sched.segments])
        exit_ = np.array([s.exit for s in sched.segments])
        wait = np.array([s.wait for s in sched.segments])
        found = len(problems)
        # Absurd times (1e308 s) overflow to infinity, which fails the checks below.
        with np.errstate(over="ignore", invalid="ignore"):
            for k, sid in enumerate(veh.path):
                where = f"vehicle {veh.id!r} segment {sid!r}"
                in_bounds = (
                    veh.v_min[k] * (1 - SPEED_RTOL) <= v[k] <= veh.v_max[k] * (1 + SPEED_RTOL)
                )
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
        if abs(sched.completion_time - exit_[-1]) > TIME_TOL * max(1.0, exit_[-1]):
            problems.append(
                f"vehicle {veh.id!r}: completion_time {sched.completion_time:.9g} s is "
                f"not the exit of its last segment, {exit_[-1]:.9g} s"
            )
        completions.append(float(exit_[-1]))
        if _is_motion(enter, wait, exit_):
            motions[veh.id] = motion_of(snapshot, veh, enter, wait, exit_)
        elif len(problems) == found:
            problems.append(f"vehicle {veh.id!r}: its times do not describe a motion")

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
    ids = list(motions)
    separation = _separation(ids, motions, delta, deadline)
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
