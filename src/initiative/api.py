"""The Python API: ``initiative.run(...)`` and ``initiative.load_results(path)`` (docs/tutorial.md).

Both are re-exported by ``import initiative``; everything heavy (torch, the robots, numpy) is imported
inside the functions, so importing the package stays fast.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Mapping

from .report.results import Results, read_results

__all__ = ["Results", "check_robot", "load_results", "run"]

_CALLABLE_PREFIX = "_robot_factory_"


def run(robot: str | Callable = "gap", user: str = "scripted", households: str | list[str] | None = None,
        data: str | os.PathLike | None = None, days: int | None = None,
        robot_opts: Mapping[str, Any] | None = None, user_opts: Mapping[str, Any] | None = None, *,
        seed: int = 0, loop: Mapping[str, Any] | None = None, llm: Mapping[str, Any] | None = None,
        out: str | os.PathLike | None = None, overwrite: bool = False, progress: bool = False) -> Results:
    """Run a robot against a simulated user in the closed loop, like ``initiative run``; return its Results.

    - ``robot``: a name (``initiative list``), ``"module:factory"``, or a factory itself (a callable taking a
      :class:`~initiative.robots.RobotContext` and returning a robot), e.g. a class defined in a notebook.
    - ``households``: keys such as ``"A,B"`` or ``["A"]``; None: every household of the data.
    - ``data``: the data root; None: ``$INITIATIVE_DATA``, then the user cache, then the embedded generated
      household (no download), as on the command line.
    - ``days``: only the first N days of each household (quick runs; the first 5 are warm-up days).
    - ``loop``: other loop settings by their LoopConfig names (``warmup_days``, ``n_retrain``,
      ``max_moves_per_tick``, ``window``); ``seed`` is the loop's seed.
    - ``llm``: LLM client settings (``model``, ``base_url``, ``cache_dir``, ``cache_only``, ...).
    - ``out``: also write ``results.json`` and the per-move ledgers there (an existing results.json is an
      error unless ``overwrite``).

    The Results hold the per-move ledgers in memory, so ``.view("page.html")`` works without ``out``.
    """
    from .atomic import check_output_dir
    from .errors import UsageError
    from .experiments import runner
    from .sim.loop import LoopConfig

    settings = {"seed": seed, **dict(loop or {})}
    known = set(LoopConfig.__dataclass_fields__)
    bad = sorted(set(settings) - known)
    if bad:
        raise UsageError(f"unknown loop setting {bad[0]!r}; known: {', '.join(sorted(known))}")
    if out is not None:
        check_output_dir(out, option="out")
        if (Path(out) / "results.json").exists() and not overwrite:
            raise UsageError(f"out={str(out)!r} already holds results.json; pass overwrite=True or another folder")
    name, label = _robot_name(robot)
    spec = runner.RunSpec(robot=name, user=user, households=households, robot_options=dict(robot_opts or {}),
                          user_options=dict(user_opts or {}), loop=LoopConfig(**settings), data=data, days=days,
                          llm=dict(llm or {}))
    try:
        res = runner.run(spec, progress=progress)
    finally:
        if name != label:
            globals().pop(name.partition(":")[2], None)
    if name != label:
        res["config"]["robot"] = label
    out_res = Results(res)
    if out is not None:
        out_res.save(out)
    return out_res


def _robot_name(robot: str | Callable) -> tuple[str, str]:
    """The name the runner loads and the one the results record; a callable is reached through this module."""
    if isinstance(robot, str):
        return robot, robot
    if not callable(robot):
        from .errors import UsageError

        raise UsageError(f"robot={robot!r}: give a robot name, 'module:factory', or a factory callable")
    attr = f"{_CALLABLE_PREFIX}{id(robot)}"
    globals()[attr] = robot
    label = f"{getattr(robot, '__module__', '?')}:{getattr(robot, '__qualname__', type(robot).__name__)}"
    return f"{__name__}:{attr}", label


def load_results(path: str | os.PathLike) -> Results:
    """Read a run's results (a run directory, or its results.json); the per-move ledgers beside it are read
    when asked for (``.ledger(...)``, ``.view(...)``). A missing or malformed file is an error naming it."""
    return read_results(path)


def check_robot(robot: str | Callable, **kwargs: Any):
    """Check a robot (a factory, ``module:factory`` or a registered name) on a tiny household under every protocol:
    its interface, that every move names a real object and place, same seed -> same ledgers, the move cap, a
    JSON ``report()`` and that it reads nothing privileged. Returns a report: ``.ok``, ``.failures`` (one line
    each, naming the check), ``.text()``. Options: see :func:`initiative.experiments.check.check_robot`."""
    from .experiments.check import check_robot as check

    return check(robot, **kwargs)
