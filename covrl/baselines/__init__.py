"""Non-learned controllers, scored by :func:`covrl.evaluate.evaluate` like the policies.

Each is a ``TensorDictModuleBase`` built from the env, ``BASELINES[name](env, **params)``,
that reads the env's tensordict and writes ``("agents", "action") [B, N]``, every env of the
batch at once.
"""

from covrl.baselines.formation import (
                                       FormationBaseline,
                                       LocalFormationBaseline,
                                       TreeFormationBaseline,
)
from covrl.baselines.greedy import GreedyBaseline
from covrl.baselines.lawnmower import LawnmowerBaseline
from covrl.baselines.random import RandomBaseline

BASELINES = {
    "random": RandomBaseline,
    "lawnmower": LawnmowerBaseline,
    "greedy": GreedyBaseline,
    "formation": FormationBaseline,
    "formation_local": LocalFormationBaseline,
    "formation_tree": TreeFormationBaseline,
}

__all__ = ["BASELINES", "FormationBaseline", "GreedyBaseline", "LawnmowerBaseline",
           "LocalFormationBaseline", "RandomBaseline", "TreeFormationBaseline"]
