"""How the teacher moves in a run's saved DAgger rounds (``<run>/dagger/round_*.pt``): over
every labelled working agent, the share of labels that undo the agent's previous move, repeat
it, or hold, and the median gap between the best and second-best of the teacher's scores of
that agent's moves (where two or more were kept). Needs rounds saved with
``env.last_move=true``.

    .venv/bin/python experiments/label_stats.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from covrl.baselines.teacher import VALUE
from covrl.envs.grid import HOLD, OPPOSITE
from covrl.learning.imitation import LABEL, load_rounds
from covrl.learning.policy import ALIVE

LAST = ("agents", "last_move")


def stats(run: Path) -> dict[str, float]:
    rounds = load_rounds(run / "dagger", [LAST, VALUE, LABEL])
    data = torch.cat([data for data, _ in rounds])
    alive = data[ALIVE][..., 0]
    label, last = data[LABEL][alive], data[LAST][alive]
    value = data[VALUE][alive]
    moved = last != HOLD
    ranked = value.sort(-1, descending=True).values
    two = torch.isfinite(ranked[:, 1])
    return {"rounds": len(rounds), "states": data.numel(),
            "undo": float(((label == torch.tensor(OPPOSITE)[last]) & moved).float().mean()),
            "repeat": float(((label == last) & moved).float().mean()),
            "hold": float((label == HOLD).float().mean()),
            "median gap": float((ranked[two, 0] - ranked[two, 1]).median())}


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        row = stats(Path(arg))
        print(Path(arg).name, "  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                                        for k, v in row.items()))
