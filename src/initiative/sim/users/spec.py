"""One ``UserSpec`` per simulated user: what the package says about a user by name, in one table.

Adding a user by name is its module plus one line in ``USER_SPECS``; ``make_user`` also takes
``module:factory`` (a callable taking keyword options and returning a User), as ``--robot`` does.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...options import Spec


@dataclass(frozen=True)
class UserSpec(Spec):
    protocols: tuple[str, ...] = ()  # the protocols it can run under; empty: every one
    reacts: bool = True  # reacts to robot moves (the scripted user does not)


USER_SPECS: tuple[UserSpec, ...] = (
    UserSpec("scripted", "initiative.sim.users.base:make_scripted", "scripted",
             "follows the recorded plan and never reacts to the robot (the paper's open-loop person)", reacts=False),
    UserSpec("adaptive", "initiative.sim.users.adaptive:make", "adaptive",
             "rule-based person who allows, undoes or redirects each robot move (no LLM)",
             config="initiative.sim.users.adaptive:AdaptiveConfig", doc="llm.md"),
    UserSpec("llm", "initiative.sim.users.llm_user:make", "LLM",
             "an LLM decides allow / undo / redirect with the paper's prompt (needs an LLM endpoint or cache)",
             config="initiative.sim.users.llm_user:LLMUserConfig", doc="llm.md", needs_llm=True),
    UserSpec("llm-paper", "initiative.sim.users.llm_user_paper:make", "LLM (reference harness)",
             "the reference harness's LLM person (--protocol paper only): asked about every robot move and "
             "at script time; no rule-based fallback (needs an LLM endpoint or cache)",
             config="initiative.sim.users.llm_user_paper:PaperLLMUserConfig", doc="llm.md", needs_llm=True,
             protocols=("paper",)),
)
BY_NAME: dict[str, UserSpec] = {s.name: s for s in USER_SPECS}


def user_spec(name: str) -> UserSpec | None:
    """The spec of a user name; None for ``module:factory`` and unknown names."""
    return BY_NAME.get(name)


__all__ = ["BY_NAME", "USER_SPECS", "UserSpec", "user_spec"]
