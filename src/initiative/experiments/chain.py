"""The measured decomposition: from our shipped learned robot to its ``preset=harness``, one knob group at a time.

Each learned method's chain starts at the robot as shipped and adds one named group of the reference harness's
knobs per step (the groups are the robot's ``PRESETS["harness"]`` split by what they change), ending at
``preset=harness``; every step is a measured row under the paper protocol (scripted user, every household of
the run), and the reference's own cell closes the chain. The report's cause line for a method is generated from
its measured chain (:func:`cause_line`): the steps that move the figures most, and what is left between the last
step and the reference. Nothing here is hand-written about the size or sign of a step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from . import paper

KEYS = (("net_saved_pct", "net saved", 1), ("perturbed_pct", "perturbed", 1), ("f1", "F1", 3))


@dataclass(frozen=True)
class Step:
    """One step of a chain: the knobs it adds (``knobs``) and the robot options it runs with (cumulative)."""

    slug: str
    label: str
    knobs: Mapping[str, Any]
    options: Mapping[str, Any] = field(default_factory=dict)
    privileged: bool = False  # the step hands the robot the data set's activity labels
    robot: str | None = None  # a probe's robot (``module:factory``); None: the method itself


# (slug, label, knob names, privileged): the harness preset's knobs in named groups, in the order they are added
GROUPS: dict[str, list[tuple[str, str, tuple[str, ...], bool]]] = {
    "streak": [
        ("act", "act at confidence >= 0 with a 3-tick look-ahead, uncapped", ("threshold", "horizon", "max_moves"),
         False),
        # the order puts the cheap groups first: any-node destinations cost hours per household on top of our
        # 2,000-transition rehearsal buffer and minutes on the new 5-day window alone (docs/baselines-harness.md)
        ("l2", "L2 continual learning on the new 5-day window (no rehearsal)",
         ("cl", "ewc_lambda", "buffer", "round_days"), False),
        ("model", "node-identity features, hidden size 20", ("features", "hidden"), False),
        ("destinations", "any node as a destination, with the containment ban", ("candidates", "guard_children"),
         False),
        ("epochs", "500 epochs at batch 1 each round, no early stopping",
         ("early_stop", "max_epochs", "warm_epochs", "batch"), False),
    ],
    "slatepro": [
        ("act", "act one tick ahead at confidence >= 0, every candidate", ("horizon", "threshold", "max_moves"), False),
        ("activity", "the schedule's activity as input (privileged)", ("activity_input",), True),
        ("fresh", "a fresh model each round, up to 450 epochs, patience 40", ("fresh", "max_epochs", "patience"),
         False),
    ],
    "nopa": [
        ("w_m", "w_m = 5", ("w_m",), False),
        ("lm_steps", "L_M in plan steps (100 beyond the first 15, minimum over particles, L_H = 1)",
         ("lm_units", "L_max", "lm_reduce", "L_H"), False),
        ("labels", "episodes from the data set's activity segments (privileged)", ("episodes",), True),
        ("resample", "resample only when every particle is rejected", ("replenish",), False),
        ("network", "the larger goal network with a weighted loss", ("hidden", "weighted"), False),
        ("gate", "the plan-order gate (one edge per object: its earliest planned destination)",
         ("plan_order_gate",), False),
        ("counts", "the reference's goal form (how often each (object, destination) move is made in the episode, "
         "4 count bins, one softmax per predicate; no repeat cut)", ("goals",), False),
    ],
    "gap": [
        ("lead_gate", "no lead-time gate", ("lead_gate",), False),
        ("accept", "acceptance gate with build-upon credit and back-off",
         ("accept_rule", "accept_credit", "accept_prior_success", "accept_prior_reject", "accept_gamma",
          "backoff_minutes"), False),
        ("precedence", "graph-derived precedence factor", ("precedence", "epsilon"), False),
        ("ab0", "AB0 training rows as the robot can judge them (only its moves that ended helpful by what followed; "
                "the reference keeps those the person skipped)", ("train_on",), False),
        ("scores", "the reference's candidate scores (decayed beam sum, successor smoothing, several per object)",
         ("score", "smoothing", "one_per_object", "rank_by", "skip_done"), False),
        ("upcoming", "the reference's upcoming goals (next goal only, P(next) >= 0.5 within 60 min, open goals in, "
         "prepared goals out of the history)", ("upcoming", "upcoming_open", "history_prepared"), False),
        ("robot_filter", "robot moves in the particle filter as the reference's (each open goal's marker with a "
         "path to the node advances by its own draw, never back; a person's move may open a goal from a node the "
         "robot placed today)", ("robot_filter",), False),
        ("filter_rules", "the filter's bookkeeping as the reference's (a done set with the re-observation credit, "
         "timescales from the curation, time charged at each person's move, no opening when full, a stochastic "
         "close at the end)", ("filter_rules",), False),
        ("done_from", "the precedence factor's P(step done) from the filter's own done sets (the reference's "
         "actuation_view: a person's move counts in the goal its particle gave it to, an undone placement is "
         "re-armed)", ("done_from",), False),
        ("undo_from", "the filter's undo as the reference's (a person's move straight back from a placement that "
         "survived its first tick, at any time later, instead of within reject_window minutes)", ("undo_from",),
         False),
        ("curator_fit", "the offline curator's thresholds fitted to cut recorded days as the reference's gpt-4o curator "
         "did (its goals and segments per household, A's within-segment gaps; benchmarks/curator_fit.py, no closed "
         "loop)", ("excursion_gap", "link_gap", "goal_match", "link_affinity", "link_same_room"), False),
    ],
}
METHODS = tuple(GROUPS)
# Steps past preset=harness: the reference's components that no knob of ours covers, each measured by a diagnostic
# variant of the robot (robots/gap/probes.py), cumulative like the knob groups: (slug, label, robot, extra options)
PROBES: dict[str, list[tuple[str, str, str, dict[str, Any]]]] = {
    "gap": [
        ("history", "the heaviest particle's segments as the transformer's history (the reference's map_segments; "
         "a diagnostic variant, not a knob)", "initiative.robots.gap.probes:heaviest_particle", {}),
        ("transformer", "the transformer trained as the reference's (no end-of-day class, pre-LN layers, 2 noisy "
         "copies of each day, full batch, cosine lr, 400 epochs, patience 50; a diagnostic variant, not a knob)",
         "initiative.robots.gap.probes:reference_transformer",
         {"max_epochs": 400, "batch_days": 100000, "warm_patience": 50}),
        ("stamps", "the filter's time stamps as the reference's (a person's move seen one tick late, so a robot "
         "advance never keeps a goal from its stale closing; a diagnostic variant, not a knob)",
         "initiative.robots.gap.probes:reference_stamps",
         {"max_epochs": 400, "batch_days": 100000, "warm_patience": 50}),
        ("rows", "the days it learns from as the reference's frames (one move per object and tick: no placement the "
         "person moved on in its own tick; a diagnostic variant, not a knob)",
         "initiative.robots.gap.probes:reference_rows",
         {"max_epochs": 400, "batch_days": 100000, "warm_patience": 50}),
    ],
}
# Bounds beside a chain, not steps of it: ``preset=harness`` with one component handed privileged information no
# deployable robot has, to measure how far that component moves the harness figures when it is as good as the
# data set can make it: (slug, label, extra options). Each runs the method itself (no probe variant).
BOUNDS: dict[str, list[tuple[str, str, dict[str, Any]]]] = {
    "gap": [
        ("curator", "preset=harness with the data set's activity labels as its curator (`curator=label`: "
         "the most accurate grounding there is; a bound beside the chain, not a step of it)", {"curator": "label"}),
    ],
}
# What the reference ran that no step measures, and why (the report prints it under the chain)
UNMEASURED = {
    "gap": "the reference's goals come from a gpt-4o LLM curator (ours from the offline one, whose thresholds the "
           "curator_fit step sets to cut days as finely as gpt-4o did: the same counts, not the same segments); "
           "`curator=llm` runs ours with a configured endpoint, which this reproduce had none of; the bound below "
           "hands the harness the data set's own activity labels as its curator instead. And the reference trains "
           "on days its harness rebuilds from the person's skips (only the robot moves the person skipped), which "
           "no robot observes and the loop does not hand one: benchmarks/gap_harness_trajectory.py measures that "
           "step outside the reproduce (docs/gap-harness.md, \"The days GAP learns from\")",
}
# Steps whose cells cost far beyond the reproduce's budget on 2 cores (measured on household A, this machine shared;
# docs/baselines-harness.md "Cost"): the default reproduce lists them as not run; ``include_expensive`` runs them.
EXPENSIVE = {
    ("streak", "epochs"): "500 epochs at batch 1: ~15 ms per optimizer step, 540 steps an epoch, ~67 CPU min a "
                          "round, 14 rounds: ~16 CPU h per household",
    ("slatepro", "fresh"): "a fresh model each round with patience 40 on up to 75 days at batch 1: ~1 CPU h or more "
                           "per household",
}


def harness_preset(method: str) -> dict[str, Any]:
    """The robot's ``PRESETS["harness"]`` (the values it changes from the dataclass defaults)."""
    if method == "gap":
        from ..robots.gap.config import PRESETS
    elif method == "streak":
        from ..robots.streak import PRESETS
    elif method == "slatepro":
        from ..robots.slatepro import PRESETS
    elif method == "nopa":
        from ..robots.nopa import PRESETS
    else:
        raise KeyError(method)
    return dict(PRESETS["harness"])


def chain_steps(method: str) -> list[Step]:
    """shipped, then one step per knob group (cumulative), ending at ``preset=harness``.

    For STREAK, SLaTe-PRO and NOPA the shipped robot is the dataclass defaults, so the last group's options
    equal the preset exactly (a test checks it); GAP's shipped preset has knobs of its own, so its chain adds
    the harness groups on top of them and closes with ``preset=harness`` (the shipped extras off)."""
    preset = harness_preset(method)
    steps = [Step("shipped", "shipped", {}, {})]
    options: dict[str, Any] = {}
    privileged = False
    covered: set[str] = set()
    for slug, label, names, priv in GROUPS[method]:
        knobs = {k: preset[k] for k in names if k in preset}
        covered |= set(names)
        options = {**options, **knobs}
        privileged = privileged or priv
        steps.append(Step(slug, label, knobs, dict(options), privileged))
    left = {k: v for k, v in preset.items() if k not in covered}
    if method == "gap" or left:
        steps.append(Step("harness", "preset=harness" + (" (our shipped extras off)" if method == "gap" else ""),
                          left, {"preset": "harness"}, privileged))
    return steps


def probe_steps(method: str) -> list[Step]:
    """The diagnostic steps after ``preset=harness`` (:data:`PROBES`), each on top of the one before it."""
    out: list[Step] = []
    options: dict[str, Any] = {"preset": "harness"}
    for slug, label, robot, extra in PROBES.get(method, []):
        options = {**options, **extra}
        out.append(Step(slug, label, dict(extra), dict(options), False, robot))
    return out


def bound_steps(method: str) -> list[Step]:
    """The :data:`BOUNDS` of ``method``, each on top of ``preset=harness`` alone (not of each other)."""
    return [Step(slug, label, dict(extra), {"preset": "harness", **extra}, True)
            for slug, label, extra in BOUNDS.get(method, [])]


def bound_sweep(method: str, step: Step) -> str:
    return f"paper_chain_{method}_bound_{step.slug}"


def last_run_step(method: str, include_expensive: bool = False) -> tuple[Step, list[Step]]:
    """The last step of ``method``'s chain the reproduce runs, and the steps after it that it leaves out (the
    :data:`EXPENSIVE` ones and what follows them; none with ``include_expensive``)."""
    steps = chain_steps(method)
    for i, st in enumerate(steps):
        if (method, st.slug) in EXPENSIVE and not include_expensive:
            return steps[i - 1], steps[i:]
    return steps[-1], []


def table_harness_sweeps(households: Sequence[str], days: int | None, llm: Mapping[str, Any],
                         methods: Sequence[str], users: Sequence[str], guarded: Mapping[str, Any],
                         include_expensive: bool = False) -> dict[str, Any]:
    """Table II's harness row of every baseline in ``methods`` (all but GAP, whose ``preset=harness`` row is its
    own sweep): the last chain step the reproduce runs, under every user; STREAK meets a reacting user with the
    footnote safeguards ``guarded`` (as its shipped row does). Under the scripted user these are the chain's own
    cells (the same cell ids), so they cost nothing more there."""
    from .sweep import SweepConfig

    out: dict[str, Any] = {}
    for m in methods:
        if m == "gap":
            continue
        step, _left = last_run_step(m, include_expensive)
        base = dict(robots=[m], loop={"protocol": "paper"}, households=list(households), days=days, llm=dict(llm))
        plain = [u for u in users if m != "streak" or u == "scripted"]
        out[table_harness_sweep(m)] = SweepConfig(name=table_harness_sweep(m), users=plain,
                                                  robot_options=dict(step.options), **base)
        if m == "streak" and any(u != "scripted" for u in users):
            out[table_harness_sweep(m) + "_guarded"] = SweepConfig(
                name=table_harness_sweep(m) + "_guarded", users=[u for u in users if u != "scripted"],
                robot_options={**step.options, **guarded}, **base)
    return out


def table_harness_sweep(method: str) -> str:
    """The sweep of ``method``'s harness row in Table II (paper protocol)."""
    return f"paper_table2_{method}_harness"


def table_harness_label(method: str, title: str, include_expensive: bool = False) -> str:
    """The row's name in Table II: what of the reference's knobs it has, and which it lacks (not run)."""
    _step, left = last_run_step(method, include_expensive)
    if not left:
        return f"{title} (reference knobs, preset=harness)"
    return f"{title} (reference knobs without: {left[0].label})"


def sweep_name(method: str, step: Step) -> str:
    return f"paper_chain_{method}_{step.slug}"


def harness_sweep(method: str) -> str:
    """The sweep that runs ``method``'s last chain step (its preset=harness values)."""
    return sweep_name(method, chain_steps(method)[-1])


def chain_sweeps(households: Sequence[str], days: int | None, llm: Mapping[str, Any], methods: Sequence[str],
                 have_rows: Mapping[str, Any] | None = None, include_expensive: bool = False) -> dict[str, Any]:
    """The chain's cells as sweeps (paper protocol, scripted user). The shipped step and a GAP ``preset=harness``
    step are the reproduce's own Table II cells (``have_rows`` names the sweeps that already run them); the
    :data:`EXPENSIVE` steps (and every step after them) only with ``include_expensive``."""
    from .sweep import SweepConfig

    def sweep(name: str, robot: str, st: Step) -> SweepConfig:
        return SweepConfig(name=name, robots=[robot], users=["scripted"], loop={"protocol": "paper"},
                           robot_options=dict(st.options), households=list(households), days=days, llm=dict(llm))

    out: dict[str, Any] = {}
    for m in methods:
        for st in chain_steps(m)[1:] + probe_steps(m):
            if (m, st.slug) in EXPENSIVE and not include_expensive:
                break
            if m == "gap" and st.slug == "harness" and have_rows and "paper_table2_gap_harness" in have_rows:
                continue
            out[sweep_name(m, st)] = sweep(sweep_name(m, st), st.robot or m, st)
        for st in bound_steps(m):
            out[bound_sweep(m, st)] = sweep(bound_sweep(m, st), m, st)
    return out


def not_run(methods: Sequence[str], include_expensive: bool = False) -> list[str]:
    """One line per chain step the reproduce leaves out, with its measured cost."""
    if include_expensive:
        return []
    return [f"measured chain, {m}: the step '{st.label}' and after ({EXPENSIVE[(m, st.slug)]}; "
            "`reproduce --chain-full` runs it)"
            for m in methods for st in chain_steps(m) if (m, st.slug) in EXPENSIVE]


def measured_chain(method: str, rows: Mapping[str, list[dict]]) -> list[dict]:
    """[{step, label, privileged, summary}] for every step whose cell ran, from the reproduce's rows."""
    out = []
    for st in chain_steps(method) + probe_steps(method):
        if st.slug == "shipped":
            src = [r for n in ("paper_table2", "paper_table2_streak") for r in rows.get(n, [])]
            r = next((r for r in src if r["robot"] == method and r["user"] == "scripted"
                      and not r.get("robot_options")), None)
        elif method == "gap" and st.slug == "harness" and rows.get("paper_table2_gap_harness"):
            r = next((r for r in rows["paper_table2_gap_harness"] if r["user"] == "scripted"), None)
        else:
            r = next((r for r in rows.get(sweep_name(method, st), []) if r["user"] == "scripted"), None)
        if r is not None:
            out.append({"step": st.slug, "label": st.label, "privileged": st.privileged, "summary": r["summary"],
                        "probe": st.robot is not None})
    return out


def measured_bounds(method: str, chain: Sequence[Mapping[str, Any]], rows: Mapping[str, list[dict]]) -> list[dict]:
    """[{step, label, summary, change}] for every bound whose cells ran; ``change`` is from the chain's
    ``preset=harness`` step (None when that step did not run)."""
    base = next((c["summary"] for c in chain if c["step"] == "harness"), None)
    out = []
    for st in bound_steps(method):
        r = next((r for r in rows.get(bound_sweep(method, st), []) if r["user"] == "scripted"), None)
        if r is None:
            continue
        change = None if base is None else {k: _mean(r["summary"], k) - _mean(base, k) for k, _l, _d in KEYS}
        out.append({"step": st.slug, "label": st.label, "summary": r["summary"], "change": change})
    return out


def bound_line(bound: Mapping[str, Any]) -> str:
    """One sentence from a measured bound: its figures and how far it moves ``preset=harness``."""
    s = bound["summary"]
    text = f"{bound['label']}: " + " / ".join(f"{_mean(s, k):.{d}f}" for k, _l, d in KEYS) + " (net saved / perturbed / F1)"
    if bound["change"] is not None:
        text += ", from preset=harness " + ", ".join(f"{label} {bound['change'][k]:+.{d}f}" for k, label, d in KEYS)
    return text


def _curation(row: Mapping[str, Any] | None) -> dict[str, tuple[int, int, float | None]]:
    """household -> (goals, segments, stale minutes at the last retraining) from a GAP row's robot_report."""
    out = {}
    for hh, h in ((row or {}).get("households") or {}).items():
        rr = h.get("robot_report") or {}
        cur = rr.get("curator") or {}
        if "goals" not in cur:
            continue
        ts = rr.get("filter_timescales") or []
        out[hh] = (len(cur["goals"]), sum(int(g.get("count", 0)) for g in cur["goals"]),
                   float(ts[-1]["stale_minutes"]) if ts else None)
    return out


def curation_line(rows: Mapping[str, list[dict]]) -> str | None:
    """How finely GAP's ``preset=harness`` curator (and the curator bound's labels) cut the closed loop's days,
    beside the reference's gpt-4o curation (experiments/data/reference_curation.json), from the cells' robot
    reports: the goals kept, the segments, and the stale gap its filter derived at the last retraining."""
    from .reference_curation import reference_curation, reference_timescales

    def scripted(sweep: str) -> dict | None:
        return next((r for r in rows.get(sweep, []) if r.get("user") == "scripted"), None)

    parts = []
    for name, sweep in [("preset=harness", "paper_table2_gap_harness"),
                        *[(f"the {st.slug} bound", bound_sweep("gap", st)) for st in bound_steps("gap")]]:
        c = _curation(scripted(sweep))
        if not c:
            continue
        hh = sorted(c)
        stale = " / ".join("–" if c[k][2] is None else f"{c[k][2]:.0f}" for k in hh)
        parts.append(f"{name} {' / '.join(str(c[k][0]) for k in hh)} goals and "
                     f"{' / '.join(f'{c[k][1]:,}' for k in hh)} segments on {' / '.join(hh)}, stale gap {stale} min")
    if not parts:
        return None
    ref = reference_curation()["activities"]
    hh = sorted(ref)
    goals = " / ".join(str(ref[k]["goals"]) for k in hh)
    segments = " / ".join(f"{ref[k]['segments']:,}" for k in hh)
    parts.append(f"the reference's gpt-4o {goals} goals and {segments} segments over {ref[hh[0]]['curated_days']} "
                 f"days, stale gap {reference_timescales('A')[0]:.0f} min on A")
    return "; ".join(parts)


def _mean(summary: Mapping[str, Any], key: str) -> float:
    v = summary[key]
    return float(v["mean"] if isinstance(v, Mapping) else v)


def step_deltas(chain: Sequence[Mapping[str, Any]]) -> list[dict]:
    """Each step's change of net saved and perturbed (points) and F1 from the step before it."""
    out = []
    for prev, cur in zip(chain, chain[1:]):
        out.append({"step": cur["step"], "label": cur["label"],
                    **{k: _mean(cur["summary"], k) - _mean(prev["summary"], k) for k, _l, _d in KEYS}})
    return out


def cause_line(method: str, chain: Sequence[Mapping[str, Any]], top: int = 2,
               reference: Mapping[str, Any] | None = None) -> str:
    """One sentence from the measured chain: the ``top`` steps that move net saved and perturbed most (by the
    sum of the two changes' sizes), and what remains between the chain's last step and the reference."""
    if len(chain) < 2:
        return "chain not measured in this run"
    deltas = step_deltas(chain)
    ranked = sorted(deltas, key=lambda d: -(abs(d["net_saved_pct"]) + abs(d["perturbed_pct"])))[:top]
    parts = [f"{d['label']} ({d['net_saved_pct']:+.1f} net saved, {d['perturbed_pct']:+.1f} perturbed)"
             for d in ranked]
    knobs = _knob_steps(chain)
    complete = method not in GROUPS or knobs[-1]["step"] == chain_steps(method)[-1].slug
    end = "preset=harness" if complete else f"'{knobs[-1]['label']}' (the later steps were not run)"
    beyond = len(chain) - len(knobs)
    if beyond:
        end += f" and {beyond} diagnostic step{'s' if beyond > 1 else ''} past it"
    text = f"measured chain from shipped to {end}: the largest steps are " + "; ".join(parts)
    ref = reference if reference is not None else paper.REFERENCE_TABLE2.get(method, {}).get("scripted")
    if ref:
        last = chain[-1]["summary"]
        rest = ", ".join(f"{label} {_mean(last, k) - ref[k][0]:+.{d}f}" for k, label, d in KEYS)
        text += f"; left between the last step and the reference: {rest}"
    return text


def _knob_steps(chain: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The chain without its diagnostic steps past ``preset=harness`` (:data:`PROBES`)."""
    return [c for c in chain if not c.get("probe")]


def shipped_line(method: str, chain: Sequence[Mapping[str, Any]]) -> str:
    """One sentence from the measured chain: the shipped robot against the chain's last step, and why the shipped
    configuration stays the default either way (a default picked on these households' closed-loop figures would
    be fitted to the test; ours were chosen on generated households and training days)."""
    chain = _knob_steps(chain)  # the robot as its options can run it: the diagnostic variants are no default
    if len(chain) < 2 or chain[0]["step"] != "shipped":
        return "not compared in this run"
    first, last = chain[0]["summary"], chain[-1]["summary"]
    dn = _mean(first, "net_saved_pct") - _mean(last, "net_saved_pct")
    dp = _mean(first, "perturbed_pct") - _mean(last, "perturbed_pct")
    top = max(step_deltas(chain), key=lambda d: abs(d["net_saved_pct"]) + abs(d["perturbed_pct"]))
    end = "preset=harness" if chain[-1]["step"] == chain_steps(method)[-1].slug else f"'{chain[-1]['label']}'"
    verdict = ("the shipped robot is the stronger here" if dn >= 0 and dp <= 0 else
               "the reference's knobs are the stronger here" if dn <= 0 and dp >= 0 else
               "neither is stronger on both figures here")
    return (f"shipped against {end}: {dn:+.1f} net saved, {dp:+.1f} perturbed ({verdict}; the step that moves it "
            f"most is '{top['label']}'). The shipped configuration stays the default either way: it was chosen on "
            "generated households and training days, and a default picked on these figures would be fitted to the "
            "scored households")


def chain_section(rows: Mapping[str, list[dict]], methods: Sequence[str] = METHODS) -> tuple[list[str], dict]:
    """The report's markdown for every measured chain, and {method: cause line}."""
    from .tables import markdown_table

    md: list[str] = []
    causes: dict[str, str] = {}
    for m in methods:
        chain = measured_chain(m, rows)
        if len(chain) < 2:
            continue
        causes[m] = cause_line(m, chain)
        body = []
        prev = None
        for c in chain:
            s = c["summary"]
            delta = "–" if prev is None else " / ".join(
                f"{_mean(s, k) - _mean(prev, k):+.{d}f}" for k, _l, d in KEYS)
            body.append([c["label"] + (" *(privileged)*" if c["privileged"] else ""),
                         *[f"{_mean(s, k):.{d}f}" for k, _l, d in KEYS], delta])
            prev = s
        ref = paper.REFERENCE_TABLE2.get(m, {}).get("scripted")
        if ref:
            body.append(["reference harness (its own cell)", *[f"{ref[k][0]:.{d}f}" for k, _l, d in KEYS], "–"])
        if not md:
            md += ["### From our shipped robot to the reference's knobs, one knob group at a time", "",
                   "Paper protocol, scripted user, mean over the run's households, one run per step (seed 0; "
                   "the seed spread of the shipped and harness rows is in the headline tables); each step adds the "
                   "named knobs to the step above it (docs/baselines-harness.md maps each to the reference's flag or file). "
                   "Rows marked privileged hand the robot the data set's activity labels.", ""]
        md += [f"**{m}**", "", markdown_table(["step", "Net Saved (%)", "Perturbed (%)", "F1",
                                               "change: net / perturbed / F1"], body), "",
               f"Cause ({m}): {causes[m]}.", ""]
        if m in UNMEASURED:
            md += [f"Not measured ({m}): {UNMEASURED[m]}.", ""]
        for b in measured_bounds(m, chain, rows):
            md += [f"Bound ({m}, {b['step']}; privileged): {bound_line(b)}.", ""]
        if m == "gap" and (cur := curation_line(rows)):
            md += [f"Curation (gap; scripted user, seed 0, the closed loop's curated days): {cur}.", ""]
        md += [f"Shipped ({m}): {shipped_line(m, chain)}.", ""]
    return md, causes


__all__ = ["Step", "GROUPS", "METHODS", "EXPENSIVE", "PROBES", "BOUNDS", "UNMEASURED", "not_run", "chain_steps",
           "probe_steps", "bound_steps", "bound_sweep", "measured_bounds", "bound_line", "curation_line",
           "chain_sweeps", "harness_sweep", "sweep_name", "measured_chain", "step_deltas", "cause_line", "chain_section", "harness_preset",
           "last_run_step", "table_harness_sweeps", "table_harness_sweep", "table_harness_label", "shipped_line"]
