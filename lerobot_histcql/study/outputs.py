"""What `lerobot-histcql-train` and `lerobot-eval` wrote, read into the parts of a RunResult."""

from __future__ import annotations

import json
import math
from pathlib import Path

from lerobot_histcql.study.model import RunSpec
from lerobot_histcql.study.records import Evaluation, ReEvaluation, read_json
from lerobot_histcql.study.stats import wilson_interval
from lerobot_histcql.warm_start import method_max_success


def _metrics_by_step(metrics: Path) -> dict[int, dict]:
    """`metrics.jsonl` merged per step, the last record of a step winning (a resumed run repeats
    the steps after its last checkpoint)."""
    records: dict[int, dict] = {}
    if metrics.is_file():
        for line in metrics.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                records.setdefault(int(rec["step"]), {}).update(rec)
    return records


def _evaluations(summary: dict, records: dict[int, dict], episodes: int) -> list[Evaluation]:
    """`summary.json`'s evaluations where the trainer writes them whole; otherwise those of the metrics."""
    evaluations = summary.get("evaluations")
    if isinstance(evaluations, list) and all("success_rate" in e for e in evaluations):
        return evaluations
    return [
        {"step": step, "success_rate": rec["eval/success_rate"], "n_episodes": episodes}
        for step, rec in sorted(records.items())
        if rec.get("eval/success_rate") is not None
    ]


def read_training(train_dir: Path, run: RunSpec) -> dict:
    """Evaluations, validation losses and the best checkpoint of a finished training run."""
    summary = read_json(train_dir / "summary.json") if (train_dir / "summary.json").is_file() else {}
    records = _metrics_by_step(train_dir / "metrics.jsonl")
    evaluations = _evaluations(summary, records, run.evaluation.episodes)
    validation = [
        {"step": step, "loss": rec["val/loss"]}
        for step, rec in sorted(records.items())
        if rec.get("val/loss") is not None
    ]
    max_success = method_max_success(evaluations)
    return {
        "evaluations": evaluations,
        "validation": validation,
        "max_success": max_success if max_success is not None else summary.get("max_success_rate"),
        "final_periodic_success": evaluations[-1]["success_rate"] if evaluations else None,
        "best_checkpoint": summary.get("best") or {},
        "final_record": summary.get("final") or {},
    }


def read_reevaluation(info_file: Path, start_seed: int) -> ReEvaluation:
    """A checkpoint's `lerobot-eval` result (`eval_info.json`) with its 95% Wilson interval."""
    overall = read_json(info_file)["overall"]
    n = int(overall["n_episodes"])
    successes = round(overall["pc_success"] / 100.0 * n)
    low, high = wilson_interval(successes, n)
    return {
        "success_rate": successes / n if n else math.nan,
        "successes": successes,
        "n_episodes": n,
        "start_seed": start_seed,
        "wilson95": [low, high],
    }
