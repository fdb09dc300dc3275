"""initiative: build and evaluate proactive household robots in a closed loop.

``import initiative`` stays cheap (no numpy, no torch, no gymnasium): the Gymnasium ids
``initiative/HomerPlus-v0`` and ``initiative/Generated-v0`` are registered at once when
gymnasium is already imported, else the moment it is (docs/env.md).
"""

from __future__ import annotations

import sys

from ._version import __version__


GYM_IDS = {"initiative/HomerPlus-v0": "initiative.env:make_homer_plus",
           "initiative/Generated-v0": "initiative.env:make_generated"}


def _register_gym_envs() -> None:
    """Register the ids by entry-point string: the env module (and the loop) load only at gym.make."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - gymnasium is a dependency; a broken install must not break import
        return
    for env_id, entry in GYM_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry)


class _RegisterOnGymImport:
    """A meta-path finder that lets gymnasium load as usual, then registers our ids once it has."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        import importlib.machinery

        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        loader = spec.loader
        finder = self

        class _Loader:
            def create_module(self, s):
                return loader.create_module(s)

            def exec_module(self, module):
                loader.exec_module(module)
                if finder in sys.meta_path:
                    sys.meta_path.remove(finder)
                _register_gym_envs()

            def __getattr__(self, attr):  # resource readers etc.
                return getattr(loader, attr)

        spec.loader = _Loader()
        return spec


if "gymnasium" in sys.modules:
    _register_gym_envs()
elif not any(isinstance(f, _RegisterOnGymImport) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterOnGymImport())


# The Python API (docs/tutorial.md); light: the heavy modules load inside the functions.
from .api import Results, check_robot, load_results, run  # noqa: E402

__all__ = ["GYM_IDS", "Results", "__version__", "check_robot", "load_results", "run"]
