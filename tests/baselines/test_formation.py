"""The formation sweep: a closed leader tour, the row it keeps, and a team that stays connected."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from covrl.baselines.formation import (
    FormationBaseline,
    LocalFormationBaseline,
    TreeFormationBaseline,
    relay,
)
from covrl.envs import CoverageEnv
from covrl.envs.graph import comm_graph, reachability
from covrl.envs.grid import EAST, HOLD, MOVES, NORTH, SOUTH, WEST


def test_spacing_lanes_and_rows_follow_sigma_and_r():
    env = CoverageEnv(n_agents=4, sensing_radius=5.0, comm_range=5.0)  # 30 x 30
    policy = FormationBaseline(env)
    assert policy.spacing == 3  # min(2 sigma = 10, R - 2 = 3)
    assert (policy.y_bot, policy.y_top) == (5, 24)
    lanes = policy.lanes.tolist()
    assert lanes[0] == 5 and lanes[-1] == 29 - 5 - 9 and len(lanes) % 2 == 0


def test_the_leader_tour_is_closed_and_visits_every_lane():
    env = CoverageEnv(n_agents=3, grid_size=(20, 12), sensing_radius=2.0, comm_range=6.0)
    policy = FormationBaseline(env)
    moves = {NORTH: (0, 1), SOUTH: (0, -1), EAST: (1, 0), WEST: (-1, 0)}
    cell = (int(policy.lanes[0]), policy.y_bot)
    seen, path = set(), []
    for _ in range(2000):
        path.append(cell)
        if cell in seen:
            break
        seen.add(cell)
        move = int(policy.tour[cell[1], cell[0]])  # the tabulated tour, as the rule says
        assert int(policy.leader_move(torch.tensor([cell]))[0]) == move
        dx, dy = moves[move]
        cell = (cell[0] + dx, cell[1] + dy)
        assert 0 <= cell[0] < 20 and 0 <= cell[1] < 12
    assert path[-1] == path[0]  # back where it started: a closed tour
    assert {x for x, _ in path} >= set(policy.lanes.tolist())
    assert {y for _, y in path} == set(range(policy.y_bot - 1, policy.y_top + 1))


@pytest.mark.parametrize("n_agents, sigma, comm_range", [(2, 7.0, 15.0), (4, 5.0, 5.0),
                                                         (6, 7.0, 5.0), (8, 2.0, 3.0)])
@pytest.mark.parametrize("baseline", [FormationBaseline, LocalFormationBaseline,
                                      TreeFormationBaseline])
def test_a_connected_team_stays_connected_and_forms_its_row(n_agents, sigma, comm_range,
                                                            baseline):
    env = CoverageEnv(num_envs=16, n_agents=n_agents, sensing_radius=sigma,
                      comm_range=comm_range, collision_resolution=False, seed=1)
    policy = baseline(env)
    td = env.reset()
    for _ in range(300):
        td = env.step(policy(td))
        assert td["next", "connected"].all()
        td = step_mdp(td)
    # the row: each agent about `spacing` cells east of the one before it (the local
    # followers lag a step a hop behind a turning leader, so measured link by link)
    position = td["agents", "position"]
    offset = position[:, 1:] - position[:, :-1]
    off_slot = (offset[..., 1].abs() + (offset[..., 0] - policy.spacing).abs()).float()
    assert (off_slot <= 2).float().mean() > 0.9


@pytest.mark.parametrize("baseline", [FormationBaseline, LocalFormationBaseline,
                                      TreeFormationBaseline])
def test_the_env_s_mask_and_the_baseline_s_own_give_the_same_moves(baseline):
    # with the shield the baseline reads the env's ("agents", "action_mask"), without it makes
    # the same mask itself: the same moves, step for step, failures included
    kwargs = dict(num_envs=8, n_agents=5, sensing_radius=3.0, comm_range=6.0, seed=3,
                  collision_resolution=False, failure_prob=0.5)
    shielded, plain = CoverageEnv(shield=True, **kwargs), CoverageEnv(**kwargs)
    a, b = baseline(shielded), baseline(plain)
    assert ("agents", "action_mask") in a.in_keys and ("agents", "action_mask") not in b.in_keys
    td_a, td_b = shielded.reset(), plain.reset()
    for _ in range(200):
        td_a, td_b = a(td_a), b(td_b)
        assert torch.equal(td_a["agents", "action"], td_b["agents", "action"])
        td_a, td_b = step_mdp(shielded.step(td_a)), step_mdp(plain.step(td_b))
    assert not torch.equal(td_a["agents", "position"], shielded.reset()["agents", "position"])


def test_local_followers_place_their_slots_from_linked_team_mates_only():
    # R = 5 m: spacing min(2 sigma, 5 - 2) = 3 cells, links up to 5 cells
    env = CoverageEnv(n_agents=3, sensing_radius=5.0, comm_range=5.0)
    local, leader = LocalFormationBaseline(env), FormationBaseline(env)
    rank = torch.arange(3).expand(1, 3)

    def slots(policy, *cells):
        position = torch.tensor([cells])
        linked = comm_graph(position, env.params.comm_d2)
        return policy.goals(position, rank, rank == 0, linked)[0][0].tolist()

    # a row in formation: each follower's predecessor is linked, so both place it alike
    row = ((2, 5), (5, 5), (8, 5))
    assert slots(local, *row)[1:] == slots(leader, *row)[1:] == [[5, 5], [8, 5]]
    # agent 1 is linked only to agent 2 (0 is 8 cells off): 3 cells west of it; agent 2 is
    # linked to 0 and 1 and places itself from 1, the nearest lower rank
    assert slots(local, (0, 0), (8, 0), (4, 0))[1:] == [[1, 0], [11, 0]]
    assert slots(leader, (0, 0), (8, 0), (4, 0))[1:] == [[3, 0], [6, 0]]
    # agent 2 has no linked team-mate: it stays where it is
    assert slots(local, (0, 0), (3, 0), (20, 20))[2] == [20, 20]


def test_a_blocked_follower_steps_toward_its_senior_team_mate_and_frees_the_leader():
    # A deadlock met in evaluation (N = 6, sigma = 7 m, R = 5 m: spacing 3, links up to 5
    # cells). The leader (15, 22) heads west for its lane, and its only link, agent 3 at
    # (20, 22), is 5 cells long, so the shield lets it only hold or step east. Agent 3 places
    # its slot from agent 1 (24, 22), 6 cells east of it, and the same link lets it only hold
    # or step west: both would hold for ever. Agent 3 steps west, toward the leader, instead.
    env = CoverageEnv(n_agents=6, sensing_radius=7.0, comm_range=5.0)
    policy = LocalFormationBaseline(env)
    position = torch.tensor([[[15, 22], [24, 22], [27, 22], [20, 22], [23, 22], [26, 22]]])
    moves, leader_moved = torch.tensor(MOVES), 0
    for step in range(60):
        action = policy(TensorDict({("agents", "position"): position}, [1]))["agents", "action"]
        if step == 0:
            assert action.tolist() == [[HOLD, HOLD, HOLD, WEST, HOLD, HOLD]]
        leader_moved += int(action[0, 0] != HOLD)
        position = position + moves[action]  # collision resolution off
        assert reachability(comm_graph(position, env.params.comm_d2)).all()
    assert leader_moved >= 10  # the leader, 7 cells east of its lane (x = 8), gets going


def test_hop_counts_parents_and_leads_of_the_tree_sweep_by_hand():
    # links 0-1, 1-2, 2-3, 1-3 and 4-5 (agents 4, 5 split off): hop counts 0, 1, 2, 2 from
    # agent 0, and 4, 5 lead by the lowest rank of their component, 4
    env = CoverageEnv(n_agents=6, sensing_radius=5.0, comm_range=5.0)
    policy = TreeFormationBaseline(env)
    linked = torch.zeros(1, 6, 6, dtype=torch.bool)
    for i, j in ((0, 1), (1, 2), (2, 3), (1, 3), (4, 5)):
        linked[0, i, j] = linked[0, j, i] = True
    rank, alive = torch.arange(6).view(1, 6), torch.ones(1, 6, dtype=torch.bool)
    lead = policy.leads(rank, alive, linked)
    assert lead.tolist() == [[True, False, False, False, True, False]]
    hops = relay(torch.where(lead, 0, 6), linked, lambda heard: heard + 1)
    assert hops.tolist() == [[0, 1, 2, 2, 0, 1]]
    parent, has = policy.parent(rank, lead, linked)
    # agent 3 is linked to 1 (one hop nearer) and 2 (as near, of a lower rank): both come
    # before it, and 2, the nearest lower rank, keeps the row's order
    assert parent[0, 1:4, 0].tolist() == [0, 1, 2] and parent[0, 5, 0] == 4
    # without the link 2-3, agent 3's only team-mate before it is 1
    linked[0, 2, 3] = linked[0, 3, 2] = False
    assert policy.parent(rank, lead, linked)[0][0, 3, 0] == 1
    linked[0, 2, 3] = linked[0, 3, 2] = True
    assert has.tolist() == [[False, True, True, True, False, True]]
    # agent 0 failed: agent 1 has rank 0 and leads, and 0 has neither links nor a parent
    alive[0, 0] = False
    rank = alive.long().cumsum(-1) - 1
    cut = linked & alive.unsqueeze(-1) & alive.unsqueeze(-2)
    assert policy.leads(rank, alive, cut).tolist() == [[False, True, False, False, True, False]]
    assert policy.parent(rank, policy.leads(rank, alive, cut), cut)[1][0, 0] == False  # noqa: E712


def test_the_tree_sweep_frees_a_row_that_the_one_hop_sweep_leaves_cycling():
    # Met in evaluation (N = 6, sigma = 7 m, R = 5 m: spacing 3, links up to 5 cells): a
    # diagonal chain 0-1-2-3-5-4 whose every link is long. The leader (7, 17) heads north
    # up its lane (x = 7), but its link to agent 1 lets it only go south, east or hold; agent
    # 1 is blocked on its way north, steps west toward the leader, then east to its slot
    # again, and the row waits for ever under the one-hop sweep. Over the tree the followers
    # close in behind their parents and the leader gets going.
    env = CoverageEnv(n_agents=6, sensing_radius=7.0, comm_range=5.0)
    start = torch.tensor([[[7, 17], [10, 14], [12, 11], [16, 8], [15, 3], [17, 4]]])
    moves = torch.tensor(MOVES)
    for baseline, least, most in ((LocalFormationBaseline, 0, 0), (TreeFormationBaseline, 10, 60)):
        policy, position, leader_moved = baseline(env), start, 0
        for _ in range(60):
            td = TensorDict({("agents", "position"): position}, [1])
            action = policy(td)["agents", "action"]
            leader_moved += int(action[0, 0] != HOLD)
            position = position + moves[action]  # collision resolution off
            assert reachability(comm_graph(position, env.params.comm_d2)).all()
        assert least <= leader_moved <= most, baseline.__name__
