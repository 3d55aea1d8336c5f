"""A study spec: a small YAML file naming datasets, methods, seeds, steps and the evaluation protocol.

`load_study(path)` validates the file (an error names the file and the key) and `Study.runs()`
expands it into one `RunSpec` per dataset x method x scan point x seed. A run's folder name holds
a hash of everything that decides its result, so two specs that ask for the same run share it and
a changed setting never reuses a run made with another.

A dataset is gym-grasp demos (`lerobot-histcql-demos`) or a robomimic low-dim HDF5 file
(`source: robomimic`): a file by path (`file:`, or `--dataset-file TASK=PATH` on the command line),
or scripted robosuite demos (`num_demos:`, `lerobot-histcql-robomimic-demos`). A file is known by
its content (SHA-256): the same file at another path is the same dataset, an edited one a new one.

The parts live in their own modules; this one names them in one place:
`flags` (spec values as command-line flags, hashes), `reader` (errors naming file and key),
`sources` (one class per kind of data), `model` (the spec's values and the run expansion) and
`parse` (the file read into a `Study`).
"""

from lerobot_histcql.study.flags import RESERVED_FLAGS, as_flags, flag_value, scan_label, short_hash
from lerobot_histcql.study.model import (
    AXES,
    EVAL_SEED_LIMIT,
    METRICS,
    EvalSpec,
    FigureSpec,
    MethodSpec,
    RunSpec,
    ScanParameter,
    Study,
    TableSpec,
)
from lerobot_histcql.study.parse import apply_dataset_files, load_study, parse_goal
from lerobot_histcql.study.reader import SpecError
from lerobot_histcql.study.sources import DataSource, GraspDatasetSpec, RobomimicDatasetSpec
from lerobot_histcql.study.sources.grasp import DEMONSTRATOR_LABELS

__all__ = [
    "AXES",
    "DEMONSTRATOR_LABELS",
    "EVAL_SEED_LIMIT",
    "METRICS",
    "RESERVED_FLAGS",
    "DataSource",
    "EvalSpec",
    "FigureSpec",
    "GraspDatasetSpec",
    "MethodSpec",
    "RobomimicDatasetSpec",
    "RunSpec",
    "ScanParameter",
    "SpecError",
    "Study",
    "TableSpec",
    "apply_dataset_files",
    "as_flags",
    "flag_value",
    "load_study",
    "parse_goal",
    "scan_label",
    "short_hash",
]
