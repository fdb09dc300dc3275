"""Errors the command line turns into one clear line instead of a traceback."""

from __future__ import annotations


class InitiativeError(Exception):
    """Base class: an error whose message is meant for the user."""


class UsageError(InitiativeError, ValueError):
    """A bad option or name (unknown robot, unknown user, malformed --robot-opt, ...): exit status 2.

    Every other :class:`InitiativeError` (bad data, an unusable LLM endpoint) exits with 1.
    """


class InvariantError(InitiativeError, AssertionError):
    """A broken accounting invariant: a bug in the simulation, never bad input."""
