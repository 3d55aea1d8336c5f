"""One study run through the real commands, resumable at every stage.

Layout of a study folder:

    datasets/                           recorded demos and converted datasets (`datasets.py`)
    runs/<run_id>/run.json              resolved config: dataset, method, flags, commands, seeds
    runs/<run_id>/provenance.json       package versions, git revision, host, CPU; `executions`: the node
                                        of each invocation that worked on the run (a resumed run has several)
    runs/<run_id>/train/                `lerobot-histcql-train` output (metrics.jsonl, summary.json, checkpoints)
    runs/<run_id>/eval_<last|best>/     `lerobot-eval` output (eval_info.json)
    runs/<run_id>/result.json           what the report reads (`records.RunResult`); then `done`, written last
    runs/<run_id>/logs/<stage>.log      each command's output
    studies/<name>.json                 each spec run into the folder, with its run ids

Every stage checks its own output first, so re-running after a crash or a kill repeats only
unfinished work: a trained run is not retrained, an interrupted one continues from its last
checkpoint (`--resume=true`), and an evaluation without its `eval_info.json` is redone.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from filelock import FileLock, Timeout

from lerobot_histcql.atomic import atomic_write_json
from lerobot_histcql.study.commands import eval_command, resume_command, train_command
from lerobot_histcql.study.datasets import prepare_dataset
from lerobot_histcql.study.model import RunSpec
from lerobot_histcql.study.outputs import read_reevaluation, read_training
from lerobot_histcql.study.processes import RUNNING, StageFailed, run_command
from lerobot_histcql.study.provenance import execution
from lerobot_histcql.study.records import DONE, ReEvaluation, RunResult, read_json, read_record, write_result

__all__ = ["DONE", "StageFailed", "execute_run", "prepare_dataset"]


def checkpoint(run_dir: Path, which: str) -> Path:
    return run_dir / "train" / "checkpoints" / which / "pretrained_model"


def trained(run_dir: Path) -> bool:
    return (run_dir / "train" / "summary.json").is_file()


def train(run: RunSpec, run_dir: Path, dataset: Path, threads: int | None) -> None:
    out = run_dir / "train"
    if trained(run_dir):
        return
    config = checkpoint(run_dir, "last") / "train_config.json"
    if config.is_file():
        args = resume_command(run, config, dataset, out)
    else:
        shutil.rmtree(out, ignore_errors=True)  # killed before its first checkpoint: start over
        args = train_command(run, dataset, out)
    run_command(args, run_dir / "logs" / "train.log", threads, f"run {run.id}")


def _evaluate(
    run: RunSpec, run_dir: Path, dataset: Path, which: str, threads: int | None
) -> ReEvaluation | None:
    saved = checkpoint(run_dir, which)
    if not saved.is_dir() or run.evaluation.final_episodes == 0:
        return None  # no best checkpoint without evaluations or a validation split
    out = run_dir / f"eval_{which}"
    info_file = out / "eval_info.json"
    if not info_file.is_file():
        shutil.rmtree(out, ignore_errors=True)
        args = eval_command(run, saved, out, dataset)
        run_command(args, run_dir / "logs" / f"eval_{which}.log", threads, run.id)
    return read_reevaluation(info_file, run.evaluation.final_seed(run.seed))


def run_config(run: RunSpec, root: Path, run_dir: Path, dataset: Path) -> dict:
    """`run.json`: the run, the commands that make it and the seeds behind its numbers."""
    evals = {
        f"eval_{w}": eval_command(run, checkpoint(run_dir, w), run_dir / f"eval_{w}", dataset)
        for w in run.evaluation.checkpoints
    }
    demos = run.dataset.demos_id
    return run.to_dict() | {
        "commands": {"train": train_command(run, dataset, run_dir / "train"), **evals},
        "seeds": {
            "train": run.seed,
            "demo_seed": run.dataset.demo_seed,
            "demo_episode_seeds": f"datasets/{demos}.json",
            "demos_sha256": read_json(root / "datasets" / f"{demos}.json").get("sha256"),
            "final_eval_start_seed": run.evaluation.final_seed(run.seed),
            "final_eval_episodes": run.evaluation.final_episodes,
        },
    }


def _executions(run_dir: Path) -> list[dict]:
    """The nodes earlier invocations ran this run on (none for a new run)."""
    try:
        return read_json(run_dir / "provenance.json").get("executions", [])
    except (OSError, ValueError):
        return []


def record_start(
    run: RunSpec, root: Path, run_dir: Path, dataset: Path, prov: dict, seed_group: dict | None = None
) -> dict:
    """`run.json` and `provenance.json` with this invocation's execution (and, for a run its seed group
    trains now, that group: `seed_groups`); the run's config."""
    config = run_config(run, root, run_dir, dataset)
    atomic_write_json(run_dir / "run.json", config)
    this = execution() | ({"seed_group": seed_group} if seed_group else {})
    atomic_write_json(run_dir / "provenance.json", prov | {"executions": _executions(run_dir) + [this]})
    return config


def finish_run(
    run: RunSpec, run_dir: Path, dataset: Path, config: dict, threads: int | None, start: float
) -> RunResult:
    """The trained run's evaluations and its result (then `done`); `start` is when this invocation began
    working on it."""
    result: RunResult = {"id": run.id} | read_training(run_dir / "train", run)
    for which in run.evaluation.checkpoints:
        result[f"{which}_eval"] = _evaluate(run, run_dir, dataset, which, threads)
    result["seeds"] = config["seeds"] | {
        "periodic_eval_start_seeds": [e.get("start_seed") for e in result["evaluations"]]
    }
    result["wall_s_this_invocation"] = time.perf_counter() - start
    write_result(run_dir, result)
    return result


def _run_stages(run: RunSpec, root: Path, run_dir: Path, threads: int | None, prov: dict) -> RunResult:
    dataset = prepare_dataset(run.dataset, root, threads)
    config = record_start(run, root, run_dir, dataset, prov)
    start = time.perf_counter()
    train(run, run_dir, dataset, threads)
    return finish_run(run, run_dir, dataset, config, threads, start)


LOCK_POLL_S = 1.0


def run_lock(run_dir: Path) -> FileLock:
    return FileLock(str(run_dir / ".lock"))


def _lock_run(run_dir: Path) -> FileLock:
    """The run's lock, waited for while another invocation holds it (polling, so a signal to this
    study still stops it): two invocations on one folder train each run once, and both finish."""
    lock = run_lock(run_dir)
    while True:
        RUNNING.raise_if_stopped()
        try:
            lock.acquire(timeout=LOCK_POLL_S)
            return lock
        except Timeout:
            continue


def skipped(run_dir: Path) -> dict:
    return read_record(run_dir / "result.json") | {"status": "skipped"}


def execute_run(run: RunSpec, root: Path, threads: int | None, prov: dict) -> dict:
    """Run `run` to completion (or finish what an earlier invocation started); returns its result.

    A run another invocation holds is waited for; finished there, it is `skipped` here."""
    run_dir = root / "runs" / run.id
    if (run_dir / DONE).is_file():
        return skipped(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = _lock_run(run_dir)
    try:
        if (run_dir / DONE).is_file():  # finished by the invocation that held the lock
            return skipped(run_dir)
        return _run_stages(run, root, run_dir, threads, prov) | {"status": "finished"}
    finally:
        lock.release()
