"""Choosing the step a ``CoverageEnv`` runs: :func:`step_module.step` compiled or as is.

``CoverageEnv(compile="auto")``, the default, compiles where it pays and where it can:
from :data:`AUTO_MIN_ENVS` envs on, when ``torch.compile`` has a backend for the device (a C++
compiler on CPU, Triton on CUDA). ``compile=True`` compiles at any batch size, ``False`` never.
Whichever is asked, a missing compiler or a failed compilation falls back to the eager step
with one log line; nothing fails for want of a compiler. The first call of each shape
compiles and says how long it took; inductor keeps the result in its on-disk cache, so a
later process with the same shape loads it in 2-3 s (``docs/performance.md``).
:class:`Compiled` does that timing and falling back for any function: the step, and in
training the rollout policy (:class:`covrl.learning.policy.RolloutPolicy`), which is compiled where
the training env's step is.
"""

from __future__ import annotations

import logging
import sys
import time

import torch

from covrl.envs import params, physics
from covrl.envs import step as step_module

# At B = 64 the compiled step saves ~4 ms a step (30x30, N = 4) and compiling costs ~7 s:
# it pays back within four 500-step episodes. Below, a one-off evaluation would not gain.
AUTO_MIN_ENVS = 64
COMPILE_CHOICES = ("auto", True, False)
QUIET_SECONDS = 0.1  # a first call this fast compiled nothing: nothing to announce
# Graphs dynamo keeps of one function (one a shape) before it runs that function eagerly for
# good; its default, 8, is too few for a training over several configurations: the step of
# eight configurations at their collection batch size and the teacher's look-ahead (the
# candidates' batch, and its continuations' first and dynamic batch sizes,
# :mod:`covrl.baselines.teacher`) is up to 32 graphs.
RECOMPILE_LIMIT = 64

logger = logging.getLogger(__name__)


def announce(message: str) -> None:
    """One line for the user: through ``logging`` where the application configured it (the
    Hydra apps do), else on stderr, since a library's INFO record would go nowhere."""
    if logger.hasHandlers():
        logger.info(message)
    else:
        print(f"covrl: {message}", file=sys.stderr)


def missing_backend(device: torch.device) -> str | None:
    """Why ``torch.compile`` cannot build kernels for ``device``, or None if it can."""
    if device.type == "cuda":
        from torch.utils._triton import has_triton

        return None if has_triton() else "Triton is not installed"
    if device.type != "cpu":
        return f"inductor has no backend for {device.type!r}"
    try:
        from torch._inductor.cpp_builder import get_cpp_compiler

        get_cpp_compiler()
    except Exception as error:  # inductor raises its own types when no compiler is found
        return f"no working C++ compiler ({type(error).__name__}: {error})"
    return None


def wants_compile(compile, num_envs: int) -> bool:
    """Whether ``compile`` (one of :data:`COMPILE_CHOICES`) asks to compile at ``num_envs``."""
    if compile not in COMPILE_CHOICES or not isinstance(compile, (bool, str)):
        raise ValueError(f"compile={compile!r} is not allowed: compile must be one of "
                         f"{COMPILE_CHOICES} ('auto': from {AUTO_MIN_ENVS} envs on)")
    return num_envs >= AUTO_MIN_ENVS if compile == "auto" else compile


def choose_step(compile, num_envs: int, device: torch.device, **compile_kwargs):
    """The step function for ``CoverageEnv(num_envs, compile=compile)`` on ``device``."""
    if not wants_compile(compile, num_envs):
        return step_module.step
    reason = missing_backend(device)
    if reason is not None:
        announce(f"running the step eagerly: torch.compile cannot run on {device} ({reason})")
        return step_module.step
    return Compiled(step_module.step, step_module.compiled_step(**compile_kwargs), "the step",
                    step_shape)


def step_shape(state: physics.CoverageState, action: torch.Tensor,
               p: params.CoverageParams) -> str:
    b, n, h, w = state.awareness.shape
    return f"B={b}, N={n}, {w}x{h}"


class Compiled:
    """``compiled``, a ``torch.compile`` of ``fn`` (``what`` it is), which times the first
    call of each input shape (the compilation; ``shape(*args)`` names the shape) and falls
    back to ``fn`` for good if compiling fails. The env's step is one; the rollout policy's
    probabilities another (:mod:`covrl.learning.policy`), the teacher's bases a third. Each
    is inference, so it is called without autograd: dynamo guards on the grad mode, and a
    caller with autograd on would cost a second graph of the same shape. Dynamo's limit on
    graphs a function is raised to :data:`RECOMPILE_LIMIT`."""

    def __init__(self, fn, compiled, what: str, shape):
        self.eager, self.compiled, self.what, self.shape = fn, compiled, what, shape
        self.fn = compiled
        self.shapes: set[str] = set()
        dynamo = torch._dynamo.config
        dynamo.recompile_limit = max(dynamo.recompile_limit, RECOMPILE_LIMIT)

    @torch.no_grad()
    def __call__(self, *args):
        if self.fn is not self.compiled:
            return self.fn(*args)
        shape = self.shape(*args)
        if shape in self.shapes:
            return self.fn(*args)
        start = time.perf_counter()
        try:
            out = self.compiled(*args)
        except Exception as error:  # a compiler's failure has many types; eager re-raises a bug
            first_line = str(error).strip().splitlines()[0] if str(error).strip() else ""
            announce(f"compiling {self.what} failed ({type(error).__name__}: {first_line}); "
                     f"running it eagerly")
            self.fn = self.eager
            return self.fn(*args)
        self.shapes.add(shape)
        seconds = time.perf_counter() - start
        if seconds >= QUIET_SECONDS:  # else dynamo had this graph already, in this process
            announce(f"compiled {self.what} for {shape} in {seconds:.1f} s (once per shape; "
                     f"inductor's disk cache makes later runs 2-3 s)")
        return out
