"""``agvcoord stream``: JSON lines in, one result line each out, in order, errors per line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import MAX_PROBLEMS
from agvcoord.io.files import read_job
from agvcoord.model.result import Result, result_json, result_to_dict
from agvcoord.solve.coordination import SolveOptions, solve_snapshot
from agvcoord.solve.verification import verify_result

runner = CliRunner()

# Free flow, free flow, infeasible, and one that needs coordination.
SNAPSHOTS = ("two-crossing", "four-cyclic", "too-slow-close", "close-crossing")


@pytest.fixture
def crossing(tmp_path):
    target = tmp_path / "crossing"
    shutil.copytree(SAMPLES / "crossing-4way", target)
    result = runner.invoke(app, ["precompute", str(target / "roadmap.yaml"), "-q"])
    assert result.exit_code == 0, result.stderr
    return target


def line_of(path, **fields) -> str:
    """A snapshot file as a stream line: without its roadmap (the served one), with ``fields``."""
    data = json.loads(path.read_text())
    del data["roadmap"]  # relative to the snapshot's folder, which a line of stdin does not have
    return json.dumps({**data, **fields})


def stream(crossing, text: str, *options: str):
    cache = crossing / "roadmap.agvcache.json"
    return runner.invoke(app, ["stream", "--cache", str(cache), *options], input=text)


def test_one_result_per_line_in_order_matching_solve(crossing):
    text = "".join(line_of(crossing / f"{name}.json") + "\n" for name in SNAPSHOTS)
    result = stream(crossing, text)
    assert result.exit_code == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [d["line"] for d in lines] == [1, 2, 3, 4]
    for name, data in zip(SNAPSHOTS, lines, strict=True):
        job = read_job(crossing / f"{name}.json")
        expected = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(diagnose=False))
        assert data["status"] == expected.status
        assert data["exit_code"] == (3 if expected.status == "infeasible" else 0)
        assert data["sector"] == job.snapshot.sector
        if expected.status != "infeasible":
            assert data["agv_time"] == pytest.approx(expected.agv_time, rel=1e-9)
            # the line is a result that passes the independent check on its own
            assert verify_result(job.snapshot, Result.model_validate(data)).passed
        else:
            assert data["reason"] and data["at_fault"]["vehicles"]
    assert "4 result(s)" in result.stderr


def test_bad_lines_give_error_results_and_the_stream_goes_on(crossing):
    good = line_of(crossing / "two-crossing.json")
    unknown = json.dumps({"vehicles": [{"id": "a", "path": ["nope"]}]})
    other = json.dumps({"roadmap": "elsewhere.yaml", "vehicles": [{"id": "a", "path": ["e1"]}]})
    text = "\n".join(["{not json", good, "", unknown, "[1, 2]", other, good]) + "\n"
    result = stream(crossing, text, "-q")
    assert result.exit_code == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [d["line"] for d in lines] == [1, 2, 4, 5, 6, 7]  # the blank line 3 is skipped
    assert [d["exit_code"] for d in lines] == [1, 0, 1, 1, 1, 0]
    errors = {d["line"]: d["errors"] for d in lines if d["status"] == "error"}
    assert "not valid JSON" in errors[1][0]["message"]
    assert errors[1][0]["source"] == "<stdin>:1"
    assert errors[4][0]["location"] == "vehicles[0].path[0]"
    assert "unknown segment 'nope'" in errors[4][0]["message"]
    assert "JSON object" in errors[5][0]["message"]
    assert "this stream serves" in errors[6][0]["message"]
    assert result.stderr == ""  # --quiet


def test_every_line_matches_the_stream_line_schema(crossing):
    import jsonschema

    schema = json.loads((SAMPLES.parent / "schemas" / "stream-line.schema.json").read_text())
    good = [line_of(crossing / f"{name}.json") for name in SNAPSHOTS]
    text = "\n".join([*good, "{not json", '{"roadmap": "roadmap.yaml"}']) + "\n"
    result = stream(crossing, text, "-q")
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(lines) == len(good) + 2
    for data in lines:
        jsonschema.validate(data, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**lines[0], "exit_code": 1}, schema)  # a result never says 1


def test_diagnose_is_opt_in(crossing):
    text = line_of(crossing / "too-slow-close.json") + "\n"  # follower is free flow now
    plain = json.loads(stream(crossing, text, "-q").stdout)
    diagnosed = json.loads(stream(crossing, text, "-q", "--diagnose").stdout)
    assert plain["status"] == diagnosed["status"] == "infeasible"
    assert "diagnosis" not in plain.get("report", {})
    assert diagnosed["reason"] != plain["reason"]


def test_roadmap_is_the_one_the_cache_names_or_given(crossing, tmp_path):
    text = line_of(crossing / "two-crossing.json") + "\n"
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.copy(crossing / "roadmap.agvcache.json", moved / "c.json")
    found = runner.invoke(app, ["stream", "--cache", str(moved / "c.json")], input=text)
    assert found.exit_code == 0, found.stderr  # the cache records where its roadmap is
    (crossing / "roadmap.yaml").rename(moved / "roadmap.yaml")
    beside = runner.invoke(app, ["stream", "--cache", str(moved / "c.json")], input=text)
    assert beside.exit_code == 0, beside.stderr  # or it lies beside the cache
    (moved / "roadmap.yaml").rename(moved / "layout.yaml")
    missing = runner.invoke(app, ["stream", "--cache", str(moved / "c.json")], input=text)
    assert missing.exit_code == 1
    assert "--roadmap" in missing.stderr
    given = runner.invoke(
        app, ["stream", "--cache", str(moved / "c.json"), "-r", str(moved / "layout.yaml")]
    )
    assert given.exit_code == 0, given.stderr


def test_stale_cache_refuses_to_start(crossing):
    roadmap = crossing / "roadmap.yaml"
    roadmap.write_text(roadmap.read_text().replace("v_max: 1.5}", "v_max: 1.4}", 1))
    result = stream(crossing, "")
    assert result.exit_code == 1
    assert "error:" in result.stderr
    assert result.stdout == ""


def test_each_line_is_flushed_before_the_next_is_read(crossing):
    """A reader gets each result while the writer still holds the pipe open."""
    cache = crossing / "roadmap.agvcache.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "agvcoord", "stream", "--cache", str(cache), "-q"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdin is not None and proc.stdout is not None
    try:
        for name in ("two-crossing", "four-cyclic"):
            proc.stdin.write(line_of(crossing / f"{name}.json") + "\n")
            proc.stdin.flush()
            answer = json.loads(proc.stdout.readline())
            assert answer["status"] == "optimal"
    finally:
        proc.stdin.close()
        proc.wait(timeout=60)
    assert proc.returncode == 0


def test_the_readme_stream_example_runs(tmp_path):
    readme = (SAMPLES.parent / "README.md").read_text(encoding="utf-8")
    section = readme.split("### Many snapshots: `agvcoord stream`", 1)[1]
    script = section.split("```bash\n", 1)[1].split("```", 1)[0]
    shutil.copytree(SAMPLES, tmp_path / "samples")
    bindir = Path(sys.executable).parent
    if not (bindir / "agvcoord").exists():
        pytest.skip("the agvcoord script is not installed next to this Python")
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"}
    done = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert [(d["line"], d["id"]) for d in lines] == [
        (1, "samples/crossing-4way/simultaneous.json"),
        (2, "samples/crossing-4way/follower.json"),
    ]
    for data in lines:  # each line is what `solve` answers for that snapshot
        job = read_job(tmp_path / data["id"])
        expected = solve_snapshot(job.snapshot, job.pre.css, SolveOptions(diagnose=False))
        assert data["status"] == expected.status, data["id"]
        assert data["exit_code"] == (3 if expected.status == "infeasible" else 0)


def test_a_snapshot_of_another_sites_roadmap_is_refused(crossing, tmp_path, monkeypatch):
    """Issue 13 item 9: any path ending in ``roadmap.yaml`` used to be solved on this map."""
    site = tmp_path / "other-site"
    site.mkdir()
    shutil.copy(crossing / "roadmap.yaml", site / "roadmap.yaml")
    monkeypatch.chdir(tmp_path)
    served = crossing / "roadmap.yaml"
    named = [
        str(site / "roadmap.yaml"),  # the same name, the same content even: another file
        "roadmap.yaml",  # relative to the current directory, where there is none
        str(served),
        str(served.relative_to(tmp_path)),  # relative to the current directory
        str(served.parent / ".." / "crossing" / "roadmap.yaml"),
    ]
    text = "".join(line_of(crossing / "two-crossing.json", roadmap=n) + "\n" for n in named)
    lines = [json.loads(line) for line in stream(crossing, text, "-q").stdout.splitlines()]
    assert [d["status"] for d in lines] == ["error", "error", "optimal", "optimal", "optimal"]
    for bad in lines[:2]:
        (problem,) = bad["errors"]
        assert problem["location"] == "roadmap"
        assert f"this stream serves {str(served)!r}" in problem["message"]
        assert "current directory" in problem["message"]


def test_an_id_comes_back_on_result_and_error_lines(crossing):
    good = crossing / "two-crossing.json"
    lines_in = [
        line_of(good, id="order-17"),
        line_of(good, id=42),
        line_of(good),
        json.dumps({"id": "bad-1", "vehicles": [{"id": "a", "path": ["nope"]}]}),
        json.dumps({"id": 2.5, "vehicles": "none"}),
        '{"id": "truncated", "vehicles": [',  # not JSON: no id can be read
        line_of(good, id=["a", "list"]),
        line_of(good, id="x" * 257),
    ]
    out = stream(crossing, "\n".join(lines_in) + "\n", "-q")
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert [d.get("id") for d in lines] == ["order-17", 42, None, "bad-1", 2.5, None, None, None]
    assert [d["status"] for d in lines[:3]] == ["optimal"] * 3
    assert [d["status"] for d in lines[3:]] == ["error"] * 5
    assert "id" not in lines[2]
    for bad in lines[6:]:
        assert [e["location"] for e in bad["errors"]] == ["id"]
        assert "at most 256 characters, or a number" in bad["errors"][0]["message"]


def pile_line(n: int) -> str:
    vehicles = [{"id": f"agv-{i}", "path": ["e1"]} for i in range(n)]
    return json.dumps({"id": "pile", "vehicles": vehicles})


def test_a_huge_bad_line_gives_a_bounded_error_line_and_the_stream_goes_on(crossing):
    """Issue 13 items 5 and 10: 1,000 AGVs on one spot gave 499,500 problems on one line."""
    n = 1000
    text = pile_line(n) + "\n" + line_of(crossing / "two-crossing.json") + "\n"
    out = stream(crossing, text, "-q")
    assert out.exit_code == 0, out.stderr
    first, second = out.stdout.splitlines()
    assert len(first) < 10_000
    error = json.loads(first)
    assert error["status"] == "error" and error["id"] == "pile"
    assert len(error["errors"]) == MAX_PROBLEMS + 1
    rest = n * (n - 1) // 2 - MAX_PROBLEMS
    assert error["errors"][-1]["message"] == f"... and {rest:,} more overlapping pairs"
    assert json.loads(second)["status"] == "optimal"


def test_error_lines_do_not_echo_huge_input(crossing):
    """Issue 13 item 10: a 3 MB input gave a 104 MB error line."""
    vehicles = [{"id": f"agv-{i}", "path": ["s" * 600]} for i in range(5000)]
    many = json.dumps({"id": 1, "vehicles": vehicles})
    key = json.dumps({"id": 2, "vehicles": vehicles[:1], "k" * 3_000_000: 1})
    assert len(many) > 3_000_000
    text = "\n".join([many, key, line_of(crossing / "two-crossing.json")]) + "\n"
    first, second, third = stream(crossing, text, "-q").stdout.splitlines()
    assert len(first) < 10_000 and len(second) < 10_000
    errors = json.loads(first)["errors"]
    assert len(errors) == MAX_PROBLEMS + 1
    assert all("unknown segment 'sss" in e["message"] for e in errors[:-1])
    assert all("(600 characters)" in e["message"] for e in errors[:-1])
    assert errors[-1]["message"] == f"... and {5000 - MAX_PROBLEMS:,} more problems"
    (unknown,) = json.loads(second)["errors"]
    assert "unknown key" in unknown["message"] and "3,000,000 characters" in unknown["location"]
    assert json.loads(third)["status"] == "optimal"


def test_the_stream_snapshot_schema_takes_the_lines_the_stream_takes(crossing):
    import jsonschema

    schema = json.loads((SAMPLES.parent / "schemas" / "stream-snapshot.schema.json").read_text())
    jsonschema.validate(json.loads(line_of(crossing / "two-crossing.json", id=3)), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(json.loads(line_of(crossing / "two-crossing.json", id=[3])), schema)


def test_bytes_that_are_not_utf8_give_an_error_line_and_no_surrogate_comes_back(crossing):
    # Second sweep of issue 13: stdin decodes bad bytes as lone surrogates, and a line
    # `{"id": "<byte 0xc3>", ...}` came back as `"id": "\udcc3"`, which strict JSON readers
    # refuse; an escaped lone surrogate in the JSON came back the same way.
    cache = crossing / "roadmap.agvcache.json"
    good = line_of(crossing / "two-crossing.json")
    lines = [
        good.encode(),
        good[:-1].encode() + b', "id": "\xc3"}',
        line_of(crossing / "two-crossing.json", id="\udcc3").encode(),  # json.dumps escapes it
        b"\xff\xfe{}",
        good.encode(),
    ]
    proc = subprocess.run(
        [sys.executable, "-m", "agvcoord", "stream", "--cache", str(cache), "-q"],
        input=b"\n".join(lines) + b"\n",
        capture_output=True,
        check=False,
        env={**os.environ, "LC_ALL": "C.UTF-8"},
    )
    assert proc.returncode == 0, proc.stderr
    out = [json.loads(line) for line in proc.stdout.decode("utf-8").splitlines()]
    assert [o["status"] for o in out] == ["optimal", "error", "error", "error", "optimal"]
    assert out[1]["errors"][0]["message"].startswith("not UTF-8 text")
    assert out[3]["errors"][0]["message"].startswith("not UTF-8 text")
    assert "id" not in out[2] and out[2]["errors"][0]["location"] == "id"
    proc.stdout.decode("utf-8").encode("utf-8")  # no lone surrogate escaped anywhere
    assert b"\\udc" not in proc.stdout


def test_a_bug_on_one_line_is_an_internal_error_line_and_the_stream_goes_on(crossing, monkeypatch):
    import agvcoord.io.stream

    real = agvcoord.io.stream.solve_snapshot
    calls = []

    def bug_on_first(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("boom")
        return real(*args, **kwargs)

    monkeypatch.setattr(agvcoord.io.stream, "solve_snapshot", bug_on_first)
    line = line_of(crossing / "two-crossing.json")
    result = stream(crossing, f"{line}\n{line}\n", "-q")
    assert result.exit_code == 0, result.stderr
    first, second = (json.loads(text) for text in result.stdout.splitlines())
    assert (first["status"], first["exit_code"]) == ("error", 1)
    [error] = first["errors"]
    assert error["message"].startswith("internal error (RuntimeError: boom); this is a bug")
    assert "this line and the roadmap" in error["message"]
    assert second["status"] == "optimal"


@pytest.mark.parametrize("snapshot", ["two-crossing", "too-slow-close"])
def test_a_result_line_is_the_json_of_the_result(load_job, snapshot):
    """The result's JSON of a stream line holds what ``json.dumps`` of its dict holds, the
    unset agv_time of an infeasible result included, and a number that is not finite is
    null in both."""
    job = load_job("crossing-4way", snapshot)
    result = solve_snapshot(job.snapshot, job.pre.css)
    text = result_json(result)
    assert json.loads(text) == result_to_dict(result)
    assert list(json.loads(text)) == list(result_to_dict(result))  # in the same order
    result.model_extra["report"]["broken"] = float("nan")  # type: ignore[index]
    assert json.loads(result_json(result)) == result_to_dict(result)
    assert result_to_dict(result)["report"]["broken"] is None


def test_the_served_roadmap_name_is_resolved_once(crossing, monkeypatch):
    from agvcoord.io.stream import open_served

    monkeypatch.chdir(crossing)
    served = open_served(crossing / "roadmap.agvcache.json")
    assert served.is_named_by("roadmap.yaml") and "roadmap.yaml" in served.named
    assert not served.is_named_by("elsewhere/roadmap.yaml")
    assert served.named == {"roadmap.yaml"}
