"""The main job, end to end on a fresh machine (`make demo`).

1. Record OpenDrawer demonstrations in MuJoCo with the human-proxy demonstrator
   (`lerobot-histcql-demos`), in the gym-grasp demo layout.
2. Record a few robosuite Lift demonstrations with the scripted generator
   (`lerobot-histcql-robomimic-demos`), in robomimic's own HDF5 layout.
3. Convert both with `lerobot-histcql-convert` into LeRobotDataset v3 datasets.
4. Load them back with LeRobot, with history windows, and print what a learner sees.
5. Train CQL-EXT (history 2) on the human-proxy data with the fast trainer, evaluating in the env
   as it goes, with settings that fit two CPU cores (`CPU_SETTINGS`; the thesis' are for GPUs).
6. Evaluate the best checkpoint with `lerobot-eval` and print its success rate; the learning
   curve is `demo_output/cql_ext/learning_curve.png`.

Everything lands in `demo_output/` (override with `--out`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_histcql.data import InMemoryWindowDataset, history_indices

BIN = Path(sys.executable).parent
# Small networks, faster learning rates and target updates than the thesis' Table A.1.
CPU_SETTINGS = [
    "--policy.actor_layer_dims=[128,128]",
    "--policy.critic_layer_dims=[128,128]",
    "--policy.actor_lr=3e-4",
    "--policy.critic_lr=3e-4",
    "--policy.target_tau=0.005",
    "--batch_size=128",
]
ENV = ["--env.type=grasp", "--env.task=OpenDrawer-v0", "--eval.batch_size=10", "--eval.use_async_envs=false"]


def run(*args: str) -> None:
    print("$", " ".join(args), flush=True)
    subprocess.run([str(BIN / args[0]), *args[1:]], check=True)


def summarize(repo_id: str, root: Path, history: int) -> None:
    meta = LeRobotDataset(repo_id, root=root).meta
    fps = meta.fps
    delta_timestamps = {
        key: [i / fps for i in history_indices(history)]
        for key in meta.features
        if key.startswith("observation.")
    }
    dataset = LeRobotDataset(repo_id, root=root, delta_timestamps=delta_timestamps)
    windows = InMemoryWindowDataset(dataset, delta_timestamps)
    batch = windows.sample(4, generator=torch.Generator().manual_seed(0))
    source = json.loads((root / "meta/source.json").read_text())
    print(f"\n== {repo_id} ({source['source_format']} file {source['source_file']}) at {root}")
    print(
        f"   {meta.total_episodes} episodes, {meta.total_frames} frames at {fps} fps, task {meta.tasks.index[0]!r}"
    )
    for key in ("observation.state", "observation.environment_state", "action"):
        names = meta.features[key]["names"]
        print(f"   {key:31s} {len(names):3d} dims: {', '.join(names[:4])}{', ...' if len(names) > 4 else ''}")
    frames = dataset.hf_dataset.with_format("numpy")[:]
    print(f"   successful frames: {int(frames['next.success'].sum())}; "
          f"truncated episode ends: {int(frames['next.truncated'].sum())}")  # fmt: skip
    if source["masks"]:
        print(f"   filter keys: {', '.join(f'{k} ({len(v)} episodes)' for k, v in source['masks'].items())}")
    print(f"   history window {history_indices(history)}: batch observation.state {tuple(batch['observation.state'].shape)}"
          f", padded at episode starts: {batch['observation.state_is_pad'][:, 0].tolist()}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("demo_output"))
    parser.add_argument("--num-demos", type=int, default=50)
    parser.add_argument("--steps", type=int, default=2000, help="fast-trainer steps")
    parser.add_argument("--eval-episodes", type=int, default=20)
    args = parser.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)

    teleop_file = args.out / "open_drawer_human.hdf5"
    run("lerobot-histcql-demos", "--task", "OpenDrawer-v0", "--demonstrator", "human",
        "--num-demos", str(args.num_demos), "--seed", "0", "--out", str(teleop_file))  # fmt: skip
    robomimic_file = args.out / "lift_low_dim.hdf5"
    run("lerobot-histcql-robomimic-demos", "Lift", "--output", str(robomimic_file), "--num-demos", "5",
        "--seed", "0")  # fmt: skip

    run("lerobot-histcql-convert", "teleop", str(teleop_file), "--repo-id", "demo/open_drawer_human",
        "--root", str(args.out / "open_drawer_human"))  # fmt: skip
    run("lerobot-histcql-convert", "robomimic", str(robomimic_file), "--repo-id", "demo/lift",
        "--root", str(args.out / "lift"))  # fmt: skip

    summarize("demo/open_drawer_human", args.out / "open_drawer_human", history=2)
    summarize("demo/lift", args.out / "lift", history=4)

    run_dir = args.out / "cql_ext"
    run("lerobot-histcql-train", "--policy.type=cql_ext", "--policy.device=cpu",
        "--dataset.repo_id=demo/open_drawer_human", f"--dataset.root={args.out / 'open_drawer_human'}",
        *CPU_SETTINGS, f"--steps={args.steps}", f"--save_freq={args.steps}", f"--log_freq={args.steps // 10}",
        f"--env_eval_freq={args.steps // 2}", f"--eval.n_episodes={args.eval_episodes}", *ENV,
        f"--output_dir={run_dir}")  # fmt: skip
    eval_dir = args.out / "cql_ext_eval"
    run("lerobot-eval", f"--policy.path={run_dir / 'checkpoints' / 'best' / 'pretrained_model'}",
        "--policy.device=cpu", f"--eval.n_episodes={args.eval_episodes}", *ENV, "--seed=12345",
        f"--output_dir={eval_dir}")  # fmt: skip
    success = json.loads((eval_dir / "eval_info.json").read_text())["overall"]["pc_success"]
    print(f"\nCQL-EXT on OpenDrawer-v0 from {args.num_demos} human-proxy demos, {args.steps} steps:")
    print(
        f"   lerobot-eval success rate of the best checkpoint: {success:.0f}% over {args.eval_episodes} episodes"
    )
    print(f"   learning curve: {run_dir / 'learning_curve.png'}")


if __name__ == "__main__":
    main()
