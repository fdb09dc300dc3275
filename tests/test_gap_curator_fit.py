"""preset=harness's offline-curator thresholds: fitted to cut recorded days as the reference's gpt-4o curator did."""

from __future__ import annotations

from initiative.experiments import chain
from initiative.experiments.reference_curation import fit_objective, offline_curation_counts, reference_curation
from initiative.robots.gap.config import PRESETS, GapConfig
from initiative.robots.gap.observations import ObservedDay

KNOBS = ("excursion_gap", "link_gap", "goal_match", "link_affinity", "link_same_room")


def _first_days(households, n=65):
    out = {}
    for key in ("A", "B", "C"):
        h = households[key].subset(range(n))
        out[key] = (h.info, [ObservedDay.from_plan(d) for d in h.days])
    return out


def test_the_harness_curator_cuts_recorded_days_about_as_finely_as_gpt4o_did(households):
    days = _first_days(households)
    default = offline_curation_counts(days, {})
    harness = offline_curation_counts(days, {k: PRESETS["harness"][k] for k in KNOBS if k in PRESETS["harness"]})
    ref = reference_curation()["activities"]
    assert fit_objective(harness) < 0.5 < 3.0 < fit_objective(default)  # 0.44 against 3.38 (benchmarks/curator_fit.py)
    for k, (goals, segments, _stale) in harness.items():
        assert abs(goals - ref[k]["goals"]) <= 3, (k, goals)
        assert abs(segments - ref[k]["segments"]) / ref[k]["segments"] < 0.2, (k, segments)
    assert harness["A"][2] == 20.0 and default["A"][2] == 50.0  # the reference's own A gives 20 (its derive_priors)


def test_the_curator_fit_is_the_gap_chains_last_knob_step_and_in_the_preset():
    steps = chain.chain_steps("gap")
    assert [s.slug for s in steps[-4:]] == ["done_from", "undo_from", "curator_fit", "harness"]
    fit = steps[-2]
    assert set(fit.knobs) <= set(KNOBS) and fit.knobs and not fit.privileged
    for k, v in fit.knobs.items():
        assert PRESETS["harness"][k] == v != getattr(GapConfig(), k)
