"""What a user sees for a bad value or a bad checkpoint: one line naming what is wrong, exit
status 2, no traceback (unless HYDRA_FULL_ERROR=1 asks for one)."""

import os
import subprocess
import sys
import zipfile

import pytest
import torch

from covrl.learning.checkpoint import FORMAT, CheckpointError, load_checkpoint, save_checkpoint


def run_cli(module: str, *overrides: str, env: dict | None = None):
    return subprocess.run([sys.executable, "-m", module, *overrides], capture_output=True,
                          text=True, timeout=120, env={**os.environ, **(env or {})})


@pytest.mark.parametrize(("module", "override", "key"), [
    ("covrl.cli.train", "threads=-1", "threads"),
    ("covrl.cli.train", "train.lr=-1", "train.lr"),
    ("covrl.cli.baseline", "eval.episodes=0", "eval.episodes"),
    ("covrl.cli.evaluate", "threads=0", "threads"),
])
def test_a_bad_value_is_one_line_and_exit_2(module, override, key, tmp_path):
    out = run_cli(module, override, f"hydra.run.dir={tmp_path}", "checkpoint=x.pt"
                  if module.endswith("evaluate") else "env.max_steps=5")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert lines[0].startswith(f"covrl-{module.split('.')[-1]}: error: config {key}=")


def test_hydra_full_error_shows_the_traceback(tmp_path):
    out = run_cli("covrl.cli.train", "train.lr=-1", f"hydra.run.dir={tmp_path}",
                  env={"HYDRA_FULL_ERROR": "1"})
    assert out.returncode != 0 and "Traceback" in out.stderr and "train.lr" in out.stderr


def test_a_file_that_is_no_checkpoint_is_named_with_the_reason(tmp_path):
    path = tmp_path / "garbage.pt"
    path.write_text("garbage\n")
    with pytest.raises(CheckpointError, match=r"garbage\.pt' is not a covrl checkpoint"):
        load_checkpoint(path)
    out = run_cli("covrl.cli.evaluate", f"checkpoint={path}", f"hydra.run.dir={tmp_path}")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "garbage.pt' is not a covrl checkpoint" in out.stderr


def test_a_truncated_checkpoint_says_so(tmp_path):
    path = tmp_path / "last.pt"
    save_checkpoint(path, actor={"w": torch.zeros(1000)}, config={})
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CheckpointError, match=r"last\.pt' is truncated"):
        load_checkpoint(path)


def test_a_checkpoint_of_another_format_or_of_something_else_is_refused(tmp_path):
    path = tmp_path / "old.pt"
    torch.save({"actor": {}, "config": {}}, path)  # what covrl wrote before formats
    with pytest.raises(CheckpointError, match=rf"has format 0, this covrl reads format {FORMAT}"):
        load_checkpoint(path)
    torch.save([1, 2, 3], path)  # a torch file, not a checkpoint
    with pytest.raises(CheckpointError, match="is not a covrl checkpoint .*list"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")
    assert zipfile.is_zipfile(path)  # torch.save's container: a truncated one is no zip
