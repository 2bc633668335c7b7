"""The policy shipped in the package, and how it is written."""

import pytest
import torch
from omegaconf import OmegaConf

from covrl.envs.shield import MASK
from covrl.learning import pretrained
from covrl.learning.checkpoint import PRETRAINED, load_checkpoint, policy_for, save_checkpoint
from covrl.learning.policy import ACTION, make_actor

GNN = ("model=gnn", "model.hidden=16", "model.num_cells=[16]", "env.view_radius=1",
       "env.coarse_size=3", "env.shield=true")


def test_the_shipped_policy_is_small_learned_and_runs_any_team_on_any_grid():
    shipped = load_checkpoint("pretrained")
    assert PRETRAINED.stat().st_size <= pretrained.MAX_BYTES
    assert all(v.dtype == torch.float16 for v in shipped["actor"].values()
               if v.is_floating_point())
    assert shipped["config"]["model"]["prior"] is None  # no hand-written controller
    from covrl.analysis.methods import match_recipe
    assert match_recipe(shipped["config"]).recipe == shipped["about"]["recipe"] == \
        shipped["config"]["recipe"]  # a frozen recipe's policy, labelled so
    assert {"trained_env", "source", "scored"} <= set(shipped["about"])
    env = pretrained.pretrained_env(num_envs=2, n_agents=7, grid_size=(20, 24))
    assert env.n_agents == 7 and env.params.grid_size == (20, 24)
    data = env.rollout(3, policy_for(env, "pretrained"))
    assert data[ACTION].shape == (2, 3, 7)
    assert data[MASK].gather(-1, data[ACTION].unsqueeze(-1)).all()  # the shield's moves


def test_the_shipped_policy_drives_the_pettingzoo_env():
    pytest.importorskip("pettingzoo")
    from covrl.envs.pettingzoo_env import CoverageParallelEnv

    env = CoverageParallelEnv(seed=0, **pretrained.env_options(n_agents=3, max_steps=4))
    env.reset()
    policy = policy_for(env.env, "pretrained")
    steps = 0
    while env.agents:
        moves = env.act(policy)
        assert set(moves) == set(env.agents) and all(0 <= m < 5 for m in moves.values())
        env.step(moves)
        steps += 1
    assert steps == 4


def test_export_halves_the_weights_records_the_fixed_case_and_refuses_a_large_file(
        tmp_path, tiny_cfg, monkeypatch):
    from covrl.envs import CoverageEnv
    from covrl.envs.coverage import env_kwargs

    cfg = tiny_cfg(*GNN)
    actor = make_actor(CoverageEnv(**env_kwargs(cfg.env)), cfg.model, "cpu")
    run = tmp_path / "run" / "checkpoints" / "last.pt"
    run.parent.mkdir(parents=True)
    save_checkpoint(run, actor=actor.state_dict(), frames=12,
                    config=OmegaConf.to_container(cfg, resolve=True))
    out = tmp_path / "pretrained.pt"
    about = pretrained.export(run, out)
    shipped = load_checkpoint(out)
    for key, value in actor.state_dict().items():
        assert torch.equal(shipped["actor"][key], value.half())
    assert about["about"]["frames"] == 12 and about["about"]["train_seed"] == cfg.train.seed
    assert about["about"]["recipe"] == cfg.recipe
    recorded = shipped["check"]["mean_awareness"]
    assert 0 < recorded <= 1 and recorded == pytest.approx(pretrained._score(shipped))
    monkeypatch.setattr(pretrained, "PRETRAINED", out)
    assert pretrained.check() == pytest.approx(recorded)
    monkeypatch.setattr(pretrained, "MAX_BYTES", 1000)
    with pytest.raises(ValueError, match="bytes"):
        pretrained.export(run, tmp_path / "big.pt")
    assert not (tmp_path / "big.pt").exists() and not list(tmp_path.glob("*.tmp"))
