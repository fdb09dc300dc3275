"""scripts/publish.py: the README's headline tables are recomputed from one reproduce's results.csv; published
as they stand, the committed results give back the committed README byte for byte."""

from __future__ import annotations

import csv
import importlib.util
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("publish", ROOT / "scripts" / "publish.py")
publish = importlib.util.module_from_spec(spec)
spec.loader.exec_module(publish)


def _rows(path: Path) -> list[dict]:
    rows = list(csv.DictReader(path.open(encoding="utf-8")))
    for r in rows:
        r["seed"] = int(r.get("seed") or 0)
    return rows


def test_the_committed_report_gives_back_the_committed_readme():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    report = (ROOT / "docs" / "results" / "report.md").read_text(encoding="utf-8")
    assert publish.update_readme(readme, _rows(ROOT / "docs" / "results" / "results.csv"), report) == readme


def test_a_changed_figure_and_version_reach_the_readme():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    rows = _rows(ROOT / "docs" / "results" / "results.csv")
    for r in rows:
        if r["experiment"] == "paper_table2" and r["robot"] == "oracle" and r["user"] == "scripted":
            r["net_saved_pct"] = "60"
    report = "- code version: 9.9.9+gabc; data version: d-v9\n"
    new = publish.update_readme(readme, rows, report)
    assert "| Oracle | 60.0 | 8.8 |" in new and "Data `d-v9`, code `9.9.9+gabc`" in new


def test_a_readme_row_without_a_mapping_is_an_error():
    readme = (ROOT / "README.md").read_text(encoding="utf-8").replace("| FreMEn |", "| FreMEn 2 |", 1)
    with pytest.raises(publish.PublishError, match="FreMEn 2"):
        publish.update_readme(readme, _rows(ROOT / "docs" / "results" / "results.csv"),
                              (ROOT / "docs" / "results" / "report.md").read_text(encoding="utf-8"))


def test_publish_writes_report_cells_and_readme(tmp_path, monkeypatch):
    src = tmp_path / "report"
    shutil.copytree(ROOT / "docs" / "results", src, ignore=shutil.ignore_patterns("cells", "beyond", "generated"))
    (src / "cells").mkdir()
    (src / "cells" / "abc.json").write_text('{"cell": 1}')
    dest, readme = tmp_path / "docs_results", tmp_path / "README.md"
    (dest / "figures").mkdir(parents=True)
    readme.write_text((ROOT / "README.md").read_text(encoding="utf-8"), encoding="utf-8")
    monkeypatch.setattr(publish, "DEST", dest)
    monkeypatch.setattr(publish, "README", readme)
    protocols = tmp_path / "protocols.md"
    protocols.write_text((ROOT / "docs" / "protocols.md").read_text(encoding="utf-8"), encoding="utf-8")
    monkeypatch.setattr(publish, "PROTOCOLS", protocols)
    lines = publish.publish(src)
    assert (dest / "cells" / "abc.json.gz").is_file() and "1 closed-loop cells" in (dest / "cells" / "README.md").read_text()
    assert (dest / "report.md").read_text() == (src / "report.md").read_text()
    assert readme.read_text() == (ROOT / "README.md").read_text(encoding="utf-8")
    assert any("1 written" in x for x in lines) and any("robot moves kept" in x for x in lines)
    assert protocols.read_text() == (ROOT / "docs" / "protocols.md").read_text(encoding="utf-8")
    assert publish.main([str(tmp_path / "nowhere")]) == 2


def test_the_committed_report_gives_back_the_protocols_page_and_a_new_one_reaches_it():
    text = (ROOT / "docs" / "protocols.md").read_text(encoding="utf-8")
    report = (ROOT / "docs" / "results" / "report.md").read_text(encoding="utf-8")
    rows = _rows(ROOT / "docs" / "results" / "results.csv")
    assert publish.update_protocols(text, rows, report) == text
    sweeps = {"paper_table2": [{"robot": "oracle", "user": "scripted", "seed": 0,
                                "households": {h: {"counts": {"robot_moves": n}} for h, n in
                                               (("A", 1234), ("B", 5), ("C", 60000))}}]}
    import re

    version = re.search(r"\+g[0-9a-f]{12}", report).group(0)  # the committed report's code version
    report2 = report.replace("Cause (nopa): ", "Cause (nopa): NEW ").replace(version, "+gabcdef012345")
    new = publish.update_protocols(text, rows, report2, sweeps)
    assert "| Oracle | 51.3 / 8.8 / 0.651 | 51.3 ± 0.0 / 8.8 ± 1.9 / 0.651 ± 0.006 | 1,234 / 5 / 60,000 |" in new
    assert "- **nopa**: NEW measured chain" in new and "(code `abcdef0`)" in new


def test_the_generated_part_is_published_from_the_reproduces_generated_md(tmp_path, monkeypatch):
    src = tmp_path / "report"
    shutil.copytree(ROOT / "docs" / "results", src, ignore=shutil.ignore_patterns("cells", "beyond", "generated"))
    (src / "cells").mkdir()
    (src / "cells" / "abc.json").write_text('{"cell": 1}')
    report = (src / "report.md").read_text(encoding="utf-8")
    report = report.replace("--reuse docs/results/cells`", "--reuse docs/results/cells --generated 20`", 1)
    (src / "report.md").write_text(report, encoding="utf-8")
    (src / "generated.md").write_text(publish.GENERATED_HEADING + "\n\nHouseholds from seed 9000.\n\n"
                                      "![shift](figures/routine_shift.png)\n", encoding="utf-8")
    dest, readme, protocols = tmp_path / "docs_results", tmp_path / "README.md", tmp_path / "protocols.md"
    (dest / "figures").mkdir(parents=True)
    (dest / "generated" / "figures").mkdir(parents=True)
    (dest / "generated" / "figures" / "old.png").write_bytes(b"0.2")  # a stale figure of an older part
    readme.write_text((ROOT / "README.md").read_text(encoding="utf-8"), encoding="utf-8")
    protocols.write_text((ROOT / "docs" / "protocols.md").read_text(encoding="utf-8"), encoding="utf-8")
    for name, value in (("DEST", dest), ("README", readme), ("PROTOCOLS", protocols)):
        monkeypatch.setattr(publish, name, value)
    publish.publish(src)
    page = (dest / "generated" / "report.md").read_text(encoding="utf-8")
    assert page.startswith("# Generated households (held-out seeds)\n") and "--generated 20" in page
    assert "Households from seed 9000." in page and "](../figures/routine_shift.png)" in page
    assert not (dest / "generated" / "figures").exists()
    # a generated part beside a report whose command ran no --generated is refused, naming why
    with pytest.raises(publish.PublishError, match="same reproduce"):
        publish.generated_page(publish.GENERATED_HEADING + "\n", "- command: `initiative reproduce`\n"
                               "- code version: 1; data version: d\n")
    with pytest.raises(publish.PublishError, match="does not start"):
        publish.generated_page("# something else\n", report)
