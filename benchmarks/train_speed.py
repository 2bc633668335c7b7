"""Training speed against its floors, for the paper recipe and the project's best
(``recipe=covrl``, which is ``tree_residual_mappo_v1``; ``--recipes paper tree_residual_ippo_v1``
for IPPO's).

For each recipe and N (30x30, sigma = 5, R = 15 unless overridden) it times a few iterations
of the training loop (``covrl.learning.loop``'s collector, GAE and PPO update, after one warm-up
iteration) and, in the same run, two floors:

- **env floor**: the training's env alone (``covrl.learning.collectors.make_train_env``: same
  B, same compiled-or-not step, same outputs), stepped as many times with random actions, no policy;
- **network floor**: the same network passes on random tensors of the same shapes, with no
  TorchRL around them: the actor's forward at every step (B envs), the critic's forward on
  the batch and on the next states of its last steps (GAE), then ``epochs`` x minibatches
  of actor and critic forward and backward with an Adam step.

Each floor is the fastest of three repeats; the training is timed once, over
``--iterations`` iterations.

It prints frames/s of each, the ratio training time / (env floor + network floor), and the
projected wall time of 500 episodes. Asserts nothing.

    .venv/bin/python benchmarks/train_speed.py [--agents 4] [--recipes paper covrl]
        [algo=mappo]
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import torch
from tensordict.nn import TensorDictModule

from covrl.config import compose_config
from covrl.learning.algorithms import StateValues, make_critic, make_loss, make_optimizer
from covrl.learning.collectors import make_collector, make_train_env
from covrl.learning.loop import ppo_update
from covrl.learning.models.mlp import OnInputs
from covrl.learning.policy import RolloutPolicy, make_actor
from covrl.runs import start

FLOOR_REPEATS = 3


def inner_net(env, module: TensorDictModule) -> tuple[torch.nn.Module, list[torch.Size]]:
    """The network of ``module`` and the per-frame shapes of what it reads (``[N, ...]`` of
    an agent's key, ``[F]`` of the global state)."""
    wrapper = next(m for m in module.modules()
                   if isinstance(m, TensorDictModule)
                   and isinstance(m.module, (OnInputs, StateValues)))
    return wrapper.module, [env.observation_spec[k].shape[1:] for k in wrapper.in_keys]


def time_training(cfg, iterations: int) -> tuple[float, object, object, object]:
    """Seconds of ``iterations`` training iterations after a warm-up one."""
    torch.manual_seed(0)
    env = make_train_env(cfg)
    actor = make_actor(env, cfg.model, "cpu")
    critic = make_critic(env, cfg.model, cfg.algo, "cpu")
    loss_module = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
    optim = make_optimizer(loss_module.parameters(), cfg.train.lr)
    batch = cfg.train.num_envs * cfg.env.max_steps
    policy = RolloutPolicy(actor, compile=env.step_compiled)
    collector = make_collector(env, policy, batch, batch * (iterations + 1), "cpu")
    seconds, tick = 0.0, time.perf_counter()
    for i, data in enumerate(collector):
        ppo_update(loss_module, optim, data, cfg.train)
        collector.update_policy_weights_()
        now = time.perf_counter()
        if i > 0:  # the first iteration compiles, allocates and warms up
            seconds += now - tick
        else:
            gc.freeze()  # as covrl.learning.loop does after its first iteration
        tick = now
    collector.shutdown()
    gc.unfreeze()
    return seconds, env, actor, critic


def env_floor(env, steps: int) -> float:
    """Seconds of ``steps`` steps of the training env with random actions, no policy."""
    td = env.reset()
    b, n = env.batch_size[0], env.n_agents
    actions = torch.randint(0, 5, (16, b, n))
    start = time.perf_counter()
    for t in range(steps):
        td = env.step_and_maybe_reset(td.set(("agents", "action"), actions[t % 16]))[1]
    return time.perf_counter() - start


def network_floor(cfg, env, actor, critic, iterations: int) -> float:
    """Seconds of the networks' passes of ``iterations`` iterations on random tensors."""
    b, t = cfg.train.num_envs, cfg.env.max_steps
    frames = b * t
    (actor_net, actor_shapes), (critic_net, critic_shapes) = (inner_net(env, actor),
                                                              inner_net(env, critic))
    minibatch = min(cfg.train.minibatch_size, frames)
    randoms = lambda lead, shapes: [torch.rand(*lead, *s) for s in shapes]  # noqa: E731
    act = {lead: randoms((lead,), actor_shapes) for lead in (b, minibatch)}
    judge = {lead: randoms((lead,), critic_shapes) for lead in (b, frames, minibatch)}
    params = list(actor_net.parameters()) + list(critic_net.parameters())
    optim = make_optimizer(params, cfg.train.lr)
    start = time.perf_counter()
    for _ in range(iterations):
        with torch.no_grad():
            for _ in range(t):
                actor_net(*act[b])
            critic_net(*judge[frames])  # GAE: values of the states
            critic_net(*judge[b])  # and of the batch's last next states
        for _ in range(cfg.train.epochs * (frames // minibatch)):
            loss = (actor_net(*act[minibatch]).square().mean()
                    + critic_net(*judge[minibatch]).mean())
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, cfg.train.max_grad_norm)
            optim.step()
            optim.zero_grad()
    return time.perf_counter() - start


def measure(recipe: str, n_agents: int, iterations: int, overrides: list[str]) -> dict:
    cfg = compose_config("config", [f"recipe={recipe}", f"env.n_agents={n_agents}", *overrides])
    start(cfg)  # as covrl-train does
    train_s, env, actor, critic = time_training(cfg, iterations)
    steps = iterations * cfg.env.max_steps
    # a floor is the best case: the fastest of a few repeats
    env_s = min(env_floor(env, steps) for _ in range(FLOOR_REPEATS))
    net_s = min(network_floor(cfg, env, actor, critic, iterations) for _ in range(FLOOR_REPEATS))
    frames = iterations * cfg.train.num_envs * cfg.env.max_steps
    return {
        "recipe": recipe,
        "N": n_agents,
        "train fps": frames / train_s,
        "env floor fps": frames / env_s,
        "net floor fps": frames / net_s,
        "train / floors": train_s / (env_s + net_s),
        "500 episodes (min)": train_s / frames * 500 * cfg.env.max_steps / 60,
        "compiled": env.step_compiled,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[4])
    parser.add_argument("--recipes", nargs="+", default=["paper", "covrl"])
    parser.add_argument("--iterations", type=int, default=2,
                        help="timed iterations (each: one episode in every env)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. algo=mappo")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, load average "
          f"{os.getloadavg()[0]:.2f}; overrides: {args.overrides or 'none'}")
    rows = [measure(r, n, args.iterations, args.overrides)
            for r in args.recipes for n in args.agents]
    header = list(rows[0])
    print(" | ".join(f"{h:>18}" for h in header))
    for row in rows:
        print(" | ".join(f"{row[h]:>18.2f}" if isinstance(row[h], float) else f"{row[h]!s:>18}"
                         for h in header))
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
