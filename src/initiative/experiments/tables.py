"""Tables like the paper's: one row per method (or household), mean ± std across households."""

from __future__ import annotations

from typing import Mapping, Sequence

from ..metrics import fmt_pm

COLUMNS = (("net_saved_pct", "Net Saved (%) ↑", True), ("perturbed_pct", "Perturbed (%) ↓", True),
           ("f1", "F1 ↑", False))


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = lambda cells: "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), sep, *[line(r) for r in rows]])


def run_table(results: Mapping) -> str:
    """Per-household rows and a mean ± std row, for one run."""
    header = ["Household", *[c[1] for c in COLUMNS], "Precision", "Recall", "Robot moves", "Rejected", "Undo"]
    rows = []
    for key, h in results["households"].items():
        c = h["counts"]
        rows.append([key, f"{h['net_saved_pct']:.1f}", f"{h['perturbed_pct']:.1f}", f"{h['f1']:.3f}",
                     f"{h['precision']:.3f}", f"{h['recall']:.3f}", str(c["robot_moves"]), str(c["rejected"]),
                     str(c["undo"])])
    s = results["summary"]
    if len(results["households"]) == 1:  # one household has no spread: a "± 0.0" would claim one
        from ..report.view import MEAN_ONE

        rows.append([MEAN_ONE, *[f"{s[k]['mean']:.1f}" if pct else f"{s[k]['mean']:.3f}" for k, _, pct in COLUMNS],
                     f"{s['precision']['mean']:.3f}", f"{s['recall']['mean']:.3f}", "", "", ""])
    else:
        rows.append(["mean ± std", *[fmt_pm(s[k]["mean"], s[k]["std"], pct) for k, _, pct in COLUMNS],
                     fmt_pm(s["precision"]["mean"], s["precision"]["std"], False),
                     fmt_pm(s["recall"]["mean"], s["recall"]["std"], False), "", "", ""])
    return markdown_table(header, rows)


def method_row(name: str, summary: Mapping) -> list[str]:
    return [name, *[fmt_pm(summary[k]["mean"], summary[k]["std"], pct) for k, _, pct in COLUMNS]]
