"""Learning from cameras on 2 CPU cores: a gym-grasp task from a scene camera, a wrist camera and proprioception.

The object's state is left out of the observation (`--obs-types handPose,handDofPos`), so a policy must
see the drawer (`--task OpenDrawer-v0`, the default: `bc_rnn` and `cql_ext` against issue 29's goals) or
the door (`--task OpenDoor-v0`: `bc_rnn` and `cql`, beside their low-dimensional cells of Table 6.5).
The pipeline is the real one, in the CPU setting of docs/policies.md ("On a CPU"):

1. 200 human-proxy demos with the `front` and `wrist` cameras at 84x84 (`lerobot-histcql-demos --cameras`,
   seed 0), converted with `lerobot-histcql-convert teleop` (video features);
2. a camera encoder trained once: `bc` end to end from the frames (`--encoder-steps` updates, batch 64,
   random crops), evaluated once at its end;
3. each method and seed from that encoder, frozen (`--policy.vision_encoder_path`,
   `--policy.freeze_vision_encoder=true`: the fast trainer encodes every frame once and trains on the
   features), with the study's `cpu` settings (`cql`, `cql_ext`: the `cql_cpu_warm_start` preset's settings,
   `cql_ext` with history 2; `bc_rnn`: batch 64), 20,000 updates, 20 rollouts every 2,000 in the env with
   the same cameras.

Each step is skipped when its `summary.json` exists and resumed (`--resume=true`) from a checkpoint
otherwise, so the script can be stopped and started again. It writes `image_learning.json`, `.md` and
`.png` (maximum success per run, mean ± sample std over seeds, the evaluations, wall times) into
`--results` (for OpenDoor `image_learning_opendoor.*`):

    .venv/bin/python benchmarks/image_learning.py --out image_output [--seeds 0,1,2] [--only cql_ext]
    .venv/bin/python benchmarks/image_learning.py --task OpenDoor-v0 --out image_output
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import yaml  # noqa: E402
from _common import BIN, make_demo_dataset, run_cli, table  # noqa: E402

from lerobot_histcql.study.flags import as_flags  # noqa: E402
from lerobot_histcql.study.presets import training_preset_flags  # noqa: E402
from lerobot_histcql.warm_start import method_max_success  # noqa: E402

OBS_TYPES = (
    "handPose",
    "handDofPos",
)  # no object state (drawerOpening, handlePose): the cameras must show it
CAMERAS = ("front", "wrist")
PRESET = Path(__file__).resolve().parents[1] / "lerobot_histcql" / "presets" / "cql_cpu_warm_start.yaml"
# The preset's settings as flags, as the study passes them (with --config_path, LeRobot's parser would
# read the env's list flags as JSON only)
CQL_CPU = as_flags(training_preset_flags(yaml.safe_load(PRESET.read_text())))
METHODS = {
    "bc_rnn": ["--policy.type=bc_rnn", "--batch_size=64"],
    "cql": ["--policy.type=cql", *CQL_CPU],
    "cql_ext": ["--policy.type=cql_ext", "--policy.sequence_length=2", *CQL_CPU],
}


@dataclass(frozen=True)
class TaskSetting:
    task: str
    object_state: str  # what the cameras must show instead
    methods: tuple[str, ...]
    goals: dict[str, float]  # issue 29's maximum success over 3 seeds, per method
    low_dim: dict[str, str]  # the method's low-dimensional cell (Table 6.5, the `cpu` preset), for beside it
    prefix: str  # of the work folder's run folders (OpenDrawer's runs predate --task and have none)
    results: str  # the results' file stem


TASKS = {
    "OpenDrawer-v0": TaskSetting(
        "OpenDrawer-v0", "drawer state", ("bc_rnn", "cql_ext"), {"bc_rnn": 0.9, "cql_ext": 0.8}, {}, "",
        "image_learning",
    ),
    "OpenDoor-v0": TaskSetting(
        "OpenDoor-v0", "door state", ("bc_rnn", "cql"), {}, {"cql": "0.95 ± 0.05"}, "OpenDoor_",
        "image_learning_opendoor",
    ),
}  # fmt: skip


def env_flags(task: str, episodes: int) -> list[str]:
    return [
        "--env.type=grasp",
        f"--env.task={task}",
        f"--env.obs_types=[{','.join(OBS_TYPES)}]",
        f"--env.cameras=[{','.join(CAMERAS)}]",
        f"--eval.n_episodes={episodes}",
        "--eval.batch_size=10",
    ]


def partial_result(out: Path, warm_start_steps: int) -> dict:
    """What a stopped run has evaluated so far (its `metrics.jsonl`), in `summary.json`'s form, with
    `stopped_at`: its last logged step. The warm start's evaluations count as `lerobot-histcql-train`
    counts them: not for the maximum."""
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    evaluations = [
        {
            "step": r["step"],
            "success_rate": r["eval/success_rate"],
            **({"warm_start": True} if r["step"] <= warm_start_steps else {}),
        }
        for r in records
        if "eval/success_rate" in r
    ]
    return {
        "evaluations": evaluations,
        "max_success_rate": method_max_success(evaluations),
        "stopped_at": max((r["step"] for r in records), default=0),
    }


def train(
    out: Path, dataset: Path, repo_id: str, args: list[str], log: Path, report_only: bool = False
) -> dict:
    """One `lerobot-histcql-train` run into `out`, or its summary if it has finished (with `report_only`,
    what it has so far: `partial_result`); its wall seconds."""
    summary = out / "summary.json"
    if not summary.is_file() and report_only:
        warm = [int(a.split("=")[1]) for a in args if a.startswith("--policy.bc_start_steps=")]
        return partial_result(out, warm[-1] if warm else 0) | {"wall_s": None}
    if not summary.is_file():
        command = [str(BIN / "lerobot-histcql-train"), f"--output_dir={out}", f"--dataset.root={dataset}"]
        saved = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        if saved.is_file():  # as the study resumes: the checkpoint's own config, the budget as asked now
            command += [
                f"--config_path={saved}",
                "--resume=true",
                *(a for a in args if a.startswith("--steps=")),
            ]
        else:
            command += [f"--dataset.repo_id={repo_id}", "--policy.device=cpu", "--wandb.enable=false", *args]
        start = time.perf_counter()
        run_cli(command, log)
        (out / "wall_s.txt").write_text(f"{time.perf_counter() - start:.0f}\n")
    result = json.loads(summary.read_text())
    wall = out / "wall_s.txt"
    result["wall_s"] = float(wall.read_text()) if wall.is_file() else None
    return result


def curve(result: dict) -> list[tuple[int, float]]:
    return [(int(e["step"]), float(e["success_rate"])) for e in result["evaluations"]]


def mean_std(values: list[float]) -> str:
    if not values:
        return "–"
    std = statistics.stdev(values) if len(values) > 1 else float("nan")
    return f"{statistics.mean(values):.2f} ± {std:.2f}" if len(values) > 1 else f"{values[0]:.2f} ± –"


def plot(setting: TaskSetting, runs: dict[str, dict[int, dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.5), squeeze=False)
    for ax, (method, seeds) in zip(axes[0], runs.items(), strict=True):
        for seed, result in sorted(seeds.items()):
            steps, success = zip(*curve(result), strict=True) if result["evaluations"] else ((), ())
            ax.plot(steps, success, marker="o", label=f"seed {seed}")
        if method in setting.goals:
            ax.axhline(setting.goals[method], color="grey", linestyle="--", linewidth=1, label="goal")
        ax.set(title=f"{method}, frozen encoder", xlabel="update", ylabel="success rate", ylim=(-0.05, 1.05))
        ax.legend(fontsize=8)
    fig.suptitle(
        f"{setting.task} from the front and wrist cameras + proprioception (no {setting.object_state})"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=sorted(TASKS), default="OpenDrawer-v0")
    parser.add_argument("--out", type=Path, default=Path("image_output"), help="work folder (data, runs)")
    parser.add_argument(
        "--results", type=Path, default=Path(__file__).resolve().parent / "results" / "images"
    )
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument(
        "--only", help="methods to run, of the task's (OpenDrawer: bc_rnn,cql_ext; OpenDoor: bc_rnn,cql)"
    )
    parser.add_argument("--num-demos", type=int, default=200)
    parser.add_argument("--encoder-steps", type=int, default=1500)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--eval-every", type=int, default=2000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="train nothing: report the runs as they are (stopped ones too)",
    )
    args = parser.parse_args()
    setting = TASKS[args.task]
    seeds = [int(s) for s in args.seeds.split(",")]
    methods = [m for m in (args.only or ",".join(setting.methods)).split(",") if m]
    unknown = sorted(set(methods) - set(setting.methods))
    if unknown:
        parser.error(f"--only: unknown methods {unknown}; {args.task}'s: {list(setting.methods)}")
    logs = args.out / "logs"
    name = args.task.removesuffix("-v0")
    repo_id = f"local/{name.lower()}_human{args.num_demos}_cameras"

    def env(episodes: int) -> list[str]:
        return env_flags(args.task, episodes)

    dataset = args.out / f"{name}_human{args.num_demos}_cameras"
    if not (dataset / "meta" / "info.json").is_file():
        make_demo_dataset(
            dataset, repo_id, args.task, "human", args.num_demos, OBS_TYPES, logs, cameras=CAMERAS
        )

    encoder_run = args.out / f"{setting.prefix}encoder_bc"
    encoder = train(
        encoder_run, dataset, repo_id,
        ["--policy.type=bc", "--batch_size=64", f"--steps={args.encoder_steps}", "--seed=0", "--save_freq=250",
         f"--env_eval_freq={args.encoder_steps}", *env(args.eval_episodes)],
        logs / f"{encoder_run.name}.log",
    )  # fmt: skip
    encoder_path = encoder_run / "checkpoints" / "last" / "pretrained_model"

    runs: dict[str, dict[int, dict]] = {}
    for seed in seeds:  # seed by seed, so that a stopped script has every method's first seeds
        for method in methods:
            run = args.out / f"{setting.prefix}{method}_seed{seed}"
            if args.report_only and not (run / "metrics.jsonl").is_file():
                continue  # never started
            runs.setdefault(method, {})[seed] = train(
                run, dataset, repo_id,
                [*METHODS[method], f"--steps={args.steps}", f"--seed={seed}",
                 f"--policy.vision_encoder_path={encoder_path}", "--policy.freeze_vision_encoder=true",
                 f"--env_eval_freq={args.eval_every}", *env(args.eval_episodes)],
                logs / f"{run.name}.log", args.report_only,
            )  # fmt: skip

    rows = []
    record = {"task": args.task, "obs_types": OBS_TYPES, "cameras": CAMERAS, "num_demos": args.num_demos}
    record["encoder"] = {
        "steps": args.encoder_steps,
        "wall_s": encoder["wall_s"],
        "evaluations": encoder["evaluations"],
    }
    record["methods"] = {}
    for method, by_seed in runs.items():
        per_seed = [r["max_success_rate"] for r in by_seed.values()]  # None: no evaluation past a warm start
        maxima = [m for m in per_seed if m is not None]
        walls = [r["wall_s"] for r in by_seed.values() if r["wall_s"] is not None]
        record["methods"][method] = {
            "seeds": {s: {"max_success": r["max_success_rate"], "evaluations": curve(r), "wall_s": r["wall_s"]}
                      for s, r in by_seed.items()},
            "max_success_mean_std": mean_std(maxima),
            "goal": setting.goals.get(method),
            "low_dim": setting.low_dim.get(method),
        }  # fmt: skip
        stopped = [f"seed {s} at step {r['stopped_at']}" for s, r in by_seed.items() if "stopped_at" in r]
        record["methods"][method]["stopped"] = stopped
        goal = setting.goals.get(method)
        beside = (
            [f">= {goal}", f"{sum(m >= goal for m in maxima)} of {len(seeds)}"]
            if setting.goals
            else [setting.low_dim.get(method, "–")]
        )
        rows.append([
            method + (f" (unfinished: {', '.join(stopped)})" if stopped else ""),
            ", ".join("–" if m is None else f"{m:.2f}" for m in per_seed), mean_std(maxima), *beside,
            f"{statistics.median(walls) / 60:.0f}" if walls else "–",
        ])  # fmt: skip
    beside = ["goal", "seeds at the goal"] if setting.goals else ["low-dim state (Table 6.5, `cpu`)"]
    header = ["method", "max success per seed", "mean ± sample std", *beside, "min/run (median)"]
    text = table(rows, header)
    encoder_success = encoder["evaluations"][-1]["success_rate"] if encoder["evaluations"] else float("nan")
    print(f"encoder: bc from the frames, {args.encoder_steps} updates, success {encoder_success:.2f}, "
          f"{(encoder['wall_s'] or 0) / 60:.0f} min")  # fmt: skip
    print(text)

    args.results.mkdir(parents=True, exist_ok=True)
    (args.results / f"{setting.results}.json").write_text(json.dumps(record, indent=2) + "\n")
    curves = [
        f"- {method} seed {seed}: "
        + ", ".join(f"{step}: {success:.2f}" for step, success in curve(result))
        + ("" if result.get("wall_s") is None else f" ({result['wall_s'] / 60:.0f} min)")
        for method, by_seed in runs.items()
        for seed, result in sorted(by_seed.items())
    ]
    (args.results / f"{setting.results}.md").write_text(
        f"# {args.task} from cameras (front + wrist, 84x84) and proprioception, no {setting.object_state}\n\n"
        f"`{' '.join(sys.argv)}` ({os.cpu_count()}-core {platform.machine()} CPU, "
        f"{time.strftime('%Y-%m-%d')}; wall times depend on what else ran)\n\n"
        f"Encoder: `bc` from the frames, {args.encoder_steps} updates, success {encoder_success:.2f} at its "
        "end; then each run with it frozen and its features cached. Maximum success over the periodic "
        "evaluations (20 episodes each; a warm start's evaluations not counted).\n\n"
        f"```\n{text}\n```\n\nSuccess at each evaluation (step: success):\n\n" + "\n".join(curves) + "\n"
    )
    if runs:
        plot(setting, runs, args.results / f"{setting.results}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
