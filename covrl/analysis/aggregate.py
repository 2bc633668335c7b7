"""``aggregate.md``: every Table I configuration at once.

Scores: a run's mean awareness (the mean of its evaluation episodes), normalised per
configuration so that random = 0 and the best baseline of that configuration = 1, and its ξ
(eq. 9, 0-100) as it is. A trained method is one score per (training seed, configuration):
the unit of replication is the seed, as in Agarwal et al. (:mod:`covrl.analysis.stats`): the
interquartile mean (IQM) over seeds x configurations with a stratified bootstrap 95% interval,
performance profiles and the probability of improvement P(X > Y). A baseline is deterministic
given the evaluation seed, so "best baseline" is one run per configuration, scored 1 by
construction. Needs the ``stats`` extra (``pip install 'covrl[stats]'``); without it only the
per-configuration table is written.

Methods are compared within a recipe family (:class:`covrl.analysis.recipes.Recipe`): MAPPO
against IPPO, each family against each earlier one with the same algorithm, and each trained
method against the best baseline.
"""

from __future__ import annotations

import statistics

import numpy as np

from covrl.analysis.methods import Method, family_members
from covrl.analysis.recipes import algorithms
from covrl.analysis.runs import Config, Groups, Run, read_curve, read_scalars
from covrl.analysis.stats import (
    REPS,
    baseline_named,
    best_baseline,
    bootstrap_estimates,
    pooled,
    run_score,
)
from covrl.analysis.tables import fmt_config, label, legend

BEST = "best baseline"
REWARD_TERM = "reward_terms/"  # the prefix of a reward term's logged scalar


def name(key: Method | str) -> str:
    return key if isinstance(key, str) else label(key)


def tasks_of(groups: Groups) -> list[Config]:
    """Configurations with a trained method, a random baseline and another baseline (those a
    score can be normalised on)."""
    return sorted(c for c, methods in groups.items()
                  if baseline_named(methods, "random") is not None
                  and best_baseline(methods, exclude=("random",)) is not None
                  and any(m.trained for m in methods))


def anchors(methods: dict[Method, list[Run]]) -> tuple[float, float, Method]:
    """``(random, best baseline, the best baseline)`` mean awareness of one configuration."""
    best = best_baseline(methods, exclude=("random",))
    return (statistics.fmean(pooled(methods[baseline_named(methods, "random")],
                                    "mean_awareness")),
            statistics.fmean(pooled(methods[best], "mean_awareness")), best)


def score_matrices(groups: Groups, key: str) -> dict:
    """``method -> [seeds, configurations]``: normalised mean awareness (``key =
    "mean_awareness"``) or ξ (``"connectivity_score"``), for every trained method with runs in
    every configuration of :func:`tasks_of` (the first k seeds of each, k the fewest any
    configuration has), and :data:`BEST`, the best baseline."""
    tasks = tasks_of(groups)
    if not tasks:
        return {}
    out: dict = {}
    for method in sorted({m for c in tasks for m in groups[c] if m.trained}):
        runs = [sorted(groups[c].get(method, []), key=lambda r: str(r.seed)) for c in tasks]
        k = min(map(len, runs))
        if k:
            out[method] = np.array([[run_score(per_task[s], key) for per_task in runs]
                                    for s in range(k)])
    best = [groups[c][anchors(groups[c])[2]] for c in tasks]
    out[BEST] = np.array([[statistics.fmean(pooled(runs, key)) for runs in best]])
    if key == "mean_awareness":
        lo, hi = np.array([anchors(groups[c])[:2] for c in tasks]).T
        out = {m: (s - lo) / np.where(hi > lo, hi - lo, 1.0) for m, s in out.items()}
    return out


def baseline_iqms(groups: Groups, key: str) -> dict:
    """Each baseline with runs in every configuration of :func:`tasks_of`: the IQM over those
    configurations of its (normalised, for mean awareness) score, one run a configuration, so
    with no interval; the middle half of the sorted scores, as ``scipy.stats.trim_mean(x,
    0.25)`` takes it."""
    tasks = tasks_of(groups)
    out = {}
    for method in sorted({m for c in tasks for m in groups[c] if not m.trained}, key=name):
        if not all(groups[c].get(method) for c in tasks):
            continue
        scores = [statistics.fmean(pooled(groups[c][method], key)) for c in tasks]
        if key == "mean_awareness":  # as score_matrices normalises
            bounds = [anchors(groups[c])[:2] for c in tasks]
            scores = [(x - lo) / (hi - lo if hi > lo else 1.0)
                      for x, (lo, hi) in zip(scores, bounds, strict=True)]
        cut = int(0.25 * len(scores))
        out[method] = statistics.fmean(sorted(scores)[cut:len(scores) - cut])
    return out


def families(methods) -> list[str]:
    """The recipe families of ``methods``' frozen methods, in their stable order."""
    ranked = {m.family: m.rank for m in methods if isinstance(m, Method) and m.family}
    return sorted(ranked, key=ranked.get)


def comparisons(methods) -> list[tuple]:
    """The pairs ``(X, Y)`` whose P(X > Y) is reported: within each family each algorithm
    against each earlier one (MAPPO vs IPPO); each family against each earlier one with the
    same algorithm; each trained method against the best baseline (latest family first)."""
    by = {(m.family, m.algo): m for m in methods if isinstance(m, Method) and m.family}
    fams, algos = families(methods), algorithms()
    pairs = [((f, later), (f, earlier)) for f in fams
             for i, later in enumerate(algos) for earlier in algos[:i]]
    pairs += [((later, a), (earlier, a)) for i, later in enumerate(fams)
              for earlier in fams[:i] for a in algos]
    pairs = [(by[x], by[y]) for x, y in pairs if x in by and y in by]
    pairs += [(by[(f, a)], BEST) for f in fams[::-1] for a in algos if (f, a) in by]
    customs = sorted(m for m in methods if isinstance(m, Method) and m.custom)
    return [*pairs, *((m, BEST) for m in customs)] if BEST in methods else pairs


def estimates(groups: Groups):
    """``(scores, iqm, iqm of ξ, profiles, improvement)`` with their bootstrap intervals, or
    None without rliable or without two methods on a common set of configurations."""
    awareness = score_matrices(groups, "mean_awareness")
    if len(awareness) < 2:
        return None
    xi = score_matrices(groups, "connectivity_score")
    found = bootstrap_estimates(awareness, xi, comparisons(set(awareness)), reps=REPS)
    return None if found is None else (awareness, *found)


def column_of(method: Method) -> str:
    """The per-configuration table's column a trained method is in: its family, or, for a
    custom method, itself."""
    return method.family or label(method)


def column_title(column: str) -> str:
    members = family_members(column)
    return " / ".join(members) if members else column


def better_algorithm(methods: dict[Method, list[Run]], column: str) -> Method | None:
    """The method of ``column`` with the higher mean awareness (pooled over its episodes)."""
    present = [m for m in methods if m.trained and column_of(m) == column and methods[m]]
    return max(present, key=lambda m: statistics.fmean(pooled(methods[m], "mean_awareness")),
               default=None)


def row_table(groups: Groups, paper: dict[Config, dict[str, str]]) -> list[str]:
    """Per configuration: the paper, the best baseline, and each family's better algorithm
    (mean over its seeds), mean awareness / ξ; then how many rows each family wins."""
    tasks = tasks_of(groups)
    trained = sorted({m for c in tasks for m in groups[c] if m.trained})
    columns = list(dict.fromkeys(map(column_of, trained)))
    lines = ["| N | σ (m) | R (m) | paper | best baseline | "
             + " | ".join(f"{column_title(c)} (better algorithm)" for c in columns) + " |",
             "|---" * (5 + len(columns)) + "|"]
    counts = {c: {"beats_baseline": 0, "beats_paper": 0, "xi_99": 0, "rows": 0} for c in columns}
    for config in tasks:
        methods = groups[config]
        _, best_z, best = anchors(methods)
        cells = []
        for column in columns:
            scored = [(statistics.fmean(run_score(r, "mean_awareness") for r in methods[m]),
                       statistics.fmean(run_score(r, "connectivity_score") for r in methods[m]),
                       m, len(methods[m]))
                      for m in methods if m.trained and column_of(m) == column and methods[m]]
            if not scored:
                cells.append("—")
                continue
            z, xi, method, seeds = max(scored)
            cells.append(f"{z:.3f} / {xi:.1f} ({label(method)}, {seeds} "
                         f"seed{'' if seeds == 1 else 's'})")
            count = counts[column]
            count["rows"] += 1
            count["beats_baseline"] += z >= best_z
            count["beats_paper"] += config in paper and z >= float(paper[config]["mean_awareness"])
            count["xi_99"] += xi >= 99
        printed = paper.get(config)
        paper_cell = "—" if printed is None else (
            f"{float(printed['mean_awareness']):.3f} / {float(printed['connectivity_score']):.1f}")
        best_xi = statistics.fmean(pooled(methods[best], "connectivity_score"))
        n, sigma, comm = config
        lines.append(f"| {n} | {sigma:g} | {comm:g} | {paper_cell} | {best_z:.3f} / "
                     f"{best_xi:.1f} ({best.baseline}) | " + " | ".join(cells) + " |")
    for column, c in counts.items():
        if c["rows"]:
            lines += ["", f"{column_title(column)} (better algorithm, mean over seeds): "
                      f"mean awareness ≥ the best baseline in {c['beats_baseline']} of "
                      f"{c['rows']} rows, ≥ the paper in {c['beats_paper']} of {c['rows']}, "
                      f"ξ ≥ 99 in {c['xi_99']} of {c['rows']}."]
    return lines


def training_trend(runs: list[Run], window: int = 10) -> tuple[float, float] | None:
    """Training mean Z averaged over the last ``window`` iterations and the ``window``
    before, over the runs that logged it."""
    pairs = []
    for run in runs:
        _, z = read_curve(run, "awareness/mean_Z")
        if len(z) >= 2 * window:
            pairs.append((z[-2 * window:-window].mean(), z[-window:].mean()))
    if not pairs:
        return None
    before, last = zip(*pairs, strict=True)
    return float(np.mean(before)), float(np.mean(last))


def reward_shares(runs: list[Run]) -> dict[str, float]:
    """Each reward term's share of the summed magnitudes of the terms over the last training
    iteration's episodes, averaged over the runs that logged them; the terms are those the
    runs logged (``reward_terms/<name>``), largest share first."""
    shares = []
    for run in runs:
        last = {tag.removeprefix(REWARD_TERM): values
                for tag, (_, values) in read_scalars(run, REWARD_TERM).items() if len(values)}
        if last:
            total = sum(abs(v[-1]) for v in last.values()) or 1.0
            shares.append({t: abs(v[-1]) / total for t, v in last.items()})
    terms = {t for s in shares for t in s}
    mean = {t: float(np.mean([s.get(t, 0.0) for s in shares])) for t in terms}
    return dict(sorted(mean.items(), key=lambda item: (-round(item[1], 2), item[0])))


def shortfall_notes(groups: Groups, paper: dict[Config, dict[str, str]],
                    column: str) -> list[str]:
    """A measured sentence for each configuration where the better algorithm of ``column``
    scores below the paper's mean awareness: its scores beside the best baseline's, where in
    the episode the difference lies (cells above 0.9, revisit interval), whether training had
    stopped improving, and what its reward paid."""
    lines = []
    for config in tasks_of(groups):
        methods, printed = groups[config], paper.get(config)
        method = better_algorithm(methods, column)
        if printed is None or method is None:
            continue
        runs = methods[method]
        z = statistics.fmean(pooled(runs, "mean_awareness"))
        if z >= float(printed["mean_awareness"]):
            continue
        _, best_z, best_method = anchors(methods)
        best = best_method.baseline

        def mean(key, of=runs):
            return statistics.fmean(pooled(of, key))

        text = (f"- **{fmt_config(config)}**: {label(method)} {z:.3f} (ξ "
                f"{mean('connectivity_score'):.1f}) against the paper's "
                f"{float(printed['mean_awareness']):.3f} (ξ "
                f"{float(printed['connectivity_score']):.1f}) and {best}'s {best_z:.3f}. At the "
                f"end {mean('cells_above_0.9'):.0%} of the cells are above Z = 0.9 ({best}: "
                f"{mean('cells_above_0.9', methods[best_method]):.0%}) and a cell waits "
                f"{mean('revisit_interval'):.0f} steps for its next visit ({best}: "
                f"{mean('revisit_interval', methods[best_method]):.0f}).")
        trend = training_trend(runs)
        if trend is not None:
            before, last = trend
            verdict = "still rising" if last - before > 0.01 else "flat"
            text += (f" Training mean Z over the last 10 iterations {last:.3f} against "
                     f"{before:.3f} over the 10 before: {verdict}.")
        shares = reward_shares(runs)
        if shares:
            top = next(iter(shares))
            text += (f" The last iteration's reward was {shares[top]:.0%} {top} "
                     f"({', '.join(f'{t} {v:.0%}' for t, v in shares.items() if t != top)}).")
        lines.append(text)
    return lines


def fmt_interval(point, interval, digits: int = 3) -> str:
    lo, hi = np.ravel(interval)[:2]
    return f"{float(np.ravel(point)[0]):.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def aggregate_markdown(groups: Groups, paper: dict[Config, dict[str, str]], found) -> str:
    """``found``: what :func:`estimates` returned."""
    tasks = tasks_of(groups)
    trained = sorted({m for c in tasks for m in groups[c] if m.trained})
    lines = ["# All configurations at once", "",
             "Mean awareness normalised per configuration: random = 0, the best baseline of "
             "that configuration = 1; ξ as it is (0–100). One score per training seed and "
             "configuration (a baseline: one per configuration). Intervals: 95% stratified "
             f"bootstrap over seeds ({REPS} replications, `rliable`). Over the {len(tasks)} "
             "configurations: " + "; ".join(map(fmt_config, tasks)) + ". Methods are named by "
             "the frozen recipe their config matches and their algorithm, each made of what "
             "the table below says (read from its runs' configs). Generated by `covrl-report`.",
             "", "## What each method is", "", *legend(trained), "",
             "## Per configuration", "", *row_table(groups, paper), ""]
    columns = list(dict.fromkeys(map(column_of, trained)))[::-1]  # the latest first
    notes = [(column, shortfall_notes(groups, paper, column)) for column in columns]
    if any(column_notes for _, column_notes in notes):
        lines += ["## Where the paper's mean awareness is not met", "",
                  "Measured for each such configuration and recipe, on the recipe's better "
                  "algorithm: the evaluation's end state beside the best baseline's, the "
                  "training curve's last 20 iterations, and the reward terms of the last "
                  "training iteration (shares of their summed magnitudes, largest first).", ""]
        for column, column_notes in notes:
            if column_notes:
                measured = sum(better_algorithm(groups[c], column) is not None for c in tasks)
                lines += [f"### {column_title(column)}: {len(column_notes)} of the {measured} "
                          "rows it has runs in below the paper", "", *column_notes, ""]
    if found is None:
        return "\n".join([*lines, "(No aggregate statistics: they need the `stats` extra, "
                          "`pip install 'covrl[stats]'`, and two methods with runs in every "
                          "configuration.)", ""])
    awareness, (z_point, z_ci), (xi_point, xi_ci), _, (p_point, p_ci) = found
    lines += ["## Interquartile mean", "",
              "| method | seeds × configurations | IQM of normalised mean Z | IQM of ξ |",
              "|---|---|---|---|"]
    for method, scores in awareness.items():
        lines.append(f"| {name(method)} | {scores.shape[0]} × {scores.shape[1]} | "
                     f"{fmt_interval(z_point[method], z_ci[method])} | "
                     f"{fmt_interval(xi_point[method], xi_ci[method], 1)} |")
    z_alone, xi_alone = (baseline_iqms(groups, k) for k in ("mean_awareness",
                                                              "connectivity_score"))
    for method, z in z_alone.items():  # one run a configuration: no interval
        lines.append(f"| {name(method)}, alone | 1 × {len(tasks_of(groups))} | "
                     f"{z:.3f} | {xi_alone[method]:.1f} |")
    lines += ["", "## Probability of improvement (normalised mean Z)", "",
              "| X | Y | P(X > Y) |", "|---|---|---|"]
    for pair in p_point:
        x, y = pair
        lines.append(f"| {name(x)} | {name(y)} | {fmt_interval(p_point[pair], p_ci[pair], 2)} |")
    return "\n".join([*lines, ""])
