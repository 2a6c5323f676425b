"""NURBS curves (rational B-splines), as LIF gives edge trajectories, and their polylines."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

#: Parameter intervals a trajectory is sampled in; its interior knots are added to them.
TRAJECTORY_SAMPLES = 20


def nurbs_points(
    degree: int, knots: ArrayLike, points: ArrayLike, weights: ArrayLike | None, u: ArrayLike
) -> np.ndarray:
    """Points of a NURBS curve (rational B-spline) at parameters ``u``.

    The B-spline of the homogeneous control points ``(w x, w y, w)`` (scipy's
    :class:`~scipy.interpolate.BSpline`), divided by the weight: exact for conics such as
    circular arcs.

    Parameters
    ----------
    degree
        Polynomial degree p >= 1.
    knots
        Non-decreasing knot vector of length ``len(points) + degree + 1``.
    points
        Control points, shape ``(n, 2)`` [m].
    weights
        Positive weights, shape ``(n,)``; None for all ones (a plain B-spline).
    u
        Parameters in the curve's domain ``[knots[degree], knots[n]]``.

    Returns
    -------
    np.ndarray
        Shape ``(len(u), 2)`` [m].

    Raises
    ------
    ValueError
        When the curve is not well defined; the message says why.
    """
    p = degree
    t = np.asarray(knots, dtype=float)
    ctrl = np.asarray(points, dtype=float)
    n = len(ctrl)
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    _check_nurbs(p, t, ctrl, w)
    homogeneous = np.column_stack([ctrl * w[:, None], w])
    params = np.atleast_1d(np.asarray(u, dtype=float))
    lo, hi = t[p], t[n]
    if np.any((params < lo) | (params > hi)):
        raise ValueError(f"parameters must lie in the curve's domain [{lo:g}, {hi:g}]")
    # Imported here: scipy.interpolate takes about half a second to load, which a LIF file
    # without trajectories (and every other importer) should not pay.
    from scipy.interpolate import BSpline

    d = BSpline(t, homogeneous, p, extrapolate=False)(params)
    # At the domain's end the curve is the limit from the left, in the last non-empty knot
    # span. BSpline takes the span ending there, which is empty when the end knot is repeated
    # more than degree + 1 times: evaluate those parameters on the curve cut after that span.
    last = int(np.flatnonzero(t[p:n] < t[p + 1 : n + 1])[-1]) + p
    if last < n - 1:
        end = params == hi
        d[end] = BSpline(t[: last + p + 2], homogeneous[: last + 1], p, extrapolate=False)(
            params[end]
        )
    return np.asarray(d[:, :2] / d[:, 2:])


def sample_nurbs(
    degree: int,
    knots: ArrayLike,
    points: ArrayLike,
    weights: ArrayLike | None = None,
    samples: int = TRAJECTORY_SAMPLES,
) -> np.ndarray:
    """A polyline through a NURBS curve, from its start to its end.

    The domain is cut into ``samples`` equal parameter intervals and at every interior knot
    too, so that the corners of a degree-1 curve (its control polygon) are kept exactly.

    Returns
    -------
    np.ndarray
        Shape ``(m, 2)`` [m], ``m >= samples + 1``.
    """
    t = np.asarray(knots, dtype=float)
    ctrl = np.asarray(points, dtype=float)
    n = len(ctrl)
    _check_nurbs(degree, t, ctrl, np.ones(n) if weights is None else np.asarray(weights, float))
    lo, hi = t[degree], t[n]
    u = np.union1d(np.linspace(lo, hi, samples + 1), t[(t > lo) & (t < hi)])
    return nurbs_points(degree, t, points, weights, u)


def _check_nurbs(p: int, t: np.ndarray, ctrl: np.ndarray, w: np.ndarray) -> None:
    n = len(ctrl)
    if p < 1:
        raise ValueError(f"degree {p} must be at least 1")
    if ctrl.ndim != 2 or ctrl.shape[1] != 2:
        raise ValueError("control points must be [x, y] pairs")
    if n < p + 1:
        raise ValueError(f"a degree-{p} curve needs at least {p + 1} control points, not {n}")
    if t.ndim != 1 or len(t) != n + p + 1:
        raise ValueError(
            f"the knot vector has {len(t)} values; {n} control points of degree {p} need "
            f"{n + p + 1} (control points + degree + 1)"
        )
    if w.shape != (n,):
        raise ValueError(f"{w.size} weights for {n} control points")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(ctrl)) and np.all(np.isfinite(w))):
        raise ValueError("knots, control points and weights must be finite numbers")
    if np.any(np.diff(t) < 0):
        raise ValueError("the knot vector must be non-decreasing")
    if not t[p] < t[n]:
        raise ValueError(f"the curve's domain [knots[{p}], knots[{n}]] is empty")
    if np.any(w <= 0):
        raise ValueError("weights must be positive")
