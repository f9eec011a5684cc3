"""docs/python-api.md runs as written: every fenced Python block, in order, in one namespace,
from a copy of the repository's missions (so ``out/`` lands in a temporary folder), against
the real libraries and the built-in simulated vehicle."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "python-api.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


@pytest.mark.slow
def test_the_python_api_page_runs_as_written(tmp_path, monkeypatch, capsys):
    shutil.copytree(ROOT / "missions", tmp_path / "missions")
    monkeypatch.chdir(tmp_path)
    blocks = python_blocks(PAGE.read_text())
    assert len(blocks) >= 3
    namespace: dict = {}
    for number, block in enumerate(blocks, start=1):
        exec(compile(block, f"{PAGE.name} block {number}", "exec"), namespace)  # noqa: S102
    printed = capsys.readouterr().out
    assert "order-1043: refused: goal.position:" in printed
    assert (tmp_path / "out" / "dispatch" / "order-1041.plan").is_file()
