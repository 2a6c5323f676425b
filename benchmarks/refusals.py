"""How fast hostile input is refused, and how fast absurd pictures are drawn.

The tests check *that* these inputs are refused cleanly (exit 1, one ``error:`` line each, no
traceback) and that absurd conflict windows are drawn within the schedule; this script
measures *how long* each takes, since shared machines make timed tests flaky:

- every file of ``tests/corpus/`` through ``agvcoord solve`` (or ``precompute`` for the
  ``*-roadmap`` files), in this process through typer's runner, as the tests run them;
- a sparse 100 MB snapshot file, which must be refused by its size without being read;
- ``plot schedule`` and ``plot coordination`` of a result whose conflict window is
  ``[0, 1e308]``, ``[5, -1e308]`` or ``[0, 1e30]`` (once half a minute: clipped now).

Each case runs ``--repeat`` times; the median and the worst are printed beside the target
(10 s for a corpus file and a picture, 5 s for the big file) and a verdict.

Usage::

    python benchmarks/refusals.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from typer.testing import CliRunner

from agvcoord.cli import app

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "tests" / "corpus"
SAMPLES = ROOT / "samples"
runner = CliRunner()


def timed(action: Callable[[], None], repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        action()
        times.append(time.perf_counter() - started)
    return statistics.median(times), max(times)


def invoke(args: list[str], exit_code: int) -> Callable[[], None]:
    """A run of ``agvcoord ARGS`` that must exit with ``exit_code`` (1: refused, 0: drawn)."""

    def action() -> None:
        result = runner.invoke(app, args)
        if result.exit_code != exit_code:
            raise SystemExit(
                f"agvcoord {' '.join(args)} exited {result.exit_code}, not {exit_code}: "
                f"{result.stderr}"
            )

    return action


def cases(folder: Path) -> list[tuple[str, Callable[[], None], float]]:
    found: list[tuple[str, Callable[[], None], float]] = []
    for path in sorted(CORPUS.iterdir()):
        if path.stem.endswith("-roadmap"):
            args = ["precompute", str(path), "-o", str(folder / f"{path.name}.cache.json")]
        else:
            args = ["solve", str(path), "-o", "/dev/null"]
        found.append((f"corpus {path.name}", invoke(args, 1), 10.0))
    big = folder / "big.json"
    with big.open("wb") as handle:
        handle.truncate(100 * 1024 * 1024)  # sparse: no 100 MB written to disk
    found.append(("a 100 MB snapshot", invoke(["solve", str(big)], 1), 5.0))

    snapshot = SAMPLES / "crossing-4way" / "simultaneous.json"
    solved = folder / "solved.json"
    done = runner.invoke(app, ["solve", str(snapshot), "-o", str(solved), "-q"])
    assert done.exit_code == 0, done.stderr
    data = json.loads(solved.read_text())
    for window in ([0.0, 1e308], [5.0, -1e308], [0.0, 1e30]):
        odd = json.loads(json.dumps(data))
        conflict = odd["conflicts"][0]
        conflict["windows"][conflict["first"]] = window
        path = folder / f"odd-{window[1]:g}.json"
        path.write_text(json.dumps(odd))
        for kind, extra in (("schedule", []), ("coordination", ["--pair", *conflict["vehicles"]])):
            args = ["plot", kind, str(snapshot), str(path), *extra, "-o", str(folder / "p.png")]
            found.append((f"plot {kind}, window {window}", invoke(args, 0), 10.0))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for name, action, target in cases(Path(tmp)):
            action()  # warm-up: imports, caches
            median, worst = timed(action, args.repeat)
            rows.append((name, median, worst, target))
    width = max(len(name) for name, *_ in rows)
    print(f"{'case':<{width}}  median [s]  worst [s]  target [s]  verdict")
    for name, median, worst, target in rows:
        verdict = "ok" if worst < target else "TOO SLOW"
        print(f"{name:<{width}}  {median:10.3f}  {worst:9.3f}  {target:10.1f}  {verdict}")


if __name__ == "__main__":
    main()
