"""The time limit of one solve: one deadline on the monotonic clock, shared by every stage.

``--time-limit`` bounds the whole solve of a snapshot, from building its conflict zones to
verifying the answer, not each stage on its own: :func:`agvcoord.solve.coordination.solve_snapshot`
makes one :class:`Deadline` and hands it, or a share of what is left of it, to each stage.
A stage that stops early because of it says so with :meth:`Deadline.note`; the result then
reports ``time_limit_reached`` and which stages were cut.

A share may ``keep`` time back for what must follow it (the search keeps the verification
reserve of :func:`agvcoord.solve.state.verification_reserve`): a schedule found is always
built and verified, so its verification must fit before the deadline, not after it.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class TimeLimitReached(Exception):
    """A stage that cannot give a partial answer ran out of time (caught by the driver)."""

    def __init__(self, stage: str) -> None:
        super().__init__(f"the time limit was reached while {stage}")
        self.stage = stage


class Deadline:
    """A point on the monotonic clock by which a solve must be done.

    Parameters
    ----------
    seconds
        Time from now to the deadline [s]; ``inf`` for none.
    clock
        The clock, ``time.perf_counter`` (monotonic) unless a test gives another.
    """

    def __init__(
        self, seconds: float = float("inf"), clock: Callable[[], float] = time.perf_counter
    ) -> None:
        self.clock = clock
        self.start = clock()
        self.end = self.start + seconds
        #: Stages that stopped early because of this deadline, shared with its shares.
        self.cut: list[str] = []
        #: The stage every note of this deadline is recorded as, when not None.
        self.stage: str | None = None

    @classmethod
    def coerce(cls, deadline: Deadline | None, seconds: float) -> Deadline:
        """``deadline``, or a new one ``seconds`` from now (for callers without one)."""
        return deadline if deadline is not None else cls(seconds)

    def remaining(self) -> float:
        """Seconds left, at least 0 [s]."""
        return max(0.0, self.end - self.clock())

    def expired(self) -> bool:
        return self.clock() >= self.end

    def share(
        self, fraction: float, stage: str | None = None, keep: float = 0.0, least: float = 0.0
    ) -> Deadline:
        """A deadline ``fraction`` of the remaining time from now, noting into this one.

        The share never ends after this deadline, so stages given shares of one deadline
        cannot add up to more than it. ``stage`` names every stage the share notes (e.g. the
        searches a diagnosis runs are the diagnosis); by default this deadline's name.
        ``keep`` [s] is left over after the share for what follows it, as far as the share
        keeps at least ``least`` of the remaining time: a search with no time finds nothing,
        so where the reserve does not fit, what follows overruns instead.
        """
        out = Deadline.__new__(Deadline)
        out.clock = self.clock
        out.start = self.clock()
        left = max(0.0, self.end - out.start)
        out.end = out.start + max(min(fraction * left, left - keep), least * left)
        out.cut = self.cut
        out.stage = stage if stage is not None else self.stage
        return out

    def note(self, stage: str) -> None:
        """Record that ``stage`` stopped early because of the deadline (or a share of it)."""
        stage = self.stage or stage
        if stage not in self.cut:
            self.cut.append(stage)

    def check(self, stage: str) -> bool:
        """True (and noted) when the deadline has passed: ``stage`` should stop now."""
        if self.expired():
            self.note(stage)
            return True
        return False

    def require(self, stage: str) -> None:
        """Raise :class:`TimeLimitReached` when the deadline has passed."""
        if self.check(stage):
            raise TimeLimitReached(stage)

    @property
    def reached(self) -> bool:
        """Whether any stage was cut short by this deadline (or a share of it)."""
        return bool(self.cut)
