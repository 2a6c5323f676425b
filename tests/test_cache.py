"""The precompute cache: round trip, stale and damaged caches, atomic writes, the CLI."""

from __future__ import annotations

import base64
import dataclasses
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_cache_format import checksum
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import CacheError
from agvcoord.geometry.precompute import Precomputed, precompute
from agvcoord.io.cache import (
    CACHE_VERSION,
    cache_from_text,
    cache_to_text,
    default_cache_path,
)
from agvcoord.io.disk import write_atomic
from agvcoord.io.files import load_or_compute, read_roadmap, write_cache
from agvcoord.io.text import parse_text
from agvcoord.model.roadmap import Roadmap, load_roadmap

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
SAMPLE_NAMES = ["crossing-4way", "tjunction", "merge"]
CROSSING = SAMPLES / "crossing-4way" / "roadmap.yaml"

#: What every stale or damaged cache message must tell the user to do.
FIX = "agvcoord precompute"


def roadmap_from_text(text: str, source: str = "roadmap.yaml") -> Roadmap:
    return load_roadmap(parse_text(text, source, "yaml"))


def crossing_text() -> str:
    return CROSSING.read_text(encoding="utf-8")


def crossing_cache() -> tuple[Roadmap, str]:
    roadmap = read_roadmap(CROSSING)
    return roadmap, cache_to_text(precompute(roadmap), str(CROSSING))


def assert_same(a: Precomputed, b: Precomputed) -> None:
    assert a.roadmap_hash == b.roadmap_hash
    assert a.delta == b.delta
    assert a.segment_ids == b.segment_ids
    assert np.array_equal(a.pairs, b.pairs)
    assert a.pairs.shape == b.pairs.shape
    assert a.areas == b.areas
    assert a.sectors == b.sectors
    assert a.sectors_source == b.sectors_source


def edited(text: str, **changes: object) -> str:
    data = json.loads(text)
    data.update(changes)
    return json.dumps(data)


def resigned(text: str, **changes: object) -> str:
    """A hand edit with a fresh checksum: only the content checks can catch it."""
    data = json.loads(text)
    data.update(changes)
    data["checksum"] = checksum(data)  # the format's, computed independently
    return json.dumps(data)


def stored(values: list[int] | list[list[int]]) -> dict[str, object]:
    """An array as a cache stores it (little-endian int32, base64)."""
    array = np.asarray(values, dtype="<i4")
    return {
        "dtype": "<i4",
        "shape": list(array.shape),
        "base64": base64.b64encode(array.tobytes()).decode(),
    }


def loaded(spec: dict[str, object]) -> np.ndarray:
    raw = base64.b64decode(str(spec["base64"]))
    return np.frombuffer(raw, dtype=str(spec["dtype"])).reshape(spec["shape"])


# --- round trip ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_round_trip_keeps_pairs_areas_and_sectors(name: str) -> None:
    roadmap = read_roadmap(SAMPLES / name / "roadmap.yaml")
    pre = precompute(roadmap)
    back = cache_from_text(cache_to_text(pre, name), roadmap)
    assert_same(back, pre)
    assert back.css == pre.css
    assert back.sector_of() == pre.sector_of()


def test_round_trip_without_collisions() -> None:
    text = (
        "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}\n"
        "nodes: [{id: A, x: 0, y: 0}, {id: B, x: 3, y: 0}]\n"
        "segments: [{id: s, from: A, to: B}]\n"
    )
    roadmap = roadmap_from_text(text)
    pre = precompute(roadmap)
    assert pre.pairs.shape == (0, 2)
    assert_same(cache_from_text(cache_to_text(pre), roadmap), pre)


def test_cache_records_hash_version_and_delta() -> None:
    roadmap, text = crossing_cache()
    data = json.loads(text)
    assert data["version"] == CACHE_VERSION
    assert data["roadmap_hash"] == roadmap.content_hash
    assert data["delta"] == roadmap.delta
    assert data["summary"]["collision_pairs"] == data["collision_pairs"]["shape"][0]
    assert len(loaded(data["collision_pairs"])) == data["summary"]["collision_pairs"]


def test_content_hash_ignores_formatting() -> None:
    roadmap, text = crossing_cache()
    reformatted = "# a comment\n" + crossing_text().replace(
        "{id: E0, x: -12.0", "{x: -12.0, id: E0"
    )
    same = roadmap_from_text(reformatted)
    assert same.content_hash == roadmap.content_hash
    assert_same(cache_from_text(text, same), precompute(roadmap))


# --- stale and damaged caches --------------------------------------------------------------


def test_moved_node_makes_the_cache_stale() -> None:
    _, text = crossing_cache()
    moved = roadmap_from_text(crossing_text().replace("{id: E0, x: -12.0", "{id: E0, x: -13.0"))
    with pytest.raises(CacheError) as info:
        cache_from_text(text, moved, "c.json")
    message = str(info.value)
    assert message.startswith("c.json: stale cache")
    assert "roadmap.yaml" in message and FIX in message


def test_changed_delta_is_named() -> None:
    _, text = crossing_cache()
    wider = roadmap_from_text(crossing_text().replace("diameter: 1.0", "diameter: 1.2"))
    with pytest.raises(CacheError) as info:
        cache_from_text(text, wider, "c.json")
    message = str(info.value)
    assert "stale cache" in message and "delta 1.0" in message and "1.2" in message
    assert FIX in message


def test_delta_mismatch_with_matching_hash_is_caught() -> None:
    # A cache whose checksum and roadmap hash are right but whose delta is not.
    roadmap = read_roadmap(CROSSING)
    pre = dataclasses.replace(precompute(roadmap), delta=0.5)
    with pytest.raises(CacheError) as info:
        cache_from_text(cache_to_text(pre), roadmap, "c.json")
    assert "delta 0.5" in str(info.value) and FIX in str(info.value)


@pytest.mark.parametrize("version", [0, CACHE_VERSION + 1, "1", None])
def test_other_format_version_is_refused(version: object) -> None:
    roadmap, text = crossing_cache()
    with pytest.raises(CacheError) as info:
        cache_from_text(edited(text, version=version), roadmap, "c.json")
    message = str(info.value)
    assert f"version {version!r}" in message and f"version {CACHE_VERSION}" in message
    assert FIX in message


def test_tampered_payload_fails_the_checksum() -> None:
    roadmap, text = crossing_cache()
    data = json.loads(text)
    pairs = loaded(data["collision_pairs"]).copy()
    pairs[0] = [0, 19]
    data["collision_pairs"] = stored(pairs.tolist())
    with pytest.raises(CacheError) as info:
        cache_from_text(json.dumps(data), roadmap, "c.json")
    message = str(info.value)
    assert "checksum mismatch" in message and FIX in message


@pytest.mark.parametrize(
    "key, value",
    [
        ("sectors", {"ids": ["S1"], "offsets": stored([0, 1]), "members": stored([0])}),
        ("intersection_areas", {"offsets": stored([0]), "members": stored([])}),
        ("sectors_source", "given"),
        ("delta", 2.0),
        ("checksum", "0" * 64),
    ],
)
def test_any_edit_of_the_payload_fails_the_checksum(key: str, value: object) -> None:
    roadmap, text = crossing_cache()
    with pytest.raises(CacheError, match="checksum mismatch"):
        cache_from_text(edited(text, **{key: value}), roadmap)


@pytest.mark.parametrize("keep", [0.5, 0.99])
def test_truncated_file_is_damaged(keep: float) -> None:
    roadmap, text = crossing_cache()
    with pytest.raises(CacheError) as info:
        cache_from_text(text[: int(len(text) * keep)], roadmap, "c.json")
    message = str(info.value)
    assert "damaged cache" in message and "not valid JSON" in message and FIX in message


@pytest.mark.parametrize("text", ["", "not json at all", "{'single': 'quotes'}", "\x00\x01"])
def test_not_json_is_damaged(text: str) -> None:
    roadmap = read_roadmap(CROSSING)
    with pytest.raises(CacheError) as info:
        cache_from_text(text, roadmap, "c.json")
    assert "not valid JSON" in str(info.value) and FIX in str(info.value)


@pytest.mark.parametrize("text", ["[]", "42", '{"format": "other"}', '{"roadmap": "x.yaml"}'])
def test_json_that_is_no_cache_is_refused(text: str) -> None:
    roadmap = read_roadmap(CROSSING)
    with pytest.raises(CacheError) as info:
        cache_from_text(text, roadmap, "c.json")
    message = str(info.value)
    assert "not an agvcoord cache" in message and FIX in message


def test_missing_key_is_damaged() -> None:
    roadmap, text = crossing_cache()
    data = json.loads(text)
    del data["intersection_areas"]
    with pytest.raises(CacheError) as info:
        cache_from_text(json.dumps(data), roadmap, "c.json")
    message = str(info.value)
    assert "'intersection_areas'" in message and FIX in message


def test_wrong_segment_list_is_refused() -> None:
    # Checksum and roadmap hash are right; the segment list is not the roadmap's.
    roadmap, text = crossing_cache()
    ids = list(roadmap.segments)
    for wrong in (ids[::-1], ids[:-1], [*ids, "extra"]):
        with pytest.raises(CacheError) as info:
            cache_from_text(resigned(text, segments=wrong), roadmap, "c.json")
        message = str(info.value)
        assert "segment list differs" in message and FIX in message


@pytest.mark.parametrize(
    "field, value",
    [
        ("pairs", np.array([[0, 20]])),
        ("pairs", np.array([[-1, 3]])),
        ("areas", [[0, 99]]),
    ],
)
def test_out_of_range_content_is_refused(field: str, value: object) -> None:
    roadmap = read_roadmap(CROSSING)
    bad = dataclasses.replace(precompute(roadmap), **{field: value})
    with pytest.raises(CacheError) as info:
        cache_from_text(cache_to_text(bad), roadmap, "c.json")
    assert "damaged cache" in str(info.value) and FIX in str(info.value)


def test_sector_naming_a_segment_out_of_range_is_refused() -> None:
    # A sector member past the segment list, with a fresh checksum.
    roadmap, text = crossing_cache()
    n = len(roadmap.segments)
    sectors = {"ids": ["S1"], "offsets": stored([0, n]), "members": stored([*range(1, n), n])}
    with pytest.raises(CacheError) as info:
        cache_from_text(resigned(text, sectors=sectors), roadmap, "c.json")
    message = str(info.value)
    assert "damaged cache" in message and "out of range" in message and FIX in message


def split_merge_sample(folder: Path) -> tuple[Path, Path]:
    """The merge sample with its sectors moved to a file of their own: (roadmap, sectors)."""
    text = (SAMPLES / "merge" / "roadmap.yaml").read_text(encoding="utf-8")
    head, _, sectors = text.partition("sectors:\n")
    (folder / "r.yaml").write_text(head, encoding="utf-8")
    (folder / "s.yaml").write_text("sectors:\n" + sectors, encoding="utf-8")
    return folder / "r.yaml", folder / "s.yaml"


def test_cache_with_a_sectors_file_serves_the_roadmap_alone(tmp_path: Path) -> None:
    roadmap_path, sectors_path = split_merge_sample(tmp_path)
    pre = precompute(read_roadmap(roadmap_path, sectors_path))
    assert pre.sectors_source == "given"
    text = cache_to_text(pre)
    alone = cache_from_text(text, read_roadmap(roadmap_path))
    assert [s.id for s in alone.sectors] == ["merge", "exit"]
    assert_same(alone, pre)
    assert_same(cache_from_text(text, read_roadmap(roadmap_path, sectors_path)), pre)


def test_cache_with_other_sectors_is_stale(tmp_path: Path) -> None:
    roadmap_path, sectors_path = split_merge_sample(tmp_path)
    text = cache_to_text(precompute(read_roadmap(roadmap_path, sectors_path)))
    other = tmp_path / "other.yaml"
    other.write_text("sectors:\n  - {id: all, segments: [m1, m2, b1, b2, x1, x2, x3]}\n")
    with pytest.raises(CacheError) as info:
        cache_from_text(text, read_roadmap(roadmap_path, other), "c.json")
    message = str(info.value)
    assert "stale cache" in message and str(other) in message and FIX in message
    # A cache of computed sectors does not serve a roadmap read with a sectors file either.
    computed = cache_to_text(precompute(read_roadmap(roadmap_path)))
    with pytest.raises(CacheError, match="stale cache"):
        cache_from_text(computed, read_roadmap(roadmap_path, sectors_path))


# --- load_or_compute -----------------------------------------------------------------------


@pytest.fixture
def crossing_copy(tmp_path: Path) -> Path:
    path = tmp_path / "warehouse.yaml"
    shutil.copy(CROSSING, path)
    return path


def test_default_cache_path_is_beside_the_roadmap(tmp_path: Path) -> None:
    assert default_cache_path(tmp_path / "w.yaml") == tmp_path / "w.agvcache.json"
    assert default_cache_path("a/b.json") == Path("a/b.agvcache.json")


def test_fresh_default_cache_is_used(crossing_copy: Path) -> None:
    roadmap = read_roadmap(crossing_copy)
    write_cache(precompute(roadmap), default_cache_path(crossing_copy))
    lookup = load_or_compute(roadmap, crossing_copy)
    assert lookup.path == default_cache_path(crossing_copy)
    assert lookup.note == ""
    assert_same(lookup.pre, precompute(roadmap))


def test_no_cache_computes_with_a_note(crossing_copy: Path) -> None:
    roadmap = read_roadmap(crossing_copy)
    lookup = load_or_compute(roadmap, crossing_copy)
    assert lookup.path is None
    assert "no cache" in lookup.note and FIX in lookup.note
    assert_same(lookup.pre, precompute(roadmap))


def test_stale_default_cache_is_recomputed_with_a_note(crossing_copy: Path) -> None:
    write_cache(precompute(read_roadmap(crossing_copy)), default_cache_path(crossing_copy))
    crossing_copy.write_text(
        crossing_text().replace("{id: E0, x: -12.0", "{id: E0, x: -13.0"), encoding="utf-8"
    )
    roadmap = read_roadmap(crossing_copy)
    lookup = load_or_compute(roadmap, crossing_copy)
    assert lookup.path is None
    assert "stale cache" in lookup.note and "on the fly" in lookup.note
    assert lookup.pre.roadmap_hash == roadmap.content_hash
    assert_same(lookup.pre, precompute(roadmap))


@pytest.mark.parametrize("content", [b"{trunc", b"\xff\xfe not utf-8", b'{"format": "other"}'])
def test_damaged_default_cache_is_recomputed_with_a_note(
    crossing_copy: Path, content: bytes
) -> None:
    default_cache_path(crossing_copy).write_bytes(content)
    roadmap = read_roadmap(crossing_copy)
    lookup = load_or_compute(roadmap, crossing_copy)
    assert lookup.path is None
    assert "on the fly" in lookup.note
    assert str(default_cache_path(crossing_copy)) in lookup.note
    assert_same(lookup.pre, precompute(roadmap))


def test_explicit_missing_cache_is_an_error(crossing_copy: Path, tmp_path: Path) -> None:
    roadmap = read_roadmap(crossing_copy)
    missing = tmp_path / "nowhere.json"
    with pytest.raises(CacheError) as info:
        load_or_compute(roadmap, crossing_copy, missing)
    message = str(info.value)
    assert "no such cache file" in message
    assert f"{FIX} {crossing_copy} -o {missing}" in message


def test_explicit_stale_cache_is_an_error(crossing_copy: Path, tmp_path: Path) -> None:
    other = read_roadmap(SAMPLES / "tjunction" / "roadmap.yaml")
    cache = tmp_path / "other.json"
    write_cache(precompute(other), cache)
    # A fresh default cache must not hide the explicit one's fault.
    roadmap = read_roadmap(crossing_copy)
    write_cache(precompute(roadmap), default_cache_path(crossing_copy))
    with pytest.raises(CacheError) as info:
        load_or_compute(roadmap, crossing_copy, cache)
    assert "stale cache" in str(info.value) and FIX in str(info.value)


def test_explicit_damaged_cache_is_an_error(crossing_copy: Path, tmp_path: Path) -> None:
    cache = tmp_path / "c.json"
    cache.write_text("{", encoding="utf-8")
    with pytest.raises(CacheError, match="damaged cache"):
        load_or_compute(read_roadmap(crossing_copy), crossing_copy, cache)


def test_explicit_fresh_cache_is_used(crossing_copy: Path, tmp_path: Path) -> None:
    roadmap = read_roadmap(crossing_copy)
    cache = tmp_path / "c.json"
    write_cache(precompute(roadmap), cache)
    lookup = load_or_compute(roadmap, crossing_copy, cache)
    assert (lookup.path, lookup.note) == (cache, "")


# --- atomic writes -------------------------------------------------------------------------


def test_write_atomic_leaves_only_the_file(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    write_atomic(target, "first\n")
    write_atomic(target, "second\n")
    assert target.read_text(encoding="utf-8") == "second\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


@pytest.mark.parametrize("where", ["fsync", "replace"])
@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), RuntimeError("boom")])
def test_failed_write_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, where: str, error: Exception
) -> None:
    target = tmp_path / "out.json"
    target.write_text("old content\n", encoding="utf-8")

    def fail(*args: object) -> None:
        raise error

    monkeypatch.setattr(os, where, fail)
    with pytest.raises(Exception) as info:  # wrapped in AgvcoordError or not
        write_atomic(target, "new content that never lands\n" * 1000)
    monkeypatch.undo()
    assert info.value is error or info.value.__cause__ is error
    assert target.read_text(encoding="utf-8") == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_failed_write_of_a_new_file_creates_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fail(*args: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(RuntimeError):
        write_atomic(tmp_path / "new.json", "text")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_written_file_gets_the_usual_permissions(tmp_path: Path) -> None:
    umask = os.umask(0o022)
    try:
        write_atomic(tmp_path / "out.json", "{}\n")
    finally:
        os.umask(umask)
    assert (tmp_path / "out.json").stat().st_mode & 0o777 == 0o644


def test_write_cache_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    roadmap = read_roadmap(CROSSING)
    target = tmp_path / "c.json"
    write_cache(precompute(roadmap), target)
    before = target.read_text(encoding="utf-8")

    def fail(*args: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(RuntimeError):
        write_cache(precompute(read_roadmap(SAMPLES / "merge" / "roadmap.yaml")), target)
    monkeypatch.undo()
    assert target.read_text(encoding="utf-8") == before
    assert_same(cache_from_text(before, roadmap), precompute(roadmap))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json"]


# --- command line --------------------------------------------------------------------------


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


@pytest.mark.parametrize(
    "name, counts",
    [
        ("crossing-4way", (20, 32, 1, 1)),
        ("tjunction", (12, 21, 1, 1)),
        ("merge", (7, 7, 1, 2)),
    ],
)
def test_cli_precompute_writes_cache_and_summary(
    runner: CliRunner, tmp_path: Path, name: str, counts: tuple[int, int, int, int]
) -> None:
    roadmap_path = SAMPLES / name / "roadmap.yaml"
    cache = tmp_path / "out.agvcache.json"
    result = runner.invoke(app, ["precompute", str(roadmap_path), "-o", str(cache)])
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)  # stdout holds the JSON summary and nothing else
    got = tuple(
        summary[k] for k in ("segments", "collision_pairs", "intersection_areas", "sector_count")
    )
    assert got == counts
    assert summary["cache"] == str(cache)
    for word in ("segments", "intersection areas", "sectors"):
        assert word in result.stderr
    roadmap = read_roadmap(roadmap_path)
    assert_same(cache_from_text(cache.read_text(encoding="utf-8"), roadmap), precompute(roadmap))
    assert sorted(p.name for p in tmp_path.iterdir()) == [cache.name]


def test_cli_precompute_default_cache_and_quiet(runner: CliRunner, crossing_copy: Path) -> None:
    result = runner.invoke(app, ["precompute", str(crossing_copy), "--quiet"])
    assert result.exit_code == 0, result.stderr
    assert result.stderr == ""
    assert json.loads(result.stdout)["cache"] == str(default_cache_path(crossing_copy))
    assert default_cache_path(crossing_copy).is_file()


def solve_setup(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of the crossing sample with a snapshot; returns (snapshot, roadmap)."""
    folder = tmp_path / "crossing"
    folder.mkdir()
    shutil.copy(CROSSING, folder / "roadmap.yaml")
    shutil.copy(SAMPLES / "crossing-4way" / "two-crossing.json", folder / "snap.json")
    return folder / "snap.json", folder / "roadmap.yaml"


def test_cli_solve_with_fresh_cache_succeeds(runner: CliRunner, tmp_path: Path) -> None:
    snapshot, roadmap_path = solve_setup(tmp_path)
    cache = tmp_path / "c.json"
    assert (
        runner.invoke(app, ["precompute", str(roadmap_path), "-o", str(cache), "-q"]).exit_code == 0
    )
    result = runner.invoke(app, ["solve", str(snapshot), "--cache", str(cache), "-q"])
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["status"] in ("optimal", "feasible")


def test_cli_solve_with_stale_cache_exits_1(runner: CliRunner, tmp_path: Path) -> None:
    snapshot, roadmap_path = solve_setup(tmp_path)
    cache = tmp_path / "c.json"
    assert runner.invoke(app, ["precompute", str(roadmap_path), "-o", str(cache)]).exit_code == 0
    roadmap_path.write_text(
        crossing_text().replace("{id: E0, x: -12.0", "{id: E0, x: -13.0"), encoding="utf-8"
    )
    result = runner.invoke(app, ["solve", str(snapshot), "--cache", str(cache)])
    assert result.exit_code == 1
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: {cache}: stale cache")
    assert FIX in lines[0]
    assert "Traceback" not in result.stderr


def test_cli_solve_with_cache_of_another_roadmap_exits_1(runner: CliRunner, tmp_path: Path) -> None:
    snapshot, _ = solve_setup(tmp_path)
    cache = tmp_path / "tj.json"
    tj = SAMPLES / "tjunction" / "roadmap.yaml"
    assert runner.invoke(app, ["precompute", str(tj), "-o", str(cache), "-q"]).exit_code == 0
    result = runner.invoke(app, ["solve", str(snapshot), "--cache", str(cache)])
    assert result.exit_code == 1
    assert result.stdout == ""
    assert "stale cache" in result.stderr and FIX in result.stderr


def test_cli_solve_with_missing_cache_exits_1(runner: CliRunner, tmp_path: Path) -> None:
    snapshot, _ = solve_setup(tmp_path)
    result = runner.invoke(app, ["solve", str(snapshot), "--cache", str(tmp_path / "no.json")])
    assert result.exit_code == 1
    assert result.stdout == ""
    assert "no such cache file" in result.stderr and FIX in result.stderr


def test_cli_solve_with_damaged_default_cache_notes_and_solves(
    runner: CliRunner, tmp_path: Path
) -> None:
    snapshot, roadmap_path = solve_setup(tmp_path)
    default_cache_path(roadmap_path).write_text('{"format": "agvcoord-cache"', encoding="utf-8")
    result = runner.invoke(app, ["solve", str(snapshot)])
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["status"] in ("optimal", "feasible")
    assert "note:" in result.stderr and "damaged cache" in result.stderr


def test_cli_cache_made_with_a_sectors_file_serves_solve(runner: CliRunner, tmp_path: Path) -> None:
    roadmap_path, sectors_path = split_merge_sample(tmp_path)
    snapshot = {
        "roadmap": "r.yaml",
        "sector": "merge",
        "vehicles": [{"id": "a", "path": ["m1", "m2", "x1"], "offset": 0.0}],
    }
    (tmp_path / "snap.json").write_text(json.dumps(snapshot), encoding="utf-8")
    cache = tmp_path / "c.json"
    made = runner.invoke(
        app, ["precompute", str(roadmap_path), "--sectors", str(sectors_path), "-o", str(cache)]
    )
    assert made.exit_code == 0, made.stderr
    result = runner.invoke(app, ["solve", str(tmp_path / "snap.json"), "--cache", str(cache)])
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["sector"] == "merge"
