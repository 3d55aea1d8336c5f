"""Learning sanity on 2 CPU cores: does each policy type learn what the thesis says it should?

Each run is the real pipeline: scripted demos (`lerobot-histcql-demos`, current seeding, so recorded demos
never share initial states with the evaluation seeds) -> `lerobot-histcql-convert teleop` ->
`lerobot-histcql-train` with env evaluations every `eval_freq` steps (`--eval-episodes` each, start seed
1000). Settings are small enough for 2 CPU cores (each run well under 45 minutes):

- OpenDrawer, 50 machine demos: `bc` (robomimic's (1024, 1024) MLP) >= 0.9; `cql` >= 0.7.
- OpenDrawer, 50 human-proxy demos: `cql_ext` (history 2), no goal (the `make demo` job, longer).
- CuedDrawer, 60 machine demos: `bc_rnn` (hidden state kept for the whole episode) and `cql_rnn` (recurrent
  actor, a sequence of 24 steps covering the cue) >= 0.9; the memoryless `cql` <= 0.6.

CQL-family runs use (128, 128) networks, learning rates 3e-4 and target_tau 0.005 (the thesis' (256, 512,
256) networks at 3e-5 need far more steps than 2 cores allow).

    .venv/bin/python benchmarks/bench_learning.py [--only cql_rnn_cued,cql_cued] [--out learning_output]

Prints one table (success at every evaluation, maximum as the thesis reports it, final, the goal and
whether it was met) and writes `learning_sanity.json` and `learning_sanity.png` into `--out`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import BIN, make_demo_dataset, run_cli, table  # noqa: E402

CPU_CQL = [
    "--policy.actor_layer_dims=[128,128]",
    "--policy.critic_layer_dims=[128,128]",
    "--policy.actor_lr=3e-4",
    "--policy.critic_lr=3e-4",
    "--policy.target_tau=0.005",
]


@dataclass(frozen=True)
class Data:
    task: str
    demonstrator: str
    num_demos: int
    obs_types: tuple[str, ...]

    @property
    def name(self) -> str:
        return f"{self.task.removesuffix('-v0')}_{self.demonstrator}{self.num_demos}"


DRAWER_MACHINE = Data("OpenDrawer-v0", "machine", 50, ("handPose", "handDofPos", "drawerOpening"))
DRAWER_HUMAN = Data("OpenDrawer-v0", "human", 50, ("handPose", "handDofPos", "drawerOpening"))
CUED_MACHINE = Data("CuedDrawer-v0", "machine", 60, ("handPose", "handDofPos", "drawerOpenings", "cue"))


@dataclass(frozen=True)
class Run:
    name: str
    data: Data
    policy: str
    steps: int
    eval_freq: int
    flags: list[str] = field(default_factory=list)
    goal: tuple[str, float] | None = None  # (">=" or "<=", success rate)


RUNS = [
    Run("bc_drawer", DRAWER_MACHINE, "bc", 2000, 500, ["--batch_size=256"], (">=", 0.9)),
    Run("cql_drawer", DRAWER_MACHINE, "cql", 3000, 1000, [*CPU_CQL, "--batch_size=128"], (">=", 0.7)),
    Run("cql_ext_drawer_human", DRAWER_HUMAN, "cql_ext", 4000, 1000, [*CPU_CQL, "--batch_size=128"]),
    Run(
        "bc_rnn_cued",
        CUED_MACHINE,
        "bc_rnn",
        2000,
        500,
        [
            "--policy.rnn_hidden_dim=128",
            "--policy.rnn_num_layers=2",
            "--policy.sequence_length=24",
            "--policy.rnn_horizon=0",
            "--policy.actor_layer_dims=[]",
            "--policy.lr=1e-3",
            "--batch_size=64",
        ],
        (">=", 0.9),
    ),
    Run(
        "cql_rnn_cued",
        CUED_MACHINE,
        "cql_rnn",
        3000,
        1000,
        [
            *CPU_CQL,
            "--policy.sequence_length=24",
            "--policy.recurrent_actor=true",
            "--policy.critic_rnn_hidden_dim=64",
            "--policy.critic_rnn_num_layers=1",
            "--policy.actor_rnn_hidden_dim=64",
            "--policy.actor_rnn_num_layers=1",
            "--batch_size=64",
        ],
        (">=", 0.9),
    ),
    Run("cql_cued", CUED_MACHINE, "cql", 2000, 500, [*CPU_CQL, "--batch_size=64"], ("<=", 0.6)),
]


def make_dataset(data: Data, out: Path) -> Path:
    root = out / "datasets" / data.name
    if root.exists():
        return root
    return make_demo_dataset(
        root,
        f"sanity/{data.name}",
        data.task,
        data.demonstrator,
        data.num_demos,
        data.obs_types,
        out / "logs",
    )


def train(run: Run, root: Path, out: Path, eval_episodes: int) -> dict:
    out_dir = out / "runs" / run.name
    if out_dir.exists():  # lerobot-histcql-train refuses an existing output folder without --resume
        raise SystemExit(f"{out_dir} exists; remove it or pick another --out")
    start = time.perf_counter()
    run_cli(
        [
            str(BIN / "lerobot-histcql-train"),
            f"--dataset.repo_id=sanity/{run.data.name}",
            f"--dataset.root={root}",
            f"--policy.type={run.policy}",
            "--policy.device=cpu",
            *run.flags,
            f"--steps={run.steps}",
            f"--env_eval_freq={run.eval_freq}",
            f"--save_freq={run.steps}",
            "--log_freq=250",
            "--seed=1000",
            "--env.type=grasp",
            f"--env.task={run.data.task}",
            f"--env.obs_types=[{','.join(run.data.obs_types)}]",
            f"--eval.n_episodes={eval_episodes}",
            "--eval.batch_size=10",
            "--eval.use_async_envs=false",
            f"--output_dir={out_dir}",
        ],
        out / "logs" / f"{run.name}.log",
    )
    wall = time.perf_counter() - start
    rows = [json.loads(line) for line in (out_dir / "metrics.jsonl").read_text().splitlines()]
    evals = [(r["step"], r["eval/success_rate"]) for r in rows if "eval/success_rate" in r]
    return {"name": run.name, "wall_s": wall, "evals": evals, "max": max(s for _, s in evals)}


def goal_met(run: Run, result: dict) -> str:
    if run.goal is None:
        return "-"
    op, value = run.goal
    ok = result["max"] >= value if op == ">=" else result["max"] <= value
    return "yes" if ok else "NO"


def plot(runs: list[Run], results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    # Several runs sit at 1.0: shrinking markers of different shapes keep each one visible.
    markers = "osD^vx"
    for i, (run, res) in enumerate(zip(runs, results, strict=True)):
        steps, success = zip(*res["evals"], strict=True)
        ax.plot(
            steps,
            success,
            marker=markers[i % len(markers)],
            markersize=11 - 1.3 * i,
            markerfacecolor="none",
            label=f"{run.policy} on {run.data.name}",
        )
    ax.set_xlabel("training step")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("learning sanity (lerobot-histcql-train, 2 CPU cores)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("learning_output"))
    p.add_argument(
        "--only", default=None, help="comma-separated run names: " + ", ".join(r.name for r in RUNS)
    )
    p.add_argument("--eval-episodes", type=int, default=50)
    args = p.parse_args()
    wanted = set(args.only.split(",")) if args.only else {r.name for r in RUNS}
    unknown = wanted - {r.name for r in RUNS}
    if unknown:
        p.error(f"unknown run(s) {sorted(unknown)}")
    runs = [r for r in RUNS if r.name in wanted]
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    for run in runs:
        root = make_dataset(run.data, args.out)
        results.append(train(run, root, args.out, args.eval_episodes))
        res = results[-1]
        print(f"{run.name}: max success {res['max']:.2f} in {res['wall_s'] / 60:.1f} min", flush=True)
    rows = [
        [
            run.data.name,
            run.policy,
            str(run.steps),
            " / ".join(f"{s:.2f}" for _, s in res["evals"]),
            f"{res['max']:.2f}",
            "-" if run.goal is None else f"{run.goal[0]} {run.goal[1]}",
            goal_met(run, res),
            f"{res['wall_s'] / 60:.1f}",
        ]
        for run, res in zip(runs, results, strict=True)
    ]
    header = ["data", "policy", "steps", "success per evaluation", "max", "goal", "met", "min"]
    (args.out / "learning_sanity.json").write_text(json.dumps(results, indent=2))
    plot(runs, results, args.out / "learning_sanity.png")
    print(f"\n{args.eval_episodes} evaluation episodes per evaluation, start seed 1000")
    print(table(rows, header))
    print(f"plot: {args.out / 'learning_sanity.png'}")


if __name__ == "__main__":
    main()
