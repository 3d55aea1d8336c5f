"""History windows/s: InMemoryWindowDataset against LeRobotDataset + DataLoader(num_workers=2).

Dataset: 200 episodes x 100 frames converted from a gym-grasp teleop file (12-D state, 1-D object
part, 11-D action); window: observation [-1, 0, +1] frames (both observation keys); batch 1024.
Both sides produce the same batch (the tests check equality). ms/batch: median of single batches for
ours; for LeRobot, a run of consecutive batches divided by their number (its workers prefetch).
Prints a table, then the ratio last.

    .venv/bin/python benchmarks/bench_windows.py [--batches 200] [--lerobot-batches 3]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _common import median, other_cpu_percent, table, timed  # noqa: E402
from hdf5_fixtures import write_teleop_hdf5  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402
from lerobot_histcql.converters import read_teleop, write_dataset  # noqa: E402

from lerobot_histcql.data import InMemoryWindowDataset  # noqa: E402

BATCH = 1024


def time_lerobot_loader(dataset: LeRobotDataset, num_batches: int) -> tuple[list[float], float]:
    """Seconds per batch of a run of consecutive batches (its workers prefetch); workers end on return."""
    batches = iter(torch.utils.data.DataLoader(dataset, batch_size=BATCH, shuffle=True, num_workers=2))
    next(batches)  # worker start-up
    run, load = timed(lambda: [next(batches) for _ in range(num_batches)], 1)
    return [run[0] / num_batches], load


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=200, help="timed batches of ours")
    parser.add_argument(
        "--lerobot-batches", type=int, default=6, help="timed consecutive batches of LeRobot's DataLoader"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)  # gathers are memory-bound; one thread avoids contention with the workers

    tmp = Path(tempfile.mkdtemp(prefix="bench_windows_"))
    try:
        source = read_teleop(write_teleop_hdf5(tmp / "demos.hdf5", lengths=(100,) * 200))
        root = write_dataset(source, "bench/windows", tmp / "ds", fps=30, task="open")
        fps = 30
        delta_timestamps = {
            "observation.state": [-1 / fps, 0.0, 1 / fps],
            "observation.environment_state": [-1 / fps, 0.0, 1 / fps],
        }
        dataset = LeRobotDataset("bench/windows", root=root, delta_timestamps=delta_timestamps)
        windows = InMemoryWindowDataset(dataset, delta_timestamps)
        generator = torch.Generator().manual_seed(0)

        print(f"other processes before: {other_cpu_percent():.0f}% of a core")
        # LeRobot first, so its workers are gone when ours runs. Its workers prefetch, so we time
        # a run of consecutive batches after the first (worker start-up) and divide.
        theirs_times, theirs_load = time_lerobot_loader(dataset, args.lerobot_batches)
        windows.sample(BATCH, generator)  # warm-up
        ours_times, ours_load = timed(lambda: windows.sample(BATCH, generator), args.batches)
        ours_rate = BATCH / median(ours_times)
        theirs_rate = BATCH / median(theirs_times)
        print(
            table(
                [
                    [
                        "LeRobotDataset + DataLoader(num_workers=2)",
                        f"{median(theirs_times) * 1e3:.1f}",
                        f"{theirs_rate:,.0f}",
                        f"{theirs_load:.0f}%",
                    ],
                    [
                        "InMemoryWindowDataset.sample",
                        f"{median(ours_times) * 1e3:.3f}",
                        f"{ours_rate:,.0f}",
                        f"{ours_load:.0f}%",
                    ],
                ],  # fmt: skip
                ["loader", "ms/batch", "windows/s", "other CPU"],
            )
        )
        print(f"batch {BATCH}, window [-1, 0, +1] on 2 observation keys, {len(dataset)} frames")
        print(f"ratio (ours / LeRobot, windows/s): {ours_rate / theirs_rate:,.0f}x")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
