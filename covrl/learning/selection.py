"""Checkpoint selection (``train.select_every``): every few iterations the actor is scored on
validation start states, as section IV scores a policy (argmax actions, collision resolution
as ``eval.collision_resolution``), and the run's policy is the actor that scored best, not
the last one. Early stopping on a validation set, which is drawn from ``train.select_seed``:
other start states than the evaluation's (``eval.seed``), so the score that picks a policy
is never the score it is reported with.

A residual actor's most likely move is a fixed change of its prior's, and one seed's change
can help or hurt on nearly every start state at once. Scored at the end of the critic-only
iterations (``train.critic_only_iterations``), the actor is still its prior, so the selected
policy can fall back to it.
"""

from __future__ import annotations

from omegaconf import OmegaConf

from covrl.envs import params
from covrl.evaluation.rollout import make_eval_env, rollout_statistics, summarise
from covrl.learning.models.gnn import retarget
from covrl.learning.policy import RolloutPolicy


class Selection:
    """Scores ``actor`` on ``train.select_episodes`` validation start states (the same ones
    every time) after every ``train.select_every``-th iteration and after the last, and keeps
    the weights that scored best. Off (``select_every=0``) it scores nothing and the run's
    policy is its last actor. The validation env and policy are compiled where the training
    env is: a run scores them tens of times."""

    def __init__(self, cfg, actor, device, last: int, compile: bool):
        self.every, self.last = cfg.train.select_every, last  # last: the run's iterations
        self.seed, self.actor = cfg.train.select_seed, actor
        self.history: list[tuple[int, float]] = []  # (iteration, validation mean awareness)
        self.best: dict | None = None  # {"iteration", "score", "actor"}: the best so far
        if self.every:
            validation = OmegaConf.merge(cfg.eval, {"episodes": cfg.train.select_episodes,
                                                    "seed": self.seed})
            self.env = make_eval_env(cfg.env, validation, device, compile=compile)
            self.policy = RolloutPolicy(actor, compile=compile)
            self.free = params.free_cells(self.env.params, "cpu").flatten()

    def due(self, iteration: int) -> bool:
        """Whether the actor after ``iteration`` (1-based) iterations is scored."""
        return bool(self.every) and (iteration % self.every == 0 or iteration == self.last)

    def __call__(self, iteration: int) -> float:
        """Score the actor as it is after ``iteration`` iterations; keep it if it is the best."""
        self.env.set_seed(self.seed)  # the same start states for every score
        retarget(self.actor, self.env)  # PPO over several configurations leaves another's
        training = self.actor.training
        stats = rollout_statistics(self.env, self.policy.eval())
        self.actor.train(training)
        score = summarise(stats, self.env.n_agents, self.free)["mean_awareness"]
        self.history.append((iteration, score))
        if self.best is None or score > self.best["score"]:
            self.best = {"iteration": iteration, "score": score,
                         "actor": {k: v.clone() for k, v in self.actor.state_dict().items()}}
        return score

    def apply(self) -> None:
        """Load the best weights into the actor (nothing without a score)."""
        if self.best is not None:
            self.actor.load_state_dict(self.best["actor"])

    def summary(self) -> dict:
        """What ``results.json`` says of the selection (nothing when it is off)."""
        if self.best is None:
            return {}
        return {"selected_iteration": self.best["iteration"],
                "selected_validation_awareness": self.best["score"],
                "validation_awareness": [list(h) for h in self.history]}

    def state_dict(self) -> dict:
        return {"history": list(self.history), "best": self.best}

    def load_state_dict(self, state: dict | None) -> None:
        state = state or {"history": [], "best": None}
        self.history = [tuple(h) for h in state["history"]]
        self.best = state["best"]
