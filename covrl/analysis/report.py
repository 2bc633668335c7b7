"""Every output of ``covrl-report`` from the runs under some folders, written into one.

- ``table1.md`` and ``table1_full.md`` (:mod:`covrl.analysis.table1`);
- ``aggregate.md`` and ``aggregate.png`` (:mod:`covrl.analysis.aggregate`), where two
  configurations or more have trained runs and baselines;
- ``transfer.md``, where there are ``covrl-evaluate env.n_agents=M`` results, and
  ``robustness.md`` and ``robustness.png``, where there are evaluations in which agents fail
  (``eval.failures=k``) (:mod:`covrl.analysis.scenarios`);
- ``fig4_reward.png``, ``fig5_awareness_maps.png``, ``fig6_awareness_over_time.png``,
  ``rollout_strip.png`` and, with ``gifs``, ``gifs/`` (:mod:`covrl.analysis.figures`).

With ``evaluations`` the trained policies' scores are their ``covrl-evaluate`` results
(:func:`covrl.analysis.runs.find_evaluated`), e.g. on the test start states, and each table
opens with the protocol they were scored on. A figure whose inputs are missing is skipped
with a printed note. A trained run that matches
no frozen recipe is labelled ``custom`` and counted on stderr, once
(:func:`covrl.analysis.methods.unmatched_note`).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path

from covrl.analysis import aggregate, figures
from covrl.analysis.methods import unmatched_note
from covrl.analysis.runs import (
    find_evaluated,
    find_failures,
    find_runs,
    find_transfers,
    group_runs,
    load_paper_table,
    protocol_of,
)
from covrl.analysis.scenarios import robustness_markdown, transfer_markdown
from covrl.analysis.table1 import FULL, table1_full_markdown, table1_markdown
from covrl.analysis.tables import fmt_config
from covrl.atomic import write_atomic


def write_text(path: Path, text: str) -> Path:
    write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return path


def write_report(dirs: Iterable[Path], out: Path, log=print, warn=None, gifs: bool = False,
                 gif_every: int = 1, evaluations: bool = False) -> list[Path]:
    """Every output of the report into ``out`` (GIFs only with ``gifs``); returns the paths
    written. ``log`` gets the notes, ``warn`` (default: stderr) the unmatched runs' count."""
    dirs = list(dirs)
    warn = warn or (lambda text: print(text, file=sys.stderr))
    runs = find_evaluated(dirs) if evaluations else find_runs(dirs)
    if not runs:
        raise SystemExit("covrl-report: no results.json under " + ", ".join(map(str, dirs)))
    opening = ""
    if evaluations:
        seed, episodes, _ = protocol_of(runs[0].result)
        opening = (f"Every policy scored by `covrl-evaluate` (its `evaluation.json`), on the "
                   f"{episodes} start states of eval seed {seed}, as the baselines.\n\n")
    failing, transfers = find_failures(dirs), find_transfers(dirs)
    note = unmatched_note(r.result for r in [*runs, *failing, *transfers])
    if note:
        warn(note)
    groups = group_runs(runs)
    paper = load_paper_table()
    out.mkdir(parents=True, exist_ok=True)
    written = [write_text(out / "table1.md", opening + table1_markdown(groups, paper)),
               write_text(out / FULL, opening + table1_full_markdown(groups, paper))]
    if transfers:
        written.append(write_text(out / "transfer.md", transfer_markdown(transfers, groups)))
    if len(aggregate.tasks_of(groups)) >= 2:
        found = aggregate.estimates(groups)
        written.append(write_text(out / "aggregate.md", opening
                                  + aggregate.aggregate_markdown(groups, paper, found)))
        fig = figures.aggregate_figure(found)
        if fig is not None:
            figures.save_figure(fig, out / "aggregate.png")
            written.append(out / "aggregate.png")
    if failing:
        written.append(write_text(out / "robustness.md", robustness_markdown(failing, groups)))
        fig = figures.fig_robustness(failing, groups)
        if fig is not None:
            figures.save_figure(fig, out / "robustness.png")
            written.append(out / "robustness.png")
    made = (("fig4_reward.png", figures.fig4_reward, "no training run with logged rewards"),
            ("fig5_awareness_maps.png", figures.fig5_awareness_maps,
             "no eval_maps.npz for " + "; ".join(map(fmt_config, figures.FIG5_CONFIGS))),
            ("fig6_awareness_over_time.png", figures.fig6_awareness_over_time,
             "no awareness curves for "
             + "; ".join(map(fmt_config, figures.FIG6_CONFIGS))))
    for name, make, missing in made:
        fig = make(groups)
        if fig is None:
            log(f"skipped {name}: {missing}")
            continue
        figures.save_figure(fig, out / name)
        written.append(out / name)
    written += figures.write_strip(groups, out)
    if gifs:
        written += figures.copy_gifs(groups, out, gif_every)
    log(f"{len(runs)} runs in {len(groups)} configurations")
    for path in written:
        log(f"wrote {path}")
    return written
