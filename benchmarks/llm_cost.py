"""What a full LLM run costs in queries and prompt size, measured offline (no endpoint, no money).

    PYTHONPATH=src python benchmarks/llm_cost.py --data ../shared/data [--households A,B,C]

1. LLM user with the Oracle. The user is asked about every robot move that does not match
   the object's next planned move within the window. For the Oracle that set of moves does
   not depend on the answers (its moves come from the plan, and by its next turn every
   planned move of the previous tick is resolved whatever the person decided), so the
   number of queries an LLM user would get is counted exactly by running the rule-based
   user, and checked by running users that always allow / always undo. Prompt sizes are
   measured by building the LLM user's prompt for every query.
2. Plain LLM. One query per tick of every acting day. Prompt sizes are measured by running
   the robot with a stub client that records each prompt and predicts nothing (so the
   person follows the recorded plan); in a real run the robot's own moves are listed too, so
   real prompts are somewhat longer.

Token counts are estimated from characters (no GPT tokenizer is installed offline): these
prompts are dense with times, digits, underscores and arrows, so 3.5 characters per token is
assumed, with 3-4 as the range. Prices are parameters (--usd-in/--usd-out per million
tokens; defaults: gpt-4o-mini's list price when the paper was written).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from initiative.data import load_households, parse_households, resolve_data_root  # noqa: E402
from initiative.robots import RobotContext, make_robot  # noqa: E402
from initiative.sim.loop import LoopConfig, run_stream  # noqa: E402
from initiative.sim.users import ALLOW, UNDO, Reaction  # noqa: E402
from initiative.sim.users.adaptive import RuleBasedAdaptiveUser  # noqa: E402
from initiative.sim.users.llm_user import human_prompt  # noqa: E402

CHARS_PER_TOKEN = 3.5


class MeasuringUser(RuleBasedAdaptiveUser):
    """The rule-based user (or a fixed decision) that also builds the LLM user's prompt for each query."""

    def __init__(self, fixed: str | None = None):
        super().__init__()
        self.fixed = fixed
        self.prompt_chars: list[int] = []

    def react(self, ctx):
        self.prompt_chars.append(len(human_prompt(ctx)))
        return Reaction(self.fixed, "", "rule") if self.fixed else super().react(ctx)


class StubLLM:
    """Answers every Plain LLM query with no predictions and records the prompt sizes."""

    model = "stub"

    def __init__(self):
        self.chars: list[int] = []

    def chat_json(self, messages, schema, **kw):
        self.chars.append(sum(len(m["content"]) for m in messages))
        return {"predictions": []}


def stats(xs):
    return (sum(xs) / len(xs) if xs else 0.0), (max(xs) if xs else 0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--households", default="A,B,C")
    ap.add_argument("--usd-in", type=float, default=0.15, help="USD per 1M prompt tokens (default gpt-4o-mini 0.15)")
    ap.add_argument("--usd-out", type=float, default=0.60, help="USD per 1M completion tokens (default 0.60)")
    ap.add_argument("--skip-plain", action="store_true", help="only the LLM-user part (seconds instead of a minute)")
    args = ap.parse_args()
    root = resolve_data_root(args.data)
    households = load_households(parse_households(args.households, root), root)
    cfg = LoopConfig(protocol="net")

    print("## LLM user with the Oracle (queries = robot moves not matching the next planned move in the window)")
    total_q, all_chars = 0, []
    for h in households:
        counts = {}
        for label, fixed in (("rules", None), ("always allow", ALLOW), ("always undo", UNDO)):
            user = MeasuringUser(fixed)
            robot = make_robot("oracle", RobotContext(h.info, loop=cfg, privileged_days=h.days))
            leds = run_stream(h, robot, user, cfg)
            counts[label] = sum(led.queries for led in leds)
            if fixed is None:
                all_chars += user.prompt_chars
                moves = sum(len(led.robot_moves) for led in leds)
        same = len(set(counts.values())) == 1
        total_q += counts["rules"]
        print(f"household {h.key}: {counts['rules']} queries of {moves} Oracle moves "
              f"({'identical' if same else 'DIFFERENT'} with always-allow / always-undo: {counts})")
    mean_c, max_c = stats(all_chars)
    tok_in = sum(all_chars) / CHARS_PER_TOKEN
    tok_out = 40 * total_q  # a decision and a one-sentence rationale
    print(f"total: {total_q} queries; prompt {mean_c:.0f} chars on average (max {max_c}); "
          f"~{tok_in / 1e6:.2f}M prompt tokens (3-4 chars/token: {sum(all_chars) / 4e6:.2f}-{sum(all_chars) / 3e6:.2f}M),"
          f" ~{tok_out / 1e6:.2f}M completion tokens; ~${(tok_in * args.usd_in + tok_out * args.usd_out) / 1e6:.2f}")

    if args.skip_plain:
        return 0
    print("\n## Plain LLM robot (one query per tick of every acting day)")
    total_calls, chars = 0, []
    t0 = time.perf_counter()
    for h in households:
        stub = StubLLM()
        robot = make_robot("plain-llm", RobotContext(h.info, loop=cfg, llm=stub))
        run_stream(h, robot, RuleBasedAdaptiveUser(), cfg)
        total_calls += len(stub.chars)
        chars += stub.chars
        m, mx = stats(stub.chars)
        print(f"household {h.key}: {len(stub.chars)} queries; prompt {m:.0f} chars on average (max {mx})")
    tok_in = sum(chars) / CHARS_PER_TOKEN
    tok_out = 60 * total_calls  # a few {"object", "destination"} pairs
    print(f"total: {total_calls} queries; ~{tok_in / 1e6:.0f}M prompt tokens (3-4 chars/token: "
          f"{sum(chars) / 4e6:.0f}-{sum(chars) / 3e6:.0f}M), ~{tok_out / 1e6:.1f}M completion tokens; "
          f"~${(tok_in * args.usd_in + tok_out * args.usd_out) / 1e6:.0f} at the given prices "
          f"(built in {time.perf_counter() - t0:.1f} s)")
    print("(the LLM user's queries under the Plain LLM robot come on top and depend on its answers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
