"""The README's worked example runs as written: every `$ ` line of its console blocks."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```console\n(.*?)```", README, flags=re.S)
COMMANDS = [line[2:] for block in BLOCKS for line in block.splitlines() if line.startswith("$ ")]


def test_readme_has_a_worked_example():
    assert len(COMMANDS) >= 4


def test_readme_python_example_runs(tmp_path, monkeypatch):
    (code,) = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})


def test_readme_commands_run_in_order(tmp_path):
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    bindir = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"}
    if shutil.which("agvcoord", path=env["PATH"]) is None:
        pytest.skip("the agvcoord script is not installed next to this Python")
    for command in COMMANDS:
        line, _, comment = command.partition("#")
        expected = int(m.group(1)) if (m := re.search(r"exits (\d)", comment)) else 0
        proc = subprocess.run(
            shlex.split(line), cwd=tmp_path, env=env, capture_output=True, text=True, check=False
        )
        assert proc.returncode == expected, f"`{command}` exited {proc.returncode}:\n{proc.stderr}"
        assert "Traceback" not in proc.stderr
