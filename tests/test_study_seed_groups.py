"""The study's seed groups (`batch_seeds`): a method's seeds trained in one `lerobot-histcql-train --seeds`
process, each run keeping its folder, lock, records and export (`lerobot_histcql.study.seed_groups`).

The end-to-end tests run test_study's tiny study (two seeds of a small CQL) through the real commands,
grouped and, for comparison, as the runs alone a CPU study trains by default.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
from filelock import FileLock
from helpers import cli_env, console_script
from test_study import TINY, run_dirs, study, write_spec

from lerobot_histcql.study.seed_groups import _together, seed_groups
from lerobot_histcql.study.spec import SpecError, load_study

# Half test_study's tiny study, one lerobot-eval per run: this 2-core machine is busy.
EVALUATION = TINY["evaluation"] | {"every": 50, "checkpoints": ["last"]}
SMALL = {"steps": 100, "save_every": 50, "log_every": 50, "evaluation": EVALUATION}


def _spec(path: Path, **changes) -> Path:
    return write_spec(path, **(SMALL | changes))


def _files(run: Path) -> list[str]:
    return sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.is_file())


def _executions(run: Path) -> list[dict]:
    return json.loads((run / "provenance.json").read_text())["executions"]


def _step(run: Path) -> int:
    state = run / "train" / "checkpoints" / "last" / "training_state" / "training_step.json"
    return json.loads(state.read_text())["step"]


def _wait_for(predicate, proc: subprocess.Popen, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert proc.poll() is None, f"the study ended before {what}: {proc.communicate()[0][-3000:]}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _study_proc(spec: Path, out: Path, cwd: Path) -> subprocess.Popen:
    args = [console_script("lerobot-histcql-study"), "run", str(spec), "--out", str(out), "--no-progress"]
    return subprocess.Popen(args, cwd=cwd, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)  # fmt: skip


def _with_demos_of(source: Path, out: Path) -> Path:
    """A fresh study folder with `source`'s recorded and converted demos (the same dataset ids)."""
    shutil.copytree(source / "datasets", out / "datasets")
    return out


# ---- the spec field and the groups (no subprocesses) ------------------------------------------------


def test_batch_seeds_groups_off_the_cpu_by_default_and_changes_no_run_id(tmp_path):
    default = load_study(_spec(tmp_path / "a.yaml"))
    assert default.batch_seeds == "auto" and not default.groups_seeds  # a CPU study trains as before
    assert [len(job) for job in seed_groups(default.runs())] == [1, 1]
    for value, grouped in ((True, True), (False, False), ("auto", False)):
        s = load_study(_spec(tmp_path / "b.yaml", batch_seeds=value))
        assert [r.id for r in s.runs()] == [r.id for r in default.runs()]
        assert [len(job) for job in seed_groups(s.runs())] == ([2] if grouped else [1, 1])
    assert load_study(_spec(tmp_path / "c.yaml"), sets=["device=cuda"]).groups_seeds
    assert not load_study(_spec(tmp_path / "c.yaml", batch_seeds=False), sets=["device=cuda"]).groups_seeds
    # seeds group by method: another method's seeds are another group
    other = TINY["methods"][0] | {"name": "CQL small batch", "overrides": {"batch_size": 8}}
    two = load_study(_spec(tmp_path / "d.yaml", batch_seeds=True, methods=[*TINY["methods"], other]))
    jobs = seed_groups(two.runs())
    assert [len(job) for job in jobs] == [2, 2] and all(len({r.method.name for r in j}) == 1 for j in jobs)
    with pytest.raises(SpecError, match=r"e.yaml: study.batch_seeds has an invalid value: 'yes'"):
        load_study(_spec(tmp_path / "e.yaml", batch_seeds="yes"))
    with pytest.raises(SpecError, match=r"methods\[0\].overrides: \['seeds'\] are set from the spec"):
        load_study(_spec(tmp_path / "f.yaml", methods=[TINY["methods"][0] | {"overrides": {"seeds": [0]}}]))


def _run_at(root: Path, run_id: str, step: int | None = None, trained: bool = False) -> None:
    """A run folder as training leaves it: new, at a checkpoint of `step`, or trained."""
    train = root / "runs" / run_id / "train"
    train.mkdir(parents=True)
    if step is not None:
        last = train / "checkpoints" / "last"
        (last / "pretrained_model").mkdir(parents=True)
        (last / "pretrained_model" / "train_config.json").write_text("{}")
        (last / "training_state").mkdir()
        (last / "training_state" / "training_step.json").write_text(json.dumps({"step": step}))
    if trained:
        (train / "summary.json").write_text("{}")


@pytest.mark.parametrize(
    ("states", "together"),
    [
        ([{}, {}], [0, 1]),  # both new
        ([{"step": 50}, {"step": 50}, {}], [0, 1]),  # the largest set at one state
        ([{"step": 50}, {"step": 100}], []),  # different steps: each alone
        ([{"step": 200, "trained": True}, {}, {}], [1, 2]),  # a trained run only evaluates
        ([{"step": 200, "trained": True}, {}], []),  # a group of one trains alone
    ],
)
def test_the_runs_that_train_together_share_their_state(tmp_path, states, together):
    runs = load_study(_spec(tmp_path / "s.yaml", batch_seeds=True, seeds=list(range(len(states))))).runs()
    for run, state in zip(runs, states, strict=True):
        _run_at(tmp_path, run.id, **state)
    assert [r.seed for r in _together(runs, tmp_path)] == together


# ---- end to end -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def grouped(tmp_path_factory) -> Path:
    """The tiny study with `batch_seeds: true`, run once with two jobs; its folder."""
    work = tmp_path_factory.mktemp("grouped")
    proc = study("run", str(_spec(work / "tiny.yaml", batch_seeds=True)), "--out", str(work / "out"),
                 "--jobs", "2", cwd=work)  # fmt: skip
    assert "2 finished" in proc.stdout
    return work / "out"


@pytest.fixture(scope="module")
def ungrouped(grouped, tmp_path_factory) -> Path:
    """The same spec without the field (a CPU study: each run alone), on the same demos; its folder."""
    work = tmp_path_factory.mktemp("ungrouped")
    out = _with_demos_of(grouped, work / "out")
    proc = study("run", str(_spec(work / "tiny.yaml")), "--out", str(out), "--jobs", "2", cwd=work)
    assert "2 finished" in proc.stdout
    return out


@pytest.mark.slow
def test_a_grouped_study_trains_both_seeds_in_one_process_into_runs_as_they_are_alone(grouped, ungrouped):
    runs, alone = run_dirs(grouped), run_dirs(ungrouped)
    assert {s: r.name for s, r in runs.items()} == {s: r.name for s, r in alone.items()}  # the same ids
    ids = [runs[0].name, runs[1].name]
    log = (runs[0] / "logs" / "train.log").read_text()
    assert log.count("$ ") == 1 and "--seeds=[0,1] --seed_output_dirs=" in log and "--seed=" not in log
    assert "train cql x2 seeds" in log  # one trainer, both seeds
    other = (runs[1] / "logs" / "train.log").read_text()
    assert "--seeds=[0,1]" in other and str(runs[0] / "logs" / "train.log") in other
    for seed, run in runs.items():
        [execution] = _executions(run)
        assert execution["seed_group"] == {"runs": ids, "seeds": [0, 1]}
        assert "seed_group" not in _executions(alone[seed])[0]
        assert _files(run) == _files(alone[seed])
        config = json.loads((run / "train/checkpoints/last/pretrained_model/train_config.json").read_text())
        assert (config["seed"], config["output_dir"]) == (seed, str(run / "train"))
        result, result_alone = (json.loads((r / "result.json").read_text()) for r in (run, alone[seed]))
        assert result.keys() == result_alone.keys()
        assert [e["step"] for e in result["evaluations"]] == [50, 100]
        assert result["seeds"] == result_alone["seeds"]  # the same seeds, evaluation seeds and demos
        assert result["last_eval"]["n_episodes"] == 3
        # run.json: the same run (config and commands), wherever the folder is
        same = [(r / "run.json").read_text().replace(str(o), "OUT") for r, o in ((run, grouped),
                                                                                 (alone[seed], ungrouped))]  # fmt: skip
        assert same[0] == same[1]
    proc = study("report", str(grouped), cwd=grouped)
    assert str(grouped / "report" / "tiny.md") in proc.stdout
    (cell,) = json.loads((grouped / "report" / "tiny.json").read_text())["cells"]
    assert cell["n"] == 2

    # exported per run, the group in each run's provenance
    store = grouped.parent / "store"
    assert "2 finished runs copied" in study("export", str(grouped), "--to", str(store), cwd=grouped).stdout
    for run in runs.values():
        assert _executions(store / "runs" / run.name) == _executions(run)
        assert not (store / "runs" / run.name / "train" / "checkpoints").exists()

    # a second invocation: both finished, nothing run
    spec = grouped.parent / "tiny.yaml"
    again = study("run", str(spec), "--out", str(grouped), "--no-progress", cwd=grouped.parent)
    assert "2 skipped" in again.stdout
    assert (runs[0] / "logs" / "train.log").read_text() == log and len(_executions(runs[0])) == 1


@pytest.mark.slow
@pytest.mark.outside_ci  # seed groups are off on a CPU by default; `make test-slow`
def test_a_run_another_invocation_holds_is_left_out_of_the_group(grouped, tmp_path):
    """Seed 1's run held by another invocation: seed 0 trains alone (no waiting while holding its lock),
    then seed 1 is waited for and, finished by its holder, skipped."""
    spec = _spec(tmp_path / "tiny.yaml", batch_seeds=True)
    out = _with_demos_of(grouped, tmp_path / "out")
    held = out / "runs" / run_dirs(grouped)[1].name
    held.mkdir(parents=True)
    with FileLock(str(held / ".lock")):
        proc = _study_proc(spec, out, tmp_path)
        try:
            alone = out / "runs" / run_dirs(grouped)[0].name
            _wait_for(lambda: (alone / "done").is_file(), proc, 240, "seed 0's run")
            assert not (held / "train").exists()
            # the holder finishes seed 1's run (a copy of the grouped study's), then lets go
            shutil.copytree(
                run_dirs(grouped)[1], held, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".lock")
            )
        except BaseException:
            proc.kill()
            raise
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, stdout[-3000:]
    assert "1 finished, 1 skipped" in stdout
    log = (alone / "logs" / "train.log").read_text()
    assert "--seed=0" in log and "--seeds" not in log
    assert "seed_group" not in _executions(alone)[0]


@pytest.mark.slow
@pytest.mark.outside_ci  # seed groups are off on a CPU by default; `make test-slow`
def test_an_interrupted_group_resumes_as_one(grouped, tmp_path):
    """SIGTERM to the study mid-training: both seeds saved at one step; the next invocation continues
    them in one `--resume=true --seeds` process to the last step."""
    steps = 100  # the first log at step 2, the signal at once: most steps are left for the resume
    spec = _spec(tmp_path / "tiny.yaml", batch_seeds=True, steps=steps, save_every=steps, log_every=2,
                 evaluation=EVALUATION | {"every": steps, "episodes": 1, "final_episodes": 0})  # fmt: skip
    out = _with_demos_of(grouped, tmp_path / "out")
    proc = _study_proc(spec, out, tmp_path)
    try:
        metrics = lambda: list((out / "runs").glob("*/train/metrics.jsonl"))  # noqa: E731
        _wait_for(lambda: len(metrics()) == 2 and all(m.stat().st_size for m in metrics()), proc, 240,
                  "both seeds' first metrics")  # fmt: skip
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, stdout[-3000:]
    runs = run_dirs(out)
    stopped = _step(runs[0])
    assert 0 < stopped < steps and _step(runs[1]) == stopped  # both saved on the signal, at one step
    log = runs[0] / "logs" / "train.log"
    assert "--seed_output_dirs=" in log.read_text().split("continue with")[-1]  # the line names the folders

    proc = study("run", str(spec), "--out", str(out), "--no-progress", cwd=tmp_path)
    assert "2 finished" in proc.stdout
    commands = [line for line in log.read_text().splitlines() if line.startswith("$ ")]
    assert len(commands) == 2 and "--resume=true" in commands[1] and "--seeds=[0,1]" in commands[1]
    for run in runs.values():
        assert _step(run) == steps and (run / "done").is_file()
        assert [e.get("seed_group", {}).get("seeds") for e in _executions(run)] == [[0, 1], [0, 1]]
        logged = [json.loads(x)["step"] for x in (run / "train" / "metrics.jsonl").read_text().splitlines()]
        assert logged[-1] == steps
