"""gym-grasp demonstrations: recorded by `lerobot-histcql-demos`, converted with a choice of
observation types, evaluated in the task's gym-grasp env."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from lerobot_histcql.study.flags import flag_value, short_hash
from lerobot_histcql.study.reader import SpecReader, listify, non_negative, positive

DEMONSTRATOR_LABELS = {"machine": "machine-generated", "human": "human"}  # the thesis' row names
KEYS = {"source", "task", "demonstrator", "num_demos", "demo_seed", "obs_types", "extra_obs_types"}
KEYS |= {"label", "demo_args"}


@dataclass(frozen=True)
class GraspDatasetSpec:
    """Demonstrations of one task by one demonstrator, converted with one choice of observation types."""

    kind: ClassVar[str] = "grasp"
    eval_batch: ClassVar[int | None] = None

    task: str
    demonstrator: str
    num_demos: int
    demo_seed: int
    obs_types: tuple[str, ...]
    label: str
    demo_args: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def parse(cls, path: Path, where: str, entry: Any) -> list[GraspDatasetSpec]:
        """One entry; `task` and `demonstrator` may be lists (one dataset per combination)."""
        r = SpecReader(path, where, entry, KEYS)
        tasks = listify(r.get("task", (str, list)))
        demonstrators = listify(r.get("demonstrator", (str, list)))
        common = {
            "num_demos": r.get("num_demos", int, 200, positive),
            "demo_seed": r.get("demo_seed", int, 0, non_negative),
            "demo_args": tuple(sorted(r.get("demo_args", dict, {}).items())),
        }
        label = r.get("label", str, None)
        out = []
        for task, demonstrator in itertools.product(tasks, demonstrators):
            obs_types = _obs_types(r, task)
            if demonstrator not in DEMONSTRATOR_LABELS:
                raise r.fail("demonstrator", f"{demonstrator!r} is not one of {sorted(DEMONSTRATOR_LABELS)}")
            label_ = label or f"{task.removesuffix('-v0')} {demonstrator}"
            out.append(cls(task, demonstrator, obs_types=obs_types, label=label_, **common))
        return out

    @property
    def task_label(self) -> str:
        return self.task.removesuffix("-v0")

    @property
    def takes_file(self) -> bool:
        return False

    @property
    def pending(self) -> bool:
        return False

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
        # `label` names a cell, not a result: it stays in the hashed mapping, empty, as the
        # committed runs were named with it.
        return {
            "task": self.task,
            "demonstrator": self.demonstrator,
            "num_demos": self.num_demos,
            "demo_seed": self.demo_seed,
            "obs_types": list(self.obs_types),
            "label": None,
            "demo_args": dict(self.demo_args),
            "demos_id": self.demos_id,
            "dataset_id": self.dataset_id,
        }

    def to_dict(self) -> dict:
        return self.identity | {"label": self.label}

    def with_file(self, file: Path, where: str) -> GraspDatasetSpec:
        raise TypeError(f"{where}: gym-grasp demos are recorded, not given by path")

    def demos_path(self, datasets: Path) -> Path:
        return datasets / f"{self.demos_id}.hdf5"

    def demo_command(self, bin_dir: Path, demos: Path) -> list[str]:
        args = [
            str(bin_dir / "lerobot-histcql-demos"),
            *("--task", self.task, "--demonstrator", self.demonstrator),
            *("--num-demos", str(self.num_demos), "--seed", str(self.demo_seed)),
            *("--out", str(demos), "--no-progress"),
        ]
        return args + demo_arg_flags(self.demo_args)

    def convert_args(self) -> tuple[str, list[str]]:
        return "teleop", ["--obs-types", ",".join(self.obs_types)]

    def env_flags(self, dataset: Path) -> list[str]:
        return [
            "--env.type=grasp",
            f"--env.task={self.task}",
            f"--env.obs_types={flag_value(list(self.obs_types))}",
        ]

    def resume_flags(self, dataset: Path) -> list[str]:
        return []


def _obs_types(r: SpecReader, task: str) -> tuple[str, ...]:
    """`obs_types` (the task's defaults if absent) plus `extra_obs_types`, checked by the task."""
    import gym_grasp

    if task not in gym_grasp.TASKS:
        raise r.fail("task", f"unknown gym-grasp task {task!r}; known: {sorted(gym_grasp.TASKS)}")
    task_spec = gym_grasp.TASKS[task]
    base = r.get("obs_types", list, None)
    chosen = tuple(task_spec.default_obs_types if base is None else base) + tuple(
        r.get("extra_obs_types", list, [])
    )
    try:
        return task_spec.check_obs_types(chosen)
    except ValueError as e:
        raise r.fail("obs_types", str(e)) from None


def demo_arg_flags(demo_args: tuple[tuple[str, Any], ...]) -> list[str]:
    """A spec's `demo_args` as the recording command's `--kebab-case VALUE` options."""
    return [a for key, value in demo_args for a in (f"--{key.replace('_', '-')}", flag_value(value))]
