"""The report's figures (section IV's Figs. 4-6, agents that fail, the aggregate's estimates)
and the rollout GIFs: copied thinned, or cut into a strip of frames.

A figure whose inputs are missing is None (the report skips it with a note). Each frozen
method has one colour in every figure: its place in the stable order of every (recipe,
algorithm) the recipes allow (:func:`covrl.analysis.methods.palette_index`); a custom method
takes the next free colours, a baseline grey.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from covrl.analysis.methods import Method, palette_index
from covrl.analysis.runs import PRESET, Config, Groups, Run, failure_step_of, read_curve
from covrl.analysis.scenarios import group_failures
from covrl.analysis.stats import TAUS, best_baseline, pooled_mean
from covrl.analysis.tables import fmt_config, label
from covrl.atomic import write_atomic

FIG4_CONFIG = PRESET
FIG5_CONFIGS = ((4, 5.0, 15.0), (4, 7.0, 15.0), (6, 5.0, 15.0))
FIG6_CONFIGS = ((2, 5.0, 15.0), (4, 5.0, 15.0), (6, 5.0, 15.0))
STEP_SECONDS = 0.1  # section IV: each step lasts 0.1 s
AWARENESS_CMAP = "Blues"  # as covrl.envs.render, not imported from there: it loads torchrl
_TAB20 = colormaps["tab20"].colors
BASELINE_COLOUR = _TAB20[14]  # tab:gray, kept for the baselines
_TAB20B = colormaps["tab20b"].colors  # five hues, four shades each
# the strong colours of tab20, then their light pairs, without the baselines' grey, then the
# darkest and the middle shade of tab20b's hues: one colour for each frozen (recipe, algorithm)
PALETTE = tuple(c for c in (*_TAB20[0::2], *_TAB20[1::2]) if c not in _TAB20[14:16]) + (
    *_TAB20B[0::4], *_TAB20B[2::4])


def colours(methods: Iterable[Method | str]) -> dict:
    """``method -> colour`` for every method (a string key, as the aggregate's best baseline,
    is grey)."""
    methods = set(methods)
    fixed = {m: palette_index(m) for m in methods if isinstance(m, Method)}
    taken = {i for i in fixed.values() if i is not None}
    free = (i for i in range(len(PALETTE) * 2) if i not in taken)
    out = {}
    for m in sorted((m for m in methods if isinstance(m, Method)), key=lambda m: m.rank):
        if not m.trained:
            out[m] = BASELINE_COLOUR
        else:
            index = fixed[m] if fixed[m] is not None else next(free)
            out[m] = PALETTE[index % len(PALETTE)]
    return {**{m: BASELINE_COLOUR for m in methods if isinstance(m, str)}, **out}


def trained_of(methods: dict[Method, list[Run]]) -> dict[Method, list[Run]]:
    return {m: rs for m, rs in methods.items() if m.trained}


def fig4_reward(groups: Groups) -> Figure | None:
    """Mean episode reward per agent against training episode, one line per trained method
    (mean over seeds, band min-max over seeds), for N = 4, sigma = 5, R = 15 if trained."""
    trained = {c: trained_of(ms) for c, ms in groups.items()}
    trained = {c: ms for c, ms in trained.items() if ms}
    if not trained:
        return None
    config = FIG4_CONFIG if FIG4_CONFIG in trained else max(
        trained, key=lambda c: (c[0] == FIG4_CONFIG[0], sum(map(len, trained[c].values()))))
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    colour = colours(trained[config])
    drawn = False
    for method, runs in trained[config].items():
        curves = [(read_curve(run), run.max_steps) for run in runs]
        curves = [(s / steps, v) for (s, v), steps in curves if len(s)]
        if not curves:
            continue
        # Seeds of one config log at the same frames; keep the episodes all of them reached.
        common = sorted(set.intersection(*(set(x) for x, _ in curves)))
        values = np.array([[dict(zip(x, v, strict=True))[e] for e in common] for x, v in curves])
        seeds = f"{len(curves)} seed{'s' if len(curves) > 1 else ''}"
        ax.plot(common, values.mean(0), color=colour[method], label=f"{label(method)} ({seeds})")
        if len(curves) > 1:
            ax.fill_between(common, values.min(0), values.max(0), color=colour[method],
                            alpha=0.25, lw=0, label=f"{label(method)} min–max over seeds")
        drawn = True
    if not drawn:
        return None
    ax.set_xlabel("training episode")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("episode reward per agent (mean over agents)")
    ax.set_title(f"Fig. 4: reward during training, {fmt_config(config)}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def representative_run(methods: dict[Method, list[Run]]) -> Run | None:
    """A team to show: the first trained method (in the stable order) with maps, else the
    best baseline; of its runs, the seed with the highest mean awareness."""
    for method in (*trained_of(methods), best_baseline(methods)):
        runs = [r for r in methods.get(method, []) if (r.path / "eval_maps.npz").exists()]
        if runs:
            return max(runs, key=lambda r: r.result["mean_awareness"])
    return None


def run_label(run: Run) -> str:
    seed = "" if run.seed is None else f" seed {run.seed}"
    return f"{label(run.method)}{seed}"


def fig5_awareness_maps(groups: Groups) -> Figure | None:
    """Z of evaluation episode 0's Table I agent after the first and the last step, one row per
    configuration of :data:`FIG5_CONFIGS` that has a run with ``eval_maps.npz``."""
    rows = [(c, run) for c in FIG5_CONFIGS if (run := representative_run(groups.get(c, {})))]
    if not rows:
        return None
    fig = Figure(figsize=(7.2, 3.1 * len(rows) + 0.4), layout="constrained")
    axes = fig.subplots(len(rows), 2, squeeze=False)
    for (config, run), row in zip(rows, axes, strict=True):
        with np.load(run.path / "eval_maps.npz") as maps:
            agent = int(maps["best_agent"][0])
            first, final = maps["z_first"][0, agent], maps["z_final"][0, agent]
        mu = float(run.result["config"]["env"].get("cell_size", 1.0))
        h, w = first.shape
        for ax, z, when in zip(row, (first, final),
                               ("after step 1", f"after step {run.max_steps} (end)"), strict=True):
            image = ax.imshow(z, origin="lower", extent=(0, w * mu, 0, h * mu),
                              cmap=AWARENESS_CMAP, vmin=0.0, vmax=1.0, interpolation="nearest")
            ax.set_title(f"{fmt_config(config)}\n{run_label(run)}, agent {agent}: {when}",
                         fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
    fig.colorbar(image, ax=axes, label="normalised awareness Z", shrink=0.8)
    fig.suptitle("Fig. 5: awareness map of the best-aware agent, evaluation episode 1")
    return fig


def fig6_awareness_over_time(groups: Groups) -> Figure | None:
    """Mean Z of the Table I agent at each step, mean +- 1 std over all evaluation episodes
    (of all seeds), one panel per configuration of :data:`FIG6_CONFIGS` whose results kept
    their curves (``awareness_over_time``)."""
    panels = [c for c in FIG6_CONFIGS if any(run.result.get("awareness_over_time")
                                             for runs in groups.get(c, {}).values()
                                             for run in runs)]
    if not panels:
        return None
    fig = Figure(figsize=(4.2 * len(panels), 3.8), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)[0]
    for ax, config in zip(axes, panels, strict=True):
        methods = groups[config]
        shown = [*trained_of(methods), best_baseline(methods)]
        colour = colours(m for m in shown if m is not None)
        for method in shown:
            curves = [c for run in methods.get(method, [])
                      for c in run.result.get("awareness_over_time", [])]
            if not curves:
                continue
            length = min(map(len, curves))
            z = np.array([c[:length] for c in curves])
            mean, std = z.mean(0), z.std(0)
            steps = np.arange(1, length + 1)
            ax.plot(steps, mean, color=colour[method], label=f"{label(method)} (n = {len(z)})")
            ax.fill_between(steps, mean - std, mean + std, color=colour[method], alpha=0.2, lw=0)
        ax.set_title(fmt_config(config), fontsize=10)
        ax.set_xlabel(f"time step k ({STEP_SECONDS:g} s per step)")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, title="line: mean; band: ± 1 std", title_fontsize=7)
    axes[0].set_ylabel("mean normalised awareness Z of the best agent")
    fig.suptitle("Fig. 6: awareness over time over the evaluation episodes")
    return fig


def fig_robustness(failing: Sequence[Run], groups: Groups) -> Figure | None:
    """Mean Z of the Table I agent over time with 0, 1, 2 ... agents failing, one panel per
    method, for the first configuration with failing runs that kept their curves."""
    by_config = group_failures(failing, groups)
    for config in sorted(by_config):
        methods = [m for m in sorted(by_config[config]) if m.baseline != "random"]
        curves = {m: {k: [c for run in runs for c in run.result.get("awareness_over_time", [])]
                      for k, runs in sorted(by_config[config][m].items())} for m in methods}
        methods = [m for m in methods if all(curves[m].values())]
        if methods:
            break
    else:
        return None
    step = failure_step_of(next(r for r in failing if r.config == config))
    fig = Figure(figsize=(3.4 * len(methods), 3.4), layout="constrained")
    axes = fig.subplots(1, len(methods), squeeze=False, sharey=True)[0]
    for ax, method in zip(axes, methods, strict=True):
        for k, runs in curves[method].items():
            length = min(map(len, runs))
            mean = np.array([c[:length] for c in runs]).mean(0)
            ax.plot(np.arange(1, length + 1), mean, label=f"{k} failing (n = {len(runs)})")
        ax.axvline(step, color="black", lw=0.8, ls=":")
        ax.set_title(label(method), fontsize=8)
        ax.set_xlabel("time step k")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("mean Z of the best working agent")
    fig.suptitle(f"Agents failing at step {step}: {fmt_config(config)}", fontsize=10)
    return fig


def aggregate_figure(found) -> Figure | None:
    """IQM with intervals, performance profiles and probabilities of improvement, from what
    :func:`covrl.analysis.aggregate.estimates` returned."""
    if found is None:
        return None
    awareness, (z_point, z_ci), _, (profile, profile_ci), (p_point, p_ci) = found
    fig = Figure(figsize=(13.5, 3.8), layout="constrained")
    iqm_ax, profile_ax, p_ax = fig.subplots(1, 3)
    names = list(awareness)
    colour = colours(names)

    def name(key) -> str:
        return key if isinstance(key, str) else label(key)

    for i, method in enumerate(names):
        lo, hi = np.ravel(z_ci[method])[:2]
        point = float(np.ravel(z_point[method])[0])
        iqm_ax.errorbar(point, i, xerr=[[point - lo], [hi - point]], fmt="o",
                        color=colour[method], capsize=4)
    iqm_ax.set_yticks(range(len(names)), [name(m) for m in names], fontsize=7)
    iqm_ax.axvline(1.0, color="black", lw=0.8, ls=":")
    iqm_ax.set_xlabel("IQM of normalised mean Z (95% CI)")
    iqm_ax.grid(alpha=0.3)
    for method in names:
        profile_ax.plot(TAUS, profile[method], color=colour[method], label=name(method))
        lo, hi = profile_ci[method]
        profile_ax.fill_between(TAUS, lo, hi, color=colour[method], alpha=0.2, lw=0)
    profile_ax.set_xlabel("normalised mean Z threshold τ")
    profile_ax.set_ylabel("fraction of runs with score > τ")
    profile_ax.legend(fontsize=6)
    profile_ax.grid(alpha=0.3)
    pairs = list(p_point)
    for i, pair in enumerate(pairs):
        lo, hi = np.ravel(p_ci[pair])[:2]
        point = float(p_point[pair])
        p_ax.errorbar(point, i, xerr=[[point - lo], [hi - point]], fmt="o", color="tab:blue",
                      capsize=4)
    p_ax.set_yticks(range(len(pairs)), [" > ".join(map(name, p)) for p in pairs], fontsize=6)
    p_ax.axvline(0.5, color="black", lw=0.8, ls=":")
    p_ax.set_xlim(0, 1)
    p_ax.set_xlabel("P(X > Y) (95% CI)")
    p_ax.grid(alpha=0.3)
    fig.suptitle("All configurations: interquartile mean, performance profiles, probability "
                 "of improvement", fontsize=10)
    return fig


def save_figure(fig: Figure, path: Path) -> None:
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def gif_name(run: Run) -> str:
    n, sigma, comm = run.config
    seed = "" if run.seed is None else f"_seed{run.seed}"
    method = run.method.baseline or f"{run.method.recipe}_{run.method.algo}"
    return f"{method}_N{n}_sigma{sigma:g}_R{comm:g}{seed}.gif"


def thin_gif(src: Path, dst: Path, every: int) -> None:
    """Copy a GIF keeping every ``every``-th frame, each shown ``every`` times as long: the
    same rollout at a fraction of the size, for a committed report."""
    import imageio.v3 as iio

    if every == 1:
        shutil.copyfile(src, dst)
        return
    duration = iio.immeta(src).get("duration", 100) * every
    frames = iio.imread(src, index=None)[::every]
    iio.imwrite(dst, frames, extension=".gif", plugin="pillow", duration=duration, loop=0)


def best_rollout(methods: dict[Method, list[Run]]) -> Run | None:
    """The run with a ``rollout.gif`` of the trained method with the highest mean awareness
    (its best seed)."""
    trained = trained_of(methods)
    if not trained:
        return None
    method = max(trained, key=lambda m: pooled_mean(trained[m]))
    runs = [r for r in trained[method] if (r.path / "rollout.gif").exists()]
    return max(runs, key=lambda r: r.result["mean_awareness"]) if runs else None


def copy_gifs(groups: Groups, out: Path, gif_every: int = 1) -> list[Path]:
    """Per configuration, :func:`best_rollout`'s GIF thinned to every ``gif_every``-th
    frame, into ``out / gifs``."""
    written = []
    for config in sorted(groups):
        run = best_rollout(groups[config])
        if run is None:
            continue
        target = out / "gifs" / gif_name(run)
        write_atomic(target, lambda tmp, src=run.path / "rollout.gif":
                     thin_gif(src, tmp, gif_every))
        written.append(target)
    return written


def gif_strip(src: Path, dst: Path, n_frames: int = 5) -> None:
    """``n_frames`` evenly spaced frames of a GIF, first and last included, side by side in
    one PNG: a rollout that fits in a committed report."""
    import imageio.v3 as iio

    frames = iio.imread(src, index=None)
    pick = np.linspace(0, len(frames) - 1, min(n_frames, len(frames))).round().astype(int)
    iio.imwrite(dst, np.concatenate([frames[i][..., :3] for i in pick], axis=1),
                extension=".png")


def write_strip(groups: Groups, out: Path) -> list[Path]:
    """``rollout_strip.png`` of the paper preset's best rollout (else the first config's)."""
    config: Config
    for config in sorted(groups, key=lambda c: (c != PRESET, c)):
        run = best_rollout(groups[config])
        if run is not None:
            target = out / "rollout_strip.png"
            write_atomic(target, lambda tmp, src=run.path / "rollout.gif": gif_strip(src, tmp))
            return [target]
    return []
