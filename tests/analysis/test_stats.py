"""t quantiles, intervals, and the best baseline, by hand."""

import math

import pytest

from covrl.analysis import stats
from covrl.analysis.runs import find_runs, group_runs

T_975_DF5 = 2.5706  # Student's t, 0.975 quantile, 5 degrees of freedom (printed tables)


def test_t_quantile_matches_printed_tables_and_is_continuous_past_the_table():
    assert stats.t_quantile_975(5) == pytest.approx(T_975_DF5, abs=1e-4)
    assert stats.t_quantile_975(1) == pytest.approx(12.7062, abs=1e-4)
    assert stats.t_quantile_975(30) == pytest.approx(2.0423, abs=1e-4)
    assert stats.t_quantile_975(40) == pytest.approx(2.0211, abs=1e-4)
    assert stats.t_quantile_975(120) == pytest.approx(1.9799, abs=1e-4)
    assert stats.t_quantile_975(30) > stats.t_quantile_975(31) > stats.t_quantile_975(32)
    with pytest.raises(ValueError, match="df=0"):
        stats.t_quantile_975(0)


def test_mean_ci_by_hand():
    values = [0.60, 0.62, 0.64, 0.66, 0.68, 0.70]
    s = math.sqrt(sum((v - 0.65) ** 2 for v in values) / 5)
    mean, half = stats.mean_ci(values)
    assert mean == pytest.approx(0.65)
    assert half == pytest.approx(T_975_DF5 * s / math.sqrt(6), rel=1e-4)
    assert math.isnan(stats.mean_ci([0.3])[1])


def test_seed_values_are_seed_means_with_two_seeds_else_episodes(sweep):
    methods = group_runs(find_runs([sweep]))[(4, 5.0, 15.0)]
    ippo, mappo, greedy = methods  # the stable order: paper IPPO, paper MAPPO, greedy
    assert stats.seed_values(methods[ippo], "mean_awareness") == (
        pytest.approx([0.62, 0.68]), True)
    assert stats.seed_values(methods[mappo], "mean_awareness") == ([0.50, 0.55, 0.60], False)
    assert stats.episode_sd(methods[ippo], "mean_awareness") == pytest.approx(0.02)


def test_the_best_baseline_is_never_a_trained_team(tmp_path, make_run):
    make_run(tmp_path, "tree", "mappo", recipe="tree_residual_mappo_v1",
             mean_awareness=[0.9, 0.9, 0.9])
    make_run(tmp_path, "random", "random", mean_awareness=[0.1, 0.1, 0.1])
    make_run(tmp_path, "greedy", "greedy", mean_awareness=[0.5, 0.5, 0.5])
    methods = group_runs(find_runs([tmp_path]))[(4, 5.0, 15.0)]
    assert stats.best_baseline(methods).baseline == "greedy"
    assert stats.best_baseline(methods, exclude=("greedy",)).baseline == "random"
    assert stats.best_baseline({m: rs for m, rs in methods.items() if m.trained}) is None


def test_the_bootstrap_intervals_are_the_same_every_time():
    pytest.importorskip("rliable")
    import numpy as np

    x = {"a": np.random.RandomState(1).rand(3, 4), "b": np.random.RandomState(2).rand(3, 4)}
    first, second = (stats.bootstrap_estimates(x, x, [("a", "b")], reps=50) for _ in range(2))
    for one, two in zip(first, second, strict=True):
        for key in one[0]:
            np.testing.assert_array_equal(one[1][key], two[1][key])
