"""`load_study(path)`: a spec file read, validated and resolved into a `Study`.

Every error names the file and the key. `--set key.sub=value` edits the YAML before it is read,
`--preset NAME|FILE` replaces every method's preset, and `--dataset-file TASK=PATH` gives a dataset
named by path its file.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from lerobot_histcql.study.flags import RESERVED_FLAGS
from lerobot_histcql.study.model import (
    AXES,
    EVAL_SEED_LIMIT,
    METRICS,
    EvalSpec,
    FigureSpec,
    MethodSpec,
    ScanParameter,
    Study,
    TableSpec,
)
from lerobot_histcql.study.reader import SpecError, SpecReader, non_negative, positive
from lerobot_histcql.study.sources import DATASET_FILE_FLAG, parse_datasets

STUDY_KEYS = {"name", "title", "thesis", "seeds", "steps", "device", "preset", "presets", "datasets"}
STUDY_KEYS |= {"methods", "evaluation", "scan", "table", "figures", "save_every", "log_every", "notes"}
STUDY_KEYS |= {"cell_notes", "comparisons"}  # for the report only: they change no run
STUDY_KEYS |= {"batch_seeds"}  # how the runs execute: changes no run id
EVAL_KEYS = {"every", "episodes", "final_episodes", "checkpoints", "seed_base", "batch_size"}
EVAL_KEYS |= {"validation_split", "validation_every", "env_overrides"}


def load_study(
    path: Path, sets: list[str] = (), preset: str | None = None, dataset_files: list[str] = ()
) -> Study:
    """Read and validate a spec; `sets` are `key.sub=value` overrides (YAML values), `preset` replaces
    every method's preset (a name, or a YAML file holding one preset), `dataset_files` are
    `TASK=PATH` robomimic files for the spec's datasets given by path."""
    path = Path(path)
    raw = _read_with_sets(path, sets)
    r = SpecReader(path, "study", raw, STUDY_KEYS)
    r.get("notes", list, [], lambda notes: all(isinstance(n, str) for n in notes))  # the report prints them
    r.get(
        "cell_notes",
        list,
        [],
        lambda notes: all(_is_str_mapping(n, {"row", "column", "note"}) for n in notes),
    )
    r.get(
        "comparisons", list, [], lambda pairs: all(_is_str_mapping(p, {"a", "b"}, {"label"}) for p in pairs)
    )
    presets, default_preset = _presets(r, preset)
    methods_raw = r.get("methods", list, [])
    if preset is not None:  # recorded in the spec as read, so the record shows what ran
        for m in methods_raw:
            if isinstance(m, dict):
                m["preset"] = default_preset
    seeds = tuple(r.get("seeds", list, [0, 1, 2], lambda s: all(isinstance(x, int) and x >= 0 for x in s)))
    scan_r = SpecReader(path, "scan", r.get("scan", dict, {}), {"mode", "parameters"})
    study = Study(
        name=r.get("name", str, path.stem),
        title=r.get("title", str, path.stem),
        thesis=r.get("thesis", str, None),
        seeds=seeds,
        steps=r.get("steps", int, check=positive),
        device=r.get("device", str, "cpu"),
        datasets=parse_datasets(path, r.get("datasets", list)),
        methods=parse_methods(path, methods_raw, default_preset, set(presets), seeds),
        evaluation=parse_evaluation(path, r.get("evaluation", dict, {})),
        table=parse_table(path, r.get("table", dict, {})),
        figures=parse_figures(path, r.get("figures", list, [])),
        scan_mode=scan_r.get("mode", str, "one_at_a_time", lambda m: m in ("one_at_a_time", "grid")),
        scan=parse_scan(scan_r, methods_raw),
        save_every=r.get("save_every", int, None, positive),
        log_every=r.get("log_every", int, None, positive),
        presets=presets,
        source=raw,
        batch_seeds=r.get("batch_seeds", (bool, str), "auto", lambda v: isinstance(v, bool) or v == "auto"),
    )
    _check_study(path, study)
    apply_dataset_files(study, list(dataset_files))
    return study


def _is_str_mapping(item: Any, keys: set[str], optional: set[str] = frozenset()) -> bool:
    """A mapping of exactly `keys` (and any of `optional`) to strings."""
    return (
        isinstance(item, dict)
        and keys <= set(item) <= keys | optional
        and all(isinstance(v, str) for v in item.values())
    )


def _read_with_sets(path: Path, sets: list[str]) -> Any:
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
    return raw


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise SpecError(f"--set {dotted}: {key} is not a mapping")
    node[keys[-1]] = value


def _presets(r: SpecReader, preset: str | None) -> tuple[dict[str, dict], str | None]:
    """The presets a method may name, and the default preset (`--preset` over the spec's `preset`)."""
    from lerobot_histcql.study.presets import load_preset_file, packaged_presets

    presets = packaged_presets() | r.get("presets", dict, {})
    default_preset = r.get("preset", str, None)
    if preset is not None:
        if Path(preset).suffix in (".yaml", ".yml"):
            presets |= load_preset_file(Path(preset))
            preset = Path(preset).stem
        default_preset = preset
    return presets, default_preset


def _check_study(path: Path, study: Study) -> None:
    last_seed = study.evaluation.final_seed(max(study.seeds)) + study.evaluation.final_episodes
    if last_seed >= EVAL_SEED_LIMIT:
        raise SpecError(f"{path}: evaluation seeds reach {last_seed}, past 2**32; use smaller seeds")
    if study.trains and study.table.metric == "demo_length":
        raise SpecError(f"{path}: table.metric demo_length is for a spec without methods")


def parse_methods(
    path: Path,
    entries: Any,
    default_preset: str | None,
    known_presets: set[str],
    study_seeds: tuple[int, ...],
) -> list[MethodSpec]:
    from lerobot_histcql.policies import POLICY_TYPES

    if not isinstance(entries, list):
        raise SpecError(f"{path}: methods must be a list")
    out = []
    for i, entry in enumerate(entries):
        r = SpecReader(
            path, f"methods[{i}]", entry, {"name", "policy", "preset", "overrides", "goal", "seeds"}
        )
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
        seeds = None if seeds is None else tuple(seeds)
        out.append(MethodSpec(name, policy, preset, tuple(overrides.items()), goal, seeds))
    names = [m.name for m in out]
    if len(set(names)) != len(names):
        raise SpecError(f"{path}: methods have duplicate names {names}")
    return out


def parse_goal(goal: str, reader: SpecReader | None = None) -> tuple[str, float]:
    """`>= X` or `<= X`: the comparison and the target."""
    op, _, value = goal.partition(" ")
    try:
        if op not in (">=", "<="):
            raise ValueError
        return op, float(value)
    except ValueError:
        msg = f"goal must read '>= X' or '<= X', got {goal!r}"
        raise (reader.fail("goal", msg) if reader else SpecError(msg)) from None


def parse_evaluation(path: Path, data: Any) -> EvalSpec:
    r = SpecReader(path, "evaluation", data, EVAL_KEYS)
    ev = EvalSpec(
        every=r.get("every", int, 5000, positive),
        episodes=r.get("episodes", int, 20, positive),
        final_episodes=r.get("final_episodes", int, 100, non_negative),
        checkpoints=tuple(r.get("checkpoints", list, ["last", "best"], lambda c: set(c) <= {"last", "best"})),
        seed_base=r.get("seed_base", int, 10**9, lambda n: n >= 10**9),
        batch_size=r.get("batch_size", int, 10, positive),
        validation_split=r.get("validation_split", float, 0.0, lambda v: 0.0 <= v < 1.0),
        validation_every=r.get("validation_every", int, 0, non_negative),
        env_overrides=tuple(r.get("env_overrides", dict, {}).items()),
    )
    if ev.validation_every and not ev.validation_split:
        raise r.fail("validation_every", "needs validation_split > 0 (the held-out episodes)")
    bad = [k for k, _ in ev.env_overrides if not k.startswith(("env.", "eval.")) or k in RESERVED_FLAGS]
    if bad:
        raise r.fail("env_overrides", f"{bad}: only env.* / eval.* flags the harness does not set itself")
    return ev


def parse_scan(r: SpecReader, methods_raw: list) -> list[ScanParameter]:
    method_names = {m.get("name", m.get("policy")) for m in methods_raw if isinstance(m, dict)}
    scan = []
    for name, entry in r.get("parameters", dict, {}).items():
        pr = SpecReader(r.path, f"scan.parameters.{name}", entry, {"flag", "values", "methods"})
        flag = pr.get("flag", str)
        if flag in RESERVED_FLAGS:
            raise pr.fail("flag", f"{flag} is set from the spec's own fields")
        methods = tuple(pr.get("methods", list, []))
        unknown = sorted(set(methods) - method_names)
        if unknown:
            raise pr.fail("methods", f"no method named {unknown}")
        scan.append(ScanParameter(name, flag, tuple(pr.get("values", list, check=bool)), methods))
    return scan


def parse_table(path: Path, data: Any) -> TableSpec:
    r = SpecReader(path, "table", data, {"rows", "columns", "metric"})
    return TableSpec(
        rows=r.get("rows", str, "method", lambda a: a in AXES),
        columns=r.get("columns", str, "task", lambda a: a in AXES),
        metric=r.get("metric", str, "max_success", lambda m: m in METRICS),
    )


def parse_figures(path: Path, entries: list) -> list[FigureSpec]:
    figures = []
    for i, entry in enumerate(entries):
        r = SpecReader(path, f"figures[{i}]", entry, {"kind", "group", "panel", "smoothing"})
        figures.append(
            FigureSpec(
                kind=r.get("kind", str, check=lambda k: k in ("band", "runs")),
                group=r.get("group", str, "method", lambda a: a in AXES),
                panel=r.get("panel", str, "task", lambda a: a in AXES),
                smoothing=r.get("smoothing", float, 0.6, lambda s: 0.0 <= s < 1.0),
            )
        )
    return figures


def apply_dataset_files(study: Study, files: list[str]) -> None:
    """`--dataset-file TASK=PATH`: the file of the spec's `TASK` dataset(s) given by path."""
    by_task: dict[str, list[int]] = {}
    for i, d in enumerate(study.datasets):
        if d.takes_file:
            by_task.setdefault(d.task, []).append(i)
    for item in files:
        task, sep, file = item.partition("=")
        if not sep or not task or not file:
            raise SpecError(
                f"{DATASET_FILE_FLAG} {item!r}: expected TASK=PATH, e.g. Lift=/data/lift/ph/low_dim_v141.hdf5"
            )
        if task not in by_task:
            raise SpecError(
                f"{DATASET_FILE_FLAG} {item}: {study.name} has no robomimic dataset of task {task!r} "
                f"given by path; its tasks: {sorted(by_task)}"
            )
        for i in by_task[task]:
            study.datasets[i] = study.datasets[i].with_file(Path(file), f"{DATASET_FILE_FLAG} {item}")
