"""GAP's typed configuration: the paper's values as defaults, strict option parsing."""

from __future__ import annotations

import pytest

from initiative.errors import UsageError
from initiative.robots.gap.config import GapConfig


def test_defaults_are_the_papers_values():
    c = GapConfig()
    # grounding / task graphs (the curator is not the paper's: see the next test)
    assert c.train_on == "all" and c.laplace_alpha == 0.5
    assert c.gamma_grid == (0.85, 0.90, 0.95, 0.98, 1.0) and c.gamma is None
    # particle filter
    assert (c.n_particles, c.pf_seed, c.max_open, c.cont_hops) == (1000, 0, 3, 4)
    assert (c.epsilon, c.robot_advance_p, c.time_prior_std_floor, c.resample_frac) == (0.001, 0.5, 20.0, 0.5)
    # transformer
    assert (c.d_model, c.n_layers, c.n_heads, c.d_ff, c.name_dim) == (96, 2, 4, 192, 64)
    assert (c.dropout, c.lr, c.val_days, c.patience, c.clock_loss_weight) == (0.2, 1e-3, 7, 50, 0.5)
    assert c.time_periods_h == (24, 18, 12, 8, 4, 2, 1) and c.torch_threads == 1
    # planner
    assert (c.c_thresh, c.beam_depth, c.future_horizon, c.next_goal_conf, c.future_discount) == (0.1, 3, 60, 0.5, 1.0)
    assert (c.lead_init, c.lead_alpha, c.lead_step, c.lead_min, c.lead_max) == (30.0, 1 / 3, 5.0, 0.0, 120.0)
    assert c.accept_gamma == 0.9


def test_defaults_that_differ_from_the_paper_are_the_documented_ones():
    """The paper grounds goals with an LLM; the default here is the offline curator (no LLM, no labels)."""
    c = GapConfig()
    assert c.curator == "offline" and c.embedder == "auto"
    assert c.changed() == {}
    assert GapConfig(curator="llm", c_thresh=0.2).changed() == {"curator": "llm", "c_thresh": 0.2}


def test_options_are_parsed_and_typed():
    c = GapConfig.from_options({"c_thresh": 0.2, "n_particles": 500, "curator": "label", "gamma": 1,
                                "gamma_grid": [0.9, 1], "lead_init": 40, "preset": "paper"})
    assert c.c_thresh == 0.2 and c.n_particles == 500 and c.curator == "label"
    assert c.gamma == 1.0 and isinstance(c.gamma, float) and c.gamma_grid == (0.9, 1.0)
    assert c.lead_init == 40.0 and isinstance(c.lead_init, float)
    assert c.changed() == {"c_thresh": 0.2, "n_particles": 500, "curator": "label", "gamma": 1.0,
                           "gamma_grid": (0.9, 1.0), "lead_init": 40.0}
    assert GapConfig.from_options({"gamma": None}).gamma is None


@pytest.mark.parametrize("opts,needle", [
    ({"c_tresh": 0.2}, "c_tresh"),
    ({"n_particles": 2.5}, "n_particles"),
    ({"n_particles": "many"}, "n_particles"),
    ({"c_thresh": 1.5}, "c_thresh"),
    ({"curator": "gpt"}, "curator"),
    ({"train_on": "some"}, "train_on"),
    ({"embedder": "word2vec"}, "embedder"),
    ({"gamma_grid": "fast"}, "gamma_grid"),
    ({"gamma_grid": [0.0, 1.0]}, "gamma_grid"),
    ({"d_model": 90}, "d_model"),
    ({"lead_init": 500}, "lead"),
    ({"n_particles": True}, "n_particles"),
    ({"preset": "best"}, "preset"),
])
def test_bad_options_are_usage_errors_naming_the_key(opts, needle):
    with pytest.raises(UsageError, match=needle):
        GapConfig.from_options(opts)


def test_unknown_option_through_the_cli_is_a_clear_error(capsys, data_root, tmp_path):
    from initiative.cli import main

    rc = main(["run", "--robot", "gap", "--robot-opt", "bogus_key=1", "--households", "A", "--data", str(data_root),
               "--days", "1", "--warmup-days", "0", "--quiet", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "bogus_key" in err


def test_presets_paper_and_shipped():
    from initiative.robots.gap.config import DEFAULT_PRESET, PRESETS

    paper = GapConfig.from_options({"preset": "paper"})
    assert paper == GapConfig(preset="paper") and paper.changed() == {}
    shipped = GapConfig.from_options({})
    assert shipped.preset == DEFAULT_PRESET == "shipped"
    assert shipped.changed() == {k: (tuple(v) if isinstance(v, list) else v) for k, v in PRESETS["shipped"].items()}
    # an option given on top of a preset wins over the preset's value
    assert GapConfig.from_options({"c_thresh": 0.3}).c_thresh == 0.3
