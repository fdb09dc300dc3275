"""The learned and statistical baselines on a strictly periodic toy routine, their masks, determinism,
options, and their behaviour in the closed loop."""

from __future__ import annotations

import numpy as np
import torch
import pytest

from initiative.data.model import HOME_ID
from initiative.data.toy import node_id, periodic_household
from initiative.errors import UsageError
from initiative.experiments.offline import feed_training_days
from initiative.robots import make_robot
from initiative.robots.base import RobotContext
from initiative.sim.robot import Robot
from initiative.robots.predict import supports_prediction
from initiative.sim.events import USER, Event, View
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import ScriptedUser
from initiative.sim.world import World

N_DAYS = 12
# Small budgets: the toy routine is learned in a few epochs; keep the suite fast.
FAST = {
    "markov": {},
    "fremen": {"periods": [1440, 720, 480, 360]},  # STOT's two periods cannot resolve a 2-hour event
    "streak": {"max_epochs": 80, "patience": 80, "lr": 0.02, "fisher_samples": 16},
    "slatepro": {"max_epochs": 30, "patience": 30, "lr": 0.01, "batch_days": 1},
}
EXACT_TIMING = {"markov", "streak", "slatepro"}  # predict the move at the very next tick


def make(name, household, seed=0, **extra):
    return make_robot(name, RobotContext(household.info, options={**FAST[name], **extra}, seed=seed,
                                         loop=LoopConfig(protocol="net")))


@pytest.fixture(scope="module")
def periodic():
    return periodic_household(N_DAYS)


@pytest.fixture(scope="module")
def trained(periodic):
    out = {}
    for name in FAST:
        robot = make(name, periodic)
        feed_training_days(robot, periodic, periodic.days[:-1])
        assert robot.train_pending()
        out[name] = robot
    return out


def replay_with_predictions(robot, household, day, horizon=6):
    """Replay a recorded day (robot moves not applied); yield (move, rollout made just before it)."""
    world = World(household)
    robot.start_day(day.index, world.arrangement)
    events = []
    for t in household.ticks:
        view = View(t, day.index, world.arrangement, household.info, tuple(events))
        roll = robot.predict(t, view, horizon)
        tick = []
        for m in day.moves:
            if m.t == t:
                yield m, roll
                tick.append(Event(t, m.obj, world.apply(m.obj, m.dst), m.dst, USER))
        robot.observe(t, tuple(tick))
        events.extend(tick)


@pytest.mark.parametrize("name", list(FAST))
def test_periodic_routine_next_move_is_predicted(name, periodic, trained):
    robot = trained[name]
    assert supports_prediction(robot) and robot.trained
    book = node_id(periodic, "book")
    checked = 0
    for m, roll in replay_with_predictions(robot, periodic, periodic.days[-1]):
        if name == "fremen" and m.obj != book:
            continue  # a low-order periodic model only resolves the book's afternoon on the desk
        first = {p.obj: p for p in roll.relocations()}
        assert m.obj in first, f"{name}: no relocation predicted for move {m}"
        assert first[m.obj].dst == m.dst, f"{name}: wrong destination for {m}"
        if name in EXACT_TIMING:
            assert first[m.obj].step == 0, f"{name}: {m} predicted {first[m.obj].step} ticks late"
        checked += 1
    assert checked == (2 if name == "fremen" else len(periodic.days[-1].moves))


@pytest.mark.parametrize("name", ["slatepro", "streak"])
def test_shapes_and_masks(name, periodic, trained):
    robot = trained[name]
    sp = robot.space
    static = {n for n, node in periodic.nodes.items() if not node.movable}
    # rollouts cover the movable objects only, and every predicted parent is an allowed destination
    world = World(periodic)
    view = View(periodic.day_start + 120, 99, world.arrangement, periodic.info, ())
    robot.start_day(99, world.arrangement)
    for t in range(periodic.day_start, periodic.day_start + 130, 10):
        robot.observe(t, ())
    roll = robot.predict(view.t, view, 6)
    assert roll.parent.shape == roll.confidence.shape == (6, len(periodic.info.objects))
    assert set(roll.objects) == set(periodic.info.objects) and not static & set(roll.objects)
    assert np.all((roll.confidence >= 0) & (roll.confidence <= 1 + 1e-6))
    for i, o in enumerate(roll.objects):
        assert o not in roll.parent[:, i] and HOME_ID not in roll.parent[:, i]
        cands = {sp.node_ids[j] for j in sp.cands[i]}
        assert set(roll.parent[:, i].tolist()) <= cands
    # the decoder puts all probability on candidates: rows sum to one, and a non-candidate has none
    pr = sp.pairs
    e = sp.one_hot(sp.to_index(robot.builder.state_of(world.arrangement))[None])
    probs = robot.net(sp, torch_time(robot), e) if name == "streak" else robot.net.decoder(sp, torch_rand_context(), e)
    sums = np.zeros(sp.O)
    np.add.at(sums, pr.obj_of_pair.numpy(), probs[0].detach().numpy())
    assert np.allclose(sums, 1.0, atol=1e-5)
    bowl = robot.builder.index[node_id(periodic, "bowl")]
    bad = sp.to_index(robot.builder.state_of(world.arrangement))[None].clone()
    bad[0, bowl] = sp.index[node_id(periodic, "desk")]  # the bowl has never been on the desk
    with pytest.raises(ValueError):  # only the encoding may raise, not the setup above
        sp.one_hot(bad)


def torch_time(robot):
    return robot.tv[20][None]


def torch_rand_context():
    import torch

    return torch.nn.functional.normalize(torch.randn(1, 16), dim=-1)


def test_all_candidates_mode_allows_every_node_but_itself_and_home(periodic):
    robot = make("streak", periodic, candidates="all", max_epochs=1)
    sp = robot.space
    for i, o in enumerate(periodic.info.objects):
        nodes = {sp.node_ids[j] for j in sp.cands[i]}
        assert nodes == set(periodic.nodes) - {o, HOME_ID}


@pytest.mark.parametrize("name", ["slatepro", "streak"])
def test_same_seed_same_model(name, periodic):
    rolls = []
    for _ in range(2):
        robot = make(name, periodic, seed=3, max_epochs=2, patience=2)
        feed_training_days(robot, periodic, periodic.days[:4])
        world = World(periodic)
        robot.start_day(50, world.arrangement)
        robot.observe(periodic.day_start, ())
        robot.observe(periodic.day_start + 10, ())
        view = View(periodic.day_start + 20, 50, world.arrangement, periodic.info, ())
        rolls.append(robot.predict(view.t, view, 6))
    assert np.array_equal(rolls[0].parent, rolls[1].parent)
    assert np.array_equal(rolls[0].confidence, rolls[1].confidence)


def test_unknown_option_is_a_usage_error(periodic):
    for name in FAST:
        with pytest.raises(UsageError, match="no_such_option"):
            make(name, periodic, no_such_option=1)
    with pytest.raises(UsageError, match="threshold"):
        make("markov", periodic, threshold="high")


def test_registered(periodic):
    """Each baseline's name resolves to a factory that builds that robot, satisfying the loop's protocol."""
    for name in ("slatepro", "streak", "markov", "fremen"):
        robot = make_robot(name, RobotContext(periodic.info))
        assert isinstance(robot, Robot) and robot.name == name and supports_prediction(robot)


@pytest.mark.parametrize("name", ["markov", "slatepro"])
def test_closed_loop_on_the_periodic_routine(name, periodic):
    """No moves on warm-up days, retraining on the loop's schedule, and the routine gets taken over."""
    robot = make(name, periodic)
    cfg = LoopConfig(protocol="net", warmup_days=5, n_retrain=5)
    ledgers = run_stream(periodic, robot, ScriptedUser(), cfg)
    assert all(led.counts()["robot_moves"] == 0 for led in ledgers[:5])
    assert robot.fits == 2  # trained before days 5 and 10; the retraining due after the last day is never paid
    last = ledgers[-1].counts()
    # markov has the routine after 5 days; slatepro, trained briefly on 4 days, at least helps
    assert last["skipped"] >= (len(periodic.days[-1].moves) // 2 if name == "markov" else 1)
    for led in ledgers:
        for rm in led.robot_moves:
            assert periodic.nodes[rm.obj].movable and rm.dst != rm.obj
        assert not led.rejections


def test_act_rule_and_safeguards(periodic, monkeypatch):
    """Moves above the threshold, most confident first, capped per tick; never onto a node seen inside
    the object (the STREAK footnote guard), never into the object's own descendants."""
    from initiative.robots.predict import Rollout

    h = periodic
    bowl, mug, book = node_id(h, "bowl"), node_id(h, "mug"), node_id(h, "book")
    table, desk = node_id(h, "table"), node_id(h, "desk")
    robot = make("streak", h, max_moves=2, guard_children=True, threshold=0.5, horizon=6)
    robot.trained = True
    world = World(h)
    robot.start_day(0, world.arrangement)
    objs = robot.objects
    cur = robot.builder.state_of(world.arrangement)
    target = {bowl: mug, mug: table, book: desk}
    conf = {bowl: 0.99, mug: 0.9, book: 0.6}
    parent = np.array([[target[o] for o in objs]] * 6)
    c = np.array([[conf[o] for o in objs]] * 6)
    monkeypatch.setattr(robot, "predict", lambda t, view, hz: Rollout(t, 10, objs, cur, parent[:hz], c[:hz]))
    view = View(h.day_start + 60, 0, world.arrangement, h.info, ())
    robot._children.setdefault(bowl, set()).add(mug)  # the mug has been seen in the bowl
    moves = robot.act(view.t, view)
    assert [(m.obj, m.dst) for m in moves] == [(mug, table), (book, desk)]  # bowl->mug guarded; cap 2
    robot.act_cfg.threshold = 0.7
    assert [(m.obj, m.dst) for m in robot.act(view.t, view)] == [(mug, table)]
    # into its own descendant: with the mug in the bowl, the bowl may not go onto the mug
    robot.act_cfg.guard_children = False
    robot.act_cfg.threshold = 0.5
    world.apply(mug, bowl)
    cur[objs.index(mug)] = bowl
    moves = robot.act(view.t, view)
    assert (bowl, mug) not in [(m.obj, m.dst) for m in moves]


def test_faithful_options_run(periodic):
    """The switches back to SLaTe-PRO's own choices (transformer set encoder, every node a candidate,
    its early-stopping score) train and predict."""
    robot = make("slatepro", periodic, encoder="transformer", candidates="all", es_metric="moved_accuracy",
                 max_epochs=1, batch_days=4)
    feed_training_days(robot, periodic, periodic.days[:3])
    assert robot.train_pending()
    assert robot.report()["candidates"] == 3 * (len(periodic.nodes) - 2)
    world = World(periodic)
    robot.start_day(7, world.arrangement)
    robot.observe(periodic.day_start, ())
    view = View(periodic.day_start + 10, 7, world.arrangement, periodic.info, ())
    assert robot.predict(view.t, view, 3).parent.shape == (3, 3)



def test_slatepro_validation_window_f1_is_the_offline_metric(periodic, trained):
    """Early stopping on ``es_metric=window`` scores exactly what ``evaluate-offline`` reports at 30 min."""
    from initiative.experiments.offline import _replay_day, window_counts
    from initiative.robots.predict import TraceBuilder

    robot, day = trained["slatepro"], periodic.days[-1]
    out = _replay_day(robot, periodic, day, World(periodic), act=True, retrain_due=False, horizon=6, privileged=False)
    truth = TraceBuilder(periodic.info).from_events(day.index, [Event(m.t, m.obj, m.src, m.dst, USER)
                                                                for m in day.moves]).parents
    ticks, H = list(periodic.ticks), 6
    cs = range(1, len(ticks) - 1 - H + 1)
    wc = window_counts(np.stack([truth[c] for c in cs]),
                       np.stack([out["rollouts"][ticks[c + 1]].parent[:H] for c in cs]),
                       np.stack([truth[c + 1:c + 1 + H] for c in cs]))
    offline = 2 * wc["tp"][2] / (2 * wc["tp"][2] + wc["fp"][2] + wc["fn"][2])
    assert offline > 0.3  # a trained model: the comparison is not between two zeros
    idx, acts = robot._tensors(robot.traces[-1:])
    assert robot._validation_window_f1(idx, acts) == pytest.approx(offline, abs=1e-9)


def test_slatepro_ema_option_is_validated(periodic):
    for bad in (1.0, -0.1, 1.5):
        with pytest.raises(UsageError, match="ema"):
            make("slatepro", periodic, ema=bad)
    with pytest.raises(UsageError, match="compare_raw"):
        make("slatepro", periodic, compare_raw=True)  # nothing to compare against without ema
    with pytest.raises(UsageError, match="compare_raw=true needs a constant learning rate"):
        _fit_log(periodic, ema=0.9, compare_raw=True, lr_patience=3)


def _fit_log(periodic, **opts):
    robot = make("slatepro", periodic, max_epochs=3, patience=3, **opts)
    feed_training_days(robot, periodic, periodic.days[:6])
    assert robot.train_pending()
    return robot, robot.train_log[-1]


def test_slatepro_ema_selects_the_averaged_weights_on_an_unchanged_trajectory(periodic):
    """The average is a shadow: the raw weights' validation scores (``compare_raw``) are exactly those of a
    run without it; the scores it selects on are the average's own; a decay of ~0 is the raw weights."""
    raw_robot, raw = _fit_log(periodic)
    ema_robot, ema = _fit_log(periodic, ema=0.7, compare_raw=True)
    assert ema["monitor_history"] == [h[1] for h in raw["history"]]
    assert [h[0] for h in ema["history"]] == [h[0] for h in raw["history"]]  # same training losses
    assert [h[1:] for h in ema["history"]] != [h[1:] for h in raw["history"]]
    kept = dict(ema_robot.net.named_parameters())
    assert any(not torch.equal(p, kept[n]) for n, p in raw_robot.net.named_parameters())
    _, tiny = _fit_log(periodic, ema=1e-12)
    assert [h[1] for h in tiny["history"]] == [h[1] for h in raw["history"]]


def test_early_stopping_monitor_keeps_the_primary_selection():
    from initiative.robots.graphnet import early_stopping_fit

    primary, second = iter([1, 3, 2, 2, 2, 2, 2, 2]), iter([5, 4, 6, 4, 7, 4, 4, 4])
    state = {"w": torch.zeros(1)}
    step = iter(range(1, 100))

    def epoch():
        state["w"] = torch.tensor([float(next(step))])
        return 0.0

    kept = {}
    log = early_stopping_fit(epoch, lambda: next(primary), lambda: state, kept.update, max_epochs=8, patience=2,
                             monitor=lambda: next(second))
    assert (log["best_epoch"], log["best_val"], float(kept["w"])) == (2, 3, 2.0)  # primary's patience ends at 4
    assert (log["monitor_best_epoch"], log["monitor_best"], log["epochs_run"]) == (5, 7, 7)
    assert log["epochs"] == 4 and len(log["monitor_history"]) == 7


def test_slatepro_batch_days_auto_is_one_day_with_activity_input_four_without(periodic):
    with pytest.raises(UsageError, match="batch_days"):
        make("slatepro", periodic, batch_days=-1)
    used = {}
    for privileged in (False, True):
        robot = make("slatepro", periodic, batch_days=0, max_epochs=1)
        feed_training_days(robot, periodic, periodic.days[:6], privileged=privileged)
        assert robot.train_pending()
        assert robot.uses_activity == privileged
        used[privileged] = robot.train_log[-1]["batch_days"]
    assert used == {False: 4, True: 1}
    robot = make("slatepro", periodic, batch_days=3, max_epochs=1)
    feed_training_days(robot, periodic, periodic.days[:6], privileged=True)
    assert robot.train_pending() and robot.train_log[-1]["batch_days"] == 3


def test_slatepro_refit_retrains_on_every_day_for_the_selected_epochs(periodic):
    with pytest.raises(UsageError, match="refit"):
        make("slatepro", periodic, refit=True, ema=0.9)
    with pytest.raises(UsageError, match="refit=true needs a constant learning rate"):
        _fit_log(periodic, refit=True, lr_patience=2)
    plain_robot, plain = _fit_log(periodic)
    refit_robot, refit = _fit_log(periodic, refit=True)
    assert refit["history"] == plain["history"]  # the same early-stopping run selects the epoch count ...
    assert refit["refit"]["epochs"] == refit["best_epoch"] >= 1 and refit["refit"]["days"] == 6  # ... then all days
    kept = dict(refit_robot.net.named_parameters())
    assert any(not torch.equal(p, kept[n]) for n, p in plain_robot.net.named_parameters())
    again_robot, _ = _fit_log(periodic, refit=True)
    again = dict(again_robot.net.named_parameters())
    assert all(torch.equal(p, again[n]) for n, p in refit_robot.net.named_parameters())  # reproducible


def test_slatepro_schedule_auto_is_a_plateau_with_activity_input_constant_without(periodic):
    for name, bad in (("max_epochs", -1), ("patience", -2), ("lr_patience", -2)):
        with pytest.raises(UsageError, match=name):
            make("slatepro", periodic, **{name: bad})
    logs = {}
    for privileged in (False, True):
        robot = make("slatepro", periodic, batch_days=0, max_epochs=0, patience=0)  # the defaults, not FAST's
        robot.uses_activity = privileged
        logs[privileged] = robot.schedule()
    assert logs == {False: (120, 15, 0), True: (200, 30, 8)}
    robot = make("slatepro", periodic, max_epochs=2, patience=1, lr_patience=0)
    robot.uses_activity = True
    assert robot.schedule() == (2, 1, 0)  # explicit values win
    feed_training_days(robot, periodic, periodic.days[:6], privileged=True)
    assert robot.train_pending()
    log = robot.train_log[-1]
    assert (log["max_epochs"], log["patience"], log["lr_patience"], log["epochs"]) == (2, 1, 0, 2)


def test_slatepro_direct_encoder_layer_call_matches_the_layer_bit_for_bit(trained):
    """The roll-outs call the predictor layer's fused kernel directly; it must be what the layer computes."""
    from initiative.robots.slatepro import encoder_layer

    net = trained["slatepro"].net
    layer = net.predictor.layers[0]
    net.eval()
    gen = torch.Generator().manual_seed(0)
    for L in (1, 7, 40):
        x = torch.randn(2, L, layer.self_attn.embed_dim, generator=gen)
        mask = torch.triu(torch.full((L, L), float("-inf")), diagonal=1)
        with torch.no_grad():
            want = layer(x, src_mask=mask, is_causal=True)
        with torch.inference_mode():
            got = encoder_layer(layer, x, mask)
        assert torch.equal(got, want)
    # with autograd on (training) the call goes through the layer itself
    x = torch.randn(1, 5, layer.self_attn.embed_dim, generator=gen, requires_grad=True)
    mask = torch.triu(torch.full((5, 5), float("-inf")), diagonal=1)
    out = encoder_layer(layer, x, mask)
    assert out.requires_grad and torch.equal(out, layer(x, src_mask=mask, is_causal=True))


def test_encoder_layer_respects_a_disabled_fast_path(trained, monkeypatch):
    """``torch.backends.mha.set_fastpath_enabled(False)`` keeps roll-outs off the fused kernel too."""
    from initiative.robots.slatepro import encoder_layer

    layer = trained["slatepro"].net.predictor.layers[0]
    layer.eval()

    def fused(*args, **kwargs):
        raise AssertionError("the fused kernel was called with the fast path disabled")

    monkeypatch.setattr(torch, "_transformer_encoder_layer_fwd", fused)
    x = torch.randn(1, 4, layer.self_attn.embed_dim)
    mask = torch.triu(torch.full((4, 4), float("-inf")), diagonal=1)
    was = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)
    try:
        with torch.inference_mode():
            got = encoder_layer(layer, x, mask)
    finally:
        torch.backends.mha.set_fastpath_enabled(was)
    assert got.shape == x.shape
    with torch.inference_mode(), pytest.raises(AssertionError, match="fused kernel"):
        encoder_layer(layer, x, mask)  # with the fast path on, the direct call is what runs


def test_graph_space_add_reports_growth_and_rejects_unknown_nodes(periodic):
    from initiative.robots.graphnet import GraphSpace

    sp = GraphSpace(periodic.info)
    start = [set(c) for c in sp.cands]
    arr = np.array([[periodic.info.initial_arrangement[o] for o in sp.objects]])
    assert not sp.add(arr) and not sp.add(np.repeat(arr, 3, axis=0))  # nothing new
    pairs = sp.pairs
    desk = node_id(periodic, "desk")
    i = sp.objects.index(node_id(periodic, "bowl"))
    moved = arr.copy()
    moved[0, i] = desk
    assert sp.add(np.concatenate([arr, moved]))
    assert sp.cands[i] == start[i] | {sp.index[desk]} and sp.pairs is not pairs  # the pair list is rebuilt
    assert all(sp.cands[j] == start[j] for j in range(sp.O) if j != i)
    assert not sp.add(moved)
    with pytest.raises(ValueError, match="unknown node id"):
        sp.add(np.full_like(arr, 424242))
    with pytest.raises(ValueError, match="outside"):
        sp.restore([[sp.N]] + [[]] * (sp.O - 1))


def test_slatepro_trains_after_roll_outs_that_grew_its_candidates(periodic):
    """Roll-outs run in inference mode; a candidate set grown there (the pair list rebuilt inside a
    roll-out) must still serve a later retraining, which needs autograd on those tensors."""
    robot = make("slatepro", periodic, max_epochs=2, patience=2)
    feed_training_days(robot, periodic, periodic.days[:3])
    assert robot.train_pending()
    world = World(periodic)
    robot.start_day(20, world.arrangement)
    world.apply(node_id(periodic, "book"), node_id(periodic, "cupboard"))  # a place never seen for the book
    robot.observe(periodic.day_start, ())
    view = View(periodic.day_start + 10, 20, world.arrangement, periodic.info, ())
    grew = robot.space._pairs
    robot.predict(view.t, view, 3)
    assert robot.space._pairs is not grew  # rebuilt inside the roll-out
    robot.fit(robot.traces, warm=True)  # raises if an inference-mode tensor reached autograd
    assert robot.train_log[-1]["warm"]


def test_decoder_reuses_its_pair_features_only_while_weights_and_pairs_are_unchanged(periodic):
    """Without autograd the decoder keeps its pair input features; a weight update, a loaded state or
    a grown pair list must each give the figures of a fresh computation."""
    from initiative.robots.graphnet import GraphSpace, GraphTranslator

    torch.manual_seed(0)
    sp = GraphSpace(periodic.info)
    seen = np.array([[periodic.info.initial_arrangement[o] for o in sp.objects]] * 2)
    for k, o in enumerate(sp.objects):  # a second place for each object, so that its softmax has a choice
        seen[1, k] = node_id(periodic, "sink" if o != node_id(periodic, "book") else "desk")
    sp.add(seen)
    dec, other = GraphTranslator(sp.n_feat), GraphTranslator(sp.n_feat)
    ctx = torch.randn(1, 16)

    def both():
        e = sp.one_hot(sp.to_index(np.array([[periodic.info.initial_arrangement[o] for o in sp.objects]])))
        with torch.inference_mode():
            cached = dec(sp, ctx, e)
        fresh = dec(sp, ctx, e)  # autograd on: never cached
        return cached, fresh.detach()

    before, fresh = both()
    assert torch.equal(before, fresh) and dec._pre_cache is None  # a grad-mode call drops the cache
    with torch.no_grad():
        dec(sp, ctx, sp.one_hot(sp.to_index(np.array([[periodic.info.initial_arrangement[o]
                                                           for o in sp.objects]]))))
    assert dec._pre_cache is not None
    opt = torch.optim.SGD(dec.parameters(), lr=0.5)
    dec.child.weight.grad = torch.ones_like(dec.child.weight)
    opt.step()  # an in-place update of one of the cached features' weights
    cached, fresh = both()
    assert torch.equal(cached, fresh) and not torch.equal(cached, before)  # the update reached the figures
    dec.load_state_dict(other.state_dict())
    cached, fresh = both()
    assert torch.equal(cached, fresh)
    i = sp.objects.index(node_id(periodic, "bowl"))
    grown = np.array([[periodic.info.initial_arrangement[o] for o in sp.objects]])
    grown[0, i] = node_id(periodic, "desk")
    assert sp.add(grown)
    cached, fresh = both()
    assert torch.equal(cached, fresh) and cached.shape[-1] == len(sp.pairs.obj_of_pair)


@pytest.mark.parametrize("steered", [False, True])
def test_decoder_importance_pass_sees_the_latent_only_with_importance_context(periodic, steered):
    """``importance_context=true`` (SLaTe-PRO's decoder) lets the latent steer the edge-importance
    pass; the default computes that pass from the arrangement alone. With the last layer's context
    weights zeroed, two latents decode alike exactly when the importance pass ignores them."""
    robot = make("slatepro", periodic, importance_context=steered, max_epochs=1)
    feed_training_days(robot, periodic, periodic.days[:3])
    assert robot.train_pending()
    dec, sp = robot.net.decoder, robot.space
    assert dec.importance_context is steered
    with torch.no_grad():
        dec.score.ctx.weight.zero_()
        dec.imp.ctx.weight.normal_(std=5.0)
        e = sp.one_hot(sp.to_index(np.array([[periodic.info.initial_arrangement[o] for o in sp.objects]])))
        a = dec(sp, torch.randn(1, 16), e)
        b = dec(sp, torch.randn(1, 16), e)
    assert torch.equal(a, b) is not steered


def test_importance_context_is_part_of_a_checkpoints_architecture(periodic, tmp_path):
    """A model trained with the latent in its importance pass is refused by a robot without it (the
    weights would load, the function would differ); a checkpoint from before the option existed was
    trained without it and still loads into a default robot."""
    ckpt = tmp_path / "imp.pt"
    robot = make("slatepro", periodic, importance_context=True, max_epochs=1, save=str(ckpt))
    feed_training_days(robot, periodic, periodic.days[:3])
    assert robot.train_pending() and ckpt.is_file()
    with pytest.raises(UsageError, match="importance_context=True"):
        make("slatepro", periodic).load_checkpoint(ckpt)
    state = torch.load(ckpt, weights_only=True)
    del state["architecture"]["importance_context"]  # as written before the option existed
    old = tmp_path / "old.pt"
    torch.save(state, old)
    make("slatepro", periodic).load_checkpoint(old)
    with pytest.raises(UsageError, match="importance_context=False"):
        make("slatepro", periodic, importance_context=True).load_checkpoint(old)
