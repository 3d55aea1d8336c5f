"""The env speed benchmark runs and prints its table and the goal ratio last."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_env_speed.py"


def test_bench_env_speed_smoke(capsys) -> None:
    spec = importlib.util.spec_from_file_location("bench_env_speed", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--steps", "40", "--tasks", "OpenDrawer-v0", "PourCup-v0", "--no-async"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:3] == ["task", "1", "env"]
    rows = {line.split()[0]: line.split() for line in lines[2:-1]}
    assert set(rows) == {"OpenDrawer-v0", "PourCup-v0"}
    assert float(rows["OpenDrawer-v0"][1]) > 0 and float(rows["PourCup-v0"][3]) > 0
    assert lines[-1].startswith("slowest task relative to its goal")
