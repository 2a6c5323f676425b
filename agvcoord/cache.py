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
CACHE_VERSION = 1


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


def cache_from_text(text: str, roadmap: Roadmap, source: str = "<cache>") -> Precomputed:
    """Parse a cache and check it belongs to ``roadmap``; raise :class:`CacheError` if not."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise CacheError(
            f"{source}: damaged cache (not valid JSON: {exc}); run `agvcoord precompute` again"
        ) from exc
    if not isinstance(data, dict) or data.get("format") != CACHE_FORMAT:
        raise CacheError(f"{source}: not an agvcoord cache file")
    if data.get("version") != CACHE_VERSION:
        raise CacheError(
            f"{source}: cache format version {data.get('version')!r}, this agvcoord "
            f"reads version {CACHE_VERSION}; run `agvcoord precompute` again"
        )
    keys = (
        "roadmap_hash",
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
        raise CacheError(f"{source}: damaged cache (missing {exc.args[0]!r})") from exc
    if data.get("checksum") != _checksum(payload):
        raise CacheError(
            f"{source}: damaged cache (checksum mismatch); run `agvcoord precompute` again"
        )
    if payload["roadmap_hash"] != roadmap.content_hash:
        raise CacheError(
            f"{source}: stale cache: it was computed for another version of "
            f"{roadmap.source}; run `agvcoord precompute` again"
        )
    if payload["delta"] != roadmap.delta:
        raise CacheError(
            f"{source}: stale cache: computed for delta {payload['delta']}, the roadmap "
            f"says {roadmap.delta}"
        )
    ids = list(roadmap.segments)
    if payload["segments"] != ids:
        raise CacheError(f"{source}: damaged cache (its segment list differs from the roadmap's)")
    pairs = np.asarray(payload["collision_pairs"], dtype=np.int64).reshape(-1, 2)
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= len(ids)):
        raise CacheError(f"{source}: damaged cache (segment index out of range)")
    try:
        sectors = [Sector(s["id"], tuple(s["segments"])) for s in payload["sectors"]]
        areas = [[int(m) for m in group] for group in payload["intersection_areas"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise CacheError(f"{source}: damaged cache ({exc})") from exc
    return Precomputed(
        roadmap_hash=payload["roadmap_hash"],
        delta=float(payload["delta"]),
        segment_ids=ids,
        pairs=pairs,
        areas=areas,
        sectors=sectors,
        sectors_source=str(payload["sectors_source"]),
    )
