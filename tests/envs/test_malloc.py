"""The malloc tuning is made in training, and in evaluations whose maps need it."""

from omegaconf import OmegaConf

from covrl import runs
from covrl.envs import malloc


def test_map_bytes_is_one_float32_map_of_the_step():
    assert malloc.map_bytes(1024, 4, (30, 30)) == 4 * 1024 * 4 * 900


def test_only_maps_over_glibcs_mmap_ceiling_are_tuned(monkeypatch):
    calls = []
    monkeypatch.setattr(malloc, "_tune", lambda: calls.append(1) or True)
    assert not malloc.keep_freed_memory(malloc.MMAP_THRESHOLD_MAX - 1) and not calls
    assert malloc.keep_freed_memory(malloc.MMAP_THRESHOLD_MAX) and len(calls) == 1
    assert malloc.keep_freed_memory(None) and len(calls) == 2


def test_training_tunes_and_evaluations_where_their_maps_need_it(monkeypatch, cfg_of):
    sizes = []
    monkeypatch.setattr(runs, "keep_freed_memory", lambda size=None: sizes.append(size))
    runs.start(cfg_of())  # training, at any B
    runs.start(cfg_of("train.num_envs=2048", "train.episodes=2048"))
    baseline = OmegaConf.create({"env": {"n_agents": 4, "grid_size": [30, 30]},
                                 "eval": {"episodes": 10}, "threads": None})
    runs.start(baseline)  # covrl-baseline's config: an env and an evaluation
    assert sizes == [None, None, malloc.map_bytes(10, 4, (30, 30))]
