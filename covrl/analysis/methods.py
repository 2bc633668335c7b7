"""What a run is: a baseline or a trained team, which frozen recipe, and what it is made of.

Read from the run's resolved config (``results.json["config"]``), never from a typed list:

- a run whose config has a ``baseline`` key is that controller (``config.baseline.name``);
- any other run is a trained team, named by the frozen recipe (:mod:`covrl.analysis.recipes`)
  its config matches: every ``env``, ``model`` and ``train`` key that is not a task key equals
  the recipe's composed value, and the algorithm is the recipe's pin, if it has one. A key a
  run lacks (a run older than the option) counts as the option's base default: what the code
  did before the option existed. Runs committed before the recipes were frozen record old
  names in ``config.recipe``; matching the config names them all the same way.

A trained run that matches no recipe is ``custom`` with its ingredients, never dropped;
:func:`unmatched_note` says why (its first key that differs from the nearest recipe).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache

from covrl.analysis.recipes import SECTIONS, Recipe, algorithms, base_sections, frozen_recipes

# Keys that vary freely within a recipe: the task a recipe is trained on, and bookkeeping.
TASK_KEYS = frozenset({
    ("env", "n_agents"), ("env", "sensing_radius"), ("env", "comm_range"),
    ("env", "grid_size"), ("env", "obstacles"), ("env", "failure_prob"), ("env", "beta"),
    ("env", "compile"), ("env", "max_steps"),
    ("train", "seed"), ("train", "resume"), ("train", "checkpoint_every"),
    # saved rounds taken in place of labelling them, only from a run that labelled and drove
    # them as this one would (covrl.learning.imitation.placement): bookkeeping, like resume
    ("train", "dagger_data"),
})
# Options being removed from the code, at the value that means "off": a run with one of them
# at any other value matches no recipe, and at this value the key is left out of the match.
REMOVED = {("train", "lr_final"): None, ("train", "entropy_coef_final"): None,
           ("train", "explorers"): "all", ("train", "prior_coef"): 0.0,
           ("train", "warm_start"): None, ("model", "agent_index"): 0,
           ("model", "input_norm"): False, ("model", "conv"): [], ("env", "h_O"): 0.0}
REMOVED_REWARDS = ("team", "refresh")  # env.reward values being removed
WARM_START_KEYS = ("warm_start_episodes", "warm_start_epochs", "warm_start_rounds")
RENAMED = {("train", "warm_start_critic_iterations"): ("train", "critic_only_iterations")}
CUSTOM = "custom"


@dataclass(frozen=True, order=True)
class Method:
    """How the tables name a group of runs.

    ``recipe``: the frozen recipe, ``custom`` for a trained run that matches none, None for a
    baseline; ``algo`` the algorithm (None for a baseline); ``baseline``: the controller's
    name; ``ingredients``: ``((title, text), ...)`` read from the config; ``prior``: the
    hand-written controller whose moves the team takes with PPO's logits added (None: none);
    ``family``: the recipe's family (:class:`covrl.analysis.recipes.Recipe`), whose IPPO and
    MAPPO are compared with each other; ``reference``: a controller that reads the whole state
    and plans on the exact model (``upper_reference`` in its config), shown but never the best
    baseline.
    """

    rank: tuple  # the stable display order; compared first
    recipe: str | None
    algo: str | None
    baseline: str | None = None
    ingredients: tuple = ()
    prior: str | None = None
    family: str | None = None
    reference: bool = False  # an upper reference (the centralised teacher): no best baseline
    learner: str = "PPO"  # how the team learned: PPO, DAgger (imitation) or DAgger + PPO

    @property
    def trained(self) -> bool:
        return self.baseline is None

    @property
    def label(self) -> str:
        """``tree_residual_mappo_v1 MAPPO``, ``custom MAPPO`` (see :attr:`ingredients`),
        ``greedy``: the name in a table cell."""
        return self.baseline if not self.trained else f"{self.recipe} {self.algo.upper()}"

    @property
    def title(self) -> str:
        """The human-facing name: ``formation_tree + PPO residual (tree_residual_mappo_v1,
        MAPPO)`` where a hand-written controller picks the moves, ``PPO (paper, IPPO)``
        otherwise, ``greedy (baseline)``."""
        if self.reference:
            return f"{self.baseline} (centralised teacher, an upper reference)"
        if not self.trained:
            return f"{self.baseline} (baseline)"
        what = f"{self.prior} + {self.learner} residual" if self.prior else self.learner
        return f"{what} ({self.recipe}, {self.algo.upper()})"

    @property
    def custom(self) -> bool:
        return self.recipe == CUSTOM


@dataclass(frozen=True)
class Match:
    """The recipe a trained run's config matches (None: none), and, where none, the nearest
    recipe and the first key that differs from it (``section.key: run value, recipe value``)."""

    recipe: str | None
    nearest: str
    why: str


def _flat(config: dict) -> dict[tuple[str, str], object]:
    """``{(section, key): value}`` of a config's env, model and train, the renamed keys under
    their new names."""
    flat = {(s, k): v for s in SECTIONS for k, v in (config.get(s) or {}).items()}
    return {RENAMED.get(key, key): value for key, value in flat.items()}


def _removed_option(flat: dict) -> str | None:
    """The first option being removed that a run uses (``"train.lr_final=0.0"``), or None."""
    if flat.get(("env", "reward")) in REMOVED_REWARDS:
        return f"env.reward={flat[('env', 'reward')]}"
    for key, off in REMOVED.items():
        if key in flat and not _equal(flat[key], off):
            return f"{'.'.join(key)}={flat[key]}"
    return None


def _equal(a, b) -> bool:
    """Config values equal as the code reads them (``5`` and ``5.0``; ``false`` and ``0``;
    lists and tuples)."""
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(map(_equal, a, b))
    return a == b


def _compared(flat: dict, algo: str) -> dict:
    """The run's keys that name its recipe, with a missing key at its base default."""
    base = {(s, k): v for s in SECTIONS for k, v in base_sections()[s].items()}
    base = {RENAMED.get(key, key): value for key, value in base.items()}
    keys = (set(flat) | set(base)) - TASK_KEYS - set(REMOVED)
    if flat.get(("train", "warm_start")) is None:  # its other keys do nothing then
        keys -= {("train", k) for k in WARM_START_KEYS}
    if algo != "mappo":  # read by MAPPO's critic only
        keys.discard(("model", "critic_state"))
    return {key: flat.get(key, base.get(key)) for key in keys}


def _differences(compared: dict, recipe: Recipe, algo: str) -> list[str]:
    """What differs between a run and ``recipe``, sorted by key; the algorithm first."""
    found = [] if recipe.algo in (None, algo) else [f"algo: {algo}, recipe {recipe.algo}"]
    sections = {RENAMED.get((s, k), (s, k)): v for s in SECTIONS
                for k, v in recipe.sections[s].items()}
    for key in sorted(compared):
        ours = sections.get(key, REMOVED.get(key))
        if not _equal(compared[key], ours):
            found.append(f"{'.'.join(key)}: {compared[key]!r}, recipe {ours!r}")
    return found


def match_recipe(config: dict) -> Match:
    """The frozen recipe a trained run's resolved config is an instance of."""
    algo = config["algo"]["name"]
    flat = _flat(config)
    removed = _removed_option(flat)
    compared = _compared(flat, algo)
    # nearest: fewest differences, then a recipe that allows the run's algorithm
    scored = [(len(d), r.algo not in (None, algo), i, d, r.name)
              for i, r in enumerate(frozen_recipes()) for d in [_differences(compared, r, algo)]]
    *_, differs, nearest = min(scored, key=lambda s: s[:3])
    if removed is not None:
        return Match(None, nearest, f"uses an option being removed, {removed}")
    if differs:
        return Match(None, nearest, differs[0])
    return Match(nearest, nearest, "")


def _cells(value) -> str:
    return "-".join(map(str, value)) if isinstance(value, list | tuple) else str(value)


def learner(config: dict) -> str:
    """``PPO``, ``DAgger`` (imitation of the centralised teacher alone), ``DAgger + PPO``, or
    ``behaviour cloning`` (``+ PPO``) where the teacher drove every step."""
    train = config.get("train", {})
    if not train.get("dagger_iterations"):
        return "PPO"
    beta = train.get("dagger_beta", base_sections()["train"]["dagger_beta"])
    imitation = "behaviour cloning" if beta == 1 else "DAgger"
    return f"{imitation} + PPO" if train.get("episodes") else imitation


def _network(model: dict) -> str:
    """``256-256`` (an MLP's hidden layers), ``gnn: 2 rounds of messages, 128 wide, head 128``
    (``, reads its last move`` where it does)."""
    cells = _cells(model.get("num_cells", base_sections()["model"]["num_cells"]))
    if model.get("name", "mlp") != "gnn":
        return cells
    last = ", reads its last move" if "last_move" in model.get("inputs", ()) else ""
    return f"gnn: {model['rounds']} rounds of messages, {model['hidden']} wide, head {cells}{last}"


def ingredients(config: dict) -> tuple[tuple[str, str], ...]:
    """What a trained team is made of, from its config: ``((title, text), ...)``."""
    env, model, train = config.get("env", {}), config.get("model", {}), config.get("train", {})
    algo = config["algo"]["name"]
    prior = model.get("prior")
    logit = model.get("prior_logit", base_sections()["model"].get("prior_logit"))
    if algo == "mappo":
        critic = "global state" if model.get("critic_state") else "all agents' inputs"
    else:
        critic = "own inputs"
    return (("hand-written prior", f"{prior} picks the moves (PPO adds logits to +{logit:g} on "
             "its move)" if prior else "none"),
            ("shield", "yes" if env.get("shield") else "no"),
            ("move rule", ("no undoing its own last move" + (" unless the prior does" if prior
                                                             else ""))
             if model.get("no_reversal") else "none"),
            ("shared parameters", "yes" if model.get("share_params") else "no"),
            ("critic input", critic),
            ("reward", str(env.get("reward", base_sections()["env"]["reward"]))),
            ("network", _network(model)),
            ("teacher", _teacher(train)))


def _teacher(train: dict) -> str:
    """How a team imitated the centralised teacher, or ``none``."""
    rounds = train.get("dagger_iterations")
    if not rounds:
        return "none"
    defaults = base_sections()["train"]
    beta = train.get("dagger_beta", defaults["dagger_beta"])
    how = "behaviour cloning: the teacher drives" if beta == 1 else f"DAgger, beta {beta:g}"
    every = train.get("dagger_label_every", 1)
    if every > 1:
        how += f", one step in {every} labelled"
    momentum = train.get("teacher_momentum", 0.0)
    if momentum:
        how += f", teacher momentum {momentum:g}"
    if train.get("dagger_symmetries", False):
        how += ", the grid's symmetries"
    tau = train.get("dagger_temperature", 0.0)
    if tau:
        how += f", soft labels at temperature {tau:g}"
    who = train.get("teacher", "rollout")
    who = "the centralised teacher" if who == "rollout" else f"the {who} baseline"
    return f"imitates {who} ({rounds} rounds, {how}), which only labels"


@cache
def _recipe_rank() -> dict[str, int]:
    return {r.name: i for i, r in enumerate(frozen_recipes())}


@cache
def _family() -> dict[str, str]:
    return {r.name: r.family for r in frozen_recipes()}


def family_members(family: str) -> list[str]:
    """The frozen recipes of a family, in their stable order."""
    return [r.name for r in frozen_recipes() if r.family == family]


def method_of(result: dict) -> Method:
    """The :class:`Method` of one ``results.json`` (or ``evaluation.json``)."""
    config = result["config"]
    if "baseline" in config:
        name = config["baseline"]["name"]
        return Method((2, name), None, None, baseline=name,
                      reference=bool(config["baseline"].get("upper_reference", False)))
    algo = config["algo"]["name"]
    recipe = match_recipe(config).recipe
    parts = ingredients(config)
    prior = (config.get("model") or {}).get("prior")
    if recipe is None:  # custom runs of one algorithm and ingredients are one group
        return Method((1, parts, algo), CUSTOM, algo, ingredients=parts, prior=prior,
                      learner=learner(config))
    family = _family()[recipe]
    rank = (0, _recipe_rank()[family], algorithms().index(algo) if algo in algorithms() else 99)
    return Method(rank, recipe, algo, ingredients=parts, prior=prior, family=family,
                  learner=learner(config))


def unmatched_note(results: Iterable[dict]) -> str | None:
    """One line for the trained runs that match no frozen recipe: how many, and their first
    differing key, counted; None if every run matches."""
    whys = Counter()
    total = 0
    for result in results:
        if "baseline" in result["config"]:
            continue
        total += 1
        match = match_recipe(result["config"])
        if match.recipe is None:
            whys[f"{match.why} (nearest {match.nearest})"] += 1
    if not whys:
        return None
    return (f"covrl-report: {sum(whys.values())} of {total} trained runs match no frozen recipe "
            "and are labelled custom: " + "; ".join(f"{n} × {why}" for why, n in
                                                    sorted(whys.items(), key=lambda w: -w[1])))


def palette_index(method: Method) -> int | None:
    """A frozen recipe's method's place among every (recipe, algorithm) the recipes allow,
    the latest recipe first (its colour in every figure: the strongest for the newest);
    None for other methods."""
    if method.custom or not method.trained:
        return None
    order = [(r.name, a) for r in frozen_recipes()[::-1] for a in algorithms()
             if r.algo in (None, a)]
    return order.index((method.recipe, method.algo))
