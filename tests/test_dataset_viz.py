"""Converted datasets open in LeRobot's dataset visualizer: `lerobot-dataset-viz --save 1` writes a .rrd offline.

The recording is read back with rerun's own reader: it must hold the dataset's action, state, reward,
done and success series with one row per frame of the episode shown.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import console_script, run_cli
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
from rerun.experimental import RrdReader  # rerun-sdk: in the test extra, as lerobot-dataset-viz needs it

SERIES = ("/action", "/state", "/next.reward", "/next.done", "/next.success")


@pytest.mark.parametrize("source", ["robomimic", "teleop"])
def test_lerobot_dataset_viz_saves_a_recording_of_a_converted_dataset(source, request, tmp_path: Path):
    hdf5 = request.getfixturevalue(f"{source}_file")
    root, repo_id = tmp_path / "dataset", f"viz/{source}"
    run_cli([console_script("lerobot-histcql-convert"), source, str(hdf5), "--repo-id", repo_id, "--root", str(root)],
            cwd=tmp_path)  # fmt: skip
    episode = 1
    out_dir = tmp_path / "rrd"
    run_cli(
        [console_script("lerobot-dataset-viz"), "--repo-id", repo_id, "--root", str(root),
         "--episode-index", str(episode), "--save", "1", "--output-dir", str(out_dir), "--num-workers", "0"],
        cwd=tmp_path,
    )  # fmt: skip
    rrd = out_dir / f"{repo_id.replace('/', '_')}_episode_{episode}.rrd"
    assert rrd.stat().st_size > 0

    store = RrdReader(rrd).store()
    rows: dict[str, int] = {}
    for chunk in store.stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    length = int(LeRobotDatasetMetadata(repo_id, root=root).episodes[episode]["length"])
    assert {path: rows.get(path) for path in SERIES} == dict.fromkeys(SERIES, length)
