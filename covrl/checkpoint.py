"""Checkpoints written atomically (temp file + ``os.replace``): a run killed at any moment
leaves either the previous checkpoint or the new one, never a torn file."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch

from covrl.atomic import write_atomic


def save_checkpoint(path: Path, **payload) -> None:
    write_atomic(path, lambda tmp: torch.save(payload, tmp))


def load_checkpoint(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} does not exist")
    return torch.load(path, map_location="cpu", weights_only=False)


def rng_states() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
            "python": random.getstate()}


def restore_rng_states(states: dict) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])
    random.setstate(states["python"])
