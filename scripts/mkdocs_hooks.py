"""mkdocs hooks: the reference pages are generated from the code at build time, never written by hand.

A page asks for a generated section with a marker line:

- ``<!-- generated: cli -->``: every command and option, from the argparse parser of ``initiative.cli``;
- ``<!-- generated: robot-options -->``: every robot's (and user's) options, from their config dataclasses;
- ``<!-- generated: sweep-yaml -->``: the keys of a sweep file, from ``SweepConfig``;
- ``<!-- generated: results-schema -->``: the core fields of results.json, from docs/reference/results.schema.json;
- ``<!-- generated: protocols -->``: per protocol (the default first) its tick range, the sd rule of its tables and
  its figures' formulas, from ``sim.loop.day_ticks``, ``metrics.spread_ddof`` and ``metrics.ledger_terms``;
- ``<!-- generated: data-search-order -->``: where data is looked for, from ``data.paths.SEARCH_ORDER``;
- ``<!-- generated: miss-reasons -->``: what each reason of `initiative explain` means, from
  ``cli.explain.REASON_MEANINGS`` (what `explain --help` prints).

Anything missing (the parser-building function renamed, a config class gone) fails the build with a message that
says what to fix, so the reference cannot silently go stale.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import json
import re
import sys
import typing
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"
if str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

MARKER = re.compile(r"^<!-- generated: ([\w-]+) -->$", re.M)
PARSER_FUNCTIONS = ("build_parser", "make_parser", "get_parser", "parser")


class GeneratedDocsError(RuntimeError):
    """The docs cannot be generated from the code as it is: the build must stop."""


def _cell(text: object) -> str:
    """One table cell: one line, pipes escaped, the builder's home folder shown as ~ (help texts name the cache)."""
    return " ".join(str(text).split()).replace("|", "\\|").replace(str(Path.home()), "~")


# ----------------------------------------------------------------------------------------------
# CLI


def cli_parser() -> argparse.ArgumentParser:
    try:
        cli = importlib.import_module("initiative.cli")
    except Exception as exc:  # noqa: BLE001 - any import failure must stop the build, with its reason
        raise GeneratedDocsError(f"docs: cannot import initiative.cli ({exc})") from exc
    for name in PARSER_FUNCTIONS:
        fn = getattr(cli, name, None)
        if callable(fn):
            parser = fn()
            if isinstance(parser, argparse.ArgumentParser):
                return parser
    raise GeneratedDocsError("docs: initiative.cli has no parser-building function (looked for "
                             f"{', '.join(PARSER_FUNCTIONS)}); update PARSER_FUNCTIONS in scripts/mkdocs_hooks.py")


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            seen = set()
            for name, sub in action.choices.items():
                if id(sub) in seen:  # an alias
                    continue
                seen.add(id(sub))
                out.append((name, helps.get(name) or "", sub))
    return out


def _default(action: argparse.Action) -> str:
    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._CountAction)):
        return ""
    d = action.default
    if d is None or d is argparse.SUPPRESS or d == []:
        return ""
    return f"`{d}`"


def _help(action: argparse.Action, parser: argparse.ArgumentParser) -> str:
    text = action.help or ""
    if text is argparse.SUPPRESS:
        return ""
    try:
        text = text % {**vars(action), "prog": parser.prog,
                       "default": action.default, "choices": ", ".join(map(str, action.choices or []))}
    except (KeyError, TypeError, ValueError):
        pass
    return _cell(text)


def _render_parser(parser: argparse.ArgumentParser, path: list[str], help_line: str, out: list[str]) -> None:
    level = min(len(path) + 1, 4)
    out += [f"{'#' * level} `{' '.join(path)}`", ""]
    if help_line:
        out += [_cell(help_line) + ".", ""]
    if parser.description and parser.description != help_line:
        out += [" ".join(parser.description.split()), ""]
    usage = " ".join(parser.format_usage().split())
    out += ["```text", usage, "```", ""]
    rows = []
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)) or a.help is argparse.SUPPRESS:
            continue
        if a.option_strings:
            name = ", ".join(f"`{s}`" for s in a.option_strings)
            if a.nargs != 0 and a.metavar:
                name += f" `{a.metavar}`"
            elif a.nargs != 0 and a.choices:
                name += " `{" + ",".join(map(str, a.choices)) + "}`"
        else:
            name = f"`{a.metavar or a.dest}`"
        rows.append(f"| {name} | {_default(a)} | {_help(a, parser)} |")
    if rows:
        out += ["| option | default | meaning |", "|---|---|---|", *rows, ""]
    for name, sub_help, sub in _subcommands(parser):
        _render_parser(sub, path + [name], sub_help, out)


def cli_reference() -> str:
    parser = cli_parser()
    out: list[str] = []
    subs = _subcommands(parser)
    if not subs:
        raise GeneratedDocsError("docs: the initiative parser has no subcommands")
    out += ["| command | what it does |", "|---|---|"]
    out += [f"| [`initiative {n}`](#initiative-{n.replace(' ', '-')}) | {_cell(h)} |" for n, h, _ in subs]
    out.append("")
    for name, sub_help, sub in subs:
        _render_parser(sub, ["initiative", name], sub_help, out)
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# robot and user options


FIELD_LINE = re.compile(r"^\s+(\w+)\s*:\s*[^=#]+?=\s*.+?(?:\s+#\s*(.*))?$")


def _field_notes(cls: type) -> tuple[dict[str, str], dict[str, str]]:
    """Each field's trailing ``# comment`` (with its continuation lines) and the section comment it sits under,
    from the class and its dataclass bases."""
    comments: dict[str, str] = {}
    sections: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            src = inspect.getsource(klass)
        except (OSError, TypeError):
            continue
        section, last = "", None
        for line in src.splitlines():
            m = FIELD_LINE.match(line)
            if m:
                last = m.group(1)
                sections[last] = section
                if m.group(2):
                    comments[last] = m.group(2).strip()
                continue
            text = line.strip()
            if not text.startswith("#"):
                if not text:
                    last = None
                continue
            body = text.lstrip("#").strip()
            if text.startswith("# --") or "not in the paper" in body or len(body.split()) <= 3 or last is None:
                section, last = body.strip("- "), None
            elif last in comments:
                comments[last] += " " + body
    return comments, sections


def _field_comments(cls: type) -> dict[str, str]:
    return _field_notes(cls)[0]


def _type_name(hint: object) -> str:
    text = getattr(hint, "__name__", None) if not typing.get_args(hint) else None
    return text or str(hint).replace("typing.", "")


def _value(v: object) -> str:
    if isinstance(v, tuple):
        v = list(v)
    if v == "":
        return '`""`'
    return f"`{json.dumps(v) if isinstance(v, (list, bool)) or v is None else v}`"


def _field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def _spec_options() -> list[tuple[str, object, list[dict]]]:
    """(title, spec, rows) for every robot and user spec with options, from the specs behind `initiative robots
    NAME` (``initiative.robots.spec``, ``initiative.sim.users.spec``) and the registry that reads their classes."""
    try:
        reg = importlib.import_module("initiative.robots.registry")
        robots = importlib.import_module("initiative.robots.spec").ROBOT_SPECS
        users = importlib.import_module("initiative.sim.users.spec").USER_SPECS
    except (ImportError, AttributeError) as exc:
        raise GeneratedDocsError(f"docs: cannot read the robot and user specs ({exc})") from exc
    out = []
    for kind, specs in (("--robot", robots), ("--user", users)):
        for spec in specs:
            if spec.config is None:
                continue
            rows = [{"name": o.name, "type": o.type, "default": o.default, "help": o.help, "where": o.where_chosen,
                     "choices": o.choices} for o in reg.spec_options(spec)]
            out.append((f"{kind} {spec.name}", spec, rows))
    return out


def _meaning(r: dict) -> str:
    text = r["help"]
    if r.get("choices"):
        text += f" (one of: {', '.join(f'`{c}`' for c in r['choices'])})"
    return _cell(text)


def robot_options_reference() -> str:
    """Every robot's and user's options, from their specs (what `initiative robots NAME` prints): the meaning, the
    allowed values and where each default was chosen (GAP's: docs/gap.md "Provenance", via its PROVENANCE)."""
    entries = _spec_options()
    if not entries:
        raise GeneratedDocsError("docs: no robot options found")
    out = ["*Generated from the robot and user specs (`initiative.robots.spec`, `initiative.sim.users.spec`), as "
           "`initiative robots NAME` prints them.*", ""]
    for title, spec, rows in entries:
        page = f"../{spec.doc}"
        out += [f"## `{title}`", "", f"`{spec.config.replace(':', '.')}`; background: [{spec.doc[:-3]}]({page}).", ""]
        if not rows:
            out += ["No options.", ""]
            continue
        presets = spec.presets()
        if "paper" in presets and "preset" in {r["name"] for r in rows}:
            cls = spec.config_class()
            paper = {f.name: _field_default(f) for f in dataclasses.fields(cls)}
            paper.update(presets["paper"])
            default = next(r["default"] for r in rows if r["name"] == "preset")
            out += [f"`{title}` runs the *{default}* preset; `--robot-opt preset=paper` gives the paper column.", "",
                    f"| option | type | default ({default}) | paper | where the default was chosen | meaning |",
                    "|---|---|---|---|---|---|"]
            for r in rows:
                out.append(f"| `{r['name']}` | {_cell(r['type'])} | {_value(r['default'])} | "
                           f"{_value(paper.get(r['name']))} | {_cell(r['where']) or '—'} | {_meaning(r)} |")
        else:
            out += ["| option | type | default | meaning |", "|---|---|---|---|"]
            for r in rows:
                where = f" [{r['where']}]" if r["where"] else ""
                out.append(f"| `{r['name']}` | {_cell(r['type'])} | {_value(r['default'])} | "
                           f"{_meaning(r)}{_cell(where)} |")
        out.append("")
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# sweep YAML


def sweep_reference() -> str:
    try:
        sweep = importlib.import_module("initiative.experiments.sweep")
        cls = sweep.SweepConfig
    except (ImportError, AttributeError) as exc:
        raise GeneratedDocsError(f"docs: cannot load initiative.experiments.sweep.SweepConfig ({exc})") from exc
    hints = typing.get_type_hints(cls)
    comments = _field_comments(cls)
    doc = inspect.getdoc(sweep) or ""
    for line in doc.splitlines():  # the example's "key: value  # meaning" lines
        m = re.match(r"^\s*(\w+):.*?#\s*(.+)$", line)
        if m:
            comments.setdefault(m.group(1), m.group(2).strip())
    out = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)  # type: ignore[misc]
        out.append(f"| `{f.name}` | {_cell(_type_name(hints.get(f.name)))} | {_value(default)} | "
                   f"{_cell(comments.get(f.name, ''))} |")
    m = re.search(r"::\n\n(.*?)(?:\n\n(?! )|\Z)", doc, re.S)
    if m:
        out += ["", "The module's own example (`initiative.experiments.sweep`):", "", "```yaml",
                inspect.cleandoc(m.group(1)), "```"]
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# results.json schema


def _schema_rows(schema: dict, defs: dict, prefix: str, out: list[str], depth: int = 0) -> None:
    if "$ref" in schema:
        schema = defs[schema["$ref"].rsplit("/", 1)[-1]]
    required = set(schema.get("required", []))
    for key, sub in schema.get("properties", {}).items():
        resolved = defs[sub["$ref"].rsplit("/", 1)[-1]] if "$ref" in sub else sub
        typ = resolved.get("type", "")
        typ = " \\| ".join(typ) if isinstance(typ, list) else typ
        desc = resolved.get("description", "") or sub.get("description", "")
        out.append(f"| `{prefix}{key}` | {typ} | {'yes' if key in required else ''} | {_cell(desc)} |")
        if depth < 2 and typ == "object" and "properties" in resolved:
            _schema_rows(resolved, defs, f"{prefix}{key}.", out, depth + 1)
        extra = resolved.get("additionalProperties")
        if depth < 2 and isinstance(extra, dict) and ("$ref" in extra or "properties" in extra):
            _schema_rows(extra, defs, f"{prefix}{key}.*.", out, depth + 1)


def results_schema_reference() -> str:
    path = ROOT / "docs" / "reference" / "results.schema.json"
    try:
        schema = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise GeneratedDocsError(f"docs: {path}: {exc}") from exc
    defs = schema.get("$defs", {})
    out = []
    for kind in ("run", "offline", "reproduce"):
        if kind not in defs:
            raise GeneratedDocsError(f"docs: {path}: $defs.{kind} missing")
        d = defs[kind]
        out += [f"### {d.get('title', kind)}", "", "| field | type | required | meaning |", "|---|---|---|---|"]
        _schema_rows(d, defs, "", out)
        out.append("")
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# protocols: tick range, sd rule and formulas, evaluated from the code (tests/test_docs_protocols.py checks them)


class _Sym:
    """A sum of counts with integer coefficients: ``metrics.ledger_terms`` run on these gives its formulas."""

    def __init__(self, terms: dict[str, int] | None = None):
        self.terms = {k: v for k, v in (terms or {}).items() if v}

    def _comb(self, other, sign: int) -> "_Sym":
        if isinstance(other, int) and other == 0:  # sum() starts from 0
            return _Sym(self.terms)
        if not isinstance(other, _Sym):
            return NotImplemented
        out = dict(self.terms)
        for k, v in other.terms.items():
            out[k] = out.get(k, 0) + sign * v
        return _Sym(out)

    def __add__(self, other):
        return self._comb(other, 1)

    __radd__ = __add__

    def __sub__(self, other):
        return self._comb(other, -1)

    def __rsub__(self, other):
        return _Sym({k: -v for k, v in self.terms.items()})._comb(other, 1)

    def text(self) -> str:
        """``a + b − c``: positive terms first, in the code's order."""
        pos = [k for k, v in self.terms.items() if v > 0]
        neg = [k for k, v in self.terms.items() if v < 0]
        fmt = lambda k: k if abs(self.terms[k]) == 1 else f"{abs(self.terms[k])}·{k}"  # noqa: E731
        return " + ".join(map(fmt, pos)) + "".join(f" − {fmt(k)}" for k in neg) or "0"


class _SymCounts(dict):
    def __missing__(self, key):
        return _Sym({key: 1})


def _hhmm(t: int) -> str:
    return f"{t // 60:02d}:{t % 60:02d}"


def protocol_facts() -> list[dict]:
    """Per protocol, the default first: its tick range (HOMER+'s day: ``data.model.Household`` defaults), the sd
    of its tables and the terms of its figures."""
    loop = importlib.import_module("initiative.sim.loop")
    metrics = importlib.import_module("initiative.metrics")
    model = importlib.import_module("initiative.data.model")
    day = {f.name: f.default for f in dataclasses.fields(model.Household) if f.name in ("day_start", "day_end", "dt")}
    default = loop.LoopConfig().protocol
    shape = type("Day", (), {**day, "ticks": range(day["day_start"], day["day_end"] + 1, day["dt"])})()
    if list(shape.ticks) != list(model.Household.ticks.fget(shape)):
        raise GeneratedDocsError("docs: data.model.Household.ticks changed; update protocol_facts in "
                                 "scripts/mkdocs_hooks.py")
    out = []
    for protocol in sorted(("paper", "net"), key=lambda p: p != default):
        ticks = loop.day_ticks(shape, protocol)
        terms = metrics.ledger_terms(_SymCounts(), paper=protocol == "paper")
        out.append({"protocol": protocol, "default": protocol == default, "first": ticks[0], "last": ticks[-1],
                    "n_ticks": len(ticks), "dt": ticks.step,
                    "sd": "sample" if metrics.spread_ddof(protocol) == 1 else "population",
                    "ddof": metrics.spread_ddof(protocol), "terms": {k: v.terms for k, v in terms.items()},
                    "text": {k: v.text() for k, v in terms.items()}})
    return out


def protocols_reference() -> str:
    out = ["*Generated from the code (`sim.loop.day_ticks`, `metrics.spread_ddof`, `metrics.ledger_terms`) "
           "when the docs are built.*", ""]
    for f in protocol_facts():
        t = f["text"]
        name = f"`--protocol {f['protocol']}`" + (" (the default)" if f["default"] else "")
        out += [f"**{name}**", "",
                f"- ticks: t = {f['first']} to {f['last']} minutes from midnight ({_hhmm(f['first'])} to "
                f"{_hhmm(f['last'])}) every {f['dt']} minutes: {f['n_ticks']} ticks a day;",
                f"- tables: mean and **{f['sd']}** standard deviation across households (ddof {f['ddof']}; "
                "results.json `summary_std`);",
                "- baseline (the denominator) = " + ("the person's planned moves (count `baseline`)"
                                                     if t["base"] == "baseline" else t["base"]) + ";",
                f"- net saved % = 100 × ({t['saved']}) / baseline;",
                f"- perturbed % = 100 × ({t['hard']}) / baseline;",
                f"- precision = TP / (TP + FP), recall = TP / (TP + FN), F1 = 2·TP / (2·TP + FP + FN), with "
                f"TP = {t['tp']}, FP = {t['fp']}, FN = {t['fn']};",
                "- a ratio whose denominator is 0 is reported as 0; a household's figures pool its evaluated "
                "days (counts summed, then the ratios taken).", ""]
    return "\n".join(out)


def miss_reasons_reference() -> str:
    """The miss reasons of `initiative explain` and what each means, from ``cli.explain.REASON_MEANINGS``."""
    explain = importlib.import_module("initiative.cli.explain")
    rows = [f"| `{name}` | {_cell(meaning)} |" for name, meaning in explain.REASON_MEANINGS.items()]
    return "\n".join(["| reason | meaning |", "|---|---|", *rows])


def data_search_order_reference() -> str:
    paths = importlib.import_module("initiative.data.paths")
    return "\n".join(f"{i}. {step}" for i, step in enumerate(paths.SEARCH_ORDER, 1))


GENERATORS = {
    "protocols": protocols_reference,
    "data-search-order": data_search_order_reference,
    "miss-reasons": miss_reasons_reference,
    "cli": cli_reference,
    "robot-options": robot_options_reference,
    "sweep-yaml": sweep_reference,
    "results-schema": results_schema_reference,
}


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 - the mkdocs hook signature
    def fill(m: re.Match) -> str:
        name = m.group(1)
        if name not in GENERATORS:
            raise GeneratedDocsError(f"docs: {page.file.src_path}: unknown generated section {name!r}")
        return GENERATORS[name]()

    return MARKER.sub(fill, markdown)


# ----------------------------------------------------------------------------------------------
# pages written by other parts of the project: listed in the nav when they exist, so that a page added beside
# these docs is never left out of the site (and the build, which warns on pages outside the nav, stays strict)

OPTIONAL_PAGES = {
    "How-to": [("Look at a run and compare runs", "view.md"), ("Gymnasium environment", "env.md"),
               ("Long deployments", "long-run.md")],
    "Explanation": [("The two protocols in detail", "protocols.md"), ("GAP with the harness's knobs", "gap-harness.md"),
                    ("NOPA", "nopa.md"), ("Package layers", "layers.md")],
    "Reference": [("Command-line conventions", "cli.md"), ("Output folders", "output-folders.md")],
}


def _nav_paths(nav) -> set[str]:
    out: set[str] = set()
    for item in nav or []:
        if isinstance(item, str):
            out.add(item)
        elif isinstance(item, dict):
            for v in item.values():
                out |= _nav_paths(v) if isinstance(v, list) else {v}
    return out


def page_title(path: Path) -> str:
    """A page left out of the nav is listed under its own first heading, never under its file name."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("# "):
            return line[2:].strip().replace("`", "")
    return path.stem.replace("-", " ").replace("_", " ").capitalize()


def on_config(config):
    docs = Path(config["docs_dir"])
    nav = config["nav"]
    listed = _nav_paths(nav)
    sections = {k: v for item in nav if isinstance(item, dict) for k, v in item.items() if isinstance(v, list)}
    for section, pages in OPTIONAL_PAGES.items():
        for title, path in pages:
            if path not in listed and (docs / path).exists() and section in sections:
                sections[section].append({title: path})
                listed.add(path)
    spec = config.get("exclude_docs")  # mkdocs hands a pathspec object, the test the yaml's string
    raw = spec if isinstance(spec, str) else "\n".join(str(getattr(q, "pattern", "") or "")
                                                       for q in getattr(spec, "patterns", []) or [])
    excluded = [x.strip() for x in raw.splitlines() if x.strip() and not x.strip().startswith("#")]
    rest = sorted(str(p.relative_to(docs)) for p in docs.rglob("*.md") if str(p.relative_to(docs)) not in listed
                  and not any(p.relative_to(docs).as_posix().startswith(x) for x in excluded))  # not pages
    if rest:
        nav.append({"More": [{page_title(docs / r): r} for r in rest]})
    return config
