"""Checkpoint selection: the best-scoring actor on validation start states is the run's."""

import json

import pytest
import torch
from omegaconf import OmegaConf

from covrl.config import validate
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.evaluation.rollout import evaluate, make_eval_env
from covrl.learning import selection as select
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint
from covrl.learning.loop import iterations, train
from covrl.learning.models.gnn import retarget
from covrl.learning.policy import RolloutPolicy, make_actor
from covrl.learning.selection import Selection


def tiny_selection(tiny_cfg, *overrides):
    cfg = tiny_cfg("train.select_every=1", *overrides)
    env = CoverageEnv(num_envs=1, **env_kwargs(cfg.env, compile=False))
    actor = make_actor(env, cfg.model, "cpu")
    return cfg, actor, Selection(cfg, actor, "cpu", iterations(cfg.train), compile=False)


def test_the_best_score_keeps_its_weights_and_apply_loads_them(tiny_cfg, monkeypatch):
    cfg, actor, selection = tiny_selection(tiny_cfg)
    scores = iter([0.5, 0.7, 0.6])
    monkeypatch.setattr(select, "summarise", lambda *a: {"mean_awareness": next(scores)})
    weights = []
    for iteration in (1, 2, 3):
        with torch.no_grad():
            for p in actor.parameters():
                p.fill_(iteration)  # tag the weights of each iteration
        weights.append({k: v.clone() for k, v in actor.state_dict().items()})
        selection(iteration)
    assert selection.history == [(1, 0.5), (2, 0.7), (3, 0.6)]
    assert selection.summary()["selected_iteration"] == 2
    selection.apply()
    assert all(torch.equal(actor.state_dict()[k], weights[1][k]) for k in weights[1])


def test_a_score_is_the_evaluation_of_the_actor_on_the_validation_start_states(tiny_cfg):
    """The same number ``evaluate`` gives with ``select_seed`` and ``select_episodes`` as the
    evaluation's, whatever was scored before: every score starts from the same states."""
    cfg, actor, selection = tiny_selection(tiny_cfg, "train.select_episodes=3",
                                           "train.select_seed=7")
    first, again = selection(1), selection(2)
    validation_cfg = cfg.eval.copy()
    validation_cfg.update(episodes=3, seed=7)
    expected = evaluate(RolloutPolicy(actor.eval()), cfg.env, validation_cfg, "cpu",
                        progress=False)["mean_awareness"]
    assert first == again == pytest.approx(expected, abs=1e-6)
    # and they are not the evaluation's start states
    validation = selection.envs[0].reset()["agents", "position"]
    evaluation = make_eval_env(cfg.env, cfg.eval).reset()["agents", "position"]
    assert not torch.equal(validation[:2], evaluation[:2])


def test_a_run_reports_and_evaluates_the_actor_it_selected(tmp_path, tiny_cfg):
    cfg = tiny_cfg("train.select_every=1", "train.episodes=12", "logger=csv")  # 3 iterations
    result = train(cfg, tmp_path)
    logged = tmp_path / "logs" / "train" / "scalars" / "validation"
    assert [f.name for f in logged.iterdir()] == ["mean_awareness.csv"]
    scores = [score for _, score in result["validation_awareness"]]
    assert [i for i, _ in result["validation_awareness"]] == [1, 2, 3]
    assert result["selected_validation_awareness"] == max(scores)
    assert scores[result["selected_iteration"] - 1] == max(scores)
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    actor, run_cfg = policy_from_checkpoint(saved)
    best = saved["selection"]["best"]["actor"]
    assert all(torch.equal(actor.state_dict()[k], best[k]) for k in best)
    # covrl-evaluate of the checkpoint gives the run's own evaluation
    again = evaluate(RolloutPolicy(actor), run_cfg.env, run_cfg.eval, "cpu", progress=False)
    assert again["mean_awareness"] == pytest.approx(result["mean_awareness"], abs=1e-6)
    assert json.loads((tmp_path / "results.json").read_text())["selected_iteration"] == \
        result["selected_iteration"]


def test_without_selection_nothing_is_scored_and_the_last_actor_is_the_runs(tmp_path,
                                                                           tiny_cfg):
    result = train(tiny_cfg(), tmp_path)
    assert "selected_iteration" not in result
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert saved["selection"]["best"] is None
    actor, _ = policy_from_checkpoint(saved)
    assert all(torch.equal(actor.state_dict()[k], saved["actor"][k]) for k in saved["actor"])


def test_a_resumed_run_keeps_the_scores_of_the_first(tmp_path, tiny_cfg):
    train(tiny_cfg("train.select_every=1", "train.episodes=8"), tmp_path / "a")
    ckpt = tmp_path / "a" / "checkpoints" / "last.pt"
    first = load_checkpoint(ckpt)["selection"]["history"]
    resumed = train(tiny_cfg("train.select_every=1", "train.episodes=16",
                             f"train.resume={ckpt}"), tmp_path / "b")
    history = [tuple(h) for h in resumed["validation_awareness"]]
    assert history[:2] == [tuple(h) for h in first] and [i for i, _ in history] == [1, 2, 3, 4]


def test_the_validation_seed_must_not_be_the_evaluations(tiny_cfg):
    with pytest.raises(ValueError, match=r"train\.select_seed"):
        validate(tiny_cfg("train.select_every=5", "train.select_seed=1000", "eval.seed=1000"))
    validate(tiny_cfg("train.select_seed=1000", "eval.seed=1000"))  # selection off: no matter
    with pytest.raises(ValueError, match=r"train\.select_every"):
        validate(tiny_cfg("train.select_every=-1"))


def test_over_configurations_the_score_is_the_mean_gain_over_the_first_scored(tiny_cfg,
                                                                             monkeypatch):
    """Two tasks, awareness near 0.4 in one and 0.8 in the other: each weighs by its ratio
    to the first score's, so +10 % in the low one beats +0.05 absolute in the high one."""
    cfg = tiny_cfg("train.select_every=1")
    env = CoverageEnv(num_envs=1, **env_kwargs(cfg.env, compile=False))
    actor = make_actor(env, cfg.model, "cpu")
    tasks = [cfg.env, OmegaConf.merge(cfg.env, {"sensing_radius": 1.0})]
    selection = Selection(cfg, actor, "cpu", 3, compile=False, tasks=tasks)
    assert [e.params.sensing_radius for e in selection.envs] == \
        [cfg.env.sensing_radius, 1.0]
    scores = iter([0.4, 0.8, 0.44, 0.8, 0.4, 0.85])  # iteration 1, 2, 3; task 0 then 1
    monkeypatch.setattr(select, "summarise", lambda *a: {"mean_awareness": next(scores)})
    for iteration in (1, 2, 3):
        selection(iteration)
    assert [i for i, _ in selection.history] == [1, 2, 3]
    assert [s for _, s in selection.history] == pytest.approx([1.0, 1.05, 0.5 + 0.85 / 1.6])
    summary = selection.summary()
    assert summary["selected_iteration"] == 2
    assert summary["validation_awareness_by_task"] == [[1, 0.4, 0.8], [2, 0.44, 0.8],
                                                       [3, 0.4, 0.85]]
    restored = Selection(cfg, actor, "cpu", 3, compile=False, tasks=tasks)
    restored.load_state_dict(selection.state_dict())  # a resumed run normalises as before
    scores = iter([0.48, 0.8])
    assert restored(4) == pytest.approx(1.1)
    other = Selection(cfg, actor, "cpu", 3, compile=False)  # one configuration, not two
    other.load_state_dict(selection.state_dict())
    scores = iter([0.5])
    with pytest.raises(ValueError, match="train.resume"):
        other(5)


def test_a_run_over_configurations_scores_each_and_reports_them(tmp_path, tiny_cfg):
    cfg = tiny_cfg("model=gnn", "model.hidden=16", "model.num_cells=[16]", "env.view_radius=1",
                   "env.coarse_size=3", "env.shield=true", "train.select_every=1",
                   "train.select_episodes=2", "train.episodes=8", "logger=csv",
                   "train.configs=[{n_agents: 2, sensing_radius: 2.5},"
                   "{sensing_radius: 1.0, grid_size: [7, 5]}]")
    result = train(cfg, tmp_path)
    logged = tmp_path / "logs" / "train" / "scalars" / "validation"
    assert [f.name for f in logged.iterdir()] == ["score.csv"]
    by_task = result["validation_awareness_by_task"]
    assert [row[0] for row in by_task] == [1, 2] and all(len(row) == 3 for row in by_task)
    scores = [s for _, s in result["validation_score"]]
    assert scores[0] == 1.0 and result["selected_validation_score"] == max(scores)
    assert scores[1] == pytest.approx((by_task[1][1] / by_task[0][1]
                                       + by_task[1][2] / by_task[0][2]) / 2)
    # each task is the configuration's, scored on the validation start states
    actor, _ = policy_from_checkpoint(load_checkpoint(tmp_path / "checkpoints" / "last.pt"))
    task = OmegaConf.merge(cfg.env, cfg.train.configs[1])
    validation = OmegaConf.merge(cfg.eval, {"episodes": 2, "seed": cfg.train.select_seed})
    retarget(actor, make_eval_env(task, validation))  # its constants: the configuration's
    again = evaluate(RolloutPolicy(actor), task, validation, "cpu", progress=False)
    assert again["mean_awareness"] == pytest.approx(
        by_task[result["selected_iteration"] - 1][2], abs=1e-6)
