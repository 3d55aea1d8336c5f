"""Study throughput: the same small grid run one at a time and with `--jobs 2`.

Each run is the real pipeline (`lerobot-histcql-train`, then `lerobot-eval` on the final
checkpoint); the dataset is recorded and converted once beforehand and copied into both study
folders, so both timings cover the runs only. With `--jobs N` each run's commands get cores/N
threads. Goal: >= 1.6x runs per minute with two jobs on 2 cores.

    .venv/bin/python benchmarks/bench_study.py [--runs 4] [--steps 300] [--out bench_study_output]

Prints one table (runs, wall time, runs per minute per launcher setting) and the ratio last.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import BIN, run_cli, table, timed_block  # noqa: E402


def spec(seeds: list[int], steps: int) -> dict:
    return {
        "name": "bench",
        "title": "study throughput grid",
        "seeds": seeds,
        "steps": steps,
        "datasets": [{"task": "OpenDrawer-v0", "demonstrator": "machine", "num_demos": 20}],
        "methods": [{"name": "CQL", "policy": "cql", "preset": "cpu"}],
        "evaluation": {
            "every": steps // 2,
            "episodes": 5,
            "final_episodes": 10,
            "checkpoints": ["last"],
            "batch_size": 5,
            "env_overrides": {"env.visualization_width": 64, "env.visualization_height": 64},
        },
    }


def timed_study(spec_file: Path, out: Path, jobs: int, log: Path) -> dict:
    """Wall time of one `run` and the other processes' CPU use meanwhile (this machine is shared)."""
    timing: dict = {}
    with timed_block(timing):
        run_cli(
            [str(BIN / "lerobot-histcql-study"), "run", str(spec_file), "--out", str(out)]
            + ["--jobs", str(jobs), "--no-progress"],
            log,
        )
    return timing


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=4, help="runs in the grid (seeds of one method)")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--out", type=Path, default=Path("bench_study_output"))
    args = p.parse_args()
    if args.out.exists():
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True)
    spec_file = args.out / "bench.yaml"
    spec_file.write_text(yaml.safe_dump(spec(list(range(args.runs)), args.steps), sort_keys=False))

    # The shared dataset, made once (a data-only variant of the spec: no methods).
    data_spec = args.out / "data.yaml"
    data_spec.write_text(yaml.safe_dump(spec([0], 2) | {"name": "data", "methods": []}, sort_keys=False))
    run_cli([str(BIN / "lerobot-histcql-study"), "run", str(data_spec), "--out", str(args.out / "data")])

    rows, wall = [], {}
    for jobs in (1, 2):
        out = args.out / f"jobs{jobs}"
        shutil.copytree(args.out / "data" / "datasets", out / "datasets")
        timing = timed_study(spec_file, out, jobs, args.out / f"jobs{jobs}.log")
        wall[jobs] = timing["wall_s"]
        rows.append(
            [f"--jobs {jobs}", str(args.runs), f"{wall[jobs]:.1f}", f"{args.runs / wall[jobs] * 60:.2f}"]
            + [f"{timing['other_cpu_pct']:.0f}"]
        )
    print(f"\n{args.runs} runs of cql (cpu preset), {args.steps} steps, 2 x 5 + 10 evaluation episodes each")
    print(table(rows, ["launcher", "runs", "wall s", "runs/min", "other load % of a core"]))
    print(f"throughput ratio --jobs 2 / --jobs 1: {wall[1] / wall[2]:.2f}x")


if __name__ == "__main__":
    main()
