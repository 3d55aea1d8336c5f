"""A study spec: a small YAML file naming datasets, methods, seeds, steps and the evaluation protocol.

`load_study(path)` validates the file (an error names the file and the key) and `Study.runs()`
expands it into one `RunSpec` per dataset x method x scan point x seed. A run's folder name holds
a hash of everything that decides its result, so two specs that ask for the same run share it and
a changed setting never reuses a run made with another.

A dataset is gym-grasp demos (`lerobot-histcql-demos`) or a robomimic low-dim HDF5 file
(`source: robomimic`): a file by path (`file:`, or `--dataset-file TASK=PATH` on the command line),
or scripted robosuite demos (`num_demos:`, `lerobot-histcql-robomimic-demos`). A file is known by
its content (SHA-256): the same file at another path is the same dataset, an edited one a new one.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

POLICY_TYPES = ("bc", "bc_rnn", "cql", "cql_ext", "cql_rnn")
METRICS = ("max_success", "final_success", "best_success", "demo_length")
AXES = ("method", "dataset", "task", "demonstrator", "scan")
# Flags the harness sets itself from the spec's own fields; an override of one would desynchronize
# the run's folder, its evaluation seeds or its data from what the spec says.
RESERVED_FLAGS = frozenset(
    {"steps", "seed", "output_dir", "resume", "config_path", "dataset.repo_id", "dataset.root", "policy.type"}
    | {"policy.device", "env.type", "env.task", "env.obs_types", "env_eval_freq", "eval.n_episodes"}
    | {"dataset.eval_split", "eval_steps", "env.dataset_root", "env.dataset_file"}
)
DEMONSTRATOR_LABELS = {"machine": "machine-generated", "human": "human"}  # the thesis' row names
EVAL_SEED_LIMIT = 2**32  # LeRobot's set_seed feeds the seed to numpy, which takes 32 bits


class SpecError(ValueError):
    """A study file that cannot be run; the message names the file and the key."""


def short_hash(value: Any) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:8]


def flag_value(value: Any) -> str:
    """A spec value as LeRobot's command line parser (draccus) reads it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, list | tuple):
        return "[" + ",".join(flag_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return json.dumps(value, separators=(",", ":"))
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str) and any(c in value.lower() for c in ".e"):
        # YAML reads 3e-4 as a string and 3.0e-4 as a float: one spelling, so equal settings are one run.
        try:
            return repr(float(value))
        except ValueError:
            pass
    return str(value)


def scan_label(point: dict[str, Any]) -> str:
    """A scan point's name in tables and figures: `name=value, ...`, or `preset` for no change."""
    return ", ".join(f"{k}={flag_value(v)}" for k, v in point.items()) or "preset"


def as_flags(overrides: dict[str, Any]) -> list[str]:
    return [f"--{key}={flag_value(value)}" for key, value in overrides.items()]


@dataclass(frozen=True)
class DatasetSpec:
    """Demonstrations of one task by one demonstrator, converted with one choice of observation types."""

    task: str
    demonstrator: str
    num_demos: int
    demo_seed: int
    obs_types: tuple[str, ...]
    label: str
    demo_args: tuple[tuple[str, Any], ...] = ()

    @property
    def task_label(self) -> str:
        return self.task.removesuffix("-v0")

    @property
    def demos_id(self) -> str:
        """The recorded HDF5 file: shared by every observation selection of the same demos."""
        base = f"{self.task_label}_{self.demonstrator}{self.num_demos}_demoseed{self.demo_seed}"
        return f"{base}-{short_hash(self.demo_args)}" if self.demo_args else base

    @property
    def dataset_id(self) -> str:
        return f"{self.demos_id}__obs-{short_hash(self.obs_types)}"

    @property
    def identity(self) -> dict:
        return self.to_dict() | {"label": None}  # labels name a cell, not a result

    def to_dict(self) -> dict:
        return {
            "task": self.task,
            "demonstrator": self.demonstrator,
            "num_demos": self.num_demos,
            "demo_seed": self.demo_seed,
            "obs_types": list(self.obs_types),
            "label": self.label,
            "demo_args": dict(self.demo_args),
            "demos_id": self.demos_id,
            "dataset_id": self.dataset_id,
        }


ROBOMIMIC_SOURCE = "robomimic"
ROBOMIMIC_FILE_FLAG = "--dataset-file"


@dataclass(frozen=True)
class RobomimicDatasetSpec:
    """A robomimic low-dim dataset: a file by path (`file`), or `num_demos` scripted demos.

    A file-by-path entry without its file yet (`file` None, `generated` False) is waiting for
    `--dataset-file TASK=PATH`; a study holding one cannot expand into runs."""

    task: str  # Lift, Can, Square, Transport, ToolHang
    label: str
    demonstrator: str  # a free label: "file" or "scripted" unless the spec names it (e.g. proficient-human)
    generated: bool
    num_demos: int | None = None  # scripted: demos to record; a file: the demos it holds
    demo_seed: int | None = None  # scripted only
    # scripted only: the generator's options (noise, steps_after_success)
    demo_args: tuple[tuple[str, Any], ...] = ()
    file: str | None = None
    file_sha256: str | None = None
    file_size: int | None = None
    state_keys: tuple[str, ...] | None = None  # None: the converter's defaults
    env_state_keys: tuple[str, ...] | None = None

    @property
    def task_label(self) -> str:
        return self.task

    @property
    def pending(self) -> bool:
        return not self.generated and self.file is None

    @property
    def demos_id(self) -> str:
        """The demos: the scripted recording, or the file's content."""
        if self.generated:
            base = f"{self.task}_scripted{self.num_demos}_demoseed{self.demo_seed}"
            return f"{base}-{short_hash(self.demo_args)}" if self.demo_args else base
        if self.pending:
            raise SpecError(
                f"robomimic {self.task}: no file yet (pass {ROBOMIMIC_FILE_FLAG} {self.task}=PATH)"
            )
        return f"{self.task}_file{self.num_demos}-{self.file_sha256[:8]}"

    @property
    def dataset_id(self) -> str:
        keys = [list(self.state_keys or []), list(self.env_state_keys or [])]
        return f"{self.demos_id}__keys-{short_hash(keys)}"

    @property
    def identity(self) -> dict:
        # the file's content decides the result, not where it lies (another machine, another path)
        return self.to_dict() | {"label": None, "file": None}

    def to_dict(self) -> dict:
        return {
            "source": ROBOMIMIC_SOURCE,
            "task": self.task,
            "demonstrator": self.demonstrator,
            "generated": self.generated,
            "num_demos": self.num_demos,
            "demo_seed": self.demo_seed,
            "demo_args": dict(self.demo_args),
            "file": self.file,
            "file_sha256": self.file_sha256,
            "file_size": self.file_size,
            "state_keys": None if self.state_keys is None else list(self.state_keys),
            "env_state_keys": None if self.env_state_keys is None else list(self.env_state_keys),
            "label": self.label,
            "demos_id": None if self.pending else self.demos_id,
            "dataset_id": None if self.pending else self.dataset_id,
        }


def sha256_of_file(path: Path, chunk: int = 1 << 22) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def with_file(ds: RobomimicDatasetSpec, file: Path, where: str) -> RobomimicDatasetSpec:
    """`ds` reading `file`: checked to be a robomimic file of `ds.task`, known by its content."""
    import dataclasses

    import h5py
    from gym_robomimic import TASK_BY_ENV_NAME

    file = Path(file).expanduser().resolve()
    if not file.is_file():
        raise SpecError(f"{where}: robomimic {ds.task}: {file}: no such file")
    try:
        with h5py.File(file, "r") as f:
            if "data" not in f:
                raise SpecError(
                    f"{where}: robomimic {ds.task}: {file}: no 'data' group (not a robomimic file)"
                )
            demos = [k for k in f["data"] if k.startswith("demo_")]
            env_args = json.loads(f["data"].attrs.get("env_args", "{}"))
    except OSError as e:
        raise SpecError(f"{where}: robomimic {ds.task}: {file}: not an HDF5 file ({e})") from e
    recorded = TASK_BY_ENV_NAME.get(env_args.get("env_name"))
    if recorded != ds.task:
        raise SpecError(
            f"{where}: robomimic {ds.task}: {file} was recorded in {env_args.get('env_name')!r} "
            f"(task {recorded}), not in {ds.task}'s env"
        )
    if not demos:
        raise SpecError(f"{where}: robomimic {ds.task}: {file}: no demo_* groups under data/")
    return dataclasses.replace(
        ds,
        file=str(file),
        file_sha256=sha256_of_file(file),
        file_size=file.stat().st_size,
        num_demos=len(demos),
    )


@dataclass(frozen=True)
class MethodSpec:
    name: str
    policy: str
    preset: str | None
    overrides: tuple[tuple[str, Any], ...]
    goal: str | None = None  # e.g. ">= 0.9": the report says whether the maximum success met it
    seeds: tuple[int, ...] | None = None  # the study's seeds unless given (a search screens on fewer)


@dataclass(frozen=True)
class EvalSpec:
    """The thesis' protocol: `episodes` rollouts every `every` steps (the run's maximum is reported),
    then the final and the best checkpoint re-evaluated by `lerobot-eval` on `final_episodes` fresh
    episodes starting at `seed_base + 1_000_000 * seed` (apart from the trainer's own evaluations,
    which start below 10**9, and from the demos' seeds, which start at 2**40)."""

    every: int = 5000
    episodes: int = 20
    final_episodes: int = 100
    checkpoints: tuple[str, ...] = ("last", "best")
    seed_base: int = 10**9
    batch_size: int = 10
    validation_split: float = 0.0
    validation_every: int = 0
    env_overrides: tuple[tuple[str, Any], ...] = ()

    def final_seed(self, seed: int) -> int:
        return self.seed_base + 1_000_000 * seed


@dataclass(frozen=True)
class RunSpec:
    """One training run and its evaluations: everything that decides its result."""

    dataset: DatasetSpec | RobomimicDatasetSpec
    method: MethodSpec
    scan_point: tuple[tuple[str, Any], ...]
    seed: int
    steps: int
    save_every: int
    log_every: int
    device: str
    evaluation: EvalSpec
    train_flags: tuple[str, ...]  # preset, then the method's overrides, then the scan point's

    @property
    def identity(self) -> dict:
        return {
            "dataset": self.dataset.identity,
            "policy": self.method.policy,
            "train_flags": list(self.train_flags),
            "seed": self.seed,
            "steps": self.steps,
            "save_every": self.save_every,
            "device": self.device,
            "evaluation": _eval_dict(self.evaluation),
        }

    @property
    def id(self) -> str:
        return f"{self.dataset.demos_id}__{self.method.policy}__seed{self.seed}-{short_hash(self.identity)}"

    @property
    def scan_label(self) -> str:
        return scan_label(dict(self.scan_point))

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "dataset": self.dataset.to_dict(),
            "method": {
                "name": self.method.name,
                "policy": self.method.policy,
                "preset": self.method.preset,
                "overrides": dict(self.method.overrides),
                "goal": self.method.goal,
            },
            "scan_point": dict(self.scan_point),
            "seed": self.seed,
            "steps": self.steps,
            "save_every": self.save_every,
            "log_every": self.log_every,
            "device": self.device,
            "evaluation": _eval_dict(self.evaluation),
            "train_flags": list(self.train_flags),
        }


def _eval_dict(ev: EvalSpec) -> dict:
    return {
        "every": ev.every,
        "episodes": ev.episodes,
        "final_episodes": ev.final_episodes,
        "checkpoints": list(ev.checkpoints),
        "seed_base": ev.seed_base,
        "batch_size": ev.batch_size,
        "validation_split": ev.validation_split,
        "validation_every": ev.validation_every,
        "env_overrides": dict(ev.env_overrides),
    }


@dataclass(frozen=True)
class ScanParameter:
    name: str
    flag: str
    values: tuple[Any, ...]
    methods: tuple[str, ...] = ()  # the methods it applies to (empty: all)


@dataclass(frozen=True)
class TableSpec:
    rows: str = "method"
    columns: str = "task"
    metric: str = "max_success"


@dataclass(frozen=True)
class FigureSpec:
    kind: str  # "band": smoothed mean with min/max band over seeds (Figure 6.2); "runs": one curve per run
    group: str = "method"
    panel: str = "task"
    smoothing: float = 0.6  # exponential moving average weight, as in Weights & Biases' smoothing


@dataclass
class Study:
    name: str
    title: str
    thesis: str | None
    seeds: tuple[int, ...]
    steps: int
    device: str
    datasets: list[DatasetSpec | RobomimicDatasetSpec]
    methods: list[MethodSpec]
    evaluation: EvalSpec
    table: TableSpec
    figures: list[FigureSpec]
    scan_mode: str = "one_at_a_time"
    scan: list[ScanParameter] = field(default_factory=list)
    save_every: int | None = None
    log_every: int | None = None
    presets: dict[str, dict] = field(default_factory=dict)
    source: dict = field(default_factory=dict)  # the spec as read, after --set and --preset

    def scan_points(self) -> list[tuple[tuple[str, Any], ...]]:
        """`grid`: every combination; `one_at_a_time`: the preset, then each value of each parameter alone."""
        if not self.scan:
            return [()]
        if self.scan_mode == "grid":
            return [
                tuple(zip([p.name for p in self.scan], combo, strict=True))
                for combo in itertools.product(*(p.values for p in self.scan))
            ]
        return [()] + [((p.name, v),) for p in self.scan for v in p.values]

    def _applies(self, point: tuple[tuple[str, Any], ...], method: MethodSpec) -> bool:
        scoped = {p.name: p.methods for p in self.scan}
        return all(not scoped[name] or method.name in scoped[name] for name, _ in point)

    def runs(self) -> list[RunSpec]:
        """Every run the spec asks for; a scan value equal to the preset's runs once, as the preset."""
        from lerobot_histcql.study.presets import preset_overrides

        self.check_files()
        flag_of = {p.name: p.flag for p in self.scan}
        runs: dict[str, RunSpec] = {}
        for dataset, method, point, seed in itertools.product(
            self.datasets, self.methods, self.scan_points(), self.seeds
        ):
            if not self._applies(point, method):
                continue  # a method a scanned parameter does not apply to runs once, at its preset
            if method.seeds is not None and seed not in method.seeds:
                continue
            overrides = preset_overrides(method.preset, method.policy, self.presets)
            overrides |= dict(method.overrides)
            overrides |= {flag_of[name]: value for name, value in point}
            run = RunSpec(
                dataset=dataset,
                method=method,
                scan_point=point,
                seed=seed,
                steps=self.steps,
                save_every=self.save_every or self.evaluation.every,
                log_every=self.log_every or max(1, min(1000, self.steps // 10)),
                device=self.device,
                evaluation=self.evaluation,
                train_flags=tuple(as_flags(overrides)),
            )
            runs.setdefault(run.id, run)
        return list(runs.values())

    @property
    def trains(self) -> bool:
        return bool(self.methods)

    def check_files(self) -> None:
        """A robomimic dataset given by path needs its file: name each missing task and the flag."""
        missing = [d.task for d in self.datasets if isinstance(d, RobomimicDatasetSpec) and d.pending]
        if missing:
            flags = " ".join(f"{ROBOMIMIC_FILE_FLAG} {t}=PATH.hdf5" for t in missing)
            raise SpecError(
                f"{self.name}: no robomimic file for task(s) {', '.join(missing)}; pass {flags} "
                "(or drop those tasks: --set 'datasets=[...]')"
            )


# ---- parsing ----------------------------------------------------------------------------------------


class _Reader:
    """Reads one mapping of the spec, naming the file and the key in every error."""

    def __init__(self, path: Path, where: str, data: Any, allowed: set[str]) -> None:
        if not isinstance(data, dict):
            raise SpecError(f"{path}: {where} must be a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise SpecError(f"{path}: {where} has unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        self.path, self.where, self.data = path, where, data

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ..., check=None) -> Any:
        if key not in self.data:
            if default is ...:
                raise SpecError(f"{self.path}: {self.where}.{key} is required")
            return default
        value = self.data[key]
        if isinstance(value, bool) and kind in (int, float, (int, float)):
            raise SpecError(f"{self.path}: {self.where}.{key} must be a number, got {value!r}")
        if kind is float and isinstance(value, int):
            value = float(value)
        if not isinstance(value, kind):
            raise SpecError(f"{self.path}: {self.where}.{key} has the wrong type: {value!r}")
        if check is not None and not check(value):
            raise SpecError(f"{self.path}: {self.where}.{key} has an invalid value: {value!r}")
        return value

    def fail(self, key: str, message: str) -> SpecError:
        return SpecError(f"{self.path}: {self.where}.{key}: {message}")


def _listify(value: Any) -> list:
    return list(value) if isinstance(value, list) else [value]


def _parse_datasets(path: Path, entries: Any) -> list[DatasetSpec]:
    import gym_grasp

    if not isinstance(entries, list):
        raise SpecError(f"{path}: datasets must be a list")
    out: list[DatasetSpec | RobomimicDatasetSpec] = []
    keys = {"task", "demonstrator", "num_demos", "demo_seed", "obs_types", "extra_obs_types", "label"}
    for i, entry in enumerate(entries):
        if isinstance(entry, dict) and entry.get("source", "grasp") != "grasp":
            out += _parse_robomimic_dataset(path, i, entry)
            continue
        r = _Reader(path, f"datasets[{i}]", entry, keys | {"demo_args", "source"})
        tasks = _listify(r.get("task", (str, list)))
        demonstrators = _listify(r.get("demonstrator", (str, list)))
        num_demos = r.get("num_demos", int, 200, lambda n: n > 0)
        demo_seed = r.get("demo_seed", int, 0, lambda n: n >= 0)
        obs_types = r.get("obs_types", list, None)
        extra = r.get("extra_obs_types", list, [])
        label = r.get("label", str, None)
        demo_args = r.get("demo_args", dict, {})
        for task, demonstrator in itertools.product(tasks, demonstrators):
            if task not in gym_grasp.TASKS:
                raise r.fail("task", f"unknown gym-grasp task {task!r}; known: {sorted(gym_grasp.TASKS)}")
            if demonstrator not in DEMONSTRATOR_LABELS:
                raise r.fail("demonstrator", f"{demonstrator!r} is not one of {sorted(DEMONSTRATOR_LABELS)}")
            task_spec = gym_grasp.TASKS[task]
            chosen = tuple(obs_types if obs_types is not None else task_spec.default_obs_types) + tuple(extra)
            bad = [t for t in chosen if t not in task_spec.available_obs_types]
            if bad:
                raise r.fail(
                    "obs_types",
                    f"{task} has no observation type(s) {bad}; available: {task_spec.available_obs_types}",
                )
            if len(set(chosen)) != len(chosen):
                raise r.fail("obs_types", f"duplicates in {list(chosen)}")
            out.append(
                DatasetSpec(
                    task=task,
                    demonstrator=demonstrator,
                    num_demos=num_demos,
                    demo_seed=demo_seed,
                    obs_types=chosen,
                    label=label or f"{task.removesuffix('-v0')} {demonstrator}",
                    demo_args=tuple(sorted(demo_args.items())),
                )
            )
    return out


def _parse_robomimic_dataset(path: Path, i: int, entry: dict) -> list[RobomimicDatasetSpec]:
    """`{source: robomimic, task: ..., file: PATH}` (a file; without `file`, one from --dataset-file)
    or `{source: robomimic, task: ..., num_demos: N, demo_seed: S}` (scripted demos)."""
    from gym_robomimic import TASKS
    from gym_robomimic.demos import EXPERTS

    where = f"datasets[{i}]"
    keys = {"source", "task", "file", "num_demos", "demo_seed", "demo_args", "demonstrator", "label"}
    r = _Reader(path, where, entry, keys | {"state_keys", "env_state_keys"})
    if r.get("source", str) != ROBOMIMIC_SOURCE:
        raise r.fail("source", f"{entry['source']!r} is not one of ['grasp', '{ROBOMIMIC_SOURCE}']")
    tasks = _listify(r.get("task", (str, list)))
    file = r.get("file", str, None)
    generated = "num_demos" in entry
    if generated and file is not None:
        raise r.fail("file", "give a file or num_demos (scripted demos), not both")
    if file is not None and len(tasks) > 1:
        raise r.fail("file", f"one file cannot hold the tasks {tasks}: one entry per file")
    state_keys = r.get("state_keys", list, None)
    env_state_keys = r.get("env_state_keys", list, None)
    out = []
    for task in tasks:
        if task not in TASKS:
            raise r.fail("task", f"unknown robomimic task {task!r}; known: {sorted(TASKS)}")
        if generated and task not in EXPERTS:
            raise r.fail("task", f"no scripted demos for {task}; scripted tasks: {sorted(EXPERTS)}")
        demonstrator = r.get("demonstrator", str, "scripted" if generated else "file")
        ds = RobomimicDatasetSpec(
            task=task,
            label=r.get("label", str, None) or f"{task} {demonstrator}",
            demonstrator=demonstrator,
            generated=generated,
            num_demos=r.get("num_demos", int, None, lambda n: n > 0) if generated else None,
            demo_seed=r.get("demo_seed", int, 0, lambda n: n >= 0) if generated else None,
            demo_args=tuple(sorted(r.get("demo_args", dict, {}).items())) if generated else (),
            state_keys=None if state_keys is None else tuple(state_keys),
            env_state_keys=None if env_state_keys is None else tuple(env_state_keys),
        )
        if file is not None:
            ds = with_file(ds, path.parent / Path(file).expanduser(), f"{path}: {where}.file")
        out.append(ds)
    return out


def apply_dataset_files(study: Study, files: list[str]) -> None:
    """`--dataset-file TASK=PATH`: the file of the spec's robomimic `TASK` dataset(s) given by path."""
    by_task: dict[str, list[int]] = {}
    for i, d in enumerate(study.datasets):
        if isinstance(d, RobomimicDatasetSpec) and not d.generated:
            by_task.setdefault(d.task, []).append(i)
    for item in files:
        task, sep, file = item.partition("=")
        if not sep or not task or not file:
            raise SpecError(
                f"{ROBOMIMIC_FILE_FLAG} {item!r}: expected TASK=PATH, e.g. Lift=/data/lift/ph/low_dim_v141.hdf5"
            )
        if task not in by_task:
            raise SpecError(
                f"{ROBOMIMIC_FILE_FLAG} {item}: {study.name} has no robomimic dataset of task {task!r} "
                f"given by path; its tasks: {sorted(by_task)}"
            )
        for i in by_task[task]:
            study.datasets[i] = with_file(study.datasets[i], Path(file), f"{ROBOMIMIC_FILE_FLAG} {item}")


def _parse_methods(
    path: Path,
    entries: Any,
    default_preset: str | None,
    known_presets: set[str],
    study_seeds: tuple[int, ...],
) -> list:
    if not isinstance(entries, list):
        raise SpecError(f"{path}: methods must be a list")
    out = []
    for i, entry in enumerate(entries):
        r = _Reader(path, f"methods[{i}]", entry, {"name", "policy", "preset", "overrides", "goal", "seeds"})
        policy = r.get("policy", str, check=lambda p: p in POLICY_TYPES)
        preset = r.get("preset", str, default_preset)
        if preset is not None and preset not in known_presets:
            raise r.fail("preset", f"unknown preset {preset!r}; known: {sorted(known_presets)}")
        overrides = r.get("overrides", dict, {})
        reserved = sorted(set(overrides) & RESERVED_FLAGS)
        if reserved:
            raise r.fail(
                "overrides", f"{reserved} are set from the spec's own fields (steps, seeds, evaluation)"
            )
        goal = r.get("goal", str, None)
        if goal is not None:
            parse_goal(goal, r)
        seeds = r.get("seeds", list, None)
        if seeds is not None and (not seeds or not set(seeds) <= set(study_seeds)):
            raise r.fail("seeds", f"{seeds!r} must be some of the study's seeds {list(study_seeds)}")
        name = r.get("name", str, policy)
        out.append(
            MethodSpec(
                name, policy, preset, tuple(overrides.items()), goal, None if seeds is None else tuple(seeds)
            )
        )
    names = [m.name for m in out]
    if len(set(names)) != len(names):
        raise SpecError(f"{path}: methods have duplicate names {names}")
    return out


def parse_goal(goal: str, reader: _Reader | None = None) -> tuple[str, float]:
    op, _, value = goal.partition(" ")
    try:
        if op not in (">=", "<="):
            raise ValueError
        return op, float(value)
    except ValueError:
        msg = f"goal must read '>= X' or '<= X', got {goal!r}"
        raise (reader.fail("goal", msg) if reader else SpecError(msg)) from None


def _parse_evaluation(path: Path, data: Any) -> EvalSpec:
    r = _Reader(
        path,
        "evaluation",
        data,
        {"every", "episodes", "final_episodes", "checkpoints", "seed_base", "batch_size"}
        | {"validation_split", "validation_every", "env_overrides"},
    )
    positive = lambda n: n > 0  # noqa: E731
    ev = EvalSpec(
        every=r.get("every", int, 5000, positive),
        episodes=r.get("episodes", int, 20, positive),
        final_episodes=r.get("final_episodes", int, 100, lambda n: n >= 0),
        checkpoints=tuple(r.get("checkpoints", list, ["last", "best"], lambda c: set(c) <= {"last", "best"})),
        seed_base=r.get("seed_base", int, 10**9, lambda n: n >= 10**9),
        batch_size=r.get("batch_size", int, 10, positive),
        validation_split=r.get("validation_split", float, 0.0, lambda v: 0.0 <= v < 1.0),
        validation_every=r.get("validation_every", int, 0, lambda n: n >= 0),
        env_overrides=tuple(r.get("env_overrides", dict, {}).items()),
    )
    if ev.validation_every and not ev.validation_split:
        raise r.fail("validation_every", "needs validation_split > 0 (the held-out episodes)")
    bad = [k for k, _ in ev.env_overrides if not k.startswith(("env.", "eval.")) or k in RESERVED_FLAGS]
    if bad:
        raise r.fail("env_overrides", f"{bad}: only env.* / eval.* flags the harness does not set itself")
    return ev


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise SpecError(f"--set {dotted}: {key} is not a mapping")
    node[keys[-1]] = value


def load_study(
    path: Path, sets: list[str] = (), preset: str | None = None, dataset_files: list[str] = ()
) -> Study:
    """Read and validate a spec; `sets` are `key.sub=value` overrides (YAML values), `preset` replaces
    every method's preset (a name, or a YAML file holding one preset), `dataset_files` are
    `TASK=PATH` robomimic files for the spec's datasets given by path."""
    from lerobot_histcql.study.presets import load_preset_file, packaged_presets

    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SpecError(f"{path}: cannot read the study spec: {e}") from e
    raw = copy.deepcopy(raw)
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SpecError(f"--set {item!r}: expected KEY=VALUE")
        _set_dotted(raw, key, yaml.safe_load(value))
    allowed = {"name", "title", "thesis", "seeds", "steps", "device", "preset", "presets", "datasets"}
    allowed |= {"methods", "evaluation", "scan", "table", "figures", "save_every", "log_every", "notes"}
    r = _Reader(path, "study", raw, allowed)
    r.get("notes", list, [], lambda notes: all(isinstance(n, str) for n in notes))  # the report prints them
    presets = packaged_presets() | r.get("presets", dict, {})
    default_preset = r.get("preset", str, None)
    if preset is not None:
        if Path(preset).suffix in (".yaml", ".yml"):
            presets |= load_preset_file(Path(preset))
            preset = Path(preset).stem
        default_preset = preset
    methods_raw = r.get("methods", list, [])
    if preset is not None:
        for m in methods_raw:
            if isinstance(m, dict):
                m["preset"] = preset
    scan_raw = r.get("scan", dict, {})
    sr = _Reader(path, "scan", scan_raw, {"mode", "parameters"})
    scan = []
    for name, entry in sr.get("parameters", dict, {}).items():
        pr = _Reader(path, f"scan.parameters.{name}", entry, {"flag", "values", "methods"})
        flag = pr.get("flag", str)
        if flag in RESERVED_FLAGS:
            raise pr.fail("flag", f"{flag} is set from the spec's own fields")
        methods = tuple(pr.get("methods", list, []))
        unknown = sorted(
            set(methods) - {m.get("name", m.get("policy")) for m in methods_raw if isinstance(m, dict)}
        )
        if unknown:
            raise pr.fail("methods", f"no method named {unknown}")
        scan.append(ScanParameter(name, flag, tuple(pr.get("values", list, check=bool)), methods))
    tr = _Reader(path, "table", r.get("table", dict, {}), {"rows", "columns", "metric"})
    table = TableSpec(
        rows=tr.get("rows", str, "method", lambda a: a in AXES),
        columns=tr.get("columns", str, "task", lambda a: a in AXES),
        metric=tr.get("metric", str, "max_success", lambda m: m in METRICS),
    )
    figures = []
    for i, entry in enumerate(r.get("figures", list, [])):
        fr = _Reader(path, f"figures[{i}]", entry, {"kind", "group", "panel", "smoothing"})
        figures.append(
            FigureSpec(
                kind=fr.get("kind", str, check=lambda k: k in ("band", "runs")),
                group=fr.get("group", str, "method", lambda a: a in AXES),
                panel=fr.get("panel", str, "task", lambda a: a in AXES),
                smoothing=fr.get("smoothing", float, 0.6, lambda s: 0.0 <= s < 1.0),
            )
        )
    seeds = tuple(r.get("seeds", list, [0, 1, 2], lambda s: all(isinstance(x, int) and x >= 0 for x in s)))
    study = Study(
        name=r.get("name", str, path.stem),
        title=r.get("title", str, path.stem),
        thesis=r.get("thesis", str, None),
        seeds=seeds,
        steps=r.get("steps", int, check=lambda n: n > 0),
        device=r.get("device", str, "cpu"),
        datasets=_parse_datasets(path, r.get("datasets", list)),
        methods=_parse_methods(path, methods_raw, default_preset, set(presets), seeds),
        evaluation=_parse_evaluation(path, r.get("evaluation", dict, {})),
        table=table,
        figures=figures,
        scan_mode=sr.get("mode", str, "one_at_a_time", lambda m: m in ("one_at_a_time", "grid")),
        scan=scan,
        save_every=r.get("save_every", int, None, lambda n: n > 0),
        log_every=r.get("log_every", int, None, lambda n: n > 0),
        presets=presets,
        source=raw,
    )
    last_seed = study.evaluation.final_seed(max(study.seeds)) + study.evaluation.final_episodes
    if last_seed >= EVAL_SEED_LIMIT:
        raise SpecError(f"{path}: evaluation seeds reach {last_seed}, past 2**32; use smaller seeds")
    if study.trains and table.metric == "demo_length":
        raise SpecError(f"{path}: table.metric demo_length is for a spec without methods")
    apply_dataset_files(study, list(dataset_files))
    return study
