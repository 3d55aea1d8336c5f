"""Memory matters: BC vs BC-RNN vs CQL-RNN on CuedDrawer-v0, where only a cue at the start says which drawer.

CuedDrawer-v0 lights one of two lamps for the first few steps and then shows nothing that tells the
drawers apart: a policy that sees only the current observation can do no better than guess (about 50%),
one that keeps a memory of the episode can open the right drawer every time. The pipeline is the
project's CLIs: scripted machine demos (`lerobot-histcql-demos`), converted with the `cue` observation
(`lerobot-histcql-convert teleop`), then `lerobot-histcql-train` for each policy type with an
evaluation in the env at the end (new seeds, never the demos').

    python examples/cued_drawer_memory.py --out outputs/cued_drawer_memory

The settings are those of the learning-sanity runs (`benchmarks/bench_learning.py`), where bc_rnn and
cql_rnn reached 1.00 on CuedDrawer in about 1.5 and 2 minutes on two quiet CPU cores; bc, with no
memory, reached 0.44 here (`--policies bc`, 50 episodes), chance level.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent
TASK = "CuedDrawer-v0"
OBS_TYPES = "handPose,handDofPos,drawerOpenings,cue"
# Training sequences span the cue phase and the reach after it, so the memory has to carry the cue.
SEQUENCE = 24
# Per policy type: default training steps and the settings that fit two CPU cores (the recurrent
# types' `--policy.sequence_length` is set from --sequence-length).
POLICIES = {
    "bc": (2000, ["--batch_size=256"]),
    "bc_rnn": (2000, [
        "--policy.rnn_hidden_dim=128", "--policy.rnn_num_layers=2",
        "--policy.rnn_horizon=0", "--policy.actor_layer_dims=[]", "--policy.lr=1e-3", "--batch_size=64",
    ]),
    "cql_rnn": (3000, [
        "--policy.actor_layer_dims=[128,128]", "--policy.critic_layer_dims=[128,128]", "--policy.actor_lr=3e-4",
        "--policy.critic_lr=3e-4", "--policy.target_tau=0.005",
        "--policy.recurrent_actor=true", "--policy.critic_rnn_hidden_dim=64", "--policy.critic_rnn_num_layers=1",
        "--policy.actor_rnn_hidden_dim=64", "--policy.actor_rnn_num_layers=1", "--batch_size=64",
    ]),
}  # fmt: skip


def run(*args: str) -> None:
    print("$", " ".join(args), flush=True)
    subprocess.run([str(BIN / args[0]), *args[1:]], check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs/cued_drawer_memory"))
    parser.add_argument("--num-demos", type=int, default=60)
    parser.add_argument(
        "--steps", type=int, default=None, help="training steps for every policy (default: per type)"
    )
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument(
        "--batch-size", type=int, default=None, help="batch of every policy (default: per type); the trainer "
        "refuses one larger than the dataset",
    )  # fmt: skip
    parser.add_argument(
        "--sequence-length", type=int, default=SEQUENCE,
        help="training window of bc_rnn and cql_rnn; the trainer refuses one longer than every demo",
    )  # fmt: skip
    parser.add_argument(
        "--policies", default=",".join(POLICIES), help="comma-separated subset of bc,bc_rnn,cql_rnn"
    )
    args = parser.parse_args()
    policies = args.policies.split(",")
    if unknown := sorted(set(policies) - set(POLICIES)):
        parser.error(f"unknown policy type(s) {unknown}; choose from {list(POLICIES)}")
    args.out.mkdir(parents=True, exist_ok=True)

    demos, root = args.out / "cued_drawer_machine.hdf5", args.out / "cued_drawer_machine"
    run("lerobot-histcql-demos", "--task", TASK, "--demonstrator", "machine", "--num-demos", str(args.num_demos),
        "--seed", "0", "--out", str(demos), "--no-progress")  # fmt: skip
    run("lerobot-histcql-convert", "teleop", str(demos), "--repo-id", "examples/cued_drawer_machine",
        "--root", str(root), "--obs-types", OBS_TYPES, "--overwrite")  # fmt: skip

    results = {}
    for policy in policies:
        default_steps, settings = POLICIES[policy]
        steps = args.steps or default_steps
        run_dir = args.out / policy
        if policy != "bc":
            settings = [*settings, f"--policy.sequence_length={args.sequence_length}"]
        if args.batch_size is not None:
            settings = [*settings, f"--batch_size={args.batch_size}"]
        run("lerobot-histcql-train", f"--policy.type={policy}", "--policy.device=cpu", *settings,
            "--dataset.repo_id=examples/cued_drawer_machine", f"--dataset.root={root}",
            f"--steps={steps}", f"--save_freq={steps}", f"--log_freq={max(1, steps // 10)}", f"--env_eval_freq={steps}",
            "--seed=1000", "--env.type=grasp", f"--env.task={TASK}", f"--env.obs_types=[{OBS_TYPES}]",
            f"--eval.n_episodes={args.eval_episodes}", "--eval.batch_size=10", "--eval.use_async_envs=false",
            f"--output_dir={run_dir}")  # fmt: skip
        rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
        results[policy] = [r["eval/success_rate"] for r in rows if "eval/success_rate" in r][-1]

    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    print(f"\n{TASK}, {args.num_demos} machine demos, success over {args.eval_episodes} new episodes:")
    for policy, success in results.items():
        memory = "memoryless" if policy == "bc" else "recurrent"
        print(f"  {policy:8s} {memory:11s} {success:.2f}")


if __name__ == "__main__":
    main()
