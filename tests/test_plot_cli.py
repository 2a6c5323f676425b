"""`agvcoord plot ...` from the command line: files written, exit codes, bad suffixes."""

from __future__ import annotations

import json

import pytest
from conftest import SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app

runner = CliRunner()
PNG, GIF = b"\x89PNG\r\n\x1a\n", b"GIF8"


@pytest.fixture
def solved(tmp_path):
    out = tmp_path / "r.json"
    assert (
        runner.invoke(
            app,
            ["solve", str(SAMPLES / "crossing-4way" / "two-crossing.json"), "-o", str(out), "-q"],
        ).exit_code
        == 0
    )
    return SAMPLES / "crossing-4way" / "two-crossing.json", out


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
