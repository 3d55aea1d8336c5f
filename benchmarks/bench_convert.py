"""Conversion speed: our bulk v3 writer against LeRobot's add_frame + save_episode, same input.

Input: a gym-grasp teleop file of 200 episodes x 100 frames (handPose, handDofPos, drawerOpening
selected: 12-D state, 1-D object part, 11-D action). Both writers get the same episodes, already
read from HDF5; the reading time is reported separately. Prints a table, then the ratio last.

    .venv/bin/python benchmarks/bench_convert.py [--episodes 200] [--frames 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from _common import median, other_cpu_percent, table, timed  # noqa: E402
from lerobot_histcql.converters import read_teleop, write_dataset  # noqa: E402
from lerobot_histcql.converters.samples import write_teleop_hdf5  # noqa: E402
from lerobot_histcql.converters.writer import write_frame_by_frame  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of our writer (LeRobot's: 1)")
    args = parser.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench_convert_"))
    try:
        path = write_teleop_hdf5(tmp / "demos.hdf5", lengths=(args.frames,) * args.episodes)
        start = time.perf_counter()
        source = read_teleop(path)
        read_s = time.perf_counter() - start
        frames = source.num_frames

        def ours() -> None:
            write_dataset(source, "bench/ours", tmp / "ours", fps=30, task="open", overwrite=True)

        def theirs() -> None:
            shutil.rmtree(tmp / "theirs", ignore_errors=True)
            write_frame_by_frame(source, "bench/theirs", tmp / "theirs", fps=30, task="open")

        print(f"other processes before: {other_cpu_percent():.0f}% of a core")
        ours_times, ours_load = timed(ours, args.repeats)
        theirs_times, theirs_load = timed(theirs, 1)
        ours_fps = frames / median(ours_times)
        theirs_fps = frames / median(theirs_times)
        e2e_ours = frames / (read_s + median(ours_times))
        e2e_theirs = frames / (read_s + median(theirs_times))
        print(
            table(
                [
                    ["HDF5 read (shared)", f"{read_s:.3f}", f"{frames / read_s:,.0f}", "-"],
                    [
                        "LeRobot add_frame+save_episode",
                        f"{median(theirs_times):.3f}",
                        f"{theirs_fps:,.0f}",
                        f"{theirs_load:.0f}%",
                    ],
                    [
                        "lerobot-histcql bulk writer",
                        f"{median(ours_times):.3f}",
                        f"{ours_fps:,.0f}",
                        f"{ours_load:.0f}%",
                    ],
                    [
                        "LeRobot, read + write",
                        f"{read_s + median(theirs_times):.3f}",
                        f"{e2e_theirs:,.0f}",
                        "-",
                    ],
                    [
                        "lerobot-histcql, read + write",
                        f"{read_s + median(ours_times):.3f}",
                        f"{e2e_ours:,.0f}",
                        "-",
                    ],
                ],  # fmt: skip
                ["writer", "median s", "frames/s", "other CPU"],
            )
        )
        print(f"{args.episodes} episodes x {args.frames} frames = {frames} frames")
        print(f"ratio read + write (ours / LeRobot, frames/s): {e2e_ours / e2e_theirs:.1f}x")
        print(f"ratio writer only (ours / LeRobot, frames/s): {ours_fps / theirs_fps:.1f}x")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
