"""``CoverageEnv``: the TorchRL face of the pure step (:mod:`covrl.envs.step`): specs, reset,
step."""

from __future__ import annotations

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from covrl.envs import compiled, grid, observations, physics
from covrl.envs import step as step_module
from covrl.envs.grid import HOLD
from covrl.envs.params import CoverageParams
from covrl.envs.physics import CoverageState
from covrl.envs.rewards import REWARD_TERMS
from covrl.envs.views import COARSE_CHANNELS, LOCAL_CHANNELS

# per agent, when asked for
OPTIONAL_KEYS = ("action_mask", "local_view", "coarse_view", "last_move")
# per agent and cell: all by default; `maps=` keeps fewer (a learner, the maps its model reads)
MAPS = ("observation", "z", "awareness")


def env_kwargs(env_cfg, **overrides) -> dict:
    """``CoverageEnv`` keyword arguments from an ``env`` config node, then ``overrides``."""
    kwargs = OmegaConf.to_container(env_cfg, resolve=True) if OmegaConf.is_config(env_cfg) \
        else dict(env_cfg)
    return {**kwargs, "grid_size": tuple(kwargs["grid_size"]), **overrides}


def working_agents(td: TensorDictBase) -> torch.Tensor:
    """``[..., N]`` bool from a tensordict of the env: ``("agents", "alive")``, or all True
    where it has none (a tensordict made by hand, or one from before failures)."""
    alive = td.get(("agents", "alive"), None)
    if alive is not None:
        return alive[..., 0]
    position = td.get(("agents", "position"))
    return torch.ones(position.shape[:-1], dtype=torch.bool, device=position.device)


class _TakesCompile(type(EnvBase)):
    """Takes ``compile=`` before TorchRL's ``EnvBase`` metaclass does: that one knows only
    bools and dicts and would compile ``step_and_maybe_reset``, leaving ``env.step`` eager."""

    def __call__(cls, *args, compile="auto", **kwargs):
        env = super().__call__(*args, **kwargs)
        env._step_fn = compiled.choose_step(compile, env.batch_size[0], env.device)
        return env


class CoverageEnv(EnvBase, metaclass=_TakesCompile):
    """N agents persistently covering a ``W x H`` grid while staying connected.

    One agent group ``"agents"``; batch size ``[num_envs]``. The model's parameters are the
    keyword arguments of :class:`~covrl.envs.params.CoverageParams` (defaults: the paper
    preset; ``grid_size`` is ``(W, H)``), validated there and kept in ``env.params``;
    ``docs/model.md`` is the contract. ``compile="auto"`` (the default) runs the step through
    ``torch.compile`` from 64 envs on where a compiler is present, ``True`` at any batch size,
    ``False`` never; without a compiler it runs eagerly (:mod:`covrl.envs.compiled`).

    Output keys: ``("agents", "observation") [B, N, 2+W*H]``, ``("agents", "z") [B, N, H, W]``
    (the normalised map Z of eq. 7, the same numbers as the observation's tail),
    ``("agents", "mean_z") [B, N, 1]`` (its mean over the cells, what Table I averages),
    ``("agents", "position") [B, N, 2]`` int64 ``(x, y)``, ``("agents", "awareness")
    [B, N, H, W]`` (raw zeta), ``("agents", "reward") [B, N, 1]`` and its terms
    (``rewards.REWARD_TERMS``) under ``("agents", "info")``, ``("agents", "collided")
    [B, N, 1]`` (the flag of 8e),
    ``("agents", "alive") [B, N, 1]`` (False once an agent has failed), ``lambda2``,
    ``connected``, ``n_clusters`` (over the working agents) and the done flags ``[B, 1]``.
    Reset inputs: ``("agents", "position") [B, N, 2]`` (else drawn by ``init``) and
    ``("agents", "failure_step") [B, N]`` int (the step at which each agent fails, -1 never;
    else drawn from ``failure_prob``, by default never). Options add
    ``("agents", "action_mask") [B, N, 5]`` (``shield=True``), ``("agents", "local_view")``
    (``view_radius > 0``), ``("agents", "coarse_view")`` (``coarse_size > 0``) and
    ``("agents", "last_move") [B, N]`` (``last_move=True``: the move each agent was given on
    the previous step, hold after a reset; the step's input handed back, not simulator state).
    ``maps`` names the per-cell outputs written (default all of :data:`MAPS`): a rollout
    stores every key at every step, so a learner keeps only the maps its model reads.
    ``global_state=True`` adds ``state [B, 2N + W*H]`` (:func:`observations.global_state`: all
    positions and the team's map), for a centralised critic; no agent reads it.
    """

    batch_locked = True

    def __init__(self, num_envs: int = 1, *, device="cpu", seed: int | None = None,
                 maps=MAPS, global_state: bool = False, **params):
        if num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is not allowed: num_envs must be >= 1")
        if isinstance(maps, str) or not set(maps) <= set(MAPS):
            raise ValueError(f"maps={maps!r} is not allowed: maps must be a sequence of names "
                             f"from {MAPS}")
        self.maps = tuple(maps)
        self.global_state = bool(global_state)
        self.params = CoverageParams(**params)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self._step_fn = step_module.step
        self.state: CoverageState | None = None
        self._last_move: torch.Tensor | None = None  # with last_move=True: the last action
        self._make_specs()
        self._generator = torch.Generator(device=self.device)
        self.set_seed(torch.empty((), dtype=torch.int64).random_().item() if seed is None
                      else seed)

    @property
    def n_agents(self) -> int:
        return self.params.n_agents

    @property
    def step_compiled(self) -> bool:
        """Whether the step runs through ``torch.compile`` (False after a fallback)."""
        fn = self._step_fn
        return isinstance(fn, compiled.Compiled) and fn.fn is fn.compiled

    def compile(self, **kwargs) -> CoverageEnv:
        """Run the pure :func:`step_module.step` through ``torch.compile``; ``kwargs`` go to it.

        ``EnvBase.compile`` would compile ``step_and_maybe_reset`` and leave ``step`` eager;
        compiling the tensor maths alone serves both, and the tensordict wiring around it has
        nothing to fuse. Faster at every batch size measured (``docs/performance.md``); the
        first step of each new shape compiles (3-18 s on 2 cores, 2-3 s from inductor's disk
        cache). Without a compiler the step stays eager (:func:`compiled.choose_step`).
        """
        self._step_fn = compiled.choose_step(True, self.batch_size[0], self.device, **kwargs)
        return self

    def rng_state(self) -> torch.Tensor:
        """The state of the generator that draws initial positions (for checkpoints)."""
        return self._generator.get_state()

    def set_rng_state(self, state: torch.Tensor) -> None:
        self._generator.set_state(state)

    def record_age(self) -> torch.Tensor:
        """Steps since each agent's last-visit record of each cell ``[B, N, H, W]``
        (:func:`physics.record_age`)."""
        return physics.record_age(self.state)

    def _make_specs(self) -> None:
        p = self.params
        b, n = self.batch_size[0], self.n_agents
        w, h = p.grid_size
        agents = (b, n)
        options = {}
        if p.shield:
            options["action_mask"] = Binary(n=5, shape=(*agents, 5), dtype=torch.bool,
                                            device=self.device)
        if p.view_radius:
            side = 2 * p.view_radius + 1
            options["local_view"] = Unbounded((*agents, len(LOCAL_CHANNELS), side, side),
                                              device=self.device)
        if p.coarse_size:
            c = p.coarse_size
            options["coarse_view"] = Unbounded((*agents, len(COARSE_CHANNELS), c, c),
                                               device=self.device)
        if p.last_move:
            options["last_move"] = Categorical(5, shape=agents, dtype=torch.int64,
                                               device=self.device)
        maps = {
            "observation": Unbounded((*agents, 2 + w * h), device=self.device),
            "z": Bounded(low=0.0, high=1.0, shape=(*agents, h, w), device=self.device),
            "awareness": Unbounded((*agents, h, w), device=self.device),
        }
        self.observation_spec = Composite(
            agents=Composite(
                **options,
                **{k: maps[k] for k in self.maps},
                mean_z=Bounded(low=0.0, high=1.0, shape=(*agents, 1), device=self.device),
                position=Bounded(low=torch.zeros(*agents, 2, dtype=torch.long),
                                 high=torch.tensor((w - 1, h - 1)).expand(*agents, 2),
                                 shape=(*agents, 2), dtype=torch.int64, device=self.device),
                collided=Binary(n=1, shape=(*agents, 1), dtype=torch.bool, device=self.device),
                alive=Binary(n=1, shape=(*agents, 1), dtype=torch.bool, device=self.device),
                info=Composite({k: Unbounded((*agents, 1), device=self.device)
                                for k in REWARD_TERMS}, shape=agents),
                shape=agents,
            ),
            lambda2=Unbounded((b, 1), device=self.device),
            connected=Binary(n=1, shape=(b, 1), dtype=torch.bool, device=self.device),
            n_clusters=Bounded(low=0, high=n, shape=(b, 1), dtype=torch.int64,
                               device=self.device),
            **({"state": Unbounded((b, 2 * n + w * h), device=self.device)}
               if self.global_state else {}),
            shape=(b,),
        )
        self.action_spec = Composite(
            agents=Composite(action=Categorical(5, shape=agents, dtype=torch.int64,
                                                device=self.device), shape=agents),
            shape=(b,),
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded((*agents, 1), device=self.device), shape=agents),
            shape=(b,),
        )
        flag = Binary(n=1, shape=(b, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(done=flag.clone(), terminated=flag.clone(),
                                   truncated=flag.clone(), shape=(b,))

    def _set_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(int(seed))

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b = self.batch_size[0]
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = torch.ones(b, dtype=torch.bool, device=self.device) if mask is None \
            else mask.reshape(b).to(self.device)
        given = None if tensordict is None else tensordict.get(("agents", "position"), None)
        if given is not None:
            position = self._check_positions(given.to(self.device))
        else:
            position = physics.initial_positions(b, self.params, self._generator, self.device)
        failure_step = None if tensordict is None else tensordict.get(
            ("agents", "failure_step"), None)
        if failure_step is not None:
            failure_step = self._check_failure_steps(failure_step.to(self.device))
        else:
            failure_step = physics.failure_steps(b, self.params, self._generator, self.device)
        fresh = physics.initial_state(position, self.params, failure_step)
        if self.state is None or mask.all():
            self.state = fresh
        else:
            old = self.state
            if (fresh.failure_step is None) != (old.failure_step is None):  # one can fail
                never = torch.full((b, self.n_agents), physics.NEVER_FAILS, device=self.device)
                fresh, old = (s if s.failure_step is not None else s._replace(failure_step=never)
                              for s in (fresh, old))
            self.state = CoverageState(*(
                None if new is None else
                torch.where(mask.view(-1, *([1] * (new.dim() - 1))), new, kept)
                for new, kept in zip(fresh, old, strict=True)
            ))
        out = observations.reset_outputs(self.state, self.params)
        if self.params.last_move:
            hold = torch.full((b, self.n_agents), HOLD, device=self.device)
            self._last_move = hold if self._last_move is None else torch.where(
                mask.unsqueeze(-1), hold, self._last_move)
            out["last_move"] = self._last_move
        return self._tensordict(self.state, out)

    def _check_positions(self, position: torch.Tensor) -> torch.Tensor:
        b, n = self.batch_size[0], self.n_agents
        w, h = self.params.grid_size
        if position.shape != (b, n, 2):
            raise ValueError(f"('agents', 'position') has shape {tuple(position.shape)}; "
                             f"expected [num_envs, n_agents, 2] = [{b}, {n}, 2]")
        position = position.long()
        x, y = position[..., 0], position[..., 1]
        outside = (x < 0) | (x >= w) | (y < 0) | (y >= h)
        if outside.any():
            env, agent = outside.nonzero()[0].tolist()
            raise ValueError(f"('agents', 'position') of agent {agent} in env {env} is "
                             f"{position[env, agent].tolist()}, outside D: x must be in "
                             f"0..{w - 1} and y in 0..{h - 1}")
        same = grid.pairwise_sq_dist(position) == 0
        same &= grid.off_diagonal(n, position.device)
        if same.any():
            env, i, j = same.nonzero()[0].tolist()
            raise ValueError(f"('agents', 'position'): agents {i} and {j} of env {env} are both "
                             f"on cell {position[env, i].tolist()}; agents must start on "
                             f"distinct cells")
        return position

    def _check_failure_steps(self, failure_step: torch.Tensor) -> torch.Tensor:
        b, n = self.batch_size[0], self.n_agents
        if failure_step.shape != (b, n) or failure_step.is_floating_point():
            raise ValueError(f"('agents', 'failure_step') has shape {tuple(failure_step.shape)} "
                             f"and dtype {failure_step.dtype}; expected integers "
                             f"[num_envs, n_agents] = [{b}, {n}]")
        if (failure_step < physics.NEVER_FAILS).any():
            raise ValueError(f"('agents', 'failure_step') must be -1 (never) or a step >= 0; "
                             f"got {failure_step.min().item()}")
        return failure_step.long()

    def _check_action(self, action: torch.Tensor) -> torch.Tensor:
        b, n = self.batch_size[0], self.n_agents
        if action.shape != (b, n):
            raise ValueError(f"('agents', 'action') has shape {tuple(action.shape)}; expected "
                             f"[num_envs, n_agents] = [{b}, {n}] of integers in 0..4")
        if action.is_floating_point() or ((action < 0) | (action > 4)).any():
            raise ValueError(f"('agents', 'action') must hold integers in 0..4 (north, south, "
                             f"east, west, hold); got {action.unique().tolist()}")
        return action.long()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._check_action(tensordict.get(("agents", "action")).to(self.device))
        self.state, outputs = self._step_fn(self.state, action, self.params)
        if self.params.last_move:
            self._last_move = outputs["last_move"] = action.clone()
        return self._tensordict(self.state, outputs)

    def _tensordict(self, state: CoverageState, out: dict[str, torch.Tensor]) -> TensorDict:
        """The step's outputs as the env's tensordict. Built with ``_new_unsafe``, as TorchRL's
        own ``GymLikeEnv`` builds its step output: every value comes from the step, on the
        env's device with the batch dims of its spec (``check_env_specs`` in the tests), so
        the per-value validation of ``TensorDict()`` (a third of ``env.step``'s overhead at
        B = 64) checks nothing."""
        b, n = self.batch_size[0], self.n_agents
        unsafe, device = TensorDict._new_unsafe, self.device
        maps = {"observation": out["observation"], "z": out["z"], "awareness": state.awareness}
        agents = {
            **{k: maps[k] for k in self.maps},
            "mean_z": out["mean_z"].unsqueeze(-1),
            "position": state.position,
            "collided": out["collided"].unsqueeze(-1),
            "alive": out["alive"].unsqueeze(-1),
            "info": unsafe({k: out[k].unsqueeze(-1) for k in REWARD_TERMS}, batch_size=(b, n),
                           device=device),
            **{k: out[k] for k in OPTIONAL_KEYS if k in out},
        }
        if "reward" in out:
            agents["reward"] = out["reward"].unsqueeze(-1)
        truncated = out["truncated"].unsqueeze(-1)
        root = ({"state": observations.global_state(out["observation"], out["alive"])}
                if self.global_state else {})
        return unsafe(
            {
                "agents": unsafe(agents, batch_size=(b, n), device=device),
                **root,
                "lambda2": out["lambda2"].unsqueeze(-1),
                "connected": out["connected"].unsqueeze(-1),
                "n_clusters": out["n_clusters"].unsqueeze(-1),
                "done": truncated.clone(),
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            },
            batch_size=(b,),
            device=device,
        )
