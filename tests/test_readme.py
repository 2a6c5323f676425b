"""The README runs as written, and prints what it says.

- Every ``$ `` line of its ``console`` blocks runs, in order, in a folder holding a copy of the
  samples (as from the root of a clone); a ``text`` block that follows a console block is what
  those commands printed.
- Every ``bash`` block of ``agvcoord`` commands (not the installs, benchmarks or the MQTT
  loop) runs line by line in a fresh folder, as a user pastes it; its ``# `` lines are what
  the line before them printed. A block that reads ``../shared`` runs only where that folder
  is (it is not shipped with agvcoord); every other block needs nothing but the clone.

A sample output matches when its text, whitespace folded, stands in the command's output
(stderr and stdout, in the order printed) with ``...`` standing for any text it leaves out.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import ROOT

README = (ROOT / "README.md").read_text(encoding="utf-8")
#: The width of the terminal the sample outputs were printed in (rich wraps at it).
COLUMNS = "120"
#: Bash blocks that are not run: installs, benchmarks (minutes long, their tables are
#: measurements of their day), and the MQTT publishing loop (it needs a broker).
NOT_RUN = ("pip install", "agvcoord bench", "mosquitto_pub")


@dataclass
class Block:
    lang: str
    text: str
    expected: list[str] = field(default_factory=list)  # text blocks of its output


def blocks() -> list[Block]:
    found: list[Block] = []
    for lang, text in re.findall(r"^```(\w*)\n(.*?)^```", README, flags=re.S | re.M):
        if lang == "text" and found and found[-1].lang == "console":
            found[-1].expected.append(text)
        else:
            found.append(Block(lang, text))
    return found


CONSOLE = [b for b in blocks() if b.lang == "console"]
BASH = [
    b
    for b in blocks()
    if b.lang == "bash" and "agvcoord" in b.text and not any(s in b.text for s in NOT_RUN)
]


def environment() -> dict[str, str]:
    bindir = Path(sys.executable).parent
    path = f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"
    if shutil.which("agvcoord", path=path) is None:
        pytest.skip("the agvcoord script is not installed next to this Python")
    return {**os.environ, "PATH": path, "COLUMNS": COLUMNS, "PYTHONUNBUFFERED": "1"}


def fold(text: str) -> str:
    return " ".join(text.split())


def assert_printed(sample: str, printed: str, where: str) -> None:
    """``sample`` (``...`` for text left out) stands in ``printed``, whitespace folded."""
    pattern = r"\s*".join(
        ".*?".join(re.escape(word) for word in word_run.split("..."))
        for word_run in fold(sample).split(" ")
    )
    assert re.search(pattern, fold(printed), flags=re.S), (
        f"{where}: the README shows\n{sample}\nbut the command printed\n{printed}"
    )


def run(command: str, cwd: Path, env: dict[str, str], *, shell: bool) -> tuple[int, str]:
    proc = subprocess.run(
        ["bash", "-o", "pipefail", "-c", command] if shell else shlex.split(command),
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        check=False,
    )
    assert "Traceback" not in proc.stdout, f"`{command}`:\n{proc.stdout}"
    return proc.returncode, proc.stdout


def clone_folder(tmp_path: Path) -> Path:
    """A folder with what a clone has at its root for these commands: the samples."""
    tmp_path.mkdir(exist_ok=True)
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    return tmp_path


def run_console(block: Block, cwd: Path, env: dict[str, str]) -> None:
    printed = []
    for line in block.text.splitlines():
        if not line.startswith("$ "):
            continue
        command, _, comment = line[2:].partition("#")
        expected = int(m.group(1)) if (m := re.search(r"exits (\d)", comment)) else 0
        code, output = run(command, cwd, env, shell=False)
        assert code == expected, f"`{command}` exited {code}:\n{output}"
        printed.append(output)
    for sample in block.expected:
        assert_printed(sample, "\n".join(printed), "a console block")


def test_readme_has_a_worked_example():
    assert sum(b.text.count("\n$ ") + b.text.startswith("$ ") for b in CONSOLE) >= 4
    assert any(b.expected for b in CONSOLE)


def test_readme_python_example_runs(tmp_path, monkeypatch):
    (code,) = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    monkeypatch.chdir(clone_folder(tmp_path))
    exec(compile(code, "README.md", "exec"), {})


def test_readme_console_blocks_run_in_order_and_print_what_they_show(tmp_path):
    env, cwd = environment(), clone_folder(tmp_path)
    for block in CONSOLE:
        if "simulate samples/warehouse" not in block.text:
            run_console(block, cwd, env)


@pytest.mark.slow
def test_readme_whole_warehouse_simulation_prints_what_it_shows(tmp_path):
    env, cwd = environment(), clone_folder(tmp_path)
    (block,) = [b for b in CONSOLE if "simulate samples/warehouse" in b.text]
    run_console(block, cwd, env)


def pasted_lines(text: str) -> list[tuple[str, list[str]]]:
    """The commands of a bash block as a user pastes them (a line continued by ``\\`` or an
    open quote is one command), each with the ``# `` lines that follow it."""
    commands: list[tuple[str, list[str]]] = []
    pending = ""
    for line in text.splitlines():
        if not pending and line.startswith("#"):
            assert commands, f"a comment before any command: {line}"
            commands[-1][1].append(line.removeprefix("#").strip())
            continue
        pending += line + "\n"
        try:
            shlex.split(pending, comments=True)
        except ValueError:  # an open quote: the command goes on
            continue
        if line.endswith("\\"):
            continue
        commands.append((pending.rstrip("\n"), []))
        pending = ""
    assert not pending, f"an unfinished command: {pending}"
    return commands


@pytest.mark.parametrize(
    "block", BASH, ids=[pasted_lines(b.text)[0][0].split("\n")[0][:60] for b in BASH]
)
def test_readme_bash_blocks_paste_line_by_line(block: Block, tmp_path):
    if "../shared" in block.text and not (ROOT.parent / "shared").is_dir():
        pytest.skip("this block reads ../shared, which is not here")
    env, cwd = environment(), clone_folder(tmp_path / "clone")
    if "../shared" in block.text:
        (tmp_path / "shared").symlink_to(ROOT.parent / "shared")  # beside the clone, as here
    for command, samples in pasted_lines(block.text):
        code, output = run(command, cwd, env, shell=True)
        assert code == 0, f"`{command}` exited {code}:\n{output}"
        if samples:
            assert_printed("\n".join(samples), output, f"`{command}`")


def test_the_fleet_pipeline_needs_nothing_but_the_clone():
    (pipeline,) = [b for b in BASH if "agvcoord export vda5050" in b.text]
    assert "../shared" not in pipeline.text
    assert "samples/" in pipeline.text
