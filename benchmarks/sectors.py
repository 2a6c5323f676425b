"""What precompute finds on real plants: intersection areas, sectors, the largest sector, time.

For each case (the three MovingAI warehouse maps and openTCS ``Demo-01.xml`` of
``../shared/data``, each imported with the defaults of the checkout that runs it) this runs
``agvcoord import FORMAT SOURCE -o ROADMAP`` once, then ``agvcoord precompute ROADMAP -o CACHE -q``
``--repeat`` times, each a fresh process; a last process reads the roadmap and the cache with
that checkout's library and measures the sectors. Reported per case: segments, intersection
areas and sectors (precompute's JSON summary), the largest sector by segments (its segment
count and share of all segments) and the largest share of the plant's path length any one
sector holds, the median wall time of the whole precompute process [s] (Python start, imports,
reading the roadmap, the precomputation, writing the cache) and its largest peak RSS [MB]
(``wait4``'s ``ru_maxrss``).

``--against DIR`` runs the same cases through another checkout (``PYTHONPATH=DIR``, e.g.
``git worktree add DIR REV``), interleaved run by run, and prints both side by side. Every
process runs from a scratch folder: ``python -m`` puts the current folder first on the path,
so from a checkout's root both sides would run that checkout; their bytecode goes to the scratch
folder too (``PYTHONPYCACHEPREFIX``: the first process of a side compiles, so the checkouts
stay as they are). Options after ``--`` go to
``agvcoord import`` of this checkout (e.g. ``-- --aisle-width 1``). A case whose data is
missing is skipped with a note.

Usage::

    python benchmarks/sectors.py [--against DIR] [--repeat 3] [--cases 10-20,Demo] [--data DIR]
                                 [--json FILE] [-- IMPORT OPTIONS]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data"

#: (name, format, file under the data folder)
CASES = (
    ("warehouse-10-20-10-2-1", "movingai", "movingai/warehouse-10-20-10-2-1.map"),
    ("warehouse-20-40-10-2-1", "movingai", "movingai/warehouse-20-40-10-2-1.map"),
    ("warehouse-20-40-10-2-2", "movingai", "movingai/warehouse-20-40-10-2-2.map"),
    ("Demo-01", "opentcs", "opentcs/Demo-01.xml"),
)

# Runs in the checkout under test: the sectors of a roadmap and its cache, as one JSON line.
SECTORS = r"""
import json, sys
from pathlib import Path
from agvcoord.io.cache import cache_from_text
from agvcoord.io.files import read_roadmap

roadmap = read_roadmap(sys.argv[1])
pre = cache_from_text(Path(sys.argv[2]).read_text(encoding="utf-8"), roadmap, sys.argv[2])
total = sum(seg.length for seg in roadmap.segments.values())
sizes = [len(sec.segments) for sec in pre.sectors]
lengths = [sum(roadmap.segments[s].length for s in sec.segments) for sec in pre.sectors]
print(json.dumps({
    "segments": len(roadmap.segments),
    "areas": len(pre.areas),
    "sectors": len(pre.sectors),
    "largest_sector": max(sizes),
    "largest_share": max(sizes) / len(roadmap.segments),
    "largest_length_share": max(lengths) / total,
    "length": total,
}))
"""


def run(command: list[str], checkout: Path, cwd: Path) -> tuple[float, int, str]:
    """Run ``command`` with ``PYTHONPATH=checkout`` from ``cwd``: wall [s], peak RSS [KB], stdout."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    with tempfile.TemporaryFile(mode="w+") as err:
        started = time.perf_counter()
        proc = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=err, text=True, env=env, cwd=cwd
        )
        assert proc.stdout is not None
        out = proc.stdout.read()
        proc.stdout.close()
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - started
        if os.waitstatus_to_exitcode(status):
            err.seek(0)
            raise SystemExit(f"{' '.join(command)} in {checkout} failed:\n{err.read()}")
    return seconds, usage.ru_maxrss, out


class Side:
    """One checkout's runs of one case: its roadmap and cache live in ``folder``."""

    def __init__(self, checkout: Path, folder: Path) -> None:
        self.checkout, self.folder = checkout, folder
        self.seconds: list[float] = []
        self.rss_kb: list[int] = []
        self.sector_count = 0

    def import_layout(self, fmt: str, source: Path, options: list[str]) -> float:
        self.folder.mkdir(parents=True)
        command = [
            sys.executable,
            "-m",
            "agvcoord",
            "import",
            fmt,
            str(source),
            "-o",
            "roadmap.yaml",
            "-q",
        ]
        seconds, _, _ = run(command + options, self.checkout, self.folder)
        return seconds

    def precompute(self) -> None:
        command = [
            sys.executable,
            "-m",
            "agvcoord",
            "precompute",
            "roadmap.yaml",
            "-o",
            "cache.json",
            "-q",
        ]
        seconds, rss, out = run(command, self.checkout, self.folder)
        self.seconds.append(seconds)
        self.rss_kb.append(rss)
        summary = json.loads(out.strip().splitlines()[-1])
        # A count, or (since issue 16) the list of sectors beside a count.
        sectors = summary.get("sector_count", summary["sectors"])
        self.sector_count = sectors if isinstance(sectors, int) else len(sectors)

    def row(self, imported: float) -> dict[str, Any]:
        command = [sys.executable, "-c", SECTORS, "roadmap.yaml", "cache.json"]
        found = json.loads(run(command, self.checkout, self.folder)[2].strip().splitlines()[-1])
        if found["sectors"] != self.sector_count:
            raise SystemExit(
                f"{self.folder}: the cache has {found['sectors']} sectors, precompute said "
                f"{self.sector_count}"
            )
        return {
            **found,
            "import_seconds": imported,
            "precompute_seconds": statistics.median(self.seconds),
            "peak_rss_mb": max(self.rss_kb) / 1024,
            "runs": len(self.seconds),
        }


COLUMNS = (
    ("segments", "segments", "{}"),
    ("areas", "areas", "{}"),
    ("sectors", "sectors", "{}"),
    ("largest sector", "largest_sector", "{}"),
    ("its share", "largest_share", "{:.1%}"),
    ("max length share", "largest_length_share", "{:.1%}"),
    ("precompute s", "precompute_seconds", "{:.2f}"),
    ("peak MB", "peak_rss_mb", "{:.0f}"),
)


def table(rows: list[dict[str, Any]], sides: list[str]) -> str:
    head = ["case", "checkout", *(title for title, _, _ in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * len(COLUMNS)]
    for row in rows:
        if "skipped" in row:
            lines.append(f"| {row['case']} | skipped: {row['skipped']} |" + " |" * len(COLUMNS))
            continue
        for side in sides:
            values = [form.format(row[side][key]) for _, key, form in COLUMNS]
            lines.append(f"| {row['case']} | {side} | " + " | ".join(values) + " |")
    return "\n".join(lines)


def main() -> None:
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1 :] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", type=Path, help="another checkout, run beside this one")
    parser.add_argument("--repeat", type=int, default=3, help="precompute runs per case, median")
    parser.add_argument(
        "--cases", help="only the cases whose name holds one of these, comma-separated"
    )
    parser.add_argument("--data", type=Path, default=DATA, help="the shared data folder")
    parser.add_argument("--json", type=Path, help="also write the rows to this file")
    args = parser.parse_args(argv)
    checkouts = {"this": ROOT}
    if args.against:
        checkouts["other"] = args.against.resolve()
    cases = [c for c in CASES if not args.cases or any(w in c[0] for w in args.cases.split(","))]
    print(
        f"python {sys.version.split()[0]}, {os.cpu_count()} cores, {time.strftime('%Y-%m-%d')}; "
        + ", ".join(f"{name} = {path}" for name, path in checkouts.items())
        + f"; precompute: median of {args.repeat} processes, peak RSS the largest"
        + (f"; import options of this: {' '.join(extra)}" if extra else ""),
        file=sys.stderr,
    )
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
        for name, fmt, relative in cases:
            source = args.data / relative
            if not source.is_file():
                rows.append({"case": name, "skipped": f"{source} is absent"})
                continue
            sides = {side: Side(path, Path(tmp) / name / side) for side, path in checkouts.items()}
            imported = {
                side: s.import_layout(fmt, source, extra if side == "this" else [])
                for side, s in sides.items()
            }
            for _ in range(args.repeat):  # interleaved: a load change hits both sides alike
                for s in sides.values():
                    s.precompute()
            rows.append(
                {"case": name, **{side: s.row(imported[side]) for side, s in sides.items()}}
            )
            print(f"{name}: done", file=sys.stderr)
    print(table(rows, list(checkouts)))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
