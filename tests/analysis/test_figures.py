"""Figures, the rollout strip and the GIFs, written when their inputs exist."""

import imageio.v3 as iio
import numpy as np
import pytest

from covrl.analysis import figures, recipes
from covrl.analysis.methods import method_of
from covrl.analysis.report import write_report


def add_maps(run, n_agents=4):
    z = np.linspace(0, 1, 3 * n_agents * 4 * 5, dtype=np.float32).reshape(3, n_agents, 4, 5)
    np.savez(run / "eval_maps.npz", z_first=z * 0.5, z_final=z, best_agent=np.array([1, 0, 0]))


def write_gif(path, shade: int, n_frames: int = 6) -> None:
    """A GIF of ``n_frames`` 4 x 5 frames; frame t is grey level ``shade + 20 t``."""
    frames = np.stack([np.full((4, 5, 3), shade + 20 * t, dtype=np.uint8)
                       for t in range(n_frames)])
    iio.imwrite(path, frames, extension=".gif", plugin="pillow", duration=100, loop=0)


@pytest.mark.parametrize("gifs", [False, True])
def test_figures_strip_and_gifs_are_written_when_their_inputs_exist(sweep, make_run, gifs):
    for name, shade in (("ippo_s0", 0), ("ippo_s1", 100)):
        logs = sweep / name / "logs" / "train" / "scalars" / "episode_reward"
        logs.mkdir(parents=True)
        (logs / "mean.csv").write_text("12,-1.0\n24,7.0\n")
        add_maps(sweep / name)
        write_gif(sweep / name / "rollout.gif", shade)
    six = make_run(sweep, "ippo_N6", "ippo", config=(6, 5.0, 15.0))
    add_maps(six, n_agents=6)
    notes = []
    out = sweep.parent / "out"
    written = write_report([sweep], out, log=notes.append, gifs=gifs)
    for name in ("fig4_reward.png", "fig5_awareness_maps.png", "fig6_awareness_over_time.png"):
        assert out / name in written
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
        assert (out / name).stat().st_size > 10_000
    # IPPO has the higher mean awareness at (4, 5, 15); of its seeds, seed 1 is the better:
    # the strip shows 5 of its 6 frames (0, 1, 2, 4, 5 of linspace(0, 5, 5) rounded) in a row.
    strip = iio.imread(out / "rollout_strip.png")
    assert strip.shape[:2] == (4, 25)
    assert [int(strip[0, 5 * i, 0]) for i in range(5)] == pytest.approx(
        [100, 120, 140, 180, 200], abs=8)
    gif = out / "gifs" / "paper_ippo_N4_sigma5_R15_seed1.gif"
    assert gif.exists() == gifs and (gif in written) == gifs
    if gifs:
        assert gif.read_bytes() == (sweep / "ippo_s1" / "rollout.gif").read_bytes()
    assert not any("skipped" in note for note in notes)
    assert not list(out.rglob("*.tmp"))


def test_figures_are_skipped_without_their_inputs(tmp_path, make_run):
    make_run(tmp_path / "runs", "ippo", "ippo", config=(3, 1.5, 3.0))
    notes = []
    written = write_report([tmp_path / "runs"], tmp_path / "out", log=notes.append)
    assert written == [tmp_path / "out" / "table1.md", tmp_path / "out" / "table1_full.md"]
    skipped = [note.split(":")[0] for note in notes if note.startswith("skipped")]
    assert skipped == ["skipped fig4_reward.png", "skipped fig5_awareness_maps.png",
                       "skipped fig6_awareness_over_time.png"]


def test_thin_gif_keeps_every_kth_frame_for_longer(tmp_path):
    frames = np.stack([np.full((4, 5, 3), 40 * i, dtype=np.uint8) for i in range(6)])
    src, dst = tmp_path / "a.gif", tmp_path / "b.gif"
    iio.imwrite(src, frames, extension=".gif", plugin="pillow", duration=100, loop=0)
    figures.thin_gif(src, dst, 3)
    kept = iio.imread(dst, index=None)
    assert len(kept) == 2
    assert abs(int(kept[1][0, 0, 0]) - 120) <= 8  # frame 3 of the source
    assert iio.immeta(dst)["duration"] == 300


def test_every_frozen_recipe_and_algorithm_has_a_colour_of_its_own():
    pairs = [(r.name, a) for r in recipes.frozen_recipes() for a in recipes.algorithms()
             if r.algo in (None, a)]
    assert len(set(figures.PALETTE)) == len(figures.PALETTE) >= len(pairs)
    assert figures.BASELINE_COLOUR not in figures.PALETTE


def test_a_frozen_method_has_one_colour_whatever_else_is_drawn(recipe_config):
    tree = method_of({"config": recipe_config("tree_residual_mappo_v1", "mappo")})
    paper = method_of({"config": recipe_config("paper", "ippo")})
    odd = recipe_config("paper", "ippo")
    odd["train"]["epochs"] = 9
    custom = method_of({"config": odd})
    greedy = method_of({"config": {"baseline": {"name": "greedy"}}})
    alone = figures.colours([tree])
    together = figures.colours([tree, paper, custom, greedy, "best baseline"])
    assert alone[tree] == together[tree]
    assert together[greedy] == together["best baseline"] == figures.BASELINE_COLOUR
    assert len({together[m] for m in (tree, paper, custom)}) == 3
