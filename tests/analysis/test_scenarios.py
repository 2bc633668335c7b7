"""transfer.md and robustness.md on hand-made result files."""

import json
from pathlib import Path

from covrl.analysis.runs import find_failures, find_runs, find_transfers, group_runs
from covrl.analysis.scenarios import robustness_markdown, transfer_markdown


def make_transfer(root: Path, name: str, m: int, seed: int, mean_awareness, xi, config, n=4):
    """An evaluation.json of a policy trained on ``n`` agents, evaluated on ``m``."""
    folder = root / name
    folder.mkdir(parents=True)
    env = {**config["env"], "n_agents": m, "sensing_radius": 5.0, "comm_range": 15.0}
    result = {"per_episode": {"mean_awareness": mean_awareness, "connectivity_score": xi},
              "env_overrides": {"n_agents": m}, "trained_env": {**env, "n_agents": n},
              "config": {**config, "env": env, "train": {**config["train"], "seed": seed}}}
    (folder / "evaluation.json").write_text(json.dumps(result))


def test_the_transfer_table_puts_a_policy_at_each_m_beside_the_baselines(tmp_path, make_run,
                                                                        recipe_config,
                                                                        row_cells):
    root = tmp_path / "gen"
    config = recipe_config("shield_shared_v1", "ippo")
    for seed in (0, 1):
        make_transfer(root, f"s{seed}/on_M2", 2, seed, [0.4, 0.6], [100.0, 100.0], config)
        make_transfer(root, f"s{seed}/on_M6", 6, seed, [0.7, 0.9], [100.0, 90.0], config)
    make_run(root, "greedy_M2", "greedy", (2, 5.0, 15.0), mean_awareness=[0.3, 0.3, 0.3],
             connectivity_score=[50.0, 50.0, 50.0])
    text = transfer_markdown(find_transfers([root]), group_runs(find_runs([root])))
    assert "| policy | σ (m) | R (m) | M = 2 | M = 6 |" in text
    name = "shield_shared_v1 IPPO, trained on N = 4 (2 seeds)"
    assert row_cells(text, f"| {name}") == [name, "5", "15", "0.500 / 100.0", "0.800 / 95.0"]
    assert row_cells(text, "| greedy (baseline)") == ["greedy (baseline)", "5", "15",
                                                      "0.300 / 50.0", "—"]


def test_the_robustness_table_puts_each_method_under_0_1_2_failures(tmp_path, make_run,
                                                                    edit_result, row_cells):
    root = tmp_path / "fail"
    for k, z in ((0, [0.8, 0.8, 0.8]), (1, [0.7, 0.7, 0.7]), (2, [0.6, 0.6, 0.6])):
        run = make_run(root, f"greedy_fail{k}", "greedy", (6, 7.0, 5.0), mean_awareness=z,
                       connectivity_score=[100.0] * 3,
                       **({} if k == 0 else {"awareness_before_failure": [0.8] * 3,
                                             "awareness_after_failure": [z[0] - 0.1] * 3}))
        edit_result(run, lambda r, k=k: r["config"].update(
            eval={"failures": k, "failure_step": 250}))
    groups = group_runs(find_runs([root]))
    text = robustness_markdown(find_failures([root]), groups)
    assert "at step 250" in text and "## N = 6, σ = 7 m, R = 5 m" in text
    assert row_cells(text, "| greedy (baseline)") == [
        "greedy (baseline)", "0.800 / 100.0", "0.700 / 100.0 (0.800 → 0.600)",
        "0.600 / 100.0 (0.800 → 0.500)"]
    assert [len(rs) for ms in groups.values() for rs in ms.values()] == [1]  # k = 0 only
