"""A method's seeds trained in one `lerobot-histcql-train --seeds` process (the spec's `batch_seeds`).

Runs that differ in their seed only (`RunSpec.seed_group_key`) form a seed group, and a group is one
job of a launcher: one process with one job's cores, one Ray task. Only the training is shared: each
run keeps its folder, lock, `run.json`, evaluations, result and export as a run trained alone, its
training written into its own `train/` (`--seed_output_dirs`), as a separate run writes it.

- Locks: the group takes its runs' locks in the order of their ids, none waited for; a run another
  invocation holds is left out of the group and, once the group is done, waited for as a run alone
  (`execute_run`: skipped when the holder finished it). Never waiting while holding a lock, two
  invocations cannot wait on each other.
- Resume: of the runs still to train, the largest set in one state (all new, or all with their last
  checkpoint at one step) trains together; any other (at another step) trains alone, as does a group
  of one.
- Records: each run the group trains has `seed_group` (`runs`, `seeds`) in this invocation's entry of
  its `provenance.json` `executions`; the process' output is the first run's `logs/train.log`, which the
  others' `logs/train.log` name.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from filelock import FileLock, Timeout

from lerobot_histcql.study.commands import group_resume_command, group_train_command
from lerobot_histcql.study.datasets import prepare_dataset
from lerobot_histcql.study.model import RunSpec
from lerobot_histcql.study.processes import StageFailed, run_command
from lerobot_histcql.study.records import is_finished, read_json
from lerobot_histcql.study.runner import (
    checkpoint,
    execute_run,
    finish_run,
    record_start,
    run_lock,
    skipped,
    train,
    trained,
)


def seed_groups(runs: list[RunSpec]) -> list[list[RunSpec]]:
    """The launchers' jobs: the runs of each seed group together, in the spec's order; other runs alone."""
    jobs: dict[str, list[RunSpec]] = {}
    for run in runs:
        jobs.setdefault(run.seed_group_key if run.batch_seeds else run.id, []).append(run)
    return list(jobs.values())


def execute_job(runs: list[RunSpec], root: Path, threads: int | None, prov: dict) -> list[dict]:
    """One job of `seed_groups`: its runs' results, in their order."""
    if len(runs) == 1:
        return [execute_run(runs[0], root, threads, prov)]
    return execute_group(runs, root, threads, prov)


def _failed(run: RunSpec, error: StageFailed) -> dict:
    return {"id": run.id, "status": "failed", "error": str(error)}


def _run_dir(root: Path, run: RunSpec) -> Path:
    return root / "runs" / run.id


def execute_group(runs: list[RunSpec], root: Path, threads: int | None, prov: dict) -> list[dict]:
    """A seed group's runs to completion (see the module doc); a result per run, in `runs`' order."""
    results: dict[str, dict] = {}
    locks: list[FileLock] = []
    try:
        held = []
        for run in sorted(runs, key=lambda r: r.id):
            _run_dir(root, run).mkdir(parents=True, exist_ok=True)
            lock = run_lock(_run_dir(root, run))
            try:
                lock.acquire(timeout=0)
            except Timeout:
                continue  # another invocation's: waited for below, alone
            locks.append(lock)
            held.append(run)
        todo = []
        for run in [r for r in runs if r in held]:
            if is_finished(_run_dir(root, run)):
                results[run.id] = skipped(_run_dir(root, run))
            else:
                todo.append(run)
        results |= _train_and_finish(todo, root, threads, prov)
    finally:
        for lock in locks:
            lock.release()
    for run in runs:
        if run.id not in results:
            try:
                results[run.id] = execute_run(run, root, threads, prov)
            except StageFailed as e:
                results[run.id] = _failed(run, e)
    return [results[r.id] for r in runs]


def _training_state(run_dir: Path) -> str:
    """Where a run's training starts: `new`, or the step of the last checkpoint it continues from."""
    last = checkpoint(run_dir, "last")
    if not (last / "train_config.json").is_file():
        return "new"
    try:
        return f"step {read_json(last.parent / 'training_state' / 'training_step.json')['step']}"
    except (OSError, ValueError, KeyError):
        return f"unknown step of {run_dir.name}"  # in no group: the trainer alone says what is wrong


def _together(runs: list[RunSpec], root: Path) -> list[RunSpec]:
    """The largest set of `runs` still to train from one state; none when fewer than two."""
    by_state: dict[str, list[RunSpec]] = {}
    for run in runs:
        if not trained(_run_dir(root, run)):
            by_state.setdefault(_training_state(_run_dir(root, run)), []).append(run)
    largest = max(by_state.values(), key=len, default=[])
    return largest if len(largest) > 1 else []


def _train_together(runs: list[RunSpec], root: Path, dataset: Path, threads: int | None) -> None:
    dirs = [_run_dir(root, r) for r in runs]
    outs = [d / "train" for d in dirs]
    config = checkpoint(dirs[0], "last") / "train_config.json"
    if config.is_file():
        args = group_resume_command(runs, config, dataset, outs)
    else:
        for out in outs:
            shutil.rmtree(out, ignore_errors=True)  # killed before the first checkpoint: start over
        args = group_train_command(runs, dataset, outs)
    log = dirs[0] / "logs" / "train.log"
    for run_dir in dirs[1:]:
        (run_dir / "logs").mkdir(parents=True, exist_ok=True)
        with (run_dir / "logs" / "train.log").open("a") as f:
            f.write(f"\n$ {' '.join(args)}\n(one process for the seed group; its output: {log})\n")
    run_command(args, log, threads, f"seed group {', '.join(r.id for r in runs)}")


def _train_and_finish(runs: list[RunSpec], root: Path, threads: int | None, prov: dict) -> dict[str, dict]:
    """Train `runs` (held, unfinished) together where they can be, alone otherwise, then evaluate and
    record each; a failure fails the runs it concerns only."""
    if not runs:
        return {}
    dataset = prepare_dataset(runs[0].dataset, root, threads)  # one dataset: they differ in the seed only
    together = _together(runs, root)
    group = {"runs": [r.id for r in together], "seeds": [r.seed for r in together]}
    configs = {
        r.id: record_start(r, root, _run_dir(root, r), dataset, prov, group if r in together else None)
        for r in runs
    }
    start = time.perf_counter()
    results: dict[str, dict] = {}
    if together:
        try:
            _train_together(together, root, dataset, threads)
        except StageFailed as e:
            results |= {r.id: _failed(r, e) for r in together}
    for run in [r for r in runs if r.id not in results]:
        run_dir = _run_dir(root, run)
        try:
            train(run, run_dir, dataset, threads)  # nothing to do for a run trained above or before
            result = finish_run(run, run_dir, dataset, configs[run.id], threads, start)
            results[run.id] = result | {"status": "finished"}
        except StageFailed as e:
            results[run.id] = _failed(run, e)
    return results
