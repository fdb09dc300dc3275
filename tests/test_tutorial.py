"""docs/tutorial.md's Python blocks marked ``<!-- runnable -->`` run as written, in order, in one namespace
(like a notebook), on the embedded generated household (no data configured, so no download)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

TUTORIAL = Path(__file__).resolve().parent.parent / "docs" / "tutorial.md"


def runnable_blocks(text: str) -> list[str]:
    return re.findall(r"^<!-- runnable -->\n```python\n(.*?)^```", text, flags=re.S | re.M)


def test_tutorial_has_runnable_blocks():
    blocks = runnable_blocks(TUTORIAL.read_text(encoding="utf-8"))
    assert len(blocks) >= 4, "docs/tutorial.md lost its runnable Python blocks"
    assert any("initiative.run(" in b for b in blocks) and any("load_results(" in b for b in blocks)


@pytest.mark.slow
def test_tutorial_python_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("INITIATIVE_DATA", raising=False)
    monkeypatch.setenv("INITIATIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__tutorial__"}
    for n, block in enumerate(runnable_blocks(TUTORIAL.read_text(encoding="utf-8")), start=1):
        try:
            exec(compile(block, f"docs/tutorial.md (runnable block {n})", "exec"), namespace)
        except Exception as exc:  # name the block, so the failure points at the document
            pytest.fail(f"docs/tutorial.md runnable block {n} failed: {type(exc).__name__}: {exc}")
    out = capsys.readouterr().out
    assert "| g0000" in out and "mean (one household: no std)" in out  # one household: no "± 0.0"
    assert (tmp_path / "runs" / "markov" / "results.json").is_file()
    assert (tmp_path / "runs" / "yesterday" / "ledgers" / "g0000.jsonl.gz").is_file()
    assert (tmp_path / "markov-day5.html").stat().st_size > 1_000_000 and (tmp_path / "compare.png").is_file()
