"""`agvcoord plot ...` from the command line: files written, exit codes, bad suffixes."""

from __future__ import annotations

import json

import pytest
from conftest import SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.draw.schedule import clipped_window
from agvcoord.model.result import Result

runner = CliRunner()
PNG, GIF = b"\x89PNG\r\n\x1a\n", b"GIF8"


@pytest.fixture
def solved(tmp_path):
    """A result with conflicts: close-crossing (two-crossing is free flow, with none)."""
    out = tmp_path / "r.json"
    snapshot = SAMPLES / "crossing-4way" / "close-crossing.json"
    assert runner.invoke(app, ["solve", str(snapshot), "-o", str(out), "-q"]).exit_code == 0
    return snapshot, out


def test_plot_roadmap_with_css(tmp_path):
    out = tmp_path / "r.png"
    result = runner.invoke(
        app,
        [
            "plot",
            "roadmap",
            str(SAMPLES / "crossing-4way" / "roadmap.yaml"),
            "--segment",
            "e3",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.stderr
    assert out.read_bytes().startswith(PNG)
    bad = runner.invoke(
        app,
        [
            "plot",
            "roadmap",
            str(SAMPLES / "crossing-4way" / "roadmap.yaml"),
            "--segment",
            "zz",
            "-o",
            str(out),
        ],
    )
    assert bad.exit_code == 2


def test_plot_schedule_and_coordination(solved, tmp_path):
    snapshot, result = solved
    for args in (["schedule"], ["coordination", "--pair", "east", "north"]):
        out = tmp_path / f"{args[0]}.svg"
        run = runner.invoke(
            app, ["plot", *args[:1], str(snapshot), str(result), *args[1:], "-o", str(out)]
        )
        assert run.exit_code == 0, run.stderr
        assert out.read_text().lstrip().startswith("<?xml")
    bad = runner.invoke(
        app,
        [
            "plot",
            "coordination",
            str(snapshot),
            str(result),
            "--pair",
            "east",
            "ghost",
            "-o",
            str(tmp_path / "c.png"),
        ],
    )
    assert bad.exit_code == 2 and "ghost" in bad.stderr


def test_plot_trace_frame_and_animation(tmp_path):
    trace = tmp_path / "t.jsonl"
    trace.write_text(
        "".join(
            json.dumps({"t": t / 10, "positions": {"a": [t, -1.5], "b": [20 - t, 1.5]}}) + "\n"
            for t in range(5)
        )
    )
    roadmap = str(SAMPLES / "warehouse" / "roadmap.yaml")
    frame = tmp_path / "f.png"
    assert (
        runner.invoke(
            app, ["plot", "trace", roadmap, str(trace), "--at", "0.2", "-o", str(frame)]
        ).exit_code
        == 0
    )
    assert frame.read_bytes().startswith(PNG)
    gif = tmp_path / "a.gif"
    assert runner.invoke(app, ["plot", "trace", roadmap, str(trace), "-o", str(gif)]).exit_code == 0
    assert gif.read_bytes().startswith(GIF)


def test_bad_picture_suffix_is_a_usage_error(tmp_path):
    result = runner.invoke(
        app,
        ["plot", "roadmap", str(SAMPLES / "merge" / "roadmap.yaml"), "-o", str(tmp_path / "x.jpg")],
    )
    assert result.exit_code == 2
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda c: c.update(vehicles=[c["first"], c["first"]]), "two different AGVs"),
        (lambda c: c.update(first="nobody"), "`first` must be one of"),
        (lambda c: c["windows"].update({c["first"]: [1.0, 2.0, 3.0]}), "at most 2 items"),
        (lambda c: c["windows"].update({c["first"]: [1.0]}), "at least 2 items"),
        (lambda c: c.update(windows={}), "one window for each"),
    ],
)
def test_a_malformed_conflict_is_an_input_error_not_a_crash(solved, tmp_path, change, message):
    # Second sweep of issue 13: a conflict of one AGV twice, a `first` outside it or a window
    # of one or three times crashed `plot schedule` and `plot coordination` (StopIteration,
    # KeyError, ValueError: not enough values to unpack).
    snapshot, out = solved
    data = json.loads(out.read_text())
    pair = data["conflicts"][0]["vehicles"]
    change(data["conflicts"][0])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    for args in (["schedule"], ["coordination", "--pair", *pair]):
        result = runner.invoke(
            app,
            ["plot", args[0], str(snapshot), str(bad), *args[1:], "-o", str(tmp_path / "p.png")],
        )
        assert result.exit_code == 1, result.stderr
        assert "internal error" not in result.stderr
        assert result.stderr.startswith(f"error: {bad}: conflicts[0]")
        assert message in result.stderr


@pytest.mark.filterwarnings("error")  # a warning is what a user would see on stderr
@pytest.mark.parametrize("name", ["a\\b", "{x", "a^_b", "$x$", "x" * 5000])
def test_any_agv_id_is_drawn_as_text(tmp_path, name):
    # Second sweep of issue 13: ids went into mathtext (`$s_{id}(t)$`), so `plot coordination`
    # refused `a\b` or `{x` as "Invalid value for --pair: ParseSyntaxException"; a long id
    # leaked matplotlib's constrained_layout UserWarning (100,000 characters: over a minute).
    snapshot = json.loads((SAMPLES / "crossing-4way" / "two-crossing.json").read_text())
    snapshot["roadmap"] = str(SAMPLES / "crossing-4way" / "roadmap.yaml")
    snapshot["vehicles"][0]["id"] = name
    other = snapshot["vehicles"][1]["id"]
    path, out = tmp_path / "s.json", tmp_path / "r.json"
    path.write_text(json.dumps(snapshot))
    assert runner.invoke(app, ["solve", str(path), "-o", str(out), "-q"]).exit_code == 0
    for args in (["schedule"], ["coordination", "--pair", name, other]):
        picture = tmp_path / "p.svg"
        result = runner.invoke(
            app, ["plot", args[0], str(path), str(out), *args[1:], "-o", str(picture)]
        )
        assert result.exit_code == 0, result.stderr
        assert result.stderr.startswith(f"wrote {picture}"), result.stderr


def test_a_result_of_another_snapshot_is_an_input_error(solved, tmp_path):
    # Second sweep of issue 13: `plot schedule` of a result that schedules an AGV the snapshot
    # does not have was an internal error (ValueError); `plot coordination` called it an
    # invalid --pair (exit 2), as it did a result whose path differs from the snapshot's.
    snapshot, out = solved
    data = json.loads(out.read_text())
    pair = [v["id"] for v in data["vehicles"]][:2]
    ghost = json.loads(json.dumps(data))
    ghost["vehicles"].append({**data["vehicles"][0], "id": "ghost"})
    detour = json.loads(json.dumps(data))
    detour["vehicles"][0]["segments"] = detour["vehicles"][0]["segments"][:-1]
    cases = [
        (ghost, ["schedule"], "the result schedules 'ghost'"),
        (ghost, ["coordination", "--pair", *pair], "the result schedules 'ghost'"),
        (detour, ["coordination", "--pair", *pair], "are not its path in the snapshot"),
    ]
    for data, args, message in cases:
        bad = tmp_path / "other.json"
        bad.write_text(json.dumps(data))
        result = runner.invoke(
            app,
            ["plot", args[0], str(snapshot), str(bad), *args[1:], "-o", str(tmp_path / "p.png")],
        )
        assert result.exit_code == 1, result.stderr
        assert result.stderr.startswith("error: ") and message in result.stderr, result.stderr
        assert "internal error" not in result.stderr


@pytest.mark.filterwarnings("error")  # a warning is what a user would see on stderr
@pytest.mark.parametrize("window", [[0.0, 1e308], [5.0, -1e308], [0.0, 1e30]])
def test_an_absurd_conflict_window_is_drawn_within_the_schedule(solved, tmp_path, window):
    # Second sweep of issue 13: windows are not verified; one of [0, 1e308] leaked numpy
    # overflow warnings from matplotlib's transforms, one of [0, 1e30] took `plot schedule`
    # half a minute. They are clipped to the schedule's time span.
    snapshot, out = solved
    data = json.loads(out.read_text())
    conflict = data["conflicts"][0]
    conflict["windows"][conflict["first"]] = window
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps(data))
    for args in (["schedule"], ["coordination", "--pair", *conflict["vehicles"]]):
        picture = tmp_path / "p.png"
        result = runner.invoke(
            app, ["plot", args[0], str(snapshot), str(odd), *args[1:], "-o", str(picture)]
        )
        assert result.exit_code == 0, result.stderr
        assert result.stderr.startswith(f"wrote {picture}"), result.stderr
        # how long it takes: benchmarks/refusals.py (half a minute once, before the clip)
    result = Result.model_validate(data)
    end = max(v.completion_time for v in result.vehicles)
    for c in result.conflicts:
        for vid in c.windows:
            w0, w1 = clipped_window(c, vid, end)
            assert 0.0 <= w0 <= end and 0.0 <= w1 <= end


@pytest.mark.filterwarnings("error")  # a warning is what a user would see on stderr
def test_an_id_the_font_lacks_draws_without_a_word_on_stderr(tmp_path, caplog):
    # Second sweep of issue 13: an AGV id in Japanese (or 𝔘) gave one "Glyph N missing from
    # font(s) DejaVu Sans" UserWarning per character and draw, and in the coordination plot's
    # mathtext labels one logged "Font 'default' does not have a glyph" line each.
    name = "日本語𝔘"
    snapshot = json.loads((SAMPLES / "crossing-4way" / "two-crossing.json").read_text())
    snapshot["roadmap"] = str(SAMPLES / "crossing-4way" / "roadmap.yaml")
    snapshot["vehicles"][0]["id"] = name
    other = snapshot["vehicles"][1]["id"]
    path, out = tmp_path / "s.json", tmp_path / "r.json"
    path.write_text(json.dumps(snapshot))
    assert runner.invoke(app, ["solve", str(path), "-o", str(out), "-q"]).exit_code == 0
    for args in (["schedule"], ["coordination", "--pair", name, other]):
        picture = tmp_path / "p.png"
        caplog.clear()
        result = runner.invoke(
            app, ["plot", args[0], str(path), str(out), *args[1:], "-o", str(picture)]
        )
        assert result.exit_code == 0, result.stderr
        assert result.stderr.startswith(f"wrote {picture}"), result.stderr
        assert not [r for r in caplog.records if r.levelname == "WARNING"], caplog.text
