"""What ``initiative reproduce`` runs: its options, the experiments' constants and the :class:`Plan` of cells.

The plan is built from what this installation has (robots, users, an LLM endpoint); what it leaves out is listed
in ``Plan.skipped`` so that the report names it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import UsageError
from .. import chain as _chain
from ...robots import ROBOTS
from ...robots.spec import ROBOT_SPECS, paper_table2, robot_spec
from ...sim.protocols.net import NET as _NET
from ...sim.protocols.paper import PAPER as _PAPER
from ...sim.users import USERS, user_spec
from ..sweep import SweepConfig

NET, PAPER = _NET.name, _PAPER.name  # the report's two parts: our loop's tables, the authors' harness's


@dataclass(frozen=True)
class SharedPoint:
    """A sweep point that is another experiment's cell: ``source``'s ``robot`` / ``user`` row, whose robot
    options plus ``key`` = ``value`` make the point (the c_thresh sweep's default threshold is Table II's GAP)."""
    source: str
    robot: str
    user: str
    key: str
    value: Any


# what describes a robot is its spec (robots/spec.py): Table II's rows and order, the LLM it needs, its title
TABLE2_METHODS = paper_table2()
# the paper protocol's rows (docs/protocols.md); GAP with the reference's knobs is the `gap` preset `harness`
PAPER_METHODS = ("oracle", "markov", "slatepro", "streak", "nopa", "gap")
PAPER_C_THRESH_GRID = (0.0, 0.1, 0.2, 0.3, 0.5)
# the paper protocol's core beside the net tables (a run of one household under this protocol: Oracle ~1 s,
# Markov ~1 min, GAP ~5 min, SLaTe-PRO and STREAK ~7-8 min of one core)
PAPER_CORE_SCRIPTED = ("oracle", "markov", "gap")
# our GAP options standing for the reference's ablation flags (PFSINGLE, NOPREC, NOPREP)
PAPER_ABLATIONS = {"no_pf": ("no particle filter", {"n_particles": 1}),
                   "no_precedence": ("no precedence gate", {"precedence_factor": 1.0}),
                   "no_prep": ("no prep branch", {"future_horizon": 0})}
C_THRESH_GRID = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
# the headline tables that run every learned robot with each seed of ``reproduce --seeds N`` (deterministic
# robots once): Table II under both protocols and both users, and the paper protocol's act-reset table; title ->
# (sweeps, user). Seed 0 is each sweep itself; its extra seeds are the sweep NAME__seeds (experiments/seeds.py)
_HARNESS = {m: _chain.table_harness_sweep(m) for m in ("slatepro", "streak", "nopa")}  # Table II's order
SEED_TABLES = {
    "Table II (paper protocol), scripted user": (("paper_table2", "paper_table2_streak", "paper_table2_gap_harness",
                                                  *_HARNESS.values()), "scripted"),
    "Table II (paper protocol), adaptive user": (("paper_table2", "paper_table2_streak_guarded",
                                                  "paper_table2_gap_harness", _HARNESS["slatepro"],
                                                  _HARNESS["streak"] + "_guarded", _HARNESS["nopa"]), "adaptive"),
    "act-reset (paper protocol)": (("paper_act_reset",), "scripted"),
    "Table II (net protocol), scripted user": (("table2", "table2_streak", "table2_gap_paper"), "scripted"),
    "Table II (net protocol), adaptive user": (("table2", "table2_streak_guarded", "table2_gap_paper"), "adaptive"),
}
STREAK_SAFEGUARDS = dict(robot_spec("streak").variants["guarded"])  # type: ignore[union-attr]
METHOD_NAMES = {s.name: s.title for s in ROBOT_SPECS}


@dataclass
class ReproduceOptions:
    out: Path = Path("report")
    data: str | None = None
    quick: bool = False
    jobs: int = 0  # 0 = all cores
    backend: str = "loky"
    ray_address: str | None = None
    llm: dict[str, Any] = field(default_factory=dict)
    households: str | None = None  # default A,B,C (quick: A)
    days: int | None = None  # default all (quick: 20)
    timeline_day: int | None = None  # default: the first test day (quick: the last day)
    progress: bool = True
    generated: int = 0  # N > 0: also every method on N generated households and around a routine shift
    protocol: str = "both"  # net: our loop only; paper: the authors' harness only; both (default)
    paper_core: bool = False  # paper protocol: its core only (Oracle, Markov, GAP, scripted; --quick implies it)
    seeds: int | None = None  # seeds of the learned robots in the headline tables (default 3; --quick/--paper-core 1)
    command: str | None = None  # the command line, for the report's header
    chain_full: bool = False  # the measured chain's expensive steps too (experiments/chain.py EXPENSIVE: hours each)
    reuse: str | None = None  # a cell store (docs/results/cells) to fill OUT from before running (store.py)



class Plan:
    """The experiments to run, built from what this installation has."""

    def __init__(self, opts: ReproduceOptions, households: list[str], n_days: int, have_llm: bool):
        self.opts = opts
        self.households = households
        self.n_days = n_days
        self.have_llm = have_llm
        self.skipped: list[str] = []
        self.robots = [m for m in TABLE2_METHODS if self._robot_ok(m)]
        self.users = [u for u in ("scripted", "adaptive", "llm") if self._user_ok(u)]
        if opts.quick:
            self.timeline_day = n_days - 1
        else:
            self.timeline_day = opts.timeline_day if opts.timeline_day is not None else min(65, n_days - 1)
        self.sweeps: dict[str, SweepConfig] = {}
        # a sweep's point that is another experiment's cell (no cell of its own; run.py copies that cell's row
        # into the sweep, verify reruns the cell): experiment -> SharedPoint; see shared_source
        self.shared_points: dict[str, SharedPoint] = {}
        # the report has one part per protocol it runs (PROTOCOLS' keys name them); "both": every part
        self.protocols = {"both": (NET, PAPER)}.get(opts.protocol, (opts.protocol,))
        if any(p not in (NET, PAPER) for p in self.protocols):
            raise UsageError(f"--protocol {opts.protocol!r}: must be {NET}, {PAPER} or both")
        self.net = NET in self.protocols
        self.paper = PAPER in self.protocols
        if self.paper:
            self._paper_sweeps(opts, households)
        if not self.net:
            return
        base = dict(households=households, days=opts.days, llm=opts.llm)
        # STREAK meets a reacting user with the paper's footnote safeguards (at most 2 moves per tick,
        # never onto a node's own child); against the scripted user it runs as published.
        guarded = "streak" in self.robots and any(u != "scripted" for u in self.users)
        plain = [m for m in self.robots if not (guarded and m == "streak")]
        self.sweeps["table2"] = SweepConfig(name="table2", robots=plain, users=self.users,
                                            keep_days=[self.timeline_day], **base)
        if guarded:
            self.sweeps["table2_streak"] = SweepConfig(name="table2_streak", robots=["streak"], users=["scripted"],
                                                       **base)
            self.sweeps["table2_streak_guarded"] = SweepConfig(
                name="table2_streak_guarded", robots=["streak"], users=[u for u in self.users if u != "scripted"],
                robot_options=dict(STREAK_SAFEGUARDS), **base)
        shift = [m for m in ("slatepro", "streak", "nopa", "gap") if m in self.robots]
        if shift:
            self.sweeps["table3"] = SweepConfig(name="table3", robots=shift, users=["scripted"],
                                                loop={"warmup_days": max(0, n_days - 5)}, **base)
        if "gap" in self.robots:
            grid = (0.05, 0.1, 0.3) if opts.quick else C_THRESH_GRID
            # The default threshold's point is Table II's GAP row itself: the same run under another id
            # would cost three GAP runs and, being the same cell, give the same figures.
            from ...robots.gap.config import GapConfig

            default = GapConfig().c_thresh if "scripted" in self.users else None
            grid = [c for c in grid if c != default]
            if default is not None:
                self.shared_points["cthresh"] = SharedPoint("table2", "gap", "scripted", "c_thresh", default)
            self.sweeps["cthresh"] = SweepConfig(name="cthresh", robots=["gap"], users=["scripted"],
                                                 grid={"c_thresh": list(grid)}, **base)
            self.sweeps["accepted_only"] = SweepConfig(name="accepted_only", robots=["gap"], users=["scripted"],
                                                       robot_options={"train_on": "accepted"}, **base)
            self.sweeps["label_curator"] = SweepConfig(name="label_curator", robots=["gap"], users=["scripted"],
                                                       robot_options={"curator": "label"}, **base)
            # Table II's second GAP row: the paper's configuration beside the shipped one (docs/gap.md)
            self.sweeps["table2_gap_paper"] = SweepConfig(name="table2_gap_paper", robots=["gap"], users=self.users,
                                                          robot_options={"preset": "paper"}, **base)
        else:
            self.skipped.append("c_thresh sweep, GAP split, accepted-only ablation: the `gap` robot is not installed")
        for name, cfg in self.sweeps.items():  # the net tables say so (paper is the loop's default)
            if not name.startswith("paper_"):
                cfg.loop = {"protocol": NET, **cfg.loop}

    def _paper_sweeps(self, opts: ReproduceOptions, households: list[str]) -> None:
        """The paper protocol's experiments (docs/protocols.md), beside the reference harness's own figures."""
        base = dict(households=households, days=opts.days, llm=opts.llm)
        robots = [m for m in PAPER_METHODS if m in ROBOTS]
        users = [u for u in ("scripted", "adaptive") if u in USERS]
        paper_loop = {"protocol": PAPER}
        full = not (opts.paper_core or opts.quick)
        if full:
            # STREAK meets a reacting user with the footnote safeguards, as the reference's LLM-user cell does
            plain = [m for m in robots if m != "streak" or users == ["scripted"]]
            self.sweeps["paper_table2"] = SweepConfig(name="paper_table2", robots=plain, users=users,
                                                      loop=paper_loop, **base)
            if "streak" in robots and users != ["scripted"]:
                self.sweeps["paper_table2_streak"] = SweepConfig(name="paper_table2_streak", robots=["streak"],
                                                                 users=["scripted"], loop=paper_loop, **base)
                self.sweeps["paper_table2_streak_guarded"] = SweepConfig(
                    name="paper_table2_streak_guarded", robots=["streak"], users=[u for u in users if u != "scripted"],
                    loop=paper_loop, robot_options=dict(STREAK_SAFEGUARDS), **base)
            ar_robots = robots
        else:
            # the paper protocol's core (--paper-core, --quick): the Oracle check and the fast rows, for a smoke
            # test (a SLaTe-PRO or STREAK run of a household is 1-1.5 min of one core under this protocol)
            core = [m for m in PAPER_CORE_SCRIPTED if m in robots]
            self.sweeps["paper_table2"] = SweepConfig(name="paper_table2", robots=core, users=["scripted"],
                                                      loop=paper_loop, **base)
            if "oracle" in robots and "adaptive" in users:
                self.sweeps["paper_table2_adaptive"] = SweepConfig(name="paper_table2_adaptive", robots=["oracle"],
                                                                   users=["adaptive"], loop=paper_loop, **base)
            ar_robots = [m for m in ("oracle",) if m in robots]
            left = [METHOD_NAMES.get(m, m) for m in robots if m not in core]
            self.skipped.append(f"paper protocol (`--paper-core`{' / `--quick`' if opts.quick else ''}: its core "
                                f"only): {', '.join(left)} under the scripted user, every learned method under "
                                "the adaptive user and in the act-reset shape, the c_thresh sweep and the GAP "
                                "ablations; without the flag `initiative reproduce` runs them all")
        if "gap" in robots and _gap_has_preset("harness"):
            # the reference's knobs for GAP (lead gate off, acceptance gate with build-upon, ...; branch `gap`)
            self.sweeps["paper_table2_gap_harness"] = SweepConfig(
                name="paper_table2_gap_harness", robots=["gap"], users=users if full else ["scripted"],
                loop=paper_loop, robot_options={"preset": "harness"}, **base)
        elif "gap" in robots:
            self.skipped.append("paper protocol, GAP with the reference's knobs (`--robot-opt preset=harness`): "
                                "this installation's GAP has no such preset")
        if full:  # the measured chain from each shipped learned robot to its preset=harness (experiments/chain.py)
            methods = [m for m in _chain.METHODS if m in robots]
            self.sweeps.update(_chain.chain_sweeps(households, opts.days, opts.llm, methods, self.sweeps,
                                                   include_expensive=opts.chain_full))
            self.skipped += _chain.not_run(methods, opts.chain_full)
            # Table II's harness row of each baseline under both users (the chain's last step that runs)
            self.sweeps.update(_chain.table_harness_sweeps(households, opts.days, opts.llm, methods, users,
                                                           STREAK_SAFEGUARDS, opts.chain_full))
        self.sweeps["paper_act_reset"] = SweepConfig(name="paper_act_reset", robots=ar_robots, users=["scripted"],
                                                     loop={"protocol": PAPER, "shape": "act-reset"}, **base)
        if "gap" in robots and full:
            from ...robots.gap.config import GapConfig

            default = GapConfig().c_thresh
            self.sweeps["paper_cthresh"] = SweepConfig(
                name="paper_cthresh", robots=["gap"], users=["scripted"], loop=paper_loop,
                grid={"c_thresh": [c for c in PAPER_C_THRESH_GRID if c != default]}, **base)
            for slug, (_label, options) in PAPER_ABLATIONS.items():
                self.sweeps[f"paper_ablation_{slug}"] = SweepConfig(
                    name=f"paper_ablation_{slug}", robots=["gap"], users=["scripted"], loop=paper_loop,
                    robot_options=dict(options), **base)

    def shared_source(self, experiment: str, robot_options: dict) -> tuple[str, dict] | None:
        """(experiment, robot options) of the cell a published row of ``experiment`` was copied from, for a sweep
        point that has no cell of its own (the c_thresh sweeps' default threshold is Table II's GAP row); None
        for a row with a cell of its own."""
        pt = self.shared_points.get(experiment)
        if pt is None or pt.key not in robot_options or robot_options[pt.key] != pt.value:
            return None
        return pt.source, {k: v for k, v in robot_options.items() if k != pt.key}

    def protocol_of(self, experiment: str) -> str | None:
        """The protocol an experiment's cells ran under (its sweep's loop; ``NAME__seeds`` is NAME's), or None for
        an experiment this plan does not run."""
        from ...sim.protocols import DEFAULT_PROTOCOL
        from ..seeds import SEED_SUFFIX

        sweep = self.sweeps.get(experiment.removesuffix(SEED_SUFFIX))
        return None if sweep is None else (sweep.loop or {}).get("protocol", DEFAULT_PROTOCOL)

    def row_label(self, row: dict) -> str:
        """A row's method as the report's tables name it (the headline tables over seeds)."""
        opts, robot = row["robot_options"], row["robot"]
        base = METHOD_NAMES.get(robot, robot)
        if robot == "gap" and opts.get("preset") == "harness":
            return "GAP (preset=harness)"
        if robot in _chain.METHODS and robot != "gap" and opts:
            step, _left = _chain.last_run_step(robot, self.opts.chain_full)
            if all(opts.get(k) == v for k, v in step.options.items()):
                label = _chain.table_harness_label(robot, base, self.opts.chain_full)
                guarded = robot == "streak" and all(opts.get(k) == v for k, v in STREAK_SAFEGUARDS.items())
                return label + (" (safeguards)" if guarded else "")
        if robot == "streak" and opts.get("guard_children"):
            return "STREAK (safeguards)"
        return base + (f" ({', '.join(f'{k}={v}' for k, v in sorted(opts.items()))})" if opts else "")

    def _robot_ok(self, m: str) -> bool:
        if m not in ROBOTS:
            self.skipped.append(f"{METHOD_NAMES.get(m, m)}: robot `{m}` is not installed")
            return False
        if robot_spec(m).needs_llm and not self.have_llm:  # type: ignore[union-attr]
            self.skipped.append(f"{METHOD_NAMES.get(m, m)}: needs an LLM endpoint or a filled cache (--llm-*)")
            return False
        return True

    def _user_ok(self, u: str) -> bool:
        if u not in USERS:
            self.skipped.append(f"user `{u}` is not installed")
            return False
        if user_spec(u).needs_llm and not self.have_llm:  # type: ignore[union-attr]
            self.skipped.append("LLM user: needs an LLM endpoint or a filled cache (--llm-*); the rule-based "
                                "`adaptive` user stands in for it")
            return False
        return True

    def cells(self, root: str) -> dict[str, list[dict]]:
        return {name: cfg.cells(root) for name, cfg in self.sweeps.items()}

    @staticmethod
    def pool(by_exp: dict[str, list[dict]]) -> dict[str, dict]:
        """Every distinct cell of ``cells()`` by id: a cell two experiments share runs once."""
        pool: dict[str, dict] = {}
        for cells in by_exp.values():
            for c in cells:
                pool.setdefault(c["id"], c)
        return pool


def _gap_has_preset(name: str) -> bool:
    try:
        from ...robots.gap.config import PRESETS
    except ImportError:
        return False
    return name in PRESETS



OFFLINE_METHODS = tuple(m for m in TABLE2_METHODS if robot_spec(m).offline)  # type: ignore[union-attr]


DEFAULT_SEEDS = 3  # the headline tables' learned robots: at least 3 seeds (issue 36)


def reproduce_seeds(opts: ReproduceOptions) -> int:
    """Seeds of the headline tables' learned robots: ``--seeds N``, else 3 (1 for --quick and --paper-core)."""
    if opts.seeds is not None:
        if isinstance(opts.seeds, bool) or not isinstance(opts.seeds, int) or opts.seeds < 1:
            raise UsageError(f"--seeds {opts.seeds!r}: must be an integer >= 1")
        return opts.seeds
    return 1 if (opts.quick or opts.paper_core) else DEFAULT_SEEDS


def _default_households(root: Path, quick: bool) -> str | None:
    """A,B,C (quick: A) on HOMER+; every household (quick: the first) of any other data, e.g. the embedded one."""
    from ...data.compact import household_dirs

    have = list(household_dirs(root))
    if all(k in have for k in ("A", "B", "C")):
        return "A" if quick else "A,B,C"
    return have[0] if quick and have else None
