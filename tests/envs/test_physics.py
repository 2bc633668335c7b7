"""Each equation on a tiny grid, against numbers worked out by hand."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from covrl.envs import graph, grid, observations, physics, rewards
from covrl.envs import step as step_module
from covrl.envs.params import NEVER, CoverageParams

NORTH, SOUTH, EAST, WEST, HOLD = range(5)


OPEN = torch.ones(3, 4, dtype=torch.bool)  # a 4 x 3 grid without obstacles


def pos(*cells):
    """One env: pos((x, y), ...) -> [1, N, 2]."""
    return torch.tensor([cells], dtype=torch.long)


def params(**kw):
    """4 x 3 cells of 1 m; sensing 1 m, comm range 2 m and collision distance 1 m give the
    squared cell counts 1, 4 and 1."""
    base = dict(n_agents=2, grid_size=(4, 3), sensing_radius=1.0, comm_range=2.0,
                collision_distance=1.0, max_steps=3)
    base.update(kw)
    return CoverageParams(**base)


def test_params_derive_cell_counts_from_metres():
    p = params(cell_size=0.5, sensing_radius=1.2, comm_range=2.0, collision_distance=None)
    assert (p.width, p.height) == (4, 3)
    assert (p.sense_d2, p.comm_d2, p.collision_d2) == ((5,) * p.n_agents, 16, 1)  # 2.4, 4, 1


def test_max_sq_cells_is_exact_at_the_disk_edge():
    assert grid.max_sq_cells(5.0, 1.0) == 25  # (3, 4) is exactly 5 m away: inside
    assert grid.max_sq_cells(1.5, 1.0) == 2
    assert grid.max_sq_cells(2.0, 2.0) == 1
    assert grid.max_sq_cells(0.0, 1.0) == 0
    assert grid.max_sq_cells(0.3, 1.0) == 0


def test_move_follows_eq6_and_walls_stop_the_agent():
    # 4 x 3 grid; eq. (6) order: north (0,+1), south (0,-1), east (+1,0), west (-1,0), hold
    start = pos((1, 1), (1, 1), (1, 1), (1, 1), (1, 1), (0, 0), (3, 2), (0, 0), (3, 2))
    action = torch.tensor([[NORTH, SOUTH, EAST, WEST, HOLD, WEST, NORTH, SOUTH, EAST]])
    new, oob = physics.move(start, action, OPEN)
    assert new[0].tolist() == [[1, 2], [1, 0], [2, 1], [0, 1], [1, 1],
                               [0, 0], [3, 2], [0, 0], [3, 2]]
    assert oob[0].tolist() == [False] * 5 + [True] * 4


def test_collision_flag_uses_the_collision_distance():
    p = pos((0, 0), (1, 0), (3, 2), (2, 1))
    assert physics.collision_flags(p, 1)[0].tolist() == [True, True, False, False]
    assert physics.collision_flags(p, 2)[0].tolist() == [True, True, True, True]  # diagonals
    assert physics.collision_flags(pos((0, 0), (0, 0), (3, 2)), 0)[0].tolist() == [
        True, True, False]


def test_resolution_is_one_ordered_pass_north_east_else_south_west():
    # agent 1 clashes with 0 and goes NE; agent 2 clashes with 0 too and also goes NE,
    # onto agent 1: one pass, no re-check.
    out = physics.resolve_collisions(pos((1, 1), (1, 1), (1, 1)), OPEN)
    assert out[0].tolist() == [[1, 1], [2, 2], [2, 2]]
    # top-right corner: NE leaves D, so SW
    out = physics.resolve_collisions(pos((3, 2), (3, 2)), OPEN)
    assert out[0].tolist() == [[3, 2], [2, 1]]
    # top-left corner of a 2x2 grid: NE (1, 2) and SW (-1, 0) both leave D, so it stays
    out = physics.resolve_collisions(pos((0, 1), (0, 1)), torch.ones(2, 2, dtype=torch.bool))
    assert out[0].tolist() == [[0, 1], [0, 1]]
    # the later agent moves, not the earlier one; distinct agents are left alone
    out = physics.resolve_collisions(pos((0, 0), (2, 1), (0, 0)), OPEN)
    assert out[0].tolist() == [[0, 0], [2, 1], [1, 1]]


@pytest.mark.parametrize("seed", range(4))
def test_resolution_skipping_the_agents_before_the_first_clash_is_the_whole_pass(seed):
    """The eager pass starts at the first agent on an earlier one's cell: the same positions
    as section III-B-1's pass over every agent, written out here per env, for crowded random
    teams with obstacles and failures, and none at all changed where no cell is shared."""
    g = torch.Generator().manual_seed(seed)
    b, n, w, h = 6, 12, 5, 4
    position = torch.stack([torch.randint(0, w, (b, n), generator=g),
                            torch.randint(0, h, (b, n), generator=g)], -1)
    free = torch.rand(h, w, generator=g) < 0.8
    alive = torch.rand(b, n, generator=g) < 0.8
    expected = position.clone()
    for e in range(b):
        for i in range(1, n):
            x, y = position[e, i].tolist()
            if alive[e, i] and any(alive[e, j] and expected[e, j].tolist() == [x, y]
                                   for j in range(i)):
                if x + 1 < w and y + 1 < h and free[y + 1, x + 1]:
                    expected[e, i] = torch.tensor([x + 1, y + 1])
                elif x >= 1 and y >= 1 and free[y - 1, x - 1]:
                    expected[e, i] = torch.tensor([x - 1, y - 1])
    assert not torch.equal(expected, position)
    assert torch.equal(physics.resolve_collisions(position, free, alive), expected)
    apart = torch.stack([torch.arange(n) % w, torch.arange(n) // w], -1).expand(b, n, 2)
    assert physics.resolve_collisions(apart, free) is apart


def test_graph_fiedler_and_clusters_of_a_path():
    # path 0-1-2 with R = 1 cell: L eigenvalues 0, 1, 3
    p = pos((0, 0), (1, 0), (2, 0))
    a = graph.comm_graph(p, 1)
    assert a[0].int().tolist() == [[0, 1, 0], [1, 0, 1], [0, 1, 0]]
    reach = graph.reachability(a)
    assert reach.all()
    connected = reach.flatten(1).all(-1)
    assert graph.fiedler(a, connected).item() == pytest.approx(1.0, abs=1e-5)
    assert graph.n_clusters(reach).item() == 1


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_fiedler_table_is_eigvalsh_of_every_graph(n):
    """The looked-up lambda_2 equals the solved one (float32 eigvalsh) on every graph on up
    to 5 agents and on 4,096 random graphs on 6; the table's own graph code addresses it."""
    table = graph.fiedler_table(n)
    pairs = n * (n - 1) // 2
    assert table.shape == (2 ** pairs,)
    codes = torch.arange(2 ** pairs) if n <= 5 else torch.randint(0, 2 ** pairs, (4096,))
    a = graph.graph_of_code(codes, n)
    assert torch.equal(a, a.transpose(1, 2)) and not a.diagonal(dim1=1, dim2=2).any()
    assert torch.equal(graph.graph_code(a), codes)
    assert a.flatten(1).sum(-1).tolist() == [2 * bin(c).count("1") for c in codes.tolist()]
    connected = graph.reachability(a).flatten(1).all(-1)
    looked_up = graph.fiedler(a, connected, table=table)
    solved = graph.fiedler(a, connected)
    assert torch.allclose(looked_up, solved, atol=2e-5)
    assert torch.equal(looked_up > 0, connected)
    # with failures: solved where an agent has failed, looked up where all work
    alive = torch.rand(len(codes), n, generator=torch.Generator().manual_seed(n)) > 0.2
    a = a & graph.pair_alive(alive)
    connected = (graph.reachability(a) | ~graph.pair_alive(alive)).flatten(1).all(-1)
    mixed = graph.fiedler(a, connected, alive, table)
    some, every = ~alive.all(-1), alive.all(-1)
    assert torch.equal(mixed[some], graph.fiedler(a, connected, alive)[some])
    assert torch.equal(mixed[every], graph.fiedler(a, connected, table=table)[every])
    assert params(n_agents=n, grid_size=(8, 8)).lambda2_table is table
    assert params(n_agents=graph.TABLE_AGENTS + 1, grid_size=(8, 8)).lambda2_table is None


def test_complete_graph_and_disconnected_graph():
    k3 = graph.comm_graph(pos((0, 0), (1, 0), (0, 1)), 2)
    assert graph.fiedler(k3, torch.tensor([True])).item() == pytest.approx(3.0, abs=1e-5)
    apart = graph.comm_graph(pos((0, 0), (1, 0), (3, 2), (3, 1)), 1)
    reach = graph.reachability(apart)
    connected = reach.flatten(1).all(-1)
    assert not connected.item()
    assert graph.fiedler(apart, connected).item() == 0.0
    assert graph.n_clusters(reach).item() == 2


def test_reachability_needs_the_squarings_on_a_long_path():
    p = pos(*[(x, 0) for x in range(6)])
    reach = graph.reachability(graph.comm_graph(p, 1))
    assert reach.all() and graph.n_clusters(reach).item() == 1
    four = pos((0, 0), (2, 0), (4, 0), (6, 0))  # R = 1: four singletons
    assert graph.n_clusters(graph.reachability(graph.comm_graph(four, 1))).item() == 4


def test_sensing_disk_eq2():
    mask = physics.sense(pos((0, 0)), 4, 3, sense_d2=1)[0, 0]
    assert mask.int().tolist() == [[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]]  # row y
    mask = physics.sense(pos((2, 1)), 4, 3, sense_d2=2)[0, 0]
    assert mask.int().tolist() == [[0, 1, 1, 1], [0, 1, 1, 1], [0, 1, 1, 1]]
    assert physics.sense(pos((2, 1)), 4, 3, sense_d2=0)[0, 0].sum() == 1


def test_per_agent_sensing_radii_give_each_agent_its_own_disk():
    """sigma_i of (2): agent 0 senses one cell around it, agent 1 only its own cell."""
    mask = physics.sense(pos((0, 0), (2, 1)), 4, 3, sense_d2=(1, 0))[0]
    assert mask[0].int().tolist() == [[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]]
    assert mask[1].int().tolist() == [[0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0]]
    p = params(n_agents=2, cell_size=1.0, sensing_radius=[1.0, 2.5], beta=[1.0, 0.5])
    assert p.sensing_radius == (1.0, 2.5) and p.sense_d2 == (1, 6) and p.betas == (1.0, 0.5)
    assert hash(p) == hash(params(n_agents=2, cell_size=1.0, sensing_radius=(1.0, 2.5),
                                  beta=(1.0, 0.5)))
    scalar = params(n_agents=2, cell_size=1.0, sensing_radius=2.5, beta=0.5)
    assert scalar.sense_d2 == (6, 6) and scalar.betas == (0.5, 0.5)


@pytest.mark.parametrize(("name", "value", "match"), [
    ("sensing_radius", [1.0], "list of n_agents=2"), ("beta", [1.0, 0.0], "> 0"),
    ("sensing_radius", -1.0, "> 0")])
def test_per_agent_values_are_checked(name, value, match):
    with pytest.raises(ValueError, match=match):
        params(n_agents=2, **{name: value})


def test_awareness_eq1_without_and_with_a_neighbour():
    zeta = torch.full((1, 2, 3, 4), 0.01)
    zeta[0, 1, 2, 3] = 0.5  # only agent 1 knows this cell well
    two = pos((0, 0), (1, 0))  # each senses its own cell
    alone = physics.links(torch.eye(2, dtype=torch.bool).unsqueeze(0))
    gain = physics.sensing_gain(two, alone, 4, 3, (0, 0), (1.0, 1.0))
    new = physics.update_awareness(zeta, gain, alone, alpha=0.1)
    assert new[0, 0, 0, 0].item() == pytest.approx(0.9 * 0.01 + 1)
    assert new[0, 0, 0, 1].item() == pytest.approx(0.009)  # agent 1's cell, unshared
    assert new[0, 0, 2, 3].item() == pytest.approx(0.009)
    assert new[0, 1, 2, 3].item() == pytest.approx(0.45)
    linked = physics.links(torch.ones(1, 2, 2, dtype=torch.bool))
    gain = physics.sensing_gain(two, linked, 4, 3, (0, 0), (1.0, 1.0))
    new = physics.update_awareness(zeta, gain, linked, alpha=0.1)
    for i in range(2):  # both maps: both sensed cells, and the max over the pair
        assert new[0, i, 0, 0].item() == pytest.approx(1.009)
        assert new[0, i, 0, 1].item() == pytest.approx(1.009)
        assert new[0, i, 2, 3].item() == pytest.approx(0.45)
    both = pos((0, 0), (0, 0))
    gain = physics.sensing_gain(both, linked, 4, 3, (0, 0), (2.0, 2.0))
    new = physics.update_awareness(zeta, gain, linked, 0.1)
    assert new[0, 0, 0, 0].item() == pytest.approx(0.009 + 2 * 2.0)  # sum over N_i
    gain = physics.sensing_gain(both, linked, 4, 3, (0, 0), (2.0, 0.5))
    new = physics.update_awareness(zeta, gain, linked, 0.1)
    assert new[0, 1, 0, 0].item() == pytest.approx(0.009 + 2.0 + 0.5)  # each its own beta_j


@pytest.mark.parametrize("n", [3, 8, 32])
def test_the_neighbour_lists_give_the_dense_sums_and_maxima(n, monkeypatch):
    """Over the lists of :func:`physics.links`, the gain of (1) is the sum of the neighbours'
    disks of :func:`physics.sense` (over the disks, as the eager step adds it, and over the
    maps, as the compiled one does) and the consensus the maximum over the neighbourhood,
    for random teams, links, radii, strengths and failures (agents at the edges included)."""
    g = torch.Generator().manual_seed(n)
    b, w, h = 3, 11, 7
    position = torch.stack([torch.randint(-1, w + 1, (b, n), generator=g).clamp(0, w - 1),
                            torch.randint(0, h, (b, n), generator=g)], -1)
    linked = torch.rand(b, n, n, generator=g) < 0.3
    neighbourhood = linked | linked.transpose(1, 2) | torch.eye(n, dtype=torch.bool)
    sense_d2 = tuple(torch.randint(0, 10, (n,), generator=g).tolist())
    betas = tuple((0.5 + torch.rand(n, generator=g)).tolist())
    alive = torch.rand(b, n, generator=g) < 0.8
    lists = physics.links(neighbourhood)
    assert lists.index.shape[-1] == int((neighbourhood.sum(-1) - 1).max())
    disks = physics.sense(position, w, h, sense_d2, alive).float() * torch.tensor(
        betas).view(n, 1, 1)
    dense = (neighbourhood.float().view(b, n, n, 1, 1) * disks.unsqueeze(1)).sum(2)
    gain = physics.sensing_gain(position, lists, w, h, sense_d2, betas, alive)  # eager
    torch.testing.assert_close(gain, dense)
    sensed = physics.sense(position, w, h, sense_d2, alive)
    assert torch.equal(physics.gain_over_maps(sensed, lists, betas), gain)  # compiled
    values = torch.rand(b, n, h, w, generator=g)
    expected = torch.where(neighbourhood.view(b, n, n, 1, 1), values.unsqueeze(1),
                           -1.0).amax(2)
    assert torch.equal(physics.neighbourhood_max(values, lists), expected)
    # the lists as a compiled step has them, N - 1 columns padded, give the same over links
    pad = n - 1 - lists.index.shape[-1]
    me = torch.arange(n).view(1, n, 1).expand(b, n, pad)
    padded = physics.Links(torch.cat((lists.index, me), -1),
                           torch.cat((lists.valid, torch.zeros(b, n, pad, dtype=torch.bool)), -1))
    assert torch.equal(physics.max_over_links(values, padded), expected)
    assert torch.equal(physics.gain_over_disks(position, padded, w, h, sense_d2, betas, alive),
                       gain)
    monkeypatch.setattr(physics, "SMALL_MAPS", 0)  # the agents sorted by degree, as for swarms
    assert torch.equal(physics.max_over_links(values, lists), expected)
    assert torch.equal(physics.max_over_links(values, padded), expected)


@pytest.mark.parametrize("sorted_by_degree", [True, False])
def test_the_largest_cell_block_and_agents_without_links_keep_the_maximum_exact(
        sorted_by_degree, monkeypatch):
    """:func:`physics.max_over_links` on large maps sorts the agents by degree and works a
    block of cells at a time: maps of more cells than a block (and a last, shorter block),
    and a batch in which nobody has a link; the same on small maps, unsorted."""
    monkeypatch.setattr(physics, "SMALL_MAPS", 0 if sorted_by_degree else 2**30)
    g = torch.Generator().manual_seed(0)
    b, n, cells = 2, 5, 2 * physics.CELL_BLOCK + 7
    values = torch.rand(b, n, 1, cells, generator=g)
    i = torch.arange(n)
    chain = (i.view(-1, 1) - i).abs() <= 1  # a path: 0 - 1 - ... - n-1
    neighbourhood = torch.stack((chain, torch.eye(n, dtype=torch.bool)))
    expected = torch.where(neighbourhood.view(b, n, n, 1, 1), values.unsqueeze(1), -1.0).amax(2)
    assert torch.equal(physics.max_over_links(values, physics.links(neighbourhood)), expected)
    alone = physics.links(torch.eye(n, dtype=torch.bool).expand(b, n, n))
    assert alone.index.shape[-1] == 0
    assert torch.equal(physics.max_over_links(values, alone), values)


@pytest.mark.parametrize("seed", range(5))
def test_exploration_counted_over_the_disks_is_the_count_of_the_flags_eq8b(seed):
    """The eager step counts e_il of (8b) over each disk's cells; the compiled one sums the
    flags of :func:`physics.exploration_flags` over the maps: the same counts, for random
    records, radii, obstacles and failures (disks at the edges included)."""
    g = torch.Generator().manual_seed(seed)
    b, n, w, h = 3, 4, 9, 6
    position = torch.stack([torch.randint(0, w, (b, n), generator=g),
                            torch.randint(0, h, (b, n), generator=g)], -1)
    record = torch.randint(-1, 12, (b, n, h, w), generator=g).float()
    sense_d2 = tuple(torch.randint(0, 10, (n,), generator=g).tolist())
    free = torch.rand(h, w, generator=g) < 0.8
    alive = torch.rand(b, n, generator=g) < 0.8
    step, h_T = torch.randint(5, 15, (b,), generator=g), 4
    flags = physics.exploration_flags(physics.sense(position, w, h, sense_d2, alive) & free,
                                      record, step, h_T)
    counts = physics.explored_cells(position, record, step, h_T, free, sense_d2, alive)
    assert counts.dtype == torch.float32 and counts.sum() > 0
    assert torch.equal(counts, flags.flatten(2).sum(-1, dtype=torch.float32))


def test_a_decay_per_cell_eq1():
    """alpha_l: a cell that must be seen often loses its awareness faster."""
    zeta = torch.full((1, 1, 3, 4), 0.5)
    alpha = [[0.1, 0.5, 0.1, 0.1], [0.1, 0.1, 0.1, 0.1], [0.1, 0.1, 0.1, 0.9]]
    me = physics.links(torch.ones(1, 1, 1, dtype=torch.bool))
    new = physics.update_awareness(zeta, torch.zeros_like(zeta), me, alpha)
    assert new[0, 0, 0, 1].item() == pytest.approx(0.25)
    assert new[0, 0, 2, 3].item() == pytest.approx(0.05)
    assert new[0, 0, 1, 1].item() == pytest.approx(0.45)
    p = params(alpha=alpha)
    assert p.alpha == tuple(tuple(row) for row in alpha) and hash(p)


def test_a_decay_map_is_read_from_npy_and_checked(tmp_path):
    path = tmp_path / "importance.npy"
    np.save(path, np.full((3, 4), 0.2))
    assert params(alpha=str(path)).alpha == ((0.2,) * 4,) * 3
    with pytest.raises(ValueError, match=r"alpha=.*shape \[H, W\] = \[3, 4\]"):
        params(alpha=[[0.1] * 3] * 3)
    with pytest.raises(ValueError, match=r"alpha=.*open interval \(0, 1\) in every cell"):
        params(alpha=[[0.1] * 4, [0.1] * 4, [0.1, 0.1, 0.1, 1.0]])
    with pytest.raises(ValueError, match=r"alpha=.*\.npy"):
        params(alpha=str(tmp_path / "missing.npy"))


def test_awareness_is_floored_above_zero():
    zeta = torch.full((1, 1, 2, 2), 1e-37)
    none = torch.zeros(1, 1, 2, 2)
    me = physics.links(torch.ones(1, 1, 1, dtype=torch.bool))
    new = physics.update_awareness(zeta, none, me, alpha=0.999)
    assert (new > 0).all() and new.min().item() == torch.finfo(torch.float32).tiny


def test_a_thousand_steps_of_decay_stay_normal_and_sensing_still_adds_beta():
    """At the floor the decay neither underflows into subnormal numbers (slow on x86) nor
    leaves the floor; a sensed cell then gets beta on top of the (tiny) decayed value."""
    tiny = torch.finfo(torch.float32).tiny
    zeta, none = torch.full((1, 1, 2, 2), 0.01), torch.zeros(1, 1, 2, 2)
    me = physics.links(torch.ones(1, 1, 1, dtype=torch.bool))
    for _ in range(1000):
        zeta = physics.update_awareness(zeta, none, me, alpha=0.1)
        assert zeta.min().item() >= tiny
    assert torch.all(zeta == tiny)  # 0.01 * 0.9^1000 is far below the floor
    count = torch.tensor([[[[1.0, 0.0], [2.0, 0.0]]]])
    sensed = physics.update_awareness(zeta, count, me, alpha=0.1)
    assert sensed.flatten().tolist() == [1.0, tiny, 2.0, tiny]


def test_last_visit_eq4_and_exploration_flags():
    never = torch.full((1, 2, 3, 4), float(NEVER))
    never[0, 1, 2, 3] = 7  # agent 1 saw the far corner at k = 7
    two = pos((0, 0), (3, 0))
    step = torch.tensor([9])
    linked = physics.links(torch.ones(1, 2, 2, dtype=torch.bool))
    gain = physics.sensing_gain(two, linked, 4, 3, (0, 0), (1.0, 1.0))
    new = physics.update_last_visit(never, gain, linked, step)
    assert new[0, 0, 0, 0] == 9 and new[0, 0, 0, 3] == 9  # a neighbour's visit counts
    assert new[0, 0, 2, 3] == 7  # record shared over the link
    assert new[0, 0, 1, 1] == NEVER
    alone = physics.links(torch.eye(2, dtype=torch.bool).unsqueeze(0))
    gain = physics.sensing_gain(two, alone, 4, 3, (0, 0), (1.0, 1.0))
    new = physics.update_last_visit(never, gain, alone, step)
    assert new[0, 0, 0, 3] == NEVER and new[0, 0, 2, 3] == NEVER
    # e: own sensing of a cell whose record is <= k - h_T
    last = torch.full((1, 1, 3, 4), float(NEVER))
    last[0, 0, 0, 0] = 5
    mask = physics.sense(pos((0, 0)), 4, 3, sense_d2=1)
    e = physics.exploration_flags(mask, last, torch.tensor([8]), h_T=3)
    assert e[0, 0].int().tolist() == [[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]]  # 5 <= 8-3
    e = physics.exploration_flags(mask, last, torch.tensor([7]), h_T=3)
    assert e[0, 0].int().tolist() == [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]]  # 5 > 4


def test_normalise_eq7_including_large_zeta():
    zeta = torch.tensor([0.01, 1.0, 2.0, 40.0, 1e6])
    z = physics.normalise(zeta)
    expected = [0.01 / (1 + 0.01**10) ** 0.1, 2 ** -0.1, 2 / (1 + 2**10) ** 0.1,
                40 / (1 + 40.0**10) ** 0.1, 1.0]
    assert z.tolist() == pytest.approx(expected, rel=1e-6)
    assert torch.isfinite(z).all() and (z <= 1).all()
    assert (physics.normalise(torch.tensor([1e-30]))).item() == pytest.approx(1e-30)


def test_normalise_in_blocks_is_the_formula_over_the_whole_map():
    """Eager maps of more than a block are normalised a block at a time (the last shorter),
    bit for bit as in one pass, the maps' shape kept; a non-contiguous input too."""
    g = torch.Generator().manual_seed(0)
    zeta = torch.rand(3, 5, 97, physics.NORMALISE_BLOCK // 97 // 4, generator=g) * 4
    assert physics.NORMALISE_BLOCK < zeta.numel()
    assert zeta.numel() % physics.NORMALISE_BLOCK
    z = physics.normalise(zeta)
    assert z.shape == zeta.shape and torch.equal(z, physics._normalised(zeta))
    swapped = zeta.transpose(1, 2)
    assert torch.equal(physics.normalise(swapped), physics._normalised(swapped))


def run_one_step(start, action, **kw):
    p = params(n_agents=start.shape[1], **kw)
    state = physics.initial_state(start, p)
    return p, state, *step_module.step(state, action, p)


def test_reward_terms_of_one_step_eq8():
    # 4 x 3, sigma = 1 cell, R = 2 cells. Agent 0 (0,0) holds; agent 1 (3,2) tries north.
    p, s0, s1, out = run_one_step(pos((0, 0), (3, 2)), torch.tensor([[HOLD, NORTH]]))
    z0 = physics.normalise(torch.tensor(0.01)).item()
    z_sensed = physics.normalise(torch.tensor(0.9 * 0.01 + 1)).item()
    z_decay = physics.normalise(torch.tensor(0.009)).item()
    # 3 cells sensed by each agent, the other 9 decay; not neighbours (d2 = 13 > 4)
    gain = 2 * (3 * z_sensed + 9 * z_decay - 12 * z0)
    assert out["awareness_gain"][0].tolist() == pytest.approx([gain, gain], rel=1e-5)
    assert out["exploration"][0].tolist() == [30.0, 30.0]  # 3 never-seen cells x h_E
    assert out["connectivity"][0].tolist() == [-20.0, -20.0]
    assert out["boundary"][0].tolist() == [0.0, -1.0]
    assert out["collision"][0].tolist() == [0.0, 0.0]
    assert out["reward"][0].tolist() == pytest.approx([gain + 10, gain + 9], rel=1e-5)
    assert not out["connected"].item() and out["n_clusters"].item() == 2
    assert s1.step.item() == 1


def test_connected_collision_step_eq8c_8e():
    # agents side by side: collided (distance mu), connected (R = 2 cells) -> +h_C, -h_S
    p, s0, s1, out = run_one_step(pos((0, 0), (1, 0)), torch.tensor([[HOLD, HOLD]]))
    assert out["connectivity"][0].tolist() == [0.5, 0.5]
    assert out["collision"][0].tolist() == [-20.0, -20.0]
    assert out["connected"].item() and out["lambda2"].item() == pytest.approx(2.0)
    # shared maps: cell (0,0) sensed by agent 0, (1,0) by both -> 0.009 + 2
    assert s1.awareness[0, 0, 0, 1].item() == pytest.approx(2.009)
    assert torch.equal(s1.awareness[0, 0], s1.awareness[0, 1])


def test_exploration_needs_staleness_h_T():
    p = params(n_agents=1, h_T=2)
    state = physics.initial_state(pos((0, 0)), p)
    rewards = []
    for _ in range(4):
        state, out = step_module.step(state, torch.tensor([[HOLD]]), p)
        rewards.append(out["exploration"].item())
    # k=1: 3 new cells; k=2: seen at 1 > 2-2; k=3: 2 <= 3-2? no (record is 2); never again
    assert rewards == [30.0, 0.0, 0.0, 0.0]
    # k=5: from (1, 0) it senses (2, 0) and (1, 1) for the first time
    state, out = step_module.step(state, torch.tensor([[EAST]]), p)
    assert out["exploration"].item() == 20.0


def test_truncation_at_max_steps():
    p = params(n_agents=1, max_steps=3)
    state = physics.initial_state(pos((1, 1)), p)
    flags = []
    for _ in range(3):
        state, out = step_module.step(state, torch.tensor([[HOLD]]), p)
        flags.append(out["truncated"].item())
    assert flags == [False, False, True]


def test_observation_is_own_position_then_own_z():
    p, s0, s1, out = run_one_step(pos((3, 0), (0, 2)), torch.tensor([[HOLD, HOLD]]))
    obs = out["observation"]
    assert obs.shape == (1, 2, 2 + 12)
    assert obs[0, 0, :2].tolist() == [1.0, 0.0] and obs[0, 1, :2].tolist() == [0.0, 1.0]
    assert torch.equal(obs[0, :, 2:], physics.normalise(s1.awareness).flatten(2)[0])
    assert torch.equal(out["z"], physics.normalise(s1.awareness))  # the same Z, unsliced
    torch.testing.assert_close(out["mean_z"], out["z"].flatten(2).mean(-1))
    assert torch.equal(out["z_sum"], out["z"].flatten(2).sum(-1))


def test_reset_outputs_match_a_step_that_changes_nothing_of_the_graph():
    p = params(n_agents=2)
    state = physics.initial_state(pos((0, 0), (1, 0)), p)
    out = observations.reset_outputs(state, p)
    assert out["connected"].item() and out["n_clusters"].item() == 1
    assert out["lambda2"].item() == pytest.approx(2.0) and out["collided"].all()
    assert not out["truncated"].any() and out["z"].shape == (1, 2, 3, 4)
    assert all(out[k].eq(0).all() for k in rewards.REWARD_TERMS)


def test_record_age_counts_steps_since_the_record_and_the_episode_if_never():
    p = params(n_agents=1)
    state = physics.initial_state(pos((0, 0)), p)
    for action in (HOLD, EAST, EAST):
        state, _ = step_module.step(state, torch.tensor([[action]]), p)
    age = physics.record_age(state)[0, 0]  # [y, x] at k = 3, after (0,0), (1,0), (2,0)
    assert age[0, 0].item() == 1  # sensed last at k = 2, from (1, 0)
    assert age[1, 0].item() == 2  # (0, 1): sensed only at k = 1
    assert age[0, 3].item() == 0 and age[2, 3].item() == 3  # sensed now; never seen: k


def test_initial_positions_connected_and_distinct():
    p = params(n_agents=6, grid_size=(10, 10), comm_range=1.5)
    g = torch.Generator().manual_seed(3)
    start = physics.initial_positions(64, p, g, "cpu")
    g_start = graph.graph(start, p.comm_d2)
    assert g_start.reach.all() and g_start.connected.all()
    assert (grid.pairwise_sq_dist(start) + torch.eye(6, dtype=torch.long) > 0).all()
    uni = physics.initial_positions(64, dataclasses.replace(p, init="uniform"), g, "cpu")
    assert (grid.pairwise_sq_dist(uni) + torch.eye(6, dtype=torch.long) > 0).all()
    assert not graph.graph(uni, p.comm_d2).connected.all()
    assert math.prod(uni.shape) == 64 * 6 * 2


WALL = [[False, False, True, False], [False, False, True, False], [False, False, False, False]]


def test_a_move_into_an_obstacle_is_refused_and_flagged_like_leaving_d():
    free = ~torch.tensor(WALL)  # column x = 2 blocked in rows y = 0, 1
    start = pos((1, 0), (1, 2), (3, 1))
    action = torch.tensor([[2, 2, 3]])  # east, east, west
    new, flagged = physics.move(start, action, free)
    assert new.tolist() == [[[1, 0], [2, 2], [3, 1]]]  # (2, 2) is free; (2, 0), (2, 1) not
    assert flagged.tolist() == [[True, False, True]]


def test_collision_resolution_does_not_step_onto_an_obstacle():
    free = ~torch.tensor(WALL)
    out = physics.resolve_collisions(pos((1, 0), (1, 0)), free)  # north-east (2, 1) is blocked
    assert out[0, 1].tolist() == [1, 0]  # and south-west leaves D: it stays
    out = physics.resolve_collisions(pos((2, 2), (2, 2)), free)  # NE (3, 3) outside, SW (1, 1)
    assert out[0, 1].tolist() == [1, 1]


def test_obstacle_maps_load_check_and_keep_agents_off_them(tmp_path):
    p = params(n_agents=3, obstacles=WALL, comm_range=5.0)
    assert p.n_free == 10 and p.obstacles[0][2] and hash(p)
    position = physics.initial_positions(500, p, torch.Generator().manual_seed(0), "cpu")
    assert not torch.tensor(WALL)[position[..., 1], position[..., 0]].any()
    np.save(tmp_path / "wall.npy", np.array(WALL))
    assert params(obstacles=str(tmp_path / "wall.npy")).obstacles == p.obstacles
    assert CoverageParams(obstacles="rooms").n_free == 30 * 30 - 47  # a shipped map
    assert CoverageParams(obstacles="pillars").n_free == 30 * 30 - 25 * 4
    with pytest.raises(ValueError, match=r"obstacles=.*shape \[H, W\] = \[3, 4\]"):
        params(obstacles=[[False] * 4] * 2)
    with pytest.raises(ValueError, match=r"obstacles=.*at least n_agents=2 cells free"):
        params(obstacles=[[True] * 4, [True] * 4, [True] * 3 + [False]])
    with pytest.raises(ValueError,
                       match=r"obstacles=.*shipped maps \['pillars', 'rooms', 'warehouse'\]"):
        params(obstacles="nowhere")


def test_obstacle_cells_count_in_no_coverage_metric():
    p = params(n_agents=1, obstacles=WALL)
    state = physics.initial_state(pos((0, 0)), p)
    out = observations.outputs(state, graph.graph(state.position, p.comm_d2), p)
    z = out["z"][0, 0]
    free = ~torch.tensor(WALL)
    torch.testing.assert_close(out["mean_z"][0, 0], z[free].mean())
    assert out["z_sum"][0, 0].item() == pytest.approx(z[free].sum().item())


def test_an_obstacle_map_reads_from_a_png(tmp_path):
    import imageio.v3 as iio

    image = np.full((3, 4), 255, dtype=np.uint8)  # row 0 of the image is the top: y = 2
    image[0, 1] = 0
    image[2, 3] = 10
    iio.imwrite(tmp_path / "map.png", image)
    blocked = CoverageParams(n_agents=2, grid_size=(4, 3), comm_range=2.0,
                                 obstacles=str(tmp_path / "map.png")).obstacles
    assert [(x, y) for y in range(3) for x in range(4) if blocked[y][x]] == [(3, 0), (1, 2)]
