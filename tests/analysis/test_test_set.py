"""The test start states stay a test set: of the committed runs, only those filed as test runs
were scored on them."""

import json
import re
from pathlib import Path

from omegaconf import OmegaConf

from covrl.analysis.recipes import conf_dir

RUNS = Path(__file__).resolve().parents[2] / "docs" / "results" / "runs"


def eval_seed(path: Path) -> int:
    """The seed of the start states a results.json or evaluation.json was scored on: in it,
    or, for a re-scoring exported without its config, in its folder's name
    (``<what>_eval<episodes>_seed<seed>``)."""
    result = json.loads(path.read_text())
    if "eval" in result or "config" in result:
        return (result.get("eval") or result["config"]["eval"])["seed"]
    return int(re.fullmatch(r".*_seed(\d+)(_sampled)?", path.parent.name).group(1))


def test_only_runs_filed_under_a_test_folder_are_scored_on_the_test_seed():
    test = OmegaConf.load(conf_dir() / "eval" / "test.yaml")
    default = OmegaConf.load(conf_dir() / "eval" / "default.yaml")
    assert test.seed not in (default.seed, 2000)  # not Table I's, not validation's
    assert test.episodes >= 100
    scored = [p for name in ("results.json", "evaluation.json") for p in RUNS.rglob(name)]
    assert len(scored) > 100
    def filed_as_test(path: Path) -> bool:  # a folder named test, or ..._test, test_...
        return any(re.search(r"(^|_)test($|_)", part) for part in path.parts[:-1])

    misfiled = [str(p.relative_to(RUNS)) for p in scored
                if eval_seed(p) == test.seed and not filed_as_test(p.relative_to(RUNS))]
    assert misfiled == []
    selected_on = {json.loads(p.read_text()).get("config", {}).get("train", {}).get(
        "select_seed") for p in RUNS.rglob("results.json")}
    assert test.seed not in selected_on  # nor was a checkpoint chosen on them
