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

A run over several configurations (``train.configs``) scores the actor on each one's
validation start states; its score is the mean over them of each configuration's mean
awareness divided by that of the first actor scored, so that a configuration whose awareness
runs near 0.9 weighs as much as one near 0.45.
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
    policy is its last actor. ``tasks``: the env configs scored (``[cfg.env]`` unless given;
    several: see the module's note). The validation envs and policy are compiled where the
    training env is: a run scores them tens of times."""

    def __init__(self, cfg, actor, device, last: int, compile: bool, tasks=None):
        self.every, self.last = cfg.train.select_every, last  # last: the run's iterations
        self.seed, self.actor = cfg.train.select_seed, actor
        self.history: list[tuple[int, float]] = []  # (iteration, score)
        self.tasks: list[list[float]] = []  # each score's mean awareness in each task
        self.best: dict | None = None  # {"iteration", "score", "actor"}: the best so far
        if self.every:
            validation = OmegaConf.merge(cfg.eval, {"episodes": cfg.train.select_episodes,
                                                    "seed": self.seed})
            self.envs = [make_eval_env(task, validation, device, compile=compile)
                         for task in tasks or [cfg.env]]
            self.policy = RolloutPolicy(actor, compile=compile)
            self.free = [params.free_cells(env.params, "cpu").flatten() for env in self.envs]

    def due(self, iteration: int) -> bool:
        """Whether the actor after ``iteration`` (1-based) iterations is scored."""
        return bool(self.every) and (iteration % self.every == 0 or iteration == self.last)

    def __call__(self, iteration: int) -> float:
        """Score the actor as it is after ``iteration`` iterations; keep it if it is the best."""
        training, scores = self.actor.training, []
        for env, free in zip(self.envs, self.free, strict=True):
            env.set_seed(self.seed)  # the same start states for every score
            retarget(self.actor, env)  # PPO over several configurations leaves another's
            stats = rollout_statistics(env, self.policy.eval())
            scores.append(summarise(stats, env.n_agents, free)["mean_awareness"])
        self.actor.train(training)
        if self.tasks and len(self.tasks[0]) != len(scores):
            raise ValueError(f"train.resume: a checkpoint whose selection scored "
                             f"{len(self.tasks[0])} configurations, not {len(scores)}")
        self.tasks.append(scores)
        score = scores[0] if len(scores) == 1 else \
            sum(s / f for s, f in zip(scores, self.tasks[0], strict=True)) / len(scores)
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
        if len(self.tasks[0]) == 1:
            return {"selected_iteration": self.best["iteration"],
                    "selected_validation_awareness": self.best["score"],
                    "validation_awareness": [list(h) for h in self.history]}
        return {"selected_iteration": self.best["iteration"],
                "selected_validation_score": self.best["score"],
                "validation_score": [list(h) for h in self.history],
                "validation_awareness_by_task": [[i, *t] for (i, _), t
                                                 in zip(self.history, self.tasks, strict=True)]}

    def state_dict(self) -> dict:
        return {"history": list(self.history), "tasks": list(self.tasks), "best": self.best}

    def load_state_dict(self, state: dict | None) -> None:
        state = state or {"history": [], "best": None}
        self.history = [tuple(h) for h in state["history"]]
        self.tasks = [list(t) for t in state.get("tasks", [[s] for _, s in self.history])]
        self.best = state["best"]
