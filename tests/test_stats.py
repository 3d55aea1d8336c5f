"""Our vectorized episode statistics equal LeRobot's compute_episode_stats, value and dtype."""

import numpy as np
import pytest
from lerobot.datasets.compute_stats import compute_episode_stats
from lerobot_histcql.converters.stats import episodes_stats, stacked_episodes_stats

LENGTHS = [100, 37, 2, 1, 64, 5, 250]


def _feature(name: str, rng: np.random.Generator, n: int) -> np.ndarray:
    """`n` frames of one kind of feature (back-to-back episodes get independent draws)."""
    return {
        "float32 vectors": lambda: rng.normal(size=(n, 12)).astype(np.float32),
        "float32 large offset": lambda: (1e4 + rng.normal(size=(n, 3))).astype(np.float32),
        "float32 tiny range": lambda: (1.0 + 1e-7 * rng.normal(size=(n, 2))).astype(np.float32),
        "float64 vectors": lambda: rng.normal(size=(n, 5)),
        "constant column": lambda: np.concatenate([np.ones((n, 1)), rng.normal(size=(n, 1))], 1).astype(
            np.float32
        ),
        "zeros": lambda: np.zeros((n, 2), dtype=np.float32),
        "few distinct values": lambda: rng.integers(0, 3, size=(n, 4)).astype(np.float32),
        "scalars": lambda: rng.normal(size=n).astype(np.float32),
        "bools": lambda: rng.random(n) < 0.1,
        "int64 index": lambda: np.arange(1000, 1000 + n, dtype=np.int64),
        "float64 timestamps": lambda: np.arange(n) / 30,
        "sparse rewards": lambda: np.where(np.arange(n) == n - 1, 0.0, -1.0).astype(np.float32),
    }[name]()


@pytest.mark.parametrize(
    "name",
    ["float32 vectors", "float32 large offset", "float32 tiny range", "float64 vectors", "constant column", "zeros",
     "few distinct values", "scalars", "bools", "int64 index", "float64 timestamps", "sparse rewards"],
)  # fmt: skip
def test_equals_lerobot_per_episode(name):
    rng = np.random.default_rng(0)
    episodes = [_feature(name, rng, n) for n in LENGTHS]
    ours = episodes_stats({name: np.concatenate(episodes)}, LENGTHS)
    assert len(ours) == len(LENGTHS)
    for episode, stats in zip(episodes, ours, strict=True):
        features = {name: {"dtype": str(episode.dtype), "shape": episode.shape[1:] or (1,)}}
        theirs = compute_episode_stats({name: episode}, features)[name]
        assert list(stats[name]) == list(theirs)
        for stat in theirs:
            assert stats[name][stat].dtype == theirs[stat].dtype, (len(episode), stat)
            assert stats[name][stat].shape == theirs[stat].shape, (len(episode), stat)
            np.testing.assert_array_equal(stats[name][stat], theirs[stat], err_msg=f"{len(episode)} {stat}")


@pytest.mark.parametrize(
    "lengths", [LENGTHS, [n for n in LENGTHS if n > 1]], ids=["one-frame episode", "longer"]
)
@pytest.mark.parametrize(
    "name", ["float32 vectors", "float64 vectors", "scalars", "bools", "int64 index", "zeros"]
)
def test_stacked_equals_stacking_per_episode(name, lengths):
    """What the writer aggregates and tabulates: the per-episode statistics stacked, value and dtype."""
    rng = np.random.default_rng(1)
    values = np.concatenate([_feature(name, rng, n) for n in lengths])
    per_episode = episodes_stats({name: values}, lengths)
    stacked = stacked_episodes_stats({name: values}, lengths)[name]
    assert list(stacked) == list(per_episode[0][name])
    for stat, array in stacked.items():
        expected = np.stack([ep[name][stat] for ep in per_episode])
        assert array.dtype == expected.dtype and array.shape == expected.shape, stat
        np.testing.assert_array_equal(array, expected, err_msg=stat)
