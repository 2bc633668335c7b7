"""Score the imitation warm start alone (no PPO): clone the controller, evaluate the actor.

    .venv/bin/python experiments/imitation_only.py env.n_agents=4 env.sensing_radius=5.0 \
        env.comm_range=5.0 train.warm_start_rounds=3

Any ``covrl-train`` override applies; ``recipe=shared train.warm_start=greedy`` come first. The
actor is initialised right after the env (``covrl-train`` builds the critic in between, so
its warm start starts from other weights).
"""

import sys

import torch

from covrl import warm_start
from covrl.config import compose_config
from covrl.evaluate import evaluate
from covrl.models import make_actor
from covrl.train import make_train_env

torch.set_num_threads(1)
overrides = sys.argv[1:]
cfg = compose_config("config", ["recipe=shared", "train.warm_start=greedy", "eval.gif=false",
                                *overrides])
torch.manual_seed(cfg.train.seed)
actor = make_actor(make_train_env(cfg), cfg.model, "cpu")
print(warm_start.clone(actor, cfg, "cpu"))
result = evaluate(actor.eval(), cfg.env, cfg.eval, "cpu", None, progress=False)
print(f"imitation only {overrides}: mean_awareness={result['mean_awareness']:.4f} "
      f"connectivity_score={result['connectivity_score']:.2f}")
