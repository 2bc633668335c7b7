"""Imitation before reinforcement: DAgger (Ross et al. 2011) with the centralised rollout
teacher (:mod:`covrl.baselines.teacher`) labelling the states the student visits.

Round k runs one episode in each of ``train.num_envs`` envs. At every step, in every env, the
teacher labels the state with its joint move, and the move taken is the teacher's with chance
``train.dagger_beta ** k``, the student's otherwise (round 0: the teacher's own
demonstrations, behaviour cloning). The labelled states of every round so far are kept, and
after each round the actor learns them again for ``train.dagger_epochs`` passes: the cross
entropy of its (shield-masked) logits against each working agent's label.

Every step of these episodes is an env step of the run (``frames``); the teacher's internal
look-ahead is compute, reported as its seconds per labelled state. The student acts as the
evaluation runs it (its most likely allowed move). No controller is consulted at run time:
the teacher only labels.
"""

from __future__ import annotations

import time

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from covrl.baselines.teacher import RolloutTeacher
from covrl.envs.shield import MASK
from covrl.learning.policy import ACTION, ALIVE, RolloutPolicy

LABEL = ("agents", "label")


def labelled_round(env, policy: RolloutPolicy, teacher: RolloutTeacher, beta: float,
                   keys: list, bar=None) -> tuple[TensorDictBase, dict]:
    """One episode in each of ``env``'s envs, the teacher driving each step with chance
    ``beta``: every state's ``keys`` (what the actor reads) with the teacher's move under
    ``LABEL``, ``[B * T]``; and the round's numbers (the student's agreement with the
    teacher, the episodes' mean Z, the teacher's seconds per labelled state)."""
    td = env.reset()
    frames, agree, mean_z, labelling = [], [], [], 0.0
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(env.params.max_steps):
            tick = time.perf_counter()
            label = teacher(td).get(ACTION)  # it reads the state, and writes only the action
            labelling += time.perf_counter() - tick
            own = policy(td.select(*policy.in_keys)).get(ACTION)  # writes into the selection
            agree.append((own == label).float().mean())
            frames.append(td.select(*keys).set(LABEL, label))
            drive = torch.rand(label.shape[0], 1, device=label.device) < beta
            td = env.step_mdp(env.step(td.set(ACTION, torch.where(drive, label, own))))
            mean_z.append(td.get(("agents", "mean_z")).mean())
            if bar is not None:
                bar.update(label.shape[0])
    data = torch.stack(frames, 1).reshape(-1)
    states = data.numel()
    return data, {"dagger/agreement": float(torch.stack(agree).mean()),
                  "dagger/mean_Z": float(torch.stack(mean_z).mean()),
                  "dagger/teacher_seconds_per_state": labelling / states}


def imitation_loss(actor, batch: TensorDictBase) -> torch.Tensor:
    """The mean cross entropy of the actor's logits (the moves the shield bars left out)
    against the teacher's labels, over the working agents."""
    logits = actor[0](batch.copy()).get(("agents", "logits"))
    mask = batch.get(MASK, None)
    if mask is not None:
        logits = logits.masked_fill(~mask, -1e9)
    label = batch.get(LABEL)
    loss = torch.nn.functional.cross_entropy(logits.flatten(0, -2), label.flatten(),
                                             reduction="none").view(label.shape)
    alive = batch.get(ALIVE)[..., 0]
    return (loss * alive).sum() / alive.sum().clamp_min(1)


def fit(actor, optim, data: TensorDictBase, train_cfg) -> float:
    """``train.dagger_epochs`` passes over ``data`` in random minibatches of
    ``train.minibatch_size`` states; the mean loss of the last pass."""
    size = min(train_cfg.minibatch_size, data.numel())
    losses = []
    for epoch in range(train_cfg.dagger_epochs):
        for index in torch.randperm(data.numel(), device=data.device).split(size):
            loss = imitation_loss(actor, data[index])
            loss.backward()
            torch.nn.utils.clip_grad_norm_(actor.parameters(), train_cfg.max_grad_norm)
            optim.step()
            optim.zero_grad()
            if epoch == train_cfg.dagger_epochs - 1:
                losses.append(loss.detach())
    return float(torch.stack(losses).mean())


def dagger(env, actor, train_cfg, logger) -> tuple[int, dict]:
    """``train.dagger_iterations`` rounds of DAgger on ``env`` (which outputs the maps the
    teacher reads: ``z`` and ``awareness``); returns the env steps taken (frames) and the
    teacher's mean seconds per labelled state, for ``results.json``."""
    teacher = RolloutTeacher(env, horizon=train_cfg.teacher_horizon,
                             bases=list(train_cfg.teacher_bases))
    policy = RolloutPolicy(actor)  # eager: the teacher's look-ahead is the round's cost
    keys = list(dict.fromkeys([*actor.in_keys, ALIVE]))
    optim = torch.optim.Adam(actor.parameters(), lr=train_cfg.lr)
    rounds = train_cfg.dagger_iterations
    total = rounds * env.batch_size[0] * env.params.max_steps
    dataset, frames, seconds = [], 0, []
    bar = tqdm(total=total, unit="frame", desc="dagger")
    for k in range(rounds):
        data, metrics = labelled_round(env, policy, teacher, train_cfg.dagger_beta ** k, keys,
                                       bar)
        dataset.append(data)
        frames += data.numel()
        seconds.append(metrics["dagger/teacher_seconds_per_state"])
        metrics["dagger/loss"] = fit(actor, optim, torch.cat(dataset), train_cfg)
        for key, value in metrics.items():
            logger.log_scalar(key, value, step=frames)
        bar.set_postfix(agree=f"{metrics['dagger/agreement']:.2f}",
                        Z=f"{metrics['dagger/mean_Z']:.3f}", loss=f"{metrics['dagger/loss']:.3f}")
    bar.close()
    return frames, {"labelled_states": frames,
                    "teacher_seconds_per_state": sum(seconds) / max(len(seconds), 1)}
