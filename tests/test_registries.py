"""One name list per kind: every registered baseline, model, reward term and metric is usable
from the config and shows up wherever its kind is read, with nothing else to edit."""

from pathlib import Path

import pytest
import torch

from covrl.baselines import BASELINES
from covrl.config import CONF_DIR
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.envs.rewards import REWARD_TERMS, TERMS, Signals, reward_terms
from covrl.evaluation.rollout import evaluate
from covrl.learning.loop import episode_metrics
from covrl.learning.models import MODELS
from covrl.learning.policy import make_actor
from covrl.metrics import METRICS


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_every_baseline_has_its_yaml_and_is_scored_from_the_config(name, tiny_cfg):
    assert (Path(CONF_DIR) / "baseline" / f"{name}.yaml").is_file()
    cfg = tiny_cfg(f"baseline={name}", name="baseline")
    assert cfg.baseline.name == name
    params = {k: v for k, v in cfg.baseline.items() if k != "name"}
    controller = BASELINES[name].build(CoverageEnv(num_envs=1, **env_kwargs(cfg.env)), **params)
    result = evaluate(controller, cfg.env, cfg.eval, progress=False)
    assert 0 <= result["mean_awareness"] <= 1


def test_the_yaml_folders_hold_only_registered_names():
    """A YAML without its registration (or a registration whose YAML went) is caught."""
    for group, registry in (("baseline", BASELINES), ("model", MODELS)):
        assert {p.stem for p in (Path(CONF_DIR) / group).glob("*.yaml")} == set(registry), group


# the env outputs a model reads beyond the paper's (a model's YAML cannot set env keys)
ENV_FOR = {"gnn": ("env.view_radius=1", "env.coarse_size=3")}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_model_builds_an_actor_from_its_yaml(name, tiny_cfg):
    cfg = tiny_cfg(f"model={name}", *ENV_FOR.get(name, ()))
    assert cfg.model.name == name
    env = CoverageEnv(num_envs=2, **env_kwargs(cfg.env))
    td = make_actor(env, cfg.model, "cpu")(env.reset())
    assert td["agents", "action"].shape == (2, cfg.env.n_agents)


def test_every_reward_term_is_in_the_reward_the_env_info_and_the_training_log(tiny_cfg):
    env = CoverageEnv(num_envs=2, **env_kwargs(tiny_cfg().env))
    data = env.rollout(4, break_when_any_done=False)
    info = data["next", "agents", "info"]
    assert sorted(info.keys()) == sorted(TERMS) == sorted(REWARD_TERMS)
    total = sum(info[k] for k in TERMS)
    torch.testing.assert_close(total, data["next", "agents", "reward"])
    logged = episode_metrics(data)
    assert {f"reward_terms/{k}" for k in TERMS} <= set(logged)


def test_a_term_is_paid_only_to_working_agents():
    p = CoverageEnv(n_agents=2, compile=False).params
    ones = torch.ones(1, 2)
    signals = Signals(ones, ones, ones, torch.tensor([False]), ones.bool(), ones.bool(),
                      torch.zeros(1, 2, 2, dtype=torch.long), torch.tensor([[True, False]]))
    terms = reward_terms(p, signals)
    assert terms["connectivity"].tolist() == [[-p.h_D, 0.0]]
    assert terms["awareness_gain"].tolist() == [[p.h_A, 0.0]]


def test_every_metric_is_in_the_evaluations_results(tiny_cfgs):
    env_cfg, eval_cfg = tiny_cfgs
    controller = BASELINES["random"].build(CoverageEnv(num_envs=1, **env_kwargs(env_cfg)))
    result = evaluate(controller, env_cfg, eval_cfg, progress=False)
    for name, metric in METRICS.items():
        assert name in result and len(result["per_episode"][name]) == eval_cfg.episodes, name
        assert metric.table in ("table1", "extra") and metric.digits >= 0
