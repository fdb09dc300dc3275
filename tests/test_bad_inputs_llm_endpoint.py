"""The bad-input corpus, extended to the LLM endpoint: a loopback server that misbehaves on every call.

For each misbehaviour, ``initiative run --robot markov --user llm --households A`` is run against
it and its exit status, its one error line and the ``valid`` flag of its results.json are checked:

- answers that never check (HTML, plain text, an out-of-enum decision, a missing field, a 2 MB
  answer) fall back on every query: the run finishes, writes results.json with ``valid: false``
  and exits 3 (EXIT_INVALID) with one line naming the share and the reason;
- an endpoint that is down (500 forever, a dropped connection, a hang) stops the run after 5
  consecutive failed queries with one line, exit 1, and no results.json;
- 500 on every other call finishes valid, with one retry counted per query.

Back-off is 0 here ($INITIATIVE_LLM_BACKOFF) so that no test waits; the stop rule itself is
tested with small timings on the client.
"""

from __future__ import annotations

import json
import socket
import time

import pytest

from fake_openai import FakeOpenAI
from initiative.cli import main
from initiative.cli.common import EXIT_INVALID
from initiative.llm import LLMClient, LLMError, LLMFatalError, schemas

HTML = {"raw": b"<!DOCTYPE html><html><body><h1>Welcome to nginx!</h1></body></html>", "content_type": "text/html"}
BIG = '{"decision": "allow", "rationale": "' + "x" * (2 * 1024 * 1024) + '"}'

FINISH_INVALID = {  # name: (step on every call, the reason counted)
    "html": (HTML, "bad_response"),
    "plain_text": ({"content": "I would leave the mug where the robot put it."}, "invalid_json"),
    "out_of_enum": ({"content": '{"decision": "maybe", "rationale": "unsure"}'}, "schema"),
    "missing_field": ({"content": '{"decision": "allow"}'}, "schema"),
    "two_megabytes": ({"content": BIG}, "too_long"),
}


def run_against(every, monkeypatch, capsys, tmp_path, *extra, days="7", env=None, robot="markov", user="llm"):
    out = tmp_path / "out"
    with FakeOpenAI() as srv:
        srv.every = every
        monkeypatch.setenv("OPENAI_BASE_URL", srv.base_url)
        monkeypatch.delenv("OPENAI_API_KEY", raising=False)
        monkeypatch.setenv("INITIATIVE_LLM_CACHE", str(tmp_path / "cache"))
        monkeypatch.setenv("INITIATIVE_LLM_BACKOFF", "0")
        for k, v in (env or {}).items():
            monkeypatch.setenv(k, v)
        t0 = time.perf_counter()
        rc = main(["run", "--robot", robot, "--user", user, "--households", "A", "--days", days, "--quiet",
                   "--out", str(out), *extra])
        wall = time.perf_counter() - t0
        n = len(srv.chat_requests())
    cap = capsys.readouterr()
    errors = [line for line in cap.err.splitlines() if line.startswith("initiative: error:")]
    res = json.loads((out / "results.json").read_text()) if (out / "results.json").exists() else None
    return rc, errors, res, cap.out, n, wall


@pytest.fixture(autouse=True)
def _data(data_root, monkeypatch):
    monkeypatch.setenv("INITIATIVE_DATA", str(data_root))


@pytest.mark.parametrize("name", list(FINISH_INVALID))
def test_answers_that_never_check_make_an_invalid_run_that_is_still_written(name, monkeypatch, capsys, tmp_path):
    step, reason = FINISH_INVALID[name]
    days = "7" if name == "html" else "6"  # html: the command; the rest: one acting day is enough
    rc, errors, res, out, n, _ = run_against(lambda n, body: step, monkeypatch, capsys, tmp_path, days=days,
                                             env={"INITIATIVE_LLM_RETRIES": "1"})
    assert rc == EXIT_INVALID and len(errors) == 1, errors
    q = res["households"]["A"]["user"]["queries"]
    assert q > 0 and n == 2 * q  # every query tried twice, every answer refused
    assert f"fell back on {q} of {q} queries (100 %" in errors[0] and f"reasons: {reason} {q}" in errors[0]
    assert "valid: false" in errors[0] and str(tmp_path / "out" / "results.json") in errors[0]
    assert res["valid"] is False and res["invalid_reasons"] == [errors[0].split("invalid run: ")[1].split(
        "; results written")[0]]
    entry = res["llm_fallbacks"]["by_purpose"]["human_decision_observe_redirect"]
    assert entry == {"role": "user", "queries": q, "fallbacks": q, "share": 1.0, "reasons": {reason: q},
                     "accepted": False}
    assert res["llm"]["failure_reasons"] == {reason: q}
    assert res["households"]["A"]["user"]["decisions"]["source:fallback"] == q
    assert "INVALID" in out.splitlines()[0]
    if name == "two_megabytes":  # refused before it reached the cache
        assert not list((tmp_path / "cache").rglob("*.json"))


@pytest.mark.parametrize("name,every,env,word", [
    ("500_forever", lambda n, body: {"status": 500}, {}, "failing"),
    ("dropped_connection", lambda n, body: {"drop": True}, {}, "unreachable"),
    ("hang", lambda n, body: {"sleep": 2.0}, {"INITIATIVE_LLM_TIMEOUT": "0.2", "INITIATIVE_LLM_RETRIES": "0"},
     "not answering"),
])
def test_a_down_endpoint_stops_the_run_after_five_queries(name, every, env, word, monkeypatch, capsys, tmp_path):
    rc, errors, res, _, n, wall = run_against(every, monkeypatch, capsys, tmp_path, env=env)
    attempts = 1 + int(env.get("INITIATIVE_LLM_RETRIES", 4))
    assert rc == 1 and len(errors) == 1, errors
    assert f"{word}: 5 consecutive queries failed on all {attempts} attempts each" in errors[0]
    assert n == 5 * attempts and res is None  # stopped: no results.json
    assert wall < 30


def test_500_on_every_other_call_finishes_valid_with_the_retries_counted(monkeypatch, capsys, tmp_path):
    rc, errors, res, _, n, _ = run_against(lambda n, body: {"status": 500} if n % 2 else {}, monkeypatch, capsys,
                                           tmp_path)
    q = res["households"]["A"]["user"]["queries"]
    assert rc == 0 and errors == [] and res["valid"] is True and res["invalid_reasons"] == []
    s = res["llm"]
    assert q > 0 and (s["queries"], s["calls"], s["retries"], s["failures"]) == (q, 2 * q, q, 0) and n == 2 * q
    assert s["errors"] == {"http_500": q}
    assert res["llm_fallbacks"]["by_purpose"]["human_decision_observe_redirect"]["fallbacks"] == 0


def test_an_explicit_fallback_keeps_the_run_valid_and_says_so(monkeypatch, capsys, tmp_path):
    rc, errors, res, out, _, _ = run_against(lambda n, body: HTML, monkeypatch, capsys, tmp_path, "--user-opt",
                                             "fallback=rule", days="6", env={"INITIATIVE_LLM_RETRIES": "0"})
    q = res["households"]["A"]["user"]["queries"]
    assert rc == 0 and errors == [] and res["valid"] is True
    assert res["llm_fallbacks"]["by_purpose"]["human_decision_observe_redirect"]["accepted"] is True
    assert f"[user fallback asked for: {q} of {q} human_decision_observe_redirect queries answered by the fallback]" \
        in out.splitlines()[0]
    assert res["households"]["A"]["user_report"]["fallback_explicit"] is True


@pytest.mark.parametrize("share,ok", [("0.01", False), ("0.5", True)])
def test_the_threshold_is_a_share_of_the_queries(share, ok, monkeypatch, capsys, tmp_path):
    def every(n, body):  # the first query fails on both attempts, every other one answers
        return {"content": "not json"} if n <= 2 else {}

    rc, errors, res, _, _, _ = run_against(every, monkeypatch, capsys, tmp_path, "--llm-max-fallback", share,
                                           days="6", env={"INITIATIVE_LLM_RETRIES": "1"})
    entry = res["llm_fallbacks"]["by_purpose"]["human_decision_observe_redirect"]
    assert entry["fallbacks"] == 1 and entry["queries"] > 2 and res["llm_fallbacks"]["max_share"] == float(share)
    assert (rc, res["valid"], len(errors)) == ((0, True, 0) if ok else (EXIT_INVALID, False, 1)), errors


def test_the_threshold_from_the_environment_is_checked(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("INITIATIVE_LLM_MAX_FALLBACK", "2")
    rc, errors, res, _, _, _ = run_against(lambda n, body: {}, monkeypatch, capsys, tmp_path, days="6")
    assert rc == 2 and len(errors) == 1 and "$INITIATIVE_LLM_MAX_FALLBACK='2'" in errors[0] and res is None


@pytest.mark.parametrize("opt,rc,valid", [(None, EXIT_INVALID, False), ("fallback=nothing", 0, True),
                                          ("fallback=error", 1, None)])
def test_the_plain_llm_robot_counts_too(opt, rc, valid, monkeypatch, capsys, tmp_path):
    extra = ["--robot-opt", opt] if opt else []
    got, errors, res, _, n, _ = run_against(lambda n, body: HTML, monkeypatch, capsys, tmp_path, *extra, days="6",
                                            env={"INITIATIVE_LLM_RETRIES": "0"}, robot="plain-llm", user="adaptive")
    assert got == rc and len(errors) == (0 if valid else 1), errors
    if valid is None:  # stopped at the first failed tick: no results
        assert res is None and n == 1 and "predict_relocations: no valid answer" in errors[0]
        return
    entry = res["llm_fallbacks"]["by_purpose"]["predict_relocations"]
    q = 108  # one per tick: the paper protocol (the default) stops at 14:30
    assert (entry["role"], entry["fallbacks"], entry["queries"], entry["accepted"]) == ("robot", q, q, bool(opt))
    assert res["valid"] is valid and res["households"]["A"]["robot_report"]["llm_failures"] == q
    if not valid:
        assert f"the LLM robot (predict_relocations) fell back on {q} of {q} queries" in errors[0]
        # 2 failed queries are more than 1 % of the 108 the run makes: no later query is sent (issue 35, item 12)
        assert n == 2 and entry["reasons"] == {"bad_response": 2, "gave_up": q - 2}
    else:  # an asked-for fallback: every query is sent, as before
        assert n == q


def test_a_run_without_an_llm_is_valid(data_root, capsys, tmp_path):
    assert main(["run", "--robot", "markov", "--user", "adaptive", "--households", "A", "--days", "6", "--quiet",
                 "--data", str(data_root), "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["valid"] is True and res["invalid_reasons"] == [] and "llm_fallbacks" not in res


# -- the stop rule on the client, with small timings --------------------------------------------------------
MSGS = [{"role": "user", "content": "Decide."}]


def fast_client(srv, tmp_path, **kw):
    opts = dict(model="m", base_url=srv.base_url, cache_dir=tmp_path / "c", backoff=0.0, max_retries=1, timeout=5.0)
    opts.update(kw)
    return LLMClient(**opts)


def ask(llm, i):
    return llm.chat_json([{"role": "user", "content": f"Decide {i}."}], schemas.HUMAN_DECISION)


def test_five_consecutive_down_queries_stop_and_any_answer_resets_the_count(tmp_path):
    with FakeOpenAI() as srv:
        llm = fast_client(srv, tmp_path)
        srv.every = lambda n, body: {"status": 503}
        for i in range(4):
            with pytest.raises(LLMError) as info:
                ask(llm, i)
            assert info.value.reason == "http_503"
        srv.every = lambda n, body: {"content": "not json"}  # an answer, if a bad one: the endpoint is up
        with pytest.raises(LLMError):
            ask(llm, 4)
        srv.every = lambda n, body: {"status": 502}
        for i in range(4):
            with pytest.raises(LLMError):
                ask(llm, 10 + i)
        with pytest.raises(LLMFatalError, match="failing: 5 consecutive queries failed on all 2 attempts"):
            ask(llm, 20)
        s = llm.stats()
        assert s["failures"] == 10 and s["failure_reasons"] == {"http_502": 5, "http_503": 4, "invalid_json": 1}


def test_a_4xx_answer_is_not_a_down_endpoint(tmp_path):
    with FakeOpenAI() as srv:
        llm = fast_client(srv, tmp_path, max_consecutive_failures=2)
        srv.every = lambda n, body: {"status": 400}
        for i in range(4):  # a prompt the server refuses is that query's problem, not a reason to stop
            with pytest.raises(LLMError):
                ask(llm, i)


def test_a_hanging_endpoint_stops_after_max_failing_seconds(tmp_path):
    with FakeOpenAI() as srv:
        srv.every = lambda n, body: {"sleep": 2.0}
        llm = fast_client(srv, tmp_path, timeout=0.1, max_retries=50, max_failing_seconds=0.5)
        t0 = time.perf_counter()
        with pytest.raises(LLMFatalError, match=r"not answering: every request for \d+ s failed"):
            ask(llm, 0)
        assert time.perf_counter() - t0 < 2.0 and llm.stats()["failure_reasons"] == {"timeout": 1}
        # at least two timeouts' worth: a slow model with a long timeout is not stopped by one
        assert LLMClient(model="m", base_url=srv.base_url, timeout=100.0).max_failing_seconds == 200.0


def test_an_unreachable_port_stops_with_one_line(tmp_path):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    llm = LLMClient(model="m", base_url=f"http://127.0.0.1:{port}/v1", cache_dir=tmp_path, backoff=0.0, max_retries=0)
    for i in range(4):
        with pytest.raises(LLMError):
            ask(llm, i)
    with pytest.raises(LLMFatalError, match="unreachable") as info:
        ask(llm, 4)
    assert "\n" not in str(info.value)


def test_assess_covers_roles_that_do_not_declare_themselves():
    from initiative.llm.validity import assess

    stats = {"by_purpose": {"curate_day": {"queries": 50, "failures": 1, "failure_reasons": {"validate": 1}},
                            "human_decision_observe_redirect": {"queries": 200, "failures": 2}}}
    got = assess(stats, 0.01)
    assert got["valid"] is False and len(got["invalid_reasons"]) == 1  # 2 % of GAP's curated days; 1 % of the user's
    assert got["invalid_reasons"][0].startswith("the LLM robot (curate_day) fell back on 1 of 50 queries (2 %")
    assert got["llm_fallbacks"]["by_purpose"]["curate_day"]["role"] == "robot"
    assert assess(stats, 0.02)["valid"] is True and assess(None, 0.0) == {"valid": True, "invalid_reasons": []}


@pytest.mark.slow
def test_a_sweep_with_invalid_cells_says_so_and_exits_3(monkeypatch, capsys, tmp_path, data_root):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(json.dumps({"name": "llm", "robots": ["markov"], "users": ["llm"], "households": ["A"],
                               "seeds": [0], "days": 6, "loop": {"warmup_days": 5}}))
    with FakeOpenAI() as srv:
        srv.every = lambda n, body: HTML
        monkeypatch.setenv("OPENAI_BASE_URL", srv.base_url)
        monkeypatch.setenv("INITIATIVE_LLM_CACHE", str(tmp_path / "cache"))
        monkeypatch.setenv("INITIATIVE_LLM_RETRIES", "0")
        rc = main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--data", str(data_root), "--quiet"])
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("initiative: error:")]
    assert rc == EXIT_INVALID and len(errors) == 1 and "1 of 1 cells are valid: false" in errors[0]
    (cell,) = (tmp_path / "o" / "cells").glob("*.json")
    rec = json.loads(cell.read_text())
    assert rec["valid"] is False and rec["llm_fallbacks"]["by_purpose"]["human_decision_observe_redirect"]["share"] == 1
