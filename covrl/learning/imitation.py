"""Imitation before reinforcement: DAgger (Ross et al. 2011) with the centralised rollout
teacher (:mod:`covrl.baselines.teacher`) labelling the states the student visits; with
``train.teacher=<baseline>`` a baseline labels instead (how much the teacher's quality matters).

Round k runs one episode in each of ``train.num_envs`` envs. At every step (or every
``train.dagger_label_every``-th), in every env, the teacher labels the state with its joint
move, and the move taken is the teacher's with chance ``train.dagger_beta ** k``, the
student's otherwise; the student drives the steps left unlabelled. Round 0 with every step
labelled is the teacher's own demonstrations (behaviour cloning). The labelled states of
every round so far are kept, and after each round the actor learns them again for
``train.dagger_epochs`` passes: the cross entropy of its (shield-masked) logits against each
working agent's label.

With ``train.dagger_temperature`` tau > 0 the target is soft instead: each agent's
``softmax(v / tau)`` over the teacher's scores ``v`` of its five moves (the others keeping
the teacher's base move; :mod:`covrl.baselines.teacher`), so near-ties weigh alike and a bad
move is learnt as bad; tau is in the scores' unit, mean Z summed over the look-ahead.

With ``train.dagger_symmetries`` each minibatch is learnt turned by a random one of the
grid's symmetries (mirrors and, on a square grid, quarter turns: :mod:`covrl.learning.symmetry`),
so each labelled state teaches its eight orientations.

Every step of these episodes is an env step of the run (``frames``); the teacher's internal
look-ahead is compute, reported as its seconds per labelled state. The student acts as the
evaluation runs it (its most likely allowed move). No controller is consulted at run time:
the teacher only labels.

Nothing labelled is lost: each round's states are saved in the run's ``dagger/`` folder
(about 17 KB a state at N = 4 with views of radius 8), and the actor and its optimiser after
each round's fit; a stopped run goes on from its last finished round. ``train.dagger_data``
names other runs' ``dagger/`` folders whose rounds are taken in place of labelling new
ones (e.g. the teacher's demonstrations, learnt by another student; two runs' demonstrations,
learnt as one; specialists' demonstrations, learnt by one network over all their
configurations): each saved round fills the first of this run's rounds still open that would
be labelled as it was (:func:`placement`); they are read from there, not copied, and the
rounds left open are labelled and saved in the run's folder under their round numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from covrl.baselines import BASELINES
from covrl.baselines.teacher import VALUE, RolloutTeacher
from covrl.envs.shield import MASK
from covrl.learning.checkpoint import load_optimizer
from covrl.learning.models.gnn import retarget
from covrl.learning.policy import ACTION, ALIVE, BAR, RolloutPolicy
from covrl.learning.symmetry import random_symmetry, transform

LABEL = ("agents", "label")
# what makes saved rounds another run's own, beside the env (covrl.config checks it): who
# labelled them, in how many envs a round, and how often the teacher drove them; written to
# the folder's labelling.yaml
LABELLING = ("teacher", "teacher_horizon", "teacher_bases", "teacher_momentum",
             "dagger_label_every", "num_envs", "configs", "dagger_beta")
_CONF = Path(__file__).resolve().parents[1] / "conf"  # the defaults of keys older runs lacked
KEPT = (ALIVE, MASK, ("agents", "last_move"))  # saved beside the actor's inputs, where present


def labelled_round(env, policy: RolloutPolicy, teacher: RolloutTeacher, beta: float,
                   keys: list, bar=None, every: int = 1) -> tuple[TensorDictBase, dict]:
    """One episode in each of ``env``'s envs, the teacher labelling every ``every``-th step
    and driving a labelled step with chance ``beta`` (the student drives the others): each
    labelled state's ``keys`` (what the actor reads) with the teacher's move under ``LABEL``
    and its scores under ``VALUE``, ``[B * ceil(T / every)]``; and the round's numbers (the
    student's agreement with the teacher, the episodes' mean Z, the env steps taken, the
    teacher's seconds per labelled state)."""
    td = env.reset()
    frames, agree, mean_z, labelling = [], [], [], 0.0
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in range(env.params.max_steps):
            own = policy(td.select(*policy.in_keys)).get(ACTION)  # writes into the selection
            move = own
            if t % every == 0:
                tick = time.perf_counter()
                taught = teacher(td)  # it reads the state, and writes its move and its scores
                label = taught.get(ACTION)
                value = taught.get(VALUE, None)  # a baseline teacher scores no moves
                if value is None:
                    value = torch.full((*label.shape, 5), -torch.inf, device=label.device)
                labelling += time.perf_counter() - tick
                agree.append((own == label).float().mean())
                frames.append(td.select(*keys).set(LABEL, label).set(VALUE, value))
                drive = torch.rand(label.shape[0], 1, device=label.device) < beta
                move = torch.where(drive, label, own)
            td = env.step_mdp(env.step(td.set(ACTION, move)))
            mean_z.append(td.get(("agents", "mean_z")).mean())
            if bar is not None:
                bar.update(own.shape[0])
    data = torch.stack(frames, 1).reshape(-1)
    return data, {"dagger/agreement": float(torch.stack(agree).mean()),
                  "dagger/mean_Z": float(torch.stack(mean_z).mean()),
                  "dagger/env_steps": env.batch_size[0] * env.params.max_steps,
                  "dagger/teacher_seconds_per_state": labelling / data.numel()}


def targets(batch: TensorDictBase, temperature: float) -> torch.Tensor:
    """``[..., N, 5]``: each agent's target over its moves, the teacher's move (one-hot) or,
    with ``temperature`` > 0, the softmax of its scores (the one-hot where it kept none)."""
    label = torch.nn.functional.one_hot(batch.get(LABEL), 5).float()
    if temperature <= 0:
        return label
    value = batch.get(VALUE)
    kept = torch.isfinite(value).any(-1, keepdim=True)
    soft = torch.softmax(torch.where(kept, value, 0.0) / temperature, -1)
    return torch.where(kept, soft, label)


def imitation_loss(actor, batch: TensorDictBase, temperature: float = 0.0) -> torch.Tensor:
    """The mean cross entropy of the actor's logits (the moves the shield or the actor's own
    rule bars left out) against the teacher's targets (:func:`targets`), over the working
    agents whose label is allowed (a baseline teacher keeps connectivity its own way, and may
    choose a move the shield bars; the teacher may undo a move that ``model.no_reversal``
    bars: no student can take those)."""
    logits = actor[0](batch.copy()).get(("agents", "logits"))
    allowed = logits > -BAR / 2  # not barred by a rule of the actor (model.no_reversal)
    mask = batch.get(MASK, None)
    allowed = allowed if mask is None else allowed & mask
    logits = logits.masked_fill(~allowed, -1e9)
    counted = batch.get(ALIVE)[..., 0].float() * \
        allowed.gather(-1, batch.get(LABEL).unsqueeze(-1))[..., 0]
    target = targets(batch, temperature) * allowed  # a soft target, over allowed moves
    target = target / target.sum(-1, keepdim=True).clamp_min(1e-12)
    loss = -(target * torch.log_softmax(logits, -1)).sum(-1)
    return (loss * counted).sum() / counted.sum().clamp_min(1)


def fit(actor, optim, groups: list[tuple], train_cfg) -> float:
    """``train.dagger_epochs`` passes over the labelled states of ``groups``, ``(env, data)``
    pairs (one a configuration), in random minibatches of ``train.minibatch_size`` states of
    one group each, the actor's constants set to that group's env
    (:func:`covrl.learning.models.gnn.retarget`) and each minibatch turned by a random
    symmetry of its grid with ``train.dagger_symmetries`` (:mod:`covrl.learning.symmetry`);
    the mean loss of the last pass."""
    losses = []
    for epoch in range(train_cfg.dagger_epochs):
        batches = [(g, index) for g, (_, data) in enumerate(groups)
                   for index in torch.randperm(data.numel(), device=data.device).split(
                       min(train_cfg.minibatch_size, data.numel()))]
        for b in torch.randperm(len(batches)).tolist() if len(groups) > 1 else range(len(batches)):
            g, index = batches[b]
            env, data = groups[g]
            if len(groups) > 1:
                retarget(actor, env)
            batch = data[index]
            if train_cfg.dagger_symmetries:
                batch = transform(batch, random_symmetry(*env.params.grid_size),
                                  *env.params.grid_size)
            loss = imitation_loss(actor, batch, train_cfg.dagger_temperature)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(actor.parameters(), train_cfg.max_grad_norm)
            optim.step()
            optim.zero_grad()
            if epoch == train_cfg.dagger_epochs - 1:
                losses.append(loss.detach())
    return float(torch.stack(losses).mean())


def save_round(folder: Path, k: int, data: TensorDictBase, metrics: dict) -> None:
    tmp = folder / f"round_{k}.pt.tmp"
    torch.save({"data": data.to_dict(), "size": data.numel(), "metrics": metrics}, tmp)
    tmp.replace(folder / f"round_{k}.pt")  # a stop mid-write leaves no half round


def load_round(path: Path, keys: list) -> tuple[TensorDictBase, dict]:
    """A saved round's labelled states, which must hold every key of ``keys``, and its numbers."""
    saved = torch.load(path, weights_only=True)
    data = TensorDict.from_dict(saved["data"], batch_size=[saved["size"]])
    missing = [key for key in keys if key not in data.keys(True)]
    if missing:
        raise ValueError(f"train.dagger_data={str(path.parent)!r} is not allowed here: its "
                         f"{path.name} lacks {missing}, which this student reads")
    return data, saved["metrics"]


def _rounds(labelling, env_keys, count: int) -> list[tuple[dict, float]]:
    """How a run labelled (``labelling``: its ``train`` and ``env``) its rounds ``0 .. count - 1``:
    each round's env (``env_keys``, its ``train.configs`` entry applied) and the chance that
    the teacher drove it (``dagger_beta ** k`` in its round k)."""
    configs = [OmegaConf.to_container(c) for c in labelling.train.configs] or [{}]
    env = {k: OmegaConf.to_container(v) if OmegaConf.is_config(v) else v
           for k, v in ((k, labelling.env.get(k)) for k in env_keys)}
    return [({**env, **configs[r % len(configs)]},
             labelling.train.dagger_beta ** (r // len(configs))) for r in range(count)]


def placement(cfg) -> tuple[dict[int, tuple[Path, int]], list[str]]:
    """Where the saved rounds of ``train.dagger_data`` go among ``cfg``'s DAgger rounds: folder
    after folder, each saved round fills the first round of this run still open that this run
    would label in the same env (its ``train.configs`` entry applied; every env key but
    ``compile``) with the same chance that the teacher drove it, given the same teacher and
    envs a round (:data:`LABELLING`; read from the folder's ``labelling.yaml`` over the run's
    ``.hydra/config.yaml``). A saved round is a problem where no round here is labelled as it
    was, or where it is left out (its rounds here filled) while this run labels others anew:
    either would make another method than ``cfg`` says. Returns ``{round: (folder, its
    round)}`` and the problems, each a sentence."""
    defaults = OmegaConf.merge(
        {"train": OmegaConf.load(_CONF / "train" / "default.yaml"),
         "env": OmegaConf.load(_CONF / "env" / "paper.yaml")})
    env_keys = [k for k in cfg.env if k != "compile"]
    ours = _rounds(cfg, env_keys, cfg.train.dagger_iterations * max(len(cfg.train.configs), 1))

    def differ(saved: tuple, among: list) -> list[str]:  # from the nearest of ``among``
        near = min(among, key=lambda o: (sum(o[0][k] != saved[0][k] for k in env_keys),
                                         o[1] != saved[1]))
        return [f"env.{k}" for k in env_keys if near[0][k] != saved[0][k]] + (
            [] if near[1] == saved[1] else
            [f"train.dagger_beta (the teacher drove it with chance {saved[1]})"])

    placed, left_out, problems = {}, [], []
    for folder in map(Path, cfg.train.dagger_data):
        held = 0
        while (folder / f"round_{held}.pt").exists():
            held += 1
        sources = [p for p in (folder.parent / ".hydra" / "config.yaml",
                               folder / "labelling.yaml") if p.exists()]
        if not sources:
            problems.append(f"{folder}: no labelling.yaml says how its rounds were labelled")
            continue
        theirs = OmegaConf.merge(defaults, *(OmegaConf.masked_copy(OmegaConf.load(p),
                                                                   ["train", "env"])
                                             for p in sources))
        labelled = [f"train.{k}" for k in LABELLING if k not in ("configs", "dagger_beta")
                    and theirs.train[k] != cfg.train[k]]
        if labelled or not ours:
            problems.append(f"{folder}: its rounds were labelled otherwise ({labelled} differ)"
                            if labelled else f"{folder}: this run labels no rounds")
            continue
        for j, round_ in enumerate(_rounds(theirs, env_keys, held)):
            alike = [r for r, o in enumerate(ours) if o == round_]
            if not alike:
                problems.append(f"{folder}: no round here is labelled as its round {j} was "
                                f"({differ(round_, ours)} differ from the nearest)")
            elif open_ := [r for r in alike if r not in placed]:
                placed[open_[0]] = (folder, j)
            else:
                left_out.append((folder, j, round_))
    anew = [r for r in range(len(ours)) if r not in placed]
    problems += [f"{folder}: its round {j} is left out while this run labels its rounds "
                 f"{anew} anew ({differ(round_, [ours[r] for r in anew])} differ from the "
                 f"nearest)" for folder, j, round_ in left_out if anew]
    return placed, problems


def make_teacher(env, train_cfg, student=None) -> TensorDictModuleBase:
    """Who labels: the centralised rollout teacher (``train.teacher=rollout``; its base
    ``student`` is ``student``, the policy as it acts), or a baseline by name, which writes its
    move and no scores (soft labels fall back to its move): how much the teacher's quality
    matters, at the cost of a baseline's step."""
    if train_cfg.teacher == "rollout":
        return RolloutTeacher(env, horizon=train_cfg.teacher_horizon,
                              bases=list(train_cfg.teacher_bases),
                              momentum=train_cfg.teacher_momentum, student=student)
    return BASELINES[train_cfg.teacher].build(env)


def dagger(envs: list, actor, cfg, logger, folder: Path) -> tuple[int, dict]:
    """``train.dagger_iterations`` rounds of DAgger, each an episode in every env of each
    of ``envs`` in turn (one a configuration: ``train.configs``, else the run's own; they
    output the maps the teacher reads, ``z`` and ``awareness``). Labelled round
    ``r = k * len(envs) + c`` is config c's in round k; the actor learns all of them again
    after each round k. The labelled rounds and the actor after each fit are saved in
    ``folder`` (and taken from it first), with how they were labelled (``labelling.yaml``:
    :data:`LABELLING` and the env); returns the env steps taken (frames) and the teacher's
    mean seconds per labelled state, for ``results.json``. With several configurations the
    actor ends set to one of them: :func:`covrl.learning.models.gnn.retarget` sets it back."""
    train_cfg = cfg.train
    policy = RolloutPolicy(actor)  # eager: the teacher's look-ahead is the round's cost
    teachers = [make_teacher(env, train_cfg, policy) for env in envs]  # base student: policy
    outputs = envs[0].observation_spec.keys(True, True)
    keys = list(dict.fromkeys([*actor.in_keys, *(k for k in KEPT if k in outputs)]))
    optim = torch.optim.Adam(actor.parameters(), lr=train_cfg.lr)
    rounds = train_cfg.dagger_iterations * len(envs)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "labelling.yaml").exists():
        OmegaConf.save({"train": {k: train_cfg[k] for k in LABELLING}, "env": cfg.env},
                       folder / "labelling.yaml")
    placed, _ = placement(cfg)  # covrl.config.validate refused rounds labelled otherwise
    saved_rounds = {r: load_round(source / f"round_{j}.pt", actor.in_keys)
                    for r, (source, j) in placed.items()}  # read there, not copied
    saved_rounds.update({r: load_round(folder / f"round_{r}.pt", actor.in_keys)
                         for r in range(rounds) if r not in placed
                         and (folder / f"round_{r}.pt").exists()})  # its own
    fitted = folder / "actor.pt"
    start = 0
    if fitted.exists():  # a stopped run: its actor after its last fitted round
        saved = torch.load(fitted, weights_only=True)
        actor.load_state_dict(saved["actor"])
        load_optimizer(optim, saved["optim"], train_cfg.lr)
        start = saved["rounds"]
    total = sum(train_cfg.dagger_iterations * e.batch_size[0] * e.params.max_steps for e in envs)
    groups = [(env, []) for env in envs]  # each configuration's labelled states
    frames, labelled, seconds = 0, 0, []
    bar = tqdm(total=total, unit="frame", desc="dagger")
    for r in range(rounds):
        k, c = divmod(r, len(envs))
        if r in saved_rounds:
            data, metrics = saved_rounds[r]
            bar.update(metrics.get("dagger/env_steps", data.numel()))
        else:  # labelled_round moves the bar itself
            retarget(actor, envs[c])
            data, metrics = labelled_round(envs[c], policy, teachers[c],
                                           train_cfg.dagger_beta ** k, keys, bar,
                                           train_cfg.dagger_label_every)
            save_round(folder, r, data, metrics)
        frames += metrics.get("dagger/env_steps", data.numel())  # older rounds: every step
        groups[c][1].append(data)
        labelled += data.numel()
        seconds.append(metrics["dagger/teacher_seconds_per_state"])
        if c < len(envs) - 1 or r < start:  # a round ends with its last configuration
            continue
        metrics = dict(metrics)
        metrics["dagger/loss"] = fit(actor, optim, [(env, torch.cat(data)) for env, data
                                                    in groups], train_cfg)
        torch.save({"actor": actor.state_dict(), "optim": optim.state_dict(), "rounds": r + 1},
                   folder / "actor.pt.tmp")
        (folder / "actor.pt.tmp").replace(fitted)
        for key, value in metrics.items():
            logger.log_scalar(key, value, step=frames)
        bar.set_postfix(agree=f"{metrics['dagger/agreement']:.2f}",
                        Z=f"{metrics['dagger/mean_Z']:.3f}", loss=f"{metrics['dagger/loss']:.3f}")
    bar.close()
    return frames, {"labelled_states": labelled,
                    "teacher_seconds_per_state": sum(seconds) / max(len(seconds), 1)}
