"""Options shared by several commands: one definition each, so a flag means the same thing everywhere.

Conventions (docs/cli.md): ``--data DIR`` is where data is read, ``--out DIR`` where a command writes,
``--households A,B`` is always a list of household keys and a count is ``--count/-n``, ``--jobs N`` is
worker processes with default 1 and ``0`` = all cores, ``--max-moves`` is the loop's move cap per tick.
An old spelling keeps working for one release and prints one ``deprecated:`` line on stderr.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path
from typing import Any, Sequence

import yaml

from .. import yamlio

from ..errors import UsageError
from ..sim.loop import LoopConfig
from ..sim.protocols import DEFAULT_PROTOCOL, PROTOCOLS, get_protocol


def deprecated(old: str, new: str) -> None:
    """One line on stderr for an old spelling that still works (for one release)."""
    print(f"deprecated: {old}: use {new} (the old spelling goes in the next release)", file=sys.stderr)


# Exit status of a run whose results were written but are not valid (an LLM role fell back on more than
# --llm-max-fallback of its queries); 1 is an error with nothing written, 2 a usage error.
EXIT_INVALID = 3


def add_data_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", metavar="DIR", help="compact HOMER+ data root (default: $INITIATIVE_DATA, then the cache)")


def add_households_option(p: argparse.ArgumentParser, default: str = "every household of the data: A,B,C for HOMER+") -> None:
    p.add_argument("--households", metavar="KEYS", help=f"comma-separated household keys, e.g. A,B,C or g0000,g0001 "
                   f"(default: {default})")


def add_jobs_option(p: argparse.ArgumentParser, what: str = "worker processes") -> None:
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help=f"{what} (default 1; 0 = all cores); the figures do not depend on it")


def resolve_jobs(jobs: int, all_cores: int | None = None) -> int:
    """``--jobs`` as a worker count >= 1: 0 = all cores (``all_cores``, else the machine's); -1, the old
    spelling of all cores in sweep and evaluate-offline, still works with a deprecation line."""
    if jobs == -1:
        deprecated("--jobs -1", "--jobs 0 (all cores)")
        jobs = 0
    if jobs < 0:
        raise UsageError(f"--jobs {jobs}: must be >= 1, or 0 for all cores")
    return jobs or all_cores or os.cpu_count() or 1


def add_run_out_options(p: argparse.ArgumentParser, default: str) -> None:
    """``--out DIR`` and ``--overwrite``: a run never replaces an earlier run's results without being told."""
    p.add_argument("--out", metavar="DIR", help=f"output directory for results.json (default: a new folder "
                   f"{default}-N, N the first free number, so no earlier run is overwritten)")
    p.add_argument("--overwrite", action="store_true",
                   help="allow --out to be a folder that already holds a results.json (it is replaced)")


def check_run_out(out: str | None, overwrite: bool) -> None:
    """Before any work: an explicit ``--out`` must be writable and, without ``--overwrite``, hold no results."""
    from ..atomic import check_output_dir

    if out is None:
        return
    check_output_dir(out)
    if not overwrite and (Path(out) / "results.json").exists():
        raise UsageError(f"--out {out}: already holds results.json of an earlier run; pass --overwrite to "
                         "replace it, or leave --out out for a new folder")


def run_dir_name(*parts: object) -> str:
    """``gap-scripted-A+B-6days``: the parts of a default run folder name, safe as one path component."""
    text = "-".join(str(p) for p in parts if p not in (None, ""))
    return re.sub(r"[^A-Za-z0-9_.+=-]+", "_", text)


def new_run_dir(base: str | os.PathLike) -> Path:
    """Claim ``BASE-1``, ``BASE-2``, ...: the first that does not exist, created at once (two runs started
    together get different folders)."""
    base = Path(base)
    base.parent.mkdir(parents=True, exist_ok=True)
    n = 1 + max((int(m.group(1)) for q in base.parent.glob(f"{base.name}-*")
                 if (m := re.fullmatch(re.escape(base.name) + r"-(\d+)", q.name))), default=0)
    while True:
        path = base.parent / f"{base.name}-{n}"
        try:
            path.mkdir()
            return path
        except FileExistsError:
            n += 1


def add_loop_options(p: argparse.ArgumentParser) -> None:
    d = LoopConfig()
    g = p.add_argument_group("closed loop")
    g.add_argument("--seed", type=_seed_list, default=[d.seed], metavar="S",
                   help=f"random seed of the robot and of a stochastic user (default {d.seed}); a list 0,1,2 or "
                   "a range 0-4 runs once per seed (see --seeds)")
    g.add_argument("--warmup-days", type=int, default=d.warmup_days, metavar="N", help=f"days observed without acting (default {d.warmup_days})")
    g.add_argument("--n-retrain", type=int, default=d.n_retrain, metavar="N",
                   help=f"learned robots retrain every N days, at the end of the day (default {d.n_retrain}, as the paper)")
    g.add_argument("--max-moves", type=int, default=d.max_moves_per_tick, metavar="N",
                   help=f"the loop's cap on robot moves per tick (default {d.max_moves_per_tick}; config key "
                   "loop.max_moves_per_tick; a robot's own max_moves option can only lower it)")
    g.add_argument("--window", type=int, default=d.window, metavar="MINUTES", help=f"adaptive user's predictive window in minutes (default {d.window})")
    add_protocol_options(g)


def add_protocol_options(p, default: str | None = None) -> None:
    """``--protocol`` and ``--shape`` (docs/protocols.md); ``default=None`` leaves them unset, so LoopConfig's
    default (paper) or a sweep file's ``loop.protocol`` applies."""
    from ..sim.loop import SHAPES

    p.add_argument("--protocol", choices=list(PROTOCOLS), default=default,
                   help=f"default {DEFAULT_PROTOCOL}. paper: the authors' harness (the person's fine script lines, "
                   "its per-line outcomes and effort ledger, sample sd; needs the household's script_lines.json); "
                   "net: our net-move loop (every move claimable, population sd; docs/protocols.md)")
    p.add_argument("--shape", choices=SHAPES, default=None,
                   help="paper protocol only: retrain (default: 5 warm-up days, retrain every 5, no reset between "
                   "days) or act-reset (observe all but the last 10 days, train once, reset every day)")
    observations = list(dict.fromkeys(o for proto in PROTOCOLS.values() for o in proto.observations))
    p.add_argument("--observe", choices=observations, default=None,
                   help="what a robot observes: ticks (the default: each object's net change over a tick, what the "
                   "reference's robots see) or lines (paper protocol only: every script line the person executes)")


def protocol_settings(args: argparse.Namespace) -> dict[str, str]:
    """The LoopConfig fields of ``--protocol``/``--shape``; a shape without the paper protocol is a usage error."""
    protocol = getattr(args, "protocol", None)
    shape = getattr(args, "shape", None)
    observe = getattr(args, "observe", None)
    if observe is not None and observe not in get_protocol(protocol or DEFAULT_PROTOCOL).observations:
        having = [name for name, p in PROTOCOLS.items() if observe in p.observations]
        raise UsageError(f"--observe {observe}: needs --protocol {' or '.join(having)} (the "
                         f"{protocol or DEFAULT_PROTOCOL} protocol observes "
                         f"{' or '.join(get_protocol(protocol or DEFAULT_PROTOCOL).observations)})")
    if shape is not None and protocol is not None and shape not in get_protocol(protocol).shapes:
        having = [name for name, p in PROTOCOLS.items() if shape in p.shapes]
        raise UsageError(f"--shape {shape}: needs --protocol {' or '.join(having)} (the {protocol} protocol has "
                         f"{'one shape' if len(get_protocol(protocol).shapes) == 1 else 'other shapes'})")
    out = {}
    if protocol is not None:
        out["protocol"] = protocol
    if shape is not None:
        out["shape"] = shape
    if observe is not None:
        out["observe"] = observe
    return out


def _seed_list(text: str) -> list[int]:
    from ..experiments.seeds import parse_seed_list

    try:
        return parse_seed_list(text)
    except UsageError as exc:
        raise argparse.ArgumentTypeError(str(exc).partition(": ")[2] or str(exc)) from None


def loop_config(args: argparse.Namespace) -> LoopConfig:
    """The loop settings of the command line; a value out of range is a UsageError naming the option."""
    options = {"warmup_days": "warmup_days", "n_retrain": "n_retrain", "max_moves": "max_moves_per_tick",
               "window": "window", "seed": "seed"}
    if isinstance(args.seed, list):  # --seed LIST: the loop runs one seed at a time (experiments/seeds.py)
        args = argparse.Namespace(**{**vars(args), "seed": args.seed[0]})
    for attr, setting in options.items():
        low = LoopConfig.MINIMUM[setting]
        if getattr(args, attr) < low:
            raise UsageError(f"--{attr.replace('_', '-')} {getattr(args, attr)}: must be >= {low}")
    if args.seed >= 2**63:
        raise UsageError(f"--seed {args.seed}: must be below 2**63")
    return LoopConfig(warmup_days=args.warmup_days, n_retrain=args.n_retrain, max_moves_per_tick=args.max_moves,
                      window=args.window, seed=args.seed, **protocol_settings(args))


def check_days(days: int | None, loop: LoopConfig | None = None, option: str = "--days") -> None:
    """``--days N`` must leave at least one evaluated day after the warm-up."""
    if days is None:
        return
    if days < 1:
        raise UsageError(f"{option} {days}: must be >= 1")
    if loop is not None and loop.warmup_days >= days:
        raise UsageError(f"--warmup-days {loop.warmup_days} leaves none of {option} {days} evaluated "
                         "(warm-up days must be fewer than days)")


def add_llm_options(p: argparse.ArgumentParser) -> None:
    """LLM endpoint and cache; each overrides its environment variable. The API key only comes from the
    environment ($OPENAI_API_KEY), so it never lands in shell history, process lists or results."""
    g = p.add_argument_group("LLM (for --user llm, --robot plain-llm and LLM-based methods)")
    g.add_argument("--llm-model", metavar="NAME", help="chat model (default $INITIATIVE_LLM_MODEL, else gpt-4o-mini)")
    g.add_argument("--llm-base-url", metavar="URL", type=_base_url,
                   help="OpenAI-compatible endpoint, e.g. http://localhost:11434/v1 for Ollama "
                   "(default $OPENAI_BASE_URL, else OpenAI when $OPENAI_API_KEY is set)")
    g.add_argument("--llm-cache", metavar="DIR",
                   help="answer cache (default $INITIATIVE_LLM_CACHE, else ~/.cache/initiative/llm when an "
                   "endpoint is configured)")
    g.add_argument("--llm-cache-only", action="store_true",
                   help="answer only from the cache; a miss is an error (replays cost nothing)")
    g.add_argument("--llm-timeout", type=float, metavar="SECONDS",
                   help="per-request timeout (default $INITIATIVE_LLM_TIMEOUT, else 60)")
    g.add_argument("--llm-max-fallback", type=float, metavar="SHARE",
                   help="share of an LLM role's queries that may fall back (rule-based user, no move) before the "
                   "run is invalid: exit status 3, valid: false (default $INITIATIVE_LLM_MAX_FALLBACK, else 0.01)")
    g.add_argument("--llm-max-tokens", type=int, metavar="N",
                   help="output-token cap of every chat request (default $INITIATIVE_LLM_MAX_TOKENS, else per "
                   "purpose: 300 for the simulated person's decision, 1500 for Plain LLM, 6000 for GAP's curator)")


def _base_url(text: str) -> str:
    """``--llm-base-url`` checked when the command line is parsed: an http(s) URL with a host."""
    from ..llm.client import check_base_url

    try:
        return check_base_url(text, "")
    except UsageError as exc:
        raise argparse.ArgumentTypeError(str(exc).lstrip(" :")) from None


def llm_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The LLM settings given on the command line (the client fills the rest from the environment)."""
    out: dict[str, Any] = {}
    for key, attr in (("model", "llm_model"), ("base_url", "llm_base_url"), ("cache_dir", "llm_cache"),
                      ("timeout", "llm_timeout"), ("max_tokens", "llm_max_tokens"),
                      ("max_fallback", "llm_max_fallback")):
        value = getattr(args, attr, None)
        if value is not None:
            out[key] = value
    if getattr(args, "llm_cache_only", False):
        out["cache_only"] = True
    if "timeout" in out and not 0 < out["timeout"] < float("inf"):
        raise UsageError(f"--llm-timeout {out['timeout']}: must be a number of seconds > 0")
    if "max_fallback" in out and not 0 <= out["max_fallback"] <= 1:
        raise UsageError(f"--llm-max-fallback {out['max_fallback']}: must be a share between 0 and 1")
    if "max_tokens" in out and out["max_tokens"] < 1:
        raise UsageError(f"--llm-max-tokens {out['max_tokens']}: must be >= 1")
    return out


def robot_options(robot: str, items: Sequence[str] | None) -> dict[str, Any]:
    """``--robot-opt`` values with an old option name (``max_moves_per_tick``) already under its new one, so the
    results record the name in use; one deprecation line."""
    from ..options import RENAMED_OPTIONS, renamed
    from ..robots import canonical
    from ..robots.registry import robot_options as options_of
    from ..robots.spec import robot_spec

    opts = parse_kv(items, "--robot-opt")
    name = canonical(robot)
    spec = robot_spec(name)
    if spec is not None and spec.config and any(k in opts for k in RENAMED_OPTIONS):
        what = "GAP" if name == "gap" else f"robot {name!r}"
        opts = renamed(opts, [o.name for o in options_of(name)], what)
    return opts


def parse_kv(items: Sequence[str] | None, flag: str) -> dict[str, Any]:
    """``["c_thresh=0.2", "curator=label"]`` -> ``{"c_thresh": 0.2, "curator": "label"}`` (values read as YAML)."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"{flag} expects KEY=VALUE, got {item!r}")
        if key.strip().replace("-", "_") in out:
            raise UsageError(f"{flag} {key.strip().replace('-', '_')}: given twice")
        try:
            out[key.strip().replace("-", "_")] = yamlio.load(value) if value.strip() else ""
        except yamlio.DuplicateKeyError as exc:
            raise UsageError(f"{flag} {item!r}: {exc.problem}") from None
        except yaml.YAMLError:
            out[key.strip().replace("-", "_")] = value
    return out
