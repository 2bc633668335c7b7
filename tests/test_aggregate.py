"""The aggregate statistics over configurations, on hand-made runs with known scores."""

from pathlib import Path

import numpy as np
import pytest

from covrl import aggregate, report

A, B = (2, 5.0, 5.0), (4, 7.0, 15.0)  # two configurations


def run(method: str, config, z: float, xi: float = 100.0, seed=None, recipe="paper"):
    result = {"method": method, "recipe": recipe,
              "per_episode": {"mean_awareness": [z - 0.01, z + 0.01],
                              "connectivity_score": [xi, xi]},
              "config": {"env": {"n_agents": config[0], "sensing_radius": config[1],
                                 "comm_range": config[2]}, "train": {"seed": seed}}}
    return report.Run(Path(f"/{method}{seed}"), report.run_method(result), config, result)


def groups(ippo_a, mappo_a, ippo_b, mappo_b):
    """random 0.2 / greedy 0.6 on A, random 0.3 / greedy 0.5 / formation 0.7 on B."""
    runs = [run("random", A, 0.2, 30.0), run("greedy", A, 0.6), run("random", B, 0.3, 30.0),
            run("greedy", B, 0.5), run("formation", B, 0.7, 99.0)]
    for method, config, scores in (("ippo", A, ippo_a), ("mappo", A, mappo_a),
                                   ("ippo", B, ippo_b), ("mappo", B, mappo_b)):
        runs += [run(method, config, z, 90.0 + s, seed=s) for s, z in enumerate(scores)]
    return report.group_runs(runs)


def test_scores_are_normalised_random_0_best_baseline_1_per_configuration():
    g = groups([0.4, 0.6, 0.8], [0.5, 0.5, 0.5], [0.5, 0.7, 0.3], [0.6, 0.6, 0.6])
    scores = aggregate.score_matrices(g, "mean_awareness")
    np.testing.assert_allclose(scores["ippo"], [[0.5, 0.5], [1.0, 1.0], [1.5, 0.0]])
    np.testing.assert_allclose(scores[aggregate.BEST], [[1.0, 1.0]])  # greedy on A, formation B
    xi = aggregate.score_matrices(g, "connectivity_score")
    np.testing.assert_allclose(xi["mappo"], [[90, 90], [91, 91], [92, 92]])
    np.testing.assert_allclose(xi[aggregate.BEST], [[100.0, 99.0]])


def test_iqm_and_probability_of_improvement_hand_computed(monkeypatch):
    pytest.importorskip("rliable")
    monkeypatch.setattr(aggregate, "REPS", 200)  # the point estimates do not depend on it
    # MAPPO beats IPPO on every seed pair of both configurations: P(MAPPO > IPPO) = 1
    g = groups([0.3, 0.35, 0.4], [0.5, 0.55, 0.6], [0.35, 0.4, 0.45], [0.6, 0.65, 0.7])
    scores, (iqm, iqm_ci), _, _, (p, p_ci) = aggregate.estimates(g)
    assert p["mappo,ippo"] == pytest.approx(1.0)
    assert p["ippo,best baseline"] == pytest.approx(0.0)
    # IQM of MAPPO's six normalised scores 0.75 0.875 1.0 | 0.75 0.875 1.0: the middle half
    assert iqm["mappo"][0] == pytest.approx(np.mean([0.75, 0.875, 0.875, 1.0]), abs=1e-6)
    lo, hi = np.ravel(iqm_ci["mappo"])
    assert lo <= iqm["mappo"][0] <= hi


def test_the_row_table_counts_the_rows_a_recipe_wins():
    g = groups([0.7, 0.7], [0.5, 0.5], [0.6, 0.6], [0.65, 0.65])
    for config in (A, B):  # the same numbers again as recipe=covrl runs
        g[config]["ippo+covrl"] = [run("ippo", config, z, 100.0, s, "covrl")
                                   for s, z in enumerate([0.7, 0.7] if config == A else [0.6])]
    lines = aggregate.row_table(g, {A: {"mean_awareness": "0.65", "connectivity_score": "90"}})
    text = "\n".join(lines)
    assert "| 2 | 5 | 5 | 0.650 / 90.0 | 0.600 / 100.0 (greedy) | 0.700 / 90.5 (IPPO, 2 seeds) |" \
        in text
    assert "≥ the best baseline in 1 of 2 rows, ≥ the paper in 1 of 2, ξ ≥ 99 in 2 of 2" in text


def test_a_row_below_the_paper_gets_a_measured_note(tmp_path):
    g = groups([0.4, 0.4], [0.5, 0.5], [0.6, 0.6], [0.65, 0.65])
    # a run from before the awareness term: the five terms of eq. (8) only
    terms = ",".join(f"reward_terms/{t}" for t in aggregate.REWARD_TERMS[:5])
    for s, r in enumerate(g[A]["mappo"]):
        folder = tmp_path / f"mappo{s}"
        folder.mkdir()
        rows = [f"{5000 * (i + 1)},{0.3 + 0.0005 * i},60,30,5,-5,0" for i in range(25)]
        (folder / "scalars.csv").write_text(f"frames,awareness/mean_Z,{terms}\n"
                                            + "\n".join(rows) + "\n")
        r.result["per_episode"].update({"cells_above_0.9": [0.5, 0.5],
                                        "revisit_interval": [30.0, 30.0]})
        g[A]["mappo"][s] = report.Run(folder, r.method, r.config, r.result)
    for name in ("greedy", "random"):
        g[A][name][0].result["per_episode"].update({"cells_above_0.9": [0.7, 0.7],
                                                    "revisit_interval": [10.0, 10.0]})
    paper = {A: {"mean_awareness": "0.8", "connectivity_score": "95"},
             B: {"mean_awareness": "0.5", "connectivity_score": "95"}}  # B beats the paper
    assert aggregate.shortfall_notes(g, paper, "+covrl") == []  # no recipe=covrl run
    notes = aggregate.shortfall_notes(g, paper, "")
    assert len(notes) == 1 and notes[0].startswith("- **N = 2, σ = 5 m, R = 5 m**: MAPPO 0.500")
    assert "50% of the cells are above Z = 0.9 (greedy: 70%)" in notes[0]
    assert "waits 30 steps for its next visit (greedy: 10)" in notes[0]
    assert "0.310 against 0.305 over the 10 before: flat" in notes[0]
    assert "60% awareness_gain (exploration 30%, connectivity 5%, boundary 5%" in notes[0]
    assert "awareness 0%" not in notes[0]  # a term the run never logged is not listed


def test_each_recipe_is_compared_with_each_earlier_one_and_with_the_best_baseline():
    pairs = aggregate.comparisons({*report.LEARNED, aggregate.BEST})
    assert len(pairs) == len(set(pairs)) == 5 + 20 + 10  # MAPPO-IPPO, recipe pairs, vs best
    assert {("ippo+shared", "ippo"), ("mappo+covrl", "mappo"), ("ippo+covrl", "ippo+shared"),
            ("mappo+covrl", aggregate.BEST), ("ippo+covrl", "ippo+covrl_wide"),
            ("ippo+covrl", "ippo+covrl_local"),
            ("mappo+covrl_local", "mappo+covrl_wide")} <= set(pairs)
    assert ("ippo+shared", "ippo+covrl") not in pairs  # a later recipe is always X
    assert aggregate.comparisons({"ippo", "ippo+covrl"}) == [("ippo+covrl", "ippo")]
