"""``covrl-report`` end to end: the CLI in a subprocess in which torch cannot be imported."""

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from covrl.analysis.tables import provenance
from covrl.cli.report import main

ROOT = Path(__file__).parents[2]
# Make torch, torchrl and tensordict unimportable (a finder that refuses them), then run the
# CLI: the analysis layer reads JSON and CSV files only.
NO_TORCH = """
import sys
class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "torchrl", "tensordict"):
            raise ModuleNotFoundError(f"{name} is refused in this test")
sys.meta_path.insert(0, Refuse())
from covrl.cli.report import main
main(sys.argv[1:])
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("torch", "torchrl", "tensordict"))
assert not loaded, loaded
"""


def test_the_cli_writes_its_tables_without_torch(sweep, make_run, edit_result, tmp_path):
    for config in ((2, 5.0, 5.0), (4, 5.0, 15.0)):  # two configurations: the aggregate too
        n, sigma, comm = config
        for name, z in (("random", 0.2), ("formation", 0.4)):
            make_run(sweep / "more", f"{name}_{n}_{comm:g}", name, config,
                     mean_awareness=[z] * 3)
    make_run(sweep / "more", "tree_N2", "mappo", (2, 5.0, 5.0), recipe="tree_residual_mappo_v1")
    odd = make_run(sweep / "more", "odd_N2", "ippo", (2, 5.0, 5.0))
    edit_result(odd, lambda r: r["config"]["train"].update(gamma=0.9))
    out = tmp_path / "cli_out"
    done = subprocess.run([sys.executable, "-c", NO_TORCH, str(sweep), "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    for name in ("table1.md", "table1_full.md", "aggregate.md"):
        assert f"wrote {out / name}" in done.stdout
    table = (out / "table1.md").read_text()
    assert "| tree_residual_mappo_v1 MAPPO |" in table.split("## What each method is")[1]
    assert "formation_tree + PPO residual (tree_residual_mappo_v1, MAPPO)" in table
    assert "custom IPPO" in table and "custom IPPO" in (out / "aggregate.md").read_text()
    # the unmatched run, counted once on stderr with its first differing key
    assert done.stderr.count("match no frozen recipe") == 1
    assert "1 of 5 trained runs match no frozen recipe" in done.stderr
    assert "train.gamma: 0.9, recipe 0.99 (nearest paper)" in done.stderr


def test_the_cli_rejects_a_missing_folder_and_a_bad_option(tmp_path):
    with pytest.raises(SystemExit, match="is not a folder"):
        main([str(tmp_path / "nowhere")])
    with pytest.raises(SystemExit):
        main([str(tmp_path), "--gif-every", "0"])


def test_evaluations_score_each_policy_by_its_covrl_evaluate_result(make_run, edit_result,
                                                                      tmp_path):
    """``--evaluations``: a policy's score is its ``evaluation.json`` (here on the test start
    states), not its training's ``results.json``; a baseline scored on other start states
    is refused, by name of the protocols."""
    import json

    test = {"seed": 9000, "episodes": 3, "sample": False, "failures": 0}
    for config in ((2, 5.0, 5.0), (4, 5.0, 15.0)):
        n = config[0]
        for name, z in (("random", 0.2), ("greedy", 0.4)):
            run = make_run(tmp_path / "test", f"{name}_{n}", name, config, mean_awareness=[z] * 3)
            edit_result(run, lambda r: r["config"].update(eval=test))
        trained = make_run(tmp_path / "train", f"paper_{n}", "ippo", config,
                           mean_awareness=[0.3] * 3)  # its training's own evaluation
        evaluation = json.loads((trained / "results.json").read_text())
        evaluation.update(mean_awareness=0.7, eval=test, env_overrides={})
        evaluation["per_episode"]["mean_awareness"] = [0.7] * 3
        (tmp_path / "test" / f"paper_{n}").mkdir()
        (tmp_path / "test" / f"paper_{n}" / "evaluation.json").write_text(json.dumps(evaluation))
    out = tmp_path / "out"
    main([str(tmp_path / "test"), str(tmp_path / "train"), "--out", str(out), "--evaluations"])
    table = (out / "table1.md").read_text()
    assert table.startswith("Every policy scored by `covrl-evaluate` (its `evaluation.json`), "
                            "on the 3 start states of eval seed 9000")
    assert "0.700" in table and "0.300" not in table
    assert (out / "aggregate.md").read_text().startswith("Every policy scored")
    edit_result(tmp_path / "test" / "greedy_2",
                lambda r: r["config"]["eval"].update(seed=1000, episodes=10))
    with pytest.raises(SystemExit, match=r"\(1000, 10, False\), \(9000, 3, False\)"):
        main([str(tmp_path / "test"), "--out", str(out), "--evaluations"])


def test_provenance_names_the_revisions_a_resumed_run_ran_at():
    runs = [SimpleNamespace(result={"git_revision": "a" * 40, "wall_seconds": 1800.0}),
            SimpleNamespace(result={"git_revision": "b" * 40, "wall_seconds": 5400.0,
                                    "earlier_processes": [{"revision": "c" * 40,
                                                           "seconds": 3600.0}]})]
    line = provenance(runs)
    assert line.startswith(f"2 runs; covrl revisions: {'a' * 10}, {'b' * 10}, {'c' * 10}. ")
    assert "Run time: 2.0 h summed over the runs" in line  # the earlier process counted once
