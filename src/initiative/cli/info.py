"""``initiative list``: the robots and user models this installation knows."""

from __future__ import annotations

import argparse

from ..robots import ROBOTS, robot_names
from ..sim.users import USERS, user_names


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("list", help="list the available robots and user models",
                       description="List the robots (--robot) and simulated users (--user) that can be run.")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    print("robots:")
    for n in robot_names():
        print(f"  {n:<14} {ROBOTS[n]}")
    print("users:")
    for n in user_names():
        print(f"  {n:<14} {USERS[n]}")
    return 0
