"""The paper protocol's part of the report, one function per section, beside the reference harness's figures.

Each section reads the grouped rows of the cells and returns its markdown lines, putting its figures into the
part's dict ``rep`` (``results.json``'s ``paper_protocol``) under its own key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...sim.loop import LoopConfig
from .. import paper
from ..tables import markdown_table
from .common import _fmt, _pm, _row
from .plan import METHOD_NAMES, PAPER, PAPER_ABLATIONS, PAPER_METHODS, STREAK_SAFEGUARDS, Plan

KEYS = ("net_saved_pct", "perturbed_pct", "f1")
T2_NAMES = ("paper_table2", "paper_table2_adaptive", "paper_table2_streak", "paper_table2_streak_guarded")

PROTOCOLS_PARAGRAPH = (
    "**What the two protocols measure.** The *net* protocol (the sections after this one) replays each object's net move per "
    "10-minute tick from a fresh arrangement every day: every planned move can be claimed, the Oracle perturbs "
    "only through its own one-tick-ahead rule, and the figures are shares of the person's net moves. The *paper* "
    "protocol replays the authors' harness: the person's fine VirtualHome script lines (several per object per "
    "tick, put-backs, lines on objects that are not graph nodes), tagged line by line against the robot's pending "
    "moves and scored with the reference's effort ledger (`skipped_repeated` saved, `corrected_repeated` "
    "perturbed, `no_need_to_move` outside the denominator), in a world that carries over from day to day, with "
    "the sample sd. Many lines are unclaimable by construction, so the same robot scores lower net saved and its "
    "own Oracle is perturbed (8.8 %). To compare with the paper's tables, quote the paper protocol; to compare "
    "methods on a benchmark where every move is claimable, quote the net protocol.")


NET_PARAGRAPH = (
    "Every table from here to the end of the report is measured under our net-move loop: the person's plan is "
    "each object's net move per tick, every day starts from the initial arrangement, and every planned move can "
    "be claimed; tables give the population sd. Table I's offline figures are the same under both protocols.")


def _learned(robot: str) -> bool:
    from ...robots.spec import robot_spec

    spec = robot_spec(robot)
    return spec is not None and spec.learned


def _paper_differences(table: dict, causes: dict | None = None) -> list[str]:
    """Each method's difference from the reference's scripted cell, measured, with its cause: the line generated
    from the method's measured chain (experiments/chain.py) where the run has one, else paper.PAPER_CAUSES."""
    keys = (("net_saved_pct", "net saved", 1), ("perturbed_pct", "perturbed", 1), ("f1", "F1", 3))
    causes = causes or {}
    out = ["**Each method against the reference (scripted user; ours − reference) and its cause:**", ""]
    for key, per_user in table.items():
        robot = key.removesuffix("-harness")
        ref = paper.REFERENCE_TABLE2.get(robot, {}).get("scripted")
        ours = per_user.get("scripted")
        name = {"gap": "GAP (shipped)", "gap-harness": "GAP (`preset=harness`)"}.get(
            key, METHOD_NAMES.get(robot, robot) + (" (harness row)" if key != robot else ""))
        # a baseline's harness row is its chain's last step: the chain's line says what is left after it
        measured = causes.get(key) or (causes.get(robot) if key != robot else None)
        cause = measured or paper.PAPER_CAUSES.get(key, "not analysed")
        if ref is None or ours is None:
            out.append(f"- **{name}**: {cause}.")
            continue
        if not measured and _learned(robot):  # a learned robot's difference is measured only by its chain
            cause = "not measured (no chain in this run); the settings that differ: " + cause
        diff = ", ".join(f"{label} {ours[k]['mean'] - ref[k][0]:+.{d}f}" for k, label, d in keys)
        out.append(f"- **{name}**: {diff}. {cause[0].upper() + cause[1:]}.")
    return out + [""]


def _harness_rows(rows: dict, include_expensive: bool) -> dict[str, tuple[str, str, list[dict]]]:
    """Table II's harness rows: key -> (robot, name, rows), GAP's ``preset=harness`` and each baseline's last
    chain step that ran (its name says which of the reference's knobs it lacks)."""
    from .. import chain

    out = {}
    if rows.get("paper_table2_gap_harness"):
        out["gap-harness"] = ("gap", "GAP (reference knobs, preset=harness)", rows["paper_table2_gap_harness"])
    for m in PAPER_METHODS:
        name = chain.table_harness_sweep(m)
        found = [*rows.get(name, []), *rows.get(name + "_guarded", [])]
        if m != "gap" and found:
            out[f"{m}-harness"] = (m, chain.table_harness_label(m, METHOD_NAMES.get(m, m), include_expensive), found)
    return out


def _paper_table2_section(rows: dict, rep: dict, include_expensive: bool = False) -> list[str]:
    """Table II under the paper protocol beside the reference's scripted and LLM-user rows (``rep["table2"]``):
    every method as shipped, each learned one followed by its row with the reference's knobs."""
    keys = KEYS
    harness = _harness_rows(rows, include_expensive)
    t2 = [r for n in T2_NAMES for r in rows.get(n, [])] + [r for _m, _n, rr in harness.values() for r in rr]
    users = [u for u in ("scripted", "adaptive") if any(r["user"] == u for r in t2)]
    body, table = [], {}
    entries = []
    for m in PAPER_METHODS:
        entries.append((m, m, {}))
        key = f"{m}-harness"
        if key in harness:
            entries.append((key, m, {}))
    shipped = [r for n in T2_NAMES for r in rows.get(n, [])]
    for key, robot, opts in entries:
        src = harness[key][2] if key in harness else shipped
        name = harness[key][1] if key in harness else {"gap": "GAP (shipped)"}.get(key, METHOD_NAMES.get(key, key))
        line = [name]
        for u in users:
            r = _row(src, robot, u, **opts)
            if r is None:
                line += ["–"] * 3
                continue
            s = r["summary"]
            table.setdefault(key, {})[u] = s
            line += [_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in keys]
        ref = paper.REFERENCE_TABLE2.get(robot, {})
        line += [" / ".join(_pm(ref[u][k], k != "f1") for k in keys) if u in ref else "–"
                 for u in ("scripted", "llm")]
        body.append(line)
    rep["table2"] = table
    header = ["Method", *[f"{u}: {c}" for u in users for c in ("Net Saved (%)", "Perturbed (%)", "F1")],
              "reference, scripted: net / perturbed / F1", "reference, LLM user: net / perturbed / F1"]
    return ["### Table II under the paper protocol (retrain shape: 5 warm-up days, retrain every 5, 70 scored days, "
            "no reset)", "", markdown_table(header, body), "", _paper_table2_note(table), ""]


COUNT_KEYS = ("skipped", "skipped_repeated", "corrected", "corrected_repeated", "done_as_is", "robot_moves", "unseen")


def reference_counts(method: str, household: str) -> dict[str, int] | None:
    """The reference cell's counts on one household: the stored per-window file's totals (experiments/windows.py)."""
    from ..windows import reference_windows

    ref = reference_windows()
    entry = ref["methods"].get(method, {}).get(household)
    return dict(zip(ref["fields"], entry["totals"])) if entry else None


def _counts_section(rows: dict, include_expensive: bool = False, household: str = "A") -> list[str]:
    """One household's ledger counts: each harness row (scripted user, seed 0) beside the reference's cell, so a
    reader sees which outcome carries a difference (issue 32: GAP's corrected_repeated on A against its 185)."""
    body = []
    for _key, (robot, name, rr) in _harness_rows(rows, include_expensive).items():
        r = _row(rr, robot, "scripted")
        counts = ((r or {}).get("households", {}).get(household) or {}).get("counts")
        ref = reference_counts(robot, household)
        if not counts or not ref:
            continue
        body.append([name, *[f"{int(counts.get(k, 0)):,} / {int(ref[k]):,}" for k in COUNT_KEYS]])
    if not body:
        return []
    return [f"**Household {household}'s counts, ours / the reference's** (harness rows, scripted user, seed 0):", "",
            markdown_table(["row", *COUNT_KEYS], body), ""]


def _paper_table2_note(table: dict) -> str:
    """The reference's rows this run lacks, the paper's older GAP row, and what the adaptive column stands for."""
    keys = KEYS
    absent = [m for m in paper.REFERENCE_TABLE2 if m not in table]
    return (("Reference rows not run here: " + "; ".join(
                f"{METHOD_NAMES.get(m, m)} " + " / ".join(_pm(paper.REFERENCE_TABLE2[m]["scripted"][k], k != "f1")
                                                          for k in keys) for m in absent) + " (scripted). "
             if absent else "")
            + "The paper's older GAP row: "
            + " / ".join(_pm(paper.REFERENCE_OLDER["gap"]["scripted"][k], k != "f1") for k in keys)
            + " (scripted). Our `adaptive` column is the rule-based user asked about every robot move (the "
            "reference's query rule), not the reference's LLM person (`--user llm-paper`, which needs an LLM "
            "endpoint); read it beside the reference's LLM column for direction only. STREAK meets the adaptive "
            f"user with the footnote safeguards ({', '.join(f'{k}={v}' for k, v in STREAK_SAFEGUARDS.items())}), "
            "as the reference's LLM-user cell does.")


def _chain_section(rows: dict, table: dict, out: Path | None, rep: dict, chain_full: bool = False) -> list[str]:
    """Each method against the reference with its cause, the measured chains (``rep["chain_causes"]``) and, with
    an output folder, the harness cells window by window beside the reference's (experiments/windows.py)."""
    from .. import chain

    chain_md, causes = chain.chain_section(rows)
    rep["chain_causes"] = causes
    md = _paper_differences(table, causes) + chain_md
    if out is not None:
        from ..windows import reference_methods, window_section

        # Table II's harness rows: the last chain step the reproduce runs (STREAK's and SLaTe-PRO's final
        # steps are --chain-full only), so every stored method gets its figure
        ms = reference_methods()
        md += window_section(rows, out, sweep_of={m: chain.table_harness_sweep(m) for m in ms},
                             label_of={m: chain.table_harness_label(m, "ours", chain_full)
                                       for m in ms})
    return md


def _act_reset_section(plan: Plan, rows: dict, rep: dict) -> list[str]:
    """Distribution shift at test time only, in the reference's act-reset shape (``rep["act_reset"]``)."""
    keys = KEYS
    ar = rows.get("paper_act_reset", [])
    if not ar:
        return []
    body, t = [], {}
    for m in PAPER_METHODS:
        r = _row(ar, m, "scripted")
        if r is None:
            continue
        s = r["summary"]
        t[m] = s
        ref = paper.REFERENCE_ACT_RESET.get(m)
        body.append([METHOD_NAMES.get(m, m), *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in keys],
                     " / ".join(_pm(ref[k], k != "f1") for k in keys) if ref else "–"])
    rep["act_reset"] = t
    cfg = LoopConfig(protocol=PAPER, shape="act-reset")
    warm = cfg.warmup_for(plan.n_days)
    return [f"### Distribution shift at test time only (act-reset: observe {warm} days, train once, act on the "
            f"last {plan.n_days - warm} days, reset every day; scripted user)", "",
            markdown_table(["Method", "Net Saved (%)", "Perturbed (%)", "F1", "reference: net / perturbed / F1"],
                           body), ""]


def _paper_cthresh_section(rows: dict, main: dict | None, rep: dict) -> list[str]:
    """GAP's c_thresh sweep under the paper protocol, Table II's GAP row as the default's point (``rep["cthresh"]``)."""
    keys = KEYS
    cth = list(rows.get("paper_cthresh", []))
    if not cth or main is None:
        return []
    from ...robots.gap.config import GapConfig

    cth.append({**main, "robot_options": {**main["robot_options"], "c_thresh": GapConfig().c_thresh}})
    body = []
    for r in sorted(cth, key=lambda r: r["robot_options"]["c_thresh"]):
        c = r["robot_options"]["c_thresh"]
        ref = paper.REFERENCE_CTHRESH.get(round(c, 2))
        body.append([f"{c:g}", *[_fmt(r["summary"][k]["mean"], r["summary"][k]["std"], k != "f1") for k in keys],
                     f"{ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.3f}" if ref else "–"])
    rep["cthresh"] = {str(r["robot_options"]["c_thresh"]): r["summary"] for r in cth}
    return ["### c_thresh sweep (GAP shipped, scripted user, paper protocol)", "",
            markdown_table(["c_thresh", "Net Saved (%)", "Perturbed (%)", "F1",
                            "reference (its GAP knobs): net / perturbed / F1"], body), ""]


def _paper_ablations_section(rows: dict, main: dict | None, rep: dict) -> list[str]:
    """GAP's ablations under the paper protocol beside the reference's (``rep["ablations"]``)."""
    keys = KEYS
    abl = []
    if main is not None:
        s0 = main["summary"]
        ref = paper.REFERENCE_ABLATIONS["full"]
        abl.append(["full (shipped GAP)", *[_fmt(s0[k]["mean"], s0[k]["std"], k != "f1") for k in keys],
                    f"{ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.3f}"])
        for slug, (label, options) in PAPER_ABLATIONS.items():
            rr = rows.get(f"paper_ablation_{slug}", [])
            if not rr:
                continue
            s = rr[0]["summary"]
            ref = paper.REFERENCE_ABLATIONS.get(label)
            abl.append([f"{label} ({', '.join(f'{k}={v}' for k, v in options.items())})",
                        *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in keys],
                        f"{ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.3f}" if ref else "–"])
    if len(abl) <= 1:
        return []
    rep["ablations"] = abl
    return ["### GAP ablations (scripted user, paper protocol)", "",
            markdown_table(["variant", "Net Saved (%)", "Perturbed (%)", "F1", "reference: net / perturbed / F1"],
                           abl), "",
            "The reference's acceptance-gate and build-upon ablations need its acceptance gate, which only "
            "`preset=harness` has.", ""]


def _assemble_paper(plan: Plan, rows: dict, out: Path | None = None) -> tuple[list[str], dict]:
    """The paper protocol's tables beside the reference harness's own figures."""
    md = ["## The paper protocol (the default: the authors' harness)", "", PROTOCOLS_PARAGRAPH, "",
          "`initiative run` (docs/protocols.md). Mean ± sample sd across households "
          f"{', '.join(plan.households)}. Every table's robots observe what the reference's robots observe, "
          "their own moves and each object's net change per tick (`--observe ticks`, the default).", ""]
    rep: dict[str, Any] = {}
    md += _paper_table2_section(rows, rep, plan.opts.chain_full)
    for h in plan.households:  # every household the reference's cells have counts for (its windows' totals)
        md += _counts_section(rows, plan.opts.chain_full, h)
    md += _chain_section(rows, rep["table2"], out, rep, plan.opts.chain_full)
    md += _act_reset_section(plan, rows, rep)
    main = _row(rows.get("paper_table2", []), "gap", "scripted")
    md += _paper_cthresh_section(rows, main, rep)
    md += _paper_ablations_section(rows, main, rep)
    return md, rep
