"""``CoverageEnv``: the TorchRL face of :mod:`covrl.envs.dynamics` (specs, reset, step)."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from covrl.envs import dynamics
from covrl.envs.dynamics import REWARD_TERMS, CoverageParams, CoverageState
from covrl.envs.malloc import keep_freed_memory

INITS = ("connected", "uniform")
CONSENSUS = ("neighbors", "component")


def _require(ok: bool, name: str, value, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{name}={value!r} is not allowed: {name} must be {allowed}")


class CoverageEnv(EnvBase):
    """N agents persistently covering a ``W x H`` grid while staying connected.

    One agent group ``"agents"``; batch size ``[num_envs]``. See ``docs/model.md`` for the
    model and ``../shared/spec/dynamics.md`` for the contract. ``grid_size`` is ``(W, H)``.
    ``compile=True`` runs the step through ``torch.compile`` (see :meth:`compile`).

    Output keys: ``("agents", "observation") [B, N, 2+W*H]``, ``("agents", "position")
    [B, N, 2]`` int64 ``(x, y)``, ``("agents", "awareness") [B, N, H, W]`` (raw zeta),
    ``("agents", "reward") [B, N, 1]`` and its five terms under ``("agents", "info")``,
    ``("agents", "collided") [B, N, 1]`` (the flag of 8e),
    ``lambda2``, ``connected``, ``n_clusters`` and the done flags ``[B, 1]``.
    """

    batch_locked = True

    def __init__(
        self,
        num_envs: int = 1,
        n_agents: int = 4,
        grid_size: tuple[int, int] = (30, 30),
        cell_size: float = 1.0,
        sensing_radius: float = 5.0,
        comm_range: float = 15.0,
        alpha: float = 0.1,
        beta: float = 1.0,
        zeta0: float = 0.01,
        max_steps: int = 500,
        collision_resolution: bool = True,
        collision_distance: float | None = None,
        init: str = "connected",
        consensus: str = "neighbors",
        device="cpu",
        seed: int | None = None,
        h_A: float = 2.0,
        h_E: float = 10.0,
        h_T: int = 50,
        h_C: float = 0.5,
        h_D: float = 20.0,
        h_B: float = 1.0,
        h_S: float = 20.0,
    ):
        width, height = (int(v) for v in grid_size)
        _require(num_envs >= 1, "num_envs", num_envs, ">= 1")
        _require(width >= 2 and height >= 2, "grid_size", grid_size, "(W, H) with W, H >= 2")
        # dynamics.sense computes cell coordinates in float32, exact below 2**22 cells
        _require(width * height < 2**22, "grid_size", grid_size,
                 "(W, H) with W * H < 4194304 cells")
        _require(1 <= n_agents <= width * height, "n_agents", n_agents,
                 f"between 1 and the number of cells ({width * height})")
        for name, value in (("cell_size", cell_size), ("sensing_radius", sensing_radius),
                            ("beta", beta), ("zeta0", zeta0), ("max_steps", max_steps)):
            _require(value > 0, name, value, "> 0")
        _require(comm_range >= 0, "comm_range", comm_range, ">= 0")
        _require(0 < alpha < 1, "alpha", alpha, "in the open interval (0, 1)")
        _require(init in INITS, "init", init, f"one of {INITS}")
        _require(consensus in CONSENSUS, "consensus", consensus, f"one of {CONSENSUS}")
        _require(n_agents == 1 or init != "connected" or comm_range >= cell_size, "comm_range",
                 comm_range, f">= cell_size ({cell_size}) for init='connected' with "
                 f"{n_agents} agents (no two distinct cells are closer than one cell)")
        if collision_distance is None:
            collision_distance = cell_size
        _require(collision_distance >= 0, "collision_distance", collision_distance, ">= 0")
        for name, value in (("h_A", h_A), ("h_E", h_E), ("h_T", h_T), ("h_C", h_C),
                            ("h_D", h_D), ("h_B", h_B), ("h_S", h_S)):
            _require(value >= 0, name, value, ">= 0 (the sign of each term is in eq. 8)")

        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        keep_freed_memory()
        self.params = CoverageParams(
            n_agents=n_agents, width=width, height=height,
            sense_d2=dynamics.max_sq_cells(sensing_radius, cell_size),
            comm_d2=dynamics.max_sq_cells(comm_range, cell_size),
            collision_d2=dynamics.max_sq_cells(collision_distance, cell_size),
            alpha=float(alpha), beta=float(beta), zeta0=float(zeta0), max_steps=int(max_steps),
            collision_resolution=bool(collision_resolution), consensus=consensus,
            h_A=float(h_A), h_E=float(h_E), h_T=int(h_T), h_C=float(h_C), h_D=float(h_D),
            h_B=float(h_B), h_S=float(h_S),
        )
        self.n_agents = n_agents
        self.grid_size = (width, height)
        self.cell_size = float(cell_size)
        self.sensing_radius = float(sensing_radius)
        self.comm_range = float(comm_range)
        self.init = init
        self._step_fn = dynamics.step
        self.state: CoverageState | None = None
        self._make_specs()
        self._generator = torch.Generator(device=self.device)
        self.set_seed(torch.empty((), dtype=torch.int64).random_().item() if seed is None
                      else seed)

    def compile(self, **kwargs) -> CoverageEnv:
        """Run the pure :func:`dynamics.step` through ``torch.compile``; ``kwargs`` go to it.

        TorchRL's ``EnvBase`` takes the constructor's ``compile=`` keyword before ``__init__``
        sees it and calls this method, which for ``EnvBase`` would compile
        ``step_and_maybe_reset`` and leave ``step`` eager. Compiling the tensor maths alone
        serves both, and the tensordict wiring around it has nothing to fuse. Faster at every
        batch size measured (2.6x at B = 1, 11x at B = 1024: ``docs/performance.md``); the first
        step of each new shape compiles (4-10 s on 2 cores, ~1 s from inductor's disk cache).
        """
        self._step_fn = dynamics.compiled_step(**kwargs)
        return self

    def eager(self) -> CoverageEnv:
        """Undo :meth:`compile`."""
        self._step_fn = dynamics.step
        return self

    def _make_specs(self) -> None:
        b, n = self.batch_size[0], self.n_agents
        w, h = self.grid_size
        agents = (b, n)
        self.observation_spec = Composite(
            agents=Composite(
                observation=Unbounded((*agents, 2 + w * h), device=self.device),
                position=Bounded(low=torch.zeros(*agents, 2, dtype=torch.long),
                                 high=torch.tensor((w - 1, h - 1)).expand(*agents, 2),
                                 shape=(*agents, 2), dtype=torch.int64, device=self.device),
                awareness=Unbounded((*agents, h, w), device=self.device),
                collided=Binary(n=1, shape=(*agents, 1), dtype=torch.bool, device=self.device),
                info=Composite({k: Unbounded((*agents, 1), device=self.device)
                                for k in REWARD_TERMS}, shape=agents),
                shape=agents,
            ),
            lambda2=Unbounded((b, 1), device=self.device),
            connected=Binary(n=1, shape=(b, 1), dtype=torch.bool, device=self.device),
            n_clusters=Bounded(low=1, high=n, shape=(b, 1), dtype=torch.int64,
                               device=self.device),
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
            position = dynamics.initial_positions(b, self.params, self.init, self._generator,
                                                  self.device)
        fresh = dynamics.initial_state(position, self.params)
        if self.state is None or mask.all():
            self.state = fresh
        else:
            self.state = CoverageState(*(
                torch.where(mask.view(-1, *([1] * (new.dim() - 1))), new, old)
                for new, old in zip(fresh, self.state, strict=True)
            ))
        return self._tensordict(self.state, self._reset_outputs(self.state))

    def _reset_outputs(self, state: CoverageState) -> dict[str, torch.Tensor]:
        p = self.params
        adjacency = dynamics.comm_graph(state.position, p.comm_d2)
        reach = dynamics.reachability(adjacency)
        connected = reach.flatten(1).all(-1)
        z = dynamics.normalise(state.awareness)
        zeros = torch.zeros(self.batch_size[0], p.n_agents, device=self.device)
        return {
            "observation": dynamics.observe(state.position, z, p.width, p.height),
            "lambda2": dynamics.fiedler(adjacency, connected),
            "connected": connected,
            "n_clusters": dynamics.n_clusters(reach),
            "truncated": torch.zeros(self.batch_size[0], dtype=torch.bool, device=self.device),
            "collided": dynamics.collision_flags(state.position, p.collision_d2),
            **{k: zeros for k in REWARD_TERMS},
        }

    def _check_positions(self, position: torch.Tensor) -> torch.Tensor:
        b, n = self.batch_size[0], self.n_agents
        w, h = self.grid_size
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
        same = dynamics.pairwise_sq_dist(position) == 0
        same &= dynamics.off_diagonal(n, position.device)
        if same.any():
            env, i, j = same.nonzero()[0].tolist()
            raise ValueError(f"('agents', 'position'): agents {i} and {j} of env {env} are both "
                             f"on cell {position[env, i].tolist()}; agents must start on "
                             f"distinct cells")
        return position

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
        return self._tensordict(self.state, outputs)

    def _tensordict(self, state: CoverageState, out: dict[str, torch.Tensor]) -> TensorDict:
        b, n = self.batch_size[0], self.n_agents
        agents = {
            "observation": out["observation"],
            "position": state.position,
            "awareness": state.awareness,
            "collided": out["collided"].unsqueeze(-1),
            "info": {k: out[k].unsqueeze(-1) for k in REWARD_TERMS},
        }
        if "reward" in out:
            agents["reward"] = out["reward"].unsqueeze(-1)
        truncated = out["truncated"].unsqueeze(-1)
        return TensorDict(
            {
                "agents": TensorDict(agents, batch_size=(b, n)),
                "lambda2": out["lambda2"].unsqueeze(-1),
                "connected": out["connected"].unsqueeze(-1),
                "n_clusters": out["n_clusters"].unsqueeze(-1),
                "done": truncated.clone(),
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            },
            batch_size=(b,),
            device=self.device,
        )
