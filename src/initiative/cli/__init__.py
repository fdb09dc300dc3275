"""Command line: ``initiative <command>``. Each command lives in its own module with ``register``."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .. import malloc
from .._version import __version__
from ..atomic import release_output_locks
from ..errors import InitiativeError, UsageError

# Modules that add a subcommand (each has register(subparsers)). Order = order in --help.
COMMANDS = [
    "initiative.cli.run",
    "initiative.cli.reproduce",
    "initiative.cli.sweep",
    "initiative.cli.data",
    "initiative.cli.robots",
    "initiative.cli.llm",
    "initiative.cli.offline",
    "initiative.cli.explain",
    "initiative.cli.compare",
    "initiative.cli.view",
    "initiative.cli.completion",
    "initiative.cli.info",  # `list`, the deprecated name of `robots`
]
# Commands added by modules that may not be present in every checkout (registered when they are).
OPTIONAL_COMMANDS = {"initiative.cli.compare", "initiative.cli.view"}


def _data_epilog() -> str:
    """Where data is found, in order, from :data:`initiative.data.paths.SEARCH_ORDER` (one source for the docs)."""
    from ..data.paths import SEARCH_ORDER

    return "Data is found through " + "; then ".join(SEARCH_ORDER) + "."


def build_parser() -> argparse.ArgumentParser:
    """The whole command line as one argparse parser (every subcommand and option), without side effects:
    nothing is printed, read or written, so docs and shell completion are generated from it."""
    parser = argparse.ArgumentParser(
        prog="initiative",
        description="Build and evaluate proactive household robots in a closed loop with a simulated person "
        "(HOMER+ data, the GAP method and its baselines).",
        epilog=_data_epilog() + " Every command takes the same flags for the same things (docs/cli.md).",
    )
    parser.add_argument("--version", action="version", version=f"initiative {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in COMMANDS:
        try:
            module = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if mod in OPTIONAL_COMMANDS and exc.name == mod:
                continue
            raise
        module.register(sub)
    return parser


def _unrecognized(parser: argparse.ArgumentParser, argv: list[str], extra: list[str]) -> None:
    """argparse's "unrecognized arguments" from the subcommand's parser, with the nearest options of that
    subcommand (``--housholds`` -> ``--households``); exits 2 like argparse."""
    from ..options import suggest

    p = parser
    for tok in argv:  # follow the subcommand tokens down to the parser that got the options
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if subs and tok in subs[0].choices:
            p = subs[0].choices[tok]
    known = [o for a in p._actions for o in a.option_strings if a.help != argparse.SUPPRESS]
    hints = "".join(suggest(x.split("=", 1)[0], known) for x in extra if x.startswith("-"))
    p.error(f"unrecognized arguments: {' '.join(extra)}{hints}")


def _configure_runtime() -> None:
    # One torch thread by default: on a loaded 2-core machine two threads run several times slower.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    malloc.tune()  # large tensors reuse freed heap memory instead of fresh pages (initiative/malloc.py)


def _one_line(exc: BaseException) -> str:
    """The message on one line (a YAML parser's message, for one, spans several)."""
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    _configure_runtime()
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        _unrecognized(parser, sys.argv[1:] if argv is None else list(argv), extra)
    args.argv = sys.argv[1:] if argv is None else list(argv)  # the command line, for reports that record it
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:  # a bad option or name: exit 2, like argparse's own usage errors
        print(f"initiative: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except InitiativeError as exc:  # bad data, an LLM endpoint that cannot be used, ...: exit 1
        print(f"initiative: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # `initiative robots gap | head`: the reader left, not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("initiative: interrupted", file=sys.stderr)
        return 130
    finally:
        release_output_locks()  # the --out lock of run, sweep, reproduce, evaluate-offline


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
