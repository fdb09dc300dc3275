"""No module imports from a higher layer (the import graph, read with ast; late imports inside functions count).

Layers, low to high (docs/layers.md):

    initiative (package root), errors, atomic, options, yamlio
    data            the model, loader, importer, generator, fetch
    llm             the one LLM client (used by the LLM user in sim and by robots)
    sim             the world, the loop, the users
    metrics         figures from ledgers
    robots          every method; shared models in robots/models.py
    env             the Gymnasium view of the loop
    experiments     runs, sweeps, reproduce, tables; ``report`` (results, ledgers, view, compare) beside it
    cli             the command line and the Python API (``api``); every ``__main__`` module is an entry point

The package root ``initiative/__init__.py`` is the facade: anyone may import it (``__version__``), and what
it re-exports (the API, the Gymnasium registration) is not checked. Within ``robots`` a method does not
import another method's module (GAP's routine prior once came from the markov baseline's module): the
shared parts are ``base``, ``models``, ``predict``, ``graphnet`` and ``registry``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "initiative"
LAYERS = [("", "errors", "atomic", "options", "yamlio", "__version__", "_version"), ("data",), ("llm",), ("sim",), ("metrics",),
          ("robots",), ("env",), ("experiments", "report"), ("cli", "__main__", "api")]
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}
SHARED_ROBOT_PARTS = {"base", "models", "predict", "graphnet", "registry", "__init__"}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(path: Path, root: Path) -> list[tuple[str, int]]:
    """(imported module, line) for every import of the package in one file, relative ones resolved."""
    mod = module_name(path, root)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            if node.module:  # ``from .x import y``: y may be a submodule of x
                names += [f"{target}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        out += [(n, node.lineno) for n in names if n == root.name or n.startswith(root.name + ".")]
    return out


def layer_of(mod: str) -> str:
    parts = mod.split(".")
    if parts[-1] == "__main__":
        return "__main__"
    return parts[1] if len(parts) > 1 else ""


def violations(root: Path = SRC) -> list[str]:
    bad = []
    for path in sorted(root.rglob("*.py")):
        mod = module_name(path, root)
        here = layer_of(mod)
        if here not in RANK:
            bad.append(f"{mod}: module outside every layer (add it to LAYERS in tests/test_layering.py)")
            continue
        if mod == root.name:  # the facade (see the module docstring)
            continue
        for target, line in imports(path, root):
            there = layer_of(target)
            if there not in RANK:  # ``from initiative import x``: x is then the layer
                continue
            if RANK[there] > RANK[here]:
                bad.append(f"{path.relative_to(root.parent)}:{line}: {here or 'initiative'} imports {target} "
                           f"(layer {there})")
            m, t = mod.split("."), target.split(".")
            if len(t) > 2 and not ((root / "robots" / f"{t[2]}.py").exists() or (root / "robots" / t[2]).is_dir()):
                t = t[:2]  # ``from initiative.robots import ROBOTS``: the package itself
            if (here == there == "robots" and len(m) > 2 and len(t) > 2 and m[2] != t[2]
                    and t[2] not in SHARED_ROBOT_PARTS and m[2] not in SHARED_ROBOT_PARTS):
                bad.append(f"{path.relative_to(root.parent)}:{line}: robot {m[2]} imports another method's "
                           f"module {target}")
    return bad


def test_no_import_from_a_higher_layer():
    assert violations() == []


@pytest.mark.parametrize("source,expect", [
    ("from ..experiments.runner import RunSpec\n", "data imports initiative.experiments.runner"),
    ("def f():\n    from initiative.cli import main\n", "data imports initiative.cli"),
    ("import initiative.robots.gap\n", "data imports initiative.robots.gap"),
])
def test_the_check_catches_an_upward_import(tmp_path, source, expect):
    root = tmp_path / "initiative"
    (root / "data").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "data" / "__init__.py").write_text("")
    (root / "data" / "stats.py").write_text(source)
    assert any(expect in v for v in violations(root)), violations(root)


def test_the_check_catches_a_method_importing_another(tmp_path):
    root = tmp_path / "initiative"
    (root / "robots" / "gap").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "robots" / "__init__.py").write_text("")
    (root / "robots" / "simple.py").write_text("")
    (root / "robots" / "gap" / "routine.py").write_text("from ..simple import TimeOfDayChain\n")
    assert any("another method" in v for v in violations(root))
