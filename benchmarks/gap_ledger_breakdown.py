"""Where a paper-protocol run's perturbing lines come from, read from its ledger (docs/gap-harness.md, household B).

Reads ``RUN/ledgers/KEY.jsonl.gz`` of an ``initiative run`` folder and prints, over the evaluated days:

- the person's skips at an *intermediate* destination (the person moves the object on within the same tick),
  what the object's next line in that tick was tagged, and whether each such (object, destination) pair had been
  the net destination of one of the person's ticks on an earlier day (what a robot observing per-tick net moves
  could have learned it from);
- the robot's superseded moves: how many the robot follows with a move of the object straight back, and which
  branch (current goal, upcoming goal) made each move and the one that superseded it:

    initiative run --robot gap --robot-opt preset=harness --households B --out run-B
    PYTHONPATH=src python benchmarks/gap_ledger_breakdown.py run-B --household B

It only reads the ledger; nothing is run.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict


def breakdown(days: dict[int, dict]) -> dict[str, Counter]:
    skips, churn, pairs = Counter(), Counter(), Counter()
    seen_net: set[tuple[int, int]] = set()  # (object, destination) some earlier tick of the person ended at
    for _, rec in sorted(days.items()):
        led = rec["ledger"]
        entries, outcomes = led.get("entries", []), led.get("outcomes", [])
        if rec.get("evaluated"):
            # the person's lines in script order: a tick's skips are recorded as they are tagged, its executed
            # lines after every line of the tick is tagged, so the ledger's own order is not the script's
            lines = sorted((u for u in entries if u["actor"] == "user"), key=lambda u: u["plan_index"])
            for i, e in enumerate(lines):
                if e["kind"] != "skipped":
                    continue
                skips["skipped lines"] += 1
                later = [u for u in lines[i + 1:] if u["obj"] == e["obj"] and u["t"] == e["t"]]
                if not later:
                    continue
                skips["at an intermediate destination"] += 1
                skips[f"  next line of the object: {outcomes[later[0]['plan_index']]}"] += 1
                skips["  pair a net destination on an earlier day" if (e["obj"], e["dst"]) in seen_net
                      else "  pair never a net destination before"] += 1
            by_obj: dict[int, list[dict]] = defaultdict(list)
            for m in led.get("robot_moves", []):
                by_obj[m["obj"]].append(m)
            for moves in by_obj.values():
                for a, b in zip(moves, moves[1:]):
                    if a["fate"] != "superseded":
                        continue
                    churn["superseded robot moves"] += 1
                    churn["  next robot move in the same tick" if b["t"] == a["t"] else "  next on a later tick"] += 1
                    if b["dst"] == a["src"]:
                        churn["  next takes the object straight back"] += 1
                    pairs[f"{a['tag']} superseded by {b['tag']}"] += 1
        last: dict[tuple[int, int], int] = {}  # the person's net destination per (tick, object) of this day
        for e in entries:
            if e["actor"] == "user" and e["kind"] in ("as_is", "corrected"):
                last[(e["t"], e["obj"])] = e["dst"]
        seen_net.update((o, d) for (_t, o), d in last.items())
    return {"skips": skips, "churn": churn, "branches": pairs}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="an `initiative run` output folder (with ledgers/)")
    ap.add_argument("--household", default="B")
    args = ap.parse_args()
    from initiative.errors import InitiativeError
    from initiative.report.store import read_ledgers

    try:
        found = read_ledgers(args.run, args.household)
    except InitiativeError as exc:
        print(f"gap_ledger_breakdown: {exc}", file=sys.stderr)
        return 2
    if found is None:
        print(f"gap_ledger_breakdown: {args.run} has no ledger of household {args.household}", file=sys.stderr)
        return 2
    for section, counts in breakdown(found[1]).items():
        print(f"{section}:")
        for k, v in counts.items():
            print(f"  {k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
