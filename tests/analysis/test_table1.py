"""table1.md and table1_full.md on hand-made result files: known per-episode numbers ->
known table cells."""

import json
import math

from covrl.analysis import stats
from covrl.analysis.runs import find_runs, group_runs, load_paper_table
from covrl.analysis.table1 import table1_full_markdown, table1_markdown


def tables(root, paper=None):
    groups = group_runs(find_runs([root]))
    paper = load_paper_table() if paper is None else paper
    return table1_markdown(groups, paper), table1_full_markdown(groups, paper)


def test_the_compact_table_leads_with_paper_best_baseline_and_each_method(sweep, row_cells):
    table, _ = tables(sweep)
    assert table.index("| N | σ (m) | R (m) | paper | best baseline | paper IPPO | paper MAPPO |") \
        < table.index("## What each method is")
    half = 12.7062 * math.sqrt(2 * 0.03 ** 2) / math.sqrt(2)  # two seeds, means 0.62 and 0.68
    mappo_half = stats.t_quantile_975(2) * 0.05 / math.sqrt(3)  # one seed: over its episodes
    assert row_cells(table, "| 4 | 5 | 15 |") == [
        "4", "5", "15", "0.6468 / 89.9", "greedy 0.3000, 0.5",
        f"**0.6500 ± {half:.4f}, 85.0**", f"0.5500 ± {mappo_half:.4f}ᵉ, 95.0"]
    # a configuration without runs keeps the paper's cell; its mean Z the row's highest
    assert row_cells(table, "| 6 | 7 | 5 |") == ["6", "7", "5", "**0.746 / 31.9**", "—", "—", "—"]
    legend = table.split("## What each method is")[1]
    assert row_cells(legend, "| paper IPPO |") == [
        "paper IPPO", "PPO (paper, IPPO)", "none", "no", "none", "no", "own inputs", "paper",
        "256-256", "none"]
    assert "Baselines (hand-written controllers of `covrl/baselines/`, nothing learned): " \
        "greedy." in legend
    assert "[table1_full.md](table1_full.md)" in table and "Stallworth IV" in table


def test_full_table_cells_are_intervals_over_seeds_with_the_episode_spread_apart(sweep,
                                                                                  row_cells):
    _, full = tables(sweep)
    ippo = row_cells(full, "| 4 | 5 | 15 | paper IPPO |")
    assert ippo[4] == "2 × 3"
    assert ippo[7] == "**0.6500 ± 0.3812**"  # best mean Z, above the paper's 0.6468
    assert ippo[8] == "85.000 ± 0.000"  # both seeds 85 on average: no spread over seeds
    assert ippo[5] == "**0.5000 ± 0.0000**"  # min Z: every method ties at 0.5 > paper's 0
    mappo = row_cells(full, "| 4 | 5 | 15 | paper MAPPO |")
    assert mappo[4] == "1 × 3"
    assert mappo[8] == "**95.000 ± 0.000ᵉ**"  # best xi, above the paper's 89.933
    assert row_cells(full, "| 4 | 5 | 15 | greedy (baseline) |")[7] == "0.3000 ± 0.0000ᵉ"
    paper = row_cells(full, "| 4 | 5 | 15 | the paper (printed) |")
    assert paper[5:] == ["0.0000", "**1.0000**", "0.6468", "89.933"]  # paper: best max Z
    assert row_cells(full, "| 6 | 7 | 5 | the paper (printed) |")[5:] == [
        "0.0060", "1.0000", "0.746", "31.880"]  # no runs there: nothing to compare, no bold
    spread = full.split("## Spread over evaluation episodes")[1]
    assert row_cells(spread, "| 4 | 5 | 15 | paper IPPO |")[4:] == ["2", "0.0200", "5.00"]


def test_the_extras_are_every_other_metric_and_mark_the_lowest_where_lower_is_better(
        sweep, row_cells):
    _, full = tables(sweep)
    extras = full.split("## Beyond the paper")[1].split("## Spread")[0]
    assert ("| N | σ (m) | R (m) | method | seeds × episodes | steps connected (fraction) | "
            "cells with Z > 0.9 at end (fraction) | revisit interval (steps) | collisions per "
            "episode | mean λ2 | episode reward |") in extras
    ippo = row_cells(extras, "| 4 | 5 | 15 | paper IPPO |")
    mappo = row_cells(extras, "| 4 | 5 | 15 | paper MAPPO |")
    greedy = row_cells(extras, "| 4 | 5 | 15 | greedy (baseline) |")
    assert mappo[7] == "**2.00 ± 0.00ᵉ**" and not ippo[7].startswith("**")
    assert greedy[8] == "**0.00 ± 0.00ᵉ**" and ippo[8] == "2.00 ± 0.00"
    assert "the paper (printed)" not in extras


def test_a_run_of_no_recipe_is_kept_as_custom_with_its_ingredients(tmp_path, make_run,
                                                                   edit_result, row_cells):
    make_run(tmp_path, "paper", "ippo", mean_awareness=[0.4, 0.4, 0.4])
    odd = make_run(tmp_path, "odd", "mappo", recipe="local_residual_v1",
                   mean_awareness=[0.7, 0.7, 0.7])
    edit_result(odd, lambda r: r["config"]["train"].update(lr=0.0003))
    make_run(tmp_path, "formation", "formation")
    table, full = tables(tmp_path, {})
    label = ("custom MAPPO (formation_local prior, shield, no reversal, shared, critic: all "
             "agents' inputs, reward: awareness, 64-64)")
    assert f"| paper IPPO | {label} |" in table.splitlines()[4]
    assert row_cells(full, f"| 4 | 5 | 15 | {label} |")[7] == "**0.7000 ± 0.0000ᵉ**"
    assert "| formation (baseline) |" in full


def test_the_table_states_the_run_time_span_and_machine(tmp_path, make_run, edit_result):
    for i, end in enumerate(("2026-12-13T10:30:00+00:00", "2026-12-13T12:00:00+00:00")):
        run = make_run(tmp_path, f"r{i}", "ippo", seed=i)
        edit_result(run, lambda r, end=end: r.update(wall_seconds=1800.0, finished_at=end,
                                                     machine="2 CPUs (x86_64)"))
    table, full = tables(tmp_path, {})
    # the first started at 10:00, the last finished at 12:00; 2 x 0.5 h of run time
    line = ("Run time: 1.0 h summed over the runs; the 2 that record their finish ran from "
            "2026-12-13 10:00 UTC over 2.0 h of wall time; on 2 CPUs (x86_64).")
    assert line in table and line in full
    assert json.loads((tmp_path / "r0" / "results.json").read_text())["machine"]
