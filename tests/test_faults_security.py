"""Security of the harness: YAML read safely, no spec value through a shell, no Hub token in what a run
writes (logs, `train_config.json`, `run.json`, `provenance.json`, the model card)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
import yaml
from test_faults_training import _restore_logging  # noqa: F401  (autouse: `main` replaces the log handlers)

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [p for d in ("lerobot_histcql", "lerobot_policy_histcql", "converters", "envs", "benchmarks")
           for p in sorted((ROOT / d).rglob("*.py"))]  # fmt: skip
FAKE_TOKEN = "hf_fakeTOKENforTHEtests0123456789abcdef"


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node, ast.unparse(node.func)


def test_yaml_is_read_safely_and_no_command_goes_through_a_shell():
    assert SOURCES
    unsafe = []
    for path in SOURCES:
        for node, name in _calls(ast.parse(path.read_text(), str(path))):
            where = f"{path.relative_to(ROOT)}:{node.lineno} {name}"
            if name.startswith("yaml.") and name not in ("yaml.safe_load", "yaml.safe_dump", "yaml.dump"):
                unsafe.append(where)
            if name in ("os.system", "os.popen", "subprocess.getoutput", "subprocess.getstatusoutput"):
                unsafe.append(where)
            if any(k.arg == "shell" and not (isinstance(k.value, ast.Constant) and not k.value.value)
                   for k in node.keywords):  # fmt: skip
                unsafe.append(f"{where} shell=")
    assert not unsafe


def test_a_spec_value_with_shell_metacharacters_reaches_the_command_as_one_argument(tmp_path, monkeypatch):
    """A spec's override goes into the train command as one argument, and `run_command` runs the
    argument list as is: the metacharacters are text, nothing they name runs."""
    from lerobot_histcql.study.commands import train_command
    from lerobot_histcql.study.processes import run_command
    from lerobot_histcql.study.spec import load_study

    value = "x; touch PWNED1 && $(touch PWNED2) `touch PWNED3` | touch PWNED4 > PWNED5"
    spec = {
        "name": "shell", "title": "shell", "seeds": [0], "steps": 10, "save_every": 10, "log_every": 10,
        "datasets": [{"task": "OpenDrawer-v0", "demonstrator": "machine", "num_demos": 2}],
        "methods": [{"name": "BC", "policy": "bc", "overrides": {"policy.repo_id": value}}],
        "evaluation": {"every": 10, "episodes": 1, "final_episodes": 1, "batch_size": 1},
    }  # fmt: skip
    path = tmp_path / "shell.yaml"
    path.write_text(yaml.safe_dump(spec))
    (run,) = load_study(path).runs()
    args = train_command(run, tmp_path / "dataset", tmp_path / "out")
    assert f"--policy.repo_id={value}" in args
    echo = [sys.executable, "-c", "import sys; print(sys.argv[1:])", *args]
    monkeypatch.chdir(tmp_path)
    run_command(echo, tmp_path / "echo.log", None, "echo")
    assert repr(f"--policy.repo_id={value}") in (tmp_path / "echo.log").read_text()
    assert not list(tmp_path.glob("PWNED*"))


@pytest.mark.parametrize("variable", ["HF_TOKEN", "HUGGING_FACE_HUB_TOKEN"])
def test_a_hub_token_in_the_environment_is_written_nowhere(tmp_path, monkeypatch, capfd, variable):
    from histcql_helpers import make_synthetic_dataset
    from test_faults_training import REPO, _main, _train_args

    from lerobot_histcql.model_card import read_summary, run_section
    from lerobot_histcql.study.provenance import provenance

    monkeypatch.setenv(variable, FAKE_TOKEN)
    root = tmp_path / "dataset"
    make_synthetic_dataset(root, repo_id=REPO)
    out = tmp_path / "run"
    assert _main(_train_args(root, out, "--steps=2", "--save_freq=2", "--log_freq=1"), monkeypatch) == 0
    written = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert any(p.name == "train_config.json" for p in written)
    assert [p for p, data in written.items() if FAKE_TOKEN.encode() in data] == []
    assert FAKE_TOKEN not in capfd.readouterr().err

    assert FAKE_TOKEN not in str(provenance())
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.policies.factory import get_policy_class

    pretrained = out / "checkpoints" / "last" / "pretrained_model"
    policy = get_policy_class("bc").from_pretrained(pretrained)
    cfg = TrainPipelineConfig.from_pretrained(pretrained)
    # This package's part of the model card (LeRobot's own part needs the Hub to validate its YAML).
    card = run_section(policy.config, cfg, None, read_summary(cfg))
    assert "bc" in card and FAKE_TOKEN not in card
