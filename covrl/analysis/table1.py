"""``table1.md``: Table I in one compact table beside the paper, and ``table1_full.md``, its
appendix: every metric of :data:`covrl.metrics.METRICS` per method, and the spread over
evaluation episodes.

The compact table has, per configuration (N, σ, R): the paper's mean Z / ξ as printed
(``covrl/data/paper_table1.csv``), the best baseline (by mean awareness) and each trained
method as ``mean Z ± half-width of the 95% interval over seeds, ξ``
(:mod:`covrl.analysis.stats`); the highest mean Z of a row, at the printed precision, is bold.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence

from covrl.analysis.methods import Method
from covrl.analysis.runs import Config, Groups, Run
from covrl.analysis.stats import best_baseline, episode_sd, pooled, pooled_mean
from covrl.analysis.tables import (
    EPISODES_MARK,
    baselines_line,
    fmt_num,
    interval_cell,
    label,
    legend,
    provenance,
    table_block,
    table_header,
)
from covrl.metrics import METRICS

FULL = "table1_full.md"
Z, XI = "mean_awareness", "connectivity_score"
TABLE1 = tuple(k for k, m in METRICS.items() if m.table == "table1")
EXTRAS = tuple(k for k, m in METRICS.items() if m.table == "extra")
PAPER_SOURCE = (
    "Paper: R. W. Stallworth IV and E. J. Rodríguez-Seda, \"Decentralized Coverage Control "
    "for Multi-Agent Systems with Limited Connectivity Using Reinforcement Learning\", "
    "United States Naval Academy; Table I, values as printed (each an average over ten "
    "simulations, no interval given).")


def all_runs(groups: Groups) -> list[Run]:
    return [r for methods in groups.values() for rs in methods.values() for r in rs]


def trained_methods(groups: Groups) -> list[Method]:
    return sorted({m for methods in groups.values() for m in methods if m.trained})


def compact_cell(runs: Sequence[Run]) -> tuple[float, str]:
    """``(mean Z at 4 digits, "mean Z ± h, ξ")``; "—" without runs."""
    if not runs:
        return math.nan, "—"
    z, text = interval_cell(runs, Z, METRICS[Z].digits)
    return z, f"{text}, {statistics.fmean(pooled(runs, XI)):.1f}"


def compact_row(config: Config, methods: dict[Method, list[Run]], columns: Sequence[Method],
                paper: dict[str, str] | None, reference: bool = False) -> str:
    cells = [(math.nan, "—") if paper is None else (
        round(float(paper[Z]), METRICS[Z].digits),
        f"{paper[Z]} / {float(paper[XI]):.1f}")]
    best = best_baseline(methods)
    if best is None:
        cells.append((math.nan, "—"))
    else:
        z = statistics.fmean(pooled(methods[best], Z))
        cells.append((round(z, METRICS[Z].digits), f"{best.baseline} {fmt_num(z, 4)}, "
                      f"{statistics.fmean(pooled(methods[best], XI)):.1f}"))
    cells += [compact_cell(methods.get(m, [])) for m in columns]
    top = max((v for v, _ in cells if not math.isnan(v)), default=None)
    if reference:  # beside the others, never the row's best: it reads the whole state
        cells.append((math.nan, teacher_cell(methods)))
    n, sigma, comm = config
    return (f"| {n} | {sigma:g} | {comm:g} | "
            + " | ".join(f"**{t}**" if v == top else t for v, t in cells) + " |")


def teacher_cell(methods: dict[Method, list[Run]]) -> str:
    """The upper reference's mean Z, ξ and its seconds a decision (one env's state)."""
    runs = next((rs for m, rs in methods.items() if m.reference), None)
    if not runs:
        return "—"
    states = sum(len(r.result["per_episode"]["mean_awareness"]) * r.max_steps for r in runs)
    seconds = sum(r.result.get("eval_seconds", math.nan) for r in runs) / states
    cost = "" if math.isnan(seconds) else f" ({seconds:.3f} s a state)"
    return f"{fmt_num(pooled_mean(runs, Z), 4)}, {pooled_mean(runs, XI):.1f}{cost}"


def table1_markdown(groups: Groups, paper: dict[Config, dict[str, str]]) -> str:
    """``table1.md``: the compact table, the ingredients legend, then how it was made."""
    columns = trained_methods(groups)
    methods = {m for ms in groups.values() for m in ms}
    lines = [
        "# Table I: covrl against the paper", "",
        "Per configuration: the paper's mean awareness Z / ξ as printed; the best baseline "
        "(the hand-written controller with the highest mean Z; its mean Z, ξ); each trained "
        "method's **mean Z ± half-width of the 95% confidence interval over training seeds, "
        f"mean ξ** ({EPISODES_MARK}: one seed, the interval is over its evaluation episodes). "
        "Bold: the highest mean Z of the row. Every metric, every baseline, and the spread "
        f"over evaluation episodes are in [{FULL}]({FULL}).", "",
    ]
    reference = any(m.reference for m in methods)
    if reference:
        lines += ["The centralised teacher reads the whole state and plans on the exact step: "
                  "an upper reference (mean Z, ξ, its seconds a decision for one env's state), "
                  "never the best baseline and never bold.", ""]
    lines += [
        "| N | σ (m) | R (m) | paper | best baseline | " + " | ".join(map(label, columns))
        + (" | centralised teacher" if reference else "") + " |",
        "|" + "---|" * (5 + len(columns) + reference),
    ]
    for config in sorted(set(groups) | set(paper)):
        lines.append(compact_row(config, groups.get(config, {}), columns, paper.get(config),
                                 reference))
    lines += ["", "## What each method is", "",
              "Read from each run's resolved config (`results.json`), never typed by hand. A "
              "method is named by the frozen recipe its config matches "
              "(`covrl/conf/recipe/`) and its algorithm.", "", *legend(methods), "",
              baselines_line(methods), "", "## How it was made", "", PAPER_SOURCE, "",
              "Awareness is that of the agent with the highest mean awareness in each episode "
              "(Table I's agent); ξ is eq. (9), 0–100. For a trained method with two training "
              "seeds or more, the interval is Student's t (df = n − 1) over the seeds' means "
              "over their evaluation episodes (the seed is the unit of replication).", "",
              provenance(all_runs(groups)), ""]
    return "\n".join(lines)


def table1_full_markdown(groups: Groups, paper: dict[Config, dict[str, str]]) -> str:
    """``table1_full.md``: every metric per method beside the paper, and the spread."""
    methods = {m for ms in groups.values() for m in ms}
    lines = [
        "# Table I in full: every metric, every method", "",
        "The appendix of [table1.md](table1.md). " + PAPER_SOURCE, "",
        "covrl cells: **mean ± half-width of the 95% confidence interval** (Student's t, "
        "df = n − 1). For a learned method with two training seeds or more, n is the number "
        "of seeds and the values are each seed's mean over its evaluation episodes (the seed is "
        f"the unit of replication); cells marked {EPISODES_MARK} (one seed, or a baseline, "
        "deterministic given the evaluation seed) are over the n evaluation episodes instead. "
        "The column *seeds × episodes* gives both; the spread over episodes is in the last "
        "table. Awareness is that of the agent with the highest mean awareness in each "
        "episode (Table I's agent); ξ is eq. (9), 0–100. Bold: the best value of a column "
        "within a configuration (highest; lowest where lower is better: "
        + ", ".join(METRICS[k].title for k in METRICS if not METRICS[k].higher_is_better)
        + "), ties at the printed precision all bold. The methods' ingredients are in "
        "[table1.md](table1.md#what-each-method-is).", "",
        provenance(all_runs(groups)), "",
        "## Table I: awareness and connectivity", "",
        *table_header(TABLE1),
    ]
    for config in sorted(set(groups) | set(paper)):
        lines += table_block(config, groups.get(config, {}), TABLE1, paper.get(config))
    lines += [
        "", "## Beyond the paper", "",
        "Fraction of steps with the whole team connected; fraction of cells whose Z exceeds 0.9 "
        "after the last step; mean over cells of the age of the last-visit record at the end "
        "(steps; never-visited cells count as the whole episode); collisions per episode "
        "(agent-steps flagged by (8e), collision resolution off as in section IV); and the "
        "other metrics of `covrl.metrics.METRICS` (the mean algebraic connectivity λ2, the "
        "episode reward per agent). Awareness values are the Table I agent's.", "",
        *table_header(EXTRAS),
    ]
    for config in sorted(groups):
        lines += table_block(config, groups[config], EXTRAS, None)
    lines += ["", "## Spread over evaluation episodes", "",
              "Standard deviation over the evaluation episodes of one run (one training seed, "
              "or a baseline), averaged over the runs: how much one policy's score moves with "
              "the initial conditions, apart from how much it moves with the training seed.",
              "", "| N | σ (m) | R (m) | method | runs | sd of mean Z | sd of ξ |",
              "|---|---|---|---|---|---|---|"]
    for config in sorted(groups):
        n, sigma, comm = config
        for method, runs in groups[config].items():
            lines.append(f"| {n} | {sigma:g} | {comm:g} | {label(method)} | {len(runs)} "
                         f"| {episode_sd(runs, Z):.4f} | {episode_sd(runs, XI):.2f} |")
    lines += ["", baselines_line(methods), ""]
    return "\n".join(lines)
