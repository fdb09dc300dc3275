"""Shared fixtures. Tests find the data the way users do: --data, then $INITIATIVE_DATA.

Outside CI a test that needs the data skips with the reason; `.ci/run` sets
INITIATIVE_REQUIRE_DATA=1 so that a missing data set fails instead of skipping silently.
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
        _need("HOMER+ data not configured: pass --data DIR or set INITIATIVE_DATA (e.g. ../shared/data)")
    return resolve_data_root(value)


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
