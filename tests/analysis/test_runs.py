"""Reading result files and logged scalars."""

import pytest

from covrl.analysis import runs


def test_paper_table_data_file_is_packaged_and_complete():
    paper = runs.load_paper_table()
    assert len(paper) == 12
    assert paper[(2, 7.0, 15.0)] == {"min_awareness": "0.0000", "max_awareness": "1.0000",
                                     "mean_awareness": "0.8852", "connectivity_score": "97.200"}
    assert paper[(4, 5.0, 5.0)]["connectivity_score"] == "16.467"


def test_runs_are_read_once_each_named_and_grouped_in_the_stable_order(sweep):
    found = runs.find_runs([sweep, sweep / "baselines"])
    assert len(found) == 4
    groups = runs.group_runs(found)
    assert list(groups) == [(4, 5.0, 15.0)]
    assert [m.label for m in groups[(4, 5.0, 15.0)]] == ["paper IPPO", "paper MAPPO", "greedy"]
    with pytest.raises(SystemExit, match="is not a folder"):
        runs.find_runs([sweep / "nowhere"])


def test_curves_from_tensorboard_csv_logs_and_a_committed_scalars_csv(tmp_path, make_run):
    from torch.utils.tensorboard import SummaryWriter

    tb_run = make_run(tmp_path, "tb", "ippo", seed=0)
    with SummaryWriter(str(tb_run / "tb" / "train")) as writer:
        for frames, value in ((12, -3.0), (24, 5.0)):
            writer.add_scalar("episode_reward/mean", value, frames)
            writer.add_scalar("reward_terms/boundary", value / 2, frames)
    csv_run = make_run(tmp_path, "csv", "ippo", seed=1)
    scalars = csv_run / "logs" / "train" / "scalars" / "episode_reward"
    scalars.mkdir(parents=True)
    (scalars / "mean.csv").write_text("12,-1.0\n24,7.0\n")
    compact = make_run(tmp_path, "compact", "ippo", seed=2)
    (compact / "scalars.csv").write_text("frames,episode_reward/mean,reward_terms/awareness\n"
                                         "12,-2.0,1.0\n24,6.0,\n")
    expected = {"tb": [-3.0, 5.0], "csv": [-1.0, 7.0], "compact": [-2.0, 6.0]}
    for run in runs.find_runs([tmp_path]):
        steps, values = runs.read_curve(run)
        assert steps.tolist() == [12, 24] and values.tolist() == expected[run.path.name]
    by_name = {r.path.name: r for r in runs.find_runs([tmp_path])}
    terms = runs.read_scalars(by_name["compact"], "reward_terms/")
    assert list(terms) == ["reward_terms/awareness"]  # the empty cell is not a point
    assert terms["reward_terms/awareness"][1].tolist() == [1.0]
    assert list(runs.read_scalars(by_name["tb"], "reward_terms/")) == ["reward_terms/boundary"]
    assert runs.read_curve(by_name["csv"], "awareness/mean_Z")[0].size == 0
