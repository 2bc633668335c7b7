"""Run bookkeeping shared by the entry points: the process set-up, and for those that write a
``results.json``, skipping a run that is done, timing it, recording the git revision and the
config, writing the results atomically and printing the Table I row."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import torch
from omegaconf import OmegaConf

from covrl.atomic import write_json_atomic
from covrl.envs.malloc import keep_freed_memory, map_bytes
from covrl.metrics import METRICS

RESULTS = "results.json"
TABLE1 = tuple(name for name, metric in METRICS.items() if metric.table == "table1")


def start(cfg) -> None:
    """What every entry point does first: tune malloc where it pays (a process-wide change, so
    only entry points make it) and set torch's threads. Training always: its update copies
    tens of MB at any B (each minibatch, the value passes' inputs), which glibc would map and
    unmap every time. An evaluation where the env's maps are large enough to need it. The
    config is checked before (:func:`covrl.config.validate_run`)."""
    if "train" in cfg:
        keep_freed_memory()
    elif "env" in cfg and "checkpoint" not in cfg:  # covrl-evaluate's env: overrides only
        keep_freed_memory(map_bytes(cfg.eval.episodes, cfg.env.n_agents, cfg.env.grid_size))
    if cfg.threads:
        torch.set_num_threads(cfg.threads)


def table1_row(result: dict) -> str:
    return "  ".join(f"{k}={result[k]:.4f}" for k in TABLE1)


def git_revision() -> str:
    """The revision of the checkout covrl runs from, with ``+changes`` where its tracked files
    differ from it; ``"unknown"`` outside a git checkout (an installed wheel)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5).stdout.strip()

    try:
        revision = git("rev-parse", "HEAD")
        return (revision + ("+changes" if git("status", "--porcelain", "--untracked-files=no")
                            else "")) if revision else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def stopwatch() -> tuple[float, str]:
    """What :func:`finish` needs from a run's start: ``time.perf_counter()`` and the code's
    revision then (a run that outlasts a commit ran the code it started with)."""
    return time.perf_counter(), git_revision()


def machine(device: str) -> str:
    """What ran it, for the report: CPU count and architecture, torch's threads, the device."""
    return (f"{os.cpu_count()} CPUs ({platform.machine()}), torch {torch.__version__} with "
            f"{torch.get_num_threads()} threads, device {device}")


def run_once(cfg, run_dir: Path, method: str, job: Callable[[], dict]) -> dict:
    """``job()`` -> its result, written to ``run_dir / results.json`` by :func:`finish`;
    returns that payload.

    A run dir that already holds ``results.json`` is done: its payload is returned and
    ``job`` is not called, so a re-run sweep skips finished runs.
    """
    done = Path(run_dir) / RESULTS
    if done.exists():
        print(f"{done} exists: skipping this run")
        return json.loads(done.read_text())
    started = stopwatch()
    return finish(cfg, run_dir, method, job(), started)


def finish(cfg, run_dir: Path, method: str, result: dict, started: tuple[float, str]) -> dict:
    """``result`` with ``method``, the resolved ``config``, ``git_revision`` (at the start,
    :func:`stopwatch`), ``wall_seconds`` (since the start, plus the seconds of the
    ``earlier_processes`` a resumed training lists), ``finished_at`` (UTC, ISO 8601) and
    ``machine`` added, written to ``run_dir / results.json``; returns it."""
    seconds, revision = started
    earlier = sum(p["seconds"] for p in result.get("earlier_processes", []))
    result.update(method=method, config=OmegaConf.to_container(cfg, resolve=True),
                  git_revision=revision, wall_seconds=time.perf_counter() - seconds + earlier,
                  finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                  machine=machine(cfg.device))
    write_json_atomic(Path(run_dir) / RESULTS, result)
    env = cfg.env
    print(f"{method} N={env.n_agents} sigma={env.sensing_radius} R={env.comm_range}: "
          f"{table1_row(result)}")
    return result
