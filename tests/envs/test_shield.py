"""The connectivity shield: hand-computed masks, and its guarantee as a property test."""

import pytest
import torch
from torchrl.envs.utils import step_mdp

from covrl.envs import CoverageEnv
from covrl.envs.grid import MOVES
from covrl.envs.shield import action_mask, link_moves, rng_links

NORTH, SOUTH, EAST, WEST, HOLD = range(5)


def pos(*cells):
    return torch.tensor([cells], dtype=torch.long)


def moves_of(comm_d2, dx, dy):
    table = link_moves(comm_d2, 40)
    r = (table.shape[0] - 1) // 2
    return "".join("NSEWH"[k] for k in range(5) if table[r + dy, r + dx, k])


def test_link_moves_by_hand():
    # R = 5 cells. Up to length 3 a link survives any pair of moves; at 4 on a row each end
    # may also step sideways (both sideways in opposite directions: (4, +-2), 20 <= 25), not
    # away ((5, +-1) or (6, 0) > 25); at 5 only toward; on the diagonal (3, 3) a sideways
    # step of one end and the opposite of the other give (3, 5), 34 > 25: only toward.
    assert moves_of(25, 3, 0) == "NSEWH"
    assert moves_of(25, 4, 0) == "NSEH" and moves_of(25, -4, 0) == "NSWH"
    assert moves_of(25, 0, 4) == "NEWH" and moves_of(25, 0, -4) == "SEWH"
    assert moves_of(25, 5, 0) == "EH" and moves_of(25, 3, 3) == "NEH"
    assert moves_of(25, 4, 4) == "H"  # longer than R: no link, the table is never read there
    # R < 2 cells: two agents on one cell cannot both step the same way (distance 2 > R)
    assert moves_of(2, 0, 0) == "H" and moves_of(2, 1, 0) == "EH" and moves_of(4, 0, 0) == "NSEWH"


@pytest.mark.parametrize("comm_d2", [1, 2, 4, 8, 9, 16, 24, 25, 50, 225])
def test_link_moves_keep_every_link_and_contain_the_moves_toward(comm_d2):
    """By brute force over every offset within R: the two ends' sets are S(delta) and
    -S(delta); any pair of their moves keeps the link; every move toward is in; hold is in; a
    link no pair of moves can break allows everything (so the toward-only rule before it is a
    subset)."""
    table = link_moves(comm_d2, 40)
    r = (table.shape[0] - 1) // 2
    moves = torch.tensor(MOVES)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            if dx * dx + dy * dy > comm_d2:
                continue
            mine, theirs = table[r + dy, r + dx], table[r - dy, r - dx]
            assert mine[HOLD] and theirs[HOLD]
            for a in mine.nonzero().flatten().tolist():
                assert theirs[[SOUTH, NORTH, WEST, EAST, HOLD][a]]  # -S(delta)
                for b in theirs.nonzero().flatten().tolist():
                    after = torch.tensor((dx, dy)) + moves[b] - moves[a]
                    assert (after * after).sum() <= comm_d2, (dx, dy, a, b)
            toward = (torch.tensor((dx, dy)) * moves[:4]).sum(-1) > 0
            assert mine[:4][toward].all()
            after = torch.tensor((dx, dy)) - moves.view(5, 1, 2) - moves.view(1, 5, 2)
            if (after * after).sum(-1).max() <= comm_d2:  # no pair can break it: no constraint
                assert mine.all()


def test_a_link_of_length_r_lets_each_end_only_hold_or_close_in():
    # R = 3 cells, agents 3 apart on a row of a 10 x 5 grid
    mask = action_mask(pos((2, 2), (5, 2)), 10, 5, comm_d2=9)[0]
    assert mask[0].tolist() == [False, False, True, False, True]  # east (toward 1), hold
    assert mask[1].tolist() == [False, False, False, True, True]  # west (toward 0), hold


def test_a_diagonal_link_of_length_r_allows_both_axes_toward():
    mask = action_mask(pos((2, 1), (4, 3)), 10, 5, comm_d2=8)[0]  # d2 = 8 = R^2
    assert mask[0].tolist() == [True, False, True, False, True]  # north, east, hold
    assert mask[1].tolist() == [False, True, False, True, True]  # south, west, hold


def test_short_links_and_links_outside_the_rng_constrain_nothing():
    # R = 5: a link of length 2 survives any moves; only the walls mask moves (agent 0 is in
    # the corner)
    mask = action_mask(pos((0, 0), (2, 0)), 10, 5, comm_d2=25)[0]
    assert mask[0].tolist() == [True, False, True, False, True]
    assert mask[1].tolist() == [True, False, True, True, True]
    # R = 4 on a line: agent 1 witnesses that 0-2 is not an RNG link (it is longer than both)
    rng = rng_links(pos((0, 2), (2, 2), (4, 2)), comm_d2=16)[0]
    assert rng.tolist() == [[False, True, False], [True, False, True], [False, True, False]]


@pytest.mark.parametrize("n_agents, comm_range, grid", [
    (2, 2.0, (8, 8)), (3, 3.0, (10, 7)), (4, 5.0, (20, 20)), (6, 5.0, (20, 20)),
    (8, 3.0, (12, 12)), (8, 15.0, (20, 20)), (5, 1.5, (9, 9)),
])
def test_any_allowed_joint_action_keeps_a_connected_team_connected(n_agents, comm_range, grid):
    """From random connected starts, 32 envs x 150 steps of uniformly random allowed moves,
    collision resolution off (the evaluation setting): never disconnected, never an empty
    mask, and, where R spans at least 3 cells, most agent-steps have a real choice (with
    R = 1.5 cells every link is tight and a clumped team mostly holds)."""
    env = CoverageEnv(num_envs=32, n_agents=n_agents, comm_range=comm_range, grid_size=grid,
                      sensing_radius=1.0, collision_resolution=False, shield=True, seed=3,
                      max_steps=1000)
    g = torch.Generator().manual_seed(0)
    td = env.reset()
    choices = []
    for _ in range(150):
        mask = td["agents", "action_mask"]
        assert mask[..., HOLD].all()
        score = torch.rand(mask.shape, generator=g).masked_fill(~mask, -1.0)
        td = env.step(td.set(("agents", "action"), score.argmax(-1)))
        assert td["next", "connected"].all()
        choices.append(mask.sum(-1).float())
        td = step_mdp(td)
    only_hold = (torch.stack(choices) == 1).float().mean().item()
    assert comm_range < 3 or only_hold < 0.5, only_hold


def test_the_env_outputs_the_mask_at_reset_and_after_each_step():
    env = CoverageEnv(num_envs=2, n_agents=3, grid_size=(6, 6), comm_range=2.0, shield=True,
                      seed=0)
    td = env.reset()
    assert td["agents", "action_mask"].shape == (2, 3, 5)
    expected = action_mask(td["agents", "position"], 6, 6, env.params.comm_d2)
    assert torch.equal(td["agents", "action_mask"], expected)
    nxt = env.rand_step(td)["next"]
    assert torch.equal(nxt["agents", "action_mask"],
                       action_mask(nxt["agents", "position"], 6, 6, env.params.comm_d2))
    assert "action_mask" not in CoverageEnv(n_agents=3).reset()["agents"].keys()
