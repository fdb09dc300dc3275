"""Simulated users, by name (``spec.USER_SPECS``) or ``module:factory``. Add one by writing a class with ``react``
and one line in ``spec.py``."""

from __future__ import annotations

from typing import Any, Callable

from ...errors import UsageError
from .base import ALLOW, DECISIONS, REDIRECT, UNDO, PlannedMove, Reaction, ReactionContext, ScriptedUser, User

from .spec import USER_SPECS, UserSpec, user_spec

# A view of USER_SPECS: name -> "module:factory"; factories take keyword options and return a User.
USERS: dict[str, str] = {s.name: s.factory for s in USER_SPECS}


def user_names() -> list[str]:
    return sorted(USERS)


def make_user(name: str, **options: Any) -> User:
    """The user ``name`` (a registered name or ``module:factory``) built with ``options``."""
    from ...options import load_attr

    if name not in USERS and ":" not in name:
        from ...options import suggest

        raise UsageError(f"unknown user {name!r}{suggest(name, USERS)} (choose from {', '.join(user_names())}; "
                         "or give module:factory)")
    path = USERS.get(name, name)
    try:
        factory: Callable[..., User] = load_attr(path)
    except (ImportError, AttributeError, ValueError) as exc:
        raise UsageError(f"cannot load user {name!r} from {path!r}: {exc}") from None
    if not callable(factory):
        raise UsageError(f"--user {name}: {path!r} is not a user factory (a callable taking keyword options)")
    return factory(**options)


__all__ = [
    "ALLOW",
    "DECISIONS",
    "REDIRECT",
    "UNDO",
    "PlannedMove",
    "Reaction",
    "ReactionContext",
    "ScriptedUser",
    "User",
    "USERS",
    "USER_SPECS",
    "UserSpec",
    "make_user",
    "user_names",
    "user_spec",
]
