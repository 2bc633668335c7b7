"""The batched coverage environment, and (with the ``pettingzoo`` extra) its PettingZoo face."""

from covrl.envs.coverage import CoverageEnv

__all__ = ["CoverageEnv", "CoverageParallelEnv"]


def __getattr__(name: str):
    if name == "CoverageParallelEnv":  # imported on use: pettingzoo is an optional extra
        try:
            from covrl.envs.pettingzoo_env import CoverageParallelEnv
        except ModuleNotFoundError as error:
            raise ModuleNotFoundError(f"CoverageParallelEnv needs PettingZoo ({error}): "
                                      f"pip install 'covrl[pettingzoo]'") from error
        return CoverageParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
