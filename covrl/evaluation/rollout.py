"""Score a policy the way section IV does: 10 seeded episodes, collision resolution off,
argmax actions; the metrics of :data:`covrl.metrics.METRICS`. Any module that reads the env's
tensordict and writes ``("agents", "action")`` can be scored, learned or not.
``eval.failures=k`` makes k agents of each episode (drawn from ``eval.seed``) fail at step
``eval.failure_step``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm import tqdm

from covrl.atomic import write_atomic
from covrl.envs import CoverageEnv, params, physics
from covrl.envs.coverage import env_kwargs
from covrl.metrics import METRICS, Episodes, cluster_fractions


def make_eval_env(env_cfg, eval_cfg, device="cpu", **overrides) -> CoverageEnv:
    """One env per evaluation episode, so the episodes start from distinct initial
    conditions drawn from ``eval.seed``; ``overrides`` are more ``CoverageEnv`` arguments
    (e.g. ``compile``)."""
    return CoverageEnv(num_envs=eval_cfg.episodes, seed=eval_cfg.seed, device=device,
                       **env_kwargs(env_cfg, collision_resolution=eval_cfg.collision_resolution,
                                    **overrides))


def failure_schedule(episodes: int, n_agents: int, failures: int, step: int,
                     seed: int) -> torch.Tensor:
    """The reset input ``("agents", "failure_step") [E, N]``: in each episode ``failures``
    agents, drawn uniformly from ``seed``, fail at ``step``; the others never (-1)."""
    if not 0 <= failures <= n_agents:
        raise ValueError(f"eval.failures={failures!r} is not allowed: eval.failures must be "
                         f"in 0..n_agents={n_agents}")
    if step < 0:
        raise ValueError(f"eval.failure_step={step!r} is not allowed: eval.failure_step must "
                         f"be >= 0")
    order = torch.rand(episodes, n_agents, generator=torch.Generator().manual_seed(seed))
    failing = order.argsort(-1).argsort(-1) < failures  # the `failures` smallest draws
    return torch.where(failing, step, physics.NEVER_FAILS)


@torch.no_grad()
def rollout_statistics(env: CoverageEnv, policy, sample: bool = False, progress=False,
                       failure_step: torch.Tensor | None = None):
    """Run one full episode in every env; keep per-step statistics, not the whole rollout.
    ``failure_step [E, N]``: the reset input of that name (None: the env draws it).

    Returns tensors: ``z_mean [E, T, N]``, ``alive [E, T, N]``, ``n_clusters [E, T]``,
    ``lambda2 [E, T]``, ``collided [E, T, N]``, ``reward [E, T, N]``, ``z_first``/``z_final
    [E, N, M]`` (Z after the first and the last step), ``revisit_age [E, N, M]`` (steps since
    the last-visit record at the end; cells never seen count as the whole episode), and
    ``frames``, episode 0 as a ``[1, T]`` rollout (positions, awareness, alive) for
    :func:`covrl.envs.render.save_gif`.
    """
    mode = ExplorationType.RANDOM if sample else ExplorationType.DETERMINISTIC
    steps = env.params.max_steps
    trace = {k: [] for k in ("z_mean", "alive", "n_clusters", "lambda2", "collided",
                             "reward")}
    frames = []
    reset = None if failure_step is None else TensorDict(
        {("agents", "failure_step"): failure_step.to(env.device)}, batch_size=env.batch_size)
    td = env.reset(reset)
    with set_exploration_type(mode):
        for t in tqdm(range(steps), desc="evaluate", disable=not progress, leave=False):
            td = env.step(policy(td))
            nxt = td["next"]
            z = nxt["agents", "z"].flatten(2)
            trace["z_mean"].append(nxt["agents", "mean_z"][..., 0])
            trace["alive"].append(nxt["agents", "alive"][..., 0])
            trace["n_clusters"].append(nxt["n_clusters"][:, 0])
            trace["lambda2"].append(nxt["lambda2"][:, 0])
            trace["collided"].append(nxt["agents", "collided"][..., 0])
            trace["reward"].append(nxt["agents", "reward"][..., 0])
            frames.append(nxt[:1].select(("agents", "position"), ("agents", "awareness"),
                                         ("agents", "alive"), "done"))
            if t == 0:
                z_first = z.clone()
            td = step_mdp(td)
    out = {k: torch.stack(v, 1).cpu() for k, v in trace.items()}
    out.update(z_first=z_first.cpu(), z_final=z.cpu(),
               revisit_age=env.record_age().flatten(2).float().cpu(),
               frames=TensorDict({"next": torch.stack(frames, 1)}, batch_size=[1, steps]).cpu())
    return out


def summarise(stats: dict[str, torch.Tensor], n_agents: int, free: torch.Tensor) -> dict:
    """Metric rows from :func:`rollout_statistics`: Table I values (mean over episodes),
    their per-episode values, and the extras beyond the paper. ``free [M]``: the cells
    without obstacles, the only ones any coverage metric counts.

    Where agents fail, the Table I agent is the best of those still working at the end (of
    all, if none is), connectivity counts the working agents, and the awareness of that
    agent before and after the first failure is added (episodes without one do not count)."""
    z_final, revisit_age = stats["z_final"][..., free], stats["revisit_age"][..., free]
    alive = stats["alive"]  # [E, T, N]
    episodes = Episodes.of(stats, z_final, revisit_age, n_agents)
    episode = {name: metric.of(episodes) for name, metric in METRICS.items()}
    best = episode["best_agent"] = episodes.best
    rows = torch.arange(len(best))
    best_curve = stats["z_mean"][rows, :, best]  # [E, T], the Table I agent over time
    if not alive.all():
        episode.update(failure_awareness(best_curve, alive))
    result = {k: float(v.float().nanmean()) for k, v in episode.items() if k != "best_agent"}
    clusters = stats["n_clusters"].clamp_min(1)  # a step with no agent working counts as one
    result["P(c)"] = (100 * cluster_fractions(clusters, n_agents).mean(0)).tolist()
    result["per_episode"] = {k: [None if x != x else x for x in v.tolist()]  # NaN: none
                             for k, v in episode.items()}
    result["awareness_over_time"] = best_curve.tolist()
    return result


def failure_awareness(curve: torch.Tensor, alive: torch.Tensor) -> dict[str, torch.Tensor]:
    """Mean of ``curve [E, T]`` over the steps before each episode's first failure and from
    it on (NaN where the episode has none), and the number of agents failed by the end
    ``[E]``; ``alive [E, T, N]``."""
    steps = torch.arange(curve.shape[1])
    first = alive.all(-1).int().cumprod(1).sum(1)  # [E]: steps before the first failure
    before = steps < first.unsqueeze(-1)
    failed = first < curve.shape[1]

    def mean(mask):
        return (curve * mask).sum(1) / mask.sum(1)

    return {"awareness_before_failure": torch.where(first > 0, mean(before), torch.nan),
            "awareness_after_failure": torch.where(failed, mean(~before), torch.nan),
            "failed_agents": (~alive[:, -1]).sum(-1).float()}


def evaluate(policy, env_cfg, eval_cfg, device="cpu", out_dir: Path | None = None,
             progress: bool = True) -> dict:
    """Score ``policy``; with ``out_dir``, also save maps (``eval_maps.npz``) and a GIF."""
    env = make_eval_env(env_cfg, eval_cfg, device)
    failures = None if not eval_cfg.failures else failure_schedule(
        eval_cfg.episodes, env.n_agents, eval_cfg.failures, eval_cfg.failure_step,
        eval_cfg.seed)
    start = time.perf_counter()
    stats = rollout_statistics(env, policy, sample=eval_cfg.sample, progress=progress,
                               failure_step=failures)
    result = summarise(stats, env.n_agents, params.free_cells(env.params, "cpu").flatten())
    result["eval_seconds"] = time.perf_counter() - start
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        w, h = env.params.grid_size
        maps = {"z_first": stats["z_first"].view(-1, env.n_agents, h, w).numpy(),
                "z_final": stats["z_final"].view(-1, env.n_agents, h, w).numpy(),
                "best_agent": np.array(result["per_episode"]["best_agent"])}
        write_atomic(out_dir / "eval_maps.npz", lambda tmp: save_npz(tmp, maps))
        if eval_cfg.gif:
            from covrl.envs.render import save_gif

            save_gif(stats["frames"], env, out_dir / "rollout.gif", every=2)
    return result


def save_npz(path: Path, arrays: dict) -> None:
    with open(path, "wb") as f:  # a file object: numpy would append ".npz" to a path
        np.savez_compressed(f, **arrays)
