"""The run folder in one place: what ``results.json`` holds, how it and its ledgers are written as one unit, and
how they are read back and checked before anything trusts them.

A run folder (``initiative run --out DIR``)::

    DIR/results.json              the results (schema: docs/reference/results.schema.json)
    DIR/ledgers/KEY.jsonl.gz      per-move day ledgers, one file per household (format below)

**One unit.** ``results.json`` is written last and names the ledgers it owns with their SHA-256
(``"ledgers": {"A": "<sha256>"}``); readers use a ledger file only when its hash is the one named there.
The new ledgers are written to a staging folder first, then swapped in for the old ``ledgers/`` (which is
kept aside until ``results.json`` is replaced), so a kill at any point leaves the old ``results.json`` with
its own ledgers still findable (in ``ledgers/`` or in the set-aside folder), or the new one with its own:
never one run's table over another run's moves, and never the old run's ledgers deleted before the new
``results.json`` is in place. The leftovers of a killed writer carry this project's temporary suffix and the
writer's pid (:mod:`initiative.atomic`) and are removed by the next write once that process is gone.

**Read back as untrusted input.** Household keys are names (never paths), figures are finite numbers, counts
whole numbers >= 0, nesting and sizes are capped (``results.json`` and each ledger, compressed and
decompressed), and every fault is a :class:`~initiative.data.errors.DataError` naming the file and the field.

Ledger file: one gzip JSON line of header (format, household, the names of the nodes the day moves touch,
the clock), then one line per day (warm-up days too)::

    {"day": 5, "name": "train/005", "evaluated": true,
     "plan": [[t, obj, src, dst], ...],          # the person's planned moves (the baseline plan); under the
                                                 # paper protocol the day's script lines (src null: not recorded)
     "ledger": {...}}                            # DayLedger.to_dict(): outcomes, entries, robot moves, ...

About 2 KB a day once compressed. Runs written before ``ledgers/`` existed have none: the view says so.
Light on purpose (standard library only at import): ``import initiative`` imports it through the API.
"""

from __future__ import annotations

import contextlib
import gzip
import hashlib
import io
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..atomic import fsync_dir, atomic_write, ensure_output_dir, remove_stale_temps, temp_path, temp_pid
from ..errors import InitiativeError

SCHEMA_VERSION = 1  # of results.json (``schema_version``)
RESULTS_NAME = "results.json"
LEDGER_DIR = "ledgers"
LEDGER_FORMAT = 1
LEDGERS_KEY = "ledgers"  # results.json: {household key: sha256 of its ledger file}, the set it owns

# Caps on what a reader takes in. A HOMER+ household's ledger (70 days, the oracle) is about 0.15 MB gzip'd and
# 2 MB decompressed, its results.json section about 0.1 MB; the caps leave a margin of 30x or more for longer
# generated streams and stop a crafted file (a gzip bomb, a deep or huge JSON) before it costs memory or minutes.
MAX_RESULTS_BYTES = 64 * 2**20
MAX_LEDGER_BYTES = 64 * 2**20  # compressed
MAX_LEDGER_DECOMPRESSED = 256 * 2**20
MAX_LEDGER_LINE = 32 * 2**20
MAX_DEPTH = 64  # nesting of any JSON value read back (results.json has 6 levels, a ledger line 5)


def __getattr__(name: str) -> Any:
    if name == "HEADLINE":  # defined once, in metrics (not imported at `import initiative`: it loads numpy)
        from ..metrics import HEADLINE

        return HEADLINE
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _headline() -> tuple[str, ...]:
    from ..metrics import HEADLINE

    return HEADLINE


# --------------------------------------------------------------------------------------------
# Writing


def strip_private(results: Mapping) -> dict:
    """A JSON-ready copy without the in-memory ledgers (keys starting with ``_``)."""
    out = dict(results)
    out["households"] = {k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")}
                         for k, v in results["households"].items()}
    return out


def ledger_path(run_dir: str | os.PathLike, key: str) -> Path:
    return Path(run_dir) / LEDGER_DIR / f"{check_key(key)}.jsonl.gz"


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "xb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _fresh(out: Path, name: str) -> Path:
    """This process's temporary name for ``name`` in ``out``, one no earlier (failed) call of it left there."""
    for i in range(1000):
        p = temp_path(out / f"{name}{i}")
        if not (p.exists() or p.is_symlink()):
            return p
    raise InitiativeError(f"{out}: too many leftover {name} folders of this process")  # pragma: no cover


def _own_leftovers(out: Path) -> list[Path]:
    return [d for d in out.iterdir() if d.name.startswith(f".{LEDGER_DIR}") and temp_pid(d.name) == os.getpid()
            and d.is_dir() and not d.is_symlink()]


def write_results(results: Mapping, out_dir: str | os.PathLike) -> Path:
    """Write a run's ``results.json`` and its ledgers as one unit (see the module docstring); return results.json.

    The ledgers of households with in-memory ledgers (``_ledgers`` and ``_household``) are written; a run
    folder's previous ledgers are replaced as a whole (none of another run's households is left). What a killed
    writer left is removed only once the new results.json is in place (until then the old one may need it).
    """
    out = ensure_output_dir(out_dir)
    doc = strip_private(results)
    offline = isinstance(doc.get("config"), Mapping) and doc["config"].get("protocol") == "offline"
    stage, aside = _fresh(out, f"{LEDGER_DIR}-new"), _fresh(out, f"{LEDGER_DIR}-old")
    live = out / LEDGER_DIR
    if live.is_symlink() or (live.exists() and not live.is_dir()):
        raise InitiativeError(f"{live}: not a folder this project wrote; move it away and run again")
    owned: dict[str, str] = {}
    stage.mkdir()
    try:
        for key, h in results.get("households", {}).items():
            leds, hh = h.get("_ledgers"), h.get("_household")
            if not leds or hh is None:
                continue
            data = encode(hh, leds)
            _write_synced(stage / f"{check_key(key)}.jsonl.gz", data)
            owned[key] = hashlib.sha256(data).hexdigest()
        fsync_dir(stage)
        if live.is_dir():
            os.rename(live, aside)  # kept until the new results.json is in place
        if owned:
            os.rename(stage, live)
        fsync_dir(out)
        if not offline:
            doc[LEDGERS_KEY] = owned
        path = atomic_write(out / RESULTS_NAME, json.dumps(doc, indent=1) + "\n")
    except BaseException:
        with contextlib.suppress(OSError):
            shutil.rmtree(stage)
        with contextlib.suppress(OSError):
            if aside.is_dir() and not (live.exists() or live.is_symlink()):
                os.rename(aside, live)  # an error, not a kill: put the old ledgers back where they were
        raise
    for d in _own_leftovers(out):  # the set-aside ledgers and what earlier failed calls of this process left
        with contextlib.suppress(OSError):
            shutil.rmtree(d)
    remove_stale_temps(out)
    return path


# --------------------------------------------------------------------------------------------
# Ledger encoding


def header(household: Any, lines: Mapping[str, Any] | None = None) -> dict:
    """What a reader needs to draw a day without the data: node names (with the script lines' objects that
    are not nodes, towel and the like) and the clock."""
    nodes = {str(i): [n.cls, n.kind] for i, n in household.nodes.items()}
    for day_lines in (lines or {}).values():
        for ln in day_lines:
            nodes.setdefault(str(ln.obj), [ln.obj_class, "object"])
    return {"format": LEDGER_FORMAT, "household": household.key, "name": household.name,
            "data_version": household.data_version, "dt": household.dt, "day_start": household.day_start,
            "day_end": household.day_end, "nodes": nodes}


def compact_day(led: Any, household: Any, lines: Mapping[str, Any] | None = None) -> dict:
    """One day's line: the plan the ledger's outcomes index into (the net moves, or under the paper protocol
    the day's script lines) and the ledger itself."""
    from ..sim.protocols import protocol_of

    day = next(d for d in household.days if d.index == led.day)
    if protocol_of(led).needs_plan_file:
        if lines is None:
            raise ValueError("a paper-protocol ledger needs the household's script lines")
        plan = [[ln.t, ln.obj, None, ln.dst] for ln in lines[day.name]]
    else:
        plan = [[m.t, m.obj, m.src, m.dst] for m in day.moves]
    return {"day": led.day, "name": led.day_name, "evaluated": led.evaluated, "plan": plan, "ledger": led.to_dict()}


def _script_lines(household: Any, ledgers: list) -> Mapping[str, Any] | None:
    """The household's script lines when a ledger is the paper protocol's (its outcomes index into them)."""
    from ..sim.protocols import protocol_of

    if not any(protocol_of(led).needs_plan_file for led in ledgers):
        return None
    from ..data.script_lines import load_script_lines

    return load_script_lines(household)


def encode(household: Any, ledgers: Iterable[Any]) -> bytes:
    ledgers = list(ledgers)
    lines = _script_lines(household, ledgers)
    buf = io.BytesIO()
    # mtime=0: the same run gives the same bytes
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=6) as gz:
        gz.write((json.dumps(header(household, lines), separators=(",", ":")) + "\n").encode())
        for led in ledgers:
            gz.write((json.dumps(compact_day(led, household, lines), separators=(",", ":")) + "\n").encode())
    return buf.getvalue()


def in_memory(h: Mapping) -> tuple[dict, dict[int, dict]] | None:
    """The same as :func:`read_ledgers` from a household section still holding its ledgers (``initiative.run``)."""
    leds, hh = h.get("_ledgers"), h.get("_household")
    if not leds or hh is None:
        return None
    lines = _script_lines(hh, list(leds))
    return header(hh, lines), {led.day: compact_day(led, hh, lines) for led in leds}


# --------------------------------------------------------------------------------------------
# Reading back


def check_key(key: object, where: object = "results.json", field: str = "households") -> str:
    """A household key as a name, never a path (it goes into file names: ledgers/KEY.jsonl.gz, view-KEY-...)."""
    from ..data.errors import DataError

    ok = (isinstance(key, str) and 0 < len(key) <= 128 and not key.startswith(".") and key.isprintable()
          and not any(c in key for c in "/\\") and Path(key).name == key)
    if not ok:
        raise DataError(where, field, f"household key {json.dumps(key)[:60]} is not a name (at most 128 "
                        "printable characters, no path separator, no leading '.')")
    return key


def _strict_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def _depth(value: Any, limit: int) -> int:
    """Nesting depth of a parsed JSON value, stopping once past ``limit`` (iterative: no RecursionError)."""
    stack = [(value, 1)]
    deepest = 0
    while stack:
        v, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
    return deepest


def parse_json(text: str | bytes, where: object, what: str) -> Any:
    """Strict JSON: no NaN/Infinity, bounded nesting and number size; a DataError naming ``where`` otherwise."""
    from ..data.errors import DataError

    try:
        value = json.loads(text, parse_constant=_strict_constant)
    except RecursionError:
        raise DataError(where, None, f"not a readable {what} (nested too deeply)") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise DataError(where, None, f"not a readable {what} ({' '.join(str(exc).split())[:200]})") from None
    if _depth(value, MAX_DEPTH) > MAX_DEPTH:
        raise DataError(where, None, f"not a readable {what} (nested more than {MAX_DEPTH} levels)")
    return value


def _shown(value: object) -> str:
    try:
        text = json.dumps(value)
    except (ValueError, TypeError):
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _finite(f: object, field: str, v: object) -> float:
    from ..data.errors import DataError

    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DataError(f, field, f"must be a number, got {_shown(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise DataError(f, field, f"must be a finite number, got {_shown(v)}")
    return x


def _count(f: object, field: str, v: object) -> int:
    from ..data.errors import DataError

    if isinstance(v, bool) or not isinstance(v, int) or v < 0 or v > 10**15:
        raise DataError(f, field, f"must be a whole number >= 0, got {_shown(v)}")
    return v


def _counts(f: object, field: str, c: object) -> None:
    from ..data.errors import DataError

    if not isinstance(c, dict):
        raise DataError(f, field, f"must be an object of counts, got {_shown(c)}")
    for k, n in c.items():
        _count(f, f"{field}.{k}", n)


def validate(res: object, f: object) -> dict:
    """Check what view, explain and compare read from a closed-loop results.json; return it.

    Raises a DataError naming the file and the first field that is not what ``initiative run`` writes
    (the checks run in the file's order: header, households, summary, ledger hashes).
    """
    from ..data.errors import DataError

    headline = _headline()
    _check_header(res, f)
    hh = res.get("households")
    if not isinstance(hh, dict) or not hh:
        raise DataError(f, "households", "missing or empty; not a results.json of `initiative run`")
    for k, h in hh.items():
        check_key(k, f)
        _check_household(h, f"households.{k}", f, headline)
    _check_summary(res.get("summary"), f, headline)
    _check_ledger_hashes(res.get(LEDGERS_KEY), hh, f)
    return res


def _check_header(res: object, f: object) -> None:
    """A closed-loop results object (not an offline evaluation's) with string versions."""
    from ..data.errors import DataError

    if not isinstance(res, dict):
        raise DataError(f, None, "must be a JSON object (the results of `initiative run`)")
    cfg = res.get("config", {})
    if not isinstance(cfg, dict):
        raise DataError(f, "config", f"must be an object, got {_shown(cfg)}")
    if cfg.get("protocol") == "offline":
        raise DataError(f, "config.protocol", "an offline evaluation's results (`initiative evaluate-offline`); "
                        "this reads the results of `initiative run`")
    for name in ("protocol", "code_version", "data_version"):
        if res.get(name) is not None and not isinstance(res[name], str):
            raise DataError(f, name, f"must be a string, got {_shown(res[name])}")


def _check_household(h: object, where: str, f: object, headline: tuple[str, ...]) -> None:
    from ..data.errors import DataError

    if not isinstance(h, dict):
        raise DataError(f, where, f"must be an object, got {_shown(h)}")
    for m in headline:
        _finite(f, f"{where}.{m}", h.get(m))
    _counts(f, f"{where}.counts", h.get("counts", {}))
    if "evaluated_days" in h:
        _count(f, f"{where}.evaluated_days", h["evaluated_days"])
    for field in ("missed_by_reason", "missed_first_of_day_by_reason"):
        if field in h:
            _counts(f, f"{where}.{field}", h[field])
    days = h.get("days", [])
    if not isinstance(days, list):
        raise DataError(f, f"{where}.days", "must be a list of day records")
    for i, d in enumerate(days):
        _check_day_record(d, f"{where}.days[{i}]", f)


def _check_day_record(d: object, at: str, f: object) -> None:
    from ..data.errors import DataError

    if not isinstance(d, dict):
        raise DataError(f, at, f"must be an object, got {_shown(d)}")
    if isinstance(d.get("day"), bool) or not isinstance(d.get("day"), int) or abs(d["day"]) > 10**9:
        raise DataError(f, f"{at}.day", f"must be a day index (an integer), got {_shown(d.get('day'))}")
    if not isinstance(d.get("evaluated", False), bool):
        raise DataError(f, f"{at}.evaluated", f"must be true or false, got {_shown(d.get('evaluated'))}")
    if not isinstance(d.get("name", ""), str):
        raise DataError(f, f"{at}.name", f"must be a string, got {_shown(d.get('name'))}")
    for m in ("net_saved_pct", "perturbed_pct", "f1"):
        _finite(f, f"{at}.{m}", d.get(m))
    if "counts" not in d:
        raise DataError(f, f"{at}.counts", "missing")
    _counts(f, f"{at}.counts", d["counts"])


def _check_summary(summary: object, f: object, headline: tuple[str, ...]) -> None:
    from ..data.errors import DataError

    if not isinstance(summary, dict):
        raise DataError(f, "summary", "must hold mean and std of " + ", ".join(headline))
    for m in headline:
        s = summary.get(m)
        if not isinstance(s, dict):
            raise DataError(f, f"summary.{m}", f"must be an object with mean and std, got {_shown(s)}")
        for part in ("mean", "std"):
            _finite(f, f"summary.{m}.{part}", s.get(part))


def _check_ledger_hashes(owned: object, hh: dict, f: object) -> None:
    """The run's own ledger hashes, when the file lists them: one SHA-256 per household of the run."""
    from ..data.errors import DataError

    if owned is None:
        return
    if not isinstance(owned, dict):
        raise DataError(f, LEDGERS_KEY, f"must be an object of household: sha256, got {_shown(owned)}")
    for k, sha in owned.items():
        if k not in hh:
            raise DataError(f, f"{LEDGERS_KEY}.{check_key(k, f, LEDGERS_KEY)}", "names a household the run has not")
        if not isinstance(sha, str) or len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha):
            raise DataError(f, f"{LEDGERS_KEY}.{k}", f"must be a SHA-256 in hex, got {_shown(sha)}")


def results_file(path: str | os.PathLike) -> Path:
    """``DIR/results.json`` for a run directory, else the path itself (an InitiativeError when missing)."""
    p = Path(path)
    f = p / RESULTS_NAME if p.is_dir() else p
    if not f.is_file():
        why = "no results.json here" if p.is_dir() else "no such file or directory"
        raise InitiativeError(f"{p}: {why} (a run directory is what `initiative run --out DIR` writes)")
    return f


def load(path: str | os.PathLike) -> tuple[dict, Path]:
    """A run's results.json (the file, or the run directory holding it), read and validated; and its folder."""
    from ..data.errors import DataError

    f = results_file(path)
    try:
        with open(f, "rb") as fh:
            data = fh.read(MAX_RESULTS_BYTES + 1)
    except OSError as exc:
        raise DataError(f, None, f"not a readable results file ({exc.strerror or exc})") from None
    if len(data) > MAX_RESULTS_BYTES:
        raise DataError(f, None, f"larger than {MAX_RESULTS_BYTES // 2**20} MiB; not a results.json of `initiative run`")
    return validate(parse_json(data, f, "results file"), f), f.parent


def _candidates(run_dir: Path, key: str) -> list[Path]:
    """Where a run's own ledger of ``key`` may be: ledgers/, then a killed writer's staging or set-aside folder."""
    from ..atomic import is_project_temp

    found = [run_dir / LEDGER_DIR / f"{key}.jsonl.gz"]
    with contextlib.suppress(OSError):
        for d in sorted(run_dir.iterdir()):
            if d.name.startswith(f".{LEDGER_DIR}") and is_project_temp(d.name) and d.is_dir() and not d.is_symlink():
                found.append(d / f"{key}.jsonl.gz")
    return found


def _read_capped(p: Path) -> bytes:
    from ..data.errors import DataError

    if p.is_symlink() or not p.is_file():
        raise DataError(p, None, "not a regular file")
    with open(p, "rb") as fh:
        data = fh.read(MAX_LEDGER_BYTES + 1)
    if len(data) > MAX_LEDGER_BYTES:
        raise DataError(p, None, f"larger than {MAX_LEDGER_BYTES // 2**20} MiB compressed; not a ledger file")
    return data


def _decompressed_lines(p: Path, data: bytes) -> list[bytes]:
    """The ledger's lines, stopping at the decompressed size cap (a gzip bomb costs a few seconds, not memory)."""
    from ..data.errors import DataError

    lines, total = [], 0
    try:
        with gzip.GzipFile(fileobj=io.BytesIO(data)) as gz:
            while True:
                ln = gz.readline(MAX_LEDGER_LINE + 1)
                if not ln:
                    break
                total += len(ln)
                if len(ln) > MAX_LEDGER_LINE or total > MAX_LEDGER_DECOMPRESSED:
                    raise DataError(p, None, f"decompresses to more than {MAX_LEDGER_DECOMPRESSED // 2**20} MiB (or a "
                                    f"line over {MAX_LEDGER_LINE // 2**20} MiB); not a ledger file of `initiative run`")
                if ln.strip():
                    lines.append(ln)
    except (OSError, EOFError, gzip.BadGzipFile) as exc:
        raise DataError(p, None, f"not a readable gzip JSON-lines ledger ({exc})") from None
    return lines


def read_ledgers(run_dir: str | os.PathLike, key: str, sha256: str | None = None, *,
                 legacy: bool = True) -> tuple[dict, dict[int, dict]] | None:
    """``(header, {day index: day line})`` of one household, or None when the run has no ledger of it.

    ``sha256``: the hash results.json names for it; only a file with that hash is used (in ``ledgers/``, or
    left by a writer killed while swapping). Without one (``legacy``: results.json written before it named its
    ledgers) ``ledgers/KEY.jsonl.gz`` is read when its header names the household.
    """
    from ..data.errors import DataError

    run_dir = Path(run_dir)
    check_key(key)
    if sha256 is None:
        if not legacy:
            return None
        p = ledger_path(run_dir, key)
        if not p.is_file():
            return None
        data = _read_capped(p)
    else:
        present = [p for p in _candidates(run_dir, key) if p.is_file() or p.is_symlink()]
        if not present:
            return None  # deleted since: the page goes without a timeline, as for a run that kept none
        for p in present:
            data = _read_capped(p)
            if hashlib.sha256(data).hexdigest() == sha256:
                break
        else:
            raise DataError(ledger_path(run_dir, key), None, "missing, or not the ledger results.json names (its "
                            "SHA-256 differs: another run's, or changed since); the run's timeline cannot be shown")
    lines = _decompressed_lines(p, data)
    if not lines:
        raise DataError(p, None, "empty ledger file")
    days: dict[int, dict] = {}
    head = parse_json(lines[0], p, "ledger header (line 1)")
    if not isinstance(head, dict) or head.get("format") != LEDGER_FORMAT or not isinstance(head.get("nodes"), dict):
        raise DataError(p, "line 1", f"not a ledger header of format {LEDGER_FORMAT}")
    if head.get("household") is not None and head.get("household") != key:
        raise DataError(p, "line 1", f"the ledger of household {_shown(head.get('household'))}, not of {key}")
    for n, ln in enumerate(lines[1:], start=2):
        rec = parse_json(ln, f"{p}: line {n}", "ledger line")
        if not isinstance(rec, dict) or isinstance(rec.get("day"), bool) or not isinstance(rec.get("day"), int) \
                or not isinstance(rec.get("ledger"), dict) or not isinstance(rec.get("plan", []), list):
            raise DataError(p, f"line {n}", "must be an object with an integer 'day', a 'plan' list and a 'ledger' "
                            "object")
        days[rec["day"]] = rec
    return head, days


def ledger_records(res: Mapping, path: str | os.PathLike | None, key: str) -> tuple[dict, dict[int, dict]] | None:
    """A household's ledgers: in memory (a fresh ``initiative.run``), else the run folder's own (by hash)."""
    h = res["households"][key]
    found = in_memory(h)
    if found is None and path is not None:
        owned = res.get(LEDGERS_KEY)
        if isinstance(owned, Mapping):
            sha = owned.get(key)
            found = read_ledgers(path, key, sha, legacy=False) if sha else None
        else:
            found = read_ledgers(path, key)
    return found


def resolve_day(res: Mapping, household: str, day: int | str | None) -> int:
    """A day index of the household's stream from ``--day`` (an index like 5, or a name like train/005).

    None: the household's first evaluated day. Unknown: an InitiativeError listing what exists.
    """
    days = res["households"][household].get("days", [])
    if not days:
        raise InitiativeError(f"household {household}: this run recorded no days")
    if day is None:
        first = next((d for d in days if d.get("evaluated")), days[0])
        return int(first["day"])
    text = str(day).strip()
    for d in days:
        if text == d.get("name") or (text.lstrip("-").isdigit() and len(text) < 12 and int(text) == d.get("day")):
            return int(d["day"])
    lo, hi = days[0], days[-1]
    raise InitiativeError(f"household {household} has no day {text!r} in this run (days {lo['day']}..{hi['day']}, "
                          f"{lo.get('name')}..{hi.get('name')})")
