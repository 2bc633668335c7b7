"""Where the training time goes, for the paper config (30x30, sigma = 5, R = 15).

For N = 2, 4, 6: frames/s of collection (TorchRL Collector), of the PPO update and overall;
the share of collection time spent in the env versus the policy network (measured with a
hand-stepped loop of the same length); and the projected wall time of the paper's 500
episodes. Prints numbers; asserts nothing.

    .venv/bin/python benchmarks/train_speed.py [--agents 2 4 6] [--iterations 2] [algo=mappo]
"""

from __future__ import annotations

import argparse
import time

import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import step_mdp

from covrl.config import compose_config
from covrl.envs.malloc import keep_freed_memory
from covrl.models import make_actor, make_critic, make_loss
from covrl.train import make_buffer, make_train_env, ppo_update


def split_collection(env, actor, steps: int) -> tuple[float, float]:
    """Seconds in ``env.step`` and in the actor over ``steps`` hand-stepped steps."""
    td = env.reset()
    env_s = net_s = 0.0
    with torch.no_grad():
        for _ in range(steps):
            t0 = time.perf_counter()
            td = actor(td)
            t1 = time.perf_counter()
            td = env.step(td)
            t2 = time.perf_counter()
            net_s += t1 - t0
            env_s += t2 - t1
            td = step_mdp(td)
    return env_s, net_s


def measure(n_agents: int, iterations: int, overrides: list[str]) -> dict:
    cfg = compose_config("config", [f"env.n_agents={n_agents}", *overrides])
    torch.manual_seed(0)
    env = make_train_env(cfg)
    actor = make_actor(env, cfg.model, "cpu")
    loss_module = make_loss(actor, make_critic(env, cfg.model, cfg.algo, "cpu"), env,
                            cfg.algo, cfg.train, "cpu")
    optim = torch.optim.Adam(loss_module.parameters(), lr=cfg.train.lr)
    batch = cfg.train.num_envs * cfg.env.max_steps
    buffer = make_buffer(batch, cfg.train, "cpu")
    collector = Collector(env, actor, frames_per_batch=batch,
                          total_frames=batch * (iterations + 1),
                          auto_register_policy_transforms=False)
    collect_s = update_s = 0.0
    tick = time.perf_counter()
    for i, data in enumerate(collector):
        collected = time.perf_counter()
        ppo_update(loss_module, optim, buffer, data, cfg.train)
        collector.update_policy_weights_()
        done = time.perf_counter()
        if i > 0:  # the first iteration pays for allocation and warm-up
            collect_s += collected - tick
            update_s += done - collected
        tick = time.perf_counter()
    collector.shutdown()
    env_s, net_s = split_collection(env, actor, cfg.env.max_steps)
    frames = batch * iterations
    total_s = collect_s + update_s
    episodes_s = total_s / (iterations * cfg.train.num_envs)
    return {
        "N": n_agents,
        "collect fps": frames / collect_s,
        "update fps": frames / update_s,
        "overall fps": frames / total_s,
        "env share of collection": env_s / (env_s + net_s),
        "env share of wall": (collect_s * env_s / (env_s + net_s)) / total_s,
        "500 episodes (min)": 500 * episodes_s / 60,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[2, 4, 6])
    parser.add_argument("--iterations", type=int, default=2,
                        help="timed iterations per N (each: one episode in every env)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. algo=mappo")
    args = parser.parse_args()
    keep_freed_memory()
    rows = [measure(n, args.iterations, args.overrides) for n in args.agents]
    print(f"torch threads: {torch.get_num_threads()}; overrides: {args.overrides or 'none'}")
    header = list(rows[0])
    print(" | ".join(f"{h:>22}" for h in header))
    for row in rows:
        print(" | ".join(f"{row[h]:>22.2f}" if isinstance(row[h], float) else f"{row[h]:>22}"
                         for h in header))


if __name__ == "__main__":
    main()
