"""Collection over several workers (processes or Ray actors): the batch the loop gets, the
weights the workers run, their start states, and a worker that dies."""

import os
import signal
import threading
import time
from datetime import timedelta
from pathlib import Path

import pytest
import torch

from covrl.config import validate
from covrl.learning.collectors import WorkerLost, Workers, make_train_env, worker_seed
from covrl.learning.loop import train
from covrl.learning.policy import RolloutPolicy, make_actor


@pytest.fixture(scope="module")
def ray_session():
    """A local Ray instance for the module's Ray cases, ended after them. The weights' sender
    waits 60 s for the actors to join its process group (TorchRL's default); on two loaded
    cores their start can take longer, so the sender here waits up to 10 minutes."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("torchrl.weight_update._ray._DIST_TIMEOUT", timedelta(minutes=10))
        yield
    ray.shutdown()


def logits_of(actor, data):
    """What ``actor`` (its logits module) writes for the observations of ``data``."""
    key = actor[0].out_keys[0]
    return actor[0](data.select(*actor[0].in_keys).copy()).get(key)


@pytest.mark.parametrize("backend", ["process", "ray"])
def test_workers_fill_the_batch_run_the_weights_sent_them_and_die_loudly(backend, tiny_cfg,
                                                                         request):
    if backend == "ray":
        request.getfixturevalue("ray_session")
    cfg = tiny_cfg("train.collectors=2", f"train.collector_backend={backend}")
    validate(cfg)
    torch.manual_seed(0)
    actor = make_actor(make_train_env(cfg), cfg.model, "cpu")
    frames = cfg.train.num_envs * cfg.env.max_steps
    workers = Workers(cfg, RolloutPolicy(actor), 3 * frames, iteration=0)
    try:
        batches = iter(workers)
        first = next(batches)
        assert first.shape == (cfg.train.num_envs, cfg.env.max_steps)
        key = actor[0].out_keys[0]
        torch.testing.assert_close(first.get(key), logits_of(actor, first))
        # the two workers' envs start apart: their own seeds
        start = first["agents", "position"][:, 0]
        assert not torch.equal(start[:2], start[2:])
        with torch.no_grad():
            for p in actor.parameters():
                p.add_(torch.randn_like(p))
        workers.update_policy_weights_()
        second = next(batches)
        # (the actor's threads sum in their own order: float32 noise)
        torch.testing.assert_close(second.get(key), logits_of(actor, second), atol=1e-4,
                                   rtol=1e-4)
        if backend == "ray":  # a process worker's death is the training's case below
            import ray

            ray.kill(workers.collector.remote_collectors[0])
            with pytest.raises(WorkerLost, match="ray backend"):
                next(batches)
    finally:
        workers.shutdown()


def test_worker_seeds_differ_by_seed_worker_and_iteration():
    seeds = {worker_seed(s, k, i) for s in range(3) for k in range(3) for i in (0, 5)}
    assert len(seeds) == 18


def test_collectors_must_divide_the_envs(tiny_cfg):
    with pytest.raises(ValueError, match="train.collectors"):
        validate(tiny_cfg("train.collectors=3"))  # num_envs=4
    with pytest.raises(ValueError, match="train.collector_backend"):
        validate(tiny_cfg("train.collectors=2", "train.collector_backend=threads"))


def workers_of(pid: int) -> list[int]:
    """The pids of ``pid``'s children that multiprocessing spawned (not its resource
    tracker)."""
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(c) for c in children
            if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]


def test_a_killed_worker_ends_the_run_with_its_resume_command_and_it_resumes(tmp_path,
                                                                              tiny_cfg):
    cfg = tiny_cfg("train.collectors=2", "env.max_steps=100", "train.episodes=24",
                   "train.minibatch_size=200")
    validate(cfg)
    last = tmp_path / "checkpoints" / "last.pt"

    def kill_a_worker():  # once the first iteration's checkpoint is written
        deadline = time.time() + 120
        while not last.exists() and time.time() < deadline:
            time.sleep(0.01)
        for pid in workers_of(os.getpid())[:1]:
            os.kill(pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_a_worker)
    killer.start()
    with pytest.raises(WorkerLost, match=r"worker \d \(exit code -9\).*train\.resume="):
        train(cfg, tmp_path)
    killer.join()
    stopped = torch.load(last, weights_only=False)
    assert 1 <= stopped["iteration"] < 6
    result = train(cfg, tmp_path)  # the run dir's checkpoint resumes it
    assert result["iterations"] == 6
    assert result["frames"] == 24 * 100

