"""Statistics over all Table I configurations at once (``aggregate.md``, ``aggregate.png``).

Scores: a run's mean awareness (the mean of its evaluation episodes), normalised per
configuration so that random = 0 and the best non-learned baseline of that configuration
= 1, and its ξ (eq. 9, 0-100) as it is. A learned method is one score per (training seed,
configuration): the unit of replication is the seed, as in Agarwal et al., "Deep RL at the
Edge of the Statistical Precipice" (NeurIPS 2021), whose estimators the ``rliable`` package
implements: the interquartile mean (IQM) over seeds x configurations with a stratified
bootstrap 95% interval, performance profiles (the fraction of runs scoring above each
threshold) and the probability of improvement P(X > Y) (the Mann-Whitney statistic per
configuration, averaged). A baseline is deterministic given the evaluation seed, so "best
baseline" is one run per configuration, scored 1 by construction. Needs the ``stats`` extra
(``pip install 'covrl[stats]'``); without it only the per-row table is written.
"""

from __future__ import annotations

import statistics
import warnings

import numpy as np
from matplotlib.figure import Figure

from covrl.envs.rewards import REWARD_TERMS
from covrl.report import (
    COLOURS,
    LEARNED,
    RECIPES,
    Config,
    Run,
    best_baseline,
    fmt_config,
    method_label,
    pooled,
    read_reward_curve,
)

# whose rows are counted against the baselines and the paper, and whose shortfalls are explained:
# the project's recipe, and what it was for the Table I runs made before it took the tree prior
# (covrl_local) and before it took 64-64 (covrl_wide)
PROJECT_RECIPES = ("+covrl", "+covrl_local", "+covrl_wide")
REPS = 2000  # bootstrap replications (rliable's default for profiles; intervals vary < 0.005)
SEED = 0
TAUS = np.linspace(0.0, 1.5, 31)  # thresholds of the performance profiles (normalised Z)
BEST = "best baseline"

Groups = dict[Config, dict[str, list[Run]]]


def run_score(run: Run, key: str) -> float:
    return statistics.fmean(pooled([run], key))


def tasks_of(groups: Groups) -> list[Config]:
    """Configurations with a learned method, a random baseline and another baseline (those a
    score can be normalised on)."""
    return sorted(c for c, methods in groups.items()
                  if "random" in methods and best_baseline(methods) not in (None, "random")
                  and any(m in LEARNED for m in methods))


def anchors(methods: dict[str, list[Run]]) -> tuple[float, float, str]:
    """``(random, best baseline, its name)`` mean awareness of one configuration."""
    best = best_baseline(methods, exclude=("random",))
    return (statistics.fmean(pooled(methods["random"], "mean_awareness")),
            statistics.fmean(pooled(methods[best], "mean_awareness")), best)


def score_matrices(groups: Groups, key: str) -> dict[str, np.ndarray]:
    """``method -> [seeds, configurations]``: normalised mean awareness (``key =
    "mean_awareness"``) or ξ (``"connectivity_score"``), for every learned method with runs in
    every configuration of :func:`tasks_of` (the first k seeds of each, k the fewest any
    configuration has), and the best baseline."""
    tasks = tasks_of(groups)
    out: dict[str, np.ndarray] = {}
    for method in LEARNED:
        runs = [sorted(groups[c].get(method, []), key=lambda r: str(r.seed)) for c in tasks]
        k = min(map(len, runs), default=0)
        if not tasks or k == 0:
            continue
        out[method] = np.array([[run_score(per_task[s], key) for per_task in runs]
                                for s in range(k)])
    if not tasks:
        return out
    best = [groups[c][anchors(groups[c])[2]] for c in tasks]
    out[BEST] = np.array([[statistics.fmean(pooled(runs, key)) for runs in best]])
    if key == "mean_awareness":
        lo, hi = np.array([anchors(groups[c])[:2] for c in tasks]).T
        out = {m: (s - lo) / np.where(hi > lo, hi - lo, 1.0) for m, s in out.items()}
    return out


def comparisons(methods: set[str]) -> list[tuple[str, str]]:
    """The pairs ``(X, Y)`` whose P(X > Y) is reported: MAPPO vs IPPO within each recipe,
    each recipe vs each earlier one of :data:`RECIPES` within each algorithm (shared vs paper,
    covrl vs paper, covrl vs shared), and each learned method vs the best baseline."""
    pairs = [(f"mappo{r}", f"ippo{r}") for r in RECIPES]
    pairs += [(f"{a}{later}", f"{a}{earlier}") for i, later in enumerate(RECIPES)
              for earlier in RECIPES[:i] for a in ("ippo", "mappo")]
    pairs += [(m, BEST) for r in RECIPES[::-1] for m in (f"ippo{r}", f"mappo{r}")]
    return [(x, y) for x, y in pairs if x in methods and y in methods]


def estimates(groups: Groups):
    """``(iqm, profiles, improvement)`` with their bootstrap intervals, or None without
    rliable or without two methods on a common set of configurations."""
    try:
        from rliable import library as rly
        from rliable import metrics
    except ImportError:
        return None
    awareness = score_matrices(groups, "mean_awareness")
    if len(awareness) < 2:
        return None
    xi = score_matrices(groups, "connectivity_score")

    def iqm(scores):
        return np.array([metrics.aggregate_iqm(scores)])

    def state():
        return np.random.RandomState(SEED)

    pairs = comparisons(set(awareness))
    with warnings.catch_warnings():  # arch deprecates the RandomState that rliable passes
        warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
        iqm_z = rly.get_interval_estimates(awareness, iqm, reps=REPS, random_state=state())
        iqm_xi = rly.get_interval_estimates(xi, iqm, reps=REPS, random_state=state())
        np.random.seed(SEED)  # create_performance_profile draws from numpy's global generator
        profiles = rly.create_performance_profile(awareness, TAUS, reps=REPS)
        improvement = rly.get_interval_estimates(
            {f"{x},{y}": [awareness[x], awareness[y]] for x, y in pairs},
            metrics.probability_of_improvement, reps=REPS, random_state=state())
    return awareness, iqm_z, iqm_xi, profiles, improvement


def label(method: str) -> str:
    return method if method == BEST else method_label(method).removeprefix("covrl ")


def row_table(groups: Groups, paper: dict[Config, dict[str, str]]) -> list[str]:
    """Per configuration: the paper, the best baseline, and each recipe's better algorithm
    (mean over its seeds), mean awareness / ξ; then how many rows each recipe wins."""
    lines = ["| N | σ (m) | R (m) | paper | best baseline | "
             + " | ".join(f"recipe={recipe_name(r)} (better algorithm)" for r in RECIPES) + " |",
             "|---" * (5 + len(RECIPES)) + "|"]
    counts = {r: {"beats_baseline": 0, "beats_paper": 0, "xi_99": 0, "rows": 0}
              for r in PROJECT_RECIPES}
    for config in tasks_of(groups):
        methods = groups[config]
        _, best_z, best = anchors(methods)
        cells = []
        for recipe in RECIPES:
            scored = [(statistics.fmean(run_score(r, "mean_awareness") for r in methods[a]),
                       statistics.fmean(run_score(r, "connectivity_score") for r in methods[a]),
                       a, len(methods[a]))
                      for a in (f"ippo{recipe}", f"mappo{recipe}") if methods.get(a)]
            if not scored:
                cells.append("—")
                continue
            z, xi, algo, seeds = max(scored)
            cells.append(f"{z:.3f} / {xi:.1f} ({label(algo)}, {seeds} "
                         f"seed{'' if seeds == 1 else 's'})")
            if recipe in counts:
                counts[recipe]["rows"] += 1
                counts[recipe]["beats_baseline"] += z >= best_z
                counts[recipe]["beats_paper"] += config in paper and z >= float(
                    paper[config]["mean_awareness"])
                counts[recipe]["xi_99"] += xi >= 99
        printed = paper.get(config)
        paper_cell = "—" if printed is None else (
            f"{float(printed['mean_awareness']):.3f} / {float(printed['connectivity_score']):.1f}")
        best_xi = statistics.fmean(pooled(methods[best], "connectivity_score"))
        n, sigma, comm = config
        lines.append(f"| {n} | {sigma:g} | {comm:g} | {paper_cell} | {best_z:.3f} / "
                     f"{best_xi:.1f} ({best}) | " + " | ".join(cells) + " |")
    for recipe, c in counts.items():
        if c["rows"]:
            lines += ["", f"recipe={recipe_name(recipe)} (better algorithm, mean over seeds): "
                      f"mean awareness ≥ the best baseline in {c['beats_baseline']} of "
                      f"{c['rows']} rows, ≥ the paper in {c['beats_paper']} of {c['rows']}, "
                      f"ξ ≥ 99 in {c['xi_99']} of {c['rows']}."]
    return lines


def recipe_name(recipe: str) -> str:
    """``"+covrl"`` -> ``covrl``; ``""`` (the paper's recipe) -> ``paper``."""
    return recipe.removeprefix("+") or "paper"


def better_algorithm(methods: dict[str, list[Run]], recipe: str) -> str | None:
    """``ippo<recipe>`` or ``mappo<recipe>``, whichever has the higher mean awareness."""
    present = [a for a in (f"ippo{recipe}", f"mappo{recipe}") if methods.get(a)]
    return max(present, key=lambda a: statistics.fmean(pooled(methods[a], "mean_awareness")),
               default=None)


def training_trend(runs: list[Run], window: int = 10) -> tuple[float, float] | None:
    """Training mean Z averaged over the last ``window`` iterations and the ``window``
    before, over the runs that logged it."""
    pairs = []
    for run in runs:
        _, z = read_reward_curve(run, "awareness/mean_Z")
        if len(z) >= 2 * window:
            pairs.append((z[-2 * window:-window].mean(), z[-window:].mean()))
    if not pairs:
        return None
    before, last = zip(*pairs, strict=True)
    return float(np.mean(before)), float(np.mean(last))


def reward_shares(runs: list[Run]) -> dict[str, float]:
    """Each reward term's share of the summed magnitudes of the terms over the last training
    iteration's episodes, averaged over the runs that logged them."""
    shares = []
    for run in runs:
        last = {t: read_reward_curve(run, f"reward_terms/{t}")[1] for t in REWARD_TERMS}
        last = {t: v for t, v in last.items() if len(v)}  # runs from before a term was logged
        if last:
            total = sum(abs(v[-1]) for v in last.values()) or 1.0
            shares.append({t: abs(v[-1]) / total for t, v in last.items()})
    if not shares:
        return {}
    return {t: float(np.mean([s.get(t, 0.0) for s in shares])) for t in REWARD_TERMS
            if any(t in s for s in shares)}  # no term that no run logged


def shortfall_notes(groups: Groups, paper: dict[Config, dict[str, str]],
                    recipe: str) -> list[str]:
    """A measured sentence for each configuration where the better learned algorithm of
    ``recipe`` (``""``: the paper's, ``"+covrl"``: the project's) scores below the paper's
    mean awareness: its scores beside the best baseline's, where in the episode the
    difference lies (cells above 0.9, revisit interval), whether training had stopped
    improving, and what its reward paid."""
    lines = []
    for config in tasks_of(groups):
        methods, printed = groups[config], paper.get(config)
        method = better_algorithm(methods, recipe)
        if printed is None or method is None:
            continue
        runs = methods[method]
        z = statistics.fmean(pooled(runs, "mean_awareness"))
        if z >= float(printed["mean_awareness"]):
            continue
        _, best_z, best = anchors(methods)

        def mean(key, of=runs):
            return statistics.fmean(pooled(of, key))

        text = (f"- **{fmt_config(config)}**: {label(method)} {z:.3f} (ξ "
                f"{mean('connectivity_score'):.1f}) against the paper's "
                f"{float(printed['mean_awareness']):.3f} (ξ "
                f"{float(printed['connectivity_score']):.1f}) and {best}'s {best_z:.3f}. At the "
                f"end {mean('cells_above_0.9'):.0%} of the cells are above Z = 0.9 ({best}: "
                f"{mean('cells_above_0.9', methods[best]):.0%}) and a cell waits "
                f"{mean('revisit_interval'):.0f} steps for its next visit ({best}: "
                f"{mean('revisit_interval', methods[best]):.0f}).")
        trend = training_trend(runs)
        if trend is not None:
            before, last = trend
            verdict = "still rising" if last - before > 0.01 else "flat"
            text += (f" Training mean Z over the last 10 iterations {last:.3f} against "
                     f"{before:.3f} over the 10 before: {verdict}.")
        shares = reward_shares(runs)
        if shares:
            top = max(shares, key=shares.get)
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
    lines = ["# All configurations at once", "",
             "Mean awareness normalised per configuration: random = 0, the best non-learned "
             "baseline of that configuration = 1; ξ as it is (0–100). One score per training "
             "seed and configuration (a baseline: one per configuration). Intervals: 95% "
             f"stratified bootstrap over seeds ({REPS} replications, `rliable`). Over the "
             f"{len(tasks)} configurations: " + "; ".join(map(fmt_config, tasks)) + ". "
             "Generated by `covrl-report`.", "", "## Per configuration", "",
             *row_table(groups, paper), ""]
    notes = [(name, recipe, shortfall_notes(groups, paper, recipe))
             for name, recipe in [(f"recipe={recipe_name(r)}", r) for r in PROJECT_RECIPES]
             + [("recipe=paper", "")]]
    if any(recipe_notes for *_, recipe_notes in notes):
        lines += ["## Where the paper's mean awareness is not met", "",
                  "Measured for each such configuration and recipe, on the recipe's better "
                  "algorithm: the evaluation's end state beside the best baseline's, the "
                  "training curve's last 20 iterations, and the reward terms of the last "
                  "training iteration (shares of their summed magnitudes).", ""]
        for name, recipe, recipe_notes in notes:
            if recipe_notes:
                measured = sum(better_algorithm(groups[c], recipe) is not None for c in tasks)
                lines += [f"### {name}: {len(recipe_notes)} of the {measured} rows it has runs "
                          "in below the paper", "", *recipe_notes, ""]
    if found is None:
        return "\n".join([*lines, "(No aggregate statistics: they need the `stats` extra, "
                          "`pip install 'covrl[stats]'`, and two methods with runs in every "
                          "configuration.)", ""])
    awareness, (z_point, z_ci), (xi_point, xi_ci), _, (p_point, p_ci) = found
    lines += ["## Interquartile mean", "",
              "| method | seeds × configurations | IQM of normalised mean Z | IQM of ξ |",
              "|---|---|---|---|"]
    for method, scores in awareness.items():
        lines.append(f"| {label(method)} | {scores.shape[0]} × {scores.shape[1]} | "
                     f"{fmt_interval(z_point[method], z_ci[method])} | "
                     f"{fmt_interval(xi_point[method], xi_ci[method], 1)} |")
    lines += ["", "## Probability of improvement (normalised mean Z)", "",
              "| X | Y | P(X > Y) |", "|---|---|---|"]
    for pair in p_point:
        x, y = pair.split(",")
        lines.append(f"| {label(x)} | {label(y)} | {fmt_interval(p_point[pair], p_ci[pair], 2)} |")
    return "\n".join([*lines, ""])


def aggregate_figure(found) -> Figure | None:
    """IQM with intervals, performance profiles and probabilities of improvement, from what
    :func:`estimates` returned."""
    if found is None:
        return None
    awareness, (z_point, z_ci), _, (profile, profile_ci), (p_point, p_ci) = found
    fig = Figure(figsize=(13.5, 3.8), layout="constrained")
    iqm_ax, profile_ax, p_ax = fig.subplots(1, 3)
    names = list(awareness)

    def colour(method: str) -> str:
        return COLOURS.get(method, "tab:gray")

    for i, method in enumerate(names):
        lo, hi = np.ravel(z_ci[method])[:2]
        point = float(np.ravel(z_point[method])[0])
        iqm_ax.errorbar(point, i, xerr=[[point - lo], [hi - point]], fmt="o",
                        color=colour(method), capsize=4)
    iqm_ax.set_yticks(range(len(names)), [label(m) for m in names])
    iqm_ax.axvline(1.0, color="black", lw=0.8, ls=":")
    iqm_ax.set_xlabel("IQM of normalised mean Z (95% CI)")
    iqm_ax.grid(alpha=0.3)
    for method in names:
        profile_ax.plot(TAUS, profile[method], color=colour(method), label=label(method))
        lo, hi = profile_ci[method]
        profile_ax.fill_between(TAUS, lo, hi, color=colour(method), alpha=0.2, lw=0)
    profile_ax.set_xlabel("normalised mean Z threshold τ")
    profile_ax.set_ylabel("fraction of runs with score > τ")
    profile_ax.legend(fontsize=7)
    profile_ax.grid(alpha=0.3)
    pairs = list(p_point)
    for i, pair in enumerate(pairs):
        lo, hi = np.ravel(p_ci[pair])[:2]
        point = float(p_point[pair])
        p_ax.errorbar(point, i, xerr=[[point - lo], [hi - point]], fmt="o", color="tab:blue",
                      capsize=4)
    p_ax.set_yticks(range(len(pairs)), [" > ".join(map(label, p.split(","))) for p in pairs],
                    fontsize=7)
    p_ax.axvline(0.5, color="black", lw=0.8, ls=":")
    p_ax.set_xlim(0, 1)
    p_ax.set_xlabel("P(X > Y) (95% CI)")
    p_ax.grid(alpha=0.3)
    fig.suptitle("All configurations: interquartile mean, performance profiles, probability "
                 "of improvement", fontsize=10)
    return fig

