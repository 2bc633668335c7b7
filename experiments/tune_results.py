"""The finished trials of an ``experiment=tune`` search (``experiments/tune.sh OUT``), best first.

    .venv/bin/python experiments/tune_results.py OUT
"""
import argparse
import json
from pathlib import Path

from omegaconf import OmegaConf

SEARCHED = "experiment/tune.yaml"  # its hydra.sweeper.params are the searched keys


def searched_keys() -> list[str]:
    from covrl.config import CONF_DIR
    params = OmegaConf.load(Path(CONF_DIR) / SEARCHED).hydra.sweeper.params
    return list(params)


def trials(out: Path) -> list[tuple[dict, dict]]:
    """(searched values, results.json) of each finished trial, best first."""
    keys = searched_keys()
    found = []
    for path in out.glob("*/results.json"):
        result = json.loads(path.read_text())
        config = OmegaConf.create(result["config"])
        found.append(({key: OmegaConf.select(config, key) for key in keys}, result))
    return sorted(found, key=lambda t: -t[1]["mean_awareness"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path, help="the search's folder")
    args = parser.parse_args()
    found = trials(args.out)
    if not found:
        print(f"{args.out}: no finished trial")
        return
    keys = list(found[0][0])
    print(" | ".join(["mean Z", "selected iteration", "minutes"] + keys))
    for params, result in found:
        print(" | ".join([f"{result['mean_awareness']:.4f}",
                          str(result.get("selected_iteration", "-")),
                          f"{result['wall_seconds'] / 60:.1f}"]
                         + [f"{params[k]:.4g}" if isinstance(params[k], float)
                            else str(params[k]) for k in keys]))


if __name__ == "__main__":
    main()
