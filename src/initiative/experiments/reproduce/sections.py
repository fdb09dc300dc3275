"""The net protocol's part of the report, one function per section (Table II, Table I, Table III, ...).

Each section reads the grouped rows of the cells (``rows``: experiment -> rows, see :func:`..sweep.group_results`),
returns its markdown lines and puts its figures into the report dict ``rep`` under its own key; :func:`_assemble`
calls them in the report's order (which is also the order of ``results.json``'s keys).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

from .. import paper
from ..runner import code_version, combined_data_version
from ..tables import markdown_table
from .common import _fmt, _last_days_summary, _public_row, _row
from .plan import METHOD_NAMES, STREAK_SAFEGUARDS, Plan

KEYS3 = ("net_saved_pct", "perturbed_pct", "f1")


def _frame(plan: Plan, households) -> dict[str, Any]:
    """What every report starts with: the households, days, skipped experiments, versions and machine."""
    return {"households": plan.households, "days": plan.n_days, "quick": plan.opts.quick, "not_run": plan.skipped,
            "code_version": code_version(), "data_version": combined_data_version(households),
            "environment": {"python": platform.python_version(), "platform": platform.platform(),
                            "cpus": os.cpu_count()}}


def _table2_section(plan: Plan, rows: dict, t2: list[dict], rep: dict) -> list[str]:
    """Table II: every method under every user, beside the paper's Table II (``rep["table2"]``)."""
    users = plan.users
    header = ["Method"]
    for u in users:
        header += [f"{u}: Net Saved (%) ↑", f"{u}: Perturbed (%) ↓", f"{u}: F1 ↑"]
    body, table2 = [], {}
    gap_paper = rows.get("table2_gap_paper", [])
    table_rows = [(m, t2) for m in plan.robots]
    if gap_paper and "gap" in plan.robots:
        k = plan.robots.index("gap")
        table_rows.insert(k + 1, ("gap-paper", gap_paper))
    for m, source in table_rows:
        name = {"gap": "GAP (shipped)", "gap-paper": "GAP (paper configuration)"}.get(m, METHOD_NAMES.get(m, m)) \
            if gap_paper else METHOD_NAMES.get(m, m)
        line = [name]
        for u in users:
            r = _row(source, "gap" if m == "gap-paper" else m, u)
            if r is None:
                line += ["–"] * 3
                continue
            s = r["summary"]
            table2.setdefault(m, {})[u] = s
            line += [_fmt(s["net_saved_pct"]["mean"], s["net_saved_pct"]["std"], True),
                     _fmt(s["perturbed_pct"]["mean"], s["perturbed_pct"]["std"], True),
                     _fmt(s["f1"]["mean"], s["f1"]["std"], False)]
        body.append(line)
    rep["table2"] = table2
    paper_rows = []
    for m, per_user in paper.TABLE2.items():
        line = [f"{METHOD_NAMES.get(m, m)} (paper)"]
        for u in ("llm", "scripted"):
            p = per_user[u]
            line += [_fmt(*p["net_saved_pct"], True), _fmt(*p["perturbed_pct"], True), _fmt(*p["f1"], False)]
        paper_rows.append(line)
    md = ["## Table II: closed-loop performance", "",
          f"Mean ± std across households {', '.join(plan.households)}; {plan.n_days} days each, the first 5 "
          "observed without acting.", "", markdown_table(header, body), "",
          "The paper's Table II (LLM user, then scripted user):", "",
          markdown_table(["Method", "LLM: Net Saved (%)", "LLM: Perturbed (%)", "LLM: F1", "scripted: Net Saved (%)",
                          "scripted: Perturbed (%)", "scripted: F1"], paper_rows), ""]
    return md + _table2_notes(plan, rows)


def _table2_notes(plan: Plan, rows: dict) -> list[str]:
    """What Table II's rows stand for: STREAK's safeguards, the stand-in for the LLM user, the two GAP rows."""
    md: list[str] = []
    if "table2_streak_guarded" in rows:
        md += [f"STREAK runs against the reacting user(s) with the paper's footnote safeguards "
               f"({', '.join(f'{k}={v}' for k, v in STREAK_SAFEGUARDS.items())}), against the scripted user as "
               "published.", ""]
    if "llm" not in plan.users:
        md += ["Our `adaptive` column is the rule-based stand-in for the paper's LLM user (no endpoint or cache "
               "was configured); it follows the LLM prompt's rules without an LLM, so compare its *direction*, not "
               "its exact figures, with the paper's LLM-user column.", ""]
    if rows.get("table2_gap_paper", []):
        md += ["*GAP (shipped)* is `--robot gap` as installed; *GAP (paper configuration)* is `--robot gap "
               "--robot-opt preset=paper`, the paper's §6 values (docs/gap.md lists what differs and where each "
               "shipped value was chosen).", ""]
    return md


def _miss_section(plan: Plan, sources: list[tuple[str, list[dict]]]) -> list[str]:
    """Where recall goes (scripted user): the as-is moves of every method by miss reason (sim/misses.py)."""
    body = []
    for m, source in sources:
        r = _row(source, "gap" if m == "gap-paper" else m, "scripted")
        if r is None or m == "nothing":
            continue
        agg: dict[str, int] = {}
        for h in r["households"].values():
            for k, v in (h.get("missed_by_reason") or {}).items():
                agg[k] = agg.get(k, 0) + int(v)
        total = sum(agg.values())
        if not total:
            continue
        top = sorted(agg.items(), key=lambda kv: -kv[1])[:5]
        name = "GAP (paper configuration)" if m == "gap-paper" else METHOD_NAMES.get(m, m)
        body.append([name, str(total), "; ".join(f"{k} {100 * v / total:.0f}%" for k, v in top)])
    if not body:
        return []
    return ["### Where recall goes (scripted user)", "",
            "Every planned move the person did as-is (a false negative) with why the robot missed it, summed over "
            "households (`initiative explain RUN_DIR` shows one run; reasons in docs/gap.md).", "",
            markdown_table(["Method", "as-is moves", "largest reasons (share of as-is moves)"], body), ""]

def _effort_section(plan: Plan, t2: list[dict]) -> list[str]:
    """Robot effort (scripted user): what the paper's metrics do not charge."""
    eff_rows = []
    for m in plan.robots:
        r = _row(t2, m, "scripted")
        if r is None or m == "nothing":
            continue
        tot = {k: sum(h["counts"][k] for h in r["households"].values()) for k in ("robot_moves", "unresolved", "rejected")}
        days = sum(h["evaluated_days"] for h in r["households"].values()) or 1
        fates: dict[str, int] = {}
        for h in r["households"].values():
            for k, v in h.get("robot_move_fates", {}).items():
                fates[k] = fates.get(k, 0) + v
        n = tot["robot_moves"] or 1
        eff_rows.append([METHOD_NAMES.get(m, m), f"{tot['robot_moves'] / days:.1f}",
                         f"{100 * fates.get('helpful', 0) / n:.0f}",
                         f"{100 * (fates.get('corrected', 0) + fates.get('undone', 0) + fates.get('redirected', 0)) / n:.0f}",
                         f"{100 * tot['unresolved'] / n:.0f}", f"{100 * fates.get('superseded', 0) / n:.0f}",
                         str(tot["rejected"])])
    if not eff_rows:
        return []
    return ["### Robot effort (scripted user)", "",
            "The paper's metrics charge a robot move only when the person undoes or corrects it. These columns show "
            "the rest: moves that nobody touched again that day (*unresolved*) or that the robot itself moved again "
            "(*superseded*) cost the robot effort and change the home without helping.", "",
            markdown_table(["Method", "robot moves per day", "made a move skipped (%)", "caused a correction (%)",
                            "unresolved (%)", "superseded (%)", "rejected"], eff_rows), ""]


def _decisions_section(plan: Plan, t2: list[dict]) -> list[str]:
    """The reacting users' decisions (queries, allow, undo, redirect) per method."""
    dec_rows = []
    for m in plan.robots:
        for u in plan.users:
            if u == "scripted":
                continue
            r = _row(t2, m, u)
            if r is None:
                continue
            agg: dict[str, int] = {}
            q = 0
            for h in r["households"].values():
                q += h["user"]["queries"]
                for k, v in h["user"]["decisions"].items():
                    agg[k] = agg.get(k, 0) + v
            dec_rows.append([METHOD_NAMES.get(m, m), u, str(q), str(agg.get("allow", 0)), str(agg.get("undo", 0)),
                             str(agg.get("redirect", 0))])
    if not dec_rows:
        return []
    return ["### Adaptive user decisions (all households)", "",
            markdown_table(["Method", "user", "queries", "allow", "undo", "redirect"], dec_rows), ""]


TABLE1_TEXT = [
    "Mean ± std across households. Drop = offline F1 − closed-loop F1, with a 95 % interval from a "
    "bootstrap over days (offline test days and closed-loop days resampled within each household). The "
    "window F1 (30 min) is the figure SLaTe-PRO publishes; the event F1 scores each proposed move once, "
    "as the closed loop does. *Collapse* = closed-loop F1 at most half the offline window F1, with an "
    "interval above zero.", "",
    "**Like with like.** The paper's \"offline F1\" values (SLaTe-PRO 0.634, STREAK 0.677) are the "
    "average *precision* of the reference harness's own offline replication; the F1s there are 0.517 and "
    "0.582 (its DESIGN, offline replication table). So the paper's drop to the closed loop (0.634 → 0.264) "
    "compares a precision with an F1; its F1-to-F1 drop is 0.517 → 0.264 (SLaTe-PRO) and 0.582 → 0.296 "
    "(STREAK). Below, our offline precision stands beside the reference's offline precision and our F1s "
    "beside its F1s; our drops are F1 to F1.", ""]


def _table1_line(m: str, res: dict, t: dict, table2: dict, users: list[str]) -> list[str]:
    """One method's Table I row: offline window and event figures, closed-loop F1s, drops, the reference's."""
    from ..table1 import fmt_drop

    off = res.get("summary", {}).get("offline", {})
    ev = off.get("event_f1", {})
    win = off.get("window_f1", [])
    w3 = win[2] if len(win) >= 3 else None
    wp = (off.get("window_precision") or [])
    wp3 = wp[2] if len(wp) >= 3 else None
    line = [METHOD_NAMES.get(m, m),
            _fmt(w3["mean"], w3["std"], False) if isinstance(w3, dict) else "–",
            _fmt(wp3["mean"], wp3["std"], False) if isinstance(wp3, dict) else "–",
            _fmt(ev["mean"], ev["std"], False) if ev else "–"]
    for u in users:
        s = table2.get(m, {}).get(u)
        line.append(_fmt(s["f1"]["mean"], s["f1"]["std"], False) if s else "–")
    for kind in ("window", "event"):
        line += [fmt_drop(t["drop"].get(kind, {}).get(u)) for u in users]
    p = paper.TABLE1.get(m, {})
    line.append(f"{p.get('offline_precision', '–')} / {p.get('offline_f1', '–')}")
    line.append(f"{p.get('llm', '–')} / {p.get('scripted', '–')}")
    return line


def _table1_section(plan: Plan, offline: dict, t2: list[dict], rep: dict) -> list[str]:
    """Table I: offline vs closed-loop F1 and the drop between them (``rep["table1"]``)."""
    from ..table1 import method_table1

    users = plan.users
    table2 = rep["table2"]
    md = ["## Table I: offline vs closed-loop F1", ""]
    t1 = {}
    if offline.get("available"):
        body, verdicts = [], []
        for m, res in offline["results"].items():
            off = res.get("summary", {}).get("offline", {})
            closed = {u: _row(t2, m, u) for u in users}
            t = method_table1(res, closed)
            body.append(_table1_line(m, res, t, table2, users))
            verdicts.append(f"- **{METHOD_NAMES.get(m, m)}**: {t['verdict']}.")
            t1[m] = {"offline": off, "closed_loop": {u: table2.get(m, {}).get(u) for u in users},
                     "drop": t["drop"], "verdict": t["verdict"]}
        md += [*TABLE1_TEXT,
               markdown_table(["Method", "offline window F1 (30 min)", "offline window precision (30 min)",
                               "offline event F1",
                               *[f"closed loop F1 ({u})" for u in users],
                               *[f"drop from window F1 ({u})" for u in users],
                               *[f"drop from event F1 ({u})" for u in users],
                               "reference offline: precision (the paper's \"offline F1\") / F1",
                               "paper closed loop F1: LLM / scripted"], body), "", *verdicts, ""]
    else:
        md += [f"Not run: {offline.get('why')}.", ""]
    rep["table1"] = t1
    return md


def _table3_section(plan: Plan, rows: dict, t2: list[dict], rep: dict) -> list[str]:
    """Table III: distribution shift at test time only vs during training (``rep["table3"]``)."""
    t3rows = rows.get("table3", [])
    if not t3rows:
        return []
    body, t3 = [], {}
    for r in t3rows:
        m = r["robot"]
        main = _row(t2, m, "scripted")
        last5 = _last_days_summary(main, 5) if main else None
        s = r["summary"]
        p = paper.TABLE3.get(m, {})
        t3[m] = {"test_only": s, "training": main["summary"] if main else None, "training_last5": last5}
        body.append([METHOD_NAMES.get(m, m),
                     *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in KEYS3],
                     *([_fmt(main["summary"][k]["mean"], main["summary"][k]["std"], k != "f1")
                        for k in KEYS3] if main else ["–"] * 3),
                     *([_fmt(last5[k]["mean"], last5[k]["std"], k != "f1")
                        for k in KEYS3] if last5 else ["–"] * 3),
                     f"{_fmt(*p['test_only']['net_saved_pct'], True)} / {_fmt(*p['training']['net_saved_pct'], True)}"
                     if p else "–"])
    rep["table3"] = t3
    return ["## Table III: distribution shift at test time only vs during training (scripted user)", "",
            f"*Test time only*: the robot observes without acting for all but the last 5 days ("
            f"{max(0, plan.n_days - 5)} warm-up days), so it trains on data free of robot actions; its figures are "
            "over those 5 days. *During training* is the main setting (Table II); its figures are given over all "
            "evaluated days and over the same last 5 days.", "",
            markdown_table(["Method", "test only: Net Saved", "test only: Perturbed", "test only: F1",
                            "training: Net Saved", "training: Perturbed", "training: F1",
                            "training, last 5 days: Net Saved", "… Perturbed", "… F1",
                            "paper net saved: test only / training"], body), ""]


def _cthresh_section(rows: dict, out: Path, rep: dict) -> list[str]:
    """GAP's confidence threshold sweep with its figure (``rep["cthresh"]``)."""
    from ..figures import threshold_figure

    cth = rows.get("cthresh", [])
    if not cth:
        return []
    fig = threshold_figure(cth, "c_thresh", out / "figures" / "cthresh.png",
                           title="GAP, scripted user: effect of the confidence threshold c_thresh")
    body = [[f"{r['robot_options']['c_thresh']:g}",
             *[_fmt(r["summary"][k]["mean"], r["summary"][k]["std"], k in ("net_saved_pct", "perturbed_pct"))
               for k in ("net_saved_pct", "perturbed_pct", "f1", "precision", "recall")]]
            for r in sorted(cth, key=lambda r: r["robot_options"]["c_thresh"])]
    best = max(cth, key=lambda r: r["summary"]["f1"]["mean"])
    rep["cthresh"] = {str(r["robot_options"]["c_thresh"]): r["summary"] for r in cth}
    return ["## Confidence threshold sweep (GAP, scripted user)", "",
            f"![c_thresh sweep](figures/{fig.name})", "",
            markdown_table(["c_thresh", "Net Saved (%)", "Perturbed (%)", "F1", "precision", "recall"], body), "",
            f"Best F1 at c_thresh = {best['robot_options']['c_thresh']:g} (the paper chose {paper.C_THRESH}).", ""]


def _gap_split_rows(u: str, r: dict) -> list[list[str]]:
    """One user's GAP moves by source (current goal, future goal) with their precision, beside the paper's."""
    tags: dict[str, dict[str, float]] = {}
    for h in r["households"].values():
        for tag, v in h["by_tag"].items():
            t = tags.setdefault(tag, {"moves": 0, "helpful": 0, "harmful": 0})
            for k in t:
                t[k] += v[k]
    total = sum(t["moves"] for t in tags.values()) or 1
    out = []
    for tag, t in sorted(tags.items()):
        prec = t["helpful"] / (t["helpful"] + t["harmful"]) if t["helpful"] + t["harmful"] else 0.0
        p = paper.GAP_SPLIT.get("llm" if u != "scripted" else "scripted", {})
        pp = {"current": (1 - p.get("future_share", 0), p.get("precision_current")),
              "future": (p.get("future_share"), p.get("precision_future"))}.get(tag)
        out.append([u, tag, str(t["moves"]), f"{100 * t['moves'] / total:.1f}", f"{prec:.2f}",
                    f"{100 * pp[0]:.1f} / {pp[1]:.2f}" if pp and pp[0] is not None else "–"])
    return out


def _gap_split_section(plan: Plan, t2: list[dict], rep: dict) -> list[str]:
    """GAP: current-goal vs future-goal assistance (``rep["gap_split"]``)."""
    split_rows = []
    for u in plan.users:
        r = _row(t2, "gap", u)
        if r is not None:
            split_rows += _gap_split_rows(u, r)
    if not split_rows:
        return []
    rep["gap_split"] = split_rows
    return ["## GAP: current-goal vs future-goal assistance", "",
            markdown_table(["user", "source", "robot moves", "share (%)", "precision", "paper: share / precision"],
                           split_rows), "",
            "Precision here counts a move as right when it made the person skip a planned move, wrong when it was "
            "undone, redirected or caused a correction (moves that were superseded, neutral or left unresolved "
            "count neither way).", ""]


def _gap_ablations_section(rows: dict, t2: list[dict], rep: dict) -> list[str]:
    """GAP trained on accepted moves only and with the label curator, against Table II's GAP (``rep["ablations"]``)."""
    abl = []
    main = _row(t2, "gap", "scripted")
    for name, exp in (("accepted-only training", "accepted_only"), ("label curator (upper bound on grounding)",
                                                                     "label_curator")):
        rr = rows.get(exp, [])
        if not rr or main is None:
            continue
        s, m0 = rr[0]["summary"], main["summary"]
        abl.append([name, *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in KEYS3],
                    f"{s['net_saved_pct']['mean'] - m0['net_saved_pct']['mean']:+.1f}",
                    f"{s['perturbed_pct']['mean'] - m0['perturbed_pct']['mean']:+.1f}",
                    f"{paper.ACCEPTED_ONLY['net_saved_pct_delta']:+.1f} / {paper.ACCEPTED_ONLY['perturbed_pct_delta']:+.1f}"
                    if exp == "accepted_only" else "–"])
    if not abl:
        return []
    rep["ablations"] = abl
    return ["## GAP ablations (scripted user)", "",
            markdown_table(["variant", "Net Saved (%)", "Perturbed (%)", "F1", "Δ net saved", "Δ perturbed",
                            "paper Δ net saved / Δ perturbed"], abl), ""]


def _timeline_section(plan: Plan, t2: list[dict], households, out: Path) -> list[str]:
    """One day in the closed loop drawn object by object (the report puts it first)."""
    from ...sim.ledger import DayLedger
    from ..figures import timeline

    who = "gap" if "gap" in plan.robots else "oracle"
    r = _row(t2, who, "scripted")
    hk = plan.households[0]
    if r is None or str(plan.timeline_day) not in r["households"][hk].get("ledgers", {}):
        return []
    led = DayLedger.from_dict(r["households"][hk]["ledgers"][str(plan.timeline_day)])
    h = next(x for x in households if x.key == hk)
    fig = timeline(led, h, out / "figures" / "timeline.png",
                   title=f"{METHOD_NAMES.get(who, who)}, scripted user — household {hk}, day {led.day_name}: "
                         f"skipped {led.counts()['skipped']}, as-is {led.counts()['as_is']}, corrected "
                         f"{led.counts()['corrected']}, undo {led.counts()['undo']}")
    return [f"![timeline](figures/{fig.name})", "",
            f"*One day in the closed loop ({METHOD_NAMES.get(who, who)}, household {hk}, {led.day_name}): each row "
            "is an object; dots are the person's planned moves by outcome, triangles the robot's moves.*", ""]


def _theorem_section(plan: Plan, out: Path, rep: dict) -> list[str]:
    """Theorem 1's degradation time bound checked by Monte Carlo, with its figure (``rep["theorem1"]``)."""
    from ..theory import check_theorem, theorem_figure

    cases = check_theorem(runs=4000 if plan.opts.quick else 20000)
    theorem_figure(cases, out / "figures" / "theorem1.png", runs=2000 if plan.opts.quick else 4000)
    rep["theorem1"] = [c.to_dict() for c in cases]
    return ["## Theorem 1 (degradation time bound), Monte Carlo", "",
            markdown_table(["ε0", "k", "δ", "S_deg", "t_deg", "P(degraded by t_deg)", "1 − δ", "holds",
                            "median degradation step", "P without compounding"],
                           [[f"{c.eps0:g}", f"{c.k:g}", f"{c.delta:g}", f"{c.s_deg:.1f}", f"{c.t_deg:.0f}",
                             f"{c.p_degraded:.4f}", f"{c.bound:.2f}", "yes" if c.holds else "NO",
                             f"{c.median_time:.0f}", f"{c.p_without_compounding:.4f}"] for c in cases]), "",
            "![Theorem 1](figures/theorem1.png)", "",
            (f"The bound holds in all {len(cases)} cases" if all(c.holds for c in cases) else
             f"The bound FAILS in {sum(not c.holds for c in cases)} of {len(cases)} cases") +
            f"; the median degradation step is {max(c.median_time / c.t_deg for c in cases):.0%} of t_deg or less, "
            "because errors compound while the proof bounds the non-compounding Bernoulli(ε0) process (last column).",
            ""]


def _finish(rep: dict, md: list[str], rows: dict, records: dict) -> dict:
    """The cells' code versions, the markdown and every sweep's public rows, after the sections."""
    rep["cell_code_versions"] = sorted({rec.get("code_version", "?") for rec in records.values()})
    rep["markdown"] = md
    rep["sweeps"] = {name: [_public_row(r) for r in rr] for name, rr in rows.items()}
    return rep


def _assemble(plan: Plan, rows: dict, offline: dict, households, out: Path, records: dict, by_exp: dict) -> dict:
    """The net protocol's report: its sections in order (the timeline figure first)."""
    rep = _frame(plan, households)
    t2 = rows.get("table2", []) + rows.get("table2_streak", []) + rows.get("table2_streak_guarded", [])
    gap_paper = rows.get("table2_gap_paper", [])
    md = _table2_section(plan, rows, t2, rep)
    md += _miss_section(plan, [(m, t2) for m in plan.robots] + ([("gap-paper", gap_paper)] if gap_paper else []))
    md += _effort_section(plan, t2)
    md += _decisions_section(plan, t2)
    md += _table1_section(plan, offline, t2, rep)
    md += _table3_section(plan, rows, t2, rep)
    md += _cthresh_section(rows, out, rep)
    md += _gap_split_section(plan, t2, rep)
    md += _gap_ablations_section(rows, t2, rep)
    md = _timeline_section(plan, t2, households, out) + md
    md += _theorem_section(plan, out, rep)
    return _finish(rep, md, rows, records)


def _base_report(plan: Plan, households, records: dict, rows: dict) -> dict:
    """The report's frame when only the paper protocol runs (no net-protocol tables)."""
    return _finish(_frame(plan, households), [], rows, records)
