"""Issue 34, point 5: the small things a newcomer tries do what they say."""

from __future__ import annotations

import pytest

from initiative.cli import main
from initiative.experiments.runner import write_results


def _two_runs(tmp_path):
    from test_view import toy_results

    write_results(toy_results("oracle"), tmp_path / "oracle")
    write_results(toy_results("nothing"), tmp_path / "nothing")
    return str(tmp_path / "nothing"), str(tmp_path / "oracle")


def test_compare_writes_its_figure_in_the_first_runs_folder_and_never_replaces_one(tmp_path, monkeypatch, capsys):
    a, b = _two_runs(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["compare", a, b, "--resamples", "0"]) == 0
    assert (tmp_path / "nothing" / "compare.png").is_file() and not (tmp_path / "compare.png").exists()
    first = (tmp_path / "nothing" / "compare.png").read_bytes()
    assert main(["compare", a, b, "--resamples", "0"]) == 0
    out = capsys.readouterr().out
    assert f"figure: {tmp_path / 'nothing' / 'compare-2.png'}" in out
    assert (tmp_path / "nothing" / "compare.png").read_bytes() == first


def test_compare_out_refuses_an_existing_file_without_overwrite(tmp_path, capsys):
    a, b = _two_runs(tmp_path)
    fig = tmp_path / "f.png"
    fig.write_bytes(b"mine")
    assert main(["compare", a, b, "--resamples", "0", "--out", str(fig)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the file exists; pass --overwrite" in err
    assert fig.read_bytes() == b"mine"
    assert main(["compare", a, b, "--resamples", "0", "--out", str(fig), "--overwrite"]) == 0
    assert fig.read_bytes()[:4] == b"\x89PNG"


def test_view_shows_no_spread_for_one_household():
    from test_view import toy_results

    from initiative.report.view import table_html

    one = toy_results()
    assert len(one["households"]) == 1
    html = table_html(one)
    assert "±" not in html and "one household: no std" in html
    two = dict(one, households={"A": one["households"]["Periodic"], "B": one["households"]["Periodic"]})
    assert "mean ± std" in table_html(two)


def _code_reasons() -> set[str]:
    """Every miss reason the code can give: the loop's constants and GAP's planner stages and own names."""
    import inspect

    from initiative.robots.gap import robot as gap_robot
    from initiative.robots.gap.planner import STAGE_NAMES, CHOSEN
    from initiative.sim import misses

    names = {v for k, v in vars(misses).items() if k.isupper() and isinstance(v, str) and v.islower()
             and k not in ("CURRENT", "FUTURE", "ROUTINE", "FIRST_OF_DAY")}  # not reasons
    names |= {v for k, v in STAGE_NAMES.items() if k != CHOSEN}
    import re

    names |= set(re.findall(r'"(\w+)"', inspect.getsource(gap_robot.GapRobot.explain_misses)))
    return names


def test_every_miss_reason_the_code_gives_is_explained_in_help_and_output(tmp_path, capsys):
    from initiative.cli.explain import REASON_MEANINGS

    missing = _code_reasons() - set(REASON_MEANINGS)
    assert not missing, f"add these to REASON_MEANINGS in cli/explain.py: {sorted(missing)}"
    with pytest.raises(SystemExit):
        main(["explain", "--help"])
    help_text = capsys.readouterr().out
    for r in REASON_MEANINGS:
        assert f"  {r}: " in help_text
    from test_view import toy_results

    run = tmp_path / "run"
    write_results(toy_results("nothing"), run)
    assert main(["explain", str(run)]) == 0
    out = capsys.readouterr().out
    given = toy_results("nothing")["households"]["Periodic"]["missed_by_reason"]
    assert given
    for r in given:
        assert f"  {r}: {REASON_MEANINGS[r][:20]}" in out


README = __import__("pathlib").Path(__file__).resolve().parent.parent / "README.md"


def test_the_readmes_python_snippet_prints_a_number_where_it_says_one():
    import re

    from test_view import toy_results

    text = README.read_text(encoding="utf-8")
    block = re.search(r"<!-- test: requires initiative.run -->\n```python\n(.*?)```", text, re.S).group(1)
    prints = re.findall(r"^print\((.*)\)\s*(?:#.*)?$", block, re.M)
    assert prints, "the README's Python snippet prints nothing"
    res = toy_results()  # what initiative.run returns, as a dict
    for expr in prints:
        value = eval(expr, {"res": res})  # noqa: S307 - the README's own expression
        assert isinstance(value, float), f"README prints {expr!r}: a {type(value).__name__}, not a number"


def test_the_readmes_gymnasium_line_works_with_no_data(tmp_path, monkeypatch):
    import re

    import gymnasium as gym

    import initiative  # noqa: F401 - registers the environments

    monkeypatch.delenv("INITIATIVE_DATA", raising=False)
    monkeypatch.setenv("INITIATIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("HOME", str(tmp_path))
    calls = re.findall(r"`(gym\.make\([^`]*\))`", README.read_text(encoding="utf-8"))
    assert calls, "the README names no gym.make line"
    for call in calls:
        env = eval(call, {"gym": gym})  # noqa: S307 - the README's own line
        obs, _ = env.reset(seed=0)
        assert obs and env.action_space is not None
        env.close()


def test_help_names_every_place_data_is_looked_for(capsys):
    from initiative.data.paths import EMBEDDED_DAYS, SEARCH_ORDER

    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "embedded generated household g0000" in text and f"{EMBEDDED_DAYS} days" in text
    positions = [text.find(" ".join(step.split())) for step in SEARCH_ORDER]
    assert -1 not in positions and positions == sorted(positions)
