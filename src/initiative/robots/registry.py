"""What each robot and user is, and its options: one source for ``initiative robots`` and the options reference.

Options are read from the config dataclass of each robot or user: name, type and default from the
field, the meaning from ``field(metadata={"help": ...})`` or else the source comment beside (or just
above) the field, the allowed values from the config's presets and its ``_choice(...)`` checks, and
where the default was chosen from ``metadata={"where": ...}``, the preset the defaults start from, the
"not given in the paper" comments and a ``PROVENANCE`` mapping beside the class (GAP's). Which class
belongs to which robot or user is the spec's (robots/spec.py, sim/users/spec.py).
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import re
import shutil
import sys
import textwrap
import tokenize
import typing
from dataclasses import dataclass
from typing import Any

from ..errors import UsageError
from ..options import Spec, suggest

@dataclass(frozen=True)
class OptionInfo:
    """One ``--robot-opt`` / ``--user-opt`` key."""

    name: str
    type: str  # as annotated, e.g. "float", "int | None", "tuple[float, ...]"
    default: Any  # the effective default (for GAP: the shipped preset's value)
    help: str  # what it means ("" where the source says nothing)
    where_chosen: str  # where the default comes from ("" where the source says nothing)
    choices: tuple[str, ...] = ()  # the allowed values, where the config names them (e.g. preset)


def robot_options(name: str) -> list[OptionInfo]:
    """The options of robot ``name`` (an alias such as ``do-nothing`` works), in source order; ``[]`` for a
    robot without options. An unknown name is a UsageError with the nearest names."""
    from .spec import BY_NAME, robot_spec

    spec = robot_spec(name)
    if spec is None:
        raise UsageError(f"unknown robot {name!r}{suggest(name, list(BY_NAME))} "
                         "(`initiative robots` lists them)")
    return spec_options(spec)


def user_options(name: str) -> list[OptionInfo]:
    """The options of simulated user ``name``; ``[]`` for one without options."""
    from ..sim.users.spec import BY_NAME, user_spec

    spec = user_spec(name)
    if spec is None:
        raise UsageError(f"unknown user {name!r}{suggest(name, list(BY_NAME))} (`initiative robots` lists them)")
    return spec_options(spec)


def spec_options(spec: Spec) -> list[OptionInfo]:
    """The options of a robot's or user's config class, with the effective defaults (a config with
    ``from_options`` starts from its default preset, as a run does)."""
    cls = spec.config_class()
    if cls is None:
        return []
    defaults = cls.from_options({}) if hasattr(cls, "from_options") else cls()
    comments = field_comments(cls)
    hints = typing.get_type_hints(cls)
    presets = spec.presets()
    preset = getattr(defaults, "preset", None) if presets else None
    preset_values = presets.get(preset, {}) if isinstance(preset, str) else {}
    provenance = getattr(sys.modules[cls.__module__], "PROVENANCE", {})
    sections = field_sections(cls)
    choices = _choices(cls)
    if presets:
        choices["preset"] = tuple(presets)
    out = []
    for f in dataclasses.fields(cls):
        help_text = f.metadata.get("help") or comments.get(f.name, "")
        where = f.metadata.get("where") or _where_chosen(spec, f.name, help_text, sections.get(f.name, ""),
                                                         preset, preset_values, provenance, presets)
        out.append(OptionInfo(name=f.name, type=_type_name(hints.get(f.name, f.type)),
                              default=getattr(defaults, f.name), help=help_text, where_chosen=where,
                              choices=tuple(f.metadata.get("choices", ())) or choices.get(f.name, ())))
    return out


def _choices(cls: type) -> dict[str, tuple[str, ...]]:
    """Field -> allowed values, from ``_choice("field", self.field, CONSTANT)`` checks in the class source."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    module = sys.modules[cls.__module__]
    out: dict[str, tuple[str, ...]] = {}
    for field_name, const in re.findall(r"_choice\(\s*\"(\w+)\",\s*self\.\w+,\s*(\w+)\s*\)", source):
        values = getattr(module, const, None)
        if isinstance(values, tuple) and all(isinstance(v, str) for v in values):
            out[field_name] = values
    return out


def field_comments(cls: type) -> dict[str, str]:
    """Field name -> its comment in the class source: the comment at the end of its line, else the comment
    lines just above it (section rulers ``# -- ... --`` excluded). Base classes' fields are included."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        out.update(_comments_in(source, {f.name for f in dataclasses.fields(klass)})[0])
    return out


def field_sections(cls: type) -> dict[str, str]:
    """Field name -> the heading of the source section it sits in (the last full-line comment block above
    it that holds no field's own comment), e.g. ``"routine priors (not in the paper; ...)"``."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    return _comments_in(source, {f.name for f in dataclasses.fields(cls)})[1]


def _comments_in(source: str, names: set[str]) -> tuple[dict[str, str], dict[str, str]]:
    lines = source.splitlines()
    comments: dict[int, str] = {}  # line number (1-based) -> comment text
    code_lines: set[int] = set()
    try:
        for tok in tokenize.generate_tokens(io.StringIO(source).readline):
            if tok.type == tokenize.COMMENT:
                comments[tok.start[0]] = tok.string.lstrip("#").strip()
            elif tok.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
                                  tokenize.ENDMARKER):
                code_lines.add(tok.start[0])
    except (tokenize.TokenError, IndentationError):
        return {}, {}
    out: dict[str, str] = {}
    sections: dict[str, str] = {}
    section = ""
    consumed: set[int] = set()  # full-line comments that continue the field comment above them
    for i, line in enumerate(lines, start=1):
        stripped = line.strip()
        if i in consumed:
            continue
        if i in comments and i not in code_lines and (stripped.startswith("# --") or i + 1 not in comments):
            heading = comments[i].strip("- ").strip()
            if heading and (comments[i].startswith("--") or _is_heading(lines, i, names)):
                section = heading
        name = stripped.split(":", 1)[0].strip() if ":" in stripped else ""
        if name in names:
            sections.setdefault(name, section)
        if name not in names or name in out or line[: len(line) - len(line.lstrip())] == "":
            continue
        above: list[str] = []
        j = i - 1
        while j in comments and j not in code_lines and j not in consumed and not comments[j].startswith("--"):
            above.insert(0, comments[j])
            j -= 1
        if i in comments and i in code_lines:
            out[name] = comments[i].replace("  # ", "; ")
            block = []
            j = i + 1
            while j in comments and j not in code_lines:
                block.append(j)
                j += 1
            if block and _continues(out[name], comments[block[0]]):
                out[name] = " ".join([out[name], *(comments[k] for k in block)])
                consumed.update(block)
            if above:  # a comment above a field that has its own: a sub-section heading
                section = sections[name] = " ".join(above)
        elif above:
            out[name] = " ".join(above)
    return out, sections


# a field comment that ends on one of these words goes on in the comment lines below it
_OPEN_ENDINGS = {"the", "a", "an", "of", "to", "in", "on", "at", "by", "and", "or", "is", "was", "with", "from",
                 "than", "this", "that", "after", "before", "unless", "its", "their"}


def _continues(comment: str, below: str) -> bool:
    """Whether the full-line comment ``below`` a field's own comment continues it (else it heads what follows):
    yes when the field's comment is left open (an unclosed parenthesis, a trailing ``;`` or ``,``, or a last word
    such as "the"); no for a ruler, a line ending in ``:``, a short label or one marked "not in the paper"."""
    text = comment.rstrip()
    words = text.split()
    if text.count("(") > text.count(")") or text.endswith((";", ",")) or (words and words[-1] in _OPEN_ENDINGS):
        return True
    below = below.strip()
    return not (below.startswith("--") or below.endswith(":") or len(below.split()) <= 3
                or "not in the paper" in below)


def _is_heading(lines: list[str], i: int, names: set[str]) -> bool:
    """A full-line comment after a blank line (or a ruler) heads a section, not just the next field."""
    prev = lines[i - 2].strip() if i >= 2 else ""
    return prev == "" or prev.startswith("# --")


def _where_chosen(spec: Spec, field: str, help_text: str, section: str, preset: Any, preset_values: dict,
                  provenance: dict, presets: dict) -> str:
    """Where a default was chosen, claimed only where the source says so (no claim for compute settings)."""
    if field in ("preset", "seed") or section.startswith("bookkeeping"):
        return ""
    if field in preset_values:
        back = "; preset=paper gives the paper's value" if "paper" in presets else ""
        return f"'{preset}' preset: tuned on generated households (docs/{spec.doc}){back}"
    notes = []
    if any("not given in the paper" in t or "not in the paper" in t for t in (help_text, section)):
        notes.append(f"ours: the paper gives no value (docs/{spec.doc})")
    note = provenance.get(field)
    if note is None and not notes:
        note = provenance.get("*", "")
    if note and note not in notes:
        notes.append(note)
    return "; ".join(notes)


def _type_name(hint: Any) -> str:
    if isinstance(hint, type):
        return hint.__name__
    return str(hint).replace("typing.", "")


def options_table(options: list[OptionInfo], width: int | None = None) -> str:
    """Plain-text table for the terminal: name, type, default in aligned columns, then the meaning, the allowed
    values and where the default was chosen, wrapped at word boundaries to ``width`` (default: the terminal's)
    under the meaning column, never cut."""
    if not options:
        return "  (no options)"
    if width is None:
        width = shutil.get_terminal_size((100, 24)).columns
    w_name = max(len(o.name) for o in options)
    w_type = max(len(o.type) for o in options)
    shown = [_shown(o.default) for o in options]
    w_default = min(max(len(d) for d in shown), 16)
    indent = 2 + w_name + 2 + w_type + 2 + w_default + 2
    below = width - indent < 30  # a narrow terminal: the meaning goes under each option, indented
    text_width = width - 6 if below else width - indent
    lines = []
    for o, default in zip(options, shown):
        text = o.help or "-"
        if o.choices:
            text += f" (one of: {' | '.join(o.choices)})"
        if o.where_chosen:
            text += f" [{o.where_chosen}]"
        head = f"  {o.name:<{w_name}}  {o.type:<{w_type}}  {default:<{w_default}}  "
        body = textwrap.wrap(text, max(text_width, 20), break_long_words=False, break_on_hyphens=False) or ["-"]
        pad = " " * (6 if below else indent)
        if below or len(default) > w_default:  # the meaning starts on the line below
            lines.append(head.rstrip())
            head = pad
        lines.append(head + body[0])
        lines += [pad + rest for rest in body[1:]]
    return "\n".join(lines)


def _shown(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value) or "()"
    if isinstance(value, str):
        return repr(value)
    return str(value)


__all__ = ["OptionInfo", "field_comments", "field_sections", "options_table", "robot_options", "spec_options",
           "suggest", "user_options"]
