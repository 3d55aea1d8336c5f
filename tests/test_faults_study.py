"""The study harness under faults, each with a real process and real files: SIGTERM to a study run."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import psutil
import pytest
import yaml
from helpers import cli_env, console_script

SPEC = {
    "name": "faults",
    "title": "faults study",
    "thesis": "table_6_7",
    "seeds": [0],
    "steps": 1_000_000,
    "save_every": 1_000_000,
    "log_every": 20,
    "datasets": [{"task": "OpenDrawer-v0", "demonstrator": "machine", "num_demos": 2}],
    "methods": [
        {
            "name": "BC",
            "policy": "bc",
            "overrides": {"policy.actor_layer_dims": [16], "batch_size": 8},
        }
    ],
    "evaluation": {"every": 1_000_000, "episodes": 1, "final_episodes": 1, "batch_size": 1},
}


def write_spec(path: Path, **changes) -> Path:
    path.write_text(yaml.safe_dump(SPEC | changes, sort_keys=False))
    return path


def _logged_steps(run: Path) -> list[int]:
    metrics = run / "train" / "metrics.jsonl"
    return (
        [json.loads(line)["step"] for line in metrics.read_text().splitlines()] if metrics.is_file() else []
    )


@pytest.mark.slow
def test_sigterm_stops_a_study_run_with_the_trainers_checkpoint(tmp_path):
    """SIGTERM to `lerobot-histcql-study run` mid-training: passed on to the trainer, which saves its
    current step; the study exits 143 within seconds with one line, leaving no command behind."""
    spec = write_spec(tmp_path / "faults.yaml")
    out = tmp_path / "out"
    args = [console_script("lerobot-histcql-study"), "run", str(spec), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(args, cwd=tmp_path, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    deadline = time.monotonic() + 240
    runs = out / "runs"
    while not (runs.is_dir() and any(_logged_steps(r) for r in runs.iterdir())):
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        assert time.monotonic() < deadline, "the study never started training"
        time.sleep(0.2)
    (run,) = runs.iterdir()
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr[-3000:]
    assert time.monotonic() - sent < 15
    assert "Traceback" not in stderr
    [line] = [x for x in stderr.splitlines() if "interrupted" in x]
    assert line.startswith("lerobot-histcql-study: interrupted by SIGTERM")
    train_log = (run / "logs" / "train.log").read_text()
    assert "lerobot-histcql-train: interrupted by SIGTERM at step" in train_log
    last = run / "train" / "checkpoints" / "last"
    step = json.loads((last / "training_state" / "training_step.json").read_text())["step"]
    assert step >= _logged_steps(run)[-1] > 0  # saved on the signal (save_every is far away)
    assert not (run / "done").exists() and not (run / "train" / "summary.json").exists()
    alive = [p for p in psutil.process_iter(["cmdline"]) if str(run) in " ".join(p.info["cmdline"] or [])]
    assert not alive, f"commands left running: {[p.info['cmdline'][:2] for p in alive]}"
