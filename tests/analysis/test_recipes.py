"""The frozen recipes composed from their YAML files without Hydra."""

from covrl.analysis import recipes


def by_name():
    return {r.name: r for r in recipes.frozen_recipes()}


def test_every_frozen_recipe_is_composed_in_the_order_each_builds_on_the_last():
    names = [r.name for r in recipes.frozen_recipes()]
    assert names == ["paper", "shield_shared_v1", "formation_residual_v1",
                     "local_residual_wide_v1", "local_residual_v1", "student_dagger_v1",
                     "tree_residual_ippo_v1", "tree_residual_mappo_v1",
                     "student_soft_v1", "student_universal_v1",
                     "student_ppo_v1", "student_universal_ppo_v1"]  # covrl.yaml: an alias
    assert recipes.algorithms() == ("ippo", "mappo")


def test_a_recipe_is_its_siblings_then_itself_on_the_base_config():
    r = by_name()
    assert r["paper"].sections == recipes.base_sections() and r["paper"].algo is None
    wide, local = r["local_residual_wide_v1"], r["local_residual_v1"]
    assert wide.sections["model"]["num_cells"] == [256, 256]  # its own value over its parent's
    assert local.sections["model"]["num_cells"] == [64, 64]
    assert wide.sections["model"]["prior"] == "formation_local" and wide.sections["env"]["shield"]
    tree = r["tree_residual_mappo_v1"]
    assert tree.sections["model"]["prior"] == "formation_tree"  # from tree_residual_ippo_v1
    assert tree.sections["model"]["critic_state"] is True
    assert tree.sections["train"]["lr"] == 0.0013
    assert tree.sections["env"]["h_A"] == recipes.base_sections()["env"]["h_A"]


def test_a_model_override_makes_the_recipes_model_section_that_model():
    student = by_name()["student_dagger_v1"]
    model = student.sections["model"]
    assert (model["name"], model["rounds"], model["prior"]) == ("gnn", 2, None)
    assert model["inputs"] == ["local_view", "coarse_view", "position", "alive"]
    assert student.sections["train"]["dagger_iterations"] == 6 and student.algo is None
    soft = by_name()["student_soft_v1"]
    assert soft.sections["model"]["name"] == "gnn" and soft.sections["model"]["no_reversal"]
    assert soft.sections["train"]["dagger_temperature"] == 0.05
    assert soft.sections["model"]["prior"] is None and soft.sections["env"]["last_move"]
    universal = by_name()["student_universal_v1"]  # the soft student, over four tasks
    assert universal.sections["train"]["dagger_temperature"] == 0.05
    assert len(universal.sections["train"]["configs"]) == 4
    assert not soft.sections["train"]["configs"]
    tuned = by_name()["student_ppo_v1"]  # the soft student, then PPO on the awareness reward
    assert tuned.sections["model"] == soft.sections["model"]
    assert tuned.sections["train"]["dagger_temperature"] == 0.05
    assert (tuned.sections["train"]["episodes"], tuned.sections["env"]["reward"]) == (
        400, "awareness")
    assert tuned.sections["train"]["lr"] == soft.sections["train"]["lr"]  # DAgger's and PPO's
    both = by_name()["student_universal_ppo_v1"]  # that, over eight tasks at once
    assert both.sections["env"]["reward"] == "awareness" and both.sections["model"] == \
        soft.sections["model"]
    assert len(both.sections["train"]["configs"]) == 8
    assert (both.sections["train"]["episodes"], both.sections["train"]["select_every"]) == (
        1920, 0)


def test_algo_pins_and_families():
    r = by_name()
    assert (r["tree_residual_ippo_v1"].algo, r["tree_residual_mappo_v1"].algo) == ("ippo", "mappo")
    assert r["local_residual_v1"].algo is None
    # MAPPO's tree recipe re-pins its IPPO parent: one family, whose two algorithms compare
    assert r["tree_residual_mappo_v1"].family == "tree_residual_ippo_v1"
    assert r["tree_residual_ippo_v1"].family == "tree_residual_ippo_v1"
    assert r["local_residual_wide_v1"].family == "local_residual_wide_v1"
