"""One study run through the real commands, resumable at every stage.

Layout of a study folder:

    datasets/<demos_id>.hdf5, .json     recorded demos (`lerobot-histcql-demos`, or
                                        `lerobot-histcql-robomimic-demos`), their lengths, seeds and
                                        SHA-256 (`demo_record`);
                                        a robomimic file given by path is read where it lies (only
                                        the .json: its path, size, SHA-256 and demo lengths)
    datasets/<dataset_id>/              the LeRobotDataset (`lerobot-histcql-convert teleop|robomimic`)
    runs/<run_id>/run.json              resolved config: dataset, method, flags, commands, seeds
    runs/<run_id>/provenance.json       package versions, git revision, host, CPU
    runs/<run_id>/train/                `lerobot-histcql-train` output (metrics.jsonl, summary.json, checkpoints)
    runs/<run_id>/eval_<last|best>/     `lerobot-eval` output (eval_info.json)
    runs/<run_id>/result.json           what the report reads; then `done`, written last
    runs/<run_id>/logs/<stage>.log      each command's output
    studies/<name>.json                 each spec run into the folder, with its run ids

Every stage checks its own output first, so re-running after a crash or a kill repeats only
unfinished work: a trained run is not retrained, an interrupted one continues from its last
checkpoint (`--resume=true`), and an evaluation without its `eval_info.json` is redone.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import math
import os
import platform
import shutil
import signal
import socket
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from lerobot_histcql.study.spec import DatasetSpec, RobomimicDatasetSpec, RunSpec, flag_value

BIN = Path(sys.executable).parent
DONE = "done"
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")
VERSIONED = ("lerobot_policy_histcql", "lerobot", "torch", "numpy", "mujoco", "gymnasium", "h5py", "ray")


class StageFailed(RuntimeError):
    """A command of a run failed; the message names the run, the command and its log."""


def write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    return json.loads(path.read_text())


_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None
PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    # A study killed with SIGKILL must not leave a trainer writing into a run folder that the next
    # invocation resumes: Linux delivers SIGKILL to the child when its parent goes away. (libc is
    # loaded at import: the child of a threaded parent must not take the dynamic loader's lock.)
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def command_env(threads: int | None) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("HF_HUB_OFFLINE", "1")
    env.setdefault("WANDB_MODE", "disabled")
    env.setdefault("TQDM_MININTERVAL", "10")  # the logs keep a few progress lines, not thousands
    if threads:
        env |= dict.fromkeys(THREAD_VARS, str(threads))
    return env


def run_command(args: list[str], log: Path, threads: int | None, what: str) -> None:
    """Run one of the project's commands with its output in `log`; on failure raise naming both."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        f.write(f"\n$ {' '.join(args)}\n")
        f.flush()
        preexec = _die_with_parent if _libc is not None else None
        proc = subprocess.run(
            args,
            stdout=f,
            stderr=subprocess.STDOUT,
            env=command_env(threads),
            preexec_fn=preexec,
            check=False,
        )
    if proc.returncode != 0:
        tail = log.read_text(errors="replace").splitlines()[-15:]
        raise StageFailed(
            f"{what}: {Path(args[0]).name} failed (exit {proc.returncode}); log {log}:\n" + "\n".join(tail)
        )


def _cpu_model() -> str:
    """The CPU's model name (demos and training differ in their last bits across CPUs)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict:
    versions = {}
    for dist in VERSIONED:
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    repo = Path(__file__).resolve().parents[2]
    git = {"revision": None, "dirty": None}
    try:
        rev = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True)
        if rev.returncode == 0:
            status = subprocess.run(
                ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
            )
            git = {"revision": rev.stdout.strip(), "dirty": bool(status.stdout.strip())}
    except OSError:
        pass
    return {
        "versions": versions,
        "git": git,
        "python": sys.version.split()[0],
        "host": socket.gethostname(),
        "cpu": _cpu_model(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


# ---- datasets ---------------------------------------------------------------------------------------


def demo_record(hdf5: Path) -> dict:
    """The demos' lengths, episode seeds and a SHA-256 over their arrays (`sha256`).

    The same recording command can record other demos on another CPU: floating point differs there
    in its last bits, and a marginal grasp may then fail or take longer (seen on LiftObject's machine
    demos). Each run keeps the digest of the demos it trained on, so such recordings are told apart.
    """
    import h5py

    digest = hashlib.sha256()

    def add(name: str, node) -> None:
        if isinstance(node, h5py.Dataset):
            digest.update(name.encode())
            digest.update(node[()].tobytes())

    with h5py.File(hdf5, "r") as f:
        demos = sorted((k for k in f["data"] if k.startswith("demo_")), key=lambda k: int(k.split("_")[-1]))
        lengths = [int(f["data"][d].attrs["num_samples"]) for d in demos]
        # gym-grasp demos store their episode seed; robomimic's files do not
        seeds = [int(f["data"][d].attrs["seed"]) if "seed" in f["data"][d].attrs else None for d in demos]
        for d in demos:
            f["data"][d].visititems(lambda name, node, d=d: add(f"{d}/{name}", node))
    return {"lengths": lengths, "seeds": seeds, "sha256": digest.hexdigest()}


def _demo_command(ds: DatasetSpec | RobomimicDatasetSpec, demos: Path) -> list[str]:
    """The recording command of generated demos (gym-grasp's, or the scripted robosuite expert's)."""
    from gym_grasp.demos import DEMO_SEED_BASE

    if isinstance(ds, RobomimicDatasetSpec):
        # episode seeds far above the evaluations' (start_seed + i), as gym-grasp's demos
        first_seed = DEMO_SEED_BASE + ds.demo_seed * 1_000_003
        args = [
            str(BIN / "lerobot-histcql-robomimic-demos"),
            *(ds.task, "--output", str(demos), "--num-demos", str(ds.num_demos)),
            *("--seed", str(first_seed), "--overwrite"),  # a file left by a kill before its .json
        ]
    else:
        args = [
            str(BIN / "lerobot-histcql-demos"),
            *("--task", ds.task, "--demonstrator", ds.demonstrator),
            *("--num-demos", str(ds.num_demos), "--seed", str(ds.demo_seed)),
            *("--out", str(demos), "--no-progress"),
        ]
    for key, value in ds.demo_args:
        args += [f"--{key.replace('_', '-')}", flag_value(value)]
    return args


def _convert_flags(ds: DatasetSpec | RobomimicDatasetSpec) -> tuple[str, list[str]]:
    """`lerobot-histcql-convert`'s format and its observation flags for `ds`."""
    if isinstance(ds, RobomimicDatasetSpec):
        keys = [("--state-keys", ds.state_keys), ("--env-state-keys", ds.env_state_keys)]
        return "robomimic", [a for flag, k in keys if k is not None for a in (flag, ",".join(k))]
    return "teleop", ["--obs-types", ",".join(ds.obs_types)]


def prepare_dataset(ds: DatasetSpec | RobomimicDatasetSpec, root: Path, threads: int | None = None) -> Path:
    """Record (or read) and convert `ds` once; concurrent callers (other jobs, other machines) wait on a lock."""
    datasets = root / "datasets"
    datasets.mkdir(parents=True, exist_ok=True)
    out = datasets / ds.dataset_id
    logs = datasets / "logs"
    with FileLock(str(datasets / f".{ds.dataset_id}.lock")):
        if (out / DONE).is_file():
            return out
        given = isinstance(ds, RobomimicDatasetSpec) and not ds.generated
        demos = Path(ds.file) if given else datasets / f"{ds.demos_id}.hdf5"
        with FileLock(str(datasets / f".{ds.demos_id}.lock")):
            if not (datasets / f"{ds.demos_id}.json").is_file():
                args = None if given else _demo_command(ds, demos)
                if args is not None:
                    run_command(args, logs / f"{ds.demos_id}.log", threads, f"demos {ds.demos_id}")
                info = demo_record(demos) | {"dataset": ds.to_dict(), "command": args}
                write_json_atomic(datasets / f"{ds.demos_id}.json", info)
        tmp = datasets / f".tmp-{ds.dataset_id}-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        fmt, flags = _convert_flags(ds)
        args = [
            str(BIN / "lerobot-histcql-convert"),
            *(fmt, str(demos), "--repo-id", f"study/{ds.dataset_id}", "--root", str(tmp)),
            *flags,
        ]
        run_command(args, logs / f"{ds.dataset_id}.log", threads, f"convert {ds.dataset_id}")
        (tmp / DONE).write_text(json.dumps({"command": args}))
        shutil.rmtree(out, ignore_errors=True)  # a folder left by a conversion killed mid-move
        os.replace(tmp, out)
    return out


# ---- runs -------------------------------------------------------------------------------------------


def _env_flags(run: RunSpec, dataset: Path, episodes: int) -> list[str]:
    """The env of `run`'s data: gym-grasp's task and observation types, or robosuite rebuilt from the
    converted robomimic dataset's `env_args` (one env at a time: a robosuite sim per batch slot costs
    its build time and memory, and CPU rollouts gain nothing from the batch)."""
    ev = run.evaluation
    if isinstance(run.dataset, RobomimicDatasetSpec):
        env = ["--env.type=robomimic", f"--env.dataset_root={dataset}"]
        batch_size = 1
    else:
        env = [
            "--env.type=grasp",
            f"--env.task={run.dataset.task}",
            f"--env.obs_types={flag_value(list(run.dataset.obs_types))}",
        ]
        batch_size = min(ev.batch_size, episodes)
    return [
        *env,
        f"--eval.n_episodes={episodes}",
        f"--eval.batch_size={batch_size}",
        "--eval.use_async_envs=false",
        *(f"--{k}={flag_value(v)}" for k, v in ev.env_overrides),
    ]


def train_command(run: RunSpec, dataset: Path, out: Path) -> list[str]:
    ev = run.evaluation
    args = [
        str(BIN / "lerobot-histcql-train"),
        f"--dataset.repo_id=study/{run.dataset.dataset_id}",
        f"--dataset.root={dataset}",
        f"--policy.type={run.method.policy}",
        f"--policy.device={run.device}",
        *run.train_flags,
        f"--steps={run.steps}",
        f"--seed={run.seed}",
        f"--save_freq={run.save_every}",
        f"--log_freq={run.log_every}",
        f"--env_eval_freq={ev.every}",
        *_env_flags(run, dataset, ev.episodes),
        f"--output_dir={out}",
    ]
    if ev.validation_split:
        args += [f"--dataset.eval_split={ev.validation_split}", f"--eval_steps={ev.validation_every}"]
    return args


def eval_command(run: RunSpec, checkpoint: Path, out: Path, dataset: Path) -> list[str]:
    ev = run.evaluation
    return [
        str(BIN / "lerobot-eval"),
        f"--policy.path={checkpoint}",
        f"--policy.device={run.device}",
        *_env_flags(run, dataset, ev.final_episodes),
        f"--seed={ev.final_seed(run.seed)}",
        f"--output_dir={out}",
    ]


def _train(run: RunSpec, run_dir: Path, dataset: Path, threads: int | None) -> None:
    out = run_dir / "train"
    if (out / "summary.json").is_file():
        return
    log = run_dir / "logs" / "train.log"
    config = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    if config.is_file():
        args = [
            str(BIN / "lerobot-histcql-train"),
            f"--config_path={config}",
            "--resume=true",
            f"--output_dir={out}",  # the study folder may have moved since the checkpoint
            f"--dataset.root={dataset}",
        ]
        if isinstance(run.dataset, RobomimicDatasetSpec):
            args.append(
                f"--env.dataset_root={dataset}"
            )  # the env is rebuilt from the dataset, wherever it is now
    else:
        shutil.rmtree(out, ignore_errors=True)  # killed before its first checkpoint: start over
        args = train_command(run, dataset, out)
    run_command(args, log, threads, f"run {run.id}")


def _evaluate(run: RunSpec, run_dir: Path, dataset: Path, which: str, threads: int | None) -> dict | None:
    checkpoint = run_dir / "train" / "checkpoints" / which / "pretrained_model"
    if not checkpoint.is_dir() or run.evaluation.final_episodes == 0:
        return None  # no best checkpoint without evaluations or a validation split
    out = run_dir / f"eval_{which}"
    info_file = out / "eval_info.json"
    if not info_file.is_file():
        shutil.rmtree(out, ignore_errors=True)
        run_command(
            eval_command(run, checkpoint, out, dataset),
            run_dir / "logs" / f"eval_{which}.log",
            threads,
            run.id,
        )
    overall = read_json(info_file)["overall"]
    n = int(overall["n_episodes"])
    successes = round(overall["pc_success"] / 100.0 * n)
    low, high = wilson_interval(successes, n)
    return {
        "success_rate": successes / n if n else math.nan,
        "successes": successes,
        "n_episodes": n,
        "start_seed": run.evaluation.final_seed(run.seed),
        "wilson95": [low, high],
    }


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a success rate (sound at 0 and n successes, unlike the normal one)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # At 0 (or n) successes the bound is exactly 0 (or 1); the formula leaves a rounding residue.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def method_evaluations(evaluations: list[dict]) -> list[dict]:
    """The evaluations behind a run's maximum: those the trainer marks `warm_start` (made during a BC
    warm start of the actor) measure BC, not the method."""
    return [e for e in evaluations if not e.get("warm_start")]


def read_training(train_dir: Path, run: RunSpec) -> dict:
    """Evaluations, validation losses and the best checkpoint of a finished training run.

    `summary.json`'s `evaluations` where the trainer writes them; otherwise (or for what they lack)
    the `eval/success_rate` records of `metrics.jsonl`, the last record of a step winning (a resumed
    run repeats the steps after its last checkpoint)."""
    summary = read_json(train_dir / "summary.json") if (train_dir / "summary.json").is_file() else {}
    records: dict[int, dict] = {}
    metrics = train_dir / "metrics.jsonl"
    if metrics.is_file():
        for line in metrics.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                records.setdefault(int(rec["step"]), {}).update(rec)
    evaluations = summary.get("evaluations")
    if not isinstance(evaluations, list) or not all("success_rate" in e for e in evaluations):
        evaluations = [
            {"step": step, "success_rate": rec["eval/success_rate"], "n_episodes": run.evaluation.episodes}
            for step, rec in sorted(records.items())
            if rec.get("eval/success_rate") is not None
        ]
    validation = [
        {"step": step, "loss": rec["val/loss"]}
        for step, rec in sorted(records.items())
        if rec.get("val/loss") is not None
    ]
    successes = [e["success_rate"] for e in evaluations]
    method_successes = [e["success_rate"] for e in method_evaluations(evaluations)]
    return {
        "evaluations": evaluations,
        "validation": validation,
        "max_success": max(method_successes) if method_successes else summary.get("max_success_rate"),
        "final_periodic_success": successes[-1] if successes else None,
        "best_checkpoint": summary.get("best") or {},
        "final_record": summary.get("final") or {},
    }


def execute_run(run: RunSpec, root: Path, threads: int | None, prov: dict) -> dict:
    """Run `run` to completion (or finish what an earlier invocation started); returns its result."""
    run_dir = root / "runs" / run.id
    if (run_dir / DONE).is_file():
        return read_json(run_dir / "result.json") | {"status": "skipped"}
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        lock = FileLock(str(run_dir / ".lock"), timeout=0)
        lock.acquire()
    except Timeout:
        return {"id": run.id, "status": "busy"}  # another invocation is running it right now
    try:
        dataset = prepare_dataset(run.dataset, root, threads)
        config = run.to_dict() | {
            "commands": {
                "train": train_command(run, dataset, run_dir / "train"),
                **{
                    f"eval_{w}": eval_command(
                        run,
                        run_dir / "train" / "checkpoints" / w / "pretrained_model",
                        run_dir / f"eval_{w}",
                        dataset,
                    )
                    for w in run.evaluation.checkpoints
                },
            },
            "seeds": {
                "train": run.seed,
                "demo_seed": run.dataset.demo_seed,
                "demo_episode_seeds": f"datasets/{run.dataset.demos_id}.json",
                "demos_sha256": read_json(root / "datasets" / f"{run.dataset.demos_id}.json").get("sha256"),
                "final_eval_start_seed": run.evaluation.final_seed(run.seed),
                "final_eval_episodes": run.evaluation.final_episodes,
            },
        }
        write_json_atomic(run_dir / "run.json", config)
        write_json_atomic(run_dir / "provenance.json", prov)
        start = time.perf_counter()
        _train(run, run_dir, dataset, threads)
        result = {"id": run.id} | read_training(run_dir / "train", run)
        for which in run.evaluation.checkpoints:
            result[f"{which}_eval"] = _evaluate(run, run_dir, dataset, which, threads)
        result["seeds"] = config["seeds"] | {
            "periodic_eval_start_seeds": [e.get("start_seed") for e in result["evaluations"]]
        }
        result["wall_s_this_invocation"] = time.perf_counter() - start
        write_json_atomic(run_dir / "result.json", result)
        write_json_atomic(run_dir / DONE, {"time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        return result | {"status": "finished"}
    finally:
        lock.release()
