"""Choosing the compiled or the eager step: the rule, the fallbacks, the user's log line."""

import logging

import pytest
import torch

from covrl.envs import CoverageEnv, compiled
from covrl.envs import step as step_module

SMALL = dict(grid_size=(6, 5), sensing_radius=1.5, comm_range=2.0, n_agents=3)


@pytest.mark.parametrize(("choice", "num_envs", "expected"), [
    ("auto", 1, False), ("auto", compiled.AUTO_MIN_ENVS - 1, False),
    ("auto", compiled.AUTO_MIN_ENVS, True), (True, 1, True), (False, 4096, False)])
def test_the_rule(choice, num_envs, expected):
    assert compiled.wants_compile(choice, num_envs) is expected


@pytest.mark.parametrize("choice", ["sometimes", 1, None, "True"])
def test_a_bad_choice_names_the_parameter(choice):
    with pytest.raises(ValueError, match=r"compile=.*auto"):
        CoverageEnv(compile=choice, **SMALL)


def test_the_default_compiles_large_batches_only():
    """Where this machine has a compiler (the CI image has gcc), as the rule says."""
    assert compiled.missing_backend(torch.device("cpu")) is None
    assert not CoverageEnv(num_envs=compiled.AUTO_MIN_ENVS - 1, **SMALL).step_compiled
    assert CoverageEnv(num_envs=compiled.AUTO_MIN_ENVS, **SMALL).step_compiled
    assert not CoverageEnv(num_envs=4096, compile=False, **SMALL).step_compiled


def messages(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == compiled.__name__]


def test_a_line_goes_to_stderr_where_logging_is_not_configured(monkeypatch, capsys, caplog):
    monkeypatch.setattr(compiled.logger, "hasHandlers", lambda: False)
    compiled.announce("hello")
    assert capsys.readouterr().err == "covrl: hello\n" and not messages(caplog)


def test_no_compiler_means_eager_and_one_line(monkeypatch, caplog):
    monkeypatch.setattr(compiled, "missing_backend", lambda device: "no working C++ compiler")
    with caplog.at_level(logging.INFO):
        env = CoverageEnv(num_envs=compiled.AUTO_MIN_ENVS, compile=True, **SMALL)
    assert env._step_fn is step_module.step
    lines = messages(caplog)
    assert len(lines) == 1 and "eagerly" in lines[0] and "no working C++ compiler" in lines[0]
    env.reset()
    env.rand_step()  # and it steps


def test_a_failed_compilation_falls_back_to_the_eager_step(monkeypatch, caplog):
    def broken(**kwargs):
        def fn(*args):
            raise RuntimeError("inductor: the compiler crashed\nwith details")
        return fn

    monkeypatch.setattr(step_module, "compiled_step", broken)
    env, reference = CoverageEnv(compile=True, seed=3, **SMALL), CoverageEnv(seed=3, **SMALL)
    td, ref = env.reset(), reference.reset()
    action = torch.tensor([[0, 2, 4]])
    with caplog.at_level(logging.INFO):
        out = env.step(td.set(("agents", "action"), action))
    expected = reference.step(ref.set(("agents", "action"), action))
    assert torch.equal(out["next", "agents", "awareness"], expected["next", "agents", "awareness"])
    assert not env.step_compiled
    assert messages(caplog) == ["compiling the step failed (RuntimeError: inductor: the "
                                "compiler crashed); running it eagerly"]
    with caplog.at_level(logging.INFO):
        env.step(td)  # later steps go straight to the eager step, silently
    assert len(messages(caplog)) == 1


def test_the_first_call_says_how_long_it_compiled(caplog):
    """Through logging where the application configured it (pytest's caplog does)."""
    torch._dynamo.reset()  # a graph another test compiled would make the first call instant
    step = compiled.choose_step(True, 2, torch.device("cpu"))
    env = CoverageEnv(num_envs=2, seed=0, **SMALL)
    env.reset()
    action = torch.zeros(2, 3, dtype=torch.long)
    with caplog.at_level(logging.INFO, logger=compiled.__name__):
        state, _ = step(env.state, action, env.params)
        step(state, action, env.params)
    lines = messages(caplog)
    assert len(lines) == 1 and lines[0].startswith("compiled the step for B=2, N=3, 6x5 in ")


def test_one_graph_a_shape_for_more_shapes_than_dynamos_default_and_either_grad_mode():
    """A training over several configurations calls the step at many shapes: each keeps its
    compiled graph (dynamo's default limit, 8, would run the ninth eagerly for good), and a
    caller with autograd on reuses the graph compiled under autograd off."""
    from torch._dynamo.testing import CompileCounter

    counter = CompileCounter()

    def double(x):
        return x * 2 + 1

    fn = compiled.Compiled(double, torch.compile(double, backend=counter, dynamic=False),
                           "a test function", lambda x: str(tuple(x.shape)))
    shapes = range(1, 13)
    for n in shapes:
        with torch.no_grad():
            torch.testing.assert_close(fn(torch.ones(n)), torch.full((n,), 3.0))
        fn(torch.ones(n))  # autograd on: the same graph
    assert counter.frame_count == len(shapes) and fn.fn is fn.compiled
