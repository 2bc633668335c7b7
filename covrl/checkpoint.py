"""Checkpoints written atomically (temp file + ``os.replace``): a run killed at any moment
leaves either the previous checkpoint or the new one, never a torn file."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from covrl.atomic import remove_stale_temporaries, write_atomic


def save_checkpoint(path: Path, **payload) -> None:
    write_atomic(path, lambda tmp: torch.save(payload, tmp))


def load_checkpoint(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} does not exist")
    return torch.load(path, map_location="cpu", weights_only=False)


def selected_actor(checkpoint: dict) -> dict:
    """The actor weights a saved training run stands for: those its checkpoint selection
    picked (:mod:`covrl.select`) where it selects, else the last iteration's."""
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
    (:class:`covrl.select.Selection`), with the resolved config (which rebuilds the actor for
    evaluation)."""

    def __init__(self, path: Path, cfg, env, actor, loss_module, optim, selection):
        self.path, self.cfg = Path(path), cfg
        self.env, self.actor, self.loss_module, self.optim = env, actor, loss_module, optim
        self.selection = selection

    def restore(self, resume: str | None) -> tuple[int, int]:
        """Load ``resume`` (or this run's own checkpoint, if it left one); returns
        ``(iteration, frames)``, ``(0, 0)`` when there is nothing to resume. A run killed while
        it wrote its checkpoint left a temporary file beside it: it is deleted here."""
        remove_stale_temporaries(self.path)
        resume = resume or (str(self.path) if self.path.exists() else None)
        if not resume:
            return 0, 0
        saved = load_checkpoint(resume)
        self.loss_module.load_state_dict(saved["loss_module"])
        self.optim.load_state_dict(saved["optimizer"])
        restore_rng_states(saved["rng"])
        self.env.set_rng_state(saved["env_rng"])
        self.selection.load_state_dict(saved.get("selection"))
        return saved["iteration"], saved["frames"]

    def save(self, iteration: int, frames: int) -> None:
        save_checkpoint(self.path, actor=self.actor.state_dict(),
                        loss_module=self.loss_module.state_dict(),
                        optimizer=self.optim.state_dict(), iteration=iteration, frames=frames,
                        rng=rng_states(), env_rng=self.env.rng_state(),
                        selection=self.selection.state_dict(),
                        config=OmegaConf.to_container(self.cfg, resolve=True))
