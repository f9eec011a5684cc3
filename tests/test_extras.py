"""A missing optional library is a clear refusal (exit 2) naming the extra that installs it,
with nothing written: not ``unexpected error: ModuleNotFoundError``, exit 1."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from mavplan.cli import main

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    ("fmt", "module"), [("png", "matplotlib"), ("html", "plotly"), ("kml", "simplekml")]
)
def test_a_picture_format_without_its_library_names_the_plot_extra(
    tmp_path, monkeypatch, capsys, fmt, module
):
    monkeypatch.setitem(sys.modules, module, None)  # "import matplotlib" now raises ImportError
    out = tmp_path / "out"
    status = main(
        ["plan", str(ROOT / "missions" / "paper-case-1.yaml"), "-o", str(out), "--formats",
         f"plan,{fmt}"]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2
    assert f"needs {module}, which is not installed: pip install \"mavplan[plot]\"" in err
    assert f"--formats {fmt}" in err
    assert not out.exists() or list(out.iterdir()) == [], "nothing written"


def test_batch_without_dask_names_the_batch_extra_and_writes_nothing(tmp_path, monkeypatch, capsys):
    (tmp_path / "m.jsonl").write_text(
        '{"scenario": "%s"}\n' % (ROOT / "missions" / "paper-case-1.yaml")
    )
    monkeypatch.setitem(sys.modules, "distributed", None)
    out = tmp_path / "out"
    status = main(["batch", str(tmp_path / "m.jsonl"), "-o", str(out)])
    assert status == 2
    assert 'mavplan batch: needs distributed, which is not installed: pip install "mavplan[batch]"' in (
        capsys.readouterr().err
    )
    assert not (out / "batch.jsonl").exists()
