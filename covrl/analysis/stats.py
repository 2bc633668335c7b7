"""Means and intervals over runs, and rliable's bootstrap estimates.

Confidence intervals: ``mean +- h``, the two-sided 95% t-interval, ``h = t(0.975, n - 1) s /
sqrt(n)`` with ``s`` the sample standard deviation of n values. For a learned method with two
training seeds or more the values are the seeds' means over their evaluation episodes (the seed
is the unit of replication: episodes of one trained policy are not independent replications of
the training); for one seed, and for a baseline (deterministic given the evaluation seed),
they are the evaluation episodes. SciPy is not a dependency, so ``t`` comes from a table for
df <= 30 (exact to 1e-6) and, beyond, from the Cornish-Fisher expansion of the t quantile around
the normal one (Abramowitz & Stegun 26.7.5; error < 1e-8 for df > 30). With n = 1 there is no
interval (nan).

The aggregate's estimators are those of Agarwal et al., "Deep RL at the Edge of the Statistical
Precipice" (NeurIPS 2021), as the ``rliable`` package implements them (the ``stats`` extra).
"""

from __future__ import annotations

import math
import statistics
import warnings
from collections.abc import Iterable, Sequence

import numpy as np

from covrl.analysis.methods import Method
from covrl.analysis.runs import Run

T_975 = (12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004,
         2.262157, 2.228139, 2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905,
         2.109816, 2.100922, 2.093024, 2.085963, 2.079614, 2.073873, 2.068658, 2.063899,
         2.059539, 2.055529, 2.051831, 2.048407, 2.045230, 2.042272)  # t(0.975, df), df = 1..30
REPS = 2000  # bootstrap replications (rliable's default for profiles; intervals vary < 0.005)
SEED = 0
TAUS = np.linspace(0.0, 1.5, 31)  # thresholds of the performance profiles (normalised Z)


def t_quantile_975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom."""
    if df < 1:
        raise ValueError(f"df={df} is not allowed: df must be >= 1")
    if df <= len(T_975):
        return T_975[df - 1]
    z = statistics.NormalDist().inv_cdf(0.975)
    return (z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
            + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3)
            + (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / (92160 * df**4))


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """``(mean, half-width of the 95% t-interval)``; the half-width is nan for n < 2."""
    n = len(values)
    mean = statistics.fmean(values)
    if n < 2:
        return mean, math.nan
    return mean, t_quantile_975(n - 1) * statistics.stdev(values) / math.sqrt(n)


def pooled(runs: Iterable[Run], key: str) -> list[float]:
    """The per-episode values of ``key`` over every run (seed), concatenated."""
    return [float(v) for run in runs for v in run.result["per_episode"].get(key, [])]


def pooled_mean(runs: Sequence[Run], key: str = "mean_awareness") -> float:
    """The mean over every episode of every run; -inf for none (never the best)."""
    values = pooled(runs, key)
    return statistics.fmean(values) if values else -math.inf


def run_score(run: Run, key: str) -> float:
    """One run's mean over its evaluation episodes."""
    return statistics.fmean(pooled([run], key))


def seed_values(runs: Sequence[Run], key: str) -> tuple[list[float], bool]:
    """The values a cell's interval is over, and whether they are seeds: each run's mean
    over its episodes where there are two runs or more, else the episodes."""
    if len(runs) >= 2:
        return [run_score(r, key) for r in runs if pooled([r], key)], True
    return pooled(runs, key), False


def episode_sd(runs: Sequence[Run], key: str) -> float:
    """The standard deviation over one run's evaluation episodes, averaged over the runs."""
    sds = [statistics.stdev(v) for v in (pooled([r], key) for r in runs) if len(v) >= 2]
    return statistics.fmean(sds) if sds else math.nan


def best_baseline(methods: dict[Method, list[Run]], exclude: Sequence[str] = ()) -> Method | None:
    """The baseline (less those named in ``exclude``) with the highest mean awareness among
    ``methods``; a trained team or an upper reference is never one. Ties go to the first in
    the stable order."""
    names = [m for m in methods if not m.trained and not m.reference
             and m.baseline not in exclude]
    return max(sorted(names), key=lambda m: pooled_mean(methods[m]), default=None)


def baseline_named(methods: dict[Method, list[Run]], name: str) -> Method | None:
    return next((m for m in methods if m.baseline == name), None)


def bootstrap_estimates(scores: dict, xi: dict, pairs: Sequence[tuple], reps: int = REPS):
    """rliable's ``(iqm of scores, iqm of xi, profiles, probabilities of improvement)``, each
    ``(points, intervals)``, for ``method -> [runs, tasks]`` matrices (the improvements keyed
    by the pairs ``(X, Y)``); None without rliable."""
    try:
        from rliable import library as rly
        from rliable import metrics
    except ImportError:
        return None

    def iqm(matrix):
        return np.array([metrics.aggregate_iqm(matrix)])

    def state():
        # rliable's StratifiedBootstrap draws its indices from numpy's global generator, not
        # from the RandomState it passes on to arch: seed both, or every report differs
        np.random.seed(SEED)
        return np.random.RandomState(SEED)

    with warnings.catch_warnings():  # arch deprecates the RandomState that rliable passes
        warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
        iqm_z = rly.get_interval_estimates(scores, iqm, reps=reps, random_state=state())
        iqm_xi = rly.get_interval_estimates(xi, iqm, reps=reps, random_state=state())
        state()  # create_performance_profile draws from numpy's global generator only
        profiles = rly.create_performance_profile(scores, TAUS, reps=reps)
        improvement = rly.get_interval_estimates(
            {(x, y): [scores[x], scores[y]] for x, y in pairs},
            metrics.probability_of_improvement, reps=reps, random_state=state())
    return iqm_z, iqm_xi, profiles, improvement
