"""Checkpoints written atomically (temp file + ``os.replace``): a run killed at any moment
leaves either the previous checkpoint or the new one, never a torn file. Each holds
:data:`FORMAT`, so a file that is not a covrl checkpoint, is truncated, or was written by a
version whose checkpoints this one cannot read is refused with its name and the reason."""

from __future__ import annotations

import random
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from covrl.atomic import remove_stale_temporaries, write_atomic
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.learning.policy import RolloutPolicy, make_actor
from covrl.runs import git_revision

# what a checkpoint holds; raised whenever its keys or their meaning change. 1: the first
# that says so (the model config names its model; no removed options)
FORMAT = 1
KEYS = ("format", "actor", "loss_module", "optimizer", "iteration", "frames", "rng", "env_rng",
        "selection", "config")
# the policy shipped in the package (covrl.learning.pretrained), read as checkpoint=pretrained
# (a local file of that name: ./pretrained)
PRETRAINED_NAME = "pretrained"
PRETRAINED = Path(__file__).resolve().parents[1] / "data" / "pretrained.pt"


class CheckpointError(ValueError):
    """A file that cannot be read as a checkpoint of this covrl, and why."""


def save_checkpoint(path: Path, **payload) -> None:
    write_atomic(path, lambda tmp: torch.save({"format": FORMAT, **payload}, tmp))


def load_checkpoint(path) -> dict:
    """The checkpoint at ``path`` (``"pretrained"``: the one shipped in the package); a
    :class:`CheckpointError` naming the file and the reason when it is missing, not a
    checkpoint, truncated, or of another format."""
    path = PRETRAINED if str(path) == PRETRAINED_NAME else Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        saved = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:  # torch.load raises what the unpickler or the zip reader does
        truncated = isinstance(error, RuntimeError) and "central directory" in str(error)
        what = "is truncated (an interrupted copy?)" if truncated else "is not a covrl checkpoint"
        raise CheckpointError(f"checkpoint {str(path)!r} {what}: {type(error).__name__}: "
                              f"{str(error).splitlines()[0] if str(error) else ''}") from error
    if not isinstance(saved, dict) or "actor" not in saved or "config" not in saved:
        raise CheckpointError(f"checkpoint {str(path)!r} is not a covrl checkpoint (it holds "
                              f"{type(saved).__name__}, not the keys {KEYS})")
    if saved.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {str(path)!r} has format {saved.get('format', 0)}, "
                              f"this covrl reads format {FORMAT}: it was written by another "
                              f"version; evaluate it with the revision that wrote it "
                              f"(results.json's git_revision)")
    return saved


def load_optimizer(optim: torch.optim.Optimizer, state: dict, lr: float) -> None:
    """``optim`` with a saved state (Adam's moments and step counts), at the config's learning
    rate ``lr``, not the saved run's: a checkpoint resumed with another ``train.lr`` (a
    fine-tune) learns at the rate it was asked for."""
    optim.load_state_dict(state)
    for group in optim.param_groups:
        group["lr"] = lr


def selected_actor(checkpoint: dict) -> dict:
    """The actor weights a saved training run stands for: those its checkpoint selection
    picked (:mod:`covrl.learning.selection`) where it selects, else the last iteration's."""
    best = (checkpoint.get("selection") or {}).get("best")
    return best["actor"] if best is not None else checkpoint["actor"]


def rng_states() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
            "python": random.getstate()}


def restore_rng_states(states: dict) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])
    random.setstate(states["python"])


class TrainingCheckpoint:
    """Everything a training run needs to continue where it stopped: the actor, the loss
    module (critic, value normalisation), the optimiser, the counters, every RNG state, the
    env's generator and the checkpoint selection's scores and best weights
    (:class:`covrl.learning.selection.Selection`), with the resolved config (which rebuilds
    the actor for evaluation). Seeds side by side (``train.seeds``, :mod:`covrl.learning.seeds`)
    save their stacked modules, one selection state a seed and the state of each seed's
    minibatch generator; such a checkpoint resumes that training, and each seed's run dir
    gets a checkpoint of its own policy at the end (:func:`save_policy`). PPO over several
    configurations (``train.configs``) has an env and a loss module of each (``envs``,
    ``losses``): the first's are saved as a single configuration's, the others' under
    ``"configurations"``. Each save also records the processes the training has run in so
    far, with their revisions and seconds up to their last save (``"processes"``): a
    resumed run's ``results.json`` names the earlier ones (:meth:`earlier`) and counts their
    time in its ``wall_seconds``."""

    def __init__(self, path: Path, cfg, envs: list, actor, losses: list, optim,
                 selections: list, generators: list):
        self.path, self.cfg = Path(path), cfg
        self.envs, self.actor, self.losses, self.optim = envs, actor, losses, optim
        self.selections, self.generators = selections, generators
        self.imitation: dict = {}  # DAgger's numbers for results.json, kept for a resumed run
        self.processes: list[dict] = []  # the earlier processes of a resumed run
        self.started, self.revision = time.perf_counter(), git_revision()

    def restore(self, resume: str | None) -> tuple[int, int]:
        """Load ``resume`` (or this run's own checkpoint, if it left one); returns
        ``(iteration, frames)``, ``(0, 0)`` when there is nothing to resume. A run killed while
        it wrote its checkpoint left a temporary file beside it: it is deleted here."""
        remove_stale_temporaries(self.path)
        resume = resume or (str(self.path) if self.path.exists() else None)
        if not resume:
            return 0, 0
        saved = load_checkpoint(resume)
        own = [{"loss_module": saved["loss_module"], "env_rng": saved["env_rng"]}]
        for env, loss, state in zip(self.envs, self.losses,
                                    own + saved.get("configurations", []), strict=True):
            loss.load_state_dict(state["loss_module"])
            env.set_rng_state(state["env_rng"])
        load_optimizer(self.optim, saved["optimizer"], self.cfg.train.lr)
        restore_rng_states(saved["rng"])
        states = saved.get("selection")
        for selection, state in zip(self.selections, states if isinstance(states, list)
                                    else [states], strict=True):
            selection.load_state_dict(state)
        for generator, state in zip(self.generators, saved.get("generators", [None]),
                                    strict=True):
            if generator is not None:
                generator.set_state(state)
        self.imitation = dict(saved.get("imitation", {}))
        self.processes = list(saved.get("processes", []))
        return saved["iteration"], saved["frames"]

    def earlier(self) -> dict:
        """For ``results.json``: the processes this run ran in before this one
        (``earlier_processes``: each one's ``revision`` and ``seconds``), none if it did not
        resume."""
        return {"earlier_processes": self.processes} if self.processes else {}

    def save(self, iteration: int, frames: int) -> None:
        states = [selection.state_dict() for selection in self.selections]
        stacked = len(self.selections) > 1
        tasks = [{"loss_module": loss.state_dict(), "env_rng": env.rng_state()}
                 for env, loss in zip(self.envs, self.losses, strict=True)]
        save_checkpoint(self.path, actor=self.actor.state_dict(), **tasks[0],
                        optimizer=self.optim.state_dict(), iteration=iteration, frames=frames,
                        rng=rng_states(), selection=states if stacked else states[0],
                        imitation=self.imitation,
                        processes=[*self.processes, {
                            "revision": self.revision,
                            "seconds": time.perf_counter() - self.started}],
                        config=OmegaConf.to_container(self.cfg, resolve=True),
                        **({"generators": [g.get_state() for g in self.generators]}
                           if stacked else {}),
                        **({"configurations": tasks[1:]} if len(tasks) > 1 else {}))


def save_policy(path: Path, cfg, actor, selection, iteration: int, frames: int,
                stack: Path) -> None:
    """The checkpoint of one seed's policy trained side by side with others: its actor, its
    selection and its single-seed config, which every reader of a policy reads
    (:func:`policy_from_checkpoint`, ``covrl-evaluate checkpoint=``); ``stack`` names the
    checkpoint of the whole training, which resumes it."""
    save_checkpoint(path, actor=actor.state_dict(), selection=selection.state_dict(),
                    iteration=iteration, frames=frames, stack=str(stack),
                    config=OmegaConf.to_container(cfg, resolve=True))


def misfits(actor, weights: dict) -> list[str]:
    """The keys of ``actor``'s state that ``weights`` lacks or holds in another shape."""
    built = actor.state_dict()
    return [k for k in built if k not in weights or weights[k].shape != built[k].shape]


def policy_from_checkpoint(checkpoint: dict, device="cpu", env_overrides=None):
    """The saved actor (the selected one where the run selects,
    :mod:`covrl.learning.selection`), rebuilt from the saved config on ``device``; returns
    ``(actor, run_cfg)``. ``env_overrides`` (e.g. ``{"n_agents": 6}``) change the env it is
    built for, and ``run_cfg.env`` with them: a policy trained on N agents run on M. Raises
    a ``ValueError`` saying why when the saved weights do not fit that env."""
    cfg = OmegaConf.create(checkpoint["config"])
    trained = dict(cfg.env)
    cfg.env = OmegaConf.merge(cfg.env, dict(env_overrides or {}))
    probe = CoverageEnv(num_envs=1, device=device, **env_kwargs(cfg.env))
    actor = make_actor(probe, cfg.model, device)
    saved = selected_actor(checkpoint)
    misfit = misfits(actor, saved)
    if misfit:
        changed = {k: f"{trained[k]} -> {cfg.env[k]}" for k in dict(env_overrides or {})
                   if trained.get(k) != cfg.env[k]}
        other_n = cfg.env.n_agents != trained["n_agents"]
        if other_n and not cfg.model.share_params:
            why = (f"its actor has one network per agent (model.share_params=false), for "
                   f"{trained['n_agents']} agents; train with model.share_params=true (as "
                   f"every recipe but paper does) for weights that do not depend on N")
        else:
            why = (f"its weights are shaped for the inputs of the env it was trained on "
                   f"(model.inputs={list(cfg.model.inputs)}), which these env values change")
        raise ValueError(f"the checkpoint's policy cannot run with env {changed}: {why} "
                         f"(mismatched: {misfit[:3]})")
    actor.load_state_dict(saved)
    return actor.eval(), cfg


def policy_for(env: CoverageEnv, checkpoint) -> RolloutPolicy:
    """The policy a checkpoint (a path, or a loaded one) stands for, built for ``env``: any
    team size, grid, sigma and R its model's weights allow (``model=gnn``'s fit every env
    whose views have the trained shapes), a TorchRL module that reads ``env``'s tensordicts
    and writes ``("agents", "action")``, the most likely allowed move unless run under
    ``set_exploration_type(ExplorationType.RANDOM)``. A ``ValueError`` says why where the
    weights do not fit ``env``."""
    saved = load_checkpoint(checkpoint) if isinstance(checkpoint, str | Path) else checkpoint
    model_cfg = OmegaConf.create(saved["config"]).model
    actor = make_actor(env, model_cfg, env.device)
    weights = selected_actor(saved)
    misfit = misfits(actor, weights)
    if misfit:
        raise ValueError(f"the checkpoint's policy cannot run on this env: its weights are "
                         f"shaped for other inputs (model.inputs={list(model_cfg.inputs)}; "
                         f"mismatched: {misfit[:3]})")
    actor.load_state_dict(weights)
    return RolloutPolicy(actor.eval())
