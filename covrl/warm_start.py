"""Imitation before PPO (``train.warm_start=<baseline>``): the actor first learns to pick
the moves a non-learned controller picks, then PPO trains it as usual.

DAgger (Ross, Gordon and Bagnell, AISTATS 2011): in round 0 the controller drives
``train.warm_start_episodes`` episodes of the training configuration (envs of their own,
seeded apart from training and evaluation); in each of ``train.warm_start_rounds - 1`` more
rounds the actor drives (its most likely moves) as many episodes while the controller says
what it would have done. The actor is fitted by maximum likelihood on all the (input,
controller's move) pairs so far, for ``train.warm_start_epochs`` epochs of minibatches of
``train.minibatch_size`` frames at ``train.lr``, after every round. One round is plain
behaviour cloning, whose errors compound on the states it never saw the controller in.

The actor sees, as always, only its own inputs (``model.inputs`` and the shield's mask); the
controller may read more (greedy reads every position). A move the shield forbids (the
controllers' connectivity rules differ from the shield's) is left out. Then, for the first
``train.warm_start_critic_iterations`` PPO iterations, only the critic learns, so that the
imitated policy is not moved by the advantages of an untrained critic.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from covrl.config import env_kwargs
from covrl.envs import CoverageEnv
from covrl.envs.grid import HOLD
from covrl.envs.shield import MASK
from covrl.models import ACTION, make_optimizer

SEED_OFFSET = 1_000_003  # the controller's episodes start from other initial conditions
TEACHER = ("agents", "teacher_action")


class Labelled(TensorDictModuleBase):
    """``driver`` acts; ``teacher``'s move on the same input is kept under ``TEACHER``."""

    def __init__(self, teacher, driver):
        super().__init__()
        self.teacher, self.driver = teacher, driver
        self.in_keys = [*teacher.in_keys, *driver.in_keys]
        self.out_keys = [ACTION, TEACHER]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        td.set(TEACHER, self.teacher(td).get(ACTION).clone())
        return self.driver(td) if self.driver is not self.teacher else td


def teacher_rollouts(cfg, actor, device, driver=None) -> TensorDictBase:
    """The actor's inputs and the controller's moves over ``train.warm_start_episodes``
    episodes driven by ``driver`` (None: the controller), flat ``[frames]`` with the agent
    dim inside; the controller's moves under ``ACTION``."""
    from covrl.baselines import BASELINES  # the baselines build on the env, as this does

    name, episodes = cfg.train.warm_start, cfg.train.warm_start_episodes
    if name not in BASELINES:
        raise ValueError(f"train.warm_start={name!r} is not allowed: train.warm_start must be "
                         f"null or one of {tuple(BASELINES)}")
    b = min(cfg.train.num_envs, episodes)
    env = CoverageEnv(num_envs=b, seed=cfg.train.seed + SEED_OFFSET, device=device,
                      **env_kwargs(cfg.env))
    teacher = BASELINES[name](env)
    policy = Labelled(teacher, teacher if driver is None else driver)
    batches = []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(-(-episodes // b)):
            rollout = env.rollout(cfg.env.max_steps, policy, break_when_any_done=False)
            frames = rollout.select(*actor.in_keys, TEACHER).reshape(-1)
            batches.append(frames.rename_key_(TEACHER, ACTION))
    return torch.cat(batches)[: episodes * cfg.env.max_steps]


def clone(actor, cfg, device) -> dict[str, float]:
    """DAgger: fit ``actor`` to the controller's moves, round after round; returns the last
    fit's mean loss and the fraction of allowed controller moves the actor's most likely
    move matches on all the states seen."""
    seen = []
    for r in range(cfg.train.warm_start_rounds):
        seen.append(teacher_rollouts(cfg, actor, device, driver=None if r == 0 else actor))
        stats = fit(actor, torch.cat(seen), cfg, device)
    return stats


def fit(actor, data: TensorDictBase, cfg, device) -> dict[str, float]:
    """Maximum likelihood of the controller's allowed moves."""
    action = data.get(ACTION)
    allowed = torch.ones_like(action, dtype=torch.bool)
    if MASK in data.keys(True):
        allowed = data.get(MASK).gather(-1, action.unsqueeze(-1)).squeeze(-1)
        data.set(ACTION, torch.where(allowed, action, HOLD))  # any allowed move; weight 0
    optim = make_optimizer(actor.parameters(), cfg.train.lr)
    size = min(cfg.train.minibatch_size, data.shape[0])
    for _ in range(cfg.train.warm_start_epochs):
        losses = []
        for index in torch.randperm(data.shape[0], device=device).split(size):
            batch = data[index]
            log_prob = actor.get_dist(batch).log_prob(batch.get(ACTION))
            keep = allowed[index].float()
            loss = -(log_prob * keep).sum() / keep.sum().clamp_min(1.0)
            optim.zero_grad()
            loss.backward()
            optim.step()
            losses.append(loss.detach())
    with torch.no_grad():
        mode = actor.get_dist(data).probs.argmax(-1)
    match = ((mode == data.get(ACTION)) & allowed).float().sum() / allowed.float().sum()
    return {"warm_start/loss": float(torch.stack(losses).mean()),
            "warm_start/agreement": float(match)}
