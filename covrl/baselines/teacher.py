"""A centralised rollout teacher: an upper reference, not a decentralised controller.

Rollout in Bertsekas's sense: at every step, for each base controller (``bases``, by default
``greedy`` and ``formation_tree``), the candidates are the base's own joint move and every
single-agent change of it (each agent's five moves, the others keeping the base's: ``5 N``
joint moves, the base's own among them), each continued by that base for ``horizon`` steps
on the env's exact pure step; the teacher takes the first move of the candidate whose
continuation keeps the most awareness (the sum over the steps of the Table I agent's mean Z,
the best agent's own map), among those that keep a connected team connected after the first
move and that the shield allows. With the continuation run to the episode's end this is at
least as good as its best base (the cost-improvement property of a deterministic model); a
truncated horizon trades that guarantee for speed.

It reads the whole state: every agent's position and raw map (``("agents", "awareness")``,
which the env outputs by default), which agents work, and the shield's mask; it assumes no
agent fails later than it already has. The look-ahead runs, per decision and base, one step
of ``B * 5 N`` envs (every candidate's first move), batched over the candidates and the envs,
through a second ``CoverageEnv`` of the same parameters (compiled where the env's ``compile``
rule says so), then ``horizon - 1`` steps of only the candidates it could take: those that
keep a connected team connected and that the shield allows, the base's own move once (it is
N of the 5 N). At R = 5 that leaves out about half the candidates.
The report shows it as "centralised teacher", an upper reference kept out of the
best-baseline column (``upper_reference`` in its config).

With ``student`` (a policy module that acts on the env's tensordict, e.g. DAgger's student
as it acts) the base named ``"student"`` is that policy: the teacher then improves on the
student itself, one single-agent change at a time (approximate policy iteration: its labels
are what beats the student when the student goes on, not when a hand-written base does). Its
continuations then output the student's views.

With ``momentum`` m > 0 (it needs the env's ``last_move`` output) a candidate scores m more for
each agent whose first move repeats its previous one: among near ties the teacher keeps going,
which a student that sees no look-ahead can follow more easily.

Beside its move it writes what it measured: ``("agents", "teacher_value") [B, N, 5]``, for the
base whose candidate it took, the continuation's score of each agent's five moves with the
others keeping the base's (``-inf`` where the candidate is not kept). Imitation may learn
these scores as soft labels (``train.dagger_temperature``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from omegaconf import MISSING
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase

from covrl.baselines import BASELINES, BaselineConfig, baseline
from covrl.envs import CoverageEnv
from covrl.envs.compiled import Compiled, wants_compile
from covrl.envs.coverage import working_agents
from covrl.envs.params import NEVER, CoverageParams, free_cells
from covrl.envs.physics import NEVER_FAILS, CoverageState
from covrl.envs.shield import MASK

ACTION = ("agents", "action")
LAST_MOVE = ("agents", "last_move")
VALUE = ("agents", "teacher_value")  # [B, N, 5]: each agent's five moves, the others the base's
STUDENT = "student"  # the base that is the policy the teacher is given (DAgger's student)
BUCKETS = 16  # the continuations' simulator sizes: k sixteenths of the candidates' envs


@dataclass
class TeacherConfig(BaselineConfig):
    horizon: int = MISSING          # steps each candidate is continued by its base
    bases: list[str] = MISSING      # the base controllers, by name
    upper_reference: bool = MISSING  # the report keeps it out of the best-baseline column
    momentum: float = MISSING        # score bonus per agent repeating its last move


def state_of(td: TensorDictBase, p: CoverageParams) -> CoverageState:
    """The simulator state the teacher plans from: positions, raw maps and which agents work,
    read from the env's tensordict. The last-visit record and the step index, which no
    awareness depends on, start afresh; an agent that has failed stays failed, the others do
    not fail."""
    position, awareness = td.get(("agents", "position")), td.get(("agents", "awareness"))
    free = free_cells(p, position.device)
    z_sum = (td.get(("agents", "z")) * free).flatten(2).sum(-1)
    working = working_agents(td)
    failure_step = None if bool(working.all()) else torch.where(
        working, NEVER_FAILS, 0).long()
    return CoverageState(position, awareness, torch.full_like(awareness, float(NEVER)), z_sum,
                         torch.zeros(position.shape[0], dtype=torch.long,
                                     device=position.device), failure_step)


def candidates(move: torch.Tensor) -> torch.Tensor:
    """``move [B, N]`` -> ``[B, 5 N, N]``: for each agent i and move m, ``move`` with agent i's
    move set to m (candidate ``5 i + m``)."""
    b, n = move.shape
    out = move.unsqueeze(1).repeat(1, 5 * n, 1)  # [B, 5N, N]
    agent = torch.arange(n, device=move.device).repeat_interleave(5)  # [5N]
    m = torch.arange(5, device=move.device).repeat(n)
    out[:, torch.arange(5 * n, device=move.device), agent] = m
    return out


@baseline("teacher", TeacherConfig)
class RolloutTeacher(TensorDictModuleBase):
    """Reads every agent's position, raw map and Z map (and the shield's mask, where the env
    has one); writes ``("agents", "action") [B, N]`` and ``("agents", "teacher_value") [B, N,
    5]``."""

    def __init__(self, env: CoverageEnv, horizon: int = 30,
                 bases=("greedy", "formation_tree"), upper_reference: bool = True,
                 momentum: float = 0.0, compile="auto", student=None):
        super().__init__()
        if horizon < 1:
            raise ValueError(f"horizon={horizon!r} is not allowed: horizon must be >= 1")
        if momentum < 0 or (momentum > 0 and not env.params.last_move):
            raise ValueError(f"momentum={momentum!r} is not allowed: momentum must be >= 0, "
                             f"and > 0 only with the env's last_move=True")
        bases = list(bases)
        known = sorted(set(BASELINES) - {"teacher"}) + ([STUDENT] if student is not None else [])
        unknown = [b for b in bases if b not in known]
        if not bases or unknown:
            raise ValueError(f"bases={bases!r} is not allowed: bases must be a non-empty list "
                             f"of {known}" + ("" if student is not None else
                                               f" ({STUDENT!r} only with a student to improve)"))
        self.params, self.device, self.horizon = env.params, env.device, int(horizon)
        self.momentum = float(momentum)
        self.names = bases
        self.bases = [student if name == STUDENT else BASELINES[name].build(env)
                      for name in bases]
        self.in_keys = [("agents", "position"), ("agents", "awareness"), ("agents", "z"),
                        *([MASK] if self.params.shield else []),
                        *([LAST_MOVE] if self.momentum else [])]
        self.out_keys = [ACTION, VALUE]
        self.compile = compile  # the continuations' CoverageEnv(compile=...)
        self._sims: dict[tuple[int, bool], tuple[CoverageEnv, list]] = {}

    def simulator(self, b: int, continuation: bool = False) -> tuple[CoverageEnv, list]:
        """A ``CoverageEnv`` of ``b`` envs and the teacher's parameters (without the student's
        views), and the bases as its
        continuations run them (compiled where its step is: the greedy base is most of a
        continuation's time, 25 -> 15 ms a step at B = 320, the same moves), made once per
        size. The candidates' first move compiles for its one size; a ``continuation``
        simulator's step and bases compile with a dynamic batch size from the second size
        on, one graph for all of them (a compile is 3-120 s on 2 cores)."""
        if (b, continuation) not in self._sims:
            p = self.params
            kwargs = {f.name: getattr(p, f.name) for f in dataclasses.fields(p) if f.init}
            if STUDENT not in self.names:
                # no student's views: outputs only, which no hand-written base reads, and at
                # N = 16 on 60x60 most of a continuation's step
                kwargs.update(view_radius=0, coarse_size=0)
            sim = CoverageEnv(num_envs=b, device=self.device, maps=("z",),
                              compile=False if continuation else self.compile, **kwargs)
            dynamic = None if continuation else False  # None: static, then dynamic B
            if continuation and wants_compile(self.compile, b):
                sim.compile(dynamic=dynamic)
            bases = self.bases if not sim.step_compiled else [
                base if name == STUDENT else  # the student's own module runs it as it acts
                Compiled(base, torch.compile(base.forward, dynamic=dynamic),
                         f"the teacher's {name} base", lambda td: f"B={td.shape[0]}")
                for name, base in zip(self.names, self.bases, strict=True)]
            self._sims[b, continuation] = sim, bases
        return self._sims[b, continuation]

    @torch.no_grad()
    def scores(self, state: CoverageState, moves: torch.Tensor, k: int, wanted: torch.Tensor,
               was_connected: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``moves [B, C, N]`` first moves, each continued by base ``k``: the summed mean Z of
        the best agent over the ``horizon`` steps ``[B, C]``, and whether the team is
        connected after the first move ``[B, C]``. Only the candidates ``wanted [B, C]`` that
        keep a connected team (``was_connected [B]``) connected are continued past the first
        move; the others score ``-inf``, which the teacher would give them anyway (at R = 5
        about half the candidates break the team or are barred by the shield)."""
        b, c, n = moves.shape
        sim, _ = self.simulator(b * c)
        sim.state = CoverageState(*(None if x is None else x.repeat_interleave(c, 0)
                                    for x in state))
        td = TensorDict({ACTION: moves.reshape(b * c, n)}, batch_size=[b * c],
                        device=self.device)
        nxt = sim.step(td)["next"]
        connected = nxt.get("connected")[:, 0]
        kept = wanted.reshape(-1) & (connected | ~was_connected.repeat_interleave(c))
        rows = kept.nonzero()[:, 0]
        total = torch.full((b * c,), -float("inf"), device=self.device)
        if len(rows):
            total[rows] = self.continued(sim, nxt, rows, k)
        return total.view(b, c), connected.view(b, c)

    def continued(self, first: CoverageEnv, nxt: TensorDictBase, rows: torch.Tensor,
                  k: int) -> torch.Tensor:
        """The summed mean Z of the best agent over the horizon of rows ``rows`` of ``first``
        (the simulator after its candidates' first move, ``nxt`` its output), base ``k``
        continuing them. They run in a simulator of the next of :data:`BUCKETS` sizes
        (sixteenths of ``first``'s envs), padded with copies of the first row."""
        quantum = -(-first.batch_size[0] // BUCKETS)
        size = min(-(-len(rows) // quantum) * quantum, first.batch_size[0])
        padded = torch.cat([rows, rows[:1].expand(size - len(rows))])
        sim, bases = self.simulator(size, continuation=True)
        sim.state = CoverageState(*(None if x is None else x[padded] for x in first.state))
        nxt = nxt[padded]
        total = nxt.get(("agents", "mean_z"))[..., 0].max(-1).values
        for _ in range(1, self.horizon):
            nxt = sim.step(bases[k](nxt))["next"]
            total += nxt.get(("agents", "mean_z"))[..., 0].max(-1).values
        return total[:len(rows)]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        state = state_of(td, self.params)
        was_connected = td.get("connected")[:, 0]  # [B]: a split team may stay split
        allowed = td.get(MASK, None)
        best_score, best_move, best_value = None, None, None
        last = td.get(LAST_MOVE).unsqueeze(1) if self.momentum else None  # [B, 1, N]
        for k, base in enumerate(self.bases):
            own = base(td.clone()).get(ACTION)  # [B, N]
            moves = candidates(own)  # [B, C, N]
            legal = torch.ones(moves.shape[:2], dtype=torch.bool, device=moves.device)
            if allowed is not None:
                legal = allowed.unsqueeze(1).expand(*moves.shape, 5).gather(
                    -1, moves.unsqueeze(-1)).squeeze(-1).all(-1)
            # the base's own move is candidate 5 i + own_i of every agent i: run it once, as
            # agent 0's, and give the others its score
            again = (moves == own.unsqueeze(1)).all(-1)
            again[:, :5] = False
            total, connected = self.scores(state, moves, k, legal & ~again, was_connected)
            total = torch.where(again, total.gather(1, own[:, :1]), total)
            if self.momentum:
                total = total + self.momentum * (moves == last).sum(-1)
            ok = (connected | ~was_connected.unsqueeze(-1)) & legal
            total = total.masked_fill(~ok, -float("inf"))
            score, pick = total.max(-1)
            move = moves.gather(1, pick.view(-1, 1, 1).expand(-1, 1, moves.shape[-1]))[:, 0]
            value = total.view(*own.shape, 5)  # candidate 5 i + m: agent i's move m
            if best_score is None:  # the first base's own move where no candidate is kept
                best_score, best_move, best_value = score, torch.where(
                    torch.isfinite(score).unsqueeze(-1), move, own), value
            else:
                better = score > best_score
                best_score = torch.where(better, score, best_score)
                best_move = torch.where(better.unsqueeze(-1), move, best_move)
                best_value = torch.where(better.view(-1, 1, 1), value, best_value)
        return td.set(ACTION, best_move).set(VALUE, best_value)
