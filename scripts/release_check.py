#!/usr/bin/env python3
"""Release check: are the committed results still what the code gives?

With fingerprints.json beside the report (written by `initiative reproduce` since 0.2.x; the published 0.2 report has none): every closed-loop cell of
the report lists the package files it imported and their sha256; a cell is *stale* when one of them differs now
(or is gone). The check names the stale cells (grouped by experiment, robot, user and options) and fails only
when there is one: a change to a file no cell imported leaves the results current. A reproduce then reruns
exactly those cells (the others are reused, experiments/fingerprint.py).

Without that file (an older report), docs/results/report.md's code version ``0.1.0+gHASH`` (HASH the last
commit that changed ``src/``) decides: any commit after HASH, or an uncommitted edit, that touches ``src/``
fails the check.

    python scripts/release_check.py            # exit 0: results current; 1: stale cells / src/ changed; 2: cannot tell

Runnable by hand; not part of CI's pass/fail (a development branch moves src/ on purpose between reproduces).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

REPORT = Path("docs/results/report.md")
FINGERPRINTS = REPORT.parent / "fingerprints.json"  # beside report.md, from the same reproduce
PACKAGE = Path("src/initiative")
VERSION_LINE = re.compile(r"^- code version: (\S+); data version: (\S+)$", re.M)


def git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=30)


def stale_cells(repo: Path) -> tuple[list[str], list[str], int] | None:
    """(stale cell names, changed files, cells) from the report's fingerprints.json; None without that file."""
    import hashlib
    import json

    path = repo / FINGERPRINTS
    if not path.is_file():
        return None
    try:
        fp = json.loads(path.read_text(encoding="utf-8"))
        files, sets, cells = fp["files"], fp["sets"], fp["cells"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a fingerprints file ({type(exc).__name__}: {exc})") from None
    base = repo / fp.get("package", str(PACKAGE))
    changed = set()
    for rel, sha in files.items():
        try:
            if hashlib.sha256((base / rel).read_bytes()).hexdigest() != sha:
                changed.add(rel)
        except OSError:
            changed.add(rel)
    bad_sets = {i for i, s in enumerate(sets) if changed & set(s)}
    return sorted(c for c, i in cells.items() if i in bad_sets), sorted(changed), len(cells)


def group_names(names: list[str]) -> list[str]:
    """``exp/robot/user[/opts]/household/seedS`` names -> one line per exp/robot/user[/opts] with its cells."""
    groups: dict[str, list[str]] = {}
    for n in names:
        head, hh, seed = n.rsplit("/", 2)
        groups.setdefault(head, []).append(f"{hh} {seed}")
    return [f"{head} ({', '.join(v)})" for head, v in sorted(groups.items())]


def check(repo: Path) -> tuple[int, str]:
    """(exit status, verdict: one line, then one line per stale cell group)."""
    try:
        found = stale_cells(repo)
    except ValueError as exc:
        return 2, str(exc)
    if found is not None:
        stale, changed, total = found
        if not stale:
            extra = f" ({len(changed)} recorded file(s) changed, none that a cell imported)" if changed else ""
            return 0, (f"results current: every one of the {total} cells' imported package files is unchanged "
                       f"({FINGERPRINTS}){extra}")
        lines = group_names(stale)
        return 1, (f"results out of date: {len(stale)} of {total} cell(s) stale, changed: {', '.join(changed[:8])}"
                   f"{' ...' if len(changed) > 8 else ''}. Run `initiative reproduce --jobs 2` (it reruns only "
                   "these) and commit report/ as docs/results/. Stale cells:\n" + "\n".join(f"  {x}" for x in lines))
    report = repo / REPORT
    try:
        text = report.read_text(encoding="utf-8")
    except OSError as exc:
        return 2, f"{report}: cannot read ({exc.strerror})"
    m = VERSION_LINE.search(text)
    if not m:
        return 2, f"{report}: no '- code version: ...; data version: ...' line in its header"
    code = m.group(1)
    if ".dirty" in code:
        return 1, f"{report}: the reproduce ran on uncommitted source ({code}); rerun it on committed code"
    h = re.search(r"\+g([0-9a-f]{7,40})", code)
    if not h:
        return 2, f"{report}: code version {code!r} names no commit (+gHASH): it was not run from a checkout"
    sha = h.group(1)
    r = git(repo, "rev-parse", "--verify", "--quiet", f"{sha}^{{commit}}")
    if r.returncode != 0:
        return 2, f"{report}: code version {code} names commit {sha}, which this repository does not have"
    later = git(repo, "log", "--format=%h %s", f"{sha}..HEAD", "--", "src").stdout.strip().splitlines()
    dirty = git(repo, "status", "--porcelain", "--untracked-files=no", "--", "src").stdout.strip().splitlines()
    if later or dirty:
        parts = []
        if later:
            parts.append(f"{len(later)} commit(s) changed src/ after {sha} (newest: {later[0][:80]})")
        if dirty:
            parts.append(f"{len(dirty)} uncommitted change(s) under src/")
        return 1, (f"results out of date: {'; '.join(parts)}. Run `initiative reproduce --jobs 2` and commit "
                   f"report/ as docs/results/")
    return 0, f"results current: src/ unchanged since {sha}, the code version docs/results/report.md records"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repo", type=Path, default=Path(__file__).resolve().parent.parent,
                   help="repository root (default: this checkout)")
    args = p.parse_args(argv)
    status, line = check(args.repo)
    print(f"release check: {line}", file=sys.stderr if status else sys.stdout)
    return status


if __name__ == "__main__":
    sys.exit(main())
