"""The cache file of ``precompute``: versioned, checksummed, tied to one roadmap and ``delta``."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import CacheError
from agvcoord.precompute import Precomputed
from agvcoord.roadmap import Roadmap, Sector

CACHE_FORMAT = "agvcoord-cache"
#: 2 added ``sectors_hash``, the hash of a separate sectors file (``precompute --sectors``).
CACHE_VERSION = 2


def default_cache_path(roadmap_path: str | Path) -> Path:
    """``warehouse.yaml`` -> ``warehouse.agvcache.json`` beside it."""
    p = Path(roadmap_path)
    return p.with_name(p.stem + ".agvcache.json")


def _checksum(payload: dict[str, Any]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def cache_to_dict(pre: Precomputed, roadmap_name: str | None = None) -> dict[str, Any]:
    payload: dict[str, Any] = {
        "roadmap_hash": pre.roadmap_hash,
        "sectors_hash": pre.sectors_hash,
        "delta": pre.delta,
        "segments": pre.segment_ids,
        "collision_pairs": pre.pairs.tolist(),
        "intersection_areas": pre.areas,
        "sectors": [{"id": s.id, "segments": list(s.segments)} for s in pre.sectors],
        "sectors_source": pre.sectors_source,
    }
    return {
        "format": CACHE_FORMAT,
        "version": CACHE_VERSION,
        "roadmap": roadmap_name,
        "checksum": _checksum(payload),
        "summary": pre.summary(),
        **payload,
    }


def cache_to_text(pre: Precomputed, roadmap_name: str | None = None) -> str:
    return json.dumps(cache_to_dict(pre, roadmap_name), separators=(",", ":")) + "\n"


def _again(source: str, what: str) -> CacheError:
    return CacheError(f"{source}: {what}; run `agvcoord precompute` again to rebuild it")


def cache_from_text(text: str, roadmap: Roadmap, source: str = "<cache>") -> Precomputed:
    """Parse a cache and check it belongs to ``roadmap``; raise :class:`CacheError` if not."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise _again(source, f"damaged cache (not valid JSON: {exc})") from exc
    if not isinstance(data, dict) or data.get("format") != CACHE_FORMAT:
        raise CacheError(
            f"{source}: not an agvcoord cache file; give a file written by "
            "`agvcoord precompute`, or run it to write one"
        )
    if data.get("version") != CACHE_VERSION:
        raise _again(
            source,
            f"cache format version {data.get('version')!r}, this agvcoord "
            f"reads version {CACHE_VERSION}",
        )
    keys = (
        "roadmap_hash",
        "sectors_hash",
        "delta",
        "segments",
        "collision_pairs",
        "intersection_areas",
        "sectors",
        "sectors_source",
    )
    try:
        payload = {k: data[k] for k in keys}
    except KeyError as exc:
        raise _again(source, f"damaged cache (missing {exc.args[0]!r})") from exc
    if data.get("checksum") != _checksum(payload):
        raise _again(source, "damaged cache (checksum mismatch)")
    # delta first: a changed diameter also changes the hash, and naming it says more.
    if payload["delta"] != roadmap.delta:
        raise _again(
            source,
            f"stale cache: computed for delta {payload['delta']}, the roadmap says {roadmap.delta}",
        )
    if payload["roadmap_hash"] != roadmap.content_hash:
        raise _again(
            source, f"stale cache: it was computed for another version of {roadmap.source}"
        )
    # A roadmap read without a sectors file (as `solve` reads it) takes the cache's sectors.
    if roadmap.sectors_hash is not None and payload["sectors_hash"] != roadmap.sectors_hash:
        raise _again(
            source,
            f"stale cache: it was computed with other sectors than {roadmap.sectors_source}",
        )
    ids = list(roadmap.segments)
    if payload["segments"] != ids:
        raise _again(source, "damaged cache (its segment list differs from the roadmap's)")
    # The checksum catches accidents; these catch a hand-edited file with a fresh checksum,
    # which would otherwise fail far from here with an IndexError.
    try:
        pairs = np.asarray(payload["collision_pairs"], dtype=np.int64).reshape(-1, 2)
        areas = [[int(m) for m in group] for group in payload["intersection_areas"]]
        sectors = [Sector(str(s["id"]), tuple(s["segments"])) for s in payload["sectors"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise _again(source, f"damaged cache ({exc})") from exc
    indices = [*pairs.ravel().tolist(), *(m for group in areas for m in group)]
    if any(not 0 <= m < len(ids) for m in indices):
        raise _again(source, "damaged cache (segment index out of range)")
    known = set(ids)
    unknown = [sid for sec in sectors for sid in sec.segments if sid not in known]
    if unknown:
        raise _again(source, f"damaged cache (sectors name unknown segment {unknown[0]!r})")
    return Precomputed(
        roadmap_hash=payload["roadmap_hash"],
        sectors_hash=payload["sectors_hash"],
        delta=float(payload["delta"]),
        segment_ids=ids,
        pairs=pairs,
        areas=areas,
        sectors=sectors,
        sectors_source=str(payload["sectors_source"]),
    )
