"""The aggregate statistics over configurations, on hand-made runs with known scores."""

import json
from pathlib import Path

import numpy as np
import pytest

from covrl.analysis import aggregate
from covrl.analysis.methods import method_of
from covrl.analysis.recipes import frozen_recipes
from covrl.analysis.runs import Run, group_runs

A, B = (2, 5.0, 5.0), (4, 7.0, 15.0)  # two configurations


def run(method: str, config, z: float, xi: float = 100.0, seed=None, recipe="paper",
        folder=None) -> Run:
    """A run of ``method`` (an algorithm of ``recipe``, or a baseline) scoring ``z +- 0.01``."""
    env = {"n_agents": config[0], "sensing_radius": config[1], "comm_range": config[2]}
    if method in ("ippo", "mappo"):
        sections = next(r for r in frozen_recipes() if r.name == recipe).sections
        cfg = {**json.loads(json.dumps(sections)), "algo": {"name": method}}
        cfg["env"].update(env)
        cfg["train"]["seed"] = seed
    else:
        cfg = {"env": env, "baseline": {"name": method}}
    result = {"per_episode": {"mean_awareness": [z - 0.01, z + 0.01],
                              "connectivity_score": [xi, xi]}, "config": cfg}
    return Run(folder or Path(f"/{method}{recipe}{seed}"), method_of(result), config, result)


def groups(ippo_a, mappo_a, ippo_b, mappo_b, recipe="paper", extra=()):
    """random 0.2 / greedy 0.6 on A, random 0.3 / greedy 0.5 / formation 0.7 on B."""
    runs = [run("random", A, 0.2, 30.0), run("greedy", A, 0.6), run("random", B, 0.3, 30.0),
            run("greedy", B, 0.5), run("formation", B, 0.7, 99.0), *extra]
    for method, config, scores in (("ippo", A, ippo_a), ("mappo", A, mappo_a),
                                   ("ippo", B, ippo_b), ("mappo", B, mappo_b)):
        runs += [run(method, config, z, 90.0 + s, seed=s, recipe=recipe)
                 for s, z in enumerate(scores)]
    return group_runs(runs)


def by_label(matrices):
    return {aggregate.name(m): s for m, s in matrices.items()}


def test_scores_are_normalised_random_0_best_baseline_1_per_configuration():
    g = groups([0.4, 0.6, 0.8], [0.5, 0.5, 0.5], [0.5, 0.7, 0.3], [0.6, 0.6, 0.6])
    scores = by_label(aggregate.score_matrices(g, "mean_awareness"))
    np.testing.assert_allclose(scores["paper IPPO"], [[0.5, 0.5], [1.0, 1.0], [1.5, 0.0]])
    np.testing.assert_allclose(scores[aggregate.BEST], [[1.0, 1.0]])  # greedy on A, formation B
    xi = by_label(aggregate.score_matrices(g, "connectivity_score"))
    np.testing.assert_allclose(xi["paper MAPPO"], [[90, 90], [91, 91], [92, 92]])
    np.testing.assert_allclose(xi[aggregate.BEST], [[100.0, 99.0]])


def test_iqm_and_probability_of_improvement_hand_computed():
    pytest.importorskip("rliable")
    # MAPPO beats IPPO on every seed pair of both configurations: P(MAPPO > IPPO) = 1
    g = groups([0.3, 0.35, 0.4], [0.5, 0.55, 0.6], [0.35, 0.4, 0.45], [0.6, 0.65, 0.7])
    scores, (iqm, iqm_ci), _, _, (p, p_ci) = aggregate.estimates(g)
    p = {tuple(map(aggregate.name, pair)): v for pair, v in p.items()}
    assert p[("paper MAPPO", "paper IPPO")] == pytest.approx(1.0)
    assert p[("paper IPPO", aggregate.BEST)] == pytest.approx(0.0)
    mappo = next(m for m in iqm if aggregate.name(m) == "paper MAPPO")
    # IQM of MAPPO's six normalised scores 0.75 0.875 1.0 | 0.75 0.875 1.0: the middle half
    assert iqm[mappo][0] == pytest.approx(np.mean([0.75, 0.875, 0.875, 1.0]), abs=1e-6)
    lo, hi = np.ravel(iqm_ci[mappo])
    assert lo <= iqm[mappo][0] <= hi


def test_the_row_table_counts_the_rows_a_family_wins():
    tree = [run("mappo", A, 0.7, 100.0, s, "tree_residual_mappo_v1") for s in (0, 1)]
    tree += [run("ippo", B, 0.6, 100.0, 0, "tree_residual_ippo_v1")]
    g = groups([0.7, 0.7], [0.5, 0.5], [0.6, 0.6], [0.65, 0.65], extra=tree)
    text = "\n".join(aggregate.row_table(
        g, {A: {"mean_awareness": "0.65", "connectivity_score": "90"}}))
    assert ("| 2 | 5 | 5 | 0.650 / 90.0 | 0.600 / 100.0 (greedy) | 0.700 / 90.5 (paper IPPO, "
            "2 seeds) | 0.700 / 100.0 (tree_residual_mappo_v1 MAPPO, 2 seeds) |") in text
    assert ("tree_residual_ippo_v1 / tree_residual_mappo_v1 (better algorithm, mean over "
            "seeds): mean awareness ≥ the best baseline in 1 of 2 rows, ≥ the paper in 1 of 2, "
            "ξ ≥ 99 in 2 of 2.") in text


def test_a_row_below_the_paper_gets_a_measured_note(tmp_path):
    g = groups([0.4, 0.4], [0.5, 0.5], [0.6, 0.6], [0.65, 0.65])
    mappo = next(m for m in g[A] if aggregate.name(m) == "paper MAPPO")
    # a run from before the awareness term: the five terms of eq. (8) only, as logged
    terms = ",".join(f"reward_terms/{t}" for t in ("awareness_gain", "exploration",
                                                    "connectivity", "boundary", "collision"))
    for s, r in enumerate(g[A][mappo]):
        folder = tmp_path / f"mappo{s}"
        folder.mkdir()
        rows = [f"{5000 * (i + 1)},{0.3 + 0.0005 * i},60,30,5,-5,0" for i in range(25)]
        (folder / "scalars.csv").write_text(f"frames,awareness/mean_Z,{terms}\n"
                                            + "\n".join(rows) + "\n")
        r.result["per_episode"].update({"cells_above_0.9": [0.5, 0.5],
                                        "revisit_interval": [30.0, 30.0]})
        g[A][mappo][s] = Run(folder, r.method, r.config, r.result)
    for method in g[A]:
        if not method.trained:
            g[A][method][0].result["per_episode"].update({"cells_above_0.9": [0.7, 0.7],
                                                          "revisit_interval": [10.0, 10.0]})
    paper = {A: {"mean_awareness": "0.8", "connectivity_score": "95"},
             B: {"mean_awareness": "0.5", "connectivity_score": "95"}}  # B beats the paper
    assert aggregate.shortfall_notes(g, paper, "tree_residual_ippo_v1") == []  # no such run
    notes = aggregate.shortfall_notes(g, paper, "paper")
    assert len(notes) == 1
    assert notes[0].startswith("- **N = 2, σ = 5 m, R = 5 m**: paper MAPPO 0.500")
    assert "50% of the cells are above Z = 0.9 (greedy: 70%)" in notes[0]
    assert "waits 30 steps for its next visit (greedy: 10)" in notes[0]
    assert "0.310 against 0.305 over the 10 before: flat" in notes[0]
    # the terms the run logged, largest share first, ties by name
    assert ("60% awareness_gain (exploration 30%, boundary 5%, connectivity 5%, collision 0%)"
            in notes[0])
    assert "overlap" not in notes[0]  # a term the run never logged is not listed


def test_families_are_compared_within_and_with_each_earlier_one_and_the_best_baseline():
    names = [("paper", "ippo"), ("paper", "mappo"), ("shield_shared_v1", "ippo"),
             ("shield_shared_v1", "mappo"), ("tree_residual_ippo_v1", "ippo"),
             ("tree_residual_mappo_v1", "mappo")]
    methods = {run(a, A, 0.5, recipe=r).method for r, a in names}
    pairs = [tuple(map(aggregate.name, p)) for p in aggregate.comparisons({*methods,
                                                                           aggregate.BEST})]
    assert pairs[:3] == [("paper MAPPO", "paper IPPO"),
                         ("shield_shared_v1 MAPPO", "shield_shared_v1 IPPO"),
                         ("tree_residual_mappo_v1 MAPPO", "tree_residual_ippo_v1 IPPO")]
    assert ("tree_residual_mappo_v1 MAPPO", "shield_shared_v1 MAPPO") in pairs
    assert ("tree_residual_ippo_v1 IPPO", "paper IPPO") in pairs
    assert ("shield_shared_v1 IPPO", "tree_residual_ippo_v1 IPPO") not in pairs  # later is X
    assert pairs[-6:] == [(m, aggregate.BEST) for m in (
        "tree_residual_ippo_v1 IPPO", "tree_residual_mappo_v1 MAPPO", "shield_shared_v1 IPPO",
        "shield_shared_v1 MAPPO", "paper IPPO", "paper MAPPO")]
    assert len(pairs) == len(set(pairs)) == 3 + 6 + 6


def test_a_baseline_alone_gets_its_iqm_over_the_configurations_it_has_runs_in():
    # greedy: 1 on A ((0.6 - 0.2) / (0.6 - 0.2)), 0.5 on B ((0.5 - 0.3) / (0.7 - 0.3)); random
    # 0 on both; formation has no run on A, so no IQM. With two scores IQM is their mean.
    g = groups([0.4, 0.6, 0.8], [0.5, 0.5, 0.5], [0.5, 0.7, 0.3], [0.6, 0.6, 0.6])
    alone = by_label(aggregate.baseline_iqms(g, "mean_awareness"))
    assert alone == pytest.approx({"greedy (baseline)": 0.75, "random (baseline)": 0.0})
    xi = by_label(aggregate.baseline_iqms(g, "connectivity_score"))
    assert xi == pytest.approx({"greedy (baseline)": 100.0, "random (baseline)": 30.0})
