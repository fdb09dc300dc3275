"""One spec per robot and user (robots/spec.py, sim/users/spec.py), and what `initiative robots NAME` prints
from them: wrapped (never cut), aligned, allowed values listed, provenance claimed only where true."""

from __future__ import annotations

import dataclasses

import pytest

from initiative.cli import main
from initiative.robots import ROBOTS, canonical, needs_model, needs_privileged, robot_factory, robot_names
from initiative.robots.registry import _shown, options_table, robot_options, user_options
from initiative.robots.spec import BY_NAME, ROBOT_SPECS, RobotSpec, register, robot_spec
from initiative.sim.users import USERS, make_user
from initiative.sim.users.spec import USER_SPECS


def test_every_name_and_alias_has_one_spec():
    assert set(ROBOTS) == {s.name for s in ROBOT_SPECS} and set(USERS) == {s.name for s in USER_SPECS}
    assert canonical("do-nothing") == canonical("none") == "nothing"
    for s in ROBOT_SPECS:
        assert s.title and s.description and s.factory.count(":") == 1
        if s.config:
            assert dataclasses.is_dataclass(s.config_class())


def test_the_privileged_rules_are_the_specs():
    assert needs_privileged("oracle") and not needs_privileged("nothing") and not needs_privileged("gap")
    assert needs_privileged("gap", {"curator": "label"}) and needs_privileged("nopa", {"episodes": "labels"})
    assert needs_model("routine-oracle") and not needs_model("oracle") and not needs_privileged("routine-oracle")
    with pytest.raises(ValueError, match="privileged"):
        RobotSpec("x", "m:f", "X", "x", privileged="everything")


def test_reproduce_and_adaptation_read_the_specs():
    from initiative.experiments import adaptation, reproduce

    assert reproduce.TABLE2_METHODS == ("slatepro", "streak", "plain-llm", "nopa", "gap", "markov", "fremen",
                                        "oracle", "nothing")  # the paper's Table II order
    assert reproduce.OFFLINE_METHODS == ("slatepro", "streak", "markov", "fremen")
    assert reproduce.STREAK_SAFEGUARDS == dict(robot_spec("streak").variants["guarded"])
    assert reproduce.METHOD_NAMES["slatepro"] == "SLaTe-PRO"
    assert [r for r in robot_names() if adaptation._learned(r)] == ["fremen", "gap", "markov", "nopa", "slatepro",
                                                                      "streak"]


def test_presets_are_read_from_beside_the_config_class():
    from initiative.robots.gap.config import PRESETS

    gap = robot_spec("gap")
    assert set(gap.presets()) == set(PRESETS) and "preset=harness" in gap.all_variants()
    assert "guarded" in robot_spec("streak").all_variants()
    assert robot_spec("oracle").presets() == {}


def test_a_robot_added_by_one_spec_line_is_everywhere(monkeypatch, capsys):
    monkeypatch.setattr("initiative.robots.spec.BY_NAME", dict(BY_NAME))
    register(RobotSpec("toy-early", "broken_robots:make", "Toy early", "moves what it saw moved, a tick early",
                       aliases=("early",)))
    assert "toy-early" in robot_names() and canonical("early") == "toy-early"
    assert robot_factory("early").__name__ == "make" and robot_options("toy-early") == []
    assert main(["robots"]) == 0 and "toy-early" in capsys.readouterr().out
    assert main(["robots", "toy-early"]) == 0 and "a tick early" in capsys.readouterr().out


def test_make_user_takes_module_factory():
    from initiative.errors import UsageError

    user = make_user("initiative.sim.users.adaptive:make", noise=0.0)
    assert type(user).__name__ == type(make_user("adaptive")).__name__
    with pytest.raises(UsageError, match="cannot load user"):
        make_user("initiative.sim.users.adaptive:nope")


# -- `initiative robots NAME` ---------------------------------------------------------------------------------


def _rows(text: str) -> dict[str, list[str]]:
    """Option name -> its lines (the first and its continuations)."""
    out: dict[str, list[str]] = {}
    last = None
    for line in text.splitlines():
        if line.startswith("  ") and not line.startswith("   "):
            last = line.split()[0]
            out[last] = [line]
        elif last is not None:
            out[last].append(line)
    return out


@pytest.mark.parametrize("width", [80, 120])
def test_descriptions_are_wrapped_never_cut(width):
    options = robot_options("gap")
    text = options_table(options, width=width)
    rows = _rows(text)
    assert set(rows) == {o.name for o in options}
    for o in options:
        lines = rows[o.name]
        body = " ".join(line[len(line) - len(line.lstrip()):] if i else line for i, line in enumerate(lines))
        assert " ".join(o.help.split()) in " ".join(body.split()), o.name  # every word, in order
        assert all(len(line) <= width or " " not in line.strip() for line in lines), lines
    # a comment that goes on below its field is read whole, not cut where the first line ends
    train_on = next(o for o in options if o.name == "train_on").help
    assert train_on.endswith("says how we judge it)") and "helpful: keep only" in train_on
    assert next(o for o in options if o.name == "retrain_stride").help.endswith("(docs/long-run.md; not in the paper)")


def test_columns_are_aligned():
    options = robot_options("gap")
    rows = _rows(options_table(options, width=100))
    type_at = {rows[o.name][0].index(f" {o.type} ", len(o.name) + 2) + 1 for o in options}
    assert len(type_at) == 1, type_at  # the type column starts at one offset
    w_type = max(len(o.type) for o in options)
    col = min(type_at) + w_type
    default_at = {rows[o.name][0][col:col + 2] for o in options}
    assert default_at == {"  "}  # two spaces after the widest type, then the default, on every row
    assert all(rows[o.name][0][col + 2:].startswith(_shown(o.default)) for o in options)
    cont = {len(line) - len(line.lstrip()) for lines in rows.values() for line in lines[1:]}
    assert len(cont) == 1  # every continuation under the meaning column


def test_allowed_values_are_listed(capsys):
    from initiative.robots.gap.config import CURATORS, PRESETS

    assert main(["robots", "gap"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"(one of: {' | '.join(PRESETS)})" in out and f"(one of: {' | '.join(CURATORS)})" in out
    by = {o.name: o for o in robot_options("gap")}
    assert by["preset"].choices == tuple(PRESETS) and by["c_thresh"].choices == ()


def test_provenance_only_where_true():
    by = {o.name: o for o in robot_options("gap")}
    assert by["torch_threads"].where_chosen == ""  # a compute setting, not the paper's
    assert by["seed"].where_chosen == "" and by["preset"].where_chosen == ""
    assert "the paper" in by["c_thresh"].where_chosen and "preset" in by["routine"].where_chosen
    assert "paper gives no value" in by["beam_width"].where_chosen
    assert "reference harness" in by["lead_gate"].where_chosen
    for name in ("markov", "slatepro", "streak", "nopa", "plain-llm"):  # no blanket claim for the baselines
        assert not any("appendix hyperparameters" in o.where_chosen for o in robot_options(name)), name
    for name in ("adaptive", "llm"):
        assert not any("appendix hyperparameters" in o.where_chosen for o in user_options(name))
