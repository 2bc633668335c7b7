"""The malloc tuning is made only where a step's maps are large enough to need it."""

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


def test_entry_points_tune_for_their_largest_batch(monkeypatch, cfg_of):
    sizes = []
    monkeypatch.setattr(runs, "keep_freed_memory", sizes.append)
    runs.start(cfg_of())  # training at B = 10, evaluation at 10 episodes
    runs.start(cfg_of("train.num_envs=2048", "train.episodes=2048"))
    assert sizes == [malloc.map_bytes(10, 4, (30, 30)), malloc.map_bytes(2048, 4, (30, 30))]
