"""The do-nothing robot: the floor every metric is read against (net saved 0, perturbed 0, recall 0)."""

from __future__ import annotations

from .base import BaseRobot, RobotContext, refuse_options


class DoNothingRobot(BaseRobot):
    name = "nothing"


def make(ctx: RobotContext) -> DoNothingRobot:
    refuse_options(ctx, DoNothingRobot.name)
    return DoNothingRobot(ctx)
