"""Closed-loop metrics (paper §4.1.2, docs/metrics.md), over the evaluated days (after warm-up).

- net saved %  = (skipped - undo) / baseline moves x 100
- perturbed %  = corrected / baseline moves x 100
- F1 with TP = skipped, FP = undo + corrected, FN = done as-is

Figures of a household are pooled over its evaluated days (counts summed, then the
ratios taken); a table reports mean and standard deviation across households (population
standard deviation, numpy's default). A ratio whose denominator is zero is reported as 0.

Under the paper protocol (sim/protocols/paper.py) the figures are the reference's effort ledger
(``scripts/effort_ledger.py`` in ``Maithili/GAP``), over per-line outcomes:

- solo = corrected + corrected_repeated + corrected_despite_correct + done_as_is + done_early
  + accepted + skipped + skipped_repeated  (no_need_to_move is outside it)
- net saved % = (done_early + accepted + skipped + skipped_repeated - redirected - undo) / solo
- perturbed % = (corrected + corrected_repeated + corrected_despite_correct + redirected) / solo
- F1 with TP = skipped + accepted, FP = corrected + corrected_despite_correct + undo + redirected,
  FN = done_as_is (the *_repeated, done_early and no_need_to_move lines are in no F1 term)

and tables give the sample standard deviation across households, as the reference's do.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .sim import ledger as L
from .sim.protocols import get_protocol, protocol_of
from .sim.protocols.net import COUNT_KEYS
from .sim.protocols.paper import PAPER_COUNT_KEYS  # noqa: F401  (re-exported: the paper count keys)

HEADLINE = ("net_saved_pct", "perturbed_pct", "f1", "precision", "recall")


def _ratio(a: float, b: float) -> float:
    return float(a) / float(b) if b else 0.0


def ledger_terms(c: Mapping[str, Any], paper: bool | None = None) -> dict[str, Any]:
    """The terms every figure is a ratio of: ``base`` (the denominator), ``saved`` (net of undos), ``hard``
    (perturbed moves), and ``tp``/``fp``/``fn``; under the net protocol or the paper protocol's effort ledger
    (``paper=None``: whichever the counts are). Only sums and differences, so ``c`` may hold numpy arrays
    (report/compare.py bootstraps with it)."""
    if paper is None:
        paper = L.P_AS_IS in c
    if not paper:
        return {"base": c["baseline"], "saved": c["skipped"] - c["undo"], "hard": c["corrected"],
                "tp": c["skipped"], "fp": c["undo"] + c["corrected"], "fn": c["as_is"]}
    savings = c[L.P_EARLY] + c[L.P_ACCEPTED] + c[L.P_SKIPPED] + c[L.P_SKIPPED_REP]
    return {"base": sum(c[k] for k in L.SOLO_OUTCOMES), "saved": savings - c["redirected"] - c["undo"],
            "hard": c[L.P_CORRECTED] + c[L.P_CORRECTED_REP] + c[L.P_CDC] + c["redirected"],
            "tp": c[L.P_SKIPPED] + c[L.P_ACCEPTED], "fp": c[L.P_CORRECTED] + c[L.P_CDC] + c["undo"] + c["redirected"],
            "fn": c[L.P_AS_IS]}


def paper_figures(c: Mapping[str, int]) -> dict[str, float]:
    """The reference's effort-ledger figures from the paper protocol's counts."""
    t = ledger_terms(c, paper=True)
    tp, fp, fn = t["tp"], t["fp"], t["fn"]
    p, r = _ratio(tp, tp + fp), _ratio(tp, tp + fn)
    return {
        "net_saved_pct": 100.0 * _ratio(t["saved"], t["base"]),
        "perturbed_pct": 100.0 * _ratio(t["hard"], t["base"]),
        "precision": p,
        "recall": r,
        "f1": _ratio(2 * tp, 2 * tp + fp + fn),
    }


def effort_balance(counts: Mapping[str, int]) -> int:
    """Moves saved minus moves caused: ``baseline x (net saved % - perturbed %) / 100`` under either protocol
    (the Gymnasium env's reward is its change over a tick)."""
    t = ledger_terms(counts)
    return t["saved"] - t["hard"]


def figures(counts: Mapping[str, int]) -> dict[str, float]:
    """The headline figures from raw counts (the paper protocol's counts get its ledger's figures)."""
    if L.P_AS_IS in counts:
        return paper_figures(counts)
    t = ledger_terms(counts, paper=False)
    tp, fp, fn = t["tp"], t["fp"], t["fn"]
    p, r = _ratio(tp, tp + fp), _ratio(tp, tp + fn)
    return {
        "net_saved_pct": 100.0 * _ratio(t["saved"], t["base"]),
        "perturbed_pct": 100.0 * _ratio(t["hard"], t["base"]),
        "precision": p,
        "recall": r,
        "f1": _ratio(2 * p * r, p + r),
    }


def day_record(led: L.DayLedger) -> dict:
    c = led.counts()
    return {"day": led.day, "name": led.day_name, "evaluated": led.evaluated, **figures(c), "counts": c}


def summarize(ledgers: Iterable[L.DayLedger], evaluated_only: bool = True) -> dict:
    """Pooled figures of one household run, with the break-downs a reader needs to trust them."""
    ledgers = list(ledgers)
    keys = protocol_of(ledgers[0]).count_keys if ledgers else COUNT_KEYS
    counts: Counter = Counter({k: 0 for k in keys})
    reasons: Counter = Counter()
    decisions: Counter = Counter()
    fates: Counter = Counter()
    by_tag: dict[str, Counter] = {}
    missed: Counter = Counter()
    missed_first: Counter = Counter()
    queries = matches = days = 0
    for led in ledgers:
        if evaluated_only and not led.evaluated:
            continue
        days += 1
        for _i, why, first in led.misses:
            missed[why] += 1
            if first:
                missed_first[why] += 1
        counts.update(led.counts())
        reasons.update(r.reason for r in led.rejections)
        decisions.update(led.decisions)
        queries += led.queries
        matches += led.unqueried_matches
        for rm in led.robot_moves:
            fates[rm.fate] += 1
            by_tag.setdefault(rm.tag or "untagged", Counter())[rm.fate] += 1
    tags = {}
    for tag, fc in sorted(by_tag.items()):
        tp = fc[L.HELPFUL] + fc[L.ACCEPTED]
        fp = fc[L.UNDONE] + fc[L.REDIRECTED] + fc[L.CAUSED_CORRECTION]
        total = sum(fc.values())
        tags[tag] = {"moves": total, "precision": _ratio(tp, tp + fp), "helpful": tp, "harmful": fp,
                     "fates": dict(fc)}
    all_moves = sum(v["moves"] for v in tags.values())
    for v in tags.values():
        v["share"] = _ratio(v["moves"], all_moves)
    return {
        **figures(counts),
        "counts": {k: int(counts[k]) for k in keys},
        "evaluated_days": days,
        "rejected_by_reason": dict(sorted(reasons.items())),
        "robot_move_fates": {f: int(fates[f]) for f in L.FATES if fates[f]},
        "by_tag": tags,
        # why the as-is moves were missed (sim/misses.py); the second count: objects' first moves of the day
        "missed_by_reason": dict(missed.most_common()),
        "missed_first_of_day_by_reason": dict(missed_first.most_common()),
        "user": {"queries": queries, "unqueried_matches": matches, "decisions": dict(sorted(decisions.items()))},
    }


def aggregate(per_household: Mapping[str, Mapping], keys: Sequence[str] = HEADLINE, ddof: int = 0) -> dict:
    """Mean and standard deviation across households, for each headline figure.

    ``ddof=0``: the population sd (the net protocol's tables); ``ddof=1``: the sample sd (the paper
    protocol's, as the reference reports; 0 for a single household).
    """
    out = {}
    for k in keys:
        vals = np.array([float(h[k]) for h in per_household.values()], dtype=float)
        std = float(vals.std(ddof=ddof)) if len(vals) > ddof else 0.0
        out[k] = {"mean": float(vals.mean()) if len(vals) else 0.0, "std": std}
    return out


def spread_ddof(protocol: str) -> int:
    """The ddof of a protocol's tables (its rule: sample sd under the paper protocol, population sd under the
    net one)."""
    return get_protocol(protocol).ddof


def fmt_pm(mean: float, std: float, pct: bool) -> str:
    return f"{mean:.1f} ± {std:.1f}" if pct else f"{mean:.3f} ± {std:.3f}"


# --------------------------------------------------------------------------------------------
# The offline sliding-window metric (SLaTe-PRO's get_metrics; experiments/offline.py documents the protocol).
# It lives here so that a robot (SLaTe-PRO's early stopping) can use it without importing the experiments.


def _first_change(seq: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For [A, H, O] parents and [A, O] current parents: first step with a different parent
    (H when none) and the parent at that step (the current one when none)."""
    changed = seq != current[:, None, :]
    any_ = changed.any(axis=1)
    step = np.where(any_, changed.argmax(axis=1), seq.shape[1])
    dest = np.take_along_axis(seq, np.minimum(step, seq.shape[1] - 1)[:, None, :], axis=1)[:, 0, :]
    return step, np.where(any_, dest, current)


def window_counts(current: np.ndarray, predicted: np.ndarray, truth: np.ndarray,
                  mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """TP/FP/FN per window length w = 1..H, pooled over anchors and objects.

    ``current`` [A, O]: parent of each object at each anchor; ``predicted`` and ``truth``
    [A, H, O]: predicted (most likely) and real parent after each of the next H ticks.
    ``mask`` [O] restricts the scored objects (default: all).
    """
    current = np.asarray(current)
    predicted = np.asarray(predicted)
    truth = np.asarray(truth)
    if predicted.shape != truth.shape or predicted.shape[0] != current.shape[0] or predicted.shape[2] != current.shape[1]:
        raise ValueError(f"shapes differ: current {current.shape}, predicted {predicted.shape}, truth {truth.shape}")
    H = predicted.shape[1]
    ps, pd = _first_change(predicted, current)
    gs, gd = _first_change(truth, current)
    keep = np.ones(current.shape, bool) if mask is None else np.broadcast_to(np.asarray(mask, bool)[None, :], current.shape)
    tp, fp, fn = np.zeros(H, np.int64), np.zeros(H, np.int64), np.zeros(H, np.int64)
    for w in range(1, H + 1):
        pc, gc = ps < w, gs < w
        pdw = np.where(pc, pd, current)
        gdw = np.where(gc, gd, current)
        tp[w - 1] = (pc & gc & (pdw == gdw) & keep).sum()
        fp[w - 1] = (pc & (pdw != gdw) & keep).sum()
        fn[w - 1] = (gc & (pdw != gdw) & keep).sum()
    return {"tp": tp, "fp": fp, "fn": fn}
