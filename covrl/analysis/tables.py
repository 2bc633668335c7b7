"""Markdown pieces every table shares: numbers, configurations, method names, the per-method
rows of a configuration with their intervals, and the ingredients legend."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from datetime import datetime, timedelta

from covrl.analysis.methods import Method
from covrl.analysis.runs import Config, Run
from covrl.analysis.stats import mean_ci, pooled, seed_values
from covrl.metrics import METRICS

PAPER = "the paper (printed)"  # the row of the paper's Table I, values as printed
EPISODES_MARK = "ᵉ"  # an interval over evaluation episodes, not seeds


def fmt_num(value: float, digits: int) -> str:
    return f"{value:.{digits}f}"


def fmt_config(config: Config) -> str:
    n, sigma, comm = config
    return f"N = {n}, σ = {sigma:g} m, R = {comm:g} m"


def label(method: Method) -> str:
    """A method's name in a table: ``tree_residual_mappo_v1 MAPPO``, ``greedy (baseline)``,
    ``teacher (centralised teacher, an upper reference)``,
    ``custom MAPPO (formation_tree prior, shield, ...)``."""
    if method.reference:
        return f"{method.baseline} (centralised teacher, an upper reference)"
    if not method.trained:
        return f"{method.baseline} (baseline)"
    if method.custom:
        return f"{method.label} ({summary(method)})"
    return method.label


def summary(method: Method) -> str:
    """A trained method's ingredients in one phrase."""
    parts = dict(method.ingredients)
    learned = [] if method.learner == "PPO" else [method.learner]  # PPO: what most runs did
    return ", ".join([*learned, f"{method.prior} prior" if method.prior else "no prior",
                      "shield" if parts["shield"] == "yes" else "no shield",
                      *(["no reversal"] if parts["move rule"] != "none" else []),
                      "shared" if parts["shared parameters"] == "yes" else "per-agent networks",
                      f"critic: {parts['critic input']}", f"reward: {parts['reward']}",
                      parts["network"]])


def interval_cell(runs: Sequence[Run], key: str, digits: int) -> tuple[float, str]:
    """``(mean at the printed precision, "mean ± h")`` of one metric over a method's runs:
    the interval over seeds where there are two or more, else over episodes (marked ᵉ)."""
    values, over_seeds = seed_values(runs, key)
    if not values:
        return math.nan, "—"
    mean, half = mean_ci(values)
    text = (fmt_num(mean, digits) + " ± " + ("n/a" if math.isnan(half) else fmt_num(half, digits))
            + ("" if over_seeds else EPISODES_MARK))
    return round(mean, digits), text


def sample_size(runs: Sequence[Run]) -> str:
    episodes = {len(r.result["per_episode"]["mean_awareness"]) for r in runs}
    if len(episodes) == 1:
        return f"{len(runs)} × {episodes.pop()}"
    return f"{len(runs)} runs, n = {len(pooled(runs, 'mean_awareness'))}"


def bold_best(rows: list[list[tuple[float, str]]], keys: Sequence[str]) -> None:
    """Bold, in place, the best value of each column (``keys[j]`` its metric) over ``rows``
    of ``(value, text)``; ties at the printed precision all bold; nothing with one row."""
    if len(rows) < 2:
        return
    for j, key in enumerate(keys):
        values = [row[j][0] for row in rows if not math.isnan(row[j][0])]
        if not values:
            continue
        best = max(values) if METRICS[key].higher_is_better else min(values)
        for row in rows:
            if row[j][0] == best:
                row[j] = (row[j][0], f"**{row[j][1]}**")


def table_header(keys: Sequence[str]) -> list[str]:
    titles = ["N", "σ (m)", "R (m)", "method", "seeds × episodes",
              *(METRICS[k].title for k in keys)]
    return ["| " + " | ".join(titles) + " |", "|" + "---|" * len(titles)]


def table_block(config: Config, methods: dict[Method, list[Run]], keys: Sequence[str],
                paper: dict[str, str] | None) -> list[str]:
    """Markdown rows of one configuration: the paper's row (if given), then one per method."""
    names, sizes, rows = [], [], []
    if paper is not None:
        names.append(PAPER)
        sizes.append("10 episodes")
        rows.append([(round(float(paper[k]), METRICS[k].digits), paper[k]) for k in keys])
    for method, runs in methods.items():
        names.append(label(method))
        sizes.append(sample_size(runs))
        rows.append([interval_cell(runs, k, METRICS[k].digits) for k in keys])
    bold_best(rows, keys)
    n, sigma, comm = config
    return [f"| {n} | {sigma:g} | {comm:g} | {name} | {size} | "
            + " | ".join(text for _, text in row) + " |"
            for name, size, row in zip(names, sizes, rows, strict=True)]


def legend(methods: Iterable[Method]) -> list[str]:
    """One row per trained method: what it is and its ingredients, read from its config."""
    trained = sorted({m for m in methods if m.trained})
    if not trained:
        return []
    titles = [title for title, _ in trained[0].ingredients]
    lines = ["| method | what it is | " + " | ".join(titles) + " |",
             "|" + "---|" * (2 + len(titles))]
    for method in trained:
        lines.append(f"| {label(method)} | {method.title} | "
                     + " | ".join(text for _, text in method.ingredients) + " |")
    return lines


def baselines_line(methods: Iterable[Method]) -> str:
    methods = list(methods)
    names = sorted({m.baseline for m in methods if not m.trained and not m.reference})
    references = sorted({m.title for m in methods if m.reference})
    line = ("Baselines (hand-written controllers of `covrl/baselines/`, nothing learned): "
            + ", ".join(names) + ".") if names else ""
    if references:
        line += (" Upper references (they read the whole state and plan on the exact step; "
                 "never the best baseline): " + ", ".join(references) + ".")
    return line.strip()


def sweep_time(runs: Sequence[Run]) -> str:
    """The runs' total run time, the span from the first start to the last finish where the
    runs record when they finished, and the machines they name."""
    seconds = [r.result["wall_seconds"] for r in runs if "wall_seconds" in r.result]
    if not seconds:
        return ""
    text = f"Run time: {sum(seconds) / 3600:.1f} h summed over the runs"
    timed = [(datetime.fromisoformat(r.result["finished_at"]), r.result["wall_seconds"])
             for r in runs if "finished_at" in r.result and "wall_seconds" in r.result]
    if timed:
        first = min(end - timedelta(seconds=s) for end, s in timed)
        span = max(end for end, _ in timed) - first
        text += (f"; the {len(timed)} that record their finish ran from {first:%Y-%m-%d %H:%M} "
                 f"UTC over {span.total_seconds() / 3600:.1f} h of wall time")
    machines = sorted({r.result["machine"] for r in runs if "machine" in r.result})
    if machines:
        text += "; on " + "; ".join(machines)
    return text + "."


def provenance(runs: Sequence[Run]) -> str:
    """How many runs, of which revisions (a resumed run's earlier processes' too), how long:
    the line under each generated page."""
    revisions = sorted({revision[:10] for r in runs for revision in (
        r.result.get("git_revision", "unknown"),
        *(p["revision"] for p in r.result.get("earlier_processes", [])))})
    return (f"{len(runs)} runs; covrl revisions: {', '.join(revisions) or 'none'}. "
            + sweep_time(runs) + " Generated by `covrl-report`.")
