"""One ``RobotSpec`` per robot: everything the package says about a robot by name, in one table.

Adding a robot by name is its module plus one line in ``ROBOT_SPECS``; ``initiative robots``, the docs'
options reference, ``reproduce`` and the adaptation experiments read this table (no parallel dict).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from ..options import Spec

# what RobotSpec.privileged names: the recorded days (plan and labels), the activity labels alone, or the
# generated household's person model (its folder)
PRIVILEGED_KINDS = ("", "plan", "labels", "model")


@dataclass(frozen=True)
class RobotSpec(Spec):
    aliases: tuple[str, ...] = ()
    privileged: str = ""  # one of PRIVILEGED_KINDS: what the runner hands it beyond what the loop shows
    privileged_when: Mapping[str, Any] = field(default_factory=dict)  # only with these options (empty: always)
    learned: bool = False  # learns from the days it sees (else deterministic rules or privileged knowledge)
    seeded: bool | None = None  # its figures depend on its seed (None: as ``learned``; False: learns by counting)
    variants: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)  # named option sets, e.g. guarded
    paper_row: int | None = None  # its row in the paper's Table II (reproduce's order); None: not in it
    offline: bool = False  # in the reproduce's offline (sliding-window F1) table
    cost: int = 9  # reproduce schedules its cells heaviest first: a lower number starts earlier

    def __post_init__(self) -> None:
        if self.privileged not in PRIVILEGED_KINDS:
            raise ValueError(f"robot {self.name}: privileged {self.privileged!r} not in {PRIVILEGED_KINDS}")

    def is_privileged(self, options: Mapping[str, Any] | None = None) -> bool:
        """Whether it reads something the loop does not show, with these options."""
        if not self.privileged:
            return False
        options = self.resolved_options(options)
        return all(options.get(k) == v for k, v in self.privileged_when.items())

    @property
    def seed_dependent(self) -> bool:
        """Whether another seed can give other figures (reproduce runs such robots on several seeds)."""
        return self.learned if self.seeded is None else self.seeded

    def resolved_options(self, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """``options`` with the values of the preset they name (``preset=NAME``) merged under them; an unknown
        preset is left for the robot itself to report, with its own message."""
        options = dict(options or {})
        preset = options.get("preset")
        values = self.presets().get(preset) if preset is not None else None
        return {**values, **options} if isinstance(values, Mapping) else options

    def all_variants(self) -> dict[str, dict[str, Any]]:
        """Named variants: the declared ones, then ``preset=NAME`` for every preset of its config class."""
        out = {k: dict(v) for k, v in self.variants.items()}
        out.update({f"preset={p}": {"preset": p} for p in self.presets()})
        return out


ROBOT_SPECS: tuple[RobotSpec, ...] = (
    RobotSpec("gap", "initiative.robots.gap:make", "GAP",
              "GAP (the paper's method): grounds past days into goals, anticipates the next goal, plans moves ahead",
              config="initiative.robots.gap.config:GapConfig", doc="gap.md", learned=True, paper_row=4, cost=1,
              privileged="labels", privileged_when={"curator": "label"}),
    RobotSpec("nopa", "initiative.robots.nopa:make", "NOPA",
              "NOPA (Puig et al. 2023): infers the person's current goal online and helps with its next subgoal",
              config="initiative.robots.nopa:NopaConfig", doc="nopa.md", learned=True, paper_row=3,
              privileged="labels", privileged_when={"episodes": "labels"}),
    RobotSpec("nothing", "initiative.robots.nothing:make", "do nothing",
              "never moves anything: the floor every metric is read against", aliases=("do-nothing", "none"),
              paper_row=8),
    RobotSpec("oracle", "initiative.robots.oracle:make", "Oracle",
              "knows the person's plan and does each move one tick early: the reference ceiling",
              privileged="plan", paper_row=7),
    RobotSpec("plain-llm", "initiative.robots.plain_llm:make", "Plain LLM",
              "asks an LLM to predict relocations from the recent days' moves (needs an LLM endpoint or cache)",
              config="initiative.robots.plain_llm:PlainLLMConfig", doc="llm.md", needs_llm=True, paper_row=2,
              cost=3),
    RobotSpec("markov", "initiative.robots.simple:make_markov", "time-of-day Markov",
              "time-of-day Markov chain per object: moves an object where it is likely to go next",
              config="initiative.robots.simple:MarkovConfig", learned=True, seeded=False, paper_row=5, offline=True),
    RobotSpec("fremen", "initiative.robots.simple:make_fremen", "FreMEn",
              "FreMEn: per-object periodic (Fourier) model of where each object is at each time of day",
              config="initiative.robots.simple:FremenConfig", learned=True, seeded=False, paper_row=6, offline=True),
    RobotSpec("slatepro", "initiative.robots.slatepro:make", "SLaTe-PRO",
              "SLaTe-PRO: a learned graph model of the home that forecasts object relocations",
              config="initiative.robots.slatepro:SlateProConfig", learned=True, paper_row=0, offline=True, cost=0,
              privileged="labels", privileged_when={"activity_input": True}),
    RobotSpec("streak", "initiative.robots.streak:make", "STREAK",
              "STREAK: a continually learned (EWC + rehearsal) graph model of the next arrangement",
              config="initiative.robots.streak:StreakConfig", learned=True, paper_row=1, offline=True, cost=2,
              # the paper's footnote safeguards, worn against a reacting person (at most 2 moves per tick, never
              # onto a node's own child); against the scripted user it runs as published
              variants={"guarded": {"max_moves": 2, "guard_children": True}}),
    RobotSpec("routine-oracle", "initiative.robots.routine_oracle:make", "Routine oracle (privileged)",
              "knows a generated household's person model, not the day's draws: the ceiling for routine "
              "learners (generated households only)",
              config="initiative.robots.routine_oracle:RoutineOracleConfig", privileged="model"),
)


def _check(specs: tuple[RobotSpec, ...]) -> dict[str, RobotSpec]:
    out: dict[str, RobotSpec] = {}
    for s in specs:
        for key in (s.name, *s.aliases):
            if key in out:
                raise ValueError(f"robot name {key!r} given twice in ROBOT_SPECS")
            out[key] = s
    return out


BY_NAME: dict[str, RobotSpec] = _check(ROBOT_SPECS)  # names and aliases


def register(spec: RobotSpec) -> None:
    """Add a robot by name at run time (a plugin's or a test's); the package's own robots are lines of ROBOT_SPECS."""
    BY_NAME.update(_check((*all_specs(), spec)))


def all_specs() -> list[RobotSpec]:
    """Every registered robot's spec, once each, in registration order."""
    return list({id(s): s for s in BY_NAME.values()}.values())


def robot_spec(name: str) -> RobotSpec | None:
    """The spec of a robot name or alias; None for ``module:factory`` and unknown names."""
    return BY_NAME.get(name)


def paper_table2() -> tuple[str, ...]:
    """The robots of the paper's Table II, in its order."""
    return tuple(s.name for s in sorted((s for s in ROBOT_SPECS if s.paper_row is not None),
                                        key=lambda s: s.paper_row))  # type: ignore[arg-type, return-value]


__all__ = ["BY_NAME", "PRIVILEGED_KINDS", "ROBOT_SPECS", "RobotSpec", "all_specs", "paper_table2", "register", "robot_spec"]
