"""Where a study's demonstrations come from: one class per kind of data, chosen in one place.

A data source knows everything the harness does differently for its kind of data: how a spec
entry reads (`parse`), what names its demos and its converted dataset (`demos_id`, `dataset_id`,
`identity`), the command that records its demos (`demo_command`; None for a file read where it
lies), the converter's arguments (`convert_args`) and the env its policies are evaluated in
(`env_flags`). A new kind of data is one new module here and one line in `SOURCES`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, Protocol, Self

from lerobot_histcql.study.reader import SpecError
from lerobot_histcql.study.sources.grasp import GraspDatasetSpec
from lerobot_histcql.study.sources.robomimic import DATASET_FILE_FLAG, RobomimicDatasetSpec


class DataSource(Protocol):
    """Demonstrations of one task, converted one way: the dataset half of a run."""

    kind: ClassVar[str]  # the spec's `source:`
    eval_batch: ClassVar[int | None]  # rollouts evaluated at once (None: the spec's batch_size)
    task: str
    label: str  # a cell's name in tables; not part of the identity
    demonstrator: str
    num_demos: int | None
    demo_seed: int | None

    @classmethod
    def parse(cls, path: Path, where: str, entry: Any) -> list[Self]: ...

    @property
    def task_label(self) -> str: ...

    @property
    def takes_file(self) -> bool:
        """Whether `--dataset-file TASK=PATH` gives this dataset its file."""

    @property
    def pending(self) -> bool:
        """Whether it still waits for its file (a study holding it cannot expand into runs)."""

    @property
    def demos_id(self) -> str: ...

    @property
    def dataset_id(self) -> str: ...

    @property
    def identity(self) -> dict:
        """Everything about the data that decides a run's result."""

    def to_dict(self) -> dict: ...

    def with_file(self, file: Path, where: str) -> Self: ...

    def demos_path(self, datasets: Path) -> Path:
        """The HDF5 file of the demos: recorded into `datasets`, or a file given by path."""

    def demo_command(self, bin_dir: Path, demos: Path) -> list[str] | None:
        """The command that records the demos into `demos`; None for a file given by path."""

    def convert_args(self) -> tuple[str, list[str]]:
        """`lerobot-histcql-convert`'s format and its observation flags."""

    def env_flags(self, dataset: Path) -> list[str]:
        """The `--env.*` flags of the env the policy is evaluated in."""

    def resume_flags(self, dataset: Path) -> list[str]:
        """Flags a resumed training needs where the converted dataset may have moved."""


# The one place that dispatches on the kind of data.
SOURCES: dict[str, type[DataSource]] = {
    GraspDatasetSpec.kind: GraspDatasetSpec,
    RobomimicDatasetSpec.kind: RobomimicDatasetSpec,
}


def parse_datasets(path: Path, entries: Any) -> list[DataSource]:
    """The spec's `datasets:` list, each entry read by the class its `source:` names (default grasp)."""
    if not isinstance(entries, list):
        raise SpecError(f"{path}: datasets must be a list")
    out: list[DataSource] = []
    for i, entry in enumerate(entries):
        kind = (
            entry.get("source", GraspDatasetSpec.kind) if isinstance(entry, dict) else GraspDatasetSpec.kind
        )
        if kind not in SOURCES:
            raise SpecError(f"{path}: datasets[{i}].source: {kind!r} is not one of {list(SOURCES)}")
        out += SOURCES[kind].parse(path, f"datasets[{i}]", entry)
    return out


__all__ = [
    "DATASET_FILE_FLAG",
    "DataSource",
    "GraspDatasetSpec",
    "RobomimicDatasetSpec",
    "SOURCES",
    "parse_datasets",
]
