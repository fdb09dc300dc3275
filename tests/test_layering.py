"""No module imports from a higher layer (the import graph, read with ast; late imports inside functions count).

Layers, low to high (docs/layers.md):

    initiative (package root), errors, atomic, malloc, options, yamlio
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
shared parts are ``base``, ``models``, ``predict``, ``graphnet`` and ``registry``. A method's diagnostic
variants in a file of their own, ``robots/<method>_probes.py``, belong to that method.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "initiative"
LAYERS = [("", "errors", "atomic", "malloc", "options", "yamlio", "__version__", "_version"), ("data",), ("llm",), ("sim",), ("metrics",),
          ("robots",), ("env",), ("experiments", "report"), ("cli", "__main__", "api")]
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}
SHARED_ROBOT_PARTS = {"base", "models", "predict", "graphnet", "registry", "spec", "__init__"}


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
            if (here == there == "robots" and len(m) > 2 and len(t) > 2 and m[2].removesuffix("_probes") != t[2]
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


def import_graph(root: Path = SRC) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (a ``from x import y`` names module y when it is one)."""
    mods = {module_name(p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        out = set()
        for target, _line in imports(path, root):
            parts = target.split(".")
            while parts and ".".join(parts) not in mods:
                parts.pop()
            if parts and ".".join(parts) != mod:
                out.add(".".join(parts))
        graph[mod] = out
    return graph


def reaches(graph: dict[str, set[str]], start: str, goal: str) -> list[str] | None:
    """An import path from ``start`` to ``goal`` (None when there is none)."""
    seen, stack = {start}, [[start]]
    while stack:
        path = stack.pop()
        for nxt in sorted(graph.get(path[-1], ())):
            if nxt == goal:
                return path + [nxt]
            if nxt not in seen:
                seen.add(nxt)
                stack.append(path + [nxt])
    return None


def loop_protocol_circles(root: Path = SRC) -> list[str]:
    """The protocols never reach the loop, which imports them (sim/protocols/__init__.py: the person talks to
    the loop through ``Host``)."""
    graph = import_graph(root)
    loop = f"{root.name}.sim.loop"
    bad = []
    for mod in sorted(graph):
        if mod.startswith(f"{root.name}.sim.protocols"):
            path = reaches(graph, mod, loop)
            if path is not None:
                bad.append(" -> ".join(path))
    return bad


def test_no_import_circle_between_the_loop_and_the_protocols():
    assert loop_protocol_circles() == []
    assert "initiative.sim.protocols" in import_graph()["initiative.sim.loop"]


def test_the_circle_check_catches_a_protocol_importing_the_loop(tmp_path):
    root = tmp_path / "initiative"
    (root / "sim" / "protocols").mkdir(parents=True)
    for f in ("__init__.py", "sim/__init__.py"):
        (root / f).write_text("")
    (root / "sim" / "loop.py").write_text("from .protocols import get_protocol\n")
    (root / "sim" / "protocols" / "__init__.py").write_text("from .paper import X\n")
    (root / "sim" / "protocols" / "paper.py").write_text("def f():\n    from ..loop import DaySim\n")
    assert loop_protocol_circles(root) == ["initiative.sim.protocols -> initiative.sim.protocols.paper -> "
                                           "initiative.sim.loop", "initiative.sim.protocols.paper -> initiative.sim.loop"]
