"""Precompute at scale: MovingAI warehouse maps through the whole pipeline, and the all-pairs
collision test that the spatial index replaces.

Usage:
    python benchmarks/precompute.py MAP [MAP ...] [--work DIR] [--sizes 1000,2000,4000]
                                    [--sample 2000000] [--loop 600] [--seed 1]

e.g. ``python benchmarks/precompute.py /work/shared/data/movingai/*.map``.

Part 1, the pipeline. Every map is imported with agvcoord's MovingAI importer (default
options: 1 m cells, delta 0.8 m) and written as a YAML roadmap into ``--work`` (default: a
temporary directory) as ``agvcoord import movingai`` writes it (same options; libyaml's
emitter when present, which writes the same text, faster). Then, per map, in a fresh Python
process (so that its peak memory is the map's own): read and validate the roadmap, precompute
it (collision pairs with shapely's STRtree, then intersection areas and sectors), write the
cache, and read the cache back five times (the file read plus ``cache_from_text``, given the
roadmap; the median is printed). Peak RSS is that process's ``ru_maxrss``. Finally the whole
command ``agvcoord precompute ROADMAP -o CACHE -q`` runs as its own process: wall time and
peak RSS (from ``wait4``), imports and all.

Part 2, the baseline. On the smallest map (the first MAP after sorting by size), every pair of
the first N segments is tested with shapely's vectorised ``shapely.dwithin`` on arrays of
geometries (no spatial index: the honest strong baseline), in chunks of 2 million pairs; the
pairs found must be exactly the STRtree's pairs among those segments. A uniform random sample
of ``--sample`` pairs of distinct segments of that map gives the per-pair cost on pairs as
they come in the all-pairs test (mostly far apart; best of three runs), and a plain Python
double loop over the first ``--loop`` segments (``a.dwithin(b, delta)`` per pair) the cost
without vectorising. The all-pairs time of the largest map is extrapolated as
n(n-1)/2 x the sampled per-pair cost and divided by the measured STRtree step, by the whole
precompute and by the whole command of that map.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def write_roadmap(map_path: Path, target: Path) -> float:
    """Import a MovingAI map as ``agvcoord import movingai`` does; the seconds it took."""
    import yaml

    from agvcoord import __version__
    from agvcoord.io.importers.movingai import import_movingai

    start = time.perf_counter()
    result = import_movingai(map_path)
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    header = f"# Imported by agvcoord {__version__} from {map_path} (movingai).\n"
    text = header + yaml.dump(
        result.roadmap, Dumper=dumper, sort_keys=False, default_flow_style=None, width=100
    )
    target.write_text(text, encoding="utf-8")
    return time.perf_counter() - start


def child(roadmap_path: str, cache_path: str) -> None:
    """Time the steps for one roadmap in this (fresh) process; print them as JSON."""
    from agvcoord.geometry.precompute import precompute
    from agvcoord.io.cache import cache_from_text
    from agvcoord.io.files import read_roadmap, write_cache

    start = time.perf_counter()
    roadmap = read_roadmap(roadmap_path)
    read = time.perf_counter() - start
    pre = precompute(roadmap)
    start = time.perf_counter()
    write_cache(pre, cache_path, roadmap_path)
    write = time.perf_counter() - start
    loads = []
    for _ in range(5):
        start = time.perf_counter()
        back = cache_from_text(Path(cache_path).read_text(encoding="utf-8"), roadmap, cache_path)
        loads.append(time.perf_counter() - start)
    assert np.array_equal(back.pairs, pre.pairs) and back.areas == pre.areas
    print(
        json.dumps(
            {
                "segments": len(roadmap.segments),
                "pairs": len(pre.pairs),
                "areas": len(pre.areas),
                "sectors": len(pre.sectors),
                "read": read,
                "collision_pairs": pre.timings["collision_pairs"],
                "areas_sectors": pre.timings["intersection_areas"] + pre.timings["sectors"],
                "precompute": pre.seconds,
                "write": write,
                "load": statistics.median(loads),
                "cache_bytes": Path(cache_path).stat().st_size,
                "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
            }
        )
    )


def measured(command: list[str]) -> tuple[float, int, str]:
    """Run a command; its wall time [s], peak RSS [KB] (``wait4``) and stdout."""
    with tempfile.TemporaryFile(mode="w+") as err:
        start = time.perf_counter()
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=err, text=True)
        assert proc.stdout is not None
        out = proc.stdout.read()
        proc.stdout.close()
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode:
            err.seek(0)
            raise SystemExit(f"{' '.join(command)} failed:\n{err.read()}")
    return seconds, usage.ru_maxrss, out


def all_pairs_seconds(geoms: np.ndarray, count: int, delta: float) -> tuple[float, np.ndarray]:
    """Test all pairs of the first ``count`` geometries with shapely.dwithin, in chunks."""
    import shapely

    found: list[np.ndarray] = []
    start = time.perf_counter()
    rows, chunk = np.arange(count), 2_000_000
    i = 0
    while i < count - 1:
        # Rows i..k-1 hold about `chunk` pairs (row r has count-1-r of them).
        sizes = count - 1 - rows[i:]
        k = i + max(1, int(np.searchsorted(np.cumsum(sizes), chunk)))
        k = min(k, count - 1)
        left = np.repeat(rows[i:k], count - 1 - rows[i:k])
        right = np.concatenate([np.arange(r + 1, count) for r in range(i, k)])
        hit = shapely.dwithin(geoms[left], geoms[right], delta)
        found.append(np.stack([left[hit], right[hit]], axis=1))
        i = k
    seconds = time.perf_counter() - start
    pairs = np.concatenate(found) if found else np.empty((0, 2), dtype=np.intp)
    return seconds, pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def baseline(roadmap_path: Path, args: argparse.Namespace) -> dict[str, Any]:
    import shapely

    from agvcoord.geometry.collision import collision_pairs, segment_geometries
    from agvcoord.io.files import read_roadmap

    roadmap = read_roadmap(roadmap_path)
    geoms = segment_geometries(roadmap)
    n, delta = len(geoms), roadmap.delta
    tree_pairs = collision_pairs(roadmap)
    blocks = []
    for count in args.sizes:
        count = min(count, n)
        seconds, pairs = all_pairs_seconds(geoms, count, delta)
        inside = tree_pairs[(tree_pairs < count).all(axis=1)]
        total = count * (count - 1) // 2
        blocks.append(
            {
                "segments": count,
                "pairs_tested": total,
                "seconds": seconds,
                "ns_per_pair": 1e9 * seconds / total,
                "colliding": len(pairs),
                "same_as_strtree": bool(np.array_equal(pairs, inside)),
            }
        )
    rng = np.random.default_rng(args.seed)
    left = rng.integers(0, n, args.sample)
    right = rng.integers(0, n - 1, args.sample)
    right += right >= left  # distinct segments, uniformly
    a, b = geoms[left], geoms[right]
    runs = []
    for _ in range(3):
        start = time.perf_counter()
        shapely.dwithin(a, b, delta)
        runs.append(time.perf_counter() - start)
    sampled = min(runs) / args.sample
    count = min(args.loop, n)
    start = time.perf_counter()
    hits = 0
    for i in range(count):
        gi = geoms[i]
        for j in range(i + 1, count):
            hits += bool(gi.dwithin(geoms[j], delta))
    loop_seconds = time.perf_counter() - start
    return {
        "segments": n,
        "blocks": blocks,
        "sample": args.sample,
        "ns_per_pair": 1e9 * sampled,
        "loop": {
            "segments": count,
            "seconds": loop_seconds,
            "ns_per_pair": 1e9 * loop_seconds / (count * (count - 1) // 2),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("maps", nargs="*", type=Path, help="MovingAI .map files")
    parser.add_argument("--work", type=Path, help="where the roadmaps and caches go")
    parser.add_argument("--sizes", default="1000,2000,4000", help="first-N blocks, all pairs")
    parser.add_argument("--sample", type=int, default=2_000_000, help="random pairs timed")
    parser.add_argument("--loop", type=int, default=600, help="segments of the Python loop")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--child", nargs=2, metavar=("ROADMAP", "CACHE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child)
        return
    if not args.maps:
        parser.error("give at least one MovingAI .map file")
    args.sizes = [int(s) for s in args.sizes.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        run(args, work)


def run(args: argparse.Namespace, work: Path) -> None:
    import shapely

    print(
        f"python {sys.version.split()[0]}, numpy {np.__version__}, shapely {shapely.__version__}, "
        f"{os.cpu_count()} cores, {time.strftime('%Y-%m-%d')}"
    )
    print("\n1. the pipeline, per map in a fresh process; times in s, memory in MB\n")
    rows = []
    for map_path in args.maps:
        roadmap = work / f"{map_path.stem}.yaml"
        imported = write_roadmap(map_path, roadmap)
        cache = work / f"{map_path.stem}.agvcache.json"
        _, _, out = measured(
            [sys.executable, __file__, "--child", str(roadmap), str(cache)],
        )
        steps = json.loads(out)
        whole, whole_rss, _ = measured(
            [sys.executable, "-m", "agvcoord", "precompute", str(roadmap), "-o", str(cache), "-q"]
        )
        rows.append(
            {
                "map": map_path.stem,
                "import": imported,
                "roadmap_mb": roadmap.stat().st_size / 1e6,
                **steps,
                "command": whole,
                "command_rss_kb": whole_rss,
            }
        )
    rows.sort(key=lambda r: r["segments"])
    head = (
        f"{'map':<24} {'segments':>8} {'pairs':>8} {'areas':>5} {'read':>6} {'pairs':>6} "
        f"{'areas+':>7} {'write':>6} {'load':>6} {'RSS':>5} | {'command':>7} {'RSS':>5}"
    )
    print(head)
    print(f"{'':<24} {'':>8} {'':>8} {'':>5} {'':>6} {'(tree)':>6} {'sectors':>7}")
    for r in rows:
        print(
            f"{r['map']:<24} {r['segments']:>8} {r['pairs']:>8} {r['areas']:>5} "
            f"{r['read']:>6.2f} {r['collision_pairs']:>6.2f} {r['areas_sectors']:>7.2f} "
            f"{r['write']:>6.2f} {r['load']:>6.3f} {r['rss_kb'] / 1024:>5.0f} | "
            f"{r['command']:>7.2f} {r['command_rss_kb'] / 1024:>5.0f}"
        )
    big = rows[-1]
    print(
        f"\nlargest map {big['map']}: roadmap {big['roadmap_mb']:.1f} MB read in "
        f"{big['read']:.2f} s; precompute {big['precompute']:.2f} s; cache "
        f"{big['cache_bytes'] / 1e6:.1f} MB, loaded in {big['load']:.3f} s "
        f"({100 * big['load'] / big['precompute']:.1f} % of the precompute, "
        f"{100 * big['load'] / big['read']:.1f} % of reading the roadmap); whole command "
        f"{big['command']:.2f} s, peak {big['command_rss_kb'] / 1024:.0f} MB"
    )

    small = rows[0]
    print(
        f"\n2. all pairs with shapely.dwithin, no spatial index, on {small['map']} "
        f"({small['segments']} segments)\n"
    )
    base = baseline(work / f"{small['map']}.yaml", args)
    print(
        f"{'first N':>8} {'pairs tested':>13} {'time [s]':>9} {'ns/pair':>8} {'colliding':>10}  same as STRtree"
    )
    for b in base["blocks"]:
        print(
            f"{b['segments']:>8} {b['pairs_tested']:>13} {b['seconds']:>9.3f} "
            f"{b['ns_per_pair']:>8.1f} {b['colliding']:>10}  {'yes' if b['same_as_strtree'] else 'NO'}"
        )
    loop = base["loop"]
    print(
        f"random sample of {base['sample']} pairs of the whole map: {base['ns_per_pair']:.1f} ns "
        f"per pair (best of 3)\nplain Python double loop, first {loop['segments']} segments: "
        f"{loop['seconds']:.2f} s, {loop['ns_per_pair']:.0f} ns per pair"
    )
    n = big["segments"]
    pairs = n * (n - 1) // 2
    seconds = pairs * base["ns_per_pair"] * 1e-9
    print(
        f"\nextrapolated to {big['map']}: {n} segments, {pairs:.3e} pairs x "
        f"{base['ns_per_pair']:.1f} ns = {seconds:.0f} s of all-pairs tests\n"
        f"  / STRtree step {big['collision_pairs']:.2f} s = {seconds / big['collision_pairs']:.0f}x\n"
        f"  / whole precompute (pairs, areas, sectors) {big['precompute']:.2f} s = "
        f"{seconds / big['precompute']:.0f}x\n"
        f"  / whole command (imports, read, precompute, write) {big['command']:.2f} s = "
        f"{seconds / big['command']:.0f}x\n"
        f"  (the plain Python loop: {pairs * loop['ns_per_pair'] * 1e-9:.0f} s)"
    )


if __name__ == "__main__":
    main()
