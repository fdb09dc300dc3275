"""A3 anticipation transformer on a synthetic routine where the next goal and its start are known."""

from __future__ import annotations

import numpy as np
import pytest
from gap_toys import FakeEmbedder

from initiative.robots.gap.anticipation import AnticipationModel, time_features

TICKS = range(360, 1441, 10)


def test_time_features_are_the_papers_sinusoids():
    f = time_features(np.array([360, 360 + 24 * 60]), (24, 18, 12, 8, 4, 2, 1))
    assert f.shape == (2, 14)
    assert np.allclose(f[0, 0], np.sin(2 * np.pi * 360 / 1440)) and np.allclose(f[0, 7], np.cos(2 * np.pi * 360 / 1440))
    assert np.allclose(f[0, 6], f[1, 6], atol=1e-5)  # the 1 h period repeats


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(0)
    days = []
    for _ in range(24):
        j = int(rng.integers(-1, 2)) * 10
        days.append([(0, 480 + j, 530 + j), (1, 720 + j, 770 + j), (2, 1080 + j, 1110 + j)])
    emb = FakeEmbedder(16).encode(["breakfast", "watch tv", "dinner"])
    m = AnticipationModel(emb, TICKS, max_epochs=120, patience=20, seed=0)
    rep = m.fit(days, [0.98 ** (23 - i) for i in range(24)])
    assert rep.sequences == 24 and rep.val_loss is not None and rep.best_epoch <= rep.epochs
    return m


def test_predicts_the_next_goal_and_its_start(model):
    p, t, end = model.predict([])
    assert p.shape == (3,) and t.shape == (3, 109) and np.isclose(p.sum() + end, 1.0)
    assert int(np.argmax(p)) == 0 and end < 0.2
    p, t, _ = model.predict([(0, 480, 530)])
    assert int(np.argmax(p)) == 1
    assert abs(TICKS[int(np.argmax(t[1]))] - 720) <= 30
    p, _, _ = model.predict([(0, 480, 530), (1, 720, 770)])
    assert int(np.argmax(p)) == 2
    p, _, end = model.predict([(0, 480, 530), (1, 720, 770), (2, 1080, 1110)])
    assert end > 0.5  # nothing more today


def test_upcoming_goals_inside_the_horizon_only(model):
    dur = np.array([50.0, 50.0, 30.0])
    soon = model.upcoming([(0, 480, 530)], t=680, horizon=60, min_conf=0.5, discount=1.0, max_goals=3, durations=dur)
    assert soon and soon[0].goal == 1 and soon[0].rank == 0 and abs(soon[0].start - 720) <= 30 and soon[0].prob > 0.3
    later = model.upcoming([(0, 480, 530)], t=560, horizon=60, min_conf=0.5, discount=1.0, max_goals=3, durations=dur)
    assert all(f.prob < 0.1 for f in later)
    excl = model.upcoming([(0, 480, 530)], t=680, horizon=60, min_conf=0.5, discount=1.0, max_goals=3,
                          durations=dur, exclude={1})
    assert all(f.goal != 1 for f in excl)
    done = model.upcoming([(0, 480, 530), (1, 720, 770), (2, 1080, 1110)], t=1380, horizon=60, min_conf=0.5,
                          discount=1.0, max_goals=3, durations=dur)
    assert done == []


def test_training_is_seeded():
    emb = FakeEmbedder(8).encode(["a", "b"])
    days = [[(0, 480, 500), (1, 600, 650)]] * 12
    a = AnticipationModel(emb, TICKS, max_epochs=30, patience=5, seed=3)
    b = AnticipationModel(emb, TICKS, max_epochs=30, patience=5, seed=3)
    ra, rb = a.fit(days, [1.0] * 12), b.fit(days, [1.0] * 12)
    assert ra.best_epoch == rb.best_epoch and np.allclose(a.predict([])[0], b.predict([])[0])
