"""Simulation: the world state, the simulated users and the closed loop."""

from .events import ROBOT, USER, DayLog, Event, View
from .loop import LoopConfig, check_invariants, run_day, run_stream
from .world import REJECTION_REASONS, World

__all__ = ["ROBOT", "USER", "DayLog", "Event", "View", "LoopConfig", "check_invariants", "run_day", "run_stream",
           "REJECTION_REASONS", "World"]
