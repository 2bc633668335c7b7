"""The grid's symmetries: a turned labelled state is the state of the turned domain."""

import pytest
import torch
from tensordict import TensorDict

from covrl.envs import CoverageEnv
from covrl.envs.graph import graph
from covrl.envs.grid import EAST, HOLD, MOVES, NORTH, SOUTH, WEST
from covrl.envs.observations import outputs
from covrl.envs.physics import CoverageState, move
from covrl.learning.symmetry import FLIP_X, FLIP_Y, SWAP, move_image, symmetries, transform

AGENTS = ("position", "local_view", "coarse_view", "action_mask")


def turned_maps(maps: torch.Tensor, symmetry: int) -> torch.Tensor:
    """``[..., H, W]`` maps of the turned domain."""
    if symmetry & FLIP_X:
        maps = maps.flip(-1)
    if symmetry & FLIP_Y:
        maps = maps.flip(-2)
    return maps.transpose(-1, -2) if symmetry & SWAP else maps


def test_moves_turn_as_their_directions():
    assert move_image(FLIP_X).tolist() == [NORTH, SOUTH, WEST, EAST, HOLD]
    assert move_image(FLIP_Y).tolist() == [SOUTH, NORTH, EAST, WEST, HOLD]
    assert move_image(SWAP).tolist() == [EAST, WEST, NORTH, SOUTH, HOLD]
    for s in range(8):  # each is a permutation that keeps hold, and moves stay unit steps
        image = move_image(s)
        assert sorted(image.tolist()) == list(range(5)) and image[HOLD] == HOLD
    assert symmetries(8, 8) == list(range(8)) and symmetries(8, 6) == list(range(4))


@pytest.mark.parametrize("symmetry", range(8))
def test_a_turned_state_reads_as_the_turned_domain(symmetry):
    """The env's outputs of the turned state (positions and maps turned) are the turned
    outputs of the state, for the window, the coarse view (4 divides 8), the shield's mask
    and the positions; and a move and its image lead to turned cells."""
    env = CoverageEnv(num_envs=3, n_agents=4, grid_size=(8, 8), sensing_radius=1.5,
                      comm_range=3.0, view_radius=2, coarse_size=4, shield=True, seed=1,
                      maps=["awareness"], compile=False)
    td = env.rollout(4, break_when_any_done=False)[:, -1]["next"]
    p = env.params
    position, awareness = td["agents", "position"], td["agents", "awareness"]
    x, y = position.unbind(-1)
    x, y = (7 - x if symmetry & FLIP_X else x), (7 - y if symmetry & FLIP_Y else y)
    turned_position = torch.stack((y, x) if symmetry & SWAP else (x, y), -1)
    states = [CoverageState(q, a, torch.zeros_like(a), a.flatten(2).sum(-1),
                            torch.zeros(3, dtype=torch.long), None)
              for q, a in ((position, awareness), (turned_position,
                                                   turned_maps(awareness, symmetry)))]
    original, turned = (outputs(s, graph(s.position, p.comm_d2), p) for s in states)
    batch = TensorDict({("agents", "position"): position,
                        **{("agents", k): original[k] for k in AGENTS[1:]}}, [3])
    label = torch.randint(5, (3, 4))
    out = transform(batch.set(("agents", "label"), label), symmetry, 8, 8)
    assert torch.equal(out["agents", "position"], turned_position)
    for k in AGENTS[1:]:  # the pooled means add the same cells in another order
        torch.testing.assert_close(out["agents", k], turned[k], msg=k)
    free = torch.ones(8, 8, dtype=torch.bool)
    after, _ = move(position, label, free)
    turned_after, _ = move(turned_position, out["agents", "label"], free)
    ax, ay = after.unbind(-1)
    ax, ay = (7 - ax if symmetry & FLIP_X else ax), (7 - ay if symmetry & FLIP_Y else ay)
    assert torch.equal(turned_after, torch.stack((ay, ax) if symmetry & SWAP else (ax, ay), -1))


def test_swapping_x_and_y_needs_a_square_grid():
    batch = TensorDict({("agents", "position"): torch.zeros(1, 2, 2, dtype=torch.long)}, [1])
    with pytest.raises(ValueError, match="square grid"):
        transform(batch, SWAP, 8, 6)
    assert len(MOVES) == 5
