"""Frames and GIFs: the pixels say what the state says."""

import os

import imageio.v3 as iio
import matplotlib
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from covrl.envs import CoverageEnv
from covrl.envs import render as rd

# 30 x 30 cells of 1 m, sensing 5 m, links up to 15 m. Agents 0 and 1 are 7 m apart, so
# linked; agent 2 closes the graph at (12, 15) and leaves it (28 m from agent 1) at (28, 28).
NEAR, FAR = (12, 15), (28, 28)


@pytest.fixture(scope="module")
def env():
    return CoverageEnv(n_agents=3, seed=0)


@pytest.fixture(scope="module")
def renderer(env):
    with rd.FrameRenderer(env) as r:
        yield r


def state(third=NEAR, awareness=None):
    """One env's step tensordict; awareness [N, H, W] raw zeta, zeta0 = 0.01 by default."""
    position = torch.tensor([[[5, 5], [12, 5], list(third)]])
    if awareness is None:
        awareness = torch.full((3, 30, 30), 0.01)
    agents = TensorDict({"position": position, "awareness": awareness[None]}, batch_size=[1, 3])
    return TensorDict({"agents": agents}, batch_size=[1])


def at(frame, renderer, x, y):
    """The colour at the point (x, y) in metres, as ints 0..255."""
    return frame[renderer.pixel(x, y)].astype(int)


def cmap_colour(z):
    return np.round(np.array(matplotlib.colormaps[rd.AWARENESS_CMAP](z)[:3]) * 255).astype(int)


def close_to(colour, expected, tol=25):
    return np.abs(colour - np.asarray(expected)).max() <= tol


def test_frame_is_uint8_rgb_of_the_same_size_for_every_state(env, renderer):
    a = renderer.draw(state())
    b = renderer.draw(state(FAR, torch.rand(3, 30, 30) * 3))
    assert a.dtype == np.uint8 and a.ndim == 3 and a.shape[2] == 3
    assert a.shape == b.shape
    assert a.shape == rd.render_frame(state(), env).shape
    assert not np.array_equal(a, b)


def test_heat_map_shows_z_of_each_cell_in_place(renderer):
    zeta = torch.full((3, 30, 30), 0.01)
    zeta[:, 8, 22] = 5.0  # row y = 8, column x = 22
    before, after = renderer.draw(state()), renderer.draw(state(awareness=zeta))
    hot = (22.5, 8.5)  # the cell's centre, in metres
    assert close_to(at(before, renderer, *hot), cmap_colour(0.01), tol=3)
    assert close_to(at(after, renderer, *hot), cmap_colour(1.0), tol=3)
    # the transposed cell is untouched: the map is not drawn with x and y swapped
    assert np.array_equal(at(before, renderer, 8.5, 22.5), at(after, renderer, 8.5, 22.5))
    assert close_to(at(after, renderer, 8.5, 22.5), cmap_colour(0.01), tol=3)


def test_agent_picks_whose_map_is_shown_and_none_is_the_max(renderer):
    zeta = torch.full((3, 30, 30), 0.01)
    zeta[1, 8, 22] = 5.0  # only agent 1 knows this cell
    hot = (22.5, 8.5)
    assert close_to(at(renderer.draw(state(awareness=zeta), agent=0), renderer, *hot),
                    cmap_colour(0.01), tol=3)
    for agent in (1, None):
        frame = renderer.draw(state(awareness=zeta), agent=agent)
        assert close_to(at(frame, renderer, *hot), cmap_colour(1.0), tol=3)


def test_link_colour_says_whether_the_whole_graph_is_connected(renderer):
    mid = (9.0, 5.5)  # halfway between the centres of agents 0 and 1
    connected = at(renderer.draw(state(NEAR)), renderer, *mid)
    disconnected = at(renderer.draw(state(FAR)), renderer, *mid)
    assert close_to(connected, np.array(rd.CONNECTED_COLOUR) * 255)
    assert close_to(disconnected, np.array(rd.DISCONNECTED_COLOUR) * 255)
    assert np.abs(connected - disconnected).max() > 100


def test_no_link_between_agents_out_of_range(renderer):
    # halfway between agents 1 and 2 when 2 is far: heat map only
    mid = ((12.5 + 28.5) / 2, (5.5 + 28.5) / 2)
    assert close_to(at(renderer.draw(state(FAR)), renderer, *mid), cmap_colour(0.01), tol=3)


def test_bad_env_index_or_agent_is_refused_by_name(renderer):
    with pytest.raises(ValueError, match="env_index=1"):
        renderer.draw(state(), env_index=1)
    with pytest.raises(ValueError, match="agent=3"):
        renderer.draw(state(), agent=3)


@pytest.fixture(scope="module")
def small():
    env = CoverageEnv(num_envs=2, n_agents=2, grid_size=(8, 6), sensing_radius=2.0,
                      comm_range=4.0, max_steps=7, seed=1)
    return env, env.rollout(7)


def test_gif_has_one_frame_per_kept_step_and_shows_those_steps(small, tmp_path):
    env, rollout = small
    assert rollout.shape == (2, 7)
    path = tmp_path / "run.gif"
    path.write_bytes(b"an older file")
    assert rd.save_gif(rollout, env, path, env_index=1) == 7
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 7
    last = rd.render_frame(rollout["next"][:, 6], env, env_index=1, step=7)
    assert frames.shape[1:] == last.shape
    assert np.abs(frames[-1].astype(int) - last).mean() < 3  # palette rounding only

    assert rd.save_gif(rollout, env, path, every=3, fps=5) == 3  # steps 1, 4, 7
    assert iio.imread(path, index=None).shape[0] == 3
    assert iio.immeta(path)["duration"] == 200
    assert os.listdir(tmp_path) == ["run.gif"]  # the temporary file is gone


def test_failed_gif_leaves_nothing_behind(small, tmp_path):
    env, rollout = small
    with pytest.raises(ValueError, match="env_index=5"):
        rd.save_gif(rollout, env, tmp_path / "run.gif", env_index=5)
    with pytest.raises(ValueError, match="every=0"):
        rd.save_gif(rollout, env, tmp_path / "run.gif", every=0)
    assert os.listdir(tmp_path) == []
