"""How well can the decentralised student (``model=gnn``) fit a teacher at all? Supervised
fitting on a fixed set of the teacher's own demonstrations, with held-out agreement measured
as the fit goes on, then the student's closed-loop mean Z.

    .venv/bin/python experiments/student_fit.py OUT [--teacher greedy] [--train-rounds 4]
        [--steps 4000] [--lr 1e-3] [--every 250] [--rounds A B] [--temperature tau]
        [--episodes 50] [--rule] [override ...]

``override``s are Hydra's (``model.hidden=256``, ``env.sensing_radius=7``...), on top of
``recipe=student_soft_v1`` at N4 sigma5 R5 with ``model.no_reversal=false`` (the rule bars some
of greedy's moves). Demonstrations (16 episodes a round, the teacher driving every step) are
labelled once and kept in ``OUT/data_<teacher>_<rounds>.pt``; the training rounds come from
env seed 3000 + r, the held-out round from env seed 3999 (neither the validation seed 2000 nor
the test seed 9000). ``--rounds A/dagger B/dagger`` learns run A's saved rounds instead and
holds out run B's (``--temperature`` for soft labels, ``model.no_reversal=true`` for the
rule). Writes ``OUT/<name>.json`` with the curve and the closed-loop scores, on validation
start states (eval seed 2000, ``--episodes`` episodes, the most likely allowed move; with
``--rule`` or a student trained with it, under the rule), after the steps of ``--score-at``
and at the end.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from covrl.baselines.teacher import STUDENT, RolloutTeacher
from covrl.config import compose_config
from covrl.envs import CoverageEnv
from covrl.envs.shield import MASK
from covrl.evaluation.rollout import evaluate
from covrl.learning.collectors import env_kwargs
from covrl.learning.imitation import (
    KEPT,
    LABEL,
    imitation_loss,
    labelled_round,
    load_round,
    make_teacher,
)
from covrl.learning.policy import ALIVE, BAR, NoReversal, RolloutPolicy, make_actor


def make_env(cfg, seed: int) -> CoverageEnv:
    return CoverageEnv(num_envs=cfg.train.num_envs, seed=seed, maps=("z", "awareness"),
                       **env_kwargs(cfg.env, compile=False))


@torch.no_grad()
def agreement(actor, data, size: int = 2000) -> tuple[float, float]:
    """Held-out agreement (the most likely allowed move against the label, over the working
    agents whose label is allowed) and loss."""
    hits = count = loss = 0.0
    for index in torch.arange(data.numel()).split(size):
        batch = data[index]
        logits = actor[0](batch.copy()).get(("agents", "logits"))
        allowed = (logits > -BAR / 2) & batch.get(MASK)
        counted = batch.get(ALIVE)[..., 0].bool() & allowed.gather(
            -1, batch.get(LABEL).unsqueeze(-1))[..., 0]
        pick = logits.masked_fill(~allowed, -1e9).argmax(-1)
        hits += float(((pick == batch.get(LABEL)) & counted).sum())
        count += float(counted.sum())
        loss += float(imitation_loss(actor, batch)) * index.numel()
    return hits / count, loss / data.numel()


def with_rule(actor, cfg, env):
    """``actor`` with the rule against undoing one's own last move added where
    ``model.no_reversal`` (the same weights)."""
    if not cfg.model.no_reversal or isinstance(actor[0], NoReversal):
        return actor
    ruled = make_actor(env, cfg.model, "cpu")
    ruled[0].logits.load_state_dict(actor[0].state_dict())
    return ruled


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out", type=Path)
    parser.add_argument("--teacher", default="greedy")
    parser.add_argument("--train-rounds", type=int, default=4)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--every", type=int, default=250)
    parser.add_argument("--name", default=None)
    parser.add_argument("--rounds", nargs=2, type=Path, default=None,
                        help="two runs' dagger/ folders: learn the first's rounds, hold out "
                             "the second's")
    parser.add_argument("--temperature", type=float, default=0.0, help="soft labels' tau")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--dagger", type=int, default=0,
                        help="DAgger rounds after the first fit: the student drives 16 episodes, "
                             "the teacher labels them")
    parser.add_argument("--dagger-steps", type=int, default=200, help="steps after each round")
    parser.add_argument("--label-every", type=int, default=1)
    parser.add_argument("--improve-student", action="store_true",
                        help="DAgger rounds labelled by the rollout teacher on the student "
                             "itself (base student), not on the hand-written bases")
    parser.add_argument("--init", type=Path, default=None,
                        help="start from this saved actor (e.g. with --steps 0)")
    parser.add_argument("--horizon", type=int, default=0, help="its look-ahead (0: train's)")
    parser.add_argument("--held", type=int, default=2000, help="states to measure agreement on")
    parser.add_argument("--rule", action="store_true", help="score under model.no_reversal")
    parser.add_argument("--score-at", type=int, nargs="*", default=[],
                        help="steps after which to score on validation too (and at the end)")
    parser.add_argument("overrides", nargs="*")
    args, rest = parser.parse_known_args()
    args.overrides += rest
    torch.set_num_threads(1)
    cfg = compose_config("config", ["recipe=student_soft_v1", "env.n_agents=4",
                                    "env.sensing_radius=5", "env.comm_range=5",
                                    "model.no_reversal=false", f"train.teacher={args.teacher}",
                                    *args.overrides])
    args.out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(0)
    env = make_env(cfg, 3000)
    actor = make_actor(env, cfg.model, "cpu")
    if args.init:  # a student saved by an earlier fit (its Adam state starts afresh)
        actor.load_state_dict(torch.load(args.init, weights_only=True))
    keys = list(dict.fromkeys([*actor.in_keys, *KEPT]))
    cache = args.out / f"data_{args.teacher}_{args.train_rounds}.pt"
    if args.rounds:  # saved DAgger rounds: the first folder's to learn, the second's to hold out
        train, held = (torch.cat([load_round(p, keys)[0] for p in sorted(Path(d).glob(
            "round_*.pt"))]) for d in args.rounds)
    elif cache.exists():
        saved = torch.load(cache, weights_only=True)
        train, held = (TensorDict.from_dict(saved[k], batch_size=[saved[k + "_size"]])
                       for k in ("train", "held"))
    else:
        policy, rounds = RolloutPolicy(actor), []
        for r in [*range(args.train_rounds), 999]:
            env = make_env(cfg, 3000 + r)
            data, metrics = labelled_round(env, policy, make_teacher(env, cfg.train), 1.0, keys)
            rounds.append(data)
            print(f"round {r}: teacher mean Z {metrics['dagger/mean_Z']:.4f}", flush=True)
        train, held = torch.cat(rounds[:-1]), rounds[-1]
        torch.save({"train": train.to_dict(), "train_size": train.numel(),
                    "held": held.to_dict(), "held_size": held.numel()}, cache)
    cfg.eval.seed, cfg.eval.episodes, cfg.model.no_reversal = 2000, args.episodes, args.rule
    sample = torch.Generator().manual_seed(1)
    held = held[torch.randperm(held.numel(), generator=sample)[:args.held]]  # a fixed subset
    seen = train[torch.randperm(train.numel(), generator=sample)[:args.held]]
    optim = torch.optim.Adam(actor.parameters(), lr=args.lr)
    name = args.name or "_".join([args.teacher, str(args.train_rounds), str(args.steps),
                                  str(args.lr), *args.overrides]).replace("/", "-")
    curve, started = [], time.perf_counter()
    generator = torch.Generator().manual_seed(0)

    def score(step: int) -> None:
        torch.save(actor.state_dict(), args.out / f"{name}_actor_{step}.pt")
        for sample in (False, True):
            cfg.eval.sample = sample
            scored = evaluate(RolloutPolicy(with_rule(actor, cfg, env)), cfg.env, cfg.eval,
                              progress=False)
            tag = "_sampled" if sample else ""
            curve[-1] |= {f"mean_awareness{tag}": scored["mean_awareness"],
                          f"xi{tag}": scored["connectivity_score"]}
        cfg.eval.sample = False

    step, phases = 0, [args.steps] + [args.dagger_steps] * args.dagger
    for phase, steps in enumerate(phases):
        if phase:  # a DAgger round: the student drives (under its rule), the teacher labels
            labels = make_env(cfg, 4000 + phase)
            student = RolloutPolicy(with_rule(actor, cfg, env))
            teacher = RolloutTeacher(labels, horizon=args.horizon or cfg.train.teacher_horizon,
                                     bases=[STUDENT], student=student) \
                if args.improve_student else make_teacher(labels, cfg.train)
            data, metrics = labelled_round(labels, student, teacher, 0.0, keys,
                                           every=args.label_every)
            train = torch.cat((train, data))
            print(f"DAgger round {phase}: the student's mean Z {metrics['dagger/mean_Z']:.4f}, "
                  f"{train.numel()} states, teacher "
                  f"{metrics['dagger/teacher_seconds_per_state']:.3f} s a state", flush=True)
        order, at = torch.randperm(train.numel(), generator=generator), 0
        for _ in range(steps):
            step += 1
            if at + cfg.train.minibatch_size > train.numel():
                order, at = torch.randperm(train.numel(), generator=generator), 0
            loss = imitation_loss(actor, train[order[at:at + cfg.train.minibatch_size]],
                                  args.temperature)
            at += cfg.train.minibatch_size
            loss.backward()
            torch.nn.utils.clip_grad_norm_(actor.parameters(), cfg.train.max_grad_norm)
            optim.step()
            optim.zero_grad()
            last = step == sum(phases[:phase + 1])
            if step % args.every == 0 or last:
                held_agree, held_loss = agreement(actor, held)
                train_agree, _ = agreement(actor, seen)
                curve.append({"step": step, "phase": phase, "train_loss": float(loss.detach()),
                              "held_loss": held_loss, "held_agreement": held_agree,
                              "train_agreement": train_agree, "train_states": train.numel(),
                              "seconds": time.perf_counter() - started})
                if step in args.score_at or last:
                    score(step)
                print(json.dumps(curve[-1]), flush=True)
    scored = curve[-1]
    result = {"curve": curve, "mean_awareness": scored["mean_awareness"], "xi": scored["xi"],
              "args": {k: [str(x) for x in v] if k == "rounds" and v else
                       str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}}
    (args.out / f"{name}.json").write_text(json.dumps(result, indent=1))
    ruled = args.rule or isinstance(actor[0], NoReversal)
    print(f"validation (eval seed 2000, {args.episodes} episodes, rule={ruled}): mean Z "
          f"{scored['mean_awareness']:.4f} (sampled {scored['mean_awareness_sampled']:.4f}), "
          f"xi {scored['xi']:.1f}")


if __name__ == "__main__":
    main()
