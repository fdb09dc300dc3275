"""Grids of closed-loop runs (methods x users x households x seeds x options), resumable and parallel.

A sweep is described by a small YAML file::

    name: cthresh
    robots: [gap]                 # or robot: gap
    users: [scripted]
    households: [A, B, C]
    seeds: [0]
    robot_options: {curator: offline}   # fixed options
    grid:                         # robot options to vary (Cartesian product)
      c_thresh: [0.05, 0.1, 0.2]
    user_grid:                    # user options to vary
      noise: [0.0]
    loop: {warmup_days: 5}        # LoopConfig fields, e.g. {protocol: paper, shape: act-reset}
    days: null                    # only the first N days of each household (quick runs)

Each *cell* (one robot, user, household, seed and option set) is run in its own worker
process and written to ``OUT/cells/<id>.json`` as soon as it completes (atomically), so
a killed sweep resumes where it stopped and never recomputes or loses finished cells.
The id is a hash of the cell's full configuration; the seed and the code version are
stored in every cell. Workers run with joblib (processes, ``--jobs N``) or, with
``backend="ray"``, on a Ray cluster through joblib's Ray backend: the same code path.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import yaml

from .. import yamlio

from ..atomic import atomic_open, atomic_write, remove_stale_temps
from ..data.errors import DataError
from ..errors import UsageError
from ..metrics import HEADLINE, aggregate, spread_ddof
from ..sim.protocols import DEFAULT_PROTOCOL, get_protocol, protocol_of

CELL_FORMAT = 1


@dataclass
class SweepConfig:
    name: str = "sweep"
    robots: list[str] = field(default_factory=lambda: ["oracle"])
    users: list[str] = field(default_factory=lambda: ["scripted"])
    households: list[str] = field(default_factory=lambda: ["A", "B", "C"])
    seeds: list[int] = field(default_factory=lambda: [0])
    robot_options: dict[str, Any] = field(default_factory=dict)
    user_options: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list] = field(default_factory=dict)
    user_grid: dict[str, list] = field(default_factory=dict)
    loop: dict[str, Any] = field(default_factory=dict)
    days: int | None = None
    llm: dict[str, Any] = field(default_factory=dict)
    keep_days: list[int] = field(default_factory=list)  # day indices whose full ledger is kept (for timelines)

    @classmethod
    def from_dict(cls, d: dict, source: str = "config") -> "SweepConfig":
        if not isinstance(d, dict):
            raise UsageError(f"{source}: expected a mapping at the top level")
        d = dict(d)
        if "robot" in d:
            d.setdefault("robots", [d.pop("robot")])
        if "user" in d:
            d.setdefault("users", [d.pop("user")])
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise UsageError(f"{source}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        for k in ("robots", "users", "households", "seeds"):
            if k in d and not isinstance(d[k], list):
                d[k] = [d[k]] if not isinstance(d[k], str) else [x.strip() for x in d[k].split(",")]
        _check_types(d, source)
        for k in ("grid", "user_grid"):
            for key, vals in (d.get(k) or {}).items():
                if not isinstance(vals, list) or not vals:
                    raise UsageError(f"{source}: {k}.{key} must be a non-empty list of values")
        from ..sim.loop import LoopConfig

        lk = {f.name for f in fields(LoopConfig)}
        bad = sorted(set(d.get("loop") or {}) - lk)
        if bad:
            raise UsageError(f"{source}: unknown loop setting(s) {', '.join(bad)} (known: {', '.join(sorted(lk))})")
        try:
            loop = LoopConfig(**(d.get("loop") or {}))
        except UsageError as exc:
            raise UsageError(f"{source}: {exc}") from None
        base_url = (d.get("llm") or {}).get("base_url")
        if base_url is not None:  # a bad URL is refused here, not after the workers start (or 61 s of "unreachable")
            from ..llm.client import check_base_url

            check_base_url(base_url, f"{source}: llm.base_url")
        if d.get("days") is not None and loop.warmup_days >= d["days"]:
            raise UsageError(f"{source}: loop.warmup_days={loop.warmup_days} leaves none of days={d['days']} "
                             "evaluated (warm-up days must be fewer than days)")
        return cls(**d)

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> "SweepConfig":
        p = Path(path)
        try:
            size = p.stat().st_size
            if not p.is_file() and not p.is_dir():  # a fifo or a device would block or never end
                raise UsageError(f"{p}: not a regular file, not a sweep file")
            if p.is_file() and size > yamlio.MAX_BYTES:  # refused before it is read (a 300 MB "config")
                raise UsageError(f"{p}: {size} bytes, more than the {yamlio.MAX_BYTES} a sweep file may have")
            data = yamlio.load(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise UsageError(f"{p}: file not found") from None
        except IsADirectoryError:
            raise UsageError(f"{p}: is a directory, not a sweep file") from None
        except UnicodeDecodeError as exc:
            raise UsageError(f"{p}: not UTF-8 text (byte {exc.start})") from None
        except OSError as exc:
            raise UsageError(f"{p}: cannot read ({exc.strerror or exc})") from None
        except yamlio.TooLargeError as exc:
            raise UsageError(f"{p}: refused before building it: {exc}") from None
        except yaml.YAMLError as exc:
            raise UsageError(f"{p}: not valid YAML ({exc})") from None
        if data is None:  # an empty file (or only comments) is a mistake, not a request for the default sweep
            raise UsageError(f"{p}: empty sweep file (give at least robots: [...]; see configs/)")
        return cls.from_dict(data, str(p))

    def cells(self, data_root: str) -> list[dict]:
        """Every cell of the grid, in a stable order."""
        def product(grid: dict) -> list[dict]:
            keys = sorted(grid)
            return [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))] or [{}]

        out = []
        for robot, user, ro, uo, seed, hh in itertools.product(self.robots, self.users, product(self.grid),
                                                               product(self.user_grid), self.seeds, self.households):
            # the protocol always explicit in the cell, so that a cell's id and its tables never depend on
            # which default an installation had (paper since 0.2; docs/protocols.md)
            loop = {"protocol": DEFAULT_PROTOCOL, **self.loop, "seed": int(seed)}
            observations = get_protocol(loop["protocol"]).observations
            if len(observations) > 1:  # explicit too where the protocol has a choice (its default changed in 0.3)
                loop.setdefault("observe", observations[0])
            cell = {
                "robot": robot,
                "user": user,
                "household": hh,
                "seed": int(seed),
                "robot_options": {**self.robot_options, **ro},
                "user_options": {**self.user_options, **uo},
                "loop": loop,
                "days": self.days,
                "llm": self.llm,
                "data": str(data_root),
            }
            if self.keep_days:
                cell["keep_days"] = sorted(int(x) for x in self.keep_days)
            cell["id"] = cell_id(cell)
            out.append(cell)
        return out


def _check_types(d: dict, source: str) -> None:
    """Every field of a sweep file has the type the runner needs; a wrong one is a UsageError naming it."""
    def fail(key: str, want: str) -> None:
        raise UsageError(f"{source}: {key} must be {want}, got {d[key]!r}")

    for key in ("robots", "users", "households"):
        if key in d:
            vals = d[key]
            if not vals or not all(isinstance(v, str) and v.strip() for v in vals):
                fail(key, "a non-empty list of names")
            if len(set(vals)) != len(vals):
                fail(key, "a list without duplicates")
    if "seeds" in d:
        if not d["seeds"] or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in d["seeds"]):
            fail("seeds", "a non-empty list of integers >= 0")
        if len(set(d["seeds"])) != len(d["seeds"]):
            fail("seeds", "a list without duplicates")
    for key in ("robot_options", "user_options", "grid", "user_grid", "loop", "llm"):
        if key in d and d[key] is not None and not isinstance(d[key], dict):
            fail(key, "a mapping")
        if d.get(key) is None and key in d:
            d[key] = {}
    if "name" in d and not _safe_name(d["name"]):
        fail("name", "a folder name (letters, digits and . _ + = -, not '.' or '..', no path separator)")
    days = d.get("days")
    if days is not None and (not isinstance(days, int) or isinstance(days, bool) or days < 1):
        fail("days", "null or an integer >= 1")
    if "keep_days" in d and (not isinstance(d["keep_days"], list) or not all(
            isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in d["keep_days"])):
        fail("keep_days", "a list of day indices >= 0")


def _safe_name(name: Any) -> bool:
    """A sweep name is the default folder ``sweeps/NAME``: one path component that stays inside ``sweeps/``."""
    return (isinstance(name, str) and name not in (".", "..") and len(name) <= 200
            and re.fullmatch(r"[A-Za-z0-9_.+=-]+", name) is not None)


# A sweep with more cells than this asks for --yes before any work (2M cells once took 2.4 GB before an error);
# the largest grid shipped in configs/ has a few hundred.
MAX_CELLS = 10_000


def cell_count(cfg: "SweepConfig") -> int:
    """How many cells ``cfg.cells`` would make, counted without making them."""
    n = len(cfg.robots) * len(cfg.users) * len(cfg.seeds) * len(cfg.households)
    for grid in (cfg.grid, cfg.user_grid):
        for vals in grid.values():
            n *= len(vals)
    return n


def check_cell_count(cfg: "SweepConfig", yes: bool, source: str, limit: int = MAX_CELLS) -> int:
    """The grid's size; over ``limit`` a UsageError unless ``yes`` (``--yes``) says it is meant."""
    n = cell_count(cfg)
    if n > limit and not yes:
        raise UsageError(f"{source}: the grid has {n} cells, more than {limit}; pass --yes if you mean it")
    return n


def check_keep_days(cfg: "SweepConfig", days_of: dict[str, int], source: str) -> None:
    """Every ``keep_days`` index is a day of every household's stream (``days_of``: key -> days run)."""
    for key, n in days_of.items():
        out = sorted(x for x in cfg.keep_days if x >= n)
        if out:
            raise UsageError(f"{source}: keep_days {out[:3]}: household {key} has days 0..{n - 1} in this sweep")


def public_cell(cell: dict) -> dict:
    """The cell as it may be written to disk: LLM settings without credentials (see runner.public_llm_settings)."""
    from .runner import public_llm_settings

    return {**cell, "llm": public_llm_settings(dict(cell.get("llm") or {}))}


def cell_id(cell: dict) -> str:
    """A stable id from everything that changes a cell's figures (not where the data lives, nor credentials).

    The data and code a cell was computed with are not in the id; they are stored in the cell
    file and checked before it is reused (:func:`finished_cells`).
    """
    key = {k: v for k, v in public_cell(cell).items() if k not in ("id", "data")}
    blob = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _parent_gone(parent: int | None) -> bool:
    """Whether the sweep process ``parent`` that handed out this cell has died (a SIGKILL'd sweep's loky workers
    must not go on writing cells into a folder whose lock nobody holds). ``None``: not checked (Ray)."""
    if parent is None or parent in (os.getpid(), os.getppid()):
        return False
    try:
        os.kill(parent, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError):
        return False
    return os.getppid() == 1  # reparented to init: our parent is gone even if its pid was reused


def run_cell(cell: dict, out_dir: str, parent: int | None = None, fresh: bool = False) -> dict:
    """Run one cell in this process and write its file; the unit of work of every backend.

    ``parent`` is the sweep's pid: when it has died (killed) the cell is neither started nor written.
    ``fresh``: drop the robot modules an earlier cell of this worker imported first, so that the fingerprint lists
    only this cell's (experiments/fingerprint.py); run_cells asks for it in worker processes only, not when the
    cells run in the calling process, whose modules others hold (the fingerprint is then a superset:
    conservative).
    """
    if _parent_gone(parent):
        return {"id": cell["id"], "wall_seconds": 0.0, "abandoned": True}
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from .fingerprint import environment, fingerprint, fresh_robot_modules

    if fresh:
        fresh_robot_modules()  # this cell's fingerprint lists the robot modules it imports, not an earlier cell's
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    from ..data.paths import load_households
    from ..sim.loop import LoopConfig
    from .runner import RunSpec, code_version, make_llm_client, run_household, run_validity

    spec = RunSpec(robot=cell["robot"], user=cell["user"], households=[cell["household"]],
                   robot_options=dict(cell["robot_options"]), user_options=dict(cell["user_options"]),
                   loop=LoopConfig(**cell["loop"]), data=cell["data"], days=cell["days"], llm=dict(cell["llm"] or {}))
    (h,) = load_households([cell["household"]], Path(cell["data"]))
    llm = make_llm_client(spec.llm)
    t0 = time.perf_counter()
    policy: dict = {}
    res = run_household(spec, h, llm=llm, llm_policy_out=policy)
    ledgers = res.pop("_ledgers", [])
    keep = set(cell.get("keep_days") or ())
    if keep:
        res["ledgers"] = {str(led.day): led.to_dict() for led in ledgers if led.day in keep}
    record = {
        "format": CELL_FORMAT,
        "cell": public_cell(cell),
        "code_version": code_version(),
        "data_version": h.data_version,
        "result": res,
        "wall_seconds": time.perf_counter() - t0,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
        # every package file imported while it ran, hashed: the cell is reused while they are unchanged
        "fingerprint": fingerprint(),
        "environment": environment(),
    }
    if llm is not None and hasattr(llm, "stats"):
        record["llm"] = llm.stats()
    record.update(run_validity(record.get("llm"), llm, policy))  # valid / invalid_reasons / llm_fallbacks per cell
    if _parent_gone(parent):  # the sweep was killed while this cell ran: its folder is no longer ours to write
        return {"id": cell["id"], "wall_seconds": record["wall_seconds"], "abandoned": True}
    path = Path(out_dir) / "cells" / f"{cell['id']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(record) + "\n")  # a killed worker never leaves a half-written cell
    return {"id": cell["id"], "wall_seconds": record["wall_seconds"]}


def finished_cells(out_dir: str | os.PathLike, data_versions: dict[str, str] | None = None,
                   code: str | None = None, stale: list[str] | None = None,
                   bad: dict[str, str] | None = None) -> dict[str, dict]:
    """Cells already on disk that may be reused.

    A file that is not a well-formed finished cell (unreadable, not JSON, another format, an id
    that is not its name, or a missing or mistyped field that the summaries read) is not reused,
    so it is recomputed; ``bad`` (when given) maps its name (the cell id) to a line naming the file
    and the field at fault, ``PATH: FIELD: problem``, which :func:`run_cells` prints. With
    ``data_versions`` (household key -> data version) and ``code`` (the code version), a cell
    computed with other data or other code is not reused either; a line saying why is appended to
    ``stale``.
    """
    found = {}
    for p in sorted((Path(out_dir) / "cells").glob("*.json")):
        try:
            if not p.is_file():  # a folder (or a fifo) named like a cell: never read, never replaced
                problem = None, "not a regular file"
            else:
                rec = json.loads(p.read_text(encoding="utf-8"))
                problem = _cell_problem(rec, p.stem)
        except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
            problem = None, f"not a readable JSON cell file ({type(exc).__name__})"
        except RecursionError:  # JSON nested too deeply for the decoder
            problem = None, "not a readable JSON cell file (nested too deeply)"
        if problem is not None:
            if bad is not None:
                bad[p.stem] = str(DataError(p, *problem))
            continue
        hh = rec["cell"]["household"]
        if data_versions is not None and hh in data_versions and rec.get("data_version") != data_versions[hh]:
            if stale is not None:
                stale.append(f"{p.stem}: household {hh} data {rec.get('data_version')} != {data_versions[hh]}")
            continue
        if code is not None:
            why = stale_code(rec, code)
            if why:
                if stale is not None:
                    stale.append(f"{p.stem}: {why}")
                continue
        found[p.stem] = rec
    return found


def stale_code(rec: dict, code: str) -> str | None:
    """Why a finished cell's code is not the installed code (None when it may be reused).

    A cell with a fingerprint (experiments/fingerprint.py) is stale only when a package file it imported changed;
    an older cell without one is stale when its code version differs.
    """
    fp = rec.get("fingerprint")
    if isinstance(fp, dict) and fp and all(isinstance(v, str) for v in fp.values()):
        from .fingerprint import changed_files

        changed = changed_files(fp)
        if changed:
            return f"changed since it ran: {', '.join(changed[:3])}{' ...' if len(changed) > 3 else ''}"
        return None
    if rec.get("code_version") != code:
        return f"code {rec.get('code_version')} != {code}"
    return None


# the fields of a cell file that the sweep's summaries and the reproduction report read: (field, type, wanted)
_MAPPING, _NAME, _INT, _NUMBER = (dict, "a mapping"), (str, "a name"), (int, "an integer"), ((int, float), "a number")
_CELL_FIELDS = {"robot": _NAME, "user": _NAME, "household": _NAME, "seed": _INT, "robot_options": _MAPPING,
                "user_options": _MAPPING, "loop": _MAPPING}
_RESULT_FIELDS = {**{k: _NUMBER for k in HEADLINE}, "counts": _MAPPING, "evaluated_days": _INT,
                  "days": (list, "a list"), "by_tag": _MAPPING, "user": _MAPPING}
_OPTIONAL_RESULT_FIELDS = {"robot_move_fates": _MAPPING, "missed_by_reason": _MAPPING, "ledgers": _MAPPING}


def _finite(x: float) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an integer of 400 digits
        return False


def _cell_problem(rec: Any, cid: str) -> tuple[str | None, str] | None:
    """``(field, problem)`` when a cell file's JSON ``rec`` is not a well-formed finished cell ``cid``, else None."""
    def check(obj: dict, prefix: str, spec: dict, optional: bool = False) -> tuple[str, str] | None:
        for key, (types, want) in spec.items():
            if key not in obj:
                if optional:
                    continue
                return prefix + key, "missing"
            v = obj[key]
            if not isinstance(v, types) or isinstance(v, bool):
                return prefix + key, f"must be {want}, got {json.dumps(v)[:60]}"
        return None

    if not isinstance(rec, dict):
        return None, "expected a JSON object"
    if rec.get("format") != CELL_FORMAT:
        return "format", f"expected {CELL_FORMAT}, got {rec.get('format')!r}"
    problem = check(rec, "", {"cell": _MAPPING, "result": _MAPPING})
    if problem:
        return problem
    cell, res = rec["cell"], rec["result"]
    if cell.get("id") != cid:
        return "cell.id", f"expected {cid!r} (the file's name), got {cell.get('id')!r}"
    optional_cell = {"days": _INT} if cell.get("days") is not None else {}
    optional_top = {"wall_seconds": _NUMBER} if rec.get("wall_seconds") is not None else {}
    count_keys = protocol_of(cell).count_keys
    problem = (check(cell, "cell.", _CELL_FIELDS) or check(cell, "cell.", optional_cell)
               or check(res, "result.", _RESULT_FIELDS) or check(res, "result.", _OPTIONAL_RESULT_FIELDS, True)
               or check(res["counts"], "result.counts.", {k: _INT for k in count_keys})
               or check(res["user"], "result.user.", {"queries": _INT, "decisions": _MAPPING})
               or check(rec, "", optional_top))
    if problem:
        return problem
    # the content is the cell it claims to be: a cell relabelled to another robot or household is not reused
    try:
        recomputed = cell_id(cell)
    except (TypeError, ValueError, RecursionError):
        recomputed = None
    if recomputed != cid:
        return "cell", f"its content is not cell {cid} (the id recomputed from it is {recomputed}): edited or foreign"
    for key in HEADLINE:  # NaN or Infinity would print as "nan ± nan" in the summaries
        if not _finite(res[key]):
            return f"result.{key}", f"must be a finite number, got {res[key]!r}"
    for prefix, obj, keys in (("result.counts.", res["counts"], count_keys), ("result.", res, ("evaluated_days",)),
                              ("result.user.", res["user"], ("queries",))):
        for key in keys:
            if obj[key] < 0:
                return prefix + key, f"must be >= 0, got {obj[key]}"
    if rec.get("wall_seconds") is not None and not (_finite(rec["wall_seconds"]) and rec["wall_seconds"] >= 0):
        return "wall_seconds", f"must be a finite number >= 0, got {rec['wall_seconds']!r}"
    return None


def run_cells(cells: Sequence[dict], out_dir: str | os.PathLike, jobs: int = 1, backend: str = "loky",
              ray_address: str | None = None, progress: bool = True,
              on_done: Callable[[dict], None] | None = None, data_versions: dict[str, str] | None = None,
              code: str | None = None, log: Callable[[str], None] | None = None) -> dict[str, dict]:
    """Run the cells not yet on disk; return every finished cell record (old and new).

    With ``data_versions`` and ``code`` (see :func:`finished_cells`) a cell on disk computed with
    other data or code is recomputed, and ``log`` says so. A cell file of these cells that is not a
    well-formed finished cell is recomputed too (a tampered or foreign file is never reused nor
    silently dropped): one line naming the file and the field at fault goes to ``log``, or to
    stderr without one.
    """
    import joblib
    from tqdm import tqdm

    out = Path(out_dir)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    remove_stale_temps(out / "cells")
    stale: list[str] = []
    bad: dict[str, str] = {}
    done = finished_cells(out, data_versions, code, stale, bad)
    wanted = {c["id"] for c in cells}
    stale = [s for s in stale if s.split(":", 1)[0] in wanted]
    if stale and log is not None:
        log(f"recomputing {len(stale)} cell(s) computed with other data or code, e.g. {stale[0]}")
    say = log or (lambda line: print(f"sweep: {line}", file=sys.stderr))
    for cid in sorted(wanted & set(bad)):  # never silently: each malformed cell file is named before it is recomputed
        where = out / "cells" / f"{cid}.json"
        if where.exists() and not where.is_file():  # a folder in the cell's place is not ours to replace
            raise UsageError(f"{where}: is not a regular file, so cell {cid} cannot be written there; move it away")
        say(f"recomputing a cell file that is not a well-formed finished cell: {bad[cid]}")
    todo = [c for c in cells if c["id"] not in done]
    if todo:
        if backend == "ray":
            _init_ray(ray_address, jobs)
            backend_ctx = joblib.parallel_config(backend="ray")
            n_jobs = jobs if jobs > 0 else -1
            return_as = "list"  # the Ray backend returns results only at the end (cells are still written as they finish)
        elif backend in ("loky", "threading", "sequential"):
            backend_ctx = joblib.parallel_config(backend=backend if jobs != 1 else "sequential")
            n_jobs = jobs
            return_as = "generator_unordered"  # cells reported as they finish
        else:
            raise UsageError(f"unknown backend {backend!r} (choose loky or ray)")
        with backend_ctx, tqdm(total=len(todo), desc="cells", unit="cell", disable=None if progress else True) as bar:
            par = joblib.Parallel(n_jobs=n_jobs, return_as=return_as)
            parent = None if backend == "ray" else os.getpid()  # Ray workers may run on other hosts
            in_process = backend in ("threading", "sequential") or jobs == 1
            for info in par(joblib.delayed(run_cell)(c, str(out), parent, not in_process) for c in todo):
                bar.update(1)
                if on_done:
                    on_done(info)
        done = finished_cells(out, data_versions, code)
    return {c["id"]: done[c["id"]] for c in cells if c["id"] in done}


def _init_ray(address: str | None, jobs: int) -> None:
    try:
        import ray
        from ray.util.joblib import register_ray
    except ImportError:
        raise UsageError("the ray backend needs the optional extra: pip install 'initiative[ray]'") from None
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kwargs["address"] = address
        else:
            kwargs["num_cpus"] = jobs if jobs > 0 else None
        ray.init(**kwargs)
    register_ray()


def group_results(records: Iterable[dict]) -> list[dict]:
    """Group cells that differ only by household into rows with mean ± std (like the paper's tables)."""
    groups: dict[str, dict] = {}
    for rec in records:
        c = rec["cell"]
        key = json.dumps({k: c[k] for k in ("robot", "user", "seed", "robot_options", "user_options", "loop", "days")},
                         sort_keys=True, default=str)
        g = groups.setdefault(key, {"robot": c["robot"], "user": c["user"], "seed": c["seed"],
                                    "robot_options": c["robot_options"], "user_options": c["user_options"],
                                    "loop": c["loop"], "days": c["days"], "households": {}})
        g["households"][c["household"]] = rec["result"]
    rows = []
    for g in groups.values():
        g["households"] = dict(sorted(g["households"].items()))
        # the paper protocol's tables give the sample sd, as the reference's do (docs/protocols.md)
        g["summary"] = aggregate(g["households"], HEADLINE, ddof=spread_ddof(protocol_of(g).name))
        rows.append(g)
    return rows


def write_summary(rows: Sequence[dict], out_dir: str | os.PathLike) -> tuple[Path, Path]:
    """``summary.csv`` (one line per row and household, plus the mean) and ``summary.md``."""
    import csv

    from .tables import markdown_table

    out = Path(out_dir)
    csv_path, md_path = out / "summary.csv", out / "summary.md"
    varying = sorted({k for r in rows for k in r["robot_options"]})
    uvarying = sorted({k for r in rows for k in r["user_options"]})
    with atomic_open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["robot", "user", "seed", *[f"robot.{k}" for k in varying], *[f"user.{k}" for k in uvarying],
                    "household", *HEADLINE, "skipped", "as_is", "corrected", "undo", "robot_moves", "rejected"])
        for r in rows:
            opts = [r["robot_options"].get(k, "") for k in varying] + [r["user_options"].get(k, "") for k in uvarying]
            for hk, h in r["households"].items():
                c = h["counts"]
                w.writerow([r["robot"], r["user"], r["seed"], *opts, hk, *[f"{h[k]:.6g}" for k in HEADLINE],
                            c["skipped"], c.get("as_is", c.get("done_as_is")), c["corrected"], c["undo"],
                            c["robot_moves"], c["rejected"]])  # the paper protocol's as-is is done_as_is
            w.writerow([r["robot"], r["user"], r["seed"], *opts, "mean",
                        *[f"{r['summary'][k]['mean']:.6g}" for k in HEADLINE], "", "", "", "", "", ""])
    header = ["robot", "user", "seed", *varying, *[f"user.{k}" for k in uvarying], "households",
              "Net Saved (%)", "Perturbed (%)", "F1"]
    body = []
    for r in rows:
        s = r["summary"]
        body.append([r["robot"], r["user"], str(r["seed"]), *[str(r["robot_options"].get(k, "")) for k in varying],
                     *[str(r["user_options"].get(k, "")) for k in uvarying], ",".join(r["households"]),
                     f"{s['net_saved_pct']['mean']:.1f} ± {s['net_saved_pct']['std']:.1f}",
                     f"{s['perturbed_pct']['mean']:.1f} ± {s['perturbed_pct']['std']:.1f}",
                     f"{s['f1']['mean']:.3f} ± {s['f1']['std']:.3f}"])
    atomic_write(md_path, markdown_table(header, body) + "\n")
    return csv_path, md_path
