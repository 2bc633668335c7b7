"""The frozen recipes (``covrl/conf/recipe/*.yaml``) composed as Hydra would, without Hydra.

A recipe is the base config (``conf/config.yaml``'s choices of ``env``, ``model`` and
``train``, and an ``algo``) with the recipe's YAML merged on top, after the sibling recipes its
``defaults:`` names; ``override /algo: X`` there pins the algorithm (the key ``recipe_algo``
says the same), and ``override /model: X`` swaps the network for ``conf/model/X.yaml``. Only
OmegaConf is needed, so the report can compose them without torch.

An alias (``covrl.yaml``: nothing but a ``defaults:`` entry) is not a recipe of its own: results
record the frozen name it resolves to.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

from omegaconf import OmegaConf

SECTIONS = ("env", "model", "train")  # what a recipe fixes, beside the algorithm


@dataclass(frozen=True)
class Recipe:
    """One frozen recipe: ``sections`` is ``{"env": {...}, "model": {...}, "train": {...}}``
    composed; ``algo`` the pinned algorithm's name, or None where it runs with any;
    ``family``: the recipe itself, or, for one that re-pins its parent recipe's pinned
    algorithm (``tree_residual_mappo_v1`` on ``tree_residual_ippo_v1``), that parent: the
    set-up whose IPPO and MAPPO are compared with each other."""

    name: str
    sections: dict
    algo: str | None
    family: str

    @property
    def changes(self) -> int:
        """How many keys it sets away from the base config: the recipes' stable order (the
        paper's set-up first, each later recipe built on more)."""
        base = base_sections()
        return sum(value != base[s].get(key) for s in SECTIONS
                   for key, value in self.sections[s].items())


def conf_dir() -> Path:
    return Path(str(resources.files("covrl") / "conf"))


def _load(path: Path) -> dict:
    """A YAML file as a plain dict (interpolations kept as written)."""
    content = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    return content or {}


def _group_yaml(group: str, name: str) -> dict:
    content = _load(conf_dir() / group / f"{name}.yaml")
    content.pop("defaults", None)  # the schema entries: typing only
    return content


def _base_choices() -> dict[str, str]:
    """``{"env": "paper", "model": "mlp", "train": "default", "algo": "ippo", ...}``: the
    group choices of ``conf/config.yaml``'s defaults list."""
    choices = {}
    for entry in _load(conf_dir() / "config.yaml")["defaults"]:
        if isinstance(entry, dict):
            choices.update({k: v for k, v in entry.items() if isinstance(v, str)})
    return choices


@cache
def base_sections() -> dict:
    """The base config's ``env``, ``model`` and ``train`` (the option defaults)."""
    choices = _base_choices()
    return {s: _group_yaml(s, choices[s]) for s in SECTIONS}


@cache
def algorithms() -> tuple[str, ...]:
    """The algorithms of ``conf/algo/`` (``ippo``, ``mappo``), sorted."""
    return tuple(sorted(_group_yaml("algo", p.stem)["name"]
                        for p in (conf_dir() / "algo").glob("*.yaml")))


def _compose(name: str) -> tuple[dict, str | None, list[str]]:
    """``(the recipe's global content merged over its sibling recipes', the algo pin, the
    sibling recipes it names)``."""
    content = _load(conf_dir() / "recipe" / f"{name}.yaml")
    defaults = content.pop("defaults", [])
    if "_self_" not in defaults:  # Hydra's rule: the file itself after its defaults
        defaults.append("_self_")
    merged, algo, parents = OmegaConf.create({}), None, []
    for entry in defaults:
        if entry == "_self_":
            merged = OmegaConf.merge(merged, content)
        elif isinstance(entry, str):
            parent, parent_algo, _ = _compose(entry)
            merged, algo = OmegaConf.merge(merged, parent), parent_algo or algo
            parents.append(entry)
        else:
            (key, value), = entry.items()
            group = key.removeprefix("override ").strip("/")
            if group == "model":  # another network: its YAML is the recipe's model section
                merged = OmegaConf.merge(merged, {"model": _group_yaml("model", value)})
            elif group == "algo":
                algo = value
            else:
                raise ValueError(f"recipe {name}: defaults entry {entry} is not a sibling "
                                 "recipe, an algo override or a model override")
    return OmegaConf.to_container(merged), algo, parents


@cache
def frozen_recipes() -> tuple[Recipe, ...]:
    """Every frozen recipe of ``conf/recipe/`` (aliases left out), in their stable order."""
    base = base_sections()
    recipes = []
    for path in sorted((conf_dir() / "recipe").glob("*.yaml")):
        content, algo, parents = _compose(path.stem)
        if content.get("recipe") != path.stem:  # an alias names another recipe
            continue
        pin = content.get("recipe_algo", algo)
        if algo is not None and pin != algo:
            raise ValueError(f"recipe {path.stem}: recipe_algo={pin} but the defaults "
                             f"override /algo with {algo}")
        sections = {s: {**base[s], **content.get(s, {})} for s in SECTIONS}
        family = path.stem
        if pin is not None and parents:
            parent_pin = _compose(parents[0])[1]
            family = parents[0] if parent_pin not in (None, pin) else family
        recipes.append(Recipe(path.stem, sections, pin, family))
    return tuple(sorted(recipes, key=lambda r: (r.changes, r.name)))
