"""The cache file of ``precompute``: versioned, checksummed, tied to one roadmap and ``delta``.

One JSON file (``ROADMAP.agvcache.json``). The readable part comes first: ``format``,
``version``, ``roadmap``, ``summary``, ``delta``, the hashes, ``sectors_source``,
``checksum``, the segment ids. The large parts are stored columnar, as little-endian integer
arrays in base64 (``{"dtype": "<i4", "shape": [n, 2], "base64": "..."}``):

``collision_pairs``
    an ``(n, 2)`` array of segment indices, ``i < j`` in each row;
``intersection_areas``
    ``{"offsets": ..., "members": ...}``: area ``k`` is ``members[offsets[k]:offsets[k + 1]]``;
``sectors``
    ``{"ids": [...], "offsets": ..., "members": ...}`` in the same way, the ids readable.

Indices point into ``segments``. The checksum is the SHA-256 of a header followed by every
array: the header is the canonical JSON (sorted keys, no spaces) of ``roadmap_hash``,
``sectors_hash``, ``delta``, ``segments``, ``sectors_source``, ``sector_ids`` (the sectors'
ids) and, for each array under its path (``collision_pairs``, ``intersection_areas/offsets``,
``intersection_areas/members``, ``sectors/offsets``, ``sectors/members``), ``[dtype,
shape]``; each array, in that order, adds ``"\n{dtype}{shape}\n"`` and its raw bytes. So
neither writing nor reading re-encodes the arrays as text. Version 3 reads a 134,824-segment cache in
a small fraction of a second.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from agvcoord.errors import CacheError
from agvcoord.geometry.precompute import Precomputed
from agvcoord.model.roadmap import Roadmap, Sector

CACHE_FORMAT = "agvcoord-cache"
#: 2 added ``sectors_hash``, the hash of a separate sectors file (``precompute --sectors``);
#: 3 stores pairs, areas and sectors as base64 integer arrays and checksums their bytes.
CACHE_VERSION = 3

#: The array types a cache may hold: little-endian 32- or 64-bit integers.
_DTYPES = ("<i4", "<i8")

#: Fields the checksum covers as JSON, and the arrays it covers as bytes (in this order).
_FIELDS = ("roadmap_hash", "sectors_hash", "delta", "segments", "sectors_source")
_ARRAYS = (
    ("collision_pairs",),
    ("intersection_areas", "offsets"),
    ("intersection_areas", "members"),
    ("sectors", "offsets"),
    ("sectors", "members"),
)


def default_cache_path(roadmap_path: str | Path) -> Path:
    """``warehouse.yaml`` -> ``warehouse.agvcache.json`` beside it."""
    p = Path(roadmap_path)
    return p.with_name(p.stem + ".agvcache.json")


def _as_stored(values: np.ndarray) -> np.ndarray:
    """``values`` as the array a cache stores: 32-bit integers unless they need 64 bits."""
    wide = values.size > 0 and (values.min() < -(2**31) or values.max() >= 2**31)
    return np.ascontiguousarray(values, dtype="<i8" if wide else "<i4")


def _encode(array: np.ndarray) -> dict[str, Any]:
    return {
        "dtype": array.dtype.str,
        "shape": list(array.shape),
        "base64": base64.b64encode(array.tobytes()).decode("ascii"),
    }


def _offsets(groups: list[list[int]] | list[tuple[int, ...]]) -> np.ndarray:
    return np.cumsum([0, *(len(g) for g in groups)], dtype=np.int64)


def _flat(groups: list[list[int]] | list[tuple[int, ...]]) -> np.ndarray:
    return np.fromiter((m for g in groups for m in g), dtype=np.int64)


def _checksum(header: dict[str, Any], arrays: list[np.ndarray]) -> str:
    digest = hashlib.sha256()
    digest.update(json.dumps(header, sort_keys=True, separators=(",", ":")).encode())
    for array in arrays:
        digest.update(f"\n{array.dtype.str}{list(array.shape)}\n".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def _header(data: dict[str, Any]) -> dict[str, Any]:
    """What the checksum covers as JSON: the fields, the sector ids, the arrays' types."""
    header = {key: data[key] for key in _FIELDS}
    header["sector_ids"] = data["sectors"]["ids"]
    for path in _ARRAYS:
        spec = _lookup(data, path)
        header["/".join(path)] = [spec["dtype"], spec["shape"]]
    return header


def _lookup(data: dict[str, Any], path: tuple[str, ...]) -> Any:
    for key in path:
        data = data[key]
    return data


def cache_to_dict(pre: Precomputed, roadmap_name: str | None = None) -> dict[str, Any]:
    """The cache as a JSON-ready dict (see the module docstring for the layout)."""
    index = {sid: i for i, sid in enumerate(pre.segment_ids)}
    members: list[tuple[int, ...]] = []
    for sec in pre.sectors:
        unknown = [sid for sid in sec.segments if sid not in index]
        if unknown:
            raise ValueError(f"sector {sec.id!r} names segment {unknown[0]!r}, not a segment id")
        members.append(tuple(index[sid] for sid in sec.segments))
    arrays = [
        _as_stored(np.asarray(pre.pairs).reshape(-1, 2)),
        _as_stored(_offsets(pre.areas)),
        _as_stored(_flat(pre.areas)),
        _as_stored(_offsets(members)),
        _as_stored(_flat(members)),
    ]
    pairs, area_offsets, area_members, sector_offsets, sector_members = map(_encode, arrays)
    data: dict[str, Any] = {
        "format": CACHE_FORMAT,
        "version": CACHE_VERSION,
        "roadmap": roadmap_name,
        "summary": pre.summary(),
        "delta": pre.delta,
        "roadmap_hash": pre.roadmap_hash,
        "sectors_hash": pre.sectors_hash,
        "sectors_source": pre.sectors_source,
        "checksum": "",
        "segments": list(pre.segment_ids),
        "sectors": {
            "ids": [sec.id for sec in pre.sectors],
            "offsets": sector_offsets,
            "members": sector_members,
        },
        "intersection_areas": {"offsets": area_offsets, "members": area_members},
        "collision_pairs": pairs,
    }
    data["checksum"] = _checksum(_header(data), arrays)
    return data


def cache_to_text(pre: Precomputed, roadmap_name: str | None = None) -> str:
    return json.dumps(cache_to_dict(pre, roadmap_name), separators=(",", ":")) + "\n"


def _decode(spec: Any) -> np.ndarray:
    """An array from ``{"dtype", "shape", "base64"}``; ValueError or TypeError if malformed."""
    if not isinstance(spec, dict) or set(spec) != {"dtype", "shape", "base64"}:
        raise ValueError("expected an array with exactly dtype, shape and base64")
    dtype, shape, text = spec["dtype"], spec["shape"], spec["base64"]
    if dtype not in _DTYPES:
        raise ValueError(f"dtype {dtype!r}, expected one of {', '.join(_DTYPES)}")
    if (
        not isinstance(shape, list)
        or not shape
        or not all(isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in shape)
    ):
        raise ValueError(f"shape {shape!r} is no list of sizes")
    if not isinstance(text, str):
        raise TypeError("base64 is no string")
    try:
        raw = base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise ValueError(f"bad base64 ({exc})") from exc
    itemsize = np.dtype(dtype).itemsize
    if len(raw) != itemsize * int(np.prod(shape)):
        raise ValueError(f"{len(raw)} bytes do not hold shape {shape} of {dtype}")
    return np.frombuffer(raw, dtype=dtype).reshape(shape)


def _again(source: str, what: str) -> CacheError:
    return CacheError(f"{source}: {what}; run `agvcoord precompute` again to rebuild it")


def _groups(
    source: str, name: str, offsets: np.ndarray, members: np.ndarray, count: int | None
) -> list[np.ndarray]:
    """Split ``members`` at ``offsets``, checking that the offsets fit."""
    if offsets.ndim != 1 or members.ndim != 1 or (count is not None and len(offsets) != count + 1):
        raise _again(source, f"damaged cache ({name}: offsets and members do not fit)")
    if (
        len(offsets) == 0
        or offsets[0] != 0
        or offsets[-1] != len(members)
        or np.any(np.diff(offsets) < 0)
    ):
        raise _again(source, f"damaged cache ({name}: offsets and members do not fit)")
    return [members[a:b] for a, b in itertools.pairwise(offsets.tolist())]


def cache_from_text(text: str, roadmap: Roadmap, source: str = "<cache>") -> Precomputed:
    """Parse a cache and check it belongs to ``roadmap``; raise :class:`CacheError` if not."""
    return cache_from_data(parse_cache(text, source), roadmap, source)


def parse_cache(text: str, source: str = "<cache>") -> dict[str, Any]:
    """The JSON of a cache file of this format version; raise :class:`CacheError` if not.

    Its ``roadmap`` says which roadmap file it was computed for; :func:`cache_from_data`
    checks the rest against the roadmap itself.
    """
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
    return data


def cache_from_data(data: dict[str, Any], roadmap: Roadmap, source: str = "<cache>") -> Precomputed:
    """:func:`cache_from_text` for a cache already parsed by :func:`parse_cache`."""
    for key in (*_FIELDS, "checksum", "sectors", "intersection_areas", "collision_pairs"):
        if key not in data:
            raise _again(source, f"damaged cache (missing {key!r})")
    arrays: list[np.ndarray] = []
    for path in _ARRAYS:
        name = ".".join(path)
        try:
            arrays.append(_decode(_lookup(data, path)))
        except (KeyError, TypeError, ValueError) as exc:
            what = f"missing {exc.args[0]!r}" if isinstance(exc, KeyError) else str(exc)
            raise _again(source, f"damaged cache ({name}: {what})") from exc
    try:
        header = _header(data)
    except (KeyError, TypeError) as exc:
        what = f"missing {exc.args[0]!r}" if isinstance(exc, KeyError) else str(exc)
        raise _again(source, f"damaged cache ({what})") from exc
    if data["checksum"] != _checksum(header, arrays):
        raise _again(source, "damaged cache (checksum mismatch)")
    # delta first: a changed diameter also changes the hash, and naming it says more.
    if data["delta"] != roadmap.delta:
        raise _again(
            source,
            f"stale cache: computed for delta {data['delta']}, the roadmap says {roadmap.delta}",
        )
    if data["roadmap_hash"] != roadmap.content_hash:
        raise _again(
            source, f"stale cache: it was computed for another version of {roadmap.source}"
        )
    # A roadmap read without a sectors file (as `solve` reads it) takes the cache's sectors.
    if roadmap.sectors_hash is not None and data["sectors_hash"] != roadmap.sectors_hash:
        raise _again(
            source,
            f"stale cache: it was computed with other sectors than {roadmap.sectors_source}",
        )
    ids = list(roadmap.segments)
    if data["segments"] != ids:
        raise _again(source, "damaged cache (its segment list differs from the roadmap's)")
    # The checksum catches accidents; these catch a hand-edited file with a fresh checksum,
    # which would otherwise fail far from here with an IndexError.
    pairs, area_offsets, area_members, sector_offsets, sector_members = arrays
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise _again(source, f"damaged cache (collision_pairs has shape {list(pairs.shape)})")
    sector_ids = data["sectors"]["ids"]
    if not isinstance(sector_ids, list) or not all(isinstance(s, str) for s in sector_ids):
        raise _again(source, "damaged cache (sectors.ids is no list of strings)")
    areas = _groups(source, "intersection_areas", area_offsets, area_members, None)
    sectors = _groups(source, "sectors", sector_offsets, sector_members, len(sector_ids))
    for array in (pairs, area_members, sector_members):
        if array.size and (array.min() < 0 or array.max() >= len(ids)):
            raise _again(source, "damaged cache (segment index out of range)")
    return Precomputed(
        roadmap_hash=data["roadmap_hash"],
        sectors_hash=data["sectors_hash"],
        delta=float(data["delta"]),
        segment_ids=ids,
        pairs=pairs.astype(np.int64),
        areas=[group.tolist() for group in areas],
        sectors=[
            Sector(sid, tuple(ids[m] for m in group.tolist()))
            for sid, group in zip(sector_ids, sectors, strict=True)
        ],
        sectors_source=str(data["sectors_source"]),
    )
