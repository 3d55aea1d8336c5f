"""History windows: the in-memory loader returns exactly what LeRobotDataset + default_collate return."""

from types import SimpleNamespace

import pytest
import torch
from hdf5_fixtures import write_teleop_hdf5
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot_histcql.converters import read_teleop, write_dataset
from torch.utils.data import default_collate

from lerobot_histcql.data import InMemoryWindowDataset, history_delta_timestamps, history_indices

FPS = 30


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("windows")
    # 40 short episodes of 2-40 frames: windows reach over both edges of most of them.
    lengths = tuple(int(n) for n in torch.randint(2, 41, (40,), generator=torch.Generator().manual_seed(0)))
    source = read_teleop(write_teleop_hdf5(tmp / "demos.hdf5", lengths=lengths, seed=1))
    return write_dataset(source, "t/windows", tmp / "ds", fps=FPS, task="open")


def test_history_indices():
    assert history_indices(1) == [0, 1]
    assert history_indices(4) == [-3, -2, -1, 0, 1]
    assert history_indices(3, include_next=False) == [-2, -1, 0]
    with pytest.raises(ValueError):
        history_indices(0)


def test_history_delta_timestamps_from_policy_config(dataset_root):
    meta = LeRobotDataset("t/windows", root=dataset_root).meta
    config = SimpleNamespace(
        observation_delta_indices=history_indices(2),
        action_delta_indices=[-2, -1, 0],
        reward_delta_indices=[-2, -1],
    )
    dt = history_delta_timestamps(config, meta)
    assert dt == {
        "observation.state": [-1 / FPS, 0.0, 1 / FPS],
        "observation.environment_state": [-1 / FPS, 0.0, 1 / FPS],
        "action": [-2 / FPS, -1 / FPS, 0.0],
        "next.reward": [-2 / FPS, -1 / FPS],
    }


WINDOWS = {
    "stacked history and next": {"observation.state": [-3 / FPS, -2 / FPS, -1 / FPS, 0, 1 / FPS]},
    "recurrent critic": {
        "observation.state": [-2 / FPS, -1 / FPS, 0, 1 / FPS],
        "observation.environment_state": [-2 / FPS, -1 / FPS, 0, 1 / FPS],
        "action": [-3 / FPS, -2 / FPS, -1 / FPS, 0],
        "next.reward": [-3 / FPS, -2 / FPS, -1 / FPS],
        "next.done": [0, 1 / FPS],
    },
    "no windows": None,
}


@pytest.mark.parametrize("name", list(WINDOWS))
@pytest.mark.parametrize("episodes", [None, [1, 4, 5, 17, 30, 39]])
def test_windows_equal_lerobot_default_collate(dataset_root, name, episodes):
    delta_timestamps = WINDOWS[name]
    dataset = LeRobotDataset(
        "t/windows", root=dataset_root, delta_timestamps=delta_timestamps, episodes=episodes
    )
    windows = InMemoryWindowDataset(dataset, delta_timestamps)
    assert len(windows) == len(dataset)
    generator = torch.Generator().manual_seed(0)
    count = 1000 if episodes is None else len(dataset)
    indices = torch.randint(0, len(dataset), (count,), generator=generator)
    indices[:2] = torch.tensor([0, len(dataset) - 1])
    ours = windows[indices]
    theirs = default_collate([dataset[i] for i in indices.tolist()])
    numeric = {k for k, v in theirs.items() if isinstance(v, torch.Tensor)}
    assert set(ours) == numeric
    for key in numeric:
        assert ours[key].dtype == theirs[key].dtype, key
        assert ours[key].shape == theirs[key].shape, key
        assert torch.equal(ours[key], theirs[key]), key
    if delta_timestamps:
        # the sample really covers episode edges
        assert ours["observation.state_is_pad"][:, 0].any() and ours["observation.state_is_pad"][:, -1].any()


def test_sample_returns_batch_and_follows_generator(dataset_root):
    dt = WINDOWS["stacked history and next"]
    windows = InMemoryWindowDataset(LeRobotDataset("t/windows", root=dataset_root, delta_timestamps=dt), dt)
    a = windows.sample(64, generator=torch.Generator().manual_seed(3))
    b = windows.sample(64, generator=torch.Generator().manual_seed(3))
    assert a["observation.state"].shape == (64, 5, 12) and a["action"].shape == (64, 11)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(
        a["index"], windows.sample(64, generator=torch.Generator().manual_seed(4))["index"]
    )


def test_unknown_window_key_is_refused(dataset_root):
    dataset = LeRobotDataset("t/windows", root=dataset_root)
    with pytest.raises(KeyError, match="observation.images.top"):
        InMemoryWindowDataset(dataset, {"observation.images.top": [0]})
