"""The actor: its network's logits over the moves of eq. (6), masked by the shield where the
env has one, optionally a residual on a baseline's moves; and :class:`RolloutPolicy`, the same
actor as rollouts run it.

Both algorithms use the same decentralised actors (each agent acts on its own observation,
section III-B-2). With ``model.prior`` set to a baseline, the actor is a residual policy: its
logits are the network's plus ``model.prior_logit`` on the move that baseline would take, so
it starts as the baseline and PPO learns where to leave it (it then reads what the baseline
reads: every agent's position, for ``formation_local`` only its linked neighbours', for
``formation_tree`` those and the hop counts relayed over the links). A team built so has a
hand-written controller picking most of its moves, and every report says so.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torch.distributions import Categorical
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import MaskedCategorical, ProbabilisticActor

from covrl.baselines import BASELINES
from covrl.envs.compiled import Compiled
from covrl.envs.grid import HOLD, OPPOSITE
from covrl.envs.shield import MASK
from covrl.learning.models import inputs_of, network

ACTION = ("agents", "action")
ALIVE = ("agents", "alive")
PRIOR_ACTION = ("agents", "prior_action")  # the prior's move, as the actor writes it
# the same move as the rollout policy keeps it for the loss, under a key no actor writes: a
# rollout of TorchRL's env.rollout carries an actor's outputs into the next step's input
ROLLOUT_PRIOR = ("agents", "rollout_prior")
LAST_MOVE = ("agents", "last_move")  # the env's last_move option: each agent's previous move
BAR = 1e4  # taken off a barred move's logit: never its argmax, sampled with p < e^-1000


def bar_reversal(logits: torch.Tensor, last_move: torch.Tensor, back: torch.Tensor,
                 unless: torch.Tensor | None = None) -> torch.Tensor:
    """``logits`` with ``BAR`` taken off each agent's move that undoes its last move
    (``back``: :data:`~covrl.envs.grid.OPPOSITE` as a tensor; holding undoes nothing), unless
    that move is ``unless``'s (a prior's move)."""
    undo = back[last_move]
    barred = undo != HOLD if unless is None else (undo != unless) & (undo != HOLD)
    return logits - BAR * (nn.functional.one_hot(undo, logits.shape[-1]) * barred.unsqueeze(-1))


class NoReversal(TensorDictModuleBase):
    """A network's logits with the move that undoes the agent's own last move barred
    (``model.no_reversal`` without a prior): a deterministic policy whose view hardly changes
    between two steps otherwise falls into a two-step cycle. A hand-written rule on the
    moves, like the shield, not a controller; every report names it."""

    def __init__(self, logits: TensorDictModule):
        super().__init__()
        self.logits = logits
        self.in_keys = list(dict.fromkeys([*logits.in_keys, LAST_MOVE]))
        self.out_keys = list(logits.out_keys)
        self.register_buffer("back", torch.tensor(OPPOSITE), persistent=False)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        key = self.logits.out_keys[0]
        logits = self.logits(td.select(*self.logits.in_keys)).get(key)
        return td.set(key, bar_reversal(logits, td.get(LAST_MOVE), self.back))


class ResidualLogits(TensorDictModuleBase):
    """The network's logits plus ``bonus`` on the move ``prior`` (a baseline) takes:
    ``logits + bonus * one_hot(prior's move)`` (residual policy learning, Silver et al. 2018).
    The prior's move is written to ``("agents", "prior_action")``, so rollouts keep it. Where
    ``td`` holds ``ROLLOUT_PRIOR`` (the loss's minibatches, made of :class:`RolloutPolicy`'s
    frames) the move is read from there instead of running the prior again: the prior is a
    function of what it reads.

    With ``no_reversal`` an agent may not undo its previous move (``("agents", "last_move")``,
    its own) unless the prior's move undoes it too: that move's logit loses ``BAR``. A
    deterministic residual can otherwise fall into a two-step cycle, leaving the prior where
    the prior would go on and returning where it agrees with it."""

    def __init__(self, logits: TensorDictModule, prior: TensorDictModuleBase, bonus: float,
                 no_reversal: bool = False):
        super().__init__()
        self.logits, self.prior, self.bonus, self.no_reversal = logits, prior, bonus, no_reversal
        # the prior reads which agents work where the env says so (ALIVE, always from CoverageEnv)
        self.in_keys = list(dict.fromkeys([*logits.in_keys, *prior.in_keys, ALIVE,
                                           *([LAST_MOVE] if no_reversal else [])]))
        self.out_keys = [*logits.out_keys, PRIOR_ACTION]
        self.register_buffer("back", torch.tensor(OPPOSITE), persistent=False)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        move = td.get(ROLLOUT_PRIOR, None)  # the loss's frames have it
        if move is None:  # it writes its move into a copy of what it reads, no action of td
            move = self.prior(td.select(*self.prior.in_keys, ALIVE, strict=False))[ACTION]
        key = self.logits.out_keys[0]
        logits = self.logits(td.select(*self.logits.in_keys)).get(key)
        logits = logits + self.bonus * nn.functional.one_hot(move, logits.shape[-1])
        if self.no_reversal:
            logits = bar_reversal(logits, td.get(LAST_MOVE), self.back, unless=move)
        return td.set(key, logits).set(PRIOR_ACTION, move)


def make_actor(env, model_cfg, device) -> ProbabilisticActor:
    """Section IV: hidden layers of ``num_cells`` then 5 logits, a categorical over eq. (6)
    (masked by the shield where the env has one). Deterministic exploration (evaluation)
    takes the most likely allowed action. Rollouts run it as :class:`RolloutPolicy`."""
    n_actions = env.full_action_spec_unbatched[ACTION].space.n
    logits = TensorDictModule(network(env, model_cfg, n_actions, False, device),
                              in_keys=inputs_of(env, model_cfg)[0],
                              out_keys=[("agents", "logits")])
    no_reversal = model_cfg.no_reversal
    if no_reversal and LAST_MOVE not in env.observation_spec.keys(True):
        raise ValueError("model.no_reversal=true is not allowed without env.last_move=true "
                         "(the rule reads each agent's previous move)")
    if model_cfg.prior is not None:
        if model_cfg.prior not in BASELINES:
            raise ValueError(f"model.prior={model_cfg.prior!r} is not allowed: model.prior "
                             f"must be null or one of {sorted(BASELINES)}")
        if not model_cfg.prior_logit > 0:
            raise ValueError(f"model.prior_logit={model_cfg.prior_logit!r} is not allowed: "
                             f"model.prior_logit must be > 0")
        logits = ResidualLogits(logits, BASELINES[model_cfg.prior].build(env),
                                model_cfg.prior_logit, no_reversal)
    elif no_reversal:
        logits = NoReversal(logits)
    masked = MASK in env.observation_spec.keys(True)
    return ProbabilisticActor(
        module=logits,
        spec=env.full_action_spec_unbatched,
        in_keys={"logits": ("agents", "logits"), **({"mask": MASK} if masked else {})},
        out_keys=[ACTION],
        distribution_class=MaskedCategorical if masked else Categorical,
        return_log_prob=True,
    )


class RolloutPolicy(TensorDictModuleBase):
    """What ``actor`` (:func:`make_actor`) does in a rollout, with no gradient: its logits (and
    a residual actor's prior move), then a move drawn from its categorical (masked by the
    shield where the actor is) under RANDOM exploration, its most likely move otherwise, and
    that move's log-probability, under the keys the actor writes (a residual actor's prior
    move under ``ROLLOUT_PRIOR`` too, which the loss reads); the actor's parameters.

    ``ProbabilisticActor`` builds a distribution object and walks its tensordicts at every
    call, which at the training's B = 10 costs more than its network (``docs/performance.md``).
    Here one function gives the logits, their normalisation and the probabilities, as
    ``torch.distributions.Categorical`` computes them; with ``compile`` it runs through
    ``torch.compile`` (one graph per batch shape, :class:`~covrl.envs.compiled.Compiled`).
    The draw stays outside it: ``torch.multinomial`` on torch's default generator, the call
    the actor's distribution makes, so the eager policy draws the actor's very moves. The loss
    still runs ``actor``, whose ratio to these log-probabilities starts at 1."""

    def __init__(self, actor: ProbabilisticActor, compile: bool = False):
        super().__init__()
        self.logits, sampler = actor[0], actor[1]
        self.masked = MASK in actor.in_keys
        self.in_keys = actor.in_keys
        self.keeps_prior = PRIOR_ACTION in self.logits.out_keys
        self.out_keys = [*self.logits.out_keys, *([ROLLOUT_PRIOR] if self.keeps_prior else []),
                         ACTION, sampler.log_prob_key]
        self.default_interaction = sampler.default_interaction_type
        self.scores = self.probabilities
        if compile:
            compiled = torch.compile(self.probabilities, dynamic=False,
                                     options={"guard_filter_fn": not_on_tensorclass_memo})
            self.scores = Compiled(self.probabilities, compiled, "the rollout policy",
                                   batch_shape)

    def probabilities(self, td: TensorDictBase):
        """The logits module's outputs, the normalised (masked) logits and their softmax."""
        out = self.logits(td.copy()).select(*self.logits.out_keys)
        logits = out.get(self.logits.out_keys[0])
        if self.masked:
            logits = logits.masked_fill(~td.get(MASK), float("-inf"))
        normalised = logits - logits.logsumexp(-1, keepdim=True)
        return out, normalised, normalised.softmax(-1)

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        out, normalised, probs = self.scores(td.select(*self.in_keys))
        if (exploration_type() or self.default_interaction) is ExplorationType.RANDOM:
            flat = probs.reshape(-1, probs.shape[-1])
            action = torch.multinomial(flat, 1, True).reshape(probs.shape[:-1])
        else:  # the distribution's mode, as the actor's deterministic sample
            action = probs.argmax(-1)
        log_prob = normalised.gather(-1, action.unsqueeze(-1)).squeeze(-1)
        if self.keeps_prior:
            out.set(ROLLOUT_PRIOR, out.get(PRIOR_ACTION))
        return td.update(out).set(ACTION, action).set(self.out_keys[-1], log_prob)


def batch_shape(td: TensorDictBase) -> str:
    return f"B={', '.join(map(str, td.batch_size))}"


def not_on_tensorclass_memo(guards) -> list[bool]:
    """Every guard but those on the size of tensordict's cache of which classes are
    tensorclasses: it grows when the loss first runs, which recompiled the policy (1-3 s)."""
    return ["_TENSORCLASS_MEMO" not in guard.name for guard in guards]
