"""The distribution: a wheel that installs namespaced packages, and LeRobot discovering the plugin."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

from helpers import console_script

REPO = Path(__file__).resolve().parents[1]


def test_wheel_installs_namespaced_packages_importable_outside_the_tree(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(REPO)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (wheel,) = wheels.glob("lerobot_policy_histcql-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top_level = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top_level == {"lerobot_policy_histcql", "lerobot_histcql", "gym_grasp"}
    assert "lerobot_histcql/converters/cli.py" in names
    assert any(n.startswith("gym_grasp/assets/") and n.endswith(".xml") for n in names)
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    assert (
        "lerobot-histcql-convert = lerobot_histcql.converters.cli:main"
        in zipfile.ZipFile(wheel).read(entry_points).decode()
    )

    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    code = (
        "import lerobot_policy_histcql, lerobot_histcql.converters, lerobot_histcql.data, gym_grasp, gym_grasp.obs_spec\n"
        "import importlib.util\n"
        "for m in (lerobot_policy_histcql, lerobot_histcql.converters, gym_grasp):\n"
        "    print(m.__file__)\n"
        "print(importlib.util.find_spec('converters'), importlib.util.find_spec('envs'))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site), "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=outside, env=env, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    *files, specs = result.stdout.strip().splitlines()
    assert all(f.startswith(str(site)) for f in files), files
    assert specs == "None None"  # no generic top-level `converters` or `envs` module


def test_lerobot_train_discovers_the_plugin_without_flags(tmp_path):
    """A real `lerobot-train` process knows our policy and env types with no --*.discover_packages_path."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(
        [console_script("lerobot-train"), "--policy.type=cql_ext", "--env.type=grasp", "--help"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    for policy_type in ("bc", "bc_rnn", "cql", "cql_ext", "cql_rnn"):
        assert f",{policy_type}" in result.stdout
    assert "--policy.target_q_gap" in result.stdout  # cql_ext's own fields were parsed
    assert "--env.obs_types" in result.stdout  # and the grasp env config's
