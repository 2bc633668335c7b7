"""The rollout teacher against its bases on small cases (8 x 6 cells, sigma = 1.5, R = 3,
the shield, collision resolution off, 4 episodes from eval seed 5): each base alone, the
teacher on that base alone, and the teacher on both (``baseline=teacher``'s default).

    .venv/bin/python experiments/teacher_check.py
"""

from omegaconf import OmegaConf

from covrl.baselines import BASELINES
from covrl.baselines.teacher import RolloutTeacher
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.evaluation.rollout import evaluate

EVAL = OmegaConf.create(dict(episodes=4, seed=5, sample=False, collision_resolution=False,
                             gif=False, failures=0, failure_step=250))

print("| N | steps | horizon | greedy | teacher on greedy | formation_tree "
      "| teacher on formation_tree | teacher on both |")
print("|---|---|---|---|---|---|---|---|")
for n, steps, horizon in ((3, 10, 10), (3, 30, 10), (4, 40, 15)):
    env_cfg = OmegaConf.create(dict(n_agents=n, max_steps=steps, shield=True, grid_size=[8, 6],
                                    sensing_radius=1.5, comm_range=3.0,
                                    collision_resolution=False, compile=False))
    probe = CoverageEnv(num_envs=1, **env_kwargs(env_cfg))
    cells = []
    for name in ("greedy", "formation_tree"):
        for policy in (BASELINES[name].build(probe),
                       RolloutTeacher(probe, horizon=horizon, bases=[name])):
            cells.append(evaluate(policy, env_cfg, EVAL, progress=False)["mean_awareness"])
    both = evaluate(RolloutTeacher(probe, horizon=horizon), env_cfg, EVAL, progress=False)
    cells.append(both["mean_awareness"])
    print(f"| {n} | {steps} | {horizon} | " + " | ".join(f"{z:.4f}" for z in cells) + " |")
