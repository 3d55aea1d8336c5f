"""Without the `robomimic` extra: the project imports, and the robomimic entry points name the extra.

robosuite is hidden from subprocesses by a `sitecustomize` whose import hook refuses it, so `import
robosuite` fails the way it does where the package is not installed (whether or not it is here).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import cli_env

BIN = Path(sys.executable).parent
HINT = 'pip install "lerobot_policy_histcql[robomimic]"'

HIDE_ROBOSUITE = """
import sys


class _HideRobosuite:
    def find_spec(self, name, path=None, target=None):
        if name == "robosuite" or name.startswith("robosuite."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


sys.meta_path.insert(0, _HideRobosuite())
"""


@pytest.fixture(scope="module")
def no_robosuite_env(tmp_path_factory) -> dict[str, str]:
    hook = tmp_path_factory.mktemp("no_robosuite")
    (hook / "sitecustomize.py").write_text(HIDE_ROBOSUITE)
    env = cli_env()
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(hook), env.get("PYTHONPATH")) if p)
    return env


def _run(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


IMPORTS = """
import gymnasium as gym
import lerobot_policy_histcql, lerobot_histcql.envs.robomimic, gym_robomimic, gym_robomimic.env, gym_robomimic.demos
import lerobot_histcql.converters.cli, lerobot_histcql.envs.grasp, gym_grasp
assert "gym_robomimic/Lift" in gym.registry
try:
    import robosuite
except ModuleNotFoundError:
    print("robosuite hidden")
try:
    gym.make("gym_robomimic/Lift")
except ModuleNotFoundError as exc:
    print(exc)
"""


def test_project_imports_and_the_env_names_the_extra(no_robosuite_env, tmp_path):
    proc = _run([sys.executable, "-c", IMPORTS], no_robosuite_env, tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    assert lines[0] == "robosuite hidden"
    assert "the robomimic env needs robosuite" in lines[1] and HINT in lines[1]


def test_lerobot_eval_with_env_type_robomimic_names_the_extra(no_robosuite_env, tmp_path):
    proc = _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={tmp_path / 'no_policy'}",
            "--env.type=robomimic",
            "--env.task=Lift",
            f"--output_dir={tmp_path / 'eval'}",
        ],
        no_robosuite_env,
        tmp_path,
    )
    assert proc.returncode != 0
    assert HINT in proc.stderr, proc.stderr[-3000:]


def test_demo_generator_names_the_extra(no_robosuite_env, tmp_path):
    out = tmp_path / "lift.hdf5"
    proc = _run(
        [str(BIN / "lerobot-histcql-robomimic-demos"), "Lift", "--output", str(out), "--num-demos", "1"],
        no_robosuite_env,
        tmp_path,
    )
    assert proc.returncode == 2 and HINT in proc.stderr, proc.stderr[-3000:]
    assert not out.exists() and not list(tmp_path.glob(".lift.hdf5*"))
