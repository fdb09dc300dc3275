"""GAP, the paper's proactive robot (§6): one module per component.

- :mod:`.config`          every hyperparameter, the paper's values as defaults (``--robot-opt key=value``)
- :mod:`.observations`    what GAP learns from, and how it reads the user's answers to its moves
- :mod:`.curators`        G1/G2 goal vocabulary and segments: ``offline`` (default), ``label``, ``llm``
- :mod:`.embeddings`      goal-name embeddings (MiniLM offline, OpenAI when configured)
- :mod:`.taskgraph`       A1 task graphs and the prequential choice of γ
- :mod:`.particle_filter` A2 online goal inference
- :mod:`.anticipation`    A3 the causal transformer over goal segments
- :mod:`.planner`         P1/P2 candidates, lead times, acceptance
- :mod:`.robot`           the robot that ties them together

See docs/gap.md.
"""

from __future__ import annotations

from .config import GapConfig


def make(ctx):
    """Robot factory for the registry (``--robot gap``); imports torch only when used."""
    from .robot import GapRobot

    return GapRobot(ctx)


__all__ = ["GapConfig", "make"]
