"""Two sets of finished cells, matched by id: are their results identical, and what worker time did each take?

For a change that must not alter what a robot computes (new malloc settings, a faster kernel): recompute some
cells into a new folder and compare them with the published store or an earlier reproduce's folder. Cells are
matched by their path below the folder (``ID.json`` or the store's ``ID.json.gz``, in any subfolder such as
``generated/shift/cells``; JSON files that are not cells are passed over); per robot it prints the cells matched, how many have identical results (everything
but timings, code version and fingerprint), and each side's worker seconds (the cells' own ``wall_seconds``):

    git worktree add /tmp/old REV       # the store as published before the change
    python benchmarks/cells_against.py NEW_OUT/cells /tmp/old/docs/results/cells
    python benchmarks/cells_against.py NEW_OUT/generated OLD_OUT/generated

The two sides are different runs: their times are evidence of direction, not a side-by-side ratio.
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from same_figures_faster import _first_difference, _strip  # noqa: E402  (the same notion of "identical")


def cells(root: Path) -> dict[str, Path]:
    """``{path below root without suffix: file}`` of every cell file under ``root``."""
    out = {}
    for p in root.rglob("*.json*"):
        if p.name.endswith(".json.gz"):
            out[str(p.relative_to(root))[: -len(".json.gz")]] = p
        elif p.suffix == ".json":
            out[str(p.relative_to(root).with_suffix(""))] = p
    return out


def read(p: Path) -> dict:
    raw = gzip.decompress(p.read_bytes()) if p.name.endswith(".gz") else p.read_bytes()
    return json.loads(raw)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("new", type=Path)
    ap.add_argument("old", type=Path)
    a = ap.parse_args()
    for d in (a.new, a.old):
        if not d.is_dir():
            print(f"cells_against: {d} is not a folder", file=sys.stderr)
            return 2
    new, old = cells(a.new), cells(a.old)
    rows: dict[str, list] = defaultdict(lambda: [0, 0, 0.0, 0.0, []])  # matched, identical, new s, old s, differing
    unmatched = 0
    for key, p in sorted(new.items()):
        if key not in old:
            unmatched += 1
            continue
        try:
            x, y = read(p), read(old[key])
            if not (isinstance(x, dict) and "cell" in x and "result" in x):  # a data or offline file: not a cell
                continue
            robot = str(x["cell"]["robot"]).rpartition(":")[2]  # a probe's factory path: its name
            diff = _first_difference(_strip(x["result"]), _strip(y["result"]))
            t_new, t_old = float(x.get("wall_seconds") or 0), float(y.get("wall_seconds") or 0)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"cells_against: {p} or {old[key]}: not a cell file ({exc})", file=sys.stderr)
            return 1
        r = rows[robot]
        r[0] += 1
        r[1] += diff is None
        r[2] += t_new
        r[3] += t_old
        if diff is not None:
            r[4].append(f"{key} ({diff})")
    print(f"{'robot':<22}{'cells':>6}{'identical':>10}{'new s':>9}{'old s':>9}")
    total = [0, 0, 0.0, 0.0]
    for robot, r in sorted(rows.items(), key=lambda kv: -kv[1][3]):
        print(f"{robot:<22}{r[0]:>6}{r[1]:>10}{r[2]:>9.0f}{r[3]:>9.0f}")
        total = [t + v for t, v in zip(total, r[:4])]
        for d in r[4][:5]:
            print(f"    differs: {d}")
    print(f"{'all':<22}{total[0]:>6}{total[1]:>10}{total[2]:>9.0f}{total[3]:>9.0f}"
          f"   ({unmatched} new file(s) without a counterpart)")
    return 0 if total[0] == total[1] else 1


if __name__ == "__main__":
    raise SystemExit(main())
