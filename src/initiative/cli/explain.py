"""``initiative explain RUN_DIR``: why the robot missed the planned moves the person did as-is."""

from __future__ import annotations

import argparse
import json
import textwrap
from pathlib import Path

from ..data.errors import DataError
from ..errors import InitiativeError  # not a usage error: exit 1
from ..sim.protocols import protocol_of

REASON_FIELDS = ("missed_by_reason", "missed_first_of_day_by_reason")

# What each miss reason means (sim/misses.py gives the loop's, robots/gap/robot.py GAP's); `explain --help`, its
# output and docs/gap.md's table say the same; tests/test_newcomer.py checks that every reason the code can give
# is here.
REASON_MEANINGS = {
    # the loop's, for every robot
    "over_tick_cap": "the robot tried this placement earlier in the object's window; the world's cap of moves per "
                     "tick rejected it",
    "world_rejected": "the robot tried this placement earlier in the object's window; the world rejected it",
    "undone_earlier": "the robot made it, but it was undone, redirected or moved on before the person came",
    "placed_elsewhere": "the robot put the object somewhere else first",
    "not_attempted": "the robot never tried it and gave no reason of its own",
    "not_a_node": "paper protocol: a script line on an object the household's graph does not have; no robot can "
                  "move it",
    # GAP's (its explain_misses hook): the furthest its planner got with the placement in the object's window
    "no_model": "GAP: before its first training",
    "not_in_task_graphs": "GAP: no goal has this step; the curator never grouped it (goal not recognised)",
    "never_proposed": "GAP: a goal has it, but neither the open goals nor the upcoming ones (nor the routine "
                      "prior) brought it up",
    "conf_below_threshold": "GAP: proposed, with confidence under c_thresh (or a routine share under routine_conf)",
    "expected_later": "GAP: confident, but expected more than the lead time ahead; the person came earlier",
    "not_placeable": "GAP: the world would not take it then (inside the object, unknown node)",
    "waiting_on_prerequisite": "GAP: the soft precedence factor held it back (an earlier step not done)",
    "low_acceptance": "GAP: the acceptance estimate held it back (earlier rejections of this placement)",
    "outranked_same_object": "GAP: another destination of the same object was worth more",
    "over_move_cap": "GAP: cut by max_moves_per_tick in the planner",
}


def reasons_text(reasons=None) -> str:
    """One line per reason (all, or the given ones in order): ``name: meaning``."""
    names = list(REASON_MEANINGS) if reasons is None else list(reasons)
    return "\n".join(textwrap.fill(f"{r}: {REASON_MEANINGS.get(r, 'a reason this robot gives (see its docs)')}",
                                   width=100, initial_indent="  ", subsequent_indent="      ") for r in names)


DESCRIPTION = textwrap.fill(
    "Read RUN_DIR/results.json (from `initiative run`) and print, per household, how many of the "
    "planned moves done as-is (the false negatives) fall under each miss reason, with the share of the object's "
    "first moves of the day in brackets. Reasons: docs/gap.md, 'Where recall goes'.")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "explain",
        help="why a run's robot missed the moves the person did as-is (recall break-down)",
        description=DESCRIPTION,
        epilog="reasons:\n" + reasons_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a directory with results.json, or the file itself")
    p.set_defaults(func=main)




def load_results(path: str) -> tuple[Path, dict]:
    """results.json read and checked as untrusted input (report/store.py), then the fields explain reads."""
    from ..report.store import RESULTS_NAME, load

    res, folder = load(path)
    f = folder / RESULTS_NAME if Path(path).is_dir() else Path(path)
    check_results(f, res)
    return f, res


def check_results(f: Path, res: dict) -> None:
    """The fields explain reads beyond what ``store.validate`` checked (header, households, summary) have the types
    `initiative run` writes; DataError naming the first that does not."""
    for k, h in res["households"].items():
        where = f"households.{k}"
        if not isinstance(h, dict):
            raise DataError(f, where, f"must be an object, got {_shown(h)}")
        recall = h.get("recall", 0)
        if isinstance(recall, bool) or not isinstance(recall, (int, float)):
            raise DataError(f, f"{where}.recall", f"must be a number, got {_shown(recall)}")
        for field in REASON_FIELDS:
            counts = h.get(field, {})
            if not isinstance(counts, dict):
                raise DataError(f, f"{where}.{field}", f"must be an object of counts, got {_shown(counts)}")
            for r, n in counts.items():
                _check_count(f, f"{where}.{field}.{r}", n)
        counts = h.get("counts", {})
        if not isinstance(counts, dict):
            raise DataError(f, f"{where}.counts", f"must be an object, got {_shown(counts)}")
        key = _as_is_key(counts)
        _check_count(f, f"{where}.counts.{key}", counts.get(key, 0))


def _as_is_key(counts: dict) -> str:
    """The count of moves done as-is: ``as_is`` (net protocol) or ``done_as_is`` (paper protocol's lines)."""
    return "done_as_is" if "done_as_is" in counts else "as_is"


def _check_count(f: Path, field: str, n: object) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise DataError(f, field, f"must be a whole number >= 0, got {_shown(n)}")


def _shown(value: object) -> str:
    """A value as the file spells it, cut short."""
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def miss_table(res: dict) -> str:
    """Rows: reasons; columns: households, each 'count (first-of-day count)' and the share of as-is moves."""
    hh = res["households"]
    reasons: dict[str, int] = {}
    for h in hh.values():
        for r, n in h.get("missed_by_reason", {}).items():
            reasons[r] = reasons.get(r, 0) + n
    order = sorted(reasons, key=lambda r: -reasons[r])
    keys = list(hh)
    head = f"{'reason':26s}" + "".join(f" {k:>22s}" for k in keys) + f" {'all':>8s}"
    lines = [head, "-" * len(head)]
    total_all = sum(reasons.values())
    for r in order:
        cells = []
        for k in keys:
            h = hh[k]
            n = h.get("missed_by_reason", {}).get(r, 0)
            f = h.get("missed_first_of_day_by_reason", {}).get(r, 0)
            tot = max(1, h.get("counts", {}).get(_as_is_key(h.get("counts", {})), 0))
            cells.append(f" {n:>6d} ({f:>5d}) {100.0 * n / tot:5.1f}%")
        lines.append(f"{r:26s}" + "".join(cells) + f" {100.0 * reasons[r] / max(1, total_all):7.1f}%")
    tot_cells = []
    for k in keys:
        h = hh[k]
        n = sum(h.get("missed_by_reason", {}).values())
        f = sum(h.get("missed_first_of_day_by_reason", {}).values())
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
    unit = protocol_of(res).unit_name
    print(f"{unit} done as-is, by why the robot missed them: count (of which an object's first move of the "
          "day) and share of the household's as-is moves")
    print(miss_table(res))
    seen: dict[str, int] = {}
    for h in hh.values():
        for r, n in h.get("missed_by_reason", {}).items():
            seen[r] = seen.get(r, 0) + n
    print("reasons:")
    print(reasons_text(sorted(seen, key=lambda r: -seen[r])))
    return 0
