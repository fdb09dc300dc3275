"""Small helpers every report section shares: figure formatting and finding a row among a sweep's results."""

from __future__ import annotations

from ...metrics import HEADLINE, aggregate, figures


def _fmt(mean: float, std: float, pct: bool) -> str:
    return f"{mean:.1f} ± {std:.1f}" if pct else f"{mean:.3f} ± {std:.3f}"


def _pm(pair: tuple, pct: bool) -> str:
    return _fmt(pair[0], pair[1], pct)


def _row(rows: list[dict], robot: str, user: str, **opts) -> dict | None:
    for r in rows:
        if r["robot"] == robot and r["user"] == user and all(r["robot_options"].get(k) == v for k, v in opts.items()):
            return r
    return None


def _last_days_summary(row: dict, n: int) -> dict:
    """Mean ± std across households of the figures pooled over the last n days (for Table III's comparison)."""
    per = {}
    for hk, h in row["households"].items():
        days = [d for d in h["days"] if d["evaluated"]][-n:]
        counts = {k: sum(d["counts"][k] for d in days) for k in days[0]["counts"]} if days else {}
        per[hk] = figures(counts) if counts else {k: 0.0 for k in HEADLINE}
    return aggregate(per)


def _public_row(r: dict) -> dict:
    return {k: v for k, v in r.items() if k != "households"} | {
        "households": {hk: {kk: vv for kk, vv in h.items() if kk not in ("days", "ledgers")}
                       for hk, h in r["households"].items()}}
