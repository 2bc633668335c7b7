"""Actor, critic and PPO loss builders; the one place where IPPO and MAPPO differ.

Both algorithms use the same decentralised actors (each agent acts on its own observation,
section III-B-2). The critic of IPPO sees its own agent's observation; the critic of MAPPO
sees every agent's observation (``AgentMLP(centralized=True)``). That flag,
``algo.centralised_critic``, is the whole difference; with ``model.critic_state`` MAPPO's
critic reads the env's global state instead (:class:`StateValues`), still a choice of the
critic alone.

What an agent observes is ``model.inputs``: keys under ``"agents"``, flattened per agent and
concatenated (``observation``, the paper's, or the learning views of
:mod:`covrl.envs.views`). Where the env outputs the shield's ``("agents", "action_mask")``,
the actor samples only allowed moves (``MaskedCategorical``). With ``model.prior`` set to a
baseline, the actor is a residual policy: its logits are the network's plus
``model.prior_logit`` on the move that baseline would take, so it starts as the baseline and
PPO learns where to leave it (it then reads what the baseline reads: every agent's position,
for ``formation_local`` only its linked neighbours', for ``formation_tree`` those and the hop
counts relayed over the links).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torch.distributions import Categorical
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import MaskedCategorical, PopArtValueNorm, ProbabilisticActor, ValueOperator
from torchrl.objectives.multiagent import IPPOLoss, MAPPOLoss

from covrl.baselines import BASELINES
from covrl.envs.compiled import Compiled
from covrl.envs.grid import HOLD, OPPOSITE
from covrl.envs.shield import MASK

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}
ACTION = ("agents", "action")
ALIVE = ("agents", "alive")
PRIOR_ACTION = ("agents", "prior_action")  # the prior's move, kept for train.prior_coef
# the same move as the rollout policy keeps it for the loss, under a key no actor writes: a
# rollout of TorchRL's env.rollout carries an actor's outputs into the next step's input
ROLLOUT_PRIOR = ("agents", "rollout_prior")
LAST_MOVE = ("agents", "last_move")  # the env's last_move option: each agent's previous move
# eq. (8) times train.reward_scale, what GAE reads (covrl.train.ppo_update writes it)
LEARNING_REWARD = ("agents", "learning_reward")
EXPLORER = ("agents", "explorer")  # with train.explorers=one: the agent of its env that sampled
BAR = 1e4  # taken off a barred move's logit: never its argmax, sampled with p < e^-1000


class ConvEncoder(nn.Module):
    """A map input ``[..., N, C, H, W]`` -> features ``[..., N, F]``: 3x3 convolutions of
    ``channels`` (the first with stride 1, the others 2, each padded by 1), ReLU after each,
    flattened. One encoder for all agents, or one per agent (``share_params=False``: a grouped
    convolution, every agent's weights apart, in one call)."""

    def __init__(self, in_channels: int, channels: list[int], n_agents: int,
                 share_params: bool, device=None):
        super().__init__()
        self.groups = 1 if share_params else n_agents
        layers, c_in = [], in_channels
        for k, c_out in enumerate(channels):
            layers += [nn.Conv2d(c_in * self.groups, c_out * self.groups, 3,
                                 stride=1 if k == 0 else 2, padding=1, groups=self.groups,
                                 device=device), nn.ReLU()]
            c_in = c_out
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead, (n, c, h, w) = x.shape[:-4], x.shape[-4:]
        x = x.reshape(-1, c, h, w) if self.groups == 1 else x.reshape(-1, n * c, h, w)
        out = self.net(x)
        return out.reshape(*lead, n, -1)


class InputNorm(nn.Module):
    """Input normalisation (``model.input_norm``): each feature less its running mean, over
    its running standard deviation, clipped to +-``CLIP``, as Stable-Baselines3's
    ``VecNormalize`` normalises observations. The statistics cover every frame of every agent
    passed to :meth:`update` (the training loop's collected batches, Chan et al.'s parallel
    update of mean and variance); before the first update it is the identity. They are
    buffers, so a checkpoint holds them and an evaluation reads the training's last ones."""

    CLIP, EPS = 10.0, 1e-8

    def __init__(self, n_features: int, device=None):
        super().__init__()
        self.register_buffer("mean", torch.zeros(n_features, device=device))
        self.register_buffer("var", torch.ones(n_features, device=device))
        self.register_buffer("count", torch.zeros((), device=device))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Add the frames ``x`` ``[..., F]`` to the statistics (in place)."""
        x = x.reshape(-1, x.shape[-1]).to(self.mean.dtype)
        n = x.shape[0]
        batch_var, batch_mean = torch.var_mean(x, 0, correction=0)
        delta, total = batch_mean - self.mean, self.count + n
        m2 = self.var * self.count + batch_var * n + delta.square() * self.count * n / total
        self.mean.add_(delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.mean) * torch.rsqrt(self.var + self.EPS)).clamp(-self.CLIP, self.CLIP)


class OnInputs(nn.Module):
    """``net`` on each agent's inputs, each made a feature vector by its encoder (flattening
    its trailing dimensions, or a :class:`ConvEncoder` for a map) and concatenated, then
    normalised where ``norm`` is an :class:`InputNorm`. One module, so the concatenation is
    not a key the collector would store with every frame (the paper's observation alone is
    72 MB per iteration)."""

    def __init__(self, net: nn.Module, encoders: list[nn.Module], agent_index: int = 0,
                 norm: InputNorm | None = None):
        super().__init__()
        self.net, self.encoders, self.norm = net, nn.ModuleList(encoders), norm
        self.agent_index = agent_index  # K: append each agent's index, one-hot over K; 0: not

    def features(self, *inputs: torch.Tensor) -> list[torch.Tensor]:
        out = [encode(x) for encode, x in zip(self.encoders, inputs, strict=True)]
        if self.agent_index:
            lead, n = out[0].shape[:-2], out[0].shape[-2]  # [..., N]
            eye = torch.eye(n, self.agent_index, device=out[0].device, dtype=out[0].dtype)
            out.append(eye.expand(*lead, n, self.agent_index))
        return out

    def joined(self, *inputs: torch.Tensor) -> torch.Tensor:
        """The features ``[..., N, F]`` the network reads, before any normalisation."""
        flat = self.features(*inputs)
        # one input needs no copy (cat would make one of the paper's 902 floats per agent)
        return flat[0] if len(flat) == 1 else torch.cat(flat, -1)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = self.joined(*inputs)
        return self.net(x if self.norm is None else self.norm(x))


class StateValues(OnInputs):
    """MAPPO's critic on the env's global state ``state [..., F]`` (``model.critic_state``):
    one network reads it, with one output per agent, ``[..., N, 1]``. Its first layer is
    N times narrower than that of a critic on every agent's observation (the state holds one
    map, the team's, where the observations hold N)."""

    def joined(self, state: torch.Tensor) -> torch.Tensor:
        return state.unsqueeze(-2)  # [..., 1, F]: one reader

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return super().forward(state).transpose(-1, -2)


def update_input_norms(batch: TensorDictBase, *modules: nn.Module) -> None:
    """Add ``batch``'s frames to the statistics of every :class:`InputNorm` in ``modules``
    (the actor and the critic), each from the keys its network reads. In place: the loss
    module runs the same buffers."""
    for wrapper in (m for module in modules for m in module.modules()):
        if isinstance(wrapper, TensorDictModule) and isinstance(wrapper.module, OnInputs) \
                and wrapper.module.norm is not None:
            with torch.no_grad():
                joined = wrapper.module.joined(*(batch.get(k) for k in wrapper.in_keys))
            wrapper.module.norm.update(joined)


def _inputs(env, model_cfg) -> tuple[list, list[int], int]:
    """The keys of ``model.inputs``, their numbers of trailing dims after ``[B, N]``, and the
    number of features ``F`` they flatten to."""
    specs = env.observation_spec["agents"]
    missing = [k for k in model_cfg.inputs if k not in specs.keys()]
    if missing:
        raise ValueError(f"model.inputs={list(model_cfg.inputs)} is not allowed: the env "
                         f"outputs no {missing} (local_view needs env.view_radius > 0, "
                         f"coarse_view env.coarse_size > 0)")
    shapes = [specs[k].shape[2:] for k in model_cfg.inputs]
    return ([("agents", k) for k in model_cfg.inputs], [len(s) for s in shapes],
            sum(s.numel() for s in shapes))


class AgentMLP(nn.Module):
    """One MLP per agent, or one for all (``share_params``), on ``[..., N, F]`` inputs, out
    ``[..., N, n_outputs]``; ``centralized``: each agent's MLP reads every agent's inputs.

    What TorchRL's ``MultiAgentMLP`` computes, without its ``vmap`` and
    ``TensorDict.to_module`` on every call: those cost the paper's four 902-256-256 actors
    0.96 ms a call at the training's B = 10 (0.32 ms here) and 47 ms a minibatch forward and
    backward (32 ms here), ``docs/performance.md``. Per-agent layers are one batched matmul
    over weights ``[N, in, out]``; shared layers one matmul over all agents. Initialised as
    ``nn.Linear`` is: weights and biases uniform in +-1/sqrt(fan_in).
    """

    def __init__(self, n_inputs: int, n_outputs: int, n_agents: int, centralized: bool,
                 share_params: bool, num_cells: list[int], activation: type[nn.Module],
                 device=None):
        super().__init__()
        self.n_agents = n_agents
        self.centralized = centralized
        sizes = [n_inputs * n_agents if centralized else n_inputs, *num_cells, n_outputs]
        groups = 1 if share_params else n_agents
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = fan_in ** -0.5
            for params, shape in ((self.weights, (groups, fan_in, fan_out)),
                                  (self.biases, (groups, 1, fan_out))):
                params.append(nn.Parameter(torch.empty(shape, device=device)
                                           .uniform_(-bound, bound)))
        self.activation = activation()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead, (n, f) = x.shape[:-2], x.shape[-2:]
        x = x.reshape(-1, n, f)  # [L, N, F]
        shared = self.weights[0].shape[0] == 1
        if self.centralized:
            h = x.flatten(1).unsqueeze(0)  # [1, L, N*F]: one input for every agent's MLP
        elif shared:
            h = x.reshape(1, -1, f)  # [1, L*N, F]: all agents in one matmul, with no copy
        else:
            h = x.transpose(0, 1)  # [N, L, F]: each agent its own
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w) if h.shape[0] == w.shape[0] else torch.matmul(h, w) + b
            if k < len(self.weights) - 1:
                h = self.activation(h)
        if shared and not self.centralized:
            return h.reshape(*lead, n, h.shape[-1])
        h = h.transpose(0, 1)  # [L, N or 1, out]
        return h.expand(-1, self.n_agents, -1).reshape(*lead, self.n_agents, h.shape[-1])


def _network(env, model_cfg, n_outputs: int, centralized: bool, device) -> OnInputs:
    """The inputs of ``model.inputs``, each map input (``[C, H, W]`` per agent) through its
    own :class:`ConvEncoder` where ``model.conv`` lists channels, the others flattened; then
    an :class:`AgentMLP`."""
    in_keys, dims, n_inputs = _inputs(env, model_cfg)
    specs = env.observation_spec["agents"]
    if model_cfg.conv and 3 not in dims:
        raise ValueError(f"model.conv={list(model_cfg.conv)} is not allowed with "
                         f"model.inputs={list(model_cfg.inputs)}: convolutions need a map "
                         f"input (local_view, coarse_view); model.conv=[] for none")
    encoders = [ConvEncoder(specs[k].shape[2], list(model_cfg.conv), env.n_agents,
                            model_cfg.share_params, device)
                if model_cfg.conv and d == 3 else nn.Flatten(-d)
                for (_, k), d in zip(in_keys, dims, strict=True)]
    if model_cfg.conv:
        with torch.no_grad():
            zeros = [torch.zeros(specs[k].shape, device=device) for _, k in in_keys]
            n_inputs = sum(e(z).shape[-1] for e, z in zip(encoders, zeros, strict=True))
    index = model_cfg.agent_index
    if index and index < env.n_agents or index < 0:
        raise ValueError(f"model.agent_index={index!r} is not allowed: model.agent_index must "
                         f"be 0 (off) or at least n_agents={env.n_agents} (the width of the "
                         f"one-hot index)")
    input_norm = model_cfg.get("input_norm", False)  # runs saved before it have none
    if input_norm and model_cfg.conv:
        raise ValueError(f"model.input_norm=true is not allowed with model.conv="
                         f"{list(model_cfg.conv)}: it normalises the flattened inputs of an "
                         f"MLP; model.conv=[] for none")
    mlp = AgentMLP(n_inputs + index, n_outputs, env.n_agents, centralized,
                   model_cfg.share_params, list(model_cfg.num_cells),
                   ACTIVATIONS[model_cfg.activation], device)
    return OnInputs(mlp, encoders, index,
                    InputNorm(n_inputs + index, device) if input_norm else None)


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
            back = self.back[td.get(LAST_MOVE)]
            barred = (back != move) & (back != HOLD)
            logits = logits - BAR * (nn.functional.one_hot(back, logits.shape[-1]) *
                                     barred.unsqueeze(-1))
        return td.set(key, logits).set(PRIOR_ACTION, move)


def make_actor(env, model_cfg, device) -> ProbabilisticActor:
    """Section IV: hidden layers of ``num_cells`` then 5 logits, a categorical over eq. (6)
    (masked by the shield where the env has one). Deterministic exploration (evaluation)
    takes the most likely allowed action. Rollouts run it as :class:`RolloutPolicy`."""
    n_actions = env.full_action_spec_unbatched[ACTION].space.n
    in_keys = _inputs(env, model_cfg)[0]
    logits = TensorDictModule(_network(env, model_cfg, n_actions, False, device),
                              in_keys=in_keys, out_keys=[("agents", "logits")])
    if model_cfg.get("prior") is not None:  # runs saved before model.prior have none
        if model_cfg.prior not in BASELINES:
            raise ValueError(f"model.prior={model_cfg.prior!r} is not allowed: model.prior "
                             f"must be null or one of {sorted(BASELINES)}")
        if not model_cfg.prior_logit > 0:
            raise ValueError(f"model.prior_logit={model_cfg.prior_logit!r} is not allowed: "
                             f"model.prior_logit must be > 0")
        no_reversal = model_cfg.get("no_reversal", False)  # runs saved before it have none
        if no_reversal and LAST_MOVE not in env.observation_spec.keys(True):
            raise ValueError("model.no_reversal=true is not allowed without env.last_move=true "
                             "(the rule reads each agent's previous move)")
        logits = ResidualLogits(logits, BASELINES[model_cfg.prior](env),
                                model_cfg.prior_logit, no_reversal)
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
    still runs ``actor``, whose ratio to these log-probabilities starts at 1.

    With ``one_explorer`` (``train.explorers=one``), under RANDOM exploration one agent of
    each env, drawn anew each step, samples its move and the others take their most likely
    one, as the whole team does when it is evaluated; ``EXPLORER`` marks the agent that
    sampled, and the loss learns from its frames only (:func:`make_loss`)."""

    def __init__(self, actor: ProbabilisticActor, compile: bool = False,
                 one_explorer: bool = False):
        super().__init__()
        self.one_explorer = one_explorer
        self.logits, sampler = actor[0], actor[1]
        self.masked = MASK in actor.in_keys
        self.in_keys = actor.in_keys
        self.keeps_prior = PRIOR_ACTION in self.logits.out_keys
        self.out_keys = [*self.logits.out_keys, *([ROLLOUT_PRIOR] if self.keeps_prior else []),
                         *([EXPLORER] if one_explorer else []), ACTION, sampler.log_prob_key]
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
            if self.one_explorer:  # [..., N]: one agent per env samples, the others do not
                agents = probs.shape[-2]
                pick = torch.randint(agents, probs.shape[:-2], device=probs.device)
                explorer = nn.functional.one_hot(pick, agents).bool()
                action = torch.where(explorer, action, probs.argmax(-1))
                out.set(EXPLORER, explorer)
        else:  # the distribution's mode, as the actor's deterministic sample
            action = probs.argmax(-1)
            if self.one_explorer:  # nobody explores
                out.set(EXPLORER, torch.zeros_like(action, dtype=torch.bool))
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


def critic_reads_state(model_cfg, algo_cfg) -> bool:
    """Whether the critic reads the env's global state (``model.critic_state``, for a
    centralised critic only: IPPO's critic keeps the own inputs)."""
    return algo_cfg.centralised_critic and model_cfg.get("critic_state", False)


def make_critic(env, model_cfg, algo_cfg, device) -> ValueOperator:
    """One value per agent ``[B, N, 1]``; centralised for MAPPO (on every agent's inputs, or
    on the env's global state with ``model.critic_state``), local for IPPO."""
    if not critic_reads_state(model_cfg, algo_cfg):
        return ValueOperator(module=_network(env, model_cfg, 1, algo_cfg.centralised_critic,
                                             device),
                             in_keys=_inputs(env, model_cfg)[0],
                             out_keys=[("agents", "state_value")])
    if "state" not in env.observation_spec.keys():
        raise ValueError("model.critic_state=true needs the env's global state: build it with "
                         "CoverageEnv(global_state=True), as covrl.train.make_train_env does")
    n_inputs = env.observation_spec["state"].shape[-1]
    mlp = AgentMLP(n_inputs, env.n_agents, 1, False, True, list(model_cfg.num_cells),
                   ACTIVATIONS[model_cfg.activation], device)
    norm = InputNorm(n_inputs, device) if model_cfg.get("input_norm", False) else None
    return ValueOperator(module=StateValues(mlp, [], norm=norm),  # the state needs no encoder
                         in_keys=["state"], out_keys=[("agents", "state_value")])


def prior_cross_entropy(loss_module, batch: TensorDictBase) -> torch.Tensor:
    """The mean of ``-log pi(prior's move)`` over the agent-steps where the shield allows that
    move, under the actor's current parameters: what ``train.prior_coef`` weighs, a pull of a
    residual actor toward its prior (a behaviour-cloning term beside PPO's)."""
    actor = loss_module.actor_network
    with loss_module.actor_network_params.to_module(actor):
        dist = actor.get_dist(batch.clone(False))
    move = batch.get(PRIOR_ACTION)
    log_prob = dist.log_prob(move)
    if MASK not in batch.keys(True):
        return -log_prob.mean()
    allowed = batch.get(MASK).gather(-1, move.unsqueeze(-1)).squeeze(-1)
    return -log_prob.where(allowed, 0.0).sum() / allowed.sum().clamp(min=1)


def make_loss(actor, critic, env, algo_cfg, train_cfg, device):
    """IPPOLoss / MAPPOLoss (the same clipped objective; named for what the critic sees),
    with per-agent advantage normalisation and multi-agent GAE."""
    loss_class = MAPPOLoss if algo_cfg.centralised_critic else IPPOLoss
    value_norm = (PopArtValueNorm(shape=(env.n_agents, 1), device=device)
                  if train_cfg.value_norm else None)
    loss = loss_class(
        actor,
        critic,
        value_norm=value_norm,
        clip_epsilon=train_cfg.clip_epsilon,
        entropy_coeff=train_cfg.entropy_coef,
        critic_coeff=train_cfg.critic_coef,
        normalize_advantage=True,
    )
    loss.set_keys(
        reward=LEARNING_REWARD,
        action=ACTION,
        sample_log_prob=("agents", "action_log_prob"),
        value=("agents", "state_value"),
        done="done",
        terminated="terminated",
    )
    if train_cfg.explorers == "one":  # only the agent that sampled (RolloutPolicy) learns
        loss.loss_mask_key = EXPLORER
    # no value network: the estimator reads the values covrl.train.ppo_update writes
    loss.make_value_estimator(gamma=train_cfg.gamma, lmbda=train_cfg.lmbda, value_network=None)
    return loss


def make_optimizer(params, lr: float) -> torch.optim.Adam:
    """Adam, fused: one kernel over all parameters instead of about ten tensor operations for
    each, the same update to float rounding. A step of the paper's networks took 50 ms that
    way on 2 cores, 6 ms fused (``recipe=covrl``'s: 6 ms, 0.8 ms), ``docs/performance.md``."""
    return torch.optim.Adam(params, lr=lr, fused=True)
