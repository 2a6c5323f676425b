"""Start-up: whole processes of ``agvcoord --help`` and a small ``solve``, beside ``python -c pass``.

Each command runs ``--repeat`` times as a fresh process (output discarded) after one
unmeasured warm-up run (which fills the OS file cache); the median and the ratio to
``python -c pass`` are printed. The console script is the one installed beside this Python
(``bin/agvcoord``), not a shim in front of it (pyenv's shims add a shell and ~100 ms). The
last column lists the heavy modules each command imported (``python -X importtime``), to
show which imports were deferred.

The processes may write and use bytecode caches (``PYTHONDONTWRITEBYTECODE`` is removed from
their environment; the warm-up run writes them), as an installed package has: without them
every start compiles agvcoord's sources again.

``--against DIR`` also times ``python -m agvcoord --help`` and the small solve of another
checkout of agvcoord (say, a ``git worktree`` of an older commit), interleaved with this one,
so that both see the same machine.

Usage::

    python benchmarks/startup.py [--repeat 20] [--against DIR]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numpy", "scipy", "scipy.sparse", "scipy.optimize", "shapely", "pydantic", "matplotlib")


def console_script() -> list[str]:
    beside = Path(sys.executable).parent / "agvcoord"
    return [str(beside)] if beside.is_file() else [sys.executable, "-m", "agvcoord"]


def timed(command: list[str], repeat: int, cwd: Path, env: dict[str, str]) -> float:
    subprocess.run(command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        done = subprocess.run(
            command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        times.append(time.perf_counter() - started)
        if done.returncode not in (0, 3):
            raise SystemExit(f"{' '.join(command)} exited with {done.returncode}")
    return statistics.median(times)


def imported(python_args: list[str], cwd: Path, env: dict[str, str]) -> list[str]:
    """Which of the heavy modules ``python -X importtime ARGS`` imported."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", *python_args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
    )
    names = {line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines() if "|" in line}
    return [m for m in HEAVY if m in names]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument(
        "--against",
        type=Path,
        help="a checkout of another agvcoord version: time its `python -m agvcoord --help` "
        "and small solve too, interleaved with this version's, and print the ratios",
    )
    args = parser.parse_args()
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copytree(ROOT / "samples" / "crossing-4way", work / "crossing")
        script = console_script()
        subprocess.run(
            [*script, "precompute", "crossing/roadmap.yaml", "-q"],
            cwd=work,
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        solve = ["solve", "crossing/two-crossing.json", "-q"]
        cases = [
            ("python -c pass", [sys.executable, "-c", "pass"], ["-c", "pass"]),
            (
                "python -c 'import agvcoord'",
                [sys.executable, "-c", "import agvcoord"],
                ["-c", "import agvcoord"],
            ),
            ("agvcoord --help", [*script, "--help"], ["-m", "agvcoord", "--help"]),
            ("agvcoord --version", [*script, "--version"], ["-m", "agvcoord", "--version"]),
            (
                "agvcoord solve two-crossing.json",
                [*script, *solve],
                ["-m", "agvcoord", *solve],
            ),
        ]
        print(
            f"start-up, median of {args.repeat} processes, python {platform.python_version()}, "
            f"console script {script[0]}, bytecode caches"
        )
        print(f"{'command':<34} {'ms':>7} {'x pass':>7}   heavy imports")
        base = None
        for label, command, python_args in cases:
            seconds = timed(command, args.repeat, work, env)
            base = base or seconds
            heavy = ", ".join(imported(python_args, work, env)) or "-"
            print(f"{label:<34} {1000 * seconds:7.1f} {seconds / base:7.1f}   {heavy}")
        if args.against is not None:
            compare(args.against.resolve(), args.repeat, work, env)


def compare(other: Path, repeat: int, work: Path, env: dict[str, str]) -> None:
    """This version against another checkout, both as ``python -m agvcoord``, interleaved."""
    theirs = {**env, "PYTHONPATH": str(other)}
    python = [sys.executable, "-m", "agvcoord"]
    for version_env, cache in ((env, "ours.json"), (theirs, "theirs.json")):
        subprocess.run(
            [*python, "precompute", "crossing/roadmap.yaml", "-o", cache, "-q"],
            cwd=work,
            env=version_env,
            check=True,
            stdout=subprocess.DEVNULL,
        )
    solve = ["solve", "crossing/two-crossing.json", "-q", "--cache"]
    rows = [
        ("python -m agvcoord --help", ["--help"], ["--help"]),
        ("python -m agvcoord solve", [*solve, "ours.json"], [*solve, "theirs.json"]),
    ]
    print(f"\nagainst {other} (interleaved, median of {repeat} each)")
    print(f"{'command':<34} {'this ms':>8} {'that ms':>8} {'that/this':>9}")
    for label, ours, them in rows:
        mine: list[float] = []
        other_times: list[float] = []
        for _ in range(repeat):
            mine.append(timed([*python, *ours], 1, work, env))
            other_times.append(timed([*python, *them], 1, work, theirs))
        a, b = statistics.median(mine), statistics.median(other_times)
        print(f"{label:<34} {1000 * a:8.1f} {1000 * b:8.1f} {b / a:9.2f}")


if __name__ == "__main__":
    main()
