"""Keeping what native solver code prints off the product's standard output."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def native_stdout_silenced() -> Iterator[None]:
    """Drop what native code prints on file descriptor 1 meanwhile.

    HiGHS prints some diagnostics with printf even when told to be quiet (such as
    ``HighsMipSolverData::transformNewIntegerFeasibleSolution tmpSolver.run();``). On stdout
    they would corrupt the JSON a pipeline reads; on stderr they broke ``--quiet`` and told
    a person nothing: the library does not print, and a failed solve says so by its status.
    """
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (embedded use): nothing to protect
        yield
        return
    try:
        sink = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        sink = 2  # no /dev/null to write to: stderr, as the lesser harm
    try:
        os.dup2(sink, 1)
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()  # what native code buffered goes with the rest
        os.dup2(saved, 1)
        os.close(saved)
        if sink != 2:
            os.close(sink)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered we can reach
        pass
