"""Robot churn, ours against the reference's: the same counts from our run's ledger and from its robot's memory.

The reference's GAP cell keeps, per household, the days its robot remembers
(``results_final/hybrid_scripted/memory_KEY/attributed_days/NNN.json`` in a clone of ``Maithili/GAP``): the
person's per-tick net moves and the robot's moves, in order, each robot move flagged ``superseded`` or
``reverted`` by the reference's own acceptance bookkeeping. Our ledger holds the person's script lines and the
robot's moves; the person's lines are reduced here to per-tick net moves, which is what both robots observe.
Both sides are then counted by one definition, day by day, per 5-day window:

- **robot moves**;
- **superseded**: the object's next move that day is the robot's again;
- **straight back**: superseded, and that next robot move takes the object back where the first one took it from
  (a ping-pong);
- **reverted**: the object's next move that day is the person's, back where the robot took it from (a return in
  the robot's own tick leaves the frames unchanged, so neither side counts it);

and, for the reference, its own ``superseded`` / ``reverted`` flags beside the derived counts (the definitions
agree where the two columns agree).

A second table sets each robot move beside the person's script: the scripted person follows the same lines
whatever the robot does, so the day's script lines (``script_lines.json``) judge the reference's placements too. For a robot
move of object o to d at tick t, the person's next tick with lines of o (at t or later: the robot acts first in a
tick) decides: all of that tick's lines of o go to d (**only its destination**: the person finds it in place), d
and other places (**its destination and others**), none go to d (**elsewhere**), or none of these because the
robot moves o again first or the person has **no more lines** of o that day; and it counts the lines that take a
robot-placed object somewhere else than the robot's destination (while the robot's move is pending, the paper
protocol tags each such line a correction, unless the object is already there). The reference's node indices are the data set's node order (``--data``, as for ``initiative run``).

    initiative run --robot gap --robot-opt preset=harness --households B --out run-B
    PYTHONPATH=src python benchmarks/gap_reference_churn.py run-B --household B \\
        --reference GAP/results_final/hybrid_scripted/memory_B/attributed_days

It only reads files; nothing is run, and nothing is fetched.
"""

from __future__ import annotations

import argparse
import bisect
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Iterable, NamedTuple, Sequence

COUNTS = ("robot moves", "superseded", "straight back", "reverted")


class Move(NamedTuple):
    actor: str  # "person" or "robot"
    t: float
    obj: int
    src: int
    dst: int
    flags: frozenset = frozenset()


def ledger_moves(entries: Iterable[dict]) -> list[Move]:
    """A ledger's day as the reference's robot records it (``_observe_human_moves``): each tick, the robot's moves
    (it acts first in a tick, in both loops), then one person's move per object whose place at the end of the tick
    differs from its place at the start, from the start place, unless the end place is where the robot put it in
    that tick. So a person's line that undoes a robot move of the same tick, or a run of lines that ends where it
    started, is no move, as in the reference's frames."""
    moves: list[Move] = []
    loc: dict[int, int] = {}  # object -> where it is (first seen: where its first move took it from)
    by_tick: dict[float, list[dict]] = {}
    for e in sorted(entries, key=lambda e: e["seq"]):
        by_tick.setdefault(e["t"], []).append(e)
    for t, tick in by_tick.items():
        start: dict[int, int] = {}
        placed: dict[int, int] = {}  # object -> the robot's destination this tick
        for e in tick:
            if e["src"] == e["dst"]:  # a skipped line moves nothing
                continue
            start.setdefault(e["obj"], loc.get(e["obj"], e["src"]))
            loc[e["obj"]] = e["dst"]
            if e["actor"] == "robot":
                placed[e["obj"]] = e["dst"]
                moves.append(Move("robot", t, e["obj"], e["src"], e["dst"]))
        for obj, here in start.items():
            if loc[obj] != here and placed.get(obj) != loc[obj]:
                moves.append(Move("person", t, obj, here, loc[obj]))
    return moves


def reference_moves(rows: Iterable[dict], where: str = "") -> list[Move]:
    """An ``attributed_days`` file's rows as moves, in the file's order."""
    out = []
    for k, r in enumerate(rows):
        try:
            actor = {"human": "person", "robot": "robot"}[r["actor"]]
            out.append(Move(actor, float(r["t_min"]), int(r["obj_idx"]), int(r["prev_idx"]), int(r["dest_idx"]),
                            frozenset(f for f in ("superseded", "reverted") if r.get(f))))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where}: row {k}: expected actor human/robot, t_min, obj_idx, prev_idx, dest_idx "
                             f"({type(exc).__name__}: {exc})") from exc
    return out


def count_day(moves: list[Move]) -> Counter:
    c: Counter = Counter()
    for i, m in enumerate(moves):
        if m.actor != "robot":
            continue
        c["robot moves"] += 1
        for f in m.flags:
            c[f"flag {f}"] += 1
        nxt = next((n for n in moves[i + 1:] if n.obj == m.obj), None)
        if nxt is None:
            continue
        if nxt.actor == "robot":
            c["superseded"] += 1
            if nxt.dst == m.src:
                c["straight back"] += 1
        elif nxt.dst == m.src:
            c["reverted"] += 1
    return c


PLACEMENTS = ("only its destination", "its destination and others", "elsewhere", "robot moves it again first",
              "no more lines")


def plan_lines(lines: Iterable, ticks: Sequence[int]) -> dict[tuple[int, int], list[int]]:
    """{(object, tick): the destinations of the day's script lines of it that run in that tick, in script order}.
    ``lines``: the day's script lines (``data.script_lines.ScriptLine``: ``t``, ``obj``, ``dst``); a line runs at
    the first tick at or after its time, and one after the last tick never runs, as under the paper protocol."""
    grid = list(ticks)
    out: dict[tuple[int, int], list[int]] = {}
    for ln in lines:
        i = bisect.bisect_left(grid, ln.t)
        if i < len(grid):
            out.setdefault((ln.obj, grid[i]), []).append(ln.dst)
    return out


def paper_ticks(household) -> range:
    """The paper protocol's ticks (its last is 1430, the reference's)."""
    return range(household.day_start, household.day_end, household.dt)


def placements(robot: list[tuple[float, int, int]], lines: dict[tuple[int, int], list[int]]) -> list[tuple[str, int]]:
    """Each robot move (tick, object, destination) of a day, in order, by the person's next lines of the object:
    (one of PLACEMENTS, how many of those lines go somewhere else than the robot's destination)."""
    ticks: dict[int, list[int]] = {}
    for o, t in lines:
        ticks.setdefault(o, []).append(t)
    out = []
    for i, (t, o, d) in enumerate(robot):
        nxt = min((u for u in ticks.get(o, ()) if u >= t), default=None)
        again = min((u for u, oo, _ in robot[i + 1:] if oo == o), default=None)
        if nxt is None:
            out.append(("no more lines", 0))
        elif again is not None and again <= nxt:  # a robot move at the person's tick comes before its lines
            out.append(("robot moves it again first", 0))
        else:
            dsts = lines[(o, nxt)]
            away = sum(1 for x in dsts if x != d)
            out.append(("elsewhere" if away == len(dsts) else "only its destination" if not away
                        else "its destination and others", away))
    return out


def placement_counts(robot: list[tuple[float, int, int]], lines: dict[tuple[int, int], list[int]]) -> Counter:
    """How many of a day's robot moves fall in each category of :func:`placements`, ``robot moves``, and
    ``lines elsewhere`` (the person's lines that take a robot-placed object somewhere else)."""
    cats = placements(robot, lines)
    c = Counter(cat for cat, _ in cats)
    c["robot moves"] = len(robot)
    c["lines elsewhere"] = sum(n for _, n in cats)
    return c


def placement_table(ours: Counter, ref: Counter) -> list[str]:
    n_o, n_r = max(1, ours["robot moves"]), max(1, ref["robot moves"])
    lines = ["| the robot's move, by the person's next lines of the object | ours | reference |", "|---|---|---|"]
    lines += [f"| {k} | {ours[k]} ({100 * ours[k] / n_o:.0f} %) | {ref[k]} ({100 * ref[k] / n_r:.0f} %) |"
              for k in PLACEMENTS]
    lines.append(f"| robot moves | {ours['robot moves']} | {ref['robot moves']} |")
    lines.append(f"| the person's lines that take a robot-placed object elsewhere | {ours['lines elsewhere']} | "
                 f"{ref['lines elsewhere']} |")
    return lines


def by_window(days: dict[int, Counter], width: int = 5) -> dict[int, Counter]:
    out: dict[int, Counter] = {}
    for d, c in days.items():
        out.setdefault(d // width * width, Counter()).update(c)
    return out


def day_offset(ours: dict[int, list[Move]], ref: dict[int, list[Move]], tries: range = range(0, 11)) -> tuple[int, list]:
    """The run day of the reference's file 0: the shift that best lines up the ticks at which the person moved.

    The reference numbers its files by the robot's own day counter, which in the published cell runs 4 behind
    the run's days (file 001 is day 5, the first evaluated day: its robot rows of files 001-005 sum to its
    results_B.json's robot moves of days 5-9). The person's per-tick moves do not depend much on the robot, so
    the shift is found by matching them: for each shift, the mean over days of the overlap (Jaccard) of the
    ticks with a person's move. Returns (shift, [(score, shift), ...] best first)."""
    def ticks(moves: list[Move]) -> Counter:
        return Counter(m.t for m in moves if m.actor == "person")

    mine = {d: ticks(m) for d, m in ours.items()}
    # the reference's person rows are stamped one tick after the move (when the change is first seen)
    theirs = {d: Counter({t - 10: n for t, n in ticks(m).items()}) for d, m in ref.items()}
    scores = []
    for k in tries:
        common = [d for d in theirs if d + k in mine]
        if not common:
            continue
        jac = [sum((theirs[d] & mine[d + k]).values()) / max(1, sum((theirs[d] | mine[d + k]).values()))
               for d in common]
        scores.append((sum(jac) / len(jac), k))
    scores.sort(reverse=True)
    if not scores:
        raise ValueError("no shift lines up any day of the reference with a day of the run")
    return scores[0][1], scores


def read_reference(folder: Path) -> dict[int, list[Move]]:
    days = {}
    for p in sorted(folder.glob("*.json")):
        if not p.stem.isdigit():
            continue
        try:
            rows = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{p}: not a JSON list of moves ({exc})") from exc
        if not isinstance(rows, list):
            raise ValueError(f"{p}: expected a JSON list of moves, found {type(rows).__name__}")
        days[int(p.stem)] = reference_moves(rows, str(p))
    if not days:
        raise ValueError(f"{folder}: no NNN.json day files")
    return days


def table(ours: dict[int, Counter], ref: dict[int, Counter]) -> list[str]:
    cols = [f"{k} (ours / ref)" for k in COUNTS] + ["ref flags: superseded / reverted"]
    lines = ["| days | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1)]
    tot_o, tot_r = Counter(), Counter()
    for w in sorted(set(ours) | set(ref)):
        o, r = ours.get(w, Counter()), ref.get(w, Counter())
        tot_o.update(o)
        tot_r.update(r)
        lines.append(f"| {w}-{w + 4} | " + " | ".join(f"{o[k]} / {r[k]}" for k in COUNTS)
                     + f" | {r['flag superseded']} / {r['flag reverted']} |")
    lines.append("| all | " + " | ".join(f"**{tot_o[k]} / {tot_r[k]}**" for k in COUNTS)
                 + f" | {tot_r['flag superseded']} / {tot_r['flag reverted']} |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="an `initiative run` output folder (with ledgers/)")
    ap.add_argument("--household", default="B")
    ap.add_argument("--reference", required=True, type=Path,
                    help="the reference's attributed_days folder of the same household")
    ap.add_argument("--offset", type=int, default=None,
                    help="run day of the reference's file 0 (default: found by matching the person's moves)")
    ap.add_argument("--data", default=None, help="the data set (default: INITIATIVE_DATA, as `initiative run`)")
    args = ap.parse_args()
    from initiative.data import load_households, resolve_data_root
    from initiative.data.script_lines import load_script_lines
    from initiative.errors import InitiativeError
    from initiative.report.store import read_ledgers

    try:
        found = read_ledgers(args.run, args.household)
        ref_days = read_reference(args.reference)
        household = load_households([args.household], resolve_data_root(args.data))[0]
        node_ids = list(household.nodes)  # the reference's node indices are the data set's node order
        script = load_script_lines(household)
    except (InitiativeError, ValueError) as exc:
        print(f"gap_reference_churn: {exc}", file=sys.stderr)
        return 2
    if found is None:
        print(f"gap_reference_churn: {args.run} has no ledger of household {args.household}", file=sys.stderr)
        return 2
    ours_days = {d: ledger_moves(rec["ledger"]["entries"]) for d, rec in found[1].items()}
    if args.offset is None:
        shift, scores = day_offset(ours_days, ref_days)
        runner_up = f"; next best {scores[1][1]} at {scores[1][0]:.2f}" if len(scores) > 1 else ""
        print(f"reference file N = run day N + {shift} (person's move ticks agree {scores[0][0]:.2f}{runner_up})")
    else:
        shift = args.offset
    ref_days = {d + shift: m for d, m in ref_days.items()}
    common = sorted(set(ours_days) & set(ref_days))
    if not common:
        print("gap_reference_churn: the run and the reference share no day", file=sys.stderr)
        return 2
    ours = by_window({d: count_day(ours_days[d]) for d in common})
    ref = by_window({d: count_day(ref_days[d]) for d in common})
    print(f"household {args.household}, days {common[0]}-{common[-1]} that both sides hold ({len(common)} days)")
    print("\n".join(table(ours, ref)))
    place_o, place_r = Counter(), Counter()
    try:
        ticks = paper_ticks(household)
        for d in common:
            lines = plan_lines(script[found[1][d]["ledger"]["day_name"]], ticks)
            place_o.update(placement_counts([(e["t"], e["obj"], e["dst"]) for e in sorted(
                found[1][d]["ledger"]["entries"], key=lambda e: e["seq"]) if e["actor"] == "robot"], lines))
            place_r.update(placement_counts([(m.t, node_ids[m.obj], node_ids[m.dst]) for m in ref_days[d]
                                             if m.actor == "robot"], lines))
    except IndexError:
        print(f"gap_reference_churn: a reference node index is past household {args.household}'s "
              f"{len(node_ids)} nodes: is --reference that household's folder?", file=sys.stderr)
        return 2
    except KeyError as exc:
        print(f"gap_reference_churn: the run's day {exc} has no script lines in household {args.household}'s "
              "script_lines.json: is the run of that household and data set?", file=sys.stderr)
        return 2
    print()
    print("\n".join(placement_table(place_o, place_r)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
