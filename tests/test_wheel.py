"""Installing as users do: the wheel built from the sources, and LeRobot discovering the plugin.

LeRobot's `register_third_party_plugins()` imports every installed distribution named `lerobot_policy_*`
by that name. Discovery is checked in both install modes: the editable install of `.venv` (setuptools'
import-hook finder, which has to map `converters/` and `envs/gym_grasp/` to their import names) and a
wheel installed into a fresh venv that sees `.venv`'s dependencies but not the project itself.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest
from helpers import console_script

from lerobot_histcql.policies import POLICY_TYPES  # every registered type, the IQL and Cal-QL ones too

REPO = Path(__file__).resolve().parents[1]
NOT_SHIPPED = ("tests", "benchmarks", "examples")  # repository folders that hold no installed package

# Runs in the interpreter under test, from a folder outside the repository.
DISCOVERY_CHECK = r"""
import importlib, importlib.metadata, json, sys
from lerobot.configs import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.policies.factory import get_policy_class
from lerobot.utils.import_utils import register_third_party_plugins

packages = json.loads(sys.argv[1])
known = lambda: set(PreTrainedConfig.get_known_choices()) | set(EnvConfig.get_known_choices())
before = known()
assert not any(name.split(".")[0] in sys.modules for name in packages), "imported before discovery"
register_third_party_plugins()
registered = sorted(known() - before)
assert "lerobot_policy_histcql" in sys.modules, "register_third_party_plugins() did not import the plugin"
policy_modules = {t: get_policy_class(t).__module__ for t in sys.argv[2].split(",")}

from lerobot.envs.factory import make_env, make_env_config
envs = make_env(make_env_config("grasp", task="OpenDrawer-v0"), n_envs=1)  # the MJCF assets load
(vec_env,) = envs["grasp"].values()
obs, _ = vec_env.reset(seed=0)
vec_env.close()
print(json.dumps({
    "registered": registered,
    "policy_modules": policy_modules,
    "obs_keys": sorted(obs),
    "files": {name: importlib.import_module(name).__file__ for name in packages},
    "dists": [str(d.locate_file("")) for d in importlib.metadata.distributions()
              if d.metadata["Name"] == "lerobot_policy_histcql"],
}))
"""


def _isolated_env() -> dict[str, str]:
    """Offline, and no PYTHONPATH that could reach the repository."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return {**env, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "TQDM_MININTERVAL": "5"}


def _run(args: list, cwd: Path) -> subprocess.CompletedProcess:
    proc = subprocess.run(args, cwd=cwd, env=_isolated_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"{args[0]} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return proc


def _source_files() -> list[Path]:
    """The files a fresh clone has (tracked, plus new ones not ignored), without stray virtualenvs."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=REPO, check=True, capture_output=True, text=True,
    ).stdout.split("\0")  # fmt: skip
    venvs = {p.parent.name for p in REPO.glob("*/pyvenv.cfg")}
    return [Path(p) for p in listed if p and Path(p).parts[0] not in venvs and (REPO / p).is_file()]


def _expected_contents(files: list[Path]) -> dict[str, set[str]]:
    """Import name of every source package -> the paths its files must have inside the wheel.

    A package is any folder with `__init__.py` outside tests/benchmarks/examples; its import name comes
    from `[tool.setuptools.package-dir]` (longest matching source prefix), else from its path. Every file
    below it ships, package data (MJCF assets, presets) included.
    """
    mapping = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"].get(
        "package-dir", {}
    )
    by_source = sorted(((Path(src), name) for name, src in mapping.items()), key=lambda x: -len(x[0].parts))

    def import_path(source: Path) -> Path:
        for src, name in by_source:
            if source == src or src in source.parents:
                return Path(*name.split(".")) / source.relative_to(src)
        return source

    shipped = [f for f in files if f.parts[0] not in NOT_SHIPPED and len(f.parts) > 1]
    package_dirs = {f.parent for f in shipped if f.name == "__init__.py"}
    expected: dict[str, set[str]] = {}
    for f in shipped:
        owner = next((d for d in [f.parent, *f.parent.parents] if d in package_dirs), None)
        if owner is None or "__pycache__" in f.parts or f.suffix == ".pyc":
            continue
        name = ".".join(import_path(owner).parts)
        expected.setdefault(name, set()).add(import_path(f.parent).joinpath(f.name).as_posix())
    return expected


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> tuple[Path, dict[str, set[str]]]:
    """The wheel, built from a copy of the source files (a stale build/ in the repo cannot leak in)."""
    work = tmp_path_factory.mktemp("wheel")
    files = _source_files()
    for f in files:
        (work / "src" / f).parent.mkdir(parents=True, exist_ok=True)
        (work / "src" / f).write_bytes((REPO / f).read_bytes())
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(work / "dist"), str(work / "src")],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (path,) = (work / "dist").glob("lerobot_policy_histcql-*.whl")
    return path, _expected_contents(files)


@pytest.fixture(scope="module")
def wheel_venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed; `.venv`'s dependencies are reachable, the project is not.

    A `.pth` adds a folder of links to every entry of `.venv`'s site-packages except this project's
    (its dist-info and the editable finder), so only the wheel's metadata can lead LeRobot to the plugin.
    """
    work = tmp_path_factory.mktemp("venv")
    venv = work / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    deps = work / "deps"
    deps.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        ours = entry.name.startswith(("lerobot_policy_histcql", "__editable__"))
        if not ours:
            (deps / entry.name).symlink_to(entry)
    site = Path(subprocess.check_output(
        [venv / "bin/python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True
    ).strip())  # fmt: skip
    (site / "_dependencies.pth").write_text(f"import site; site.addsitedir({str(deps)!r})\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin/python"), "install", "--no-deps", "-q",
         str(wheel[0])],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    return venv


def test_wheel_contains_every_package_and_asset_of_the_source_tree(wheel):
    path, expected = wheel
    names = set(zipfile.ZipFile(path).namelist())
    missing = {pkg: sorted(paths - names) for pkg, paths in expected.items() if paths - names}
    assert not missing, (
        f"files of the source tree missing from the wheel: {missing}; add each package to [tool.setuptools] "
        "packages (and package-dir for a namespaced import name), data files to package-data"
    )
    assert {"lerobot_policy_histcql", "lerobot_histcql", "lerobot_histcql.converters", "gym_grasp"} <= set(
        expected
    )
    assert {f"gym_grasp/assets/{p.name}" for p in (REPO / "envs/gym_grasp/assets").glob("*.xml")} <= names
    # Only namespaced top-level import names: no generic `converters` or `envs` in site-packages.
    top_level = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert all(
        t in ("lerobot_policy_histcql", "lerobot_histcql") or t.startswith("gym_") for t in top_level
    ), top_level
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    scripts = zipfile.ZipFile(path).read(entry_points).decode()
    for line in tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"].items():
        assert "{} = {}".format(*line) in scripts


@pytest.mark.parametrize("mode", ["editable", "wheel"])
def test_lerobot_discovers_the_plugin(mode, request, wheel, tmp_path):
    """`register_third_party_plugins()` finds the five policy types and the grasp env, from either install."""
    if mode == "editable":  # sources from the repository through the editable finder, metadata from .venv
        python, home, dist_home = Path(sys.executable), REPO, Path(sysconfig.get_paths()["purelib"])
    else:
        venv = request.getfixturevalue("wheel_venv")
        python, home, dist_home = venv / "bin/python", venv, venv
    packages = sorted(wheel[1])
    proc = _run([python, "-c", DISCOVERY_CHECK, json.dumps(packages), ",".join(POLICY_TYPES)], tmp_path)
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(POLICY_TYPES) | {"grasp"} <= set(found["registered"])
    assert all(m.startswith("lerobot_histcql.policies.") for m in found["policy_modules"].values())
    assert {"agent_pos", "environment_state"} <= set(found["obs_keys"])
    outside = {name: f for name, f in found["files"].items() if not Path(f).is_relative_to(home)}
    assert not outside, f"{mode}: modules imported from outside {home}: {outside}"
    assert found["dists"] and all(Path(d).is_relative_to(dist_home) for d in found["dists"]), found["dists"]


@pytest.mark.parametrize("mode", ["editable", "wheel"])
def test_lerobot_train_parses_the_plugin_types_without_flags(mode, request, tmp_path):
    """A real `lerobot-train` parser knows our policy and env types with no --*.discover_packages_path."""
    if mode == "editable":
        command = [console_script("lerobot-train")]
    else:
        command = [
            request.getfixturevalue("wheel_venv") / "bin/python",
            "-m",
            "lerobot.scripts.lerobot_train",
        ]
    proc = _run([*command, "--policy.type=cql_ext", "--env.type=grasp", "--help"], tmp_path)
    for policy_type in POLICY_TYPES:
        assert f",{policy_type}" in proc.stdout
    assert "--policy.target_q_gap" in proc.stdout  # cql_ext's own fields were parsed
    assert "--env.obs_types" in proc.stdout  # and the grasp env config's


def test_console_scripts_run_from_the_wheel(wheel_venv, tmp_path):
    """demos -> convert -> train (with one env evaluation), each the wheel's own console script."""
    bin_dir = wheel_venv / "bin"
    for script in ("lerobot-histcql-demos", "lerobot-histcql-convert", "lerobot-histcql-train"):
        proc = _run([bin_dir / script, "--help"], tmp_path)
        assert "usage" in proc.stdout.lower(), proc.stdout[:500]
    demos, root = tmp_path / "drawer.hdf5", tmp_path / "drawer"
    _run(
        [bin_dir / "lerobot-histcql-demos", "--task", "OpenDrawer-v0", "--demonstrator", "machine",
         "--num-demos", "2", "--seed", "0", "--out", str(demos), "--no-progress"],
        tmp_path,
    )  # fmt: skip
    _run(
        [bin_dir / "lerobot-histcql-convert", "teleop", str(demos), "--repo-id", "wheel/drawer",
         "--root", str(root)],
        tmp_path,
    )  # fmt: skip
    run_dir = tmp_path / "run"
    _run(
        [bin_dir / "lerobot-histcql-train", "--policy.type=bc", "--policy.device=cpu",
         "--policy.actor_layer_dims=[32]", "--dataset.repo_id=wheel/drawer", f"--dataset.root={root}",
         "--batch_size=16", "--steps=4", "--save_freq=4", "--log_freq=2", "--env_eval_freq=4",
         "--env.type=grasp", "--env.task=OpenDrawer-v0", "--eval.n_episodes=1", "--eval.batch_size=1",
         "--eval.use_async_envs=false", f"--output_dir={run_dir}"],
        tmp_path,
    )  # fmt: skip
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert any("eval/success_rate" in r for r in rows), rows
    assert (run_dir / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
