"""The batched coverage environment."""

from covrl.envs.coverage import CoverageEnv

__all__ = ["CoverageEnv"]
