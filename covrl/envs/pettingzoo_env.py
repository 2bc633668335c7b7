"""``CoverageParallelEnv``: one coverage environment as a PettingZoo ``ParallelEnv``.

For the MARL ecosystem outside TorchRL (RLlib, CleanRL-style scripts, anything that speaks
PettingZoo). Agents are ``"agent_0" ... "agent_{N-1}"``; each acts with ``Discrete(5)`` (eq. 6:
north, south, east, west, hold) and observes ``Box(0, 1, (2 + W*H,), float32)``, the paper's
observation (own normalised position, then own Z map). Rewards are eq. (8) per agent; an
episode ends by truncation after ``max_steps``. An agent that fails (``failure_prob``)
terminates and leaves ``agents``; the others go on. ``infos`` carry the reward terms and the
team's ``lambda2``, ``connected`` and ``n_clusters``.

It runs one env of a :class:`~covrl.envs.CoverageEnv` (``num_envs=1``), so its numbers are
exactly the batched env's. Needs the ``pettingzoo`` extra (``pip install covrl[pettingzoo]``).
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from covrl.envs.coverage import CoverageEnv
from covrl.envs.grid import HOLD, MOVES
from covrl.envs.rewards import REWARD_TERMS


class CoverageParallelEnv(ParallelEnv):
    """PettingZoo's parallel API over ``CoverageEnv(num_envs=1, seed=seed, **params)``.

    ``params`` are :class:`~covrl.envs.params.CoverageParams` keywords; ``render_mode``
    ``"rgb_array"`` renders the frames of :mod:`covrl.envs.render`. An agent left out of the
    actions of a step holds (action 4).
    """

    metadata = {"name": "covrl_coverage_v0", "render_modes": ["rgb_array"],
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, seed: int | None = None, **params):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r} is not allowed: render_mode must be "
                             f"None or one of {self.metadata['render_modes']}")
        self.env = CoverageEnv(num_envs=1, seed=seed, compile=False, **params)
        self.render_mode = render_mode
        p = self.env.params
        self.possible_agents = [f"agent_{i}" for i in range(p.n_agents)]
        self.agents: list[str] = []
        size = 2 + p.width * p.height
        self._observation_space = spaces.Box(0.0, 1.0, (size,), np.float32)
        self._action_space = spaces.Discrete(len(MOVES))
        self._td = None
        self._renderer = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        alive = self._td["agents", "alive"][0, :, 0].tolist()
        self.agents = [a for a, ok in zip(self.possible_agents, alive, strict=True) if ok]
        return self._observations(self._td, self.agents), {a: {} for a in self.agents}

    def step(self, actions: dict):
        if self._td is None or not self.agents:
            raise RuntimeError("step() needs a running episode: call reset() first (an "
                               "episode ends after max_steps)")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise ValueError(f"actions for unknown agents {sorted(unknown)}: the agents are "
                             f"{self.possible_agents}")
        action = torch.tensor([[int(actions.get(a, HOLD)) for a in self.possible_agents]])
        out = self.env.step(self._td.set(("agents", "action"), action))["next"]
        self._td = out
        agents = out["agents"]
        reward = agents["reward"][0, :, 0].tolist()
        truncated = bool(out["truncated"].item())
        team = {k: out[k].item() for k in ("lambda2", "connected", "n_clusters")}
        infos = {a: {**team, **{k: agents["info", k][0, i, 0].item() for k in REWARD_TERMS}}
                 for i, a in enumerate(self.possible_agents)}
        alive = dict(zip(self.possible_agents, agents["alive"][0, :, 0].tolist(), strict=True))
        rewards = dict(zip(self.possible_agents, reward, strict=True))
        names = list(self.agents)
        self.agents = [] if truncated else [a for a in names if alive[a]]
        return (self._observations(out, names), {a: rewards[a] for a in names},
                {a: not alive[a] for a in names}, {a: truncated for a in names},
                {a: infos[a] for a in names})

    def act(self, policy) -> dict[str, int]:
        """The moves ``policy`` takes in the current state, for the agents in the episode: a
        TorchRL module on the underlying ``CoverageEnv``'s tensordict (a trained team from
        :func:`covrl.learning.checkpoint.policy_for`, or a baseline), e.g.
        ``env.step(env.act(policy))``. Build this env with the options the policy reads
        (``view_radius``, ``coarse_size``, ``shield``)."""
        if self._td is None:
            raise RuntimeError("act() needs a running episode: call reset() first")
        with torch.no_grad():
            action = policy(self._td.clone()).get(("agents", "action"))[0].tolist()
        index = {a: i for i, a in enumerate(self.possible_agents)}
        return {a: int(action[index[a]]) for a in self.agents}

    def _observations(self, td, names) -> dict[str, np.ndarray]:
        obs = td["agents", "observation"][0].cpu().numpy().astype(np.float32)
        index = {a: i for i, a in enumerate(self.possible_agents)}
        return {a: obs[index[a]] for a in names}

    def render(self) -> np.ndarray | None:
        if self.render_mode is None or self._td is None:
            return None
        from covrl.envs.render import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.env)
        return self._renderer.draw(self._td)

    def state(self) -> np.ndarray:
        """The team's state: every agent's observation, concatenated ``[N * (2 + W*H)]``."""
        return self._td["agents", "observation"][0].cpu().numpy().astype(np.float32).ravel()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
