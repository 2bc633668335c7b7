"""covrl-report on hand-made result files: known per-episode numbers -> known table cells."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from covrl import report

T_975_DF5 = 2.5706  # Student's t, 0.975 quantile, 5 degrees of freedom (printed tables)
KEYS = ("min_awareness", "max_awareness", "mean_awareness", "connectivity_score",
        "connected_fraction", "cells_above_0.9", "revisit_interval", "collisions")


def make_run(root: Path, name: str, method: str, config=(4, 5.0, 15.0), seed=0, *,
             training=True, max_steps=6, **per_episode):
    """A run folder with a results.json whose per-episode values are ``per_episode`` (3
    episodes; keys not given get a constant)."""
    n, sigma, comm = config
    episodes = {k: [0.5, 0.5, 0.5] for k in KEYS}
    episodes.update(per_episode)
    result = {k: float(np.mean(v)) for k, v in episodes.items()}
    result["per_episode"] = {**episodes, "best_agent": [0, 0, 0]}
    result["awareness_over_time"] = [[0.1 * (t + 1) * (1 + e) / 3 for t in range(max_steps)]
                                     for e in range(3)]
    result["method"] = method
    result["config"] = {"env": {"n_agents": n, "sensing_radius": sigma, "comm_range": comm,
                                "grid_size": [5, 4], "cell_size": 2.0, "max_steps": max_steps}}
    if training:
        result["config"]["algo"] = {"name": method}
        result["config"]["train"] = {"seed": seed}
        result.update(frames=24, iterations=2, wall_seconds=1.0, git_revision="abc1234567")
    run = root / name
    run.mkdir(parents=True)
    (run / "results.json").write_text(json.dumps(result))
    return run


def add_maps(run: Path, n_agents=4):
    z = np.linspace(0, 1, 3 * n_agents * 4 * 5, dtype=np.float32).reshape(3, n_agents, 4, 5)
    np.savez(run / "eval_maps.npz", z_first=z * 0.5, z_final=z, best_agent=np.array([1, 0, 0]))


def row_cells(table: str, prefix: str) -> list[str]:
    """The cells of the table row that starts with ``prefix``, e.g. ``'| 4 | 5 | 15 | covrl
    IPPO |'``; the first such row (Table I comes before the second table)."""
    line = next(line for line in table.splitlines() if line.startswith(prefix))
    return [cell.strip() for cell in line.strip("|").split("|")]


@pytest.fixture
def sweep(tmp_path):
    """Config (4, 5, 15): IPPO with 2 seeds x 3 episodes, MAPPO 1 seed, a greedy baseline."""
    root = tmp_path / "sweep"
    make_run(root, "ippo_s0", "ippo", seed=0, mean_awareness=[0.60, 0.62, 0.64],
             connectivity_score=[80.0, 85.0, 90.0], revisit_interval=[4.0, 5.0, 6.0],
             collisions=[1.0, 2.0, 3.0])
    make_run(root, "ippo_s1", "ippo", seed=1, mean_awareness=[0.66, 0.68, 0.70],
             connectivity_score=[80.0, 85.0, 90.0], revisit_interval=[4.0, 5.0, 6.0],
             collisions=[1.0, 2.0, 3.0])
    make_run(root, "mappo_s0", "mappo", mean_awareness=[0.50, 0.55, 0.60],
             connectivity_score=[95.0, 95.0, 95.0], revisit_interval=[2.0, 2.0, 2.0],
             collisions=[5.0, 5.0, 5.0])
    make_run(root / "baselines", "greedy", "greedy", training=False,
             mean_awareness=[0.30, 0.30, 0.30], revisit_interval=[9.0, 9.0, 9.0],
             collisions=[0.0, 0.0, 0.0])
    return root


def test_t_quantile_matches_printed_tables_and_is_continuous_past_the_table():
    assert report.t_quantile_975(5) == pytest.approx(T_975_DF5, abs=1e-4)
    assert report.t_quantile_975(1) == pytest.approx(12.7062, abs=1e-4)
    assert report.t_quantile_975(30) == pytest.approx(2.0423, abs=1e-4)
    assert report.t_quantile_975(40) == pytest.approx(2.0211, abs=1e-4)
    assert report.t_quantile_975(120) == pytest.approx(1.9799, abs=1e-4)
    assert report.t_quantile_975(30) > report.t_quantile_975(31) > report.t_quantile_975(32)
    with pytest.raises(ValueError, match="df=0"):
        report.t_quantile_975(0)


def test_mean_ci_by_hand():
    values = [0.60, 0.62, 0.64, 0.66, 0.68, 0.70]
    s = math.sqrt(sum((v - 0.65) ** 2 for v in values) / 5)
    mean, half = report.mean_ci(values)
    assert mean == pytest.approx(0.65)
    assert half == pytest.approx(T_975_DF5 * s / math.sqrt(6), rel=1e-4)
    assert math.isnan(report.mean_ci([0.3])[1])


def test_table1_cells_are_intervals_over_seeds_with_the_episode_spread_apart(sweep):
    report.write_report([sweep], sweep.parent / "out", log=lambda _: None)
    table = (sweep.parent / "out" / "table1.md").read_text()
    ippo = row_cells(table, "| 4 | 5 | 15 | covrl IPPO |")
    # two seeds, mean 0.62 and 0.68: t(0.975, 1) = 12.706, sd 0.0424
    half = 12.7062 * math.sqrt(2 * 0.03 ** 2) / math.sqrt(2)
    assert f"{half:.4f}" == "0.3812"
    assert ippo[4] == "2 × 3"
    assert ippo[7] == "**0.6500 ± 0.3812**"  # best mean Z, above the paper's 0.6468
    assert ippo[8] == "85.000 ± 0.000"  # both seeds 85 on average: no spread over seeds
    assert ippo[5] == "**0.5000 ± 0.0000**"  # min Z: every method ties at 0.5 > paper's 0
    mappo = row_cells(table, "| 4 | 5 | 15 | covrl MAPPO |")  # one seed: over its episodes
    assert mappo[4] == "1 × 3"
    assert mappo[7] == f"0.5500 ± {report.t_quantile_975(2) * 0.05 / math.sqrt(3):.4f}ᵉ"
    assert mappo[8] == "**95.000 ± 0.000ᵉ**"  # best xi, above the paper's 89.933
    greedy = row_cells(table, "| 4 | 5 | 15 | greedy (baseline) |")
    assert greedy[7] == "0.3000 ± 0.0000ᵉ"
    spread = table.split("## Spread over evaluation episodes")[1]
    assert row_cells(spread, "| 4 | 5 | 15 | covrl IPPO |")[4:] == ["2", "0.0200", "5.00"]


def test_table1_paper_row_is_the_data_file_and_can_be_best(sweep):
    report.write_report([sweep], sweep.parent / "out", log=lambda _: None)
    table = (sweep.parent / "out" / "table1.md").read_text()
    paper = row_cells(table, "| 4 | 5 | 15 | paper (PPO) |")
    assert paper[5:] == ["0.0000", "**1.0000**", "0.6468", "89.933"]  # paper: best max Z
    # Configurations without covrl runs keep the paper's row, unmarked (nothing to compare).
    assert row_cells(table, "| 6 | 7 | 5 | paper (PPO) |")[5:] == [
        "0.0060", "1.0000", "0.746", "31.880"]
    assert "Stallworth IV" in table and "Rodríguez-Seda" in table
    assert "95% confidence interval" in table


def test_second_table_marks_lowest_revisit_interval_and_collisions(sweep):
    report.write_report([sweep], sweep.parent / "out", log=lambda _: None)
    extras = (sweep.parent / "out" / "table1.md").read_text().split("## Beyond the paper")[1]
    ippo = row_cells(extras, "| 4 | 5 | 15 | covrl IPPO |")
    mappo = row_cells(extras, "| 4 | 5 | 15 | covrl MAPPO |")
    greedy = row_cells(extras, "| 4 | 5 | 15 | greedy (baseline) |")
    assert mappo[7] == "**2.00 ± 0.00ᵉ**" and not ippo[7].startswith("**")
    assert greedy[8] == "**0.00 ± 0.00ᵉ**" and ippo[8] == "2.00 ± 0.00"
    assert "paper (PPO)" not in extras


def test_paper_table_data_file_is_packaged_and_complete():
    paper = report.load_paper_table()
    assert len(paper) == 12
    assert paper[(2, 7.0, 15.0)] == {"min_awareness": "0.0000", "max_awareness": "1.0000",
                                     "mean_awareness": "0.8852", "connectivity_score": "97.200"}
    assert paper[(4, 5.0, 5.0)]["connectivity_score"] == "16.467"


def test_reward_curves_from_tensorboard_and_from_csv_logs(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    tb_run = make_run(tmp_path, "tb", "ippo", seed=0)
    with SummaryWriter(str(tb_run / "tb" / "train")) as writer:
        for frames, value in ((12, -3.0), (24, 5.0)):
            writer.add_scalar("episode_reward/mean", value, frames)
    csv_run = make_run(tmp_path, "csv", "ippo", seed=1)
    scalars = csv_run / "logs" / "train" / "scalars" / "episode_reward"
    scalars.mkdir(parents=True)
    (scalars / "mean.csv").write_text("12,-1.0\n24,7.0\n")
    for run in report.find_runs([tmp_path]):
        steps, values = report.read_reward_curve(run)
        assert steps.tolist() == [12, 24]
        assert values.tolist() == ([-3.0, 5.0] if run.path.name == "tb" else [-1.0, 7.0])


def write_gif(path, shade: int, n_frames: int = 6) -> None:
    """A GIF of ``n_frames`` 4 x 5 frames; frame t is grey level ``shade + 20 t``."""
    import imageio.v3 as iio

    frames = np.stack([np.full((4, 5, 3), shade + 20 * t, dtype=np.uint8)
                       for t in range(n_frames)])
    iio.imwrite(path, frames, extension=".gif", plugin="pillow", duration=100, loop=0)


@pytest.mark.parametrize("gifs", [False, True])
def test_figures_strip_and_gifs_are_written_when_their_inputs_exist(sweep, gifs):
    import imageio.v3 as iio

    for name, shade in (("ippo_s0", 0), ("ippo_s1", 100)):
        logs = sweep / name / "logs" / "train" / "scalars" / "episode_reward"
        logs.mkdir(parents=True)
        (logs / "mean.csv").write_text("12,-1.0\n24,7.0\n")
        add_maps(sweep / name)
        write_gif(sweep / name / "rollout.gif", shade)
    six = make_run(sweep, "ippo_N6", "ippo", config=(6, 5.0, 15.0))
    add_maps(six, n_agents=6)
    notes = []
    written = report.write_report([sweep], sweep.parent / "out", log=notes.append, gifs=gifs)
    out = sweep.parent / "out"
    for name in ("fig4_reward.png", "fig5_awareness_maps.png", "fig6_awareness_over_time.png"):
        assert out / name in written
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
        assert (out / name).stat().st_size > 10_000
    # IPPO has the higher mean awareness at (4, 5, 15); of its seeds, seed 1 is the better:
    # the strip shows 5 of its 6 frames (0, 1, 2, 4, 5 of linspace(0, 5, 5) rounded) in a row.
    strip = iio.imread(out / "rollout_strip.png")
    assert strip.shape[:2] == (4, 25)
    assert [int(strip[0, 5 * i, 0]) for i in range(5)] == pytest.approx(
        [100, 120, 140, 180, 200], abs=8)
    gif = out / "gifs" / "ippo_N4_sigma5_R15_seed1.gif"
    assert gif.exists() == gifs and (gif in written) == gifs
    if gifs:
        assert gif.read_bytes() == (sweep / "ippo_s1" / "rollout.gif").read_bytes()
    assert not any("skipped" in note for note in notes)
    assert not list(out.rglob("*.tmp"))


def test_figures_are_skipped_without_their_inputs(tmp_path):
    make_run(tmp_path / "runs", "ippo", "ippo", config=(3, 1.5, 3.0))
    notes = []
    written = report.write_report([tmp_path / "runs"], tmp_path / "out", log=notes.append)
    assert written == [tmp_path / "out" / "table1.md"]
    skipped = [note.split(":")[0] for note in notes if note.startswith("skipped")]
    assert skipped == ["skipped fig4_reward.png", "skipped fig5_awareness_maps.png",
                       "skipped fig6_awareness_over_time.png"]
    table = (tmp_path / "out" / "table1.md").read_text()
    assert row_cells(table, "| 3 | 1.5 | 3 | covrl IPPO |")[4] == "1 × 3"


def test_cli_runs_as_a_module_and_rejects_a_missing_folder(sweep, tmp_path):
    out = tmp_path / "cli_out"
    done = subprocess.run([sys.executable, "-m", "covrl.report", str(sweep), "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert (out / "table1.md").exists() and "wrote" in done.stdout
    with pytest.raises(SystemExit, match="is not a folder"):
        report.main([str(tmp_path / "nowhere")])


def test_thin_gif_keeps_every_kth_frame_for_longer(tmp_path):
    import imageio.v3 as iio
    import numpy as np

    from covrl.report import thin_gif

    frames = np.stack([np.full((4, 5, 3), 40 * i, dtype=np.uint8) for i in range(6)])
    src, dst = tmp_path / "a.gif", tmp_path / "b.gif"
    iio.imwrite(src, frames, extension=".gif", plugin="pillow", duration=100, loop=0)
    thin_gif(src, dst, 3)
    kept = iio.imread(dst, index=None)
    assert len(kept) == 2
    assert abs(int(kept[1][0, 0, 0]) - 120) <= 8  # frame 3 of the source
    assert iio.immeta(dst)["duration"] == 300


def test_recipes_are_reported_apart_and_the_formation_baseline_is_known(tmp_path):
    make_run(tmp_path, "paper", "ippo", mean_awareness=[0.4, 0.4, 0.4])
    covrl = make_run(tmp_path, "covrl", "ippo", mean_awareness=[0.7, 0.7, 0.7])
    result = json.loads((covrl / "results.json").read_text())
    (covrl / "results.json").write_text(json.dumps({**result, "recipe": "covrl"}))
    make_run(tmp_path, "formation", "formation", training=False)
    groups = report.group_runs(report.find_runs([tmp_path]))
    methods = groups[(4, 5.0, 15.0)]
    assert sorted(methods) == ["formation", "ippo", "ippo+covrl"]
    assert report.method_order(methods) == ["ippo", "ippo+covrl", "formation"]
    table = report.table1_markdown(groups, {})
    covrl_row = row_cells(table, "| 4 | 5 | 15 | covrl IPPO, recipe=covrl |")
    assert covrl_row[7] == "**0.7000 ± 0.0000ᵉ**"
    assert "| formation (baseline) |" in table


def test_a_trained_team_of_any_recipe_is_never_a_baseline(tmp_path):
    """A recipe the report has no column for (``recipe=residual``, or a user's own) is still
    a trained team: labelled with its recipe, never the best baseline, even above them all;
    a controller the report does not know is still a baseline."""
    residual = make_run(tmp_path, "residual", "mappo", mean_awareness=[0.9, 0.9, 0.9])
    result = json.loads((residual / "results.json").read_text())
    (residual / "results.json").write_text(json.dumps({**result, "recipe": "residual"}))
    make_run(tmp_path, "random", "random", training=False, mean_awareness=[0.1, 0.1, 0.1])
    make_run(tmp_path, "greedy", "greedy", training=False, mean_awareness=[0.5, 0.5, 0.5])
    methods = report.group_runs(report.find_runs([tmp_path]))[(4, 5.0, 15.0)]
    assert report.best_baseline(methods) == "greedy"
    assert report.best_baseline({"mappo+residual": methods["mappo+residual"]}) is None
    assert report.method_label("mappo+residual") == "covrl MAPPO, recipe=residual"
    assert report.method_label("greedy") == "greedy (baseline)"
    assert report.method_label("voronoi") == "voronoi (baseline)"
    table = report.table1_markdown(report.group_runs(report.find_runs([tmp_path])), {})
    assert "| covrl MAPPO, recipe=residual |" in table and "residual (baseline)" not in table

def make_transfer(root: Path, name: str, m: int, seed: int, mean_awareness, xi, n=4):
    """An evaluation.json of a policy trained on ``n`` agents, evaluated on ``m``."""
    folder = root / name
    folder.mkdir(parents=True)
    env = {"n_agents": m, "sensing_radius": 5.0, "comm_range": 15.0, "grid_size": [5, 4]}
    result = {"per_episode": {"mean_awareness": mean_awareness, "connectivity_score": xi},
              "env_overrides": {"n_agents": m}, "trained_env": {**env, "n_agents": n},
              "recipe": "covrl",
              "config": {"env": env, "algo": {"name": "ippo"}, "train": {"seed": seed}}}
    (folder / "evaluation.json").write_text(json.dumps(result))


def test_the_transfer_table_puts_a_policy_at_each_m_beside_the_baselines(tmp_path):
    root = tmp_path / "gen"
    for seed in (0, 1):
        make_transfer(root, f"s{seed}/on_M2", 2, seed, [0.4, 0.6], [100.0, 100.0])
        make_transfer(root, f"s{seed}/on_M6", 6, seed, [0.7, 0.9], [100.0, 90.0])
    make_run(root, "greedy_M2", "greedy", (2, 5.0, 15.0), training=False,
             mean_awareness=[0.3, 0.3, 0.3], connectivity_score=[50.0, 50.0, 50.0])
    written = report.write_report([root], tmp_path / "out", log=lambda *_: None)
    assert tmp_path / "out" / "transfer.md" in written
    table = (tmp_path / "out" / "transfer.md").read_text()
    assert "| policy | σ (m) | R (m) | M = 2 | M = 6 |" in table
    assert row_cells(table, "| covrl IPPO, recipe=covrl, trained on N = 4 (2 seeds)") == [
        "covrl IPPO, recipe=covrl, trained on N = 4 (2 seeds)", "5", "15", "0.500 / 100.0",
        "0.800 / 95.0"]
    assert row_cells(table, "| greedy (baseline)") == ["greedy (baseline)", "5", "15",
                                                       "0.300 / 50.0", "—"]


def test_the_robustness_table_puts_each_method_under_0_1_2_failures(tmp_path):
    root = tmp_path / "fail"
    config = (6, 7.0, 5.0)
    for k, z in ((0, [0.8, 0.8, 0.8]), (1, [0.7, 0.7, 0.7]), (2, [0.6, 0.6, 0.6])):
        run = make_run(root, f"greedy_fail{k}", "greedy", config, training=False,
                       mean_awareness=z, connectivity_score=[100.0] * 3,
                       **({} if k == 0 else {"awareness_before_failure": [0.8] * 3,
                                             "awareness_after_failure": [z[0] - 0.1] * 3}))
        result = json.loads((run / "results.json").read_text())
        result["config"]["eval"] = {"failures": k, "failure_step": 250}
        (run / "results.json").write_text(json.dumps(result))
    written = report.write_report([root], tmp_path / "out", log=lambda *_: None)
    assert tmp_path / "out" / "robustness.md" in written
    text = (tmp_path / "out" / "robustness.md").read_text()
    assert "at step 250" in text and "## N = 6, σ = 7 m, R = 5 m" in text
    assert row_cells(text, "| greedy (baseline)") == [
        "greedy (baseline)", "0.800 / 100.0", "0.700 / 100.0 (0.800 → 0.600)",
        "0.600 / 100.0 (0.800 → 0.500)"]
    table1 = (tmp_path / "out" / "table1.md").read_text()  # only the run without failures
    assert "0.8000" in table1 and "0.7000" not in table1


def test_the_table_states_the_run_time_span_and_machine(tmp_path):
    for i, end in enumerate(("2026-12-13T10:30:00+00:00", "2026-12-13T12:00:00+00:00")):
        r = make_run(tmp_path, f"r{i}", "ippo", seed=i)
        result = json.loads((r / "results.json").read_text())
        result.update(wall_seconds=1800.0, finished_at=end, machine="2 CPUs (x86_64)")
        (r / "results.json").write_text(json.dumps(result))
    table = report.table1_markdown(report.group_runs(report.find_runs([tmp_path])), {})
    # the first started at 10:00, the last finished at 12:00; 2 x 0.5 h of run time
    assert ("Run time: 1.0 h summed over the runs; the 2 that record their finish ran from "
            "2026-12-13 10:00 UTC over 2.0 h of wall time; on 2 CPUs (x86_64).") in table
