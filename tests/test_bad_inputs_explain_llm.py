"""Bad inputs of ``explain``, ``llm cache`` and the LLM cache of a run: one clear line, never a traceback.

``explain`` reads a real run's results.json with one field broken; ``llm cache`` summarises a cache with
one malformed entry beside a good one; a cache-only replay meets a corrupt entry for its first request.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any, Callable

import pytest

from fake_openai import FakeOpenAI
from initiative.llm import LLMCacheOnlyMiss, LLMClient, schemas
from test_bad_inputs import assert_one_clear_line, cli

KEY = "sk-test-SECRET-bad-inputs-0123"
MSGS = [{"role": "user", "content": "Decide."}]
REPLAY = ["run", "--quiet", "--robot", "markov", "--user", "llm", "--households", "A", "--days", "6",
          "--warmup-days", "5", "--llm-model", "fake-model"]


# ----------------------------------------------------------------------------------------------
# explain


@pytest.fixture(scope="module")
def run_results(tmp_path_factory, data_root) -> bytes:
    out = tmp_path_factory.mktemp("run") / "out"
    from initiative.cli import main

    assert main(["run", "--robot", "markov", "--households", "A", "--data", str(data_root), "--days", "7",
                 "--quiet", "--out", str(out)]) == 0
    return (out / "results.json").read_bytes()


def setter(path: str, value: Any) -> Callable[[dict], None]:
    """Set the field at the dotted ``path`` (e.g. ``households.A.recall``) of a results object."""
    *parents, last = path.split(".")

    def edit(res: dict) -> None:
        obj = res
        for p in parents:
            obj = obj[p]
        obj[last] = value
    return edit


EXPLAIN_CASES = {
    "household_not_object": ("households.A", 5),
    "config_not_object": ("config", [1]),
    "recall_null": ("households.A.recall", None),
    "recall_text": ("households.A.recall", "x"),
    "reasons_list": ("households.A.missed_by_reason", [1]),
    "reason_count_text": ("households.A.missed_by_reason.x", "abc"),
    "reason_count_fraction": ("households.A.missed_by_reason.x", 1.5),
    "first_of_day_list": ("households.A.missed_first_of_day_by_reason", [1]),
    "counts_list": ("households.A.counts", [1]),
    "as_is_text": ("households.A.counts.done_as_is", "x"),  # the paper protocol's (the default) as-is count
}


@pytest.mark.results_schema_exempt  # breaks a real results.json on purpose
@pytest.mark.parametrize("case", EXPLAIN_CASES)
def test_explain_names_the_bad_field(case, run_results, tmp_path, capsys):
    field, value = EXPLAIN_CASES[case]
    res = json.loads(run_results)
    setter(field, value)(res)
    f = tmp_path / "results.json"
    f.write_text(json.dumps(res))
    code, _, err = cli(["explain", str(tmp_path)], capsys)
    assert_one_clear_line(code, err, (str(f), field), 1)


def test_explain_results_not_utf8(run_results, tmp_path, capsys):
    f = tmp_path / "results.json"
    f.write_bytes(run_results.replace(b'"markov"', b'"mark\xff"', 1))
    code, _, err = cli(["explain", str(tmp_path)], capsys)
    assert_one_clear_line(code, err, (str(f), "utf-8"), 1)


def test_explain_says_offline_results_are_not_taken(data_root, tmp_path, capsys):
    out = tmp_path / "offline"
    code, _, err = cli(["evaluate-offline", "--robot", "markov", "--households", "A", "--data", str(data_root),
                        "--days", "7", "--quiet", "--out", str(out)], capsys)
    assert code == 0, err
    code, _, err = cli(["explain", str(out)], capsys)
    assert_one_clear_line(code, err, (str(out / "results.json"), "offline evaluation", "initiative run"), 1)
    assert "older version" not in err


def test_explain_still_prints_a_real_run(run_results, tmp_path, capsys):
    (tmp_path / "results.json").write_bytes(run_results)
    code, out, err = cli(["explain", str(tmp_path)], capsys)
    assert code == 0, err
    assert "not_attempted" in out


# ----------------------------------------------------------------------------------------------
# initiative llm cache DIR

GOOD_ENTRY = {"kind": "chat", "request": {"model": "m", "response_format": {"json_schema": {"name": "n"}}},
              "response": {}, "usage": {"prompt_tokens": 3, "completion_tokens": 2}}

CACHE_CASES = {
    "request_list": ({"request": []}, "request"),
    "response_format_text": ({"request": {"model": "m", "response_format": "json"}}, "request.response_format"),
    "usage_list": ({**GOOD_ENTRY, "usage": [1]}, "usage"),
    "usage_text": ({**GOOD_ENTRY, "usage": {"prompt_tokens": "abc"}}, "usage.prompt_tokens"),
    "no_model": ({**GOOD_ENTRY, "request": {"response_format": {"json_schema": {"name": "n"}}}}, "request.model"),
    "not_utf8": (b'{"request": "\xff"}', "utf-8"),
}


@pytest.mark.parametrize("case", CACHE_CASES)
def test_llm_cache_summary_reports_a_malformed_entry(case, tmp_path, capsys):
    entry, field = CACHE_CASES[case]
    bad = tmp_path / "v1" / "chat" / "ab" / "x.json"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(entry if isinstance(entry, bytes) else json.dumps(entry).encode())
    (bad.parent / "y.json").write_text(json.dumps(GOOD_ENTRY))
    code, out, err = cli(["llm", "cache", str(tmp_path)], capsys)
    assert code == 0 and "Traceback" not in err, err
    assert "1 entries, 1 unreadable or malformed" in out and str(bad) in out and field in out
    assert "3 prompt" in out  # the good entry is still summarised


# ----------------------------------------------------------------------------------------------
# the LLM cache of a client and of a run


def one_entry_cache(tmp_path: Path) -> Path:
    """A cache holding the answer to MSGS; returns the entry's file."""
    with FakeOpenAI() as srv:
        LLMClient(model="m", base_url=srv.base_url, api_key=KEY, cache_dir=tmp_path).chat_json(
            MSGS, schemas.HUMAN_DECISION)
    (path,) = tmp_path.rglob("*.json")
    return path


def edit_entry(fn: Callable[[dict], None]) -> Callable[[bytes], bytes]:
    def mutate(raw: bytes) -> bytes:
        entry = json.loads(raw)
        fn(entry)
        return json.dumps(entry).encode()
    return mutate


ENTRY_CASES = {
    "usage_list": (edit_entry(setter("usage", [1])), "usage"),
    "usage_text": (edit_entry(setter("usage.prompt_tokens", "abc")), "usage.prompt_tokens"),
    "not_utf8": (lambda raw: raw.replace(b'"kind"', b'"k\xffnd"', 1), "UTF-8"),
    "truncated": (lambda raw: raw[:40], "not valid JSON"),
    "fails_schema": (edit_entry(setter("content", '{"decision": "maybe", "rationale": "r"}')), "does not check"),
}


@pytest.mark.parametrize("case", ENTRY_CASES)
def test_cache_only_names_the_corrupt_entry(case, tmp_path):
    mutate, why = ENTRY_CASES[case]
    path = one_entry_cache(tmp_path)
    path.write_bytes(mutate(path.read_bytes()))
    replay = LLMClient(model="m", cache_dir=tmp_path, cache_only=True)
    with pytest.raises(LLMCacheOnlyMiss) as info:
        replay.chat_json(MSGS, schemas.HUMAN_DECISION)
    msg = str(info.value)
    assert str(path) in msg and "corrupt" in msg and why in msg and "not in the LLM cache" not in msg


def test_entry_with_bad_usage_is_asked_again_and_rewritten(tmp_path):
    path = one_entry_cache(tmp_path)
    path.write_bytes(edit_entry(setter("usage", [1]))(path.read_bytes()))
    with FakeOpenAI() as srv:
        llm = LLMClient(model="m", base_url=srv.base_url, api_key=KEY, cache_dir=tmp_path)
        assert llm.chat_json(MSGS, schemas.HUMAN_DECISION)["decision"] == "allow"
        assert len(srv.requests) == 1 and llm.stats()["errors"] == {"cache_usage": 1}
    assert isinstance(json.loads(path.read_text())["usage"], dict)


@pytest.fixture(scope="module")
def run_cache(tmp_path_factory, data_root) -> Path:
    """The LLM cache of a markov run with the LLM user, recorded against the fake endpoint."""
    cache = tmp_path_factory.mktemp("llm") / "cache"
    from initiative.cli import main

    with FakeOpenAI() as srv, pytest.MonkeyPatch.context() as mp:
        mp.setenv("OPENAI_API_KEY", KEY)
        assert main([*REPLAY, "--data", str(data_root), "--llm-base-url", srv.base_url, "--llm-cache", str(cache),
                     "--out", str(cache.parent / "out")]) == 0
        assert srv.requests
    return cache


@pytest.mark.parametrize("case", ["usage_text", "not_utf8", "truncated"])
def test_cache_only_run_names_the_corrupt_entry(case, run_cache, data_root, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    cache = tmp_path / "cache"
    shutil.copytree(run_cache, cache)
    mutate, why = ENTRY_CASES[case]
    for p in cache.rglob("*.json"):
        p.write_bytes(mutate(p.read_bytes()))
    code, _, err = cli([*REPLAY, "--data", str(data_root), "--llm-cache", str(cache), "--llm-cache-only",
                        "--out", str(tmp_path / "out")], capsys)
    assert_one_clear_line(code, err, (str(cache), "corrupt", why), 1)


def test_llm_cache_that_is_a_file(data_root, tmp_path, capsys):
    f = tmp_path / "cache"
    f.write_text("not a directory\n")
    code, _, err = cli([*REPLAY, "--data", str(data_root), "--llm-cache", str(f), "--llm-cache-only",
                        "--out", str(tmp_path / "out")], capsys)
    assert_one_clear_line(code, err, (str(f), "not a directory"), 2)


@pytest.mark.parametrize("var,value", [("INITIATIVE_LLM_TIMEOUT", "abc"), ("INITIATIVE_LLM_TIMEOUT", "0"),
                                       ("INITIATIVE_LLM_MAX_TOKENS", "2.5")])
def test_bad_llm_environment_variable_is_named(var, value, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(var, value)
    code, _, err = cli(["llm", "check", "--llm-base-url", "http://127.0.0.1:9/v1"], capsys)
    assert_one_clear_line(code, err, (var, repr(value)), 2)
