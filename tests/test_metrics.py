"""Eq. (9) and the Table I statistics on hand-made sequences."""

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from covrl.metrics import cluster_fractions, connectivity_score, table1_awareness


def test_xi_always_connected_and_never_linked():
    assert connectivity_score(torch.ones(50, dtype=torch.long), 4).item() == 100.0
    assert connectivity_score(torch.full((50,), 4), 4).item() == 0.0


def test_xi_hand_computed_mixture():
    # N = 4: half the time one cluster, a quarter two, a quarter four.
    # xi = (3 * 50 + 2 * 25 + 0 * 25) / 3 = 66.67
    seq = torch.tensor([1, 1, 2, 4, 1, 1, 2, 4])
    assert connectivity_score(seq, 4).item() == pytest.approx(200 / 3)
    # N = 2: 30% connected -> xi = 30
    assert connectivity_score(torch.tensor([1] * 3 + [2] * 7), 2).item() == pytest.approx(30)


def test_xi_keeps_leading_dims_and_one_agent_is_always_100():
    seq = torch.tensor([[1, 1, 1, 1], [3, 3, 3, 3]])
    assert connectivity_score(seq, 3).tolist() == [100.0, 0.0]
    assert connectivity_score(torch.ones(2, 5, dtype=torch.long), 1).tolist() == [100.0, 100.0]
    assert cluster_fractions(torch.tensor([1, 2, 2, 2]), 3).tolist() == [0.25, 0.75, 0.0]


def test_xi_rejects_impossible_cluster_counts():
    with pytest.raises(ValueError, match="n_clusters"):
        connectivity_score(torch.tensor([0, 1]), 3)
    with pytest.raises(ValueError, match="n_clusters"):
        connectivity_score(torch.tensor([4]), 3)


def test_xi_over_the_working_agents_hand_computed():
    # working agents 3, 3, 2, 2 and clusters 1, 2, 1, 2: per step (3-1)/2, (3-2)/2, 1, 0
    alive, clusters = torch.tensor([3, 3, 2, 2]), torch.tensor([1, 2, 1, 2])
    assert connectivity_score(clusters, 3, alive).item() == pytest.approx(62.5)
    # one agent left, or none: connected by definition
    assert connectivity_score(torch.tensor([1, 0]), 3, torch.tensor([1, 0])).item() == 100.0
    # all working: eq. (9) as it stands
    seq = torch.tensor([1, 1, 2, 4, 1, 1, 2, 4])
    assert connectivity_score(seq, 4, torch.full((8,), 4)).item() == pytest.approx(200 / 3)
    with pytest.raises(ValueError, match="n_alive"):
        connectivity_score(torch.tensor([3, 1]), 3, torch.tensor([2, 3]))


@given(st.integers(2, 8), st.lists(st.integers(0, 1000), min_size=1, max_size=60))
def test_xi_over_all_working_agents_is_eq_9(n, raw):
    seq = torch.tensor([1 + r % n for r in raw])
    assert connectivity_score(seq, n, torch.full_like(seq, n)).item() == pytest.approx(
        connectivity_score(seq, n).item())


@given(st.integers(2, 8), st.lists(st.integers(0, 1000), min_size=1, max_size=60))
def test_xi_bounds_and_monotone_in_fewer_clusters(n, raw):
    seq = torch.tensor([1 + r % n for r in raw])
    xi = connectivity_score(seq, n).item()
    assert 0.0 <= xi <= 100.0 + 1e-4
    merged = (seq - 1).clamp_min(1)  # every step one cluster fewer (or still one)
    assert connectivity_score(merged, n).item() >= xi - 1e-4


def test_table1_uses_the_agent_with_the_highest_mean_awareness():
    # 1 episode, 3 steps, 2 agents: agent 1 has the higher mean (0.5 vs 0.2)
    z_mean = torch.tensor([[[0.1, 0.4], [0.2, 0.5], [0.3, 0.6]]])
    z_final = torch.tensor([[[0.0, 1.0, 0.5], [0.2, 0.9, 0.7]]])
    out = table1_awareness(z_mean, z_final)
    assert out["best_agent"].tolist() == [1]
    assert out["mean_awareness"].item() == pytest.approx(0.5)
    assert out["min_awareness"].item() == pytest.approx(0.2)
    assert out["max_awareness"].item() == pytest.approx(0.9)
    only_0 = table1_awareness(z_mean, z_final, torch.tensor([[True, False]]))  # 1 failed
    assert only_0["best_agent"].tolist() == [0]
    assert only_0["mean_awareness"].item() == pytest.approx(0.2)
