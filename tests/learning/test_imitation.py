"""DAgger: who drives, what is kept, what is learned, and what a run counts."""

import math

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase

from covrl.baselines.teacher import VALUE
from covrl.envs import CoverageEnv
from covrl.envs.grid import EAST, HOLD, NORTH, SOUTH, WEST
from covrl.learning import imitation
from covrl.learning.checkpoint import policy_for
from covrl.learning.imitation import LABEL, fit, imitation_loss, labelled_round, targets
from covrl.learning.loop import train
from covrl.learning.models.gnn import retarget
from covrl.learning.policy import ACTION, RolloutPolicy, make_actor

VIEWS = dict(grid_size=(8, 8), sensing_radius=1.5, comm_range=3.0, view_radius=2,
             coarse_size=4, shield=True, collision_resolution=False, max_steps=6,
             compile=False)
GNN = ("model=gnn", "model.hidden=16", "model.num_cells=[16]")


class Holds(TensorDictModuleBase):
    """A stand-in teacher: every agent holds."""

    in_keys, out_keys = [("agents", "position")], [ACTION, VALUE]

    def forward(self, td):
        shape = td.get(("agents", "position")).shape[:-1]
        value = torch.nn.functional.one_hot(torch.tensor(HOLD), 5).float().expand(*shape, 5)
        return td.set(ACTION, torch.full(shape, HOLD)).set(VALUE, value)


def sigmas_seen(monkeypatch) -> list:
    """The sigma of every pass of the message-passing network from now on, in order."""
    from covrl.learning.models import gnn

    seen, forward = [], gnn.MessagePassing.forward

    def spy(self, *args, **kwargs):
        seen.append(float(self.sigma[0]))
        return forward(self, *args, **kwargs)

    monkeypatch.setattr(gnn.MessagePassing, "forward", spy)
    return seen


def student(cfg_of, env):
    torch.manual_seed(0)
    return make_actor(env, cfg_of(*GNN).model, "cpu")


@pytest.mark.parametrize("beta", [0.0, 1.0])
def test_the_teacher_drives_with_chance_beta_and_labels_every_state(beta, cfg_of):
    env = CoverageEnv(num_envs=3, n_agents=3, seed=0, **VIEWS)
    actor = student(cfg_of, env)
    keys = [*actor.in_keys, ("agents", "alive")]
    data, metrics = labelled_round(env, RolloutPolicy(actor), Holds(), beta, keys)
    assert data.shape == (3 * 6,) and (data[LABEL] == HOLD).all()
    assert set(data.keys(True, True)) == {*keys, LABEL, VALUE}
    position = data["agents", "position"].view(3, 6, 3, 2)
    stood_still = (position == position[:, :1]).all()
    assert bool(stood_still) == (beta == 1.0)  # the student moves (it is untrained)
    assert 0 <= metrics["dagger/agreement"] < 1 and metrics["dagger/teacher_seconds_per_state"] > 0


def test_every_kth_step_is_labelled_and_the_student_drives_the_others(cfg_of):
    """k = 4 over 6 steps: steps 0 and 4 are labelled; the teacher (holding) drives them, the
    untrained student the rest, and the round still counts all 6 steps of each env."""
    env = CoverageEnv(num_envs=2, n_agents=3, seed=0, **VIEWS)
    actor = student(cfg_of, env)
    keys = [*actor.in_keys, ("agents", "alive")]
    data, metrics = labelled_round(env, RolloutPolicy(actor), Holds(), 1.0, keys, every=4)
    assert data.shape == (2 * 2,) and metrics["dagger/env_steps"] == 2 * 6
    position = data["agents", "position"].view(2, 2, 3, 2)
    assert not (position[:, 0] == position[:, 1]).all()  # the student moved in between


def test_the_loss_is_the_cross_entropy_over_allowed_moves_of_working_agents_and_labels():
    class Zeros(TensorDictModuleBase):
        in_keys, out_keys = [LABEL], [("agents", "logits")]

        def forward(self, td):
            return td.set(("agents", "logits"), torch.zeros(1, 2, 5, requires_grad=True))

    mask = torch.tensor([[[True, True, False, False, True], [True] * 5]])
    batch = TensorDict({LABEL: torch.tensor([[4, 0]]), ("agents", "action_mask"): mask,
                        ("agents", "alive"): torch.tensor([[[True], [True]]])}, [1])
    # uniform over the allowed moves: log 3 for agent 0, log 5 for agent 1
    assert imitation_loss([Zeros()], batch).item() == pytest.approx((math.log(3) + math.log(5)) / 2)
    batch["agents", "alive"][0, 1] = False  # a failed agent is not imitated
    assert imitation_loss([Zeros()], batch).item() == pytest.approx(math.log(3))
    batch["agents", "alive"][0, 1] = True
    batch[LABEL][0, 0] = 2  # a move the shield bars (a baseline teacher's) is not imitated
    assert imitation_loss([Zeros()], batch).item() == pytest.approx(math.log(5))


def test_soft_targets_are_the_softmax_of_the_teachers_scores():
    """tau = 2: scores (0, 2 log 3, -inf, -inf, 0) give (1, 3, 0, 0, 1) / 5; an agent whose
    moves all scored -inf (no candidate kept) learns the teacher's move."""
    inf = float("inf")
    batch = TensorDict({LABEL: torch.tensor([[1, 3]]), VALUE: torch.tensor(
        [[[0.0, 2 * math.log(3), -inf, -inf, 0.0], [-inf] * 5]])}, [1])
    torch.testing.assert_close(targets(batch, 2.0), torch.tensor(
        [[[0.2, 0.6, 0.0, 0.0, 0.2], [0.0, 0.0, 0.0, 1.0, 0.0]]]))
    assert torch.equal(targets(batch, 0.0), torch.tensor([[[0.0, 1, 0, 0, 0], [0, 0, 0, 1, 0]]]))


def test_fitting_learns_the_labels(cfg_of):
    env = CoverageEnv(num_envs=4, n_agents=2, seed=0, **VIEWS)
    actor = student(cfg_of, env)
    keys = [*actor.in_keys, ("agents", "alive")]
    data, _ = labelled_round(env, RolloutPolicy(actor), Holds(), 1.0, keys)
    train_cfg = cfg_of("train.dagger_epochs=30", "train.minibatch_size=8").train
    optim = torch.optim.Adam(actor.parameters(), lr=1e-2)
    before = imitation_loss(actor, data).item()
    fit(actor, optim, [(env, data)], train_cfg)
    assert imitation_loss(actor, data).item() < before / 10
    with torch.no_grad():
        chosen = actor[0](data.copy())["agents", "logits"].argmax(-1)
    assert (chosen == HOLD).all()


def test_fitting_over_configurations_sets_the_actor_to_each(cfg_of):
    """Two configurations whose states differ only in sigma, labelled hold in one and east
    in the other: fitted over both, the one network moves as each's labels say once set to
    that configuration (without setting it, both would read the same inputs)."""
    envs = [CoverageEnv(num_envs=2, n_agents=2, seed=0, **{**VIEWS, "sensing_radius": r})
            for r in (1.0, 3.0)]
    actor = student(cfg_of, envs[0])
    keys = [*actor.in_keys, ("agents", "alive")]
    groups = []
    for env, move in zip(envs, (HOLD, EAST), strict=True):
        data, _ = labelled_round(env, RolloutPolicy(actor), Holds(), 1.0, keys)
        first = data.reshape(2, -1)[:, 0].clone()  # each env's start state, before sensing
        groups.append((env, first.set(LABEL, torch.full((2, 2), move))))
    assert torch.equal(groups[0][1]["agents", "local_view"], groups[1][1]["agents", "local_view"])
    train_cfg = cfg_of("train.dagger_epochs=300", "train.minibatch_size=2").train
    fit(actor, torch.optim.Adam(actor.parameters(), lr=1e-2), groups, train_cfg)
    for (env, data), move in zip(groups, (HOLD, EAST), strict=True):
        retarget(actor, env)
        with torch.no_grad():
            chosen = actor[0](data.copy())["agents", "logits"].argmax(-1)
        learnt = data["agents", "action_mask"][..., move]  # a barred label is not learnt
        assert learnt.any() and (chosen[learnt] == move).all(), move


def test_one_dagger_run_labels_in_each_of_its_configurations(tmp_path, tiny_cfg):
    """``train.configs``: round k labels an episode of each env of each configuration in turn,
    saved as rounds 2k and 2k + 1; the student then runs on a team and a grid the
    configurations did not have."""
    from covrl.config import validate
    student_cfg = (*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                   "train.dagger_iterations=1", "train.teacher_horizon=2",
                   "train.teacher_bases=[greedy]", "train.episodes=0")
    configs = "train.configs=[{n_agents: 4},{sensing_radius: 2.5, grid_size: [7, 5]}]"
    cfg = tiny_cfg(*student_cfg, configs)
    result = train(cfg, tmp_path)
    assert result["dagger_episodes"] == 2 * cfg.train.num_envs
    assert result["labelled_states"] == 2 * cfg.train.num_envs * cfg.env.max_steps
    rounds = [torch.load(tmp_path / "dagger" / f"round_{r}.pt", weights_only=True)
              for r in (0, 1)]
    assert [saved["data"]["agents"]["position"].shape[-2] for saved in rounds] == [
        4, cfg.env.n_agents]
    env = CoverageEnv(num_envs=2, n_agents=5, grid_size=(9, 7), sensing_radius=1.5,
                      comm_range=2.0, view_radius=1, coarse_size=3, shield=True, compile=False)
    assert env.rollout(3, policy_for(env, tmp_path / "checkpoints" / "last.pt"))[
        "agents", "action"].shape == (2, 3, 5)
    for bad in (("train.configs=[{view_radius: 2}]",),  # what the model reads: not a task
                ("train.configs=[{n_agents: 3}]", "train.episodes=4",  # PPO over them:
                 "train.collectors=2")):  # in this process
        with pytest.raises(ValueError, match="train.configs"):
            validate(tiny_cfg(*student_cfg, *bad))


def test_a_run_can_label_by_improving_on_its_own_student(tmp_path, tiny_cfg):
    """``train.teacher_bases=[student]``: DAgger's teacher continues the student itself, and
    its label is the best scored single-agent change of the student's joint move in every
    labelled state where it kept one."""
    cfg = tiny_cfg(*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                   "train.dagger_iterations=2", "train.dagger_beta=0.0",
                   "train.teacher_horizon=3", "train.teacher_bases=[student]",
                   "train.dagger_temperature=0.05", "train.episodes=0")
    train(cfg, tmp_path)
    saved = torch.load(tmp_path / "dagger" / "round_1.pt", weights_only=True)["data"]
    value, label = saved["agents"]["teacher_value"], saved["agents"]["label"]
    best = value.flatten(-2).max(-1).values
    taken = value.gather(-1, label.unsqueeze(-1))[..., 0].max(-1).values
    kept = torch.isfinite(best)
    assert kept.any() and torch.equal(taken[kept], best[kept])


def test_specialists_rounds_fill_a_run_over_their_configurations(tmp_path, tiny_cfg,
                                                                 monkeypatch):
    """Each saved round goes to the round labelled as it was, whatever the folders' order: two
    single-configuration runs' demonstrations are the rounds of one run over both, which then
    labels nothing; a third configuration's rounds are labelled anew, and a specialist of a
    configuration the run does not have is refused, naming the key."""
    from covrl.config import validate
    student_cfg = (*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                   "train.dagger_iterations=1", "train.teacher_horizon=2",
                   "train.teacher_bases=[greedy]", "train.episodes=0", "train.dagger_beta=1.0")
    small = ("env.sensing_radius=2.5", "env.grid_size=[7,5]")
    train(tiny_cfg(*student_cfg, "env.n_agents=4"), tmp_path / "four")
    train(tiny_cfg(*student_cfg, *small), tmp_path / "small")
    folders = f"train.dagger_data=[{tmp_path / 'small' / 'dagger'},{tmp_path / 'four' / 'dagger'}]"
    both = "train.configs=[{n_agents: 4},{sensing_radius: 2.5, grid_size: [7, 5]}]"
    cfg = tiny_cfg(*student_cfg, both, folders)
    assert imitation.placement(cfg) == ({0: (tmp_path / "four" / "dagger", 0),
                                         1: (tmp_path / "small" / "dagger", 0)}, [])
    monkeypatch.setattr(imitation, "labelled_round", lambda *a, **k: pytest.fail("labelled"))
    result = train(cfg, tmp_path / "both")
    assert result["labelled_states"] == 2 * cfg.train.num_envs * cfg.env.max_steps
    three = tiny_cfg(*student_cfg, folders, "train.configs=[{n_agents: 4},{sensing_radius: 2.5, "
                     "grid_size: [7, 5]},{n_agents: 3}]")
    assert sorted(imitation.placement(three)[0]) == [0, 1]  # round 2 is labelled anew
    with pytest.raises(ValueError, match="env.grid_size"):
        validate(tiny_cfg(*student_cfg, folders, "train.configs=[{n_agents: 4},"
                          "{sensing_radius: 2.5}]"))


def test_fitting_with_the_symmetries_learns_each_state_turned(cfg_of, monkeypatch):
    """Each minibatch comes turned by one of the grid's eight symmetries: an east label is
    learnt as each of the four directions, with the state turned alike; without, as east."""
    env = CoverageEnv(num_envs=1, n_agents=2, seed=0, **VIEWS)
    actor = student(cfg_of, env)
    data, _ = labelled_round(env, RolloutPolicy(actor), Holds(), 1.0,
                             [*actor.in_keys, ("agents", "alive")])
    data = data[:1].set(LABEL, torch.full((1, 2), EAST))
    seen = []
    monkeypatch.setattr(imitation, "imitation_loss", lambda a, batch, t: seen.append(
        (int(batch[LABEL][0, 0]), batch["agents", "position"][0])) or
        imitation_loss(a, batch, t))
    optim = torch.optim.Adam(actor.parameters(), lr=1e-3)
    for symmetries, labels in ((False, {EAST}), (True, {NORTH, SOUTH, EAST, WEST})):
        seen.clear()
        train_cfg = cfg_of("train.dagger_epochs=64", f"train.dagger_symmetries={symmetries}").train
        fit(actor, optim, [(env, data)], train_cfg)
        assert {label for label, _ in seen} == labels
        east = data["agents", "position"][0]
        for label, position in seen:
            if label == WEST:  # the mirror in x, or the mirror in x and y (y then too)
                assert torch.equal(position[:, 0], 7 - east[:, 0])


def test_a_baseline_teacher_labels_with_its_own_move_and_scores_none(cfg_of):
    """``train.teacher=greedy``: the labels of demonstrations are greedy's moves on those
    states, and the soft target falls back to them (greedy scores no moves)."""

    from covrl.baselines import BASELINES
    env = CoverageEnv(num_envs=2, n_agents=3, seed=0, maps=["z"], **VIEWS)
    actor = student(cfg_of, env)
    train_cfg = OmegaConf.create({"teacher": "greedy"})
    teacher = imitation.make_teacher(env, train_cfg)
    keys = [*actor.in_keys, ("agents", "alive"), ("agents", "z")]
    data, _ = labelled_round(env, RolloutPolicy(actor), teacher, 1.0, keys)
    greedy = BASELINES["greedy"].build(env)
    again = greedy(data.select(("agents", "z"), ("agents", "position"), ("agents", "alive"))
                   .clone())
    assert torch.equal(again[ACTION], data[LABEL])
    assert torch.isinf(data[VALUE]).all()
    assert torch.equal(targets(data, 0.5), torch.nn.functional.one_hot(data[LABEL], 5).float())


def test_a_dagger_run_counts_its_episodes_and_labelled_states(tmp_path, tiny_cfg):
    cfg = tiny_cfg(*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                   "train.dagger_iterations=2", "train.teacher_horizon=2",
                   "train.teacher_bases=[greedy]", "train.episodes=4")
    result = train(cfg, tmp_path)
    dagger = 2 * cfg.train.num_envs
    assert result["dagger_episodes"] == dagger and result["labelled_states"] == dagger * 12
    assert result["frames"] == (dagger + 4) * 12  # demonstrations count as env steps
    assert result["teacher_seconds_per_state"] > 0
    assert result["connectivity_score"] == 100.0
    # the student runs any team on any grid from its checkpoint, through the Python loader
    env = CoverageEnv(num_envs=2, n_agents=6, grid_size=(9, 7), sensing_radius=1.5,
                      comm_range=2.0, view_radius=1, coarse_size=3, shield=True, compile=False)
    policy = policy_for(env, tmp_path / "checkpoints" / "last.pt")
    data = env.rollout(5, policy)
    assert data["agents", "action"].shape == (2, 5, 6)
    assert data["agents", "action_mask"].gather(-1, data["agents", "action"].unsqueeze(-1)).all()
    with pytest.raises(ValueError, match="local_view"):
        policy_for(CoverageEnv(n_agents=2), tmp_path / "checkpoints" / "last.pt")


def test_dagger_alone_trains_no_ppo_and_bad_teacher_settings_are_refused(tmp_path, tiny_cfg):
    """And PPO after DAgger first trains only its critic: after one iteration the actor is
    the one DAgger alone leaves."""
    from covrl.config import validate
    student = (*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
               "train.dagger_iterations=1", "train.teacher_horizon=2")
    cfg = tiny_cfg(*student, "train.episodes=0")
    result = train(cfg, tmp_path / "alone")
    assert result["iterations"] == 0 and result["frames"] == cfg.train.num_envs * 12
    train(tiny_cfg(*student, "train.episodes=4"), tmp_path / "ppo")
    resumed = train(tiny_cfg(*student, "train.episodes=8", "train.resume="
                             f"{tmp_path / 'ppo' / 'checkpoints' / 'last.pt'}"), tmp_path / "more")
    assert resumed["labelled_states"] == result["labelled_states"]  # DAgger's, kept
    alone, ppo = (torch.load(tmp_path / d / "checkpoints" / "last.pt", weights_only=False)
                  for d in ("alone", "ppo"))
    assert ppo["iteration"] == 1
    assert all(torch.equal(alone["actor"][k], ppo["actor"][k]) for k in alone["actor"])
    for override, key in (("train.teacher_bases=[teacher]", "train.teacher_bases"),
                          ("train.teacher=teacher", "train.teacher"),
                          ("train.dagger_beta=1.5", "train.dagger_beta"),
                          (f"train.dagger_data=[{tmp_path / 'alone'}]", "train.dagger_data"),
                          ("train.dagger_iterations=0", "train.episodes")):
        with pytest.raises(ValueError, match=key):
            validate(tiny_cfg(*GNN, "train.episodes=0", "train.dagger_iterations=1", override))


def test_a_stopped_dagger_goes_on_from_its_saved_rounds_and_another_run_reuses_them(
        tmp_path, tiny_cfg, monkeypatch):
    """Stopped while labelling its second round, a run labels only that round again; a run
    given its ``dagger/`` folder labels nothing, and counts the states it learnt; rounds
    labelled otherwise (another teacher, env, chance or number of envs) are refused."""
    student = (*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
               "train.dagger_iterations=2", "train.teacher_horizon=2",
               "train.teacher_bases=[greedy]", "train.episodes=0", "train.dagger_beta=1.0")
    labelled = labelled_round
    calls = []

    def stops_on_the_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return labelled(*args, **kwargs)

    monkeypatch.setattr(imitation, "labelled_round", stops_on_the_second)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_cfg(*student), tmp_path / "a")
    assert (tmp_path / "a" / "dagger" / "round_0.pt").exists()
    assert torch.load(tmp_path / "a" / "dagger" / "actor.pt")["rounds"] == 1
    calls.clear()
    monkeypatch.setattr(imitation, "labelled_round", lambda *a, **k: (calls.append(1),
                                                                      labelled(*a, **k))[1])
    first = train(tiny_cfg(*student), tmp_path / "a")
    assert len(calls) == 1 and first["labelled_states"] == 2 * tiny_cfg().train.num_envs * 12

    calls.clear()
    again = train(tiny_cfg(*student, "train.dagger_temperature=0.5",
                           f"train.dagger_data=[{tmp_path / 'a' / 'dagger'}]"), tmp_path / "b")
    assert calls == [] and again["labelled_states"] == first["labelled_states"]
    assert again["frames"] == first["frames"]
    assert not (tmp_path / "b" / "dagger" / "round_0.pt").exists()  # read there, not copied
    calls.clear()  # two more rounds of its own on the two reused: saved from round 2 on
    more = (*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
            "train.dagger_iterations=4", "train.teacher_horizon=2",
            "train.teacher_bases=[greedy]", "train.episodes=0", "train.dagger_beta=1.0")
    train(tiny_cfg(*more, f"train.dagger_data=[{tmp_path / 'a' / 'dagger'}]"), tmp_path / "c")
    assert len(calls) == 2
    assert sorted(p.name for p in (tmp_path / "c" / "dagger").glob("round_*")) == [
        "round_2.pt", "round_3.pt"]
    calls.clear()  # two folders' rounds, one after the other, fill the four rounds
    twice = train(tiny_cfg(*more, f"train.dagger_data=[{tmp_path / 'a' / 'dagger'},"
                                  f"{tmp_path / 'a' / 'dagger'}]"), tmp_path / "d")
    assert calls == [] and twice["labelled_states"] == 2 * first["labelled_states"]
    assert not list((tmp_path / "d" / "dagger").glob("round_*"))
    from covrl.config import validate  # rounds labelled or driven otherwise are refused
    data = f"train.dagger_data=[{tmp_path / 'a' / 'dagger'}]"
    for other, key in (("train.dagger_beta=0.5", "dagger_beta"),  # round 1: chance 0.5, not 1
                       ("train.teacher_horizon=3", "teacher_horizon"),
                       (f"train.num_envs={tiny_cfg().train.num_envs + 1}", "num_envs"),
                       ("env.sensing_radius=2.0", "env.sensing_radius")):
        with pytest.raises(ValueError, match=key):
            validate(tiny_cfg(*more, data, other))
    validate(tiny_cfg(*more, data, "train.dagger_beta=0.5", "train.dagger_iterations=1"))
    # a labelling.yaml older than its num_envs: the run's own config says it
    saved = tmp_path / "a" / "dagger" / "labelling.yaml"
    OmegaConf.save({**OmegaConf.to_container(OmegaConf.load(saved)), "train": {
        k: v for k, v in OmegaConf.load(saved).train.items() if k != "num_envs"}}, saved)
    (tmp_path / "a" / ".hydra").mkdir(exist_ok=True)
    OmegaConf.save(tiny_cfg(*student), tmp_path / "a" / ".hydra" / "config.yaml")
    validate(tiny_cfg(*more, data))
    with pytest.raises(ValueError, match="num_envs"):
        validate(tiny_cfg(*more, data, f"train.num_envs={tiny_cfg().train.num_envs + 1}"))
    with pytest.raises(ValueError, match="last_move"):  # the saved rounds lack an input
        imitation.load_round(tmp_path / "a" / "dagger" / "round_0.pt", [("agents", "last_move")])


def test_ppo_over_configurations_takes_each_in_turn_with_its_own_constants(tmp_path, tiny_cfg,
                                                                          monkeypatch):
    """``train.configs`` with PPO: iteration i collects and learns in configuration i mod K;
    every pass of the network in it (the rollouts, the critic's values, the loss) reads that
    configuration's sigma, each configuration's targets are normalised by statistics of its
    own, and the evaluation runs on the run's own env; the run resumes from its checkpoint."""
    from covrl.learning.checkpoint import load_checkpoint

    seen = sigmas_seen(monkeypatch)  # the sigma of every pass of the network, in order
    cfg = tiny_cfg(*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                   "train.configs=[{n_agents: 2, sensing_radius: 2.5},"
                   "{sensing_radius: 1.0, grid_size: [7, 5]}]", "train.episodes=12")
    result = train(cfg, tmp_path / "a")
    assert result["iterations"] == 3 and result["frames"] == 3 * 4 * cfg.env.max_steps
    def changes(values):  # the values in order, each repeat of the one before left out
        return [v for k, v in enumerate(values) if k == 0 or values[k - 1] != v]

    # each collector's first call when it is made, iterations 0, 1, 2, then the evaluation
    # on the run's own env
    assert changes(seen) == [2.5, 1.0, 2.5, 1.0, 2.5, cfg.env.sensing_radius]
    saved = load_checkpoint(tmp_path / "a" / "checkpoints" / "last.pt")
    norms = [saved["loss_module"], saved["configurations"][0]["loss_module"]]
    assert [n["value_norm.running_mean"].shape[0] for n in norms] == [2, cfg.env.n_agents]
    assert all(n["value_norm.debiasing_term"] > 0 for n in norms)  # each learnt its own
    more = tiny_cfg(*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                    "train.configs=[{n_agents: 2, sensing_radius: 2.5},"
                    "{sensing_radius: 1.0, grid_size: [7, 5]}]", "train.episodes=16",
                    f"train.resume={tmp_path / 'a' / 'checkpoints' / 'last.pt'}")
    seen.clear()
    assert train(more, tmp_path / "b")["iterations"] == 4
    assert changes(seen) == [2.5, 1.0, cfg.env.sensing_radius]  # iteration 3: configuration 1


def test_mixed_configurations_collect_and_learn_in_every_one_each_iteration(tmp_path, tiny_cfg,
                                                                            monkeypatch):
    """``train.mixed_configs``: each iteration collects ``num_envs / K`` episodes in every
    configuration and each minibatch step averages one minibatch of each, every pass of the
    network with its own configuration's constants."""
    from covrl.config import validate
    from covrl.learning import loop
    from covrl.learning.checkpoint import load_checkpoint

    seen, steps = sigmas_seen(monkeypatch), []  # each pass's sigma; each configuration's
    # frames and minibatch size
    draw = loop.minibatches
    monkeypatch.setattr(loop, "minibatches", lambda frames, size, *a: steps.append(
        (frames.numel(), size)) or draw(frames, size, *a))
    configs = ("train.configs=[{n_agents: 2, sensing_radius: 2.5},"
               "{sensing_radius: 1.0, grid_size: [7, 5]}]")
    cfg = tiny_cfg(*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true", configs,
                   "train.mixed_configs=true", "train.episodes=8", "train.epochs=1")
    result = train(cfg, tmp_path)
    assert result["iterations"] == 2 and result["frames"] == 8 * cfg.env.max_steps
    # each iteration: 2 envs of each configuration, 12 steps, 24 frames; minibatches of 12,
    # half of train.minibatch_size, from each
    assert steps == [(24, 12)] * 4

    def changes(values):
        return [v for k, v in enumerate(values) if k == 0 or values[k - 1] != v]

    # the collectors' first calls, then each iteration: both collections, both critics'
    # values, and the two minibatch steps, each on both configurations' losses in turn; then
    # the evaluation on the run's own env
    assert changes(seen) == [2.5, 1.0] + [2.5, 1.0] * 8 + [cfg.env.sensing_radius]
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    norms = [saved["loss_module"], saved["configurations"][0]["loss_module"]]
    assert all(n["value_norm.debiasing_term"] > 0 for n in norms)  # both learnt every time
    with pytest.raises(ValueError, match="train.mixed_configs"):  # 4 envs over 3
        validate(tiny_cfg(*GNN, "train.configs=[{n_agents: 2},{n_agents: 3},{n_agents: 4}]",
                          "train.mixed_configs=true"))
    with pytest.raises(ValueError, match="train.mixed_configs"):  # minibatches of 0
        validate(tiny_cfg(*GNN, "train.configs=[{n_agents: 2},{n_agents: 3}]",
                          "train.mixed_configs=true", "train.minibatch_size=1"))


def test_ppo_configurations_are_collected_in_but_never_labelled(tmp_path, tiny_cfg,
                                                               monkeypatch):
    """``train.ppo_configs``: DAgger labels only ``train.configs``' configurations, PPO
    collects and learns in those and the PPO-only ones, each with its own constants, and
    selection scores all of them."""
    from covrl.config import validate

    seen = sigmas_seen(monkeypatch)  # the sigma of every pass of the network, in order
    student_cfg = (*GNN, "env.view_radius=1", "env.coarse_size=3", "env.shield=true",
                   "train.dagger_iterations=1", "train.teacher_horizon=2",
                   "train.teacher_bases=[greedy]")
    cfg = tiny_cfg(*student_cfg, "train.configs=[{n_agents: 2, sensing_radius: 2.5}]",
                   "train.ppo_configs=[{n_agents: 4, sensing_radius: 1.0}]",
                   "train.mixed_configs=true", "train.episodes=8", "train.epochs=1",
                   "train.select_every=1", "train.select_episodes=1")
    result = train(cfg, tmp_path)
    assert result["dagger_episodes"] == cfg.train.num_envs  # one round, one configuration
    assert sorted(p.name for p in (tmp_path / "dagger").glob("round_*.pt")) == ["round_0.pt"]
    assert result["iterations"] == 2
    assert {1.0, 2.5} <= set(seen)  # PPO's passes in both configurations
    assert all(len(scores) == 3 for scores in result["validation_awareness_by_task"])
    for bad in (("train.ppo_configs=[{n_agents: 4}]", "train.episodes=8"),  # no configs
                ("train.configs=[{n_agents: 2}]", "train.ppo_configs=[{n_agents: 4}]",
                 "train.episodes=0"),  # no PPO to collect in them
                ("train.configs=[{n_agents: 2}]", "train.ppo_configs=[{view_radius: 2}]",
                 "train.episodes=8")):  # what the model reads: not a task
        with pytest.raises(ValueError, match="train.ppo_configs"):
            validate(tiny_cfg(*student_cfg, *bad))
    with pytest.raises(ValueError, match="train.mixed_configs"):  # 4 envs over 3 tasks
        validate(tiny_cfg(*student_cfg, "train.configs=[{n_agents: 2},{n_agents: 3}]",
                          "train.ppo_configs=[{n_agents: 4}]", "train.mixed_configs=true",
                          "train.episodes=8"))
