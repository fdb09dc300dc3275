"""Tiny households and stand-ins shared by the GAP tests (not a test module)."""

from __future__ import annotations

import hashlib

import numpy as np

from initiative.data.toy import toy_household
from initiative.robots.gap.observations import ObservedDay
from initiative.sim.events import ROBOT, USER, Event

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "fridge": "kitchen",
        "counter": "kitchen", "office": None, "sofa": "office", "tvstand": "office", "desk": "office",
        "shelf": "office"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "milk": "fridge", "remote": "tvstand", "book": "shelf"}

# Goal "breakfast" in the morning, goal "tv" at noon, breakfast again... two goals that alternate.
BREAKFAST = [("08:00", "bowl", "table", "breakfast"), ("08:10", "spoon", "bowl", "breakfast"),
             ("08:10", "milk", "table", "breakfast"), ("08:30", "milk", "fridge", "breakfast"),
             ("08:40", "bowl", "sink", "breakfast"), ("08:40", "spoon", "sink", "breakfast"),
             ("08:50", "bowl", "cupboard", "breakfast"), ("08:50", "spoon", "cupboard", "breakfast")]
TV = [("12:00", "remote", "sofa", "watching_tv"), ("12:50", "remote", "tvstand", "watching_tv")]
READING = [("16:00", "book", "desk", "reading"), ("16:30", "book", "shelf", "reading")]


def routine_day(shift: int = 0) -> list:
    """One day of the routine, every time shifted by ``shift`` minutes (a multiple of 10)."""
    out = []
    for t, *rest in BREAKFAST + TV + READING:
        hh, mm = map(int, t.split(":"))
        m = hh * 60 + mm + shift
        out.append((f"{m // 60:02d}:{m % 60:02d}", *rest))
    return out


def routine_household(n_days: int = 12, shifts=(0, 10, -10, 0, 20)):
    return toy_household(LOCS, OBJS, [routine_day(shifts[i % len(shifts)]) for i in range(n_days)])


def observed(h, days=None) -> list[ObservedDay]:
    return [ObservedDay.from_plan(d) for d in (h.days if days is None else days)]


def ev(t, obj, src, dst, actor=USER) -> Event:
    return Event(t, obj, src, dst, actor)


def rev(t, obj, src, dst) -> Event:
    return Event(t, obj, src, dst, ROBOT)


class FakeEmbedder:
    """Deterministic unit vectors from a hash of the text (no model to load)."""

    name = "fake-hash"

    def __init__(self, dim: int = 32):
        self.dim = dim
        self.calls = 0

    def encode(self, texts):
        self.calls += 1
        out = []
        for t in texts:
            seed = int.from_bytes(hashlib.sha256(t.encode()).digest()[:8], "little")
            v = np.random.default_rng(seed).normal(size=self.dim)
            out.append(v / np.linalg.norm(v))
        return np.array(out, dtype=np.float32)
