"""Small helpers shared by tests."""

import os
import subprocess
import sys
from pathlib import Path

# The repo id of the `converted` fixture (conftest.py): the teleop fixture file through the converter.
CONVERTED_TELEOP_REPO = "test/open_drawer"


def console_script(name: str) -> str:
    """Path of an installed console script of this environment (tests may run without .venv/bin on PATH)."""
    path = Path(sys.executable).parent / name
    if not path.exists():
        raise FileNotFoundError(f"{name} is not installed next to {sys.executable}: run `make install`")
    return str(path)


def cli_env() -> dict[str, str]:
    """Environment for CLI subprocesses: offline, no wandb, sparse progress bars."""
    return {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "TQDM_MININTERVAL": "5"}


def run_cli(
    args: list[str], cwd: Path, timeout: int = 300, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """Run a CLI to completion (`env` overrides entries of `cli_env()`); a failure shows its output's tail."""
    proc = subprocess.run(
        args, cwd=cwd, env={**cli_env(), **(env or {})}, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, f"{args[0]} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    return proc


def skip_without_robosuite() -> None:
    """Skip unless the robomimic extra is installed, without importing robosuite: importing it loads
    MuJoCo, which then keeps the GL backend it found, before the envs choose EGL on a headless machine."""
    import importlib.util

    import pytest

    if importlib.util.find_spec("robosuite") is None:
        pytest.skip("the robomimic extra is not installed", allow_module_level=True)


def parse_train_config(argv: list[str]):
    """`argv` read by LeRobot's own train parser (`--config_path` included) into a `TrainPipelineConfig`."""
    from lerobot.configs import parser
    from lerobot.configs.train import TrainPipelineConfig

    parsed = {}

    @parser.wrap()
    def main(cfg: TrainPipelineConfig):
        parsed["cfg"] = cfg

    old = sys.argv
    sys.argv = ["train", *argv]
    try:
        main()
    finally:
        sys.argv = old
    return parsed["cfg"]


def run_main(argv: list[str], monkeypatch) -> int:
    """`lerobot-histcql-train`'s `main` in this process (the same code as the console script, without
    its ~10 s of imports); its exit status."""
    from lerobot_histcql.training.fast_train import main

    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("WANDB_MODE", "disabled")
    try:
        main()
    except SystemExit as e:
        if isinstance(e.code, str):  # what the interpreter prints when `sys.exit(message)` ends it
            print(e.code, file=sys.stderr)
        return e.code if isinstance(e.code, int) else 1
    return 0
