"""``initiative explain RUN_DIR``: why the robot missed the planned moves the person did as-is."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import InitiativeError  # not a usage error: exit 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "explain",
        help="why a run's robot missed the moves the person did as-is (recall break-down)",
        description="Read RUN_DIR/results.json (from `initiative run`) and print, per household, how many of the "
        "planned moves done as-is (the false negatives) fall under each miss reason, with the share of the object's "
        "first moves of the day in brackets. Reasons: docs/gap.md, 'Where recall goes'.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a directory with results.json, or the file itself")
    p.set_defaults(func=main)


def load_results(path: str) -> tuple[Path, dict]:
    p = Path(path)
    f = p / "results.json" if p.is_dir() else p
    if not f.is_file():
        raise InitiativeError(f"{f}: no results.json here (run `initiative run ... --out {path}` first)")
    try:
        res = json.loads(f.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InitiativeError(f"{f}: not a readable results file ({exc})") from None
    if not isinstance(res, dict) or not isinstance(res.get("households"), dict):
        raise InitiativeError(f"{f}: field 'households' missing; not a results.json of `initiative run`")
    return f, res


def miss_table(res: dict) -> str:
    """Rows: reasons; columns: households, each 'count (first-of-day count)' and the share of as-is moves."""
    hh = res["households"]
    reasons: dict[str, int] = {}
    for h in hh.values():
        for r, n in (h.get("missed_by_reason") or {}).items():
            reasons[r] = reasons.get(r, 0) + int(n)
    order = sorted(reasons, key=lambda r: -reasons[r])
    keys = list(hh)
    head = f"{'reason':26s}" + "".join(f" {k:>22s}" for k in keys) + f" {'all':>8s}"
    lines = [head, "-" * len(head)]
    total_all = sum(reasons.values())
    for r in order:
        cells = []
        for k in keys:
            h = hh[k]
            n = int((h.get("missed_by_reason") or {}).get(r, 0))
            f = int((h.get("missed_first_of_day_by_reason") or {}).get(r, 0))
            tot = max(1, int(h.get("counts", {}).get("as_is", 0)))
            cells.append(f" {n:>6d} ({f:>5d}) {100.0 * n / tot:5.1f}%")
        lines.append(f"{r:26s}" + "".join(cells) + f" {100.0 * reasons[r] / max(1, total_all):7.1f}%")
    tot_cells = []
    for k in keys:
        h = hh[k]
        n = sum(int(v) for v in (h.get("missed_by_reason") or {}).values())
        f = sum(int(v) for v in (h.get("missed_first_of_day_by_reason") or {}).values())
        tot_cells.append(f" {n:>6d} ({f:>5d}) {'':6s}")
    lines.append("-" * len(head))
    lines.append(f"{'as-is moves (first of day)':26s}" + "".join(tot_cells))
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    f, res = load_results(args.run_dir)
    hh = res["households"]
    if not any("missed_by_reason" in h for h in hh.values()):
        raise InitiativeError(f"{f}: no miss reasons recorded (field 'missed_by_reason'; results from an older version)")
    cfg = res.get("config", {})
    print(f"{f}: robot={cfg.get('robot')} user={cfg.get('user')}  "
          + "  ".join(f"{k}: recall {h.get('recall', 0):.3f}" for k, h in hh.items()))
    print("planned moves done as-is, by why the robot missed them: count (of which an object's first move of the "
          "day) and share of the household's as-is moves")
    print(miss_table(res))
    return 0
