"""Naming a run from its resolved config: baseline or trained, which frozen recipe, and its
ingredients; the committed runs' old recipe names map to the frozen ones."""

import json
from pathlib import Path

import pytest

from covrl.analysis.methods import match_recipe, method_of, unmatched_note

RUNS = Path(__file__).parents[2] / "docs" / "results" / "runs"


def test_a_run_of_each_recipe_matches_it_whatever_its_task(recipe_config):
    for recipe, algo in (("paper", "ippo"), ("paper", "mappo"), ("shield_shared_v1", "mappo"),
                         ("formation_residual_v1", "ippo"), ("local_residual_v1", "mappo"),
                         ("local_residual_wide_v1", "ippo"), ("tree_residual_ippo_v1", "ippo"),
                         ("tree_residual_mappo_v1", "mappo")):
        config = recipe_config(recipe, algo)
        config["env"].update(n_agents=7, sensing_radius=6, comm_range=8.0, grid_size=[20, 20],
                             obstacles="warehouse", compile=False)
        config["train"].update(seed=4, checkpoint_every=1)
        config["device"] = "cuda"
        assert match_recipe(config).recipe == recipe, (recipe, algo)


def test_a_changed_key_a_wrong_algorithm_or_a_removed_option_matches_no_recipe(recipe_config):
    config = recipe_config("local_residual_v1", "mappo")
    config["train"]["lr"] = 0.0003
    match = match_recipe(config)
    assert match.recipe is None and match.nearest == "local_residual_v1"
    assert match.why == "train.lr: 0.0003, recipe 0.001"
    pinned = recipe_config("tree_residual_ippo_v1", "mappo")  # an IPPO recipe run with MAPPO
    assert match_recipe(pinned).recipe is None
    removed = recipe_config("shield_shared_v1", "ippo")
    removed["model"]["agent_index"] = 8
    assert match_recipe(removed).why == "uses an option being removed, model.agent_index=8"
    removed = recipe_config("shield_shared_v1", "ippo")
    removed["env"]["reward"] = "team"
    assert match_recipe(removed).why == "uses an option being removed, env.reward=team"


def test_normalisations_of_keys_that_do_not_change_what_a_run_is(recipe_config):
    ippo = recipe_config("local_residual_v1", "ippo")
    ippo["model"]["critic_state"] = True  # read by MAPPO only
    assert match_recipe(ippo).recipe == "local_residual_v1"
    renamed = recipe_config("paper", "ippo")
    renamed["train"]["critic_only_iterations"] = renamed["train"].pop(
        "warm_start_critic_iterations", 5)
    assert match_recipe(renamed).recipe == "paper"
    renamed["train"]["critic_only_iterations"] = 1
    assert match_recipe(renamed).why == "train.critic_only_iterations: 1, recipe 5"
    no_warm_start = recipe_config("paper", "ippo")
    no_warm_start["train"]["warm_start_rounds"] = 1  # does nothing without train.warm_start
    for key in ("lr_final", "entropy_coef_final", "explorers", "prior_coef"):
        no_warm_start["train"].pop(key, None)  # an option not there yet, or removed since
    assert match_recipe(no_warm_start).recipe == "paper"


def test_a_key_a_run_lacks_is_its_default_from_before_the_option(recipe_config):
    # MAPPO's tree recipe before model.critic_state existed: the critic read all inputs
    config = recipe_config("tree_residual_mappo_v1", "mappo")
    del config["model"]["critic_state"]
    match = match_recipe(config)
    assert match.recipe is None and match.nearest == "tree_residual_mappo_v1"
    assert match.why == "model.critic_state: False, recipe True"


def test_labels_titles_and_ingredients_come_from_the_config(recipe_config):
    tree = method_of({"config": recipe_config("tree_residual_mappo_v1", "mappo")})
    assert tree.label == "tree_residual_mappo_v1 MAPPO" and tree.trained
    assert tree.title == "formation_tree + PPO residual (tree_residual_mappo_v1, MAPPO)"
    parts = dict(tree.ingredients)
    assert parts == {"hand-written prior": "formation_tree picks the moves (PPO adds logits "
                                           "to +3 on its move)",
                     "shield": "yes",
                     "move rule": "no undoing its own last move unless the prior does",
                     "shared parameters": "yes", "critic input": "global state",
                     "reward": "awareness", "network": "64-64", "teacher": "none"}
    shared = dict(method_of({"config": recipe_config("shield_shared_v1", "ippo")}).ingredients)
    assert shared["shield"] == "yes" and shared["move rule"] == "none"
    paper = method_of({"config": recipe_config("paper", "ippo")})
    assert paper.title == "PPO (paper, IPPO)"
    assert dict(paper.ingredients)["critic input"] == "own inputs"
    mappo = method_of({"config": recipe_config("paper", "mappo")})
    assert dict(mappo.ingredients)["critic input"] == "all agents' inputs"
    assert sorted([tree, mappo, paper]) == [paper, mappo, tree]  # the stable order
    greedy = method_of({"config": {"env": {}, "baseline": {"name": "greedy", "gamma": 0.7}}})
    assert (greedy.label, greedy.trained, greedy.title) == ("greedy", False, "greedy (baseline)")
    custom = recipe_config("paper", "ippo")
    custom["train"]["epochs"] = 9
    custom = method_of({"config": custom})
    assert custom.custom and custom.label == "custom IPPO" and custom.ingredients


def test_a_student_is_labelled_by_how_it_learned_and_its_network(recipe_config):
    config = recipe_config("shield_shared_v1", "ippo")
    config["model"].update(name="gnn", rounds=2, hidden=128, num_cells=[128])
    config["train"].update(dagger_iterations=6, episodes=0)
    student = method_of({"config": config})
    assert student.custom and student.title == "DAgger (custom, IPPO)"
    parts = dict(student.ingredients)
    assert parts["network"] == "gnn: 2 rounds of messages, 128 wide, head 128"
    assert parts["teacher"].startswith("imitates the centralised teacher (6 rounds, DAgger, "
                                       "beta 0.5)")
    assert parts["hand-written prior"] == "none"
    config["train"]["teacher"] = "greedy"
    assert dict(method_of({"config": config}).ingredients)["teacher"].startswith(
        "imitates the greedy baseline (6 rounds")
    config["train"]["teacher"] = "rollout"
    config["train"]["episodes"] = 100
    assert method_of({"config": config}).title == "DAgger + PPO (custom, IPPO)"
    config["train"]["dagger_beta"] = 1.0
    assert "behaviour cloning" in dict(method_of({"config": config}).ingredients)["teacher"]
    config["train"].update(dagger_temperature=0.1, dagger_label_every=2)
    config["model"]["inputs"] = ["local_view", "coarse_view", "position", "alive", "last_move"]
    parts = dict(method_of({"config": config}).ingredients)
    assert parts["teacher"].endswith("one step in 2 labelled, soft labels at temperature 0.1), "
                                     "which only labels")
    assert parts["network"].endswith(", reads its last move")


def test_unmatched_runs_are_counted_with_their_first_differing_key(recipe_config):
    off = recipe_config("paper", "ippo")
    off["train"]["gamma"] = 0.9
    results = [{"config": recipe_config("paper", "ippo")}, {"config": off}, {"config": off},
               {"config": {"baseline": {"name": "random"}}}]
    note = unmatched_note(results)
    assert note.startswith("covrl-report: 2 of 3 trained runs match no frozen recipe")
    assert "2 × train.gamma: 0.9, recipe 0.99 (nearest paper)" in note
    assert unmatched_note(results[:1]) is None


@pytest.mark.parametrize("folder, recipe", [
    ("table1/ippo_paper_N6_s7.0_R5.0_seed2", "paper"),
    ("table1/mappo_shared_N4_s5.0_R15.0_seed0", "shield_shared_v1"),
    ("table1/ippo_covrl_wide_N4_s5.0_R15.0_seed0", "local_residual_wide_v1"),
    ("table1/mappo_covrl_local_N4_s5.0_R15.0_seed0", "local_residual_v1"),
    ("table1/ippo_covrl_N4_s5.0_R15.0_seed0", "tree_residual_ippo_v1"),
    ("table1/mappo_covrl_N4_s5.0_R15.0_seed0", "tree_residual_mappo_v1"),
    ("table1_covrl_obs_critic/mappo_covrl_N4_s5.0_R15.0_seed0", None),  # before critic_state
])
def test_committed_runs_with_old_recipe_names_get_the_frozen_ones(folder, recipe):
    path = RUNS / folder / "results.json"
    if not path.exists():
        pytest.skip(f"{folder} is not committed")
    assert match_recipe(json.loads(path.read_text())["config"]).recipe == recipe
