"""G1/G2 curators: the shared vocabulary operations, the offline, label and LLM curators."""

from __future__ import annotations

import pytest
from gap_toys import observed, routine_household

from initiative.errors import UsageError
from initiative.robots import needs_privileged
from initiative.robots.gap.curators import Curation, LabelCurator, OfflineCurator, label_at, segment_of, snake
from initiative.robots.gap.curators import llm as llm_mod
from initiative.robots.gap.curators.llm import CURATE_DAY_SCHEMA, LLMCurator
from initiative.robots.gap.observations import ObservedDay


def goals_by_object(h, curation, days):
    """{(day, object name): goal} for every move."""
    out = {}
    for d in days:
        for s in curation.segments(d.index):
            for i in s.moves:
                out.setdefault((d.index, h.info.label(d.moves[i].obj)), set()).add(s.goal)
    return out


def test_curation_merge_and_rename_relabel_earlier_days():
    h = routine_household(2)
    d0, d1 = observed(h)
    cur = Curation()
    cur.add_goal("breakfast", "cereal", 0)
    cur.add_goal("morning_meal", "same thing", 0)
    cur.set_day(d0, [segment_of("breakfast", d0, [0, 1]), segment_of("morning_meal", d0, [2])])
    assert cur.merge("breakfast", "morning_meal", 1, "same activity")
    assert [s.goal for s in cur.segments(0)] == ["breakfast", "breakfast"] and cur.goals["breakfast"].count == 2
    assert cur.rename("breakfast", "cereal_or_oatmeal_breakfast", "cereal or oatmeal", 1, "oatmeal seen")
    assert [s.goal for s in cur.segments(0)] == ["cereal_or_oatmeal_breakfast"] * 2
    assert list(cur.goals) == ["cereal_or_oatmeal_breakfast"] and cur.goals["cereal_or_oatmeal_breakfast"].first_day == 0
    assert not cur.merge("nope", "cereal_or_oatmeal_breakfast", 1) and not cur.rename("nope", "x", None, 1)
    assert [o["op"] for o in cur.operations] == ["merge", "rename"]
    assert snake("Wash Dinner-Dishes!") == "wash_dinner_dishes"


def test_offline_curator_finds_the_recurring_episodes_from_moves_alone():
    h = routine_household(10)
    days = observed(h)
    cur = OfflineCurator(h.info)
    for end in (5, 10):  # the way the robot calls it: growing batches
        cur.update(days[:end])
    c = cur.curation
    by_obj = goals_by_object(h, c, days)
    # one goal per activity, the same on every day
    breakfast = {g for (d, o), gs in by_obj.items() if o in ("bowl", "spoon", "milk") for g in gs}
    tv = {g for (d, o), gs in by_obj.items() if o == "remote" for g in gs}
    reading = {g for (d, o), gs in by_obj.items() if o == "book" for g in gs}
    assert len(breakfast) == 1 and len(tv) == 1 and len(reading) == 1
    assert len({*breakfast, *tv, *reading}) == 3 and len(c.goals) == 3
    # each day: three episodes, every move assigned
    assert all(len(c.segments(d.index)) == 3 for d in days) and c.assigned_share() == 1.0
    # names say what happens, with what
    (b,), (t,) = breakfast, tv
    assert "bowl" in b and "milk" in b and "morning" in b and "table" in b
    assert "remote" in t and "sofa" in t
    assert c.goals[b].count == 10 and c.goals[b].first_day == 0 and "bowl" in c.goals[b].description


def test_offline_curator_does_not_link_objects_that_only_happen_to_start_together():
    # the book starts with breakfast on one day only: co-use is not regular, so it stays apart
    h = routine_household(6)
    days = observed(h)
    odd = list(h.days[5].moves)
    from initiative.data.model import Day, Move
    book = [m for m in odd if h.info.label(m.obj) == "book"][0]
    moved = [Move(480, book.obj, book.src, book.dst)] + [m for m in odd if m is not book]
    day5 = Day(5, "train", 5, tuple(sorted(moved, key=lambda m: m.t)), h.days[5].activity, ())
    days[5] = ObservedDay.from_plan(day5)
    cur = OfflineCurator(h.info)
    c = cur.update(days)
    by_obj = goals_by_object(h, c, days)
    assert by_obj[(5, "book")].isdisjoint(by_obj[(5, "bowl")])


def test_offline_curator_agrees_with_the_activity_labels_on_real_data(households):
    """Goal ARI against the coarse labels (meal washing folded into the meal), as in the benchmark."""
    from sklearn.metrics import adjusted_rand_score

    h = households["A"].subset(range(20))
    days = observed(h)
    cur = OfflineCurator(h.info)
    for end in range(5, 21, 5):
        cur.update(days[:end])
    fold = {"wash_dishes_breakfast": "breakfast", "wash_dishes_lunch": "lunch", "wash_dishes_dinner": "dinner"}
    pred, true = [], []
    for day, od in zip(h.days, days):
        goal = {i: s.goal for s in cur.curation.segments(od.index) for i in s.moves}
        for i, m in enumerate(od.moves):
            lab = label_at(day.activity, m.t, h.day_start, h.dt)
            pred.append(goal.get(i, f"none{day.index}_{i}"))
            true.append(fold.get(lab, lab) if lab != "idle" else f"idle{day.index}_{i}")
    assert adjusted_rand_score(true, pred) > 0.6


def test_label_curator_uses_the_labels_and_only_through_privileged_days():
    h = routine_household(3)
    days = observed(h)
    cur = LabelCurator(h.days, h.day_start, h.dt)
    c = cur.update(days)
    assert set(c.goals) == {"breakfast", "watching_tv", "reading"}
    assert [(s.goal, len(s.moves)) for s in c.segments(0)] == [("breakfast", 8), ("watching_tv", 2), ("reading", 2)]
    assert cur.report()["upper_bound"] is True
    with pytest.raises(UsageError, match="privileged"):
        LabelCurator(None, h.day_start, h.dt)
    assert needs_privileged("gap", {"curator": "label"}) and not needs_privileged("gap", {})
    assert needs_privileged("oracle") and not needs_privileged("nothing")


def test_label_at_reads_the_tick_of_the_move_or_the_activity_that_just_ended():
    acts = ("idle", "breakfast", "breakfast", "idle", "idle")
    assert label_at(acts, 370, 360, 10) == "breakfast"
    assert label_at(acts, 390, 360, 10) == "breakfast"  # just ended
    assert label_at(acts, 400, 360, 10) == "idle"


# -- the LLM curator with a stand-in client ------------------------------------------------------

class FakeLLM:
    """Answers chat_json from a list; records what it was sent; applies ``validate`` like the client."""

    def __init__(self, answers, error=None):
        self.answers = list(answers)
        self.calls = []
        self.error = error

    def chat_json(self, messages, schema, *, temperature=0.0, sample=0, validate=None):
        self.calls.append({"messages": messages, "schema": schema, "temperature": temperature})
        last = None
        while self.answers:
            a = self.answers.pop(0)
            try:
                if validate is not None:
                    validate(a)
                return a
            except ValueError as exc:
                last = exc
        raise (self.error or RuntimeError)(f"all attempts failed: {last}")


def seg(first, last, name, new=False):
    return {"first_event_idx": first, "last_event_idx": last, "activity_name": name, "is_new_activity": new}


def answer(segments, new=(), merges=(), renames=()):
    return {"segments": list(segments), "new_activities": [{"name": n, "description": d} for n, d in new],
            "merges": list(merges), "renames": list(renames)}


def test_llm_curator_prompt_and_schema_are_the_papers():
    h = routine_household(1)
    day = observed(h)[0]
    fake = FakeLLM([answer([seg(0, 7, "breakfast", True), seg(8, 11, "watch_tv", True)],
                           new=[("breakfast", "morning meal"), ("watch_tv", "TV with the remote")])])
    cur = LLMCurator(h.info, fake)
    cur.update([day])
    call = fake.calls[0]
    assert call["schema"] is CURATE_DAY_SCHEMA and call["schema"]["name"] == "curate_day" and call["schema"]["strict"]
    text = call["messages"][0]["content"]
    assert text.startswith("You annotate a single person's household routine from object-relocation logs")
    assert "## Current activity vocabulary (reuse these names whenever possible)\n- (none yet)" in text
    assert "## Today's observed object relocations (day 0)\n0. 08:00 bowl: cupboard -> table\n" in text
    assert "- Group events 0..11 into contiguous, non-overlapping segments" in text
    assert "Tag today's segments with the NEW name." in text
    # the next day's prompt lists the vocabulary
    assert "- breakfast: morning meal" in cur.prompt(day)


def test_llm_curator_repairs_and_applies_merges_and_renames():
    h = routine_household(2)
    d0, d1 = observed(h)
    fake = FakeLLM([
        answer([seg(0, 7, "Breakfast", True), seg(8, 9, "watch_tv", True), seg(10, 11, "reading", True)],
               new=[("breakfast", "meal"), ("watch_tv", "tv"), ("reading", "book")]),
        answer([seg(0, 7, "cereal_breakfast"), seg(5, 9, "tv_time"),  # overlap: clipped to 8..9
                seg(10, 30, "reading"), seg(11, 10, "reading"),          # out of range / negative: dropped
                seg(10, 11, "read_a_book")],
               merges=[{"keep": "watch_tv", "remove": "unknown_goal", "reason": "x"}],
               renames=[{"old": "breakfast", "new": "cereal_breakfast", "new_description": "cereal meal",
                         "reason": "r"}]),
    ])
    cur = LLMCurator(h.info, fake)
    c = cur.update([d0, d1])
    assert [s.goal for s in c.segments(0)] == ["cereal_breakfast", "watch_tv", "reading"]  # relabelled
    assert [(s.goal, s.moves) for s in c.segments(1)] == [
        ("cereal_breakfast", tuple(range(0, 8))), ("tv_time", (8, 9)), ("read_a_book", (10, 11))]
    rep = cur.report()["repairs"]
    assert rep["segments_clipped_overlap"] == 1 and rep["segments_dropped_invalid"] == 2
    assert rep["merges_ignored"] == 1 and rep["names_undeclared"] == 2
    assert c.goals["tv_time"].description == "" and c.goals["cereal_breakfast"].description == "cereal meal"


def test_llm_curator_retries_when_too_much_is_unassigned_and_counts_failed_days(monkeypatch):
    h = routine_household(2)
    d0, d1 = observed(h)
    sparse = answer([seg(0, 1, "breakfast", True)], new=[("breakfast", "meal")])  # 10 of 12 events unassigned
    full = answer([seg(0, 7, "breakfast", True), seg(8, 11, "rest", True)])
    fake = FakeLLM([sparse, full])
    cur = LLMCurator(h.info, fake, max_unassigned=0.2)
    cur.update([d0])
    assert len(cur.curation.segments(0)) == 2  # the sparse answer was sent back

    class FakeLLMError(Exception):
        pass

    monkeypatch.setattr(llm_mod, "_llm_errors", lambda: (FakeLLMError,))
    cur2 = LLMCurator(h.info, FakeLLM([sparse], error=FakeLLMError))
    cur2.update([d0, d1])
    assert cur2.curation.segments(0) == () and cur2.report()["repairs"]["failed_days"] == 2


def test_llm_curator_catches_the_real_llm_error_when_the_layer_exists():
    llm = pytest.importorskip("initiative.llm")
    h = routine_household(1)
    cur = LLMCurator(h.info, FakeLLM([], error=llm.LLMError))
    cur.update(observed(h))
    assert cur.report()["repairs"]["failed_days"] == 1


def test_llm_curator_without_a_client_refuses_clearly():
    h = routine_household(1)
    with pytest.raises(UsageError, match="curator=llm needs an LLM client"):
        LLMCurator(h.info, None)
