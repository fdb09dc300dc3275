"""``initiative view``: one self-contained HTML page for looking at a run (docs/view.md).

The page holds plotly.js inline (no server, no network): the day's timeline (one row per object, the
person's planned moves coloured by outcome, the robot's moves by fate, hover for details), the per-day
net-saved curve over the run, and the run's table. The timeline needs the per-move ledgers that
``initiative run`` writes to ``RUN_DIR/ledgers/``; a run written before them gets the curve and the table
and a note saying why the timeline is missing.
"""

from __future__ import annotations

import html
import os
from pathlib import Path
from typing import Any, Mapping

from ..atomic import atomic_write
from ..errors import InitiativeError
from ..sim import ledger as L
from ..sim.protocols import protocol_of
from . import store
from .store import resolve_day


def _run(obj: Any, path: str | os.PathLike | None = None) -> tuple[Mapping, Path | None]:
    """A run as (its results, its folder): a Results or a results dict as given, a path read and checked.

    (Not the Results class itself: the view is what Results.view calls, so it does not import it back.)
    """
    if isinstance(obj, Mapping):
        where = path if path is not None else getattr(obj, "path", None)
        return obj, Path(where) if where is not None else None
    return store.load(obj)

# (colour, marker, legend label, what it means) -- the colours follow experiments/figures.py's timeline
OUTCOMES = {
    L.SKIPPED: ("#2ca02c", "circle", "planned move skipped", "the object was already there: the robot saved the move"),
    L.AS_IS: ("#9a9a9a", "circle-open", "planned move done as-is", "the person did it as recorded (not anticipated)"),
    L.CORRECTED: ("#ff7f0e", "x", "planned move corrected", "the person fetched the object from where the robot "
                  "had put it (a perturbed action)"),
    # the paper protocol's per-line tags (sim/protocols/paper.py); its "skipped" and "corrected" are the ones above
    L.P_SKIPPED_REP: ("#98df8a", "circle", "line skipped (repeated)", "a later line of this tick that the same "
                      "robot move answered (saved)"),
    L.P_CORRECTED_REP: ("#ffbb78", "x", "line corrected (repeated)", "a later line of this tick after a robot move "
                        "elsewhere (perturbed)"),
    L.P_CDC: ("#e377c2", "x", "corrected despite correct", "the person moved it although the robot had it right"),
    L.P_AS_IS: ("#9a9a9a", "circle-open", "line done as-is", "the person did it as scripted (not anticipated)"),
    L.P_EARLY: ("#17becf", "diamond", "line done early", "a redirect had already carried the object there (saved)"),
    L.P_ACCEPTED: ("#1a7f1a", "square", "accepted", "left where the robot put it (saved)"),
    L.P_NO_NEED: ("#d9d9d9", "circle-open", "no need to move", "the object was already there, not thanks to a "
                  "robot move (outside the effort ledger)"),
}
FATES = {
    L.HELPFUL: ("#1a7f1a", "a planned move was skipped thanks to it"),
    L.UNDONE: ("#d62728", "the person moved it back (an extra move)"),
    L.REDIRECTED: ("#9467bd", "the person moved it on at once to where it was needed"),
    L.CAUSED_CORRECTION: ("#ff7f0e", "the person had to fetch it from there (perturbed)"),
    L.NEUTRAL: ("#7f7f7f", "the person picked it up from its usual place anyway"),
    L.SUPERSEDED: ("#bcbd22", "the robot moved the same object again"),
    L.UNRESOLVED: ("#1f77b4", "nobody touched the object again that day"),
}
ROW_OFFSET = 0.3  # person's extra moves below an object's row, the robot's above


def _hhmm(t: float) -> str:
    m = int(round(t))
    return f"{m // 60:02d}:{m % 60:02d}"


class _Names:
    """Display names of nodes: the class name, with the id where several nodes share it."""

    def __init__(self, nodes: Mapping[str, Any]):
        self.nodes = nodes
        counts: dict[str, int] = {}
        for v in nodes.values():
            counts[v[0]] = counts.get(v[0], 0) + 1
        self.shared = {c for c, n in counts.items() if n > 1}

    def __call__(self, i: int) -> str:
        v = self.nodes.get(str(i))
        if v is None:
            return f"node {i}"
        return f"{v[0]} #{i}" if v[0] in self.shared else v[0]


def timeline_figure(head: Mapping, rec: Mapping, title: str):
    """Objects × time for one day: planned moves by outcome, the person's extra moves, the robot's by fate."""
    import plotly.graph_objects as go

    names = _Names(head["nodes"])
    led = rec["ledger"]
    plan = rec["plan"]
    outcomes = led.get("outcomes", [])
    entries = led.get("entries", [])
    robot = led.get("robot_moves", [])
    rejected = led.get("rejections", [])
    by_plan = {e["plan_index"]: e for e in entries if e.get("plan_index") is not None}
    robot_by_seq = {r["seq"]: r for r in robot}

    rows: list[int] = []
    for obj in [p[1] for p in plan] + [r["obj"] for r in robot] + [e["obj"] for e in entries] + \
            [r["obj"] for r in rejected]:
        if obj not in rows:
            rows.append(obj)
    row = {o: i for i, o in enumerate(rows)}
    fig = go.Figure()

    def move_text(obj: int, src: int | None, dst: int) -> str:
        frm = f"{html.escape(names(src))} " if src is not None else ""  # a script line records no source
        return f"<b>{html.escape(names(obj))}</b>: {frm}→ {html.escape(names(dst))}"

    kinds = protocol_of(led).outcome_kinds  # the legend: this protocol's
    for outcome, (color, symbol, label, meaning) in OUTCOMES.items():
        if outcome not in kinds:
            continue
        xs, ys, texts = [], [], []
        for i, (t, obj, src, dst) in enumerate(plan):
            if i >= len(outcomes) or outcomes[i] != outcome:
                continue
            e = by_plan.get(i, {})
            why = meaning
            if outcome == L.SKIPPED and e.get("robot_seq") in robot_by_seq:
                why += f" (robot move at {_hhmm(robot_by_seq[e['robot_seq']]['t'])})"
            elif outcome == L.CORRECTED and e.get("kind") == L.USER_REDIRECT:
                why = (f"the person took it on at {_hhmm(e['t'])}, as soon as the robot moved it, from "
                       f"{html.escape(names(e['src']))} (redirected; counts as corrected)")
            elif outcome == L.CORRECTED and e:
                why += f": from {html.escape(names(e['src']))}"
            xs.append(t)
            ys.append(row[obj])
            texts.append(f"{_hhmm(t)} person's planned move<br>{move_text(obj, src, dst)}<br>"
                         f"<b>{outcome.replace('_', '-')}</b>: {why}")
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="markers", name=f"{label} ({len(xs)})", text=texts,
                                 hovertemplate="%{text}<extra></extra>", legendgroup="person",
                                 legendgrouptitle_text="the person",
                                 marker=dict(color=color, symbol=symbol, size=10, line=dict(width=1.5, color=color))))

    extra = [e for e in entries if e["kind"] in (L.USER_UNDO, L.USER_UNBLOCK)]
    texts = []
    for e in extra:
        what = ("undid the robot's move (an extra move)" if e["kind"] == L.USER_UNDO
                else "moved it out of the way so a planned move could be done (an extra move)")
        texts.append(f"{_hhmm(e['t'])} person {what}<br>{move_text(e['obj'], e['src'], e['dst'])}")
    fig.add_trace(go.Scatter(x=[e["t"] for e in extra], y=[row[e["obj"]] + ROW_OFFSET for e in extra],
                             mode="markers", name=f"undo by the person ({len(extra)})", text=texts,
                             hovertemplate="%{text}<extra></extra>", legendgroup="person",
                             marker=dict(color="#d62728", symbol="triangle-down", size=10)))

    for fate, (color, meaning) in FATES.items():
        moves = [r for r in robot if r.get("fate") == fate]
        if not moves:
            continue
        texts = []
        for r in moves:
            asked = f"<br>the person was asked: {r.get('decision') or '?'}" if r.get("queried") else ""
            tag = f"<br>tag: {html.escape(str(r['tag']))}" if r.get("tag") else ""
            texts.append(f"{_hhmm(r['t'])} robot move<br>{move_text(r['obj'], r['src'], r['dst'])}<br>"
                         f"fate <b>{fate}</b>: {meaning}{tag}{asked}")
        fig.add_trace(go.Scatter(x=[r["t"] for r in moves], y=[row[r["obj"]] - ROW_OFFSET for r in moves],
                                 mode="markers", name=f"robot: {fate} ({len(moves)})", text=texts,
                                 hovertemplate="%{text}<extra></extra>", legendgroup="robot",
                                 legendgrouptitle_text="the robot",
                                 marker=dict(color=color, symbol="triangle-up", size=9)))
    if rejected:
        texts = [f"{_hhmm(r['t'])} robot move <b>rejected</b> ({html.escape(str(r['reason']))})<br>"
                 f"<b>{html.escape(names(r['obj']))}</b> → {html.escape(names(r['dst']))}" for r in rejected]
        fig.add_trace(go.Scatter(x=[r["t"] for r in rejected], y=[row[r["obj"]] - ROW_OFFSET for r in rejected],
                                 mode="markers", name=f"robot: rejected ({len(rejected)})", text=texts,
                                 hovertemplate="%{text}<extra></extra>", legendgroup="robot",
                                 marker=dict(color="#444444", symbol="x-thin-open", size=8)))

    start, end = head.get("day_start", 360), head.get("day_end", 1440)
    ticks = list(range(start - start % 120, end + 1, 120))
    fig.update_layout(
        title=dict(text=title, font=dict(size=14)), height=max(420, 20 * len(rows) + 220),
        margin=dict(l=10, r=10, t=60, b=40), plot_bgcolor="white", hoverlabel=dict(align="left"),
        legend=dict(groupclick="toggleitem", font=dict(size=11)),
        xaxis=dict(title="time of day", range=[start - 10, end + 10], tickvals=ticks,
                   ticktext=[_hhmm(t) for t in ticks], showgrid=True, gridcolor="#e6e6e6", zeroline=False),
        yaxis=dict(title="object", tickvals=list(range(len(rows))), ticktext=[html.escape(names(o)) for o in rows],
                   range=[len(rows) - 0.5, -0.6], showgrid=True, gridcolor="#f2f2f2", zeroline=False,
                   tickfont=dict(size=10)),
    )
    return fig


def curve_figure(res: Mapping, household: str, day: int):
    """Net saved (solid) and perturbed (dotted) per evaluated day, one colour per household."""
    import plotly.graph_objects as go

    palette = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]
    fig = go.Figure()
    for n, (key, h) in enumerate(res["households"].items()):
        color = palette[n % len(palette)]
        days = [d for d in h.get("days", []) if d.get("evaluated")]
        texts = [f"household {html.escape(key)}, day {d['day']} ({html.escape(str(d.get('name', '')))})<br>"
                 f"net saved {d['net_saved_pct']:.1f}%  perturbed {d['perturbed_pct']:.1f}%  F1 {d['f1']:.3f}<br>"
                 f"skipped {d['counts'].get('skipped', 0)} of {d['counts'].get('baseline', 0)} planned, "
                 f"corrected {d['counts'].get('corrected', 0)}, undo {d['counts'].get('undo', 0)}, "
                 f"robot moves {d['counts'].get('robot_moves', 0)}" for d in days]
        x = [d["day"] for d in days]
        fig.add_trace(go.Scatter(x=x, y=[d["net_saved_pct"] for d in days], mode="lines+markers",
                                 name=f"{html.escape(key)} net saved", text=texts, hovertemplate="%{text}<extra></extra>",
                                 line=dict(color=color), marker=dict(size=5), legendgroup=key))
        fig.add_trace(go.Scatter(x=x, y=[d["perturbed_pct"] for d in days], mode="lines",
                                 name=f"{html.escape(key)} perturbed", text=texts, hovertemplate="%{text}<extra></extra>",
                                 line=dict(color=color, dash="dot", width=1.2), legendgroup=key))
        if key == household:
            here = [d for d in h.get("days", []) if d["day"] == day]
            if here:
                fig.add_trace(go.Scatter(x=[day], y=[here[0]["net_saved_pct"]], mode="markers",
                                         name=f"shown: {html.escape(key)} day {day}", hoverinfo="skip",
                                         marker=dict(symbol="star", size=16, color=color,
                                                     line=dict(width=1, color="black"))))
            test = [d["day"] for d in h.get("days", []) if str(d.get("name", "")).startswith("test/")]
            if test:  # HOMER+'s test split starts here
                fig.add_vline(x=min(test) - 0.5, line=dict(color="#666666", dash="dash", width=1),
                              annotation_text="test days", annotation_position="top right")
            warm = [d["day"] for d in h.get("days", []) if not d.get("evaluated")]
            if warm:
                fig.add_vrect(x0=min(warm) - 0.5, x1=max(warm) + 0.5, fillcolor="#999999", opacity=0.15,
                              line_width=0, annotation_text="warm-up", annotation_position="top left")
    fig.update_layout(title=dict(text="Per day over the run (evaluated days)", font=dict(size=14)), height=380,
                      margin=dict(l=10, r=10, t=50, b=40), plot_bgcolor="white",
                      xaxis=dict(title="day of the stream", gridcolor="#e6e6e6"),
                      yaxis=dict(title="% of the day's planned moves", gridcolor="#e6e6e6", rangemode="tozero"))
    return fig


def table_html(res: Mapping) -> str:
    """The run's table (the columns ``initiative run`` prints), as an HTML table."""
    from ..metrics import fmt_pm

    head = ["Household", "Net saved (%) ↑", "Perturbed (%) ↓", "F1 ↑", "Precision", "Recall", "Evaluated days",
            "Robot moves", "Rejected", "Undo"]
    rows = []
    for key, h in res["households"].items():
        c = h.get("counts", {})
        rows.append([key, f"{h['net_saved_pct']:.1f}", f"{h['perturbed_pct']:.1f}", f"{h['f1']:.3f}",
                     f"{h['precision']:.3f}", f"{h['recall']:.3f}", str(h.get("evaluated_days", "")),
                     str(c.get("robot_moves", "")), str(c.get("rejected", "")), str(c.get("undo", ""))])
    s = res["summary"]
    rows.append(["mean ± std", *[fmt_pm(s[k]["mean"], s[k]["std"], pct) for k, pct in
                                 (("net_saved_pct", True), ("perturbed_pct", True), ("f1", False),
                                  ("precision", False), ("recall", False))], "", "", "", ""])
    out = ['<table id="run-table"><thead><tr>' + "".join(f"<th>{html.escape(c)}</th>" for c in head) + "</tr></thead><tbody>"]
    for r in rows:
        cls = ' class="mean"' if r[0] == "mean ± std" else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:24px auto;max-width:1340px;color:#222;padding:0 12px}
h1{font-size:22px;margin:0 0 4px} h2{font-size:17px;margin:28px 0 6px}
.meta{color:#555;font-size:13px;margin:2px 0} .note{background:#fff4e0;border-left:4px solid #ff9f1a;padding:10px 14px;font-size:14px}
table{border-collapse:collapse;font-size:14px;margin-top:6px} th,td{border-bottom:1px solid #ddd;padding:5px 12px;text-align:right}
th:first-child,td:first-child{text-align:left} th{background:#f4f4f4} tr.mean td{font-weight:600;border-top:2px solid #999}
.how{font-size:13px;color:#444;max-width:1000px} code{background:#f2f2f2;padding:1px 4px;border-radius:3px}
"""


def build_page(res: Any, household: str | None = None, day: int | str | None = None,
               path: str | os.PathLike | None = None) -> tuple[str, str | None]:
    """The HTML page, and a note when the run kept no per-move ledgers (None otherwise)."""
    import plotly.offline

    res, path = _run(res, path)
    keys = list(res["households"])
    key = keys[0] if household is None else str(household)
    if key not in res["households"]:
        raise InitiativeError(f"unknown household {key!r}; this run has {', '.join(keys)}")
    d = resolve_day(res, key, day)
    rec_summary = next(x for x in res["households"][key]["days"] if x["day"] == d)
    cfg = res.get("config") or {}
    found = store.ledger_records(res, path, key)
    note = None
    parts = []
    name = rec_summary.get("name", "")
    c = rec_summary["counts"]
    state = "evaluated" if rec_summary.get("evaluated") else "warm-up: the robot watches and does not act"
    paper = "done_as_is" in c
    planned = "in the effort ledger" if paper else "planned"
    title = (f"Household {html.escape(key)}, day {d} ({html.escape(str(name))}, {state}): skipped {c.get('skipped', 0)}, "
             f"as-is {c.get('done_as_is' if paper else 'as_is', 0)}, corrected {c.get('corrected', 0)} of "
             f"{c.get('baseline', 0)} {planned}; undo {c.get('undo', 0)}; robot moves {c.get('robot_moves', 0)}")
    if found is None:
        where = f"{path}/ledgers/{key}.jsonl.gz" if path else f"ledgers/{key}.jsonl.gz"
        note = (f"this run has no per-move ledgers ({where}): it was written before `initiative run` saved them, "
                "so the page has no timeline; run it again to get one")
        parts.append(f'<h2>The day</h2><p class="note" id="no-ledger">{html.escape(title)}<br><br>No timeline: '
                     f"{html.escape(note)}. The curve and the table below come from results.json.</p>")
    else:
        head, days = found
        rec = days.get(d)
        if rec is None:
            raise InitiativeError(f"household {key}: the ledger file has no day {d} (it does not match results.json)")
        fig = timeline_figure(head, rec, title)
        parts.append('<h2>The day</h2>' + fig.to_html(full_html=False, include_plotlyjs=False, div_id="timeline",
                                                      config={"displaylogo": False, "responsive": True}))
        parts.append(
            '<p class="how">One row per object that moved that day. Circles: the person\'s planned moves (the baseline '
            "plan) at their planned time, coloured by outcome: <b>skipped</b> (the robot had already put the object "
            "there: effort saved), <b>as-is</b> (done by the person as recorded), <b>corrected</b> (the person had to "
            "fetch it from where the robot left it). Triangles above a row: the robot's moves, coloured by what became "
            "of them; below: the person undoing them. Hover over a point for the move. Click a legend entry to hide "
            "it; drag to zoom, double-click to zoom out."
            + (" Under the paper protocol the circles are the day's script lines, tagged as the authors' harness "
               "tags them (docs/protocols.md)." if paper else "") + "</p>")
    curve = curve_figure(res, key, d)
    parts.append('<h2>Over the run</h2>' + curve.to_html(full_html=False, include_plotlyjs=False, div_id="curve",
                                                         config={"displaylogo": False, "responsive": True}))
    parts.append('<h2>The run</h2>' + table_html(res))
    if protocol_of(res).effort_ledger:
        parts.append('<p class="how">Pooled over each household\'s evaluated days, with the authors\' effort '
                     "ledger: net saved = (skipped + skipped repeated + done early + accepted − redirected − undo) "
                     "/ solo, perturbed = (every corrected count + redirected) / solo; solo leaves out lines with no "
                     "need to move. mean ± std: across households (sample std). docs/protocols.md.</p>")
    else:
        parts.append('<p class="how">Pooled over each household\'s evaluated days; net saved = (skipped − undo) / '
                     "planned, perturbed = corrected / planned, F1 with TP = skipped, FP = undo + corrected, FN = "
                     "as-is. mean ± std: across households (population std).</p>")
    robot, user = cfg.get("robot", "?"), cfg.get("user", "?")
    opts = ", ".join(f"{k}={v}" for k, v in (cfg.get("robot_options") or {}).items())
    loop = ", ".join(f"{k}={v}" for k, v in (cfg.get("loop") or {}).items())
    meta = [f"robot <b>{html.escape(str(robot))}</b>{' (' + html.escape(opts) + ')' if opts else ''}, user "
            f"<b>{html.escape(str(user))}</b>, protocol {html.escape(protocol_of(res).name)}, households "
            f"{html.escape(', '.join(keys))}",
            f"loop: {html.escape(loop)}; days: {html.escape(str(cfg.get('days') or 'all'))}",
            f"data {html.escape(str(res.get('data_version', '?')))} ({html.escape(str(cfg.get('data', '?')))}); "
            f"code {html.escape(str(res.get('code_version', '?')))}",
            f"other days: <code>initiative view {html.escape(str(path or 'RUN_DIR'))} --household {html.escape(key)}"
            f" --day D</code> (D: a day index, or a name such as {html.escape(str(name) or 'train/005')})"]
    page = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>initiative view: {html.escape(str(robot))} / {html.escape(str(user))}, household {html.escape(key)} "
        f"day {d}</title>", f"<style>{CSS}</style>",
        # plotly.js inline: the page opens from a file, with no server and no network
        f'<script type="text/javascript">{plotly.offline.get_plotlyjs()}</script>', "</head><body>",
        f"<h1>{html.escape(str(robot))} with the {html.escape(str(user))} user</h1>",
        *[f'<p class="meta">{m}</p>' for m in meta], *parts, "</body></html>",
    ]
    return "\n".join(page), note


def default_out(res: Any, household: str | None, day: int | str | None,
                path: str | os.PathLike | None = None) -> Path:
    res, path = _run(res, path)
    keys = list(res["households"])
    key = keys[0] if household is None else str(household)
    if key not in res["households"]:
        raise InitiativeError(f"unknown household {key!r}; this run has {', '.join(keys)}")
    d = resolve_day(res, key, day)
    base = path if path is not None else Path(".")
    return base / f"view-{store.check_key(key)}-day{d:03d}.html"


def render(res: Any, out: str | os.PathLike | None = None, household: str | None = None,
           day: int | str | None = None) -> tuple[Path, str | None]:
    """Write the page (to ``out``, else RUN_DIR/view-KEY-dayDDD.html); return its path and the note, if any."""
    res, path = _run(res)
    page, note = build_page(res, household, day, path)
    out = Path(out) if out is not None else default_out(res, household, day, path)
    if out.is_dir():
        raise InitiativeError(f"--out {out}: is a directory; give a file name such as {out / 'view.html'}")
    if not out.parent.is_dir():
        raise InitiativeError(f"--out {out}: folder {out.parent} does not exist")
    try:
        return atomic_write(out, page), note
    except OSError as exc:
        raise InitiativeError(f"--out {out}: cannot write it ({exc.strerror or exc})") from None


def write_view(res: Any, out: str | os.PathLike | None = None, household: str | None = None,
               day: int | str | None = None) -> Path:
    """Build the page for a Results (or a results dict, or a run directory) and write it atomically."""
    return render(res, out, household, day)[0]
