"""What a study spec says, as values: methods, the evaluation protocol, scans, tables, figures, and
the runs they expand into.

A run's folder name holds a hash of its `identity`, an explicit list of everything that decides its
result, so two specs that ask for the same run share it and a changed setting never reuses a run
made with another. `to_dict` is what the records show; a field added there changes no run id.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from lerobot_histcql.study.flags import as_flags, scan_label, short_hash
from lerobot_histcql.study.reader import SpecError
from lerobot_histcql.study.sources import DATASET_FILE_FLAG, DataSource

METRICS = ("max_success", "final_success", "best_success", "demo_length")
AXES = ("method", "dataset", "task", "demonstrator", "scan")
EVAL_SEED_LIMIT = 2**32  # LeRobot's set_seed feeds the seed to numpy, which takes 32 bits


@dataclass(frozen=True)
class MethodSpec:
    name: str
    policy: str
    preset: str | None
    overrides: tuple[tuple[str, Any], ...]
    goal: str | None = None  # e.g. ">= 0.9": the report says whether the maximum success met it
    seeds: tuple[int, ...] | None = None  # the study's seeds unless given (a search screens on fewer)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "policy": self.policy,
            "preset": self.preset,
            "overrides": dict(self.overrides),
            "goal": self.goal,
        }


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

    @property
    def identity(self) -> dict:
        return {
            "every": self.every,
            "episodes": self.episodes,
            "final_episodes": self.final_episodes,
            "checkpoints": list(self.checkpoints),
            "seed_base": self.seed_base,
            "batch_size": self.batch_size,
            "validation_split": self.validation_split,
            "validation_every": self.validation_every,
            "env_overrides": dict(self.env_overrides),
        }

    def to_dict(self) -> dict:
        return dict(self.identity)  # every field decides the result


@dataclass(frozen=True)
class RunSpec:
    """One training run and its evaluations."""

    dataset: DataSource
    method: MethodSpec
    scan_point: tuple[tuple[str, Any], ...]
    seed: int
    steps: int
    save_every: int
    log_every: int
    device: str
    evaluation: EvalSpec
    train_flags: tuple[str, ...]  # preset, then the method's overrides, then the scan point's
    # Trained with its seed group's other seeds in one `--seeds` process (the spec's `batch_seeds`): how
    # the run executes, like `--jobs`, so neither its identity nor `to_dict` holds it; the provenance of
    # a run trained so does (`seed_groups`).
    batch_seeds: bool = False

    @property
    def seed_group_key(self) -> str:
        """Equal for the runs that differ in their seed only: everything their training is given but it."""
        return short_hash({k: v for k, v in self.identity.items() if k != "seed"} | {"log": self.log_every})

    @property
    def identity(self) -> dict:
        """Everything that decides the run's result (not the method's name, the log interval or labels)."""
        return {
            "dataset": self.dataset.identity,
            "policy": self.method.policy,
            "train_flags": list(self.train_flags),
            "seed": self.seed,
            "steps": self.steps,
            "save_every": self.save_every,
            "device": self.device,
            "evaluation": self.evaluation.identity,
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
            "method": self.method.to_dict(),
            "scan_point": dict(self.scan_point),
            "seed": self.seed,
            "steps": self.steps,
            "save_every": self.save_every,
            "log_every": self.log_every,
            "device": self.device,
            "evaluation": self.evaluation.to_dict(),
            "train_flags": list(self.train_flags),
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
    datasets: list[DataSource]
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
    batch_seeds: bool | str = "auto"  # true | false | auto: off on a CPU (see `groups_seeds`)

    @property
    def groups_seeds(self) -> bool:
        """Whether a method's seeds train in one batched process. `auto` does so off the CPU only: on a
        CPU the batched update is not faster (0.91-0.99x per seed, benchmarks/results/README.md) and
        its random draws are not a separate run's, so a CPU study trains as it always did."""
        return self.device != "cpu" if self.batch_seeds == "auto" else bool(self.batch_seeds)

    @property
    def trains(self) -> bool:
        return bool(self.methods)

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

    def _applies(self, point: tuple[tuple[str, Any], ...], method: MethodSpec, seed: int) -> bool:
        """A method a scanned parameter excludes runs once, at its preset; a method on some seeds
        runs only those."""
        scoped = {p.name: p.methods for p in self.scan}
        in_scope = all(not scoped[name] or method.name in scoped[name] for name, _ in point)
        return in_scope and (method.seeds is None or seed in method.seeds)

    def _train_flags(self, method: MethodSpec, point: tuple[tuple[str, Any], ...]) -> tuple[str, ...]:
        from lerobot_histcql.study.presets import preset_overrides

        flag_of = {p.name: p.flag for p in self.scan}
        overrides = preset_overrides(method.preset, method.policy, self.presets)
        overrides |= dict(method.overrides)
        overrides |= {flag_of[name]: value for name, value in point}
        return tuple(as_flags(overrides))

    def runs(self) -> list[RunSpec]:
        """Every run the spec asks for; a scan value equal to the preset's runs once, as the preset."""
        self.check_files()
        runs: dict[str, RunSpec] = {}
        for dataset, method, point, seed in itertools.product(
            self.datasets, self.methods, self.scan_points(), self.seeds
        ):
            if not self._applies(point, method, seed):
                continue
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
                train_flags=self._train_flags(method, point),
                batch_seeds=self.groups_seeds,
            )
            runs.setdefault(run.id, run)
        return list(runs.values())

    def check_files(self) -> None:
        """A dataset given by path needs its file: name each missing task and the flag."""
        missing = [d.task for d in self.datasets if d.pending]
        if missing:
            flags = " ".join(f"{DATASET_FILE_FLAG} {t}=PATH.hdf5" for t in missing)
            raise SpecError(
                f"{self.name}: no robomimic file for task(s) {', '.join(missing)}; pass {flags} "
                "(or drop those tasks: --set 'datasets=[...]')"
            )
