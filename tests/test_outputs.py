"""Writing outputs: never onto an input, through special files and symlinks, no stale temps.

Issue 13, items 2 and 3 and the stale temporaries of item 10. Tests that would replace a
device or ``/dev/stdout`` on a writer that renames a temporary onto it first make such a
rename impossible, so they fail harmlessly there instead of destroying the machine's files.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT, SAMPLES
from typer.testing import CliRunner

from agvcoord.cli import app
from agvcoord.errors import AgvcoordError
from agvcoord.io.disk import write_atomic

runner = CliRunner()

RING = "type octile\nheight 3\nwidth 3\nmap\n...\n.@.\n...\n"


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args])


def snapshot_of(root: Path) -> dict[str, tuple[str, bytes | str]]:
    """Every entry under ``root``: its kind and its bytes (or where a link points)."""
    out: dict[str, tuple[str, bytes | str]] = {}
    for path in sorted(root.rglob("*")):
        name = str(path.relative_to(root))
        if path.is_symlink():
            out[name] = ("link", os.readlink(path))
        elif path.is_file():
            out[name] = ("file", path.read_bytes())
        else:
            out[name] = ("other", "")
    return out


@pytest.fixture
def job(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A scratch folder with the crossing sample, a simulation job and a grid map; the cwd."""
    shutil.copytree(SAMPLES / "crossing-4way", tmp_path, dirs_exist_ok=True)
    shutil.copy(SAMPLES / "warehouse" / "roadmap.yaml", tmp_path / "warehouse.yaml")
    shutil.copy(SAMPLES / "warehouse" / "tasks.yaml", tmp_path / "tasks.yaml")
    (tmp_path / "ring.map").write_text(RING, encoding="utf-8")
    (tmp_path / "sectors.yaml").write_text("sectors: []\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --- item 2: an output that is an input of the same command is refused -----------------------

CLOBBERING = {
    "precompute onto its roadmap": ["precompute", "roadmap.yaml", "-o", "roadmap.yaml"],
    "precompute onto ./roadmap": ["precompute", "roadmap.yaml", "-o", "./roadmap.yaml"],
    "precompute onto its sectors": [
        "precompute",
        "roadmap.yaml",
        "--sectors",
        "sectors.yaml",
        "-o",
        "sectors.yaml",
    ],
    "solve onto its snapshot": ["solve", "two-crossing.json", "-o", "two-crossing.json"],
    "solve onto the snapshot's roadmap": ["solve", "two-crossing.json", "-o", "roadmap.yaml"],
    "solve onto --roadmap": [
        "solve",
        "two-crossing.json",
        "-r",
        "roadmap.yaml",
        "-o",
        "../" + "{dir}/roadmap.yaml",
    ],
    "solve --table onto its snapshot": [
        "solve",
        "two-crossing.json",
        "--table",
        "-o",
        "two-crossing.json",
    ],
    "simulate summary onto its tasks": [
        "simulate",
        "warehouse.yaml",
        "tasks.yaml",
        "-o",
        "tasks.yaml",
    ],
    "simulate trace onto its roadmap": [
        "simulate",
        "warehouse.yaml",
        "tasks.yaml",
        "--trace",
        "warehouse.yaml",
        "-o",
        "summary.json",
    ],
    "simulate trace and summary one file": [
        "simulate",
        "warehouse.yaml",
        "tasks.yaml",
        "--trace",
        "out.json",
        "-o",
        "out.json",
    ],
    "simulate trace and summary both stdout": [
        "simulate",
        "warehouse.yaml",
        "tasks.yaml",
        "--trace",
        "-",
    ],
    "import onto its source": ["import", "movingai", "ring.map", "-o", "ring.map"],
    "plot schedule onto its result": [
        "plot",
        "schedule",
        "two-crossing.json",
        "result.png",
        "-o",
        "result.png",
    ],
}


@pytest.mark.parametrize("args", CLOBBERING.values(), ids=CLOBBERING.keys())
def test_an_output_onto_an_input_is_refused_and_nothing_is_written(
    job: Path, args: list[str]
) -> None:
    if "plot" in args:
        solved = run("solve", "two-crossing.json", "-o", "result.png", "-q")
        assert solved.exit_code == 0, solved.stderr
    args = [a.replace("{dir}", job.name) for a in args]
    before = snapshot_of(job)
    result = run(*args)
    assert result.exit_code == 1, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "same file" in lines[0] or "both go to standard output" in lines[0]
    assert result.stdout == ""
    assert snapshot_of(job) == before, "a file was written or changed"


def test_an_output_linked_to_an_input_is_refused(job: Path) -> None:
    """A symlink or a hard link to the roadmap is the roadmap."""
    os.symlink("roadmap.yaml", job / "soft.json")
    os.link(job / "roadmap.yaml", job / "hard.json")
    before = snapshot_of(job)
    for output in ("soft.json", "hard.json", str(job / "roadmap.yaml")):
        result = run("precompute", "roadmap.yaml", "-o", output)
        assert result.exit_code == 1, result.stderr
        assert "same file" in result.stderr and "roadmap.yaml" in result.stderr
    assert snapshot_of(job) == before


def test_precompute_default_cache_beside_the_roadmap_is_still_written(job: Path) -> None:
    result = run("precompute", "roadmap.yaml", "-q")
    assert result.exit_code == 0, result.stderr
    assert (job / "roadmap.agvcache.json").is_file()
    # and solving with it, onto a new file, is fine
    result = run("solve", "two-crossing.json", "-o", "two-crossing.result.json", "-q")
    assert result.exit_code == 0, result.stderr


def test_solve_onto_the_cache_it_reads_is_refused(job: Path) -> None:
    assert run("precompute", "roadmap.yaml", "-q").exit_code == 0
    before = snapshot_of(job)
    for extra in ([], ["--cache", "roadmap.agvcache.json"]):
        result = run("solve", "two-crossing.json", *extra, "-o", "roadmap.agvcache.json")
        assert result.exit_code == 1, result.stderr
        assert "same file" in result.stderr
    assert snapshot_of(job) == before


#: The tests that write to this machine's own /dev/null need it to be one. Old versions of
#: agvcoord, run as root (another checkout's tests, say), replaced it with a regular file.
needs_dev_null = pytest.mark.skipif(
    not stat.S_ISCHR(os.stat("/dev/null").st_mode),
    reason="this machine's /dev/null is not a character device: something replaced it",
)


@needs_dev_null
def test_check_outputs_lets_devices_and_distinct_files_through(tmp_path: Path) -> None:
    from agvcoord.io.disk import check_outputs

    (tmp_path / "in.yaml").write_text("x: 1\n")
    check_outputs({"--output": "/dev/null", "--trace": "/dev/null"}, {"roadmap": "/dev/null"})
    check_outputs({"--output": tmp_path / "new.json"}, {"roadmap": tmp_path / "in.yaml"})
    check_outputs({"--output": "-"}, {"snapshot": "-"})  # stdout is not stdin
    with pytest.raises(AgvcoordError, match="same file"):
        check_outputs(
            {"--output": tmp_path / "a.json", "--trace": tmp_path / "x" / ".." / "a.json"}
        )


# --- item 3: special files and symlinks are written through ---------------------------------


@pytest.fixture
def no_rename(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make a temporary-and-rename write impossible, so that a writer using one fails here
    instead of replacing a device or a link of the machine."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("a special file must not be replaced by a rename")

    monkeypatch.setattr(os, "replace", refuse)
    monkeypatch.setattr(os, "rename", refuse)
    monkeypatch.setattr(tempfile, "mkstemp", refuse)


def test_a_fifo_gets_the_bytes_and_stays_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []

    def read() -> None:
        with open(fifo, "rb") as handle:
            received.append(handle.read())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    write_atomic(fifo, '{"status": "optimal"}\n')
    reader.join(timeout=30)
    assert not reader.is_alive(), "the reader never got the data: the FIFO was replaced"
    assert received == [b'{"status": "optimal"}\n']
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def test_a_symlink_stays_a_link_and_its_target_gets_the_content(tmp_path: Path) -> None:
    (tmp_path / "store").mkdir()
    (tmp_path / "work").mkdir()
    real = tmp_path / "store" / "result.json"
    real.write_text("old\n")
    link = tmp_path / "work" / "result.json"
    os.symlink("../store/result.json", link)
    write_atomic(link, "new\n")
    assert link.is_symlink() and os.readlink(link) == "../store/result.json"
    assert real.read_text() == "new\n"
    # a dangling link creates the file it names
    os.symlink("../store/later.json", tmp_path / "work" / "later.json")
    write_atomic(tmp_path / "work" / "later.json", b"bytes\n")
    assert (tmp_path / "work" / "later.json").is_symlink()
    assert (tmp_path / "store" / "later.json").read_bytes() == b"bytes\n"
    assert sorted(p.name for p in (tmp_path / "work").iterdir()) == ["later.json", "result.json"]
    assert sorted(p.name for p in (tmp_path / "store").iterdir()) == ["later.json", "result.json"]


@needs_dev_null
def test_dev_null_and_dev_stdout_are_written_through(
    no_rename: None, capsys: pytest.CaptureFixture[str]
) -> None:
    write_atomic("/dev/null", "discarded\n")
    write_atomic("/dev/null", b"discarded\n")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    write_atomic("/dev/stdout", "to stdout\n")
    assert capsys.readouterr().out == "to stdout\n"


@pytest.mark.skipif(not hasattr(os, "mknod") or os.geteuid() != 0, reason="mknod needs root")
def test_a_character_device_stays_one_through_the_cli(tmp_path: Path) -> None:
    device = tmp_path / "null"
    try:
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # /dev/null's numbers
    except PermissionError:
        pytest.skip("no permission to make a device here")
    shutil.copy(SAMPLES / "crossing-4way" / "roadmap.yaml", tmp_path / "roadmap.yaml")
    result = run("precompute", tmp_path / "roadmap.yaml", "-o", device, "-q")
    assert result.exit_code == 0, result.stderr
    assert stat.S_ISCHR(os.lstat(device).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null", "roadmap.yaml"]


@needs_dev_null
def test_solve_to_dev_null_through_the_cli(job: Path, no_rename: None) -> None:
    result = run("solve", "two-crossing.json", "-o", "/dev/null", "-q")
    assert result.exit_code == 0, result.stderr
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_simulate_trace_through_a_symlink(job: Path) -> None:
    (job / "traces").mkdir()
    (job / "traces" / "run.jsonl").write_text("old\n")
    os.symlink("traces/run.jsonl", job / "run.jsonl")
    result = run(
        "simulate",
        "warehouse.yaml",
        "tasks.yaml",
        "--agvs",
        "2",
        "--random-tasks",
        "2",
        "--trace",
        "run.jsonl",
        "-o",
        "summary.json",
        "-q",
    )
    assert result.exit_code == 0, result.stderr
    assert (job / "run.jsonl").is_symlink()
    lines = (job / "traces" / "run.jsonl").read_text().splitlines()
    assert len(lines) > 10 and lines[0].startswith('{"t"')
    assert not list(job.rglob(".*.tmp"))


def test_open_output_writes_a_fifo_piece_by_piece(tmp_path: Path) -> None:
    from agvcoord.io.disk import open_output

    fifo = tmp_path / "trace"
    os.mkfifo(fifo)
    received: list[bytes] = []

    def read() -> None:
        with open(fifo, "rb") as handle:
            received.append(handle.read())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    with open_output(fifo) as handle:
        for k in range(3):
            handle.write(f"line {k}\n")
    reader.join(timeout=30)
    assert received == [b"line 0\nline 1\nline 2\n"]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_every_writer_of_the_package_goes_through_disk() -> None:
    """No module but io/disk.py opens a file for writing or renames one into place."""
    writing = re.compile(
        r"\.write_text\(|\.write_bytes\(|\.open\(\s*['\"][wax]|\bopen\([^)]*['\"][wax]b?['\"]"
        r"|\.replace\(\s*\w+\s*\)|os\.replace|os\.rename|savefig\(\s*(?!buffer)"
    )
    offenders = []
    for path in sorted((ROOT / "agvcoord").rglob("*.py")):
        if path.relative_to(ROOT).as_posix() == "agvcoord/io/disk.py":
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if writing.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert offenders == []


# --- item 10: stale temporaries of killed writers are removed by the next write --------------

_HANGING_WRITER = """
import os, sys, time
os.fsync = lambda fd: time.sleep(3600)
from agvcoord.io.disk import write_atomic
write_atomic(sys.argv[1], "never lands\\n" * 100)
"""


def _start_hanging_writer(target: Path) -> subprocess.Popen[bytes]:
    """A writer stopped after creating its temporary, as `precompute` is when killed."""
    proc = subprocess.Popen([sys.executable, "-c", _HANGING_WRITER, str(target)], cwd=ROOT)
    deadline = time.monotonic() + 60
    while not list(target.parent.glob(f".{target.name}.*.tmp")):
        assert proc.poll() is None, "the writer ended early"
        assert time.monotonic() < deadline, "the writer never made its temporary"
        time.sleep(0.05)
    return proc


def test_a_killed_writers_temporary_is_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "roadmap.agvcache.json"
    proc = _start_hanging_writer(target)
    proc.kill()  # kill -9
    proc.wait()
    assert len(list(tmp_path.glob(".*.tmp"))) == 1
    (tmp_path / ".notes.json.1.abc.tmp").write_text("another file's, and not ours\n")
    write_atomic(target, "whole\n")
    assert target.read_text() == "whole\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        ".notes.json.1.abc.tmp",
        "roadmap.agvcache.json",
    ]


def test_a_live_writers_temporary_is_kept(tmp_path: Path) -> None:
    target = tmp_path / "shared.json"
    proc = _start_hanging_writer(target)
    try:
        write_atomic(target, "mine\n")
        assert len(list(tmp_path.glob(".shared.json.*.tmp"))) == 1, "a live writer's temp went"
    finally:
        proc.kill()
        proc.wait()
    write_atomic(target, "mine again\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shared.json"]


def test_an_old_unlocked_temporary_is_removed_even_when_its_pid_is_reused(
    tmp_path: Path,
) -> None:
    """A pid can be taken by another process; a temporary nobody holds for long is stale."""
    target = tmp_path / "out.json"
    old = tmp_path / f".out.json.{os.getpid()}.zzzzzzzz.tmp"
    old.write_text("left behind\n")
    fresh = tmp_path / f".out.json.{os.getpid()}.yyyyyyyy.tmp"
    fresh.write_text("just made, by a writer about to lock it\n")
    an_hour_ago = time.time() - 3600
    os.utime(old, (an_hour_ago, an_hour_ago))
    write_atomic(target, "x\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == [fresh.name, "out.json"]


def test_schema_write_onto_a_file_is_an_input_error_not_a_crash(tmp_path: Path) -> None:
    # Second sweep of issue 13: `schema --write FILE` crashed with FileExistsError.
    in_the_way = tmp_path / "schemas"
    in_the_way.write_text("keep me")
    result = run("schema", "--write", in_the_way)
    assert result.exit_code == 1
    assert "internal error" not in result.stderr
    assert result.stderr.startswith(f"error: {in_the_way}: cannot make the folder")
    assert in_the_way.read_text() == "keep me"
