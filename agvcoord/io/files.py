"""Loading the files of a job: roadmap, sectors, snapshot, result, cache.

These wrappers join :mod:`agvcoord.io.disk` (reading) with the pure builders, so that a
library user can go from paths to objects in one call, as the command line does.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from agvcoord.errors import CacheError, ResultError, SnapshotError
from agvcoord.geometry.precompute import Precomputed, precompute
from agvcoord.io.cache import cache_from_text, cache_to_text, default_cache_path
from agvcoord.io.disk import read_document, write_atomic
from agvcoord.model.document import validate
from agvcoord.model.result import Result
from agvcoord.model.roadmap import Roadmap, load_roadmap
from agvcoord.model.snapshot import Snapshot, build_snapshot, parse_snapshot


def read_roadmap(path: str | Path, sectors: str | Path | None = None) -> Roadmap:
    """Read and validate a roadmap file (and optionally a separate sectors file)."""
    doc = read_document(path)
    sectors_doc = read_document(sectors) if sectors is not None else None
    return load_roadmap(doc, sectors_doc)


@dataclass
class CacheLookup:
    """What :func:`load_or_compute` did: ``note`` says it for a person, or is empty."""

    pre: Precomputed
    path: Path | None
    note: str


def load_or_compute(
    roadmap: Roadmap, roadmap_path: str | Path | None, cache: str | Path | None = None
) -> CacheLookup:
    """The roadmap's precomputation from its cache, or computed on the fly when none is usable.

    With ``cache`` given, that file must exist and match; otherwise the default cache beside
    the roadmap is tried and, when missing, stale or damaged, everything is computed again.
    """
    if cache is not None:
        path = Path(cache)
        text = read_cache_text(path, roadmap_path)
        return CacheLookup(cache_from_text(text, roadmap, str(path)), path, "")
    if roadmap_path is not None:
        path = default_cache_path(roadmap_path)
        if path.exists():
            try:
                pre = cache_from_text(path.read_text(encoding="utf-8"), roadmap, str(path))
                return CacheLookup(pre, path, "")
            except CacheError as exc:
                note = f"{exc}; computing collision sets and sectors on the fly"
                return CacheLookup(precompute(roadmap), None, note)
            except (OSError, UnicodeDecodeError) as exc:
                note = f"{path}: cannot read the cache ({exc}); computing collision sets and sectors on the fly"
                return CacheLookup(precompute(roadmap), None, note)
    return CacheLookup(
        precompute(roadmap),
        None,
        "no cache; computing collision sets and sectors on the fly "
        f"(`agvcoord precompute {roadmap_path or 'ROADMAP'}` saves this work)",
    )


def read_cache_text(path: Path, roadmap_path: str | Path | None = None) -> str:
    """The text of a cache file the user named; :class:`CacheError` when it cannot be read."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise CacheError(
            f"{path}: no such cache file; create it with "
            f"`agvcoord precompute {roadmap_path or 'ROADMAP'} -o {path}`"
        ) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise CacheError(f"{path}: cannot read the cache: {exc}") from exc


def write_cache(pre: Precomputed, path: str | Path, roadmap_name: str | None = None) -> None:
    write_atomic(path, cache_to_text(pre, roadmap_name))


def roadmap_path_of(snapshot_path: str | Path, roadmap_field: str) -> Path:
    """The snapshot's ``roadmap`` resolved relative to the snapshot file (cwd for stdin)."""
    base = Path(".") if str(snapshot_path) == "-" else Path(snapshot_path).parent
    return base / roadmap_field


@dataclass
class Job:
    """A snapshot with everything needed to solve or verify it."""

    snapshot: Snapshot
    pre: Precomputed
    roadmap_path: Path
    cache_note: str


def read_job(
    snapshot_path: str | Path, roadmap: str | Path | None = None, cache: str | Path | None = None
) -> Job:
    """Read a snapshot, its roadmap (``roadmap`` overrides the file's) and the precomputation."""
    doc = read_document(snapshot_path)
    spec = parse_snapshot(doc)
    roadmap_path = (
        Path(roadmap) if roadmap is not None else roadmap_path_of(snapshot_path, spec.roadmap)
    )
    if roadmap is None and not os.path.lexists(roadmap_path):
        # A path relative to the snapshot is easy to get wrong: point at the key that gave it.
        raise SnapshotError(
            [
                doc.problem(
                    ("roadmap",),
                    f"roadmap file {str(roadmap_path)!r} does not exist; `roadmap` is a path "
                    "relative to the directory of the snapshot file (the current one for stdin)",
                )
            ]
        )
    rm = read_roadmap(roadmap_path)
    lookup = load_or_compute(rm, roadmap_path, cache)
    snapshot = build_snapshot(spec, doc, rm, {s.id for s in lookup.pre.sectors})
    return Job(snapshot, lookup.pre, roadmap_path, lookup.note)


def read_result(path: str | Path) -> Result:
    return validate(Result, read_document(path), ResultError)
