"""``initiative robots [NAME]``: what each robot and simulated user is, and a robot's options."""

from __future__ import annotations

import argparse
import dataclasses
import json

from ..errors import UsageError
from ..options import suggest


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the robots and user models, or one robot's options",
                       description="Without NAME: every robot (--robot) and simulated user (--user) with one line "
                       "each. With NAME: its options (--robot-opt / --user-opt KEY=VALUE): name, type, default, "
                       "meaning and where the default was chosen.")
    p.add_argument("name", nargs="?", metavar="NAME", help="a robot or user name, e.g. gap or adaptive")
    p.add_argument("--json", action="store_true", help="print JSON (for scripts and the docs)")
    p.add_argument("--check", metavar="ROBOT", help="check a robot (a name or package.module:factory) on a tiny "
                   "household under every protocol: its interface, that every move names a real object and place, "
                   "same seed -> same ledgers, the move cap, a JSON report() and that it reads nothing privileged; "
                   "one line per failed check, exit status 1 on any")
    p.set_defaults(func=main)


def listing() -> str:
    from ..robots.spec import all_specs
    from ..sim.users.spec import USER_SPECS

    lines = ["robots (--robot NAME; `initiative robots NAME` lists its options):"]
    for spec in sorted(all_specs(), key=lambda s: s.name):
        extra = [f"alias {', '.join(spec.aliases)}"] if spec.aliases else []
        if spec.privileged and not spec.privileged_when:
            extra.append("privileged")
        if spec.config is None:
            extra.append("no options")
        lines.append(f"  {spec.name:<14} {spec.description}" + (f" ({', '.join(extra)})" if extra else ""))
    lines.append("users (--user NAME):")
    for u in sorted(USER_SPECS, key=lambda s: s.name):
        lines.append(f"  {u.name:<14} {u.description}" + ("" if u.config else " (no options)"))
    lines.append("your own robot: --robot package.module:factory (a callable taking a RobotContext); "
                 "check it with `initiative robots --check package.module:factory`")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    from ..robots.registry import robot_options, user_options
    from ..robots.spec import BY_NAME, all_specs, robot_spec
    from ..sim.users.spec import USER_SPECS, user_spec

    if args.check:
        return check_main(args.check, args.json)
    if args.name is None:
        if args.json:
            print(json.dumps({"robots": {s.name: s.description for s in sorted(all_specs(), key=lambda s: s.name)},
                              "users": {s.name: s.description for s in sorted(USER_SPECS, key=lambda s: s.name)}},
                             indent=1))
        else:
            print(listing())
        return 0
    spec = robot_spec(args.name) or user_spec(args.name)
    if spec is None:
        raise UsageError(f"unknown robot or user {args.name!r}"
                         f"{suggest(args.name, [*BY_NAME, *(s.name for s in USER_SPECS)])} "
                         "(`initiative robots` lists them)")
    kind = "robot" if robot_spec(args.name) is not None else "user"
    options = robot_options(spec.name) if kind == "robot" else user_options(spec.name)
    if args.json:
        print(json.dumps([dataclasses.asdict(o) for o in options], indent=1, default=str))
        return 0
    from ..robots.registry import options_table

    flag = "--robot-opt" if kind == "robot" else "--user-opt"
    print(f"{kind} {spec.name}: {spec.description}")
    if options:
        print(f"options ({flag} KEY=VALUE, repeatable): name, type, default, meaning [where the default was chosen]")
    print(options_table(options))
    return 0


def check_main(target: str, as_json: bool) -> int:
    """``initiative robots --check NAME|module:factory``: one line per failed check, exit 1 on any failure."""
    from ..experiments.check import check_robot

    report = check_robot(target)
    if as_json:
        print(json.dumps(report.to_dict(), indent=1))
    else:
        print(report.text())
    return 0 if report.ok else 1
