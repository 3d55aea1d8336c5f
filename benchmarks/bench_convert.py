"""Conversion speed: start-up, whole-process conversion, and our bulk writer against LeRobot's.

1. Start-up: `lerobot-histcql-convert --help` against the interpreter alone and against importing
   LeRobot's dataset metadata module (what writing through LeRobot's helpers loads: torch and
   torchvision among it). Goal: `--help` <= 1.5 s.
2. Whole process: `lerobot-histcql-convert robomimic` on a synthetic robomimic low-dim file of
   2,000 demos (19-59 steps, about 79k frames), start to exit, against a process that reads the
   same file with our reader and writes through LeRobot's `add_frame` + `save_episode` (on the
   first `--baseline-demos` demos: at LeRobot's rate the full file takes minutes). Goal: >= 10,000
   frames/s.
3. Writers only, in-process, on the same episodes already read (a gym-grasp teleop file of
   200 x 100 frames): our bulk writer against LeRobot's frame-by-frame writer.
Medians of `--repeats` runs (LeRobot's writers: 1); other load is printed with each table; the
whole-process ratio comes last.

    .venv/bin/python benchmarks/bench_convert.py [--demos 2000] [--repeats 3] [--baseline-demos 100]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import BIN, median, other_cpu_percent, table, timed

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from hdf5_fixtures import write_robomimic_hdf5, write_teleop_hdf5  # noqa: E402
from lerobot_histcql.converters import read_teleop, write_dataset  # noqa: E402
from lerobot_reference import write_frame_by_frame  # noqa: E402

CONVERT = str(BIN / "lerobot-histcql-convert")
# Reads the first N demos of a robomimic file with our reader and writes them with LeRobot's writer.
LEROBOT_PROCESS = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[4])
from lerobot_reference import write_frame_by_frame
from lerobot_histcql.converters import read_robomimic
source = read_robomimic(sys.argv[1])
source.episodes = source.episodes[: int(sys.argv[3])]
write_frame_by_frame(source, "bench/lerobot", Path(sys.argv[2]), fps=20, task="Lift")
print(source.num_frames)
"""


def wall(args: list[str], repeats: int, before=None) -> list[float]:
    """Wall seconds of `repeats` runs of a process (each after `before()`); a failure stops the bench."""
    times = []
    for _ in range(repeats):
        if before is not None:
            before()
        start = time.perf_counter()
        proc = subprocess.run(args, capture_output=True, text=True, env={**os.environ, "HF_HUB_OFFLINE": "1"})
        times.append(time.perf_counter() - start)
        if proc.returncode != 0:
            raise SystemExit(f"{args[:3]} failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return times


def startup(repeats: int) -> None:
    print(f"other processes before: {other_cpu_percent():.0f}% of a core")
    python = sys.executable
    floor = median(wall([python, "-c", "pass"], repeats))
    lerobot = median(wall([python, "-c", "import lerobot.datasets.dataset_metadata"], repeats))
    ours = median(wall([CONVERT, "--help"], repeats))
    rows = [
        ["python -c pass (interpreter)", f"{floor:.2f}"],
        ["import lerobot.datasets.dataset_metadata", f"{lerobot:.2f}"],
        ["lerobot-histcql-convert --help", f"{ours:.2f}"],
    ]
    print(table(rows, ["start-up", "median s"]))
    print(
        f"--help: {ours:.2f} s (goal <= 1.5 s); LeRobot's metadata import / --help: {lerobot / ours:.1f}x\n"
    )


def whole_process(tmp: Path, demos: int, repeats: int, baseline_demos: int) -> float:
    rng = np.random.default_rng(0)
    lengths = tuple(int(n) for n in rng.integers(19, 60, size=demos))
    path = write_robomimic_hdf5(tmp / "lift_low_dim.hdf5", lengths=lengths)
    frames = sum(lengths)
    baseline_frames = sum(lengths[:baseline_demos])
    out, lerobot_out = tmp / "whole", tmp / "whole_lerobot"
    print(f"other processes before: {other_cpu_percent():.0f}% of a core")
    ours = median(
        wall(
            [CONVERT, "robomimic", str(path), "--repo-id", "bench/whole", "--root", str(out)],
            repeats,
            before=lambda: shutil.rmtree(out, ignore_errors=True),
        )
    )
    tests = str(Path(__file__).resolve().parents[1] / "tests")
    theirs = median(
        wall(
            [sys.executable, "-c", LEROBOT_PROCESS, str(path), str(lerobot_out), str(baseline_demos), tests],
            1,
            before=lambda: shutil.rmtree(lerobot_out, ignore_errors=True),
        )
    )
    ours_fps, theirs_fps = frames / ours, baseline_frames / theirs
    rows = [
        [f"LeRobot add_frame writer ({baseline_demos} demos)", f"{baseline_frames:,}", f"{theirs:.2f}",
         f"{theirs_fps:,.0f}"],
        [f"lerobot-histcql-convert ({demos} demos)", f"{frames:,}", f"{ours:.2f}", f"{ours_fps:,.0f}"],
    ]  # fmt: skip
    print(table(rows, ["whole process", "frames", "median s", "frames/s"]))
    print(f"lerobot-histcql-convert: {ours_fps:,.0f} frames/s (goal >= 10,000)\n")
    return ours_fps / theirs_fps


def writers(tmp: Path, episodes: int, frames_per_episode: int, repeats: int) -> None:
    path = write_teleop_hdf5(tmp / "demos.hdf5", lengths=(frames_per_episode,) * episodes)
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
    ours_times, ours_load = timed(ours, repeats)
    theirs_times, theirs_load = timed(theirs, 1)
    rows = [
        ["HDF5 read (shared)", f"{read_s:.3f}", f"{frames / read_s:,.0f}", "-"],
        ["LeRobot add_frame+save_episode", f"{median(theirs_times):.3f}", f"{frames / median(theirs_times):,.0f}",
         f"{theirs_load:.0f}%"],
        ["lerobot-histcql bulk writer", f"{median(ours_times):.3f}", f"{frames / median(ours_times):,.0f}",
         f"{ours_load:.0f}%"],
    ]  # fmt: skip
    print(table(rows, ["writer, in-process", "median s", "frames/s", "other CPU"]))
    print(f"{episodes} episodes x {frames_per_episode} frames = {frames} frames")
    print(f"ratio writer only (ours / LeRobot, frames/s): {median(theirs_times) / median(ours_times):.1f}x\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=int, default=2000, help="demos of the whole-process robomimic file")
    parser.add_argument("--baseline-demos", type=int, default=100, help="demos LeRobot's writer converts")
    parser.add_argument("--episodes", type=int, default=200, help="episodes of the writer-only file")
    parser.add_argument("--frames", type=int, default=100, help="frames per episode of the writer-only file")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_convert_"))
    try:
        startup(args.repeats)
        writers(tmp, args.episodes, args.frames, args.repeats)
        ratio = whole_process(tmp, args.demos, args.repeats, min(args.baseline_demos, args.demos))
        print(f"ratio whole process (lerobot-histcql-convert / LeRobot writer, frames/s): {ratio:.1f}x")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
