"""Where a study's runs execute: here, `jobs` at a time, or as tasks on a Ray cluster.

Both launchers first prepare each dataset once, then hand out the jobs: a run, or the runs of a seed
group that train in one process (`seed_groups`, the spec's `batch_seeds`), one job either way (one
thread here with one job's cores, one Ray task). Each job is `seed_groups.execute_job`, so a run
behaves the same wherever it executes (Ray needs the study folder on a filesystem every node sees).
A progress bar counts finished runs and shows what is active.

A Ray node lost mid-run (its machine gone, its processes killed) takes its runs' tasks with it: Ray
starts them again on the nodes left (`RUN_RETRIES`), where the job takes its runs' locks once the
dead holder's are released and resumes the training from the last checkpoint. A run that failed on its
own (`StageFailed`) is not retried.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path

from tqdm import tqdm

from lerobot_histcql.study.datasets import prepare_dataset
from lerobot_histcql.study.model import RunSpec
from lerobot_histcql.study.processes import StageFailed, StudyInterrupted
from lerobot_histcql.study.records import DONE
from lerobot_histcql.study.seed_groups import execute_job, seed_groups
from lerobot_histcql.study.sources import DataSource

POLL_S = 2.0
RUN_RETRIES = 3  # Ray's retries after a node or worker death; a command that failed is never retried


def available_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def threads_per_job(jobs: int) -> int:
    """The cores divided between the jobs (at least one thread each)."""
    return max(1, available_cores() // max(1, jobs))


def _active_step(root: Path, run: RunSpec) -> str:
    """`train 1200/5000` or `eval` for a run in progress, from its files (no messages needed)."""
    run_dir = root / "runs" / run.id
    if not (run_dir / "run.json").is_file():
        return "queued"
    if (run_dir / "train" / "summary.json").is_file():
        return "eval"
    metrics = run_dir / "train" / "metrics.jsonl"
    step = 0
    if metrics.is_file():
        with metrics.open("rb") as f:
            f.seek(max(0, metrics.stat().st_size - 4096))
            lines = f.read().decode(errors="replace").splitlines()
        for line in reversed(lines):
            try:
                step = int(json.loads(line)["step"])
                break
            except (ValueError, KeyError):
                continue
    return f"train {step}/{run.steps}"


class _Progress:
    def __init__(self, root: Path, runs: list[RunSpec], show: bool) -> None:
        self.root = root
        finished = sum((root / "runs" / r.id / DONE).is_file() for r in runs)
        self.bar = tqdm(total=len(runs), initial=finished, desc="study runs", unit="run", disable=not show)
        self.postfix = ""

    def update(self, active: list[RunSpec], finished: int = 0) -> None:
        states = [(r, _active_step(self.root, r)) for r in active]
        running = [
            f"{r.dataset.task_label}/{r.method.name}/s{r.seed}: {s}" for r, s in states if s != "queued"
        ]
        queued = len(states) - len(running)
        postfix = "; ".join(running[:3]) + (f" ({queued} queued)" if queued else "")
        if finished or postfix != self.postfix:  # a log file gets a line per change, not per poll
            self.postfix = postfix
            self.bar.update(finished)
            self.bar.set_postfix_str(postfix, refresh=True)

    def close(self) -> None:
        self.bar.close()


def _split_done(runs: list[RunSpec], root: Path) -> tuple[list[RunSpec], list[dict]]:
    """The runs still to do, and a `skipped` result for each finished one."""
    done = {r.id for r in runs if (root / "runs" / r.id / DONE).is_file()}
    return [r for r in runs if r.id not in done], [{"id": i, "status": "skipped"} for i in sorted(done)]


def _unique_datasets(runs: list[RunSpec]) -> list[DataSource]:
    return list({r.dataset.dataset_id: r.dataset for r in runs}.values())


def prepare_datasets(datasets: list[DataSource], root: Path, jobs: int, progress: bool = True) -> None:
    """Record and convert `datasets`, `jobs` at a time (each dataset once, however many runs use it)."""
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(prepare_dataset, d, root, threads_per_job(jobs)) for d in datasets]
        for future in tqdm(futures, desc="datasets", unit="dataset", disable=not progress or not datasets):
            future.result()


def run_local(runs: list[RunSpec], root: Path, jobs: int, prov: dict, progress: bool = True) -> list[dict]:
    """`jobs` runs at once in this process' threads, each run's commands with cores/jobs threads."""
    threads = threads_per_job(jobs)
    todo, skipped = _split_done(runs, root)
    prepare_datasets(_unique_datasets(todo), root, jobs, progress)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        bar = _Progress(root, runs, progress)
        pending: dict[Future, list[RunSpec]] = {
            pool.submit(execute_job, job, root, threads, prov): job for job in seed_groups(todo)
        }
        results = _drain(pending, bar, lambda f: f.result(), lambda fs: wait(fs, POLL_S, FIRST_COMPLETED)[0])
    return skipped + results


def _drain(pending: dict, bar: _Progress, get: Callable, wait_some: Callable) -> list[dict]:
    """Collect results as jobs finish (a list of results each); a failed job is reported with the
    others, not fatal to them."""
    results = []
    try:
        while pending:
            done = wait_some(list(pending))
            finished = 0
            for handle in done:
                job = pending.pop(handle)
                finished += len(job)
                try:
                    results.extend(get(handle))
                except StageFailed as e:
                    results.extend({"id": r.id, "status": "failed", "error": str(e)} for r in job)
                except StudyInterrupted:
                    results.extend({"id": r.id, "status": "interrupted"} for r in job)
            bar.update([r for job in pending.values() for r in job], finished)
    finally:
        bar.close()
    return results


def _start_local_ray(ray, attempts: int = 3) -> None:
    """A local Ray instance of its own with this machine's cores (`address="local"`: never a cluster
    someone else started here with `ray start`). Ray gives its raylet 30 s to register, which a busy
    machine can miss: then start it again."""
    for attempt in range(attempts):
        try:
            ray.init(
                address="local", num_cpus=available_cores(), include_dashboard=False, log_to_driver=False
            )
            return
        except Exception as e:  # Ray raises a bare Exception for this timeout
            ray.shutdown()
            if "timed out during startup" not in str(e) or attempt == attempts - 1:
                raise


def run_ray(
    runs: list[RunSpec],
    root: Path,
    jobs: int,
    prov: dict,
    address: str | None = None,
    cpus_per_run: int | None = None,
    progress: bool = True,
) -> list[dict]:
    """The same runs as Ray tasks: on the cluster at `address`, or on a local instance with this
    machine's cores; each task reserves `cpus_per_run` CPUs (default: the cores divided by `jobs`)."""
    try:
        import ray
    except ImportError as e:
        raise SystemExit(
            "--launcher ray needs Ray: pip install 'lerobot_policy_histcql[ray]' (or pip install ray)"
        ) from e
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            _start_local_ray(ray)
    threads = cpus_per_run or threads_per_job(jobs)
    try:
        remote_dataset = ray.remote(num_cpus=threads)(prepare_dataset)
        remote_job = ray.remote(num_cpus=threads, max_retries=RUN_RETRIES)(execute_job)
        todo, skipped = _split_done(runs, root)
        ray.get([remote_dataset.remote(d, root, threads) for d in _unique_datasets(todo)])
        bar = _Progress(root, runs, progress)
        pending = {remote_job.remote(job, root, threads, prov): job for job in seed_groups(todo)}

        def get(ref):
            try:
                return ray.get(ref)
            except ray.exceptions.RayTaskError as e:
                cause = e.as_instanceof_cause()
                if isinstance(cause, StageFailed):
                    raise StageFailed(str(cause)) from None
                raise

        return skipped + _drain(
            pending, bar, get, lambda refs: ray.wait(refs, num_returns=1, timeout=POLL_S)[0]
        )
    finally:
        if started_here:
            ray.shutdown()
