"""robomimic low-dim data: a HDF5 file by path (known by its content), or scripted robosuite demos
(`lerobot-histcql-robomimic-demos`); converted with a choice of state keys and evaluated in
robosuite, rebuilt from the converted dataset's `env_args`."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from lerobot_histcql.study.flags import short_hash
from lerobot_histcql.study.reader import SpecError, SpecReader, listify, non_negative, positive
from lerobot_histcql.study.sources.grasp import demo_arg_flags

DATASET_FILE_FLAG = "--dataset-file"
KEYS = {"source", "task", "file", "num_demos", "demo_seed", "demo_args", "demonstrator", "label"}
KEYS |= {"state_keys", "env_state_keys"}
EPISODE_SEED_STRIDE = 1_000_003  # demo seed s records episodes from DEMO_SEED_BASE + s * stride


@dataclass(frozen=True)
class RobomimicDatasetSpec:
    """A robomimic low-dim dataset: a file by path (`file`), or `num_demos` scripted demos.

    A file-by-path entry without its file yet (`file` None, `generated` False) is waiting for
    `--dataset-file TASK=PATH`; a study holding one cannot expand into runs."""

    kind: ClassVar[str] = "robomimic"
    # One env at a time: a robosuite sim per batch slot costs its build time and memory, and CPU
    # rollouts gain nothing from the batch.
    eval_batch: ClassVar[int | None] = 1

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

    @classmethod
    def parse(cls, path: Path, where: str, entry: Any) -> list[RobomimicDatasetSpec]:
        """`{source: robomimic, task: ..., file: PATH}` (a file; without `file`, one from
        --dataset-file) or `{source: robomimic, task: ..., num_demos: N, demo_seed: S}` (scripted)."""
        r = SpecReader(path, where, entry, KEYS)
        tasks = listify(r.get("task", (str, list)))
        file = r.get("file", str, None)
        generated = "num_demos" in entry
        if generated and file is not None:
            raise r.fail("file", "give a file or num_demos (scripted demos), not both")
        if file is not None and len(tasks) > 1:
            raise r.fail("file", f"one file cannot hold the tasks {tasks}: one entry per file")
        out = [cls._parse_task(r, task, generated) for task in tasks]
        if file is not None:
            out = [ds.with_file(path.parent / Path(file).expanduser(), f"{path}: {where}.file") for ds in out]
        return out

    @classmethod
    def _parse_task(cls, r: SpecReader, task: str, generated: bool) -> RobomimicDatasetSpec:
        from gym_robomimic import TASKS
        from gym_robomimic.demos import EXPERTS

        if task not in TASKS:
            raise r.fail("task", f"unknown robomimic task {task!r}; known: {sorted(TASKS)}")
        if generated and task not in EXPERTS:
            raise r.fail("task", f"no scripted demos for {task}; scripted tasks: {sorted(EXPERTS)}")
        state_keys = r.get("state_keys", list, None)
        env_state_keys = r.get("env_state_keys", list, None)
        demonstrator = r.get("demonstrator", str, "scripted" if generated else "file")
        return cls(
            task=task,
            label=r.get("label", str, None) or f"{task} {demonstrator}",
            demonstrator=demonstrator,
            generated=generated,
            num_demos=r.get("num_demos", int, None, positive) if generated else None,
            demo_seed=r.get("demo_seed", int, 0, non_negative) if generated else None,
            demo_args=tuple(sorted(r.get("demo_args", dict, {}).items())) if generated else (),
            state_keys=None if state_keys is None else tuple(state_keys),
            env_state_keys=None if env_state_keys is None else tuple(env_state_keys),
        )

    @property
    def task_label(self) -> str:
        return self.task

    @property
    def takes_file(self) -> bool:
        return not self.generated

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
            raise SpecError(f"robomimic {self.task}: no file yet (pass {DATASET_FILE_FLAG} {self.task}=PATH)")
        return f"{self.task}_file{self.num_demos}-{self.file_sha256[:8]}"

    @property
    def dataset_id(self) -> str:
        keys = [list(self.state_keys or []), list(self.env_state_keys or [])]
        return f"{self.demos_id}__keys-{short_hash(keys)}"

    @property
    def identity(self) -> dict:
        # The file's content decides the result, not where it lies (another machine, another path);
        # `label` names a cell. Both stay in the hashed mapping, empty, as the committed runs were
        # named with them.
        return {
            "source": self.kind,
            "task": self.task,
            "demonstrator": self.demonstrator,
            "generated": self.generated,
            "num_demos": self.num_demos,
            "demo_seed": self.demo_seed,
            "demo_args": dict(self.demo_args),
            "file": None,
            "file_sha256": self.file_sha256,
            "file_size": self.file_size,
            "state_keys": _listed(self.state_keys),
            "env_state_keys": _listed(self.env_state_keys),
            "label": None,
            "demos_id": None if self.pending else self.demos_id,
            "dataset_id": None if self.pending else self.dataset_id,
        }

    def to_dict(self) -> dict:
        return self.identity | {"file": self.file, "label": self.label}

    def with_file(self, file: Path, where: str) -> RobomimicDatasetSpec:
        """This dataset reading `file`: checked to be a robomimic file of its task, known by its content."""
        file = Path(file).expanduser().resolve()
        num_demos = _check_file(file, self.task, f"{where}: robomimic {self.task}: {file}")
        return dataclasses.replace(
            self,
            file=str(file),
            file_sha256=sha256_of_file(file),
            file_size=file.stat().st_size,
            num_demos=num_demos,
        )

    def demos_path(self, datasets: Path) -> Path:
        return datasets / f"{self.demos_id}.hdf5" if self.generated else Path(self.file)

    def demo_command(self, bin_dir: Path, demos: Path) -> list[str] | None:
        if not self.generated:
            return None  # a file given by path is read where it lies
        from gym_grasp.demos import DEMO_SEED_BASE

        # episode seeds far above the evaluations' (start_seed + i), as gym-grasp's demos
        first_seed = DEMO_SEED_BASE + self.demo_seed * EPISODE_SEED_STRIDE
        args = [
            str(bin_dir / "lerobot-histcql-robomimic-demos"),
            *(self.task, "--output", str(demos), "--num-demos", str(self.num_demos)),
            *("--seed", str(first_seed), "--overwrite"),  # a file left by a kill before its .json
        ]
        return args + demo_arg_flags(self.demo_args)

    def convert_args(self) -> tuple[str, list[str]]:
        keys = [("--state-keys", self.state_keys), ("--env-state-keys", self.env_state_keys)]
        return "robomimic", [a for flag, k in keys if k is not None for a in (flag, ",".join(k))]

    def env_flags(self, dataset: Path) -> list[str]:
        return ["--env.type=robomimic", f"--env.dataset_root={dataset}"]

    def resume_flags(self, dataset: Path) -> list[str]:
        return [f"--env.dataset_root={dataset}"]  # the env is rebuilt from the dataset, wherever it is now


def _listed(keys: tuple[str, ...] | None) -> list[str] | None:
    return None if keys is None else list(keys)


def _check_file(file: Path, task: str, where: str) -> int:
    """The number of demos in `file`, a robomimic HDF5 file recorded in `task`'s env."""
    import h5py
    from gym_robomimic import TASK_BY_ENV_NAME

    if not file.is_file():
        raise SpecError(f"{where}: no such file")
    try:
        with h5py.File(file, "r") as f:
            if "data" not in f:
                raise SpecError(f"{where}: no 'data' group (not a robomimic file)")
            demos = [k for k in f["data"] if k.startswith("demo_")]
            env_args = json.loads(f["data"].attrs.get("env_args", "{}"))
    except OSError as e:
        raise SpecError(f"{where}: not an HDF5 file ({e})") from e
    recorded = TASK_BY_ENV_NAME.get(env_args.get("env_name"))
    if recorded != task:
        raise SpecError(
            f"{where} was recorded in {env_args.get('env_name')!r} (task {recorded}), not in {task}'s env"
        )
    if not demos:
        raise SpecError(f"{where}: no demo_* groups under data/")
    return len(demos)


def sha256_of_file(path: Path, chunk: int = 1 << 22) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()
