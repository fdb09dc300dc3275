"""``initiative run`` with the adaptive user offline, and with --user llm / --robot plain-llm against the fake server."""

from __future__ import annotations

import json
import re

import pytest

from fake_openai import FakeOpenAI
from initiative.cli import main

KEY = "sk-test-SECRET-cli-0123456789"


def run_cli(capsys, *args):
    rc = main(["run", "--quiet", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_oracle_and_do_nothing_with_the_adaptive_user_run_offline(data_root, tmp_path, capsys):
    # 15 days a household: the adaptive user's decisions are made from the first acting day on
    rc, out, _ = run_cli(capsys, "--robot", "oracle", "--user", "adaptive", "--households", "A,B,C", "--days", "15",
                         "--protocol", "net", "--data", str(data_root), "--out", str(tmp_path / "o"))
    assert rc == 0 and re.search(r"user decisions: A: \d+ queries \(allow \d+, redirect \d+\)", out)
    res = json.loads((tmp_path / "o" / "results.json").read_text())
    assert "llm" not in res  # nothing configured, nothing asked
    for key in "ABC":
        u = res["households"][key]["user"]
        assert u["queries"] > 0 and sum(v for k, v in u["decisions"].items() if ":" not in k
                                        and k != "redirect_without_plan") == u["queries"]
        assert res["households"][key]["user_report"]["kind"] == "adaptive"
    rc, out, _ = run_cli(capsys, "--robot", "nothing", "--user", "adaptive", "--user-opt", "noise=0.2", "--days", "15",
                         "--data", str(data_root), "--out", str(tmp_path / "n"))
    res = json.loads((tmp_path / "n" / "results.json").read_text())
    assert rc == 0 and res["summary"]["net_saved_pct"]["mean"] == 0.0 and "A: 0 queries;" in out
    assert all(h["user"]["queries"] == 0 for h in res["households"].values())


def test_llm_roles_refuse_clearly_without_an_endpoint(data_root, tmp_path, capsys):
    rc, _, err = run_cli(capsys, "--robot", "plain-llm", "--data", str(data_root), "--out", str(tmp_path))
    assert rc == 2 and "plain-llm robot needs an LLM" in err
    rc, _, err = run_cli(capsys, "--user", "llm", "--data", str(data_root), "--out", str(tmp_path))
    assert rc == 2 and "--user llm needs an LLM" in err and "--user adaptive" in err
    rc, _, err = run_cli(capsys, "--user", "llm", "--llm-cache-only", "--data", str(data_root), "--out", str(tmp_path))
    assert rc == 2 and "cache directory" in err


def fake_household_llm(body):
    """Plain LLM: carry the remote to the sofa and the book to a kitchen counter; user: undo the book, allow the rest."""
    text = body["messages"][0]["content"]
    if body["response_format"]["json_schema"]["name"] == "predict_relocations":
        return {"predictions": [{"object": "remote_control", "destination": "sofa"},
                                {"object": "book", "destination": "kitchen_counter"}]}
    return {"decision": "undo" if "moved the book" in text else "allow", "rationale": "fake"}


@pytest.mark.slow
def test_plain_llm_with_the_llm_user_end_to_end_then_from_the_cache(data_root, tmp_path, capsys, monkeypatch):
    cache = tmp_path / "cache"
    common = ["--robot", "plain-llm", "--user", "llm", "--households", "A", "--days", "6", "--warmup-days", "5",
              "--data", str(data_root), "--llm-model", "fake-model", "--llm-cache", str(cache)]
    with FakeOpenAI() as srv:
        srv.chat = fake_household_llm
        monkeypatch.setenv("OPENAI_API_KEY", KEY)
        rc, out, err = run_cli(capsys, *common, "--llm-base-url", srv.base_url, "--out", str(tmp_path / "1"))
        assert rc == 0, err
        first = json.loads((tmp_path / "1" / "results.json").read_text())
        n = len(srv.requests)
        s = first["llm"]
        plain, human = s["by_purpose"]["predict_relocations"], s["by_purpose"]["human_decision_observe_redirect"]
        assert plain["calls"] == 108  # one query per tick of the one acting day (paper protocol: to 14:30)
        assert human["calls"] == first["households"]["A"]["user"]["queries"] > 0
        assert s["calls"] == n and s["cache_hits"] == 0 and s["failures"] == 0
        decisions = first["households"]["A"]["user"]["decisions"]
        assert decisions.get("undo", 0) >= 1 and first["households"]["A"]["counts"]["undo"] >= 1
        assert f"llm: fake-model via {srv.base_url}" in out

        rc, out, _ = run_cli(capsys, *common, "--llm-base-url", srv.base_url, "--out", str(tmp_path / "2"))
        second = json.loads((tmp_path / "2" / "results.json").read_text())
        assert rc == 0 and len(srv.requests) == n  # the identical run asked nothing
        assert second["llm"]["calls"] == 0 and second["llm"]["cache_hits"] == s["queries"]

    monkeypatch.delenv("OPENAI_API_KEY")  # replay with no endpoint at all
    rc, out, err = run_cli(capsys, *common, "--llm-cache-only", "--out", str(tmp_path / "3"))
    assert rc == 0, err
    third = json.loads((tmp_path / "3" / "results.json").read_text())
    for res in (second, third):
        assert res["households"]["A"]["counts"] == first["households"]["A"]["counts"]
        assert res["households"]["A"]["user"] == first["households"]["A"]["user"]
    assert third["llm"]["endpoint"] is None and third["llm"]["cache_only"] is True

    written = [p.read_text() for p in (tmp_path / "1", tmp_path / "2", tmp_path / "3") for p in p.rglob("*.json")]
    written += [p.read_text() for p in cache.rglob("*.json")]
    assert len(written) > 100 and not any(KEY in w or "SECRET" in w for w in written)


def test_llm_check_and_cache_summary(tmp_path, capsys, monkeypatch):
    with FakeOpenAI() as srv:
        srv.decision = "redirect"
        rc = main(["llm", "check", "--llm-base-url", srv.base_url, "--llm-model", "fake-model",
                   "--llm-cache", str(tmp_path / "c")])
        out = capsys.readouterr().out
        assert rc == 0 and "valid structured output" in out and '"redirect"' in out
        assert not list((tmp_path / "c").rglob("*.json"))  # a check bypasses the cache
        srv.chat = lambda body: "not json"
        rc = main(["llm", "check", "--llm-base-url", srv.base_url])
        assert rc == 1 and "FAILED" in capsys.readouterr().out  # an unusable endpoint: exit 1 (docs/llm.md)
    assert main(["llm", "check"]) == 2 and "no LLM endpoint" in capsys.readouterr().err
    from initiative.llm import LLMClient, schemas

    with FakeOpenAI() as srv:
        c = LLMClient(model="m1", base_url=srv.base_url, cache_dir=tmp_path / "c")
        for i in range(3):
            c.chat_json([{"role": "user", "content": str(i)}], schemas.HUMAN_DECISION)
        c.embed(["a", "b"])
    assert main(["llm", "cache", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "5 entries" in out and "human_decision_observe_redirect" in out and "embeddings" in out


def test_results_never_record_credentials_of_the_endpoint(data_root, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    with FakeOpenAI() as srv:
        url = srv.base_url.replace("http://", "http://user:SECRETPW@") + "?token=SECRETQ"
        rc, out, err = run_cli(capsys, "--robot", "oracle", "--user", "adaptive", "--households", "A", "--days", "6",
                               "--data", str(data_root), "--llm-base-url", url, "--llm-cache", str(tmp_path / "c"),
                               "--out", str(tmp_path / "r"))
    text = (tmp_path / "r" / "results.json").read_text()
    assert rc == 0, err
    assert "SECRET" not in text and srv.base_url in text
    res = json.loads(text)
    assert res["llm"]["queries"] == 0 and "llm:" not in out  # a client that was never asked is not reported
