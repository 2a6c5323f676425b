"""The cache file layout (version 3): a readable header, columnar base64 arrays, a checksum of
their bytes, and every way a cache can be damaged reported as such."""

from __future__ import annotations

import base64
import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from agvcoord.errors import CacheError
from agvcoord.geometry.precompute import Precomputed, precompute
from agvcoord.io.cache import CACHE_VERSION, cache_from_text, cache_to_text
from agvcoord.io.files import read_roadmap
from agvcoord.model.roadmap import Roadmap, Sector

ROOT = Path(__file__).resolve().parent.parent
ROADMAPS = sorted((ROOT / "samples").glob("*/roadmap.yaml"))
CROSSING = ROOT / "samples" / "crossing-4way" / "roadmap.yaml"
FIX = "agvcoord precompute"


def array(values: Any, dtype: str = "<i4") -> dict[str, Any]:
    a = np.asarray(values, dtype=dtype)
    return {
        "dtype": dtype,
        "shape": list(a.shape),
        "base64": base64.b64encode(a.tobytes()).decode(),
    }


def values(spec: dict[str, Any]) -> np.ndarray:
    raw = base64.b64decode(spec["base64"])
    return np.frombuffer(raw, dtype=spec["dtype"]).reshape(spec["shape"])


#: The arrays the checksum covers, in its order (the format's, as cache.py's docstring says).
ARRAYS = (
    ("collision_pairs",),
    ("intersection_areas", "offsets"),
    ("intersection_areas", "members"),
    ("sectors", "offsets"),
    ("sectors", "members"),
)


def checksum(data: dict[str, Any]) -> str:
    """The checksum a cache must carry, computed from the format's description alone."""
    header = {
        key: data[key]
        for key in ("roadmap_hash", "sectors_hash", "delta", "segments", "sectors_source")
    }
    header["sector_ids"] = data["sectors"]["ids"]
    specs = []
    for path in ARRAYS:
        spec = data
        for key in path:
            spec = spec[key]
        header["/".join(path)] = [spec["dtype"], spec["shape"]]
        specs.append(spec)
    digest = hashlib.sha256(json.dumps(header, sort_keys=True, separators=(",", ":")).encode())
    for spec in specs:
        digest.update(f"\n{spec['dtype']}{spec['shape']}\n".encode())
        digest.update(base64.b64decode(spec["base64"]))
    return digest.hexdigest()


def crossing() -> tuple[Roadmap, dict[str, Any]]:
    roadmap = read_roadmap(CROSSING)
    return roadmap, json.loads(cache_to_text(precompute(roadmap), "roadmap.yaml"))


def load(data: dict[str, Any], roadmap: Roadmap, *, resign: bool = False) -> Precomputed:
    if resign:
        data["checksum"] = checksum(data)
    return cache_from_text(json.dumps(data), roadmap, "c.json")


def refused(data: dict[str, Any], roadmap: Roadmap, *, resign: bool = False) -> str:
    with pytest.raises(CacheError) as info:
        load(data, roadmap, resign=resign)
    message = str(info.value)
    assert message.startswith("c.json: ") and FIX in message
    assert "\n" not in message
    return message


# --- layout --------------------------------------------------------------------------------


def test_header_comes_first_and_reads_as_a_summary() -> None:
    roadmap, data = crossing()
    assert list(data)[:5] == ["format", "version", "roadmap", "summary", "delta"]
    assert data["format"] == "agvcoord-cache" and data["version"] == CACHE_VERSION == 3
    assert data["roadmap"] == "roadmap.yaml"
    assert data["summary"]["segments"] == 20 and data["summary"]["collision_pairs"] == 32
    assert data["roadmap_hash"] == roadmap.content_hash
    assert data["segments"] == list(roadmap.segments)
    assert data["sectors"]["ids"] == ["S1"]


def test_large_parts_are_base64_integer_arrays() -> None:
    roadmap, data = crossing()
    pre = precompute(roadmap)
    pairs = data["collision_pairs"]
    assert pairs["dtype"] == "<i4" and pairs["shape"] == [32, 2]
    assert np.array_equal(values(pairs), pre.pairs)
    areas = data["intersection_areas"]
    offsets, members = values(areas["offsets"]), values(areas["members"])
    assert offsets.tolist() == [0, len(pre.areas[0])] and members.tolist() == pre.areas[0]
    sectors = data["sectors"]
    index = {sid: i for i, sid in enumerate(roadmap.segments)}
    assert values(sectors["members"]).tolist() == [index[s] for s in pre.sectors[0].segments]


def test_checksum_covers_fields_and_array_bytes() -> None:
    _, data = crossing()
    assert checksum(data) == data["checksum"]
    for edit in (
        lambda d: d.update(delta=0.9),
        lambda d: d.update(roadmap_hash="0" * 64),
        lambda d: d.update(sectors_source="given"),
        lambda d: d["sectors"].update(ids=["other"]),
        lambda d: d.update(collision_pairs=array(values(d["collision_pairs"]), "<i8")),
    ):
        changed = json.loads(json.dumps(data))
        edit(changed)
        assert checksum(changed) != data["checksum"]


@pytest.mark.parametrize("path", ROADMAPS, ids=lambda p: p.parent.name)
def test_round_trip_on_every_sample(path: Path) -> None:
    roadmap = read_roadmap(path)
    pre = precompute(roadmap)
    back = cache_from_text(cache_to_text(pre, path.name), roadmap)
    assert np.array_equal(back.pairs, pre.pairs) and back.pairs.dtype == np.int64
    assert back.areas == pre.areas
    assert back.sectors == pre.sectors
    assert (back.delta, back.roadmap_hash, back.sectors_hash, back.sectors_source) == (
        pre.delta,
        pre.roadmap_hash,
        pre.sectors_hash,
        pre.sectors_source,
    )


def test_given_sectors_keep_their_order_and_empty_areas_round_trip() -> None:
    roadmap = read_roadmap(CROSSING)
    pre = precompute(roadmap)
    ids = list(roadmap.segments)
    shuffled = [Sector("b", tuple(ids[::-2])), Sector("a", tuple(ids[-2::-2]))]
    pre.sectors, pre.areas = shuffled, []
    back = cache_from_text(cache_to_text(pre), roadmap)
    assert back.sectors == shuffled and back.areas == []


def test_wide_arrays_are_read_too() -> None:
    roadmap, data = crossing()
    data["collision_pairs"] = array(values(data["collision_pairs"]), "<i8")
    assert np.array_equal(load(data, roadmap, resign=True).pairs, precompute(roadmap).pairs)


def test_a_version_2_cache_asks_for_a_rebuild() -> None:
    roadmap, data = crossing()
    old = {  # the layout of version 2: JSON lists
        "format": "agvcoord-cache",
        "version": 2,
        "checksum": "0" * 64,
        "collision_pairs": values(data["collision_pairs"]).tolist(),
        "intersection_areas": [list(range(20))],
        "sectors": [{"id": "S1", "segments": list(roadmap.segments)}],
    }
    message = refused(old, roadmap)
    assert "cache format version 2, this agvcoord reads version 3" in message


# --- damage --------------------------------------------------------------------------------


def _set(path: tuple[str, ...], value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        for key in path[:-1]:
            data = data[key]
        data[path[-1]] = value

    return edit


def _drop(path: tuple[str, ...]) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        for key in path[:-1]:
            data = data[key]
        del data[path[-1]]

    return edit


def _base64(
    path: tuple[str, ...], change: Callable[[str], str]
) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        for key in path:
            data = data[key]
        data["base64"] = change(data["base64"])

    return edit


PAIRS = ("collision_pairs",)
AREA_OFFSETS = ("intersection_areas", "offsets")
SECTOR_MEMBERS = ("sectors", "members")

#: Damage the structure reveals, before the checksum is even computed: (edit, words).
STRUCTURAL = {
    "bad-base64-character": (_base64(PAIRS, lambda t: "!" + t[1:]), "bad base64"),
    "bad-base64-padding": (_base64(PAIRS, lambda t: t[:-1]), "bad base64"),
    "too-few-bytes": (_base64(PAIRS, lambda t: t[:-8]), "do not hold shape"),
    "too-many-bytes": (
        _base64(AREA_OFFSETS, lambda t: base64.b64encode(base64.b64decode(t) + bytes(4)).decode()),
        "do not hold shape",
    ),
    "shape-too-big": (_set((*PAIRS, "shape"), [32, 3]), "do not hold shape"),
    "shape-not-a-list": (_set((*PAIRS, "shape"), 64), "no list of sizes"),
    "shape-negative": (_set((*PAIRS, "shape"), [-32, -2]), "no list of sizes"),
    "float-dtype": (_set((*PAIRS, "dtype"), "<f8"), "dtype '<f8'"),
    "big-endian": (_set((*PAIRS, "dtype"), ">i4"), "dtype '>i4'"),
    "base64-not-a-string": (_set((*PAIRS, "base64"), 12), "base64 is no string"),
    "array-is-a-list": (_set(PAIRS, [[0, 1]]), "collision_pairs"),
    "array-key-missing": (_drop((*SECTOR_MEMBERS, "dtype")), "sectors.members"),
    "group-missing": (_drop(("intersection_areas", "members")), "missing 'members'"),
    "sector-ids-missing": (_drop(("sectors", "ids")), "missing 'ids'"),
    "top-level-key-missing": (_drop(("sectors",)), "missing 'sectors'"),
}


@pytest.mark.parametrize("name", STRUCTURAL)
def test_structural_damage_is_reported(name: str) -> None:
    edit, words = STRUCTURAL[name]
    roadmap, data = crossing()
    edit(data)
    message = refused(data, roadmap)
    assert "damaged cache" in message and words in message


@pytest.mark.parametrize(
    "path",
    [
        PAIRS,
        AREA_OFFSETS,
        ("intersection_areas", "members"),
        ("sectors", "offsets"),
        SECTOR_MEMBERS,
    ],
    ids="/".join,
)
def test_a_changed_array_fails_the_checksum(path: tuple[str, ...]) -> None:
    roadmap, data = crossing()
    spec = data
    for key in path:
        spec = spec[key]
    raw = bytearray(base64.b64decode(spec["base64"]))
    raw[0] ^= 1
    spec["base64"] = base64.b64encode(bytes(raw)).decode()
    assert "damaged cache (checksum mismatch)" in refused(data, roadmap)


#: Damage with a fresh checksum (a hand edit): the content checks catch it.
n_segments = 20
CONTENT = {
    "pair-index-too-big": (_set(PAIRS, array([[0, n_segments]])), "segment index out of range"),
    "pair-index-negative": (_set(PAIRS, array([[-1, 3]])), "segment index out of range"),
    "pairs-one-column": (_set(PAIRS, array([0, 1, 2])), "collision_pairs has shape [3]"),
    "area-index-too-big": (
        _set(("intersection_areas",), {"offsets": array([0, 1]), "members": array([99])}),
        "segment index out of range",
    ),
    "area-offsets-decrease": (
        _set(
            ("intersection_areas",), {"offsets": array([0, 2, 1, 3]), "members": array([0, 1, 2])}
        ),
        "intersection_areas: offsets and members do not fit",
    ),
    "area-offsets-short": (
        _set(("intersection_areas",), {"offsets": array([0, 1]), "members": array([0, 1, 2])}),
        "intersection_areas: offsets and members do not fit",
    ),
    "area-offsets-empty": (
        _set(("intersection_areas",), {"offsets": array([]), "members": array([])}),
        "intersection_areas: offsets and members do not fit",
    ),
    "area-offsets-not-from-zero": (
        _set(("intersection_areas",), {"offsets": array([1, 3]), "members": array([0, 1, 2])}),
        "intersection_areas: offsets and members do not fit",
    ),
    "sector-index-too-big": (
        _set(SECTOR_MEMBERS, array([*range(1, n_segments), n_segments])),
        "segment index out of range",
    ),
    "sector-count-differs": (
        _set(("sectors", "ids"), ["S1", "S2"]),
        "sectors: offsets and members",
    ),
    "sector-id-not-a-string": (_set(("sectors", "ids"), [1]), "sectors.ids is no list of strings"),
    "segments-reordered": (
        lambda d: d.update(segments=d["segments"][::-1]),
        "its segment list differs from the roadmap's",
    ),
    "segments-missing-one": (
        lambda d: d.update(segments=d["segments"][:-1]),
        "its segment list differs from the roadmap's",
    ),
}


@pytest.mark.parametrize("name", CONTENT)
def test_hand_edits_with_a_fresh_checksum_are_caught(name: str) -> None:
    edit, words = CONTENT[name]
    roadmap, data = crossing()
    edit(data)
    message = refused(data, roadmap, resign=True)
    assert "damaged cache" in message and words in message


def test_stale_caches_are_told_apart_from_damaged_ones() -> None:
    roadmap, data = crossing()
    assert "stale cache: computed for delta 0.5" in refused(
        {**data, "delta": 0.5}, roadmap, resign=True
    )
    assert "stale cache: it was computed for another version" in refused(
        {**data, "roadmap_hash": "0" * 64}, roadmap, resign=True
    )


@pytest.mark.parametrize("text", ["", "[1, 2]", '{"format": "agvcoord-cache", "version": 3'])
def test_not_a_cache_or_not_json(text: str) -> None:
    roadmap = read_roadmap(CROSSING)
    with pytest.raises(CacheError) as info:
        cache_from_text(text, roadmap, "c.json")
    assert "not valid JSON" in str(info.value) or "not an agvcoord cache" in str(info.value)
