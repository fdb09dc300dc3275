"""Shared fixtures. Tests find the data the way users do: --data, then $INITIATIVE_DATA.

A relative ``$INITIATIVE_DATA`` (``../shared/data``) is made absolute once, here, before any test runs: tests
change folder (``monkeypatch.chdir``, subprocesses with ``cwd=``) and would otherwise look for the data beside
a temporary folder. Outside CI a test that needs the data skips with the reason, and the summary prints the one
command that runs the skipped tests; `.ci/run` sets INITIATIVE_REQUIRE_DATA=1 so that a missing data set fails
instead of skipping silently.
"""

from __future__ import annotations

import ipaddress
import os
import socket
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

# Paths the tests and their subprocesses read, made absolute against the folder pytest was started in.
PATH_VARIABLES = ("INITIATIVE_DATA", "INITIATIVE_SAMPLE", "INITIATIVE_CACHE")
START_DIR = Path.cwd()
for _var in PATH_VARIABLES:
    if os.environ.get(_var) and not Path(os.environ[_var]).expanduser().is_absolute():
        os.environ[_var] = str((START_DIR / Path(os.environ[_var]).expanduser()).resolve())
DATA_SKIP = "HOMER+ data not configured"


def pytest_addoption(parser):
    parser.addoption("--data", action="store", default=None, help="compact HOMER+ data root (else $INITIATIVE_DATA)")


def _need(msg: str):
    if os.environ.get("INITIATIVE_REQUIRE_DATA"):
        pytest.fail(msg + " (INITIATIVE_REQUIRE_DATA is set, so this is an error, not a skip)")
    pytest.skip(msg)


@pytest.fixture(scope="session")
def data_root(request) -> Path:
    from initiative.data import resolve_data_root

    value = request.config.getoption("--data") or os.environ.get("INITIATIVE_DATA")
    if not value:
        _need(f"{DATA_SKIP}: pass --data DIR or set INITIATIVE_DATA (e.g. ../shared/data)")
    p = Path(value).expanduser()
    return resolve_data_root(p if p.is_absolute() else START_DIR / p).resolve()


@pytest.fixture(scope="session")
def households(data_root):
    from initiative.data import load_households, parse_households

    keys = parse_households(None, data_root)
    return {h.key: h for h in load_households(keys, data_root)}


@pytest.fixture(scope="session")
def sample_dir(data_root) -> Path:
    """The official-layout sample that sits beside the compact data (../shared/data/homer_plus_official_sample)."""
    env = os.environ.get("INITIATIVE_SAMPLE")
    cands = [Path(env)] if env else []
    cands += [data_root.parent / "homer_plus_official_sample", data_root / "homer_plus_official_sample"]
    for c in cands:
        if (c / "HouseholdA" / "processed_seqLM_coarse" / "common_data.json").exists():
            return c
    _need("official-layout sample not found beside the data (set INITIATIVE_SAMPLE)")


def _suggested_data() -> str:
    """The shared data beside the checkout, when it is there, as an absolute path (else a placeholder)."""
    beside = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
    return str(beside) if (beside / "homer_plus").is_dir() else "/ABSOLUTE/PATH/TO/data"


def pytest_terminal_summary(terminalreporter, exitstatus, config):  # noqa: ARG001 - the pytest hook signature
    """One line with the exact command that runs the tests skipped for want of the data."""
    skipped = [r for r in terminalreporter.stats.get("skipped", [])
               if DATA_SKIP in str(getattr(r, "longrepr", "") or "")]
    if skipped:
        import shlex

        args = shlex.join(a for a in config.invocation_params.args if not a.startswith("--data"))
        terminalreporter.write_line(
            f"{len(skipped)} tests skipped for want of the HOMER+ data; run them with: "
            f"INITIATIVE_DATA={_suggested_data()} python -m pytest {args}".rstrip(), yellow=True)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    """A test that changes folder while the data path is relative would find no data (or the wrong data)."""
    before = os.getcwd()
    result = yield
    after = os.getcwd()
    if after != before:
        for var in PATH_VARIABLES:
            value = os.environ.get(var)
            if value and not Path(value).expanduser().is_absolute():
                pytest.fail(f"{item.nodeid} changed folder to {after} while ${var}={value!r} is relative: "
                            f"make it absolute first (tests/conftest.py does at start)", pytrace=False)
    return result


_real_connect = socket.socket.connect


def _guarded_connect(self, address):
    """Tests may talk to loopback only: no test touches the internet."""
    host = address[0] if isinstance(address, tuple) else None
    if host is not None and self.family in (socket.AF_INET, socket.AF_INET6):
        try:
            ok = ipaddress.ip_address(host).is_loopback
        except ValueError:
            ok = host == "localhost"
        if not ok:
            raise OSError(f"test tried to reach {host}: tests must stay offline")
    return _real_connect(self, address)


@pytest.fixture(autouse=True)
def _offline(monkeypatch):
    monkeypatch.setattr(socket.socket, "connect", _guarded_connect)
    for var in ("OPENAI_API_KEY", "OPENAI_BASE_URL"):
        monkeypatch.delenv(var, raising=False)


# ----------------------------------------------------------------------------------------------
# Every results.json a test produces must validate against the published schema
# (docs/reference/results.schema.json). A file without a ``code_version`` field, or one that is not JSON, was
# written by hand by the test (a stand-in, a deliberately broken file) and is not ours to check; a test that
# breaks a real results file on purpose marks itself ``@pytest.mark.results_schema_exempt``.

RESULTS_SCHEMA = Path(__file__).resolve().parent.parent / "docs" / "reference" / "results.schema.json"
_checked: dict[str, float] = {}  # path -> mtime already validated (or exempt)
_schema_failures: list[str] = []


_VALIDATORS: dict = {}


def _results_validator(kind: str | None = None):
    """The whole schema, or (for a precise message) the one kind of results file: run, offline, reproduce."""
    import json

    import jsonschema

    if kind not in _VALIDATORS:
        schema = json.loads(RESULTS_SCHEMA.read_text(encoding="utf-8"))
        if kind is not None:
            schema = {k: v for k, v in schema.items() if k != "anyOf"} | {"$ref": f"#/$defs/{kind}"}
        _VALIDATORS[kind] = jsonschema.Draft202012Validator(schema)
    return _VALIDATORS[kind]


def _results_kind(doc: dict) -> str:
    if "table2" in doc or "sweeps" in doc:
        return "reproduce"
    summary = doc.get("summary")
    if isinstance(summary, dict) and "offline" in summary:
        return "offline"
    return "run"


def results_schema_errors(path: Path) -> list[str]:
    """Why ``path`` does not validate (empty when it does, or when it is not a results file of ours)."""
    import json

    try:
        doc = json.loads(Path(path).read_bytes())
    except (OSError, ValueError):
        return []
    if not isinstance(doc, dict) or "code_version" not in doc:
        return []
    import jsonschema

    if _results_validator().is_valid(doc):
        return []
    kind = _results_kind(doc)
    best = jsonschema.exceptions.best_match(_results_validator(kind).iter_errors(doc))
    if best is None:  # valid as its own kind but not under the whole schema: cannot happen with anyOf
        return [f"{path}: does not validate"]
    where = "/".join(str(p) for p in best.absolute_path) or "(top level)"
    return [f"{path} ({kind} results): {where}: {best.message[:300]}"]


def _check_tree(root: Path, exempt: bool = False) -> list[str]:
    out = []
    for f in sorted(Path(root).rglob("results.json")):
        try:
            mtime = f.stat().st_mtime
        except OSError:
            continue
        if _checked.get(str(f)) == mtime:
            continue
        _checked[str(f)] = mtime
        if not exempt:
            out += results_schema_errors(f)
    return out


def pytest_configure(config):
    config.addinivalue_line("markers", "results_schema_exempt: the test writes a deliberately malformed "
                            "results.json (not validated against docs/reference/results.schema.json)")


@pytest.fixture(autouse=True)
def _results_schema(request):
    yield
    tmp = request.node.funcargs.get("tmp_path") if hasattr(request.node, "funcargs") else None
    if tmp is None:
        return
    errors = _check_tree(tmp, exempt=request.node.get_closest_marker("results_schema_exempt") is not None)
    if errors:
        pytest.fail("results.json does not match docs/reference/results.schema.json: " + "; ".join(errors),
                    pytrace=False)


def pytest_sessionfinish(session, exitstatus):
    """Files written under module- or session-scoped temporary folders are checked once, at the end."""
    factory = getattr(session.config, "_tmp_path_factory", None)
    if factory is None or getattr(factory, "_basetemp", None) is None:
        return
    errors = _check_tree(factory.getbasetemp())
    if errors:
        _schema_failures.extend(errors)
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        msg = "results.json does not match docs/reference/results.schema.json:\n  " + "\n  ".join(errors)
        if reporter is not None:
            reporter.write_line(msg, red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
