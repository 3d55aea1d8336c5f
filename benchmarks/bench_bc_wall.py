"""Wall time of the same BC job through `lerobot-train` and through `lerobot-histcql-train`.

Same dataset (machine demos of OpenDrawer, converted), same policy (`bc`, robomimic's (1024, 1024) MLP),
500 steps at batch 256, one checkpoint at the end, no env evaluation. `lerobot-train` is bound by
LeRobotDataset's per-item loading (a few hundred windows/s on two cores); the fast trainer gathers the
batch from tensors in memory.

    .venv/bin/python benchmarks/bench_bc_wall.py [--steps 500] [--demos 50] [--num-workers 2]

Prints both wall times (whole process, start-up included), the other processes' CPU use during each
run, and the ratio.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import BIN, make_demo_dataset, run_cli, timed_block  # noqa: E402

REPO = "bench/open_drawer_machine"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--demos", type=int, default=50)
    p.add_argument("--num-workers", type=int, default=2, help="lerobot-train DataLoader workers")
    p.add_argument(
        "--root", type=Path, default=None, help="an existing converted dataset (repo id " + REPO + ")"
    )
    args = p.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_bc_"))
    root = args.root
    if root is None:
        root = make_demo_dataset(work / "dataset", REPO, "OpenDrawer-v0", "machine", args.demos)
    common = [
        f"--dataset.repo_id={REPO}",
        f"--dataset.root={root}",
        "--policy.type=bc",
        "--policy.device=cpu",
        f"--batch_size={args.batch_size}",
        f"--steps={args.steps}",
        f"--save_freq={args.steps}",
        "--log_freq=100",
    ]
    runs = {
        "lerobot-train": [
            str(BIN / "lerobot-train"),
            *common,
            f"--num_workers={args.num_workers}",
            f"--output_dir={work / 'lerobot'}",
        ],
        "lerobot-histcql-train": [
            str(BIN / "lerobot-histcql-train"),
            *common,
            f"--output_dir={work / 'fast'}",
        ],
    }
    results = {}
    for name, cmd in runs.items():
        res: dict = {}
        with timed_block(res):
            run_cli(cmd)
        results[name] = res
        print(
            f"{name:<24}{res['wall_s']:>8.1f} s   other processes {res['other_cpu_pct']:.0f}% CPU", flush=True
        )
    slow, fast = results["lerobot-train"]["wall_s"], results["lerobot-histcql-train"]["wall_s"]
    print(
        f"{args.steps} BC steps at batch {args.batch_size}: lerobot-train {slow:.1f} s, "
        f"lerobot-histcql-train {fast:.1f} s -> {slow / fast:.1f}x ({time.strftime('%H:%M')})"
    )


if __name__ == "__main__":
    main()
