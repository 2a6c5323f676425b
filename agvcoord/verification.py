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

from agvcoord.result import Result
from agvcoord.snapshot import Snapshot, Vehicle

#: Times in a result may differ from lengths/speeds by this much [s], relative to the time.
TIME_TOL = 1e-6
#: Speeds may exceed their bounds by this fraction.
SPEED_RTOL = 1e-9
#: Two AGVs may come closer than ``delta`` by this fraction of ``delta``.
SEPARATION_RTOL = 1e-6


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
    min_separation: float | None = None
    min_separation_delta: float | None = None
    closest_pair: tuple[str, str] | None = None
    closest_time: float | None = None

    def to_dict(self) -> dict[str, object]:
        return {
            "passed": self.passed,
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


def _box_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two axis-aligned boxes ``[xmin, ymin, xmax, ymax]`` (0 if they meet)."""
    dx = max(0.0, a[0] - b[2], b[0] - a[2])
    dy = max(0.0, a[1] - b[3], b[1] - a[3])
    return float(np.hypot(dx, dy))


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


def verify_result(
    snapshot: Snapshot, result: Result, allow_wait: bool | None = None
) -> Verification:
    """Check a result against its snapshot: path, bounds, timing, and separation >= delta.

    Parameters
    ----------
    allow_wait
        Whether standing still is allowed; None reads it from the result's ``options``.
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
    for veh in snapshot.vehicles:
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
        for k, sid in enumerate(veh.path):
            where = f"vehicle {veh.id!r} segment {sid!r}"
            if v[k] < veh.v_lo[k] * (1 - SPEED_RTOL) or v[k] > veh.v_hi[k] * (1 + SPEED_RTOL):
                problems.append(
                    f"{where}: velocity {v[k]:.9g} outside [{veh.v_lo[k]:.9g}, "
                    f"{veh.v_hi[k]:.9g}] m/s"
                )
            if wait[k] > 0 and not allow_wait:
                problems.append(f"{where}: waits {wait[k]:.9g} s, but waiting was not allowed")
            expected_enter = 0.0 if k == 0 else exit_[k - 1]
            if abs(enter[k] - expected_enter) > TIME_TOL * max(1.0, abs(expected_enter)):
                problems.append(
                    f"{where}: enters at {enter[k]:.9g} s, expected {expected_enter:.9g} s"
                )
            travel = veh.d[k] / v[k] if v[k] > 0 else np.inf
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
        motions[veh.id] = motion_of(snapshot, veh, enter, wait, exit_)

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
    boxes = {vid: m.bounding_box() for vid, m in motions.items()}
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            # Two AGVs whose whole motions stay in boxes farther apart than delta need no
            # closer look; the box gap is a lower bound of their distance.
            gap = _box_gap(boxes[ids[a]], boxes[ids[b]])
            when = 0.0
            if gap <= 2 * delta or out.min_separation is None or gap < out.min_separation:
                gap, when = min_distance(motions[ids[a]], motions[ids[b]])
            if out.min_separation is None or gap < out.min_separation:
                out.min_separation, out.closest_pair, out.closest_time = gap, (ids[a], ids[b]), when
            if gap < delta * (1 - SEPARATION_RTOL):
                problems.append(
                    f"vehicles {ids[a]!r} and {ids[b]!r} come {gap:.6g} m apart at "
                    f"t = {when:.6g} s, closer than delta = {delta:g} m"
                )
    if out.min_separation is not None:
        out.min_separation_delta = out.min_separation / delta
    out.passed = not problems
    return out
