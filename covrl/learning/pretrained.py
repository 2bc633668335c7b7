"""The policy shipped in the package: ``covrl-evaluate checkpoint=pretrained`` and, in
Python, ``policy_for(env, "pretrained")`` (:func:`covrl.learning.checkpoint.policy_for`) on
an env with the options it reads (:func:`pretrained_env`, :func:`env_options`; the PettingZoo
env built with those options is driven by it through ``CoverageParallelEnv.act``).

It is a checkpoint like any other, cut to what evaluation reads: the actor's weights in half
precision (under 1 MB), the resolved config of the run that trained it, ``about`` (where it
comes from and what it scored) and ``check``, the score it has on one small fixed case, which
:func:`check` measures again (the installed-wheel check does, from an empty directory).
``make pretrained`` trains it again and writes it here (``experiments/pretrained.sh``).
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from omegaconf import OmegaConf

from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.evaluation.rollout import evaluate
from covrl.learning import checkpoint
from covrl.learning.checkpoint import FORMAT, PRETRAINED, load_checkpoint

MAX_BYTES = 1 << 20  # the shipped file's budget
CHECK = {"env": {"max_steps": 100}, "eval": {"episodes": 4, "seed": 7, "gif": False}}


def env_options(**overrides) -> dict:
    """The env values the pretrained policy was trained with, among them the observations it
    reads (its view radius, coarse view, shield and last move), ``overrides`` (e.g.
    ``n_agents=7, grid_size=(60, 60)``) changing any of them: ``CoverageEnv`` (and
    ``CoverageParallelEnv``) keywords."""
    trained = dict(load_checkpoint(PRETRAINED)["config"]["env"])
    trained.pop("compile")  # how to run the step, not what the policy reads
    return env_kwargs({**trained, **overrides})


def pretrained_env(num_envs: int = 1, **overrides) -> CoverageEnv:
    """A :class:`CoverageEnv` of ``num_envs`` envs with :func:`env_options`."""
    return CoverageEnv(num_envs=num_envs, **env_options(**overrides))


def _score(saved: dict) -> float:
    """Mean awareness of the loaded checkpoint ``saved``'s policy on :data:`CHECK`'s case."""
    policy, cfg = checkpoint.policy_from_checkpoint(saved, "cpu", CHECK["env"])
    eval_cfg = OmegaConf.merge(cfg.eval, CHECK["eval"])
    return evaluate(policy, cfg.env, eval_cfg, progress=False)["mean_awareness"]


def export(run_checkpoint: Path, out: Path = PRETRAINED, source: str | None = None,
           recipe: str | None = None) -> dict:
    """Write the policy of a training run's checkpoint (the selected actor where it selects)
    to ``out`` in half precision, with its config (``recipe``: the frozen recipe it matches,
    where it was run before the recipe had its name), where it comes from (``source``, e.g.
    the committed run's folder; by default the run's own) and what it scored there, and its
    score on the fixed case; returns what was written but the weights. A ``ValueError`` when
    it would exceed :data:`MAX_BYTES`."""
    saved = load_checkpoint(run_checkpoint)
    weights = {k: v.half() if v.is_floating_point() else v
               for k, v in checkpoint.selected_actor(saved).items()}
    cfg = saved["config"]
    # where the run read saved rounds from is its bookkeeping, on this machine: ``source`` says
    cfg = {**cfg, "recipe": recipe or cfg["recipe"], "train": {**cfg["train"], "dagger_data": []}}
    run = Path(run_checkpoint).resolve().parent.parent
    about = {"recipe": cfg["recipe"], "model": cfg["model"]["name"],
             "trained_env": {k: cfg["env"][k] for k in ("n_agents", "grid_size",
                                                        "sensing_radius", "comm_range")},
             "train_seed": cfg["train"]["seed"], "frames": saved.get("frames"),
             "source": source or str(run)}
    if (run / "results.json").exists():  # what the run scored when it ended
        results = json.loads((run / "results.json").read_text())
        about["scored"] = {"eval_seed": cfg["eval"]["seed"],
                           "episodes": cfg["eval"]["episodes"],
                           "mean_awareness": results["mean_awareness"]}
    shipped = {"format": FORMAT, "actor": weights, "config": cfg, "about": about}
    shipped["check"] = {**CHECK, "mean_awareness": _score(shipped)}
    tmp = Path(f"{out}.tmp")
    torch.save(shipped, tmp)
    size = tmp.stat().st_size
    if size > MAX_BYTES:
        tmp.unlink()
        raise ValueError(f"the exported policy takes {size} bytes, more than the {MAX_BYTES} "
                         f"a shipped policy may: train a smaller model (model.hidden)")
    tmp.replace(out)
    return {k: v for k, v in shipped.items() if k != "actor"}


def check(tolerance: float = 1e-4) -> float:
    """The shipped policy's score on its fixed case, measured again; a ``ValueError`` where
    it differs from the recorded one by more than ``tolerance``."""
    shipped = load_checkpoint(PRETRAINED)
    score, recorded = _score(shipped), shipped["check"]["mean_awareness"]
    if abs(score - recorded) > tolerance:
        raise ValueError(f"the pretrained policy scores {score:.6f} on its fixed case, "
                         f"{recorded:.6f} when it was exported")
    return score
