"""Regenerate the real output and the figure that docs/tutorial.md shows, on the embedded household.

Runs the tutorial's own commands in a temporary folder with a fresh user cache and no data configured (as on a
fresh install), then writes each command's output into the tutorial between its markers::

    <!-- output: NAME -->
    ```text
    ...
    ```

and the figure to docs/tutorial/gap-days.png. Run it after a change that moves the figures (a few minutes):

    PYTHONPATH=src python scripts/tutorial_outputs.py
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TUTORIAL = ROOT / "docs" / "tutorial.md"
FIGURE = ROOT / "docs" / "tutorial" / "gap-days.png"
DAYS = 15
COMMANDS = {  # marker name -> the tutorial's command (its arguments after `initiative`)
    "run": ["run", "--robot", "gap", "--user", "scripted", "--days", str(DAYS), "--out", "runs/gap", "--quiet"],
    "explain": ["explain", "runs/gap"],
}


def run(args: list[str], cwd: Path, env: dict) -> str:
    r = subprocess.run([sys.executable, "-m", "initiative", *args], cwd=cwd, env=env, capture_output=True,
                       text=True)
    if r.returncode != 0:
        sys.exit(f"initiative {' '.join(args)} failed ({r.returncode}): {r.stderr.strip()}")
    return r.stdout.rstrip("\n")


def put_output(text: str, name: str, output: str) -> str:
    pattern = re.compile(rf"(<!-- output: {re.escape(name)} -->\n```text\n)(.*?)(^```)", re.S | re.M)
    if not pattern.search(text):
        sys.exit(f"{TUTORIAL}: no '<!-- output: {name} -->' block followed by ```text")
    return pattern.sub(lambda m: m.group(1) + output + "\n" + m.group(3), text, count=1)


def day_figure(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 3.0), dpi=100)
    for key, h in results["households"].items():
        days = [d for d in h["days"] if d["evaluated"]]
        xs = [d["day"] for d in days]
        ax.plot(xs, [d["net_saved_pct"] for d in days], marker="o", label=f"{key}: net saved %")
        ax.plot(xs, [d["perturbed_pct"] for d in days], marker="v", label=f"{key}: perturbed %")
    ax.set_xlabel("day (after the warm-up)")
    ax.set_ylabel("% of the person's effort")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"GAP on the embedded household, first {DAYS} days, one point per evaluated day", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        env = {k: v for k, v in os.environ.items() if k != "INITIATIVE_DATA"}
        env["INITIATIVE_CACHE"] = str(cwd / "cache")
        env["PYTHONPATH"] = str(ROOT / "src")
        text = TUTORIAL.read_text(encoding="utf-8")
        for name, args in COMMANDS.items():
            text = put_output(text, name, run(args, cwd, env))
        TUTORIAL.write_text(text, encoding="utf-8")
        day_figure(json.loads((cwd / "runs" / "gap" / "results.json").read_text()), FIGURE)
    print(f"wrote the outputs into {TUTORIAL} and {FIGURE}")


if __name__ == "__main__":
    main()
