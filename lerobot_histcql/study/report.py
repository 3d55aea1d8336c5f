"""`lerobot-histcql-study report DIR`: every study in DIR as the thesis lays it out.

For each spec run into DIR (`studies/<name>.json`) it writes `report/<name>.{md,csv,json}` and the
figures `report/<name>_band.png` (smoothed mean with a min/max band across seeds, as the thesis'
Figure 6.2) and `report/<name>_runs.png` (one curve per run, as Figure 6.3). A cell holds the mean
± std over seeds (population std) of its metric, the number of seeds and episodes behind it, the
final and the re-evaluated best checkpoint's success pooled over seeds with a 95% Wilson interval,
and the thesis' own number where the thesis has one (`thesis.yaml`, transcribed with its section;
its `aliases` map our row and column names to the printed ones, e.g. ToolHang -> Tool-Hang).
"""

from __future__ import annotations

import csv
import math
import statistics
import textwrap
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from lerobot_histcql.study.runner import (
    DONE,
    method_evaluations,
    read_json,
    wilson_interval,
    write_json_atomic,
)
from lerobot_histcql.study.spec import DEMONSTRATOR_LABELS, parse_goal, scan_label

THESIS_FILE = Path(__file__).with_name("thesis.yaml")
METRIC_TEXT = {
    "max_success": "maximum success rate over the periodic evaluations",
    "final_success": "success rate of the final checkpoint, re-evaluated by lerobot-eval",
    "best_success": "success rate of the best checkpoint, re-evaluated by lerobot-eval",
    "demo_length": "demonstration length in steps",
}
COLUMN_ORDER = [
    "OpenDrawer",
    "OpenDoor",
    "PourCup",
    "LiftObject",
    "Lift",
    "Can",
    "Square",
    "Transport",
    "ToolHang",
]


def thesis_numbers() -> dict:
    return yaml.safe_load(THESIS_FILE.read_text())


def parse_pm(text: str) -> tuple[float, float]:
    mean, _, std = text.partition("±")
    return float(mean), float(std)


def axis_label(run: dict, axis: str) -> str:
    if axis == "method":
        return run["method"]["name"]
    if axis == "dataset":
        return run["dataset"]["label"]
    if axis == "task":
        return run["dataset"]["task"].removesuffix("-v0")
    if axis == "demonstrator":
        demonstrator = run["dataset"]["demonstrator"]
        return DEMONSTRATOR_LABELS.get(demonstrator, demonstrator)  # robomimic's are free labels
    if axis == "scan":
        return scan_label(run["scan_point"])
    raise ValueError(f"unknown axis {axis!r}")


def mean_std(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    return statistics.fmean(values), statistics.pstdev(values)


@dataclass
class Cell:
    row: str
    column: str
    expected: int = 0  # runs (or datasets) the spec asks for in this cell
    values: list[float] = field(default_factory=list)  # the table's metric, one per finished run / demo
    evals_per_run: list[int] = field(default_factory=list)
    episodes_per_eval: set[int] = field(default_factory=set)
    reeval: dict[str, list[dict]] = field(default_factory=lambda: {"last": [], "best": []})
    max_success: list[float] = field(default_factory=list)  # per finished run, whatever the table's metric
    # per finished run: its mean success over the periodic evaluations after half its steps
    second_half: list[float] = field(default_factory=list)
    # per finished run: the SHA-256 of the demos it trained on (`demos_digest`)
    demos_sha256: list[str] = field(default_factory=list)

    @property
    def never_succeeded(self) -> bool:
        """No periodic evaluation of any finished run had a single success."""
        return bool(self.max_success) and max(self.max_success) == 0.0

    def second_half_summary(self) -> dict | None:
        if not self.second_half:
            return None
        mean, std = mean_std(self.second_half)
        return {"mean": mean, "std": std, "seeds": len(self.second_half)}

    def reeval_summary(self, which: str) -> dict | None:
        evals = [e for e in self.reeval[which] if e]
        if not evals:
            return None
        k = sum(e["successes"] for e in evals)
        n = sum(e["n_episodes"] for e in evals)
        mean, std = mean_std([e["success_rate"] for e in evals])
        low, high = wilson_interval(k, n)
        return {
            "mean": mean,
            "std": std,
            "seeds": len(evals),
            "episodes_per_seed": sorted({e["n_episodes"] for e in evals}),
            "episodes": n,
            "pooled": k / n,
            "wilson95": [low, high],
        }


def _fmt(mean: float, std: float, digits: int = 2) -> str:
    return "–" if math.isnan(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def _seeds(count: int) -> str:
    return f"{count} seed" if count == 1 else f"{count} seeds"


def _load_study(root: Path, study_file: Path) -> tuple[dict, list[dict]]:
    study = read_json(study_file)
    results = []
    for run in study["runs"]:
        run_dir = root / "runs" / run["id"]
        result = read_json(run_dir / "result.json") if (run_dir / DONE).is_file() else None
        results.append({"run": run, "result": result})
    return study, results


def _cells(root: Path, study: dict, results: list[dict]) -> dict[tuple[str, str], Cell]:
    table = study["table"]
    cells: dict[tuple[str, str], Cell] = {}

    def cell(run: dict) -> Cell:
        key = (axis_label(run, table["rows"]), axis_label(run, table["columns"]))
        return cells.setdefault(key, Cell(*key))

    if table["metric"] == "demo_length":
        for ds in study["datasets"]:
            c = cell({"dataset": ds, "method": {"name": ""}, "scan_point": {}})
            c.expected += ds["num_demos"]
            info_file = root / "datasets" / f"{ds['demos_id']}.json"
            if info_file.is_file():
                c.values += read_json(info_file)["lengths"]
        return cells
    for item in results:
        c = cell(item["run"])
        c.expected += 1
        res = item["result"]
        if res is None:
            continue
        evaluations = method_evaluations(res["evaluations"])
        c.evals_per_run.append(len(evaluations))
        c.demos_sha256.append(demos_digest(res))
        c.episodes_per_eval |= {int(e.get("n_episodes") or 0) for e in evaluations}
        for which in ("last", "best"):
            c.reeval[which].append(res.get(f"{which}_eval"))
        if res.get("max_success") is not None:
            c.max_success.append(res["max_success"])
        late = [e["success_rate"] for e in evaluations if e["step"] > item["run"]["steps"] / 2]
        if late:
            c.second_half.append(sum(late) / len(late))
        value = {
            "max_success": res.get("max_success"),
            "final_success": (res.get("last_eval") or {}).get("success_rate"),
            "best_success": (res.get("best_eval") or {}).get("success_rate"),
        }[table["metric"]]
        if value is not None:
            c.values.append(value)
    return cells


def _thesis_cell(thesis: dict | None, row: str, column: str) -> tuple[float, float] | None:
    aliases = (thesis or {}).get("aliases", {})
    row, column = aliases.get(row, row), aliases.get(column, column)
    text = ((thesis or {}).get("rows", {}).get(row) or {}).get(column)
    return parse_pm(text) if text else None


def _goal_met(study: dict, row: str, values: list[float]) -> str:
    goals = {m["name"]: m.get("goal") for m in study.get("methods", [])}
    goal = goals.get(row) if study["table"]["rows"] == "method" else None
    if not goal or not values:
        return ""
    op, target = parse_goal(goal)
    worst = min(values) if op == ">=" else max(values)  # every seed must meet the goal
    return f"{goal}: {'met' if (worst >= target if op == '>=' else worst <= target) else 'NOT met'}"


def _ordered(labels: list[str], preferred: list[str]) -> list[str]:
    return [x for x in preferred if x in labels] + [x for x in labels if x not in preferred]


def build_report(root: Path, study_file: Path, out: Path) -> dict:
    """Tables (Markdown, CSV, JSON) and figures of one study; returns the JSON document."""
    study, results = _load_study(root, study_file)
    thesis = thesis_numbers().get(study.get("thesis") or "", None)
    cells = _cells(root, study, results)
    table = study["table"]
    metric = table["metric"]
    rows = _ordered(sorted({r for r, _ in cells}), list((thesis or {}).get("rows", {})))
    rows = _ordered(rows, [m["name"] for m in study.get("methods", [])] if table["rows"] == "method" else [])
    columns = _ordered(sorted({c for _, c in cells}), COLUMN_ORDER)
    digits = 0 if metric == "demo_length" else 2
    records = []
    for (row, column), c in sorted(cells.items()):
        mean, std = mean_std(c.values)
        th = _thesis_cell(thesis, row, column)
        records.append(
            {
                "row": row,
                "column": column,
                "metric": metric,
                "mean": mean,
                "std": std,
                "n": len(c.values),
                "expected": c.expected,
                "evaluations_per_run": sorted(set(c.evals_per_run)),
                "episodes_per_evaluation": sorted(c.episodes_per_eval),
                "final": c.reeval_summary("last"),
                "best": c.reeval_summary("best"),
                "thesis_mean": th[0] if th else None,
                "thesis_std": th[1] if th else None,
                "goal": _goal_met(study, row, c.values),
                "never_succeeded": c.never_succeeded,
                "second_half": c.second_half_summary(),
                "demo_recordings": sorted(set(c.demos_sha256)),
            }
        )
    by_key = {(r["row"], r["column"]): r for r in records}
    unit = "demos" if metric == "demo_length" else "seeds"

    def main_cell(rec: dict | None) -> str:
        if rec is None:
            return ""
        text = f"{_fmt(rec['mean'], rec['std'], digits)} ({rec['n']}/{rec['expected']} {unit}"
        if metric == "max_success" and rec["episodes_per_evaluation"]:
            evals = "/".join(map(str, rec["evaluations_per_run"]))
            text += f", {evals} evals × {'/'.join(map(str, rec['episodes_per_evaluation']))} ep"
        if metric in ("final_success", "best_success"):
            summary = rec["final" if metric == "final_success" else "best"]
            if summary:
                text += f" × {'/'.join(map(str, summary['episodes_per_seed']))} ep"
        text += ")"
        if rec["thesis_mean"] is not None:
            text += f"<br>thesis {_fmt(rec['thesis_mean'], rec['thesis_std'], digits)}"
            if metric == "demo_length" and rec["thesis_mean"] > 0:
                text += f" ({rec['mean'] / rec['thesis_mean'] - 1:+.0%})"
        if rec["goal"]:
            text += f"<br>{rec['goal']}"
        if rec["never_succeeded"]:
            text += "<br>never succeeded"
        if len(rec["demo_recordings"]) > 1:  # e.g. seeds run on machines with different CPUs
            digests = ", ".join(d[:8] for d in rec["demo_recordings"])
            text += f"<br>seeds trained on {len(rec['demo_recordings'])} recordings of the demos ({digests})"
        return text

    def reeval_cell(rec: dict | None) -> str:
        if rec is None:
            return ""
        parts = []
        for which, name in (("final", "final"), ("best", "best")):
            s = rec[which]
            if s:
                low, high = s["wilson95"]
                parts.append(
                    f"{name} {s['pooled']:.2f} [{low:.2f}, {high:.2f}] "
                    f"({_seeds(s['seeds'])} × {'/'.join(map(str, s['episodes_per_seed']))} ep; "
                    f"per seed {_fmt(s['mean'], s['std'])})"
                )
        return "<br>".join(parts)

    def second_half_cell(rec: dict | None) -> str:
        s = rec and rec["second_half"]
        return _fmt(s["mean"], s["std"]) if s else ""

    def md_table(render) -> list[str]:
        header = [table["rows"]] + columns
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += [
            "| " + " | ".join([row] + [render(by_key.get((row, col))) for col in columns]) + " |"
            for row in rows
        ]
        return lines

    md = [f"# {study['title']}", ""]
    if thesis:
        md += [f"Thesis: {thesis['caption'].strip()} (section {thesis['section']})", ""]
    md += [
        f"Metric: {METRIC_TEXT[metric]}; mean ± std (population) over {unit}, with the number of {unit} "
        "finished / asked for"
        + (" and the evaluations and episodes behind each value." if unit == "seeds" else "."),
        "",
        *md_table(main_cell),
        "",
    ]
    if any(r["never_succeeded"] for r in records):
        md += [
            "*never succeeded*: no periodic evaluation of any finished seed had a successful episode. At this "
            "budget the preset did not learn that task with that method; the zero is not a finding about the "
            "method.",
            "",
        ]
    md += _recordings_note(results)
    if metric != "demo_length":
        md += [
            "Final and best checkpoint re-evaluated by `lerobot-eval` on fresh episodes (seeds from 10**9 on, "
            "apart from the demos' and the periodic evaluations'): success pooled over seeds with its 95% "
            "Wilson interval.",
            "",
            *md_table(reeval_cell),
            "",
        ]
    if any(r["second_half"] for r in records):
        md += [
            "Mean success over the periodic evaluations of the second half of training (after half the steps), "
            "mean ± std over seeds: less optimistic than the maximum, less noisy than one final checkpoint.",
            "",
            *md_table(second_half_cell),
            "",
        ]
    if study.get("scan"):
        md += _scan_section(study, records, columns)
    if thesis and thesis.get("parameters"):
        md += [
            f"{thesis['caption']} (section {thesis['section']})",
            "",
            "| hyperparameter | scanned | choice |",
        ]
        md += ["|---|---|---|"] + [
            f"| {k} | {v['scanned']} | {v['choice']} |" for k, v in thesis["parameters"].items()
        ]
        md += [""]
    notes = study["spec"].get("notes", [])
    if notes:
        md += ["Notes:", *[f"- {n}" for n in notes], ""]
    failed = [i["run"]["id"] for i in results if i["result"] is None]
    if failed:
        md += [f"Unfinished runs ({len(failed)}): " + ", ".join(failed), ""]
    if thesis and thesis.get("statements"):
        md += ["The thesis about this figure:", *[f"- {s}" for s in thesis["statements"]], ""]
    figures = _figures(study, results, out)
    md += [f"![{p.stem}]({p.name})" for p in figures]

    doc = {
        "study": {k: study[k] for k in ("name", "title", "thesis", "table", "spec")},
        "thesis": thesis,
        "cells": records,
        "runs": results,
        "figures": [str(p) for p in figures],
    }
    name = study["name"]
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.md").write_text("\n".join(md) + "\n")
    write_json_atomic(out / f"{name}.json", doc)
    with (out / f"{name}.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(
            ["row", "column", "metric", "mean", "std", "n", "expected", "evaluations_per_run"]
            + ["episodes_per_evaluation", "final_pooled", "final_low", "final_high", "final_episodes"]
            + ["best_pooled", "best_low", "best_high", "best_episodes", "thesis_mean", "thesis_std", "goal"]
            + ["never_succeeded", "second_half_mean", "second_half_std"]
        )
        for r in records:
            extra = []
            for which in ("final", "best"):
                s = r[which]
                extra += [s["pooled"], *s["wilson95"], s["episodes"]] if s else ["", "", "", ""]
            writer.writerow(
                [r["row"], r["column"], metric, r["mean"], r["std"], r["n"], r["expected"]]
                + [
                    " ".join(map(str, r["evaluations_per_run"])),
                    " ".join(map(str, r["episodes_per_evaluation"])),
                ]
                + extra
                + [
                    "" if r["thesis_mean"] is None else r["thesis_mean"],
                    "" if r["thesis_std"] is None else r["thesis_std"],
                ]
                + [r["goal"], r["never_succeeded"]]
                + ([r["second_half"]["mean"], r["second_half"]["std"]] if r["second_half"] else ["", ""])
            )
    return doc


def demos_digest(result: dict) -> str:
    """The SHA-256 of the demos a run trained on; `unknown` for a run from before runs kept it."""
    return result.get("seeds", {}).get("demos_sha256") or "unknown"


def _recordings_note(results: list[dict]) -> list[str]:
    """A line per dataset whose finished runs trained on more than one recording of its demos."""
    runs_by_recording: dict[str, dict[str, int]] = {}
    for item in results:
        if item["result"] is not None:
            digest = demos_digest(item["result"])[:8]
            counts = runs_by_recording.setdefault(item["run"]["dataset"]["demos_id"], {})
            counts[digest] = counts.get(digest, 0) + 1
    lines = [
        f"- {demos_id}: "
        + ", ".join(f"{n} run{'s' * (n != 1)} on {digest}" for digest, n in sorted(counts.items()))
        for demos_id, counts in sorted(runs_by_recording.items())
        if len(counts) > 1
    ]
    if not lines:
        return []
    return [
        "Recordings of the demos: these runs trained on more than one recording made by the same command "
        "(on different machines, whose physics can differ; `unknown`: a run from before runs kept the demos' "
        "SHA-256, so whether it matches the others is not known).",
        "",
        *lines,
        "",
    ]


def _scan_section(study: dict, records: list[dict], columns: list[str]) -> list[str]:
    """The best value of each scanned parameter (highest mean maximum success), per column."""
    lines = ["## Best settings", ""]
    for param in study["scan"]:
        name = param["name"]
        header = f"- **{name}** (`--{param['flag']}`)"
        picks = []
        for col in columns:
            options = [r for r in records if r["column"] == col and r["row"].startswith(f"{name}=")]
            options = [r for r in options if not math.isnan(r["mean"])]
            if options:
                best = max(options, key=lambda r: r["mean"])
                picks.append(f"{col}: {best['row'].split('=', 1)[1]} ({_fmt(best['mean'], best['std'])})")
        lines.append(header + ": " + ("; ".join(picks) or "no finished runs"))
    base = [r for r in records if r["row"] == "preset"]
    if base:
        lines.append(
            "- preset (no parameter changed): "
            + "; ".join(f"{r['column']}: {_fmt(r['mean'], r['std'])}" for r in base)
        )
    return [*lines, ""]


def smooth(values: list[float], weight: float) -> list[float]:
    """Exponential moving average, debiased at the start (Weights & Biases' smoothing)."""
    out, last, norm = [], 0.0, 0.0
    for v in values:
        last = weight * last + (1 - weight) * v
        norm = weight * norm + (1 - weight)
        out.append(last / norm)
    return out


def _figures(study: dict, results: list[dict], out: Path) -> list[Path]:
    finished = [i for i in results if i["result"] and i["result"]["evaluations"]]
    if not finished:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    specs = study.get("figures") or [
        {
            "kind": "band",
            "group": study["table"]["rows"],
            "panel": study["table"]["columns"],
            "smoothing": 0.6,
        },
        {
            "kind": "runs",
            "group": study["table"]["rows"],
            "panel": study["table"]["columns"],
            "smoothing": 0.0,
        },
    ]
    paths = []
    for spec in specs:
        panels: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
        for item in finished:
            run = item["run"]
            panels[axis_label(run, spec["panel"])][axis_label(run, spec["group"])].append(item)
        names = _ordered(sorted(panels), COLUMN_ORDER)
        spec_order = list(dict.fromkeys(axis_label(run, spec["group"]) for run in study["runs"]))
        width_in = 4.2 * len(names)
        fig, axes = plt.subplots(1, len(names), figsize=(width_in, 3.4), squeeze=False, sharey=True)
        for ax, panel in zip(axes[0], names, strict=True):
            warm_steps = [
                e["step"]
                for items in panels[panel].values()
                for i in items
                for e in i["result"]["evaluations"]
                if e.get("warm_start")
            ]
            if warm_steps:  # those evaluations measure the BC actor, not the method: shade them
                ax.axvspan(0, max(warm_steps), color="0.85", alpha=0.6, lw=0, label="BC warm start")
            for index, group in enumerate(_ordered(sorted(panels[panel]), spec_order)):
                colour, items = f"C{index % 10}", panels[panel][group]
                curves = [
                    (
                        [e["step"] for e in i["result"]["evaluations"]],
                        [e["success_rate"] for e in i["result"]["evaluations"]],
                    )
                    for i in items
                ]
                if spec["kind"] == "runs":
                    for k, (steps, success) in enumerate(curves):
                        ax.plot(steps, smooth(success, spec["smoothing"]), color=colour, alpha=0.8, marker="o", ms=3,
                                label=group if k == 0 else None)  # fmt: skip
                    continue
                common = sorted(set.intersection(*(set(s) for s, _ in curves)))
                if not common:
                    continue
                smoothed = [
                    smooth([dict(zip(s, v, strict=True))[x] for x in common], spec["smoothing"])
                    for s, v in curves
                ]
                mean = [statistics.fmean(col) for col in zip(*smoothed, strict=True)]
                ax.plot(common, mean, color=colour, label=f"{group} ({_seeds(len(curves))})")
                ax.fill_between(
                    common,
                    [min(col) for col in zip(*smoothed, strict=True)],
                    [max(col) for col in zip(*smoothed, strict=True)],
                    color=colour,
                    alpha=0.2,
                )
            ax.set_title(panel)
            ax.set_xlabel("training step")
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        axes[0][0].set_ylabel("success rate" + (" (smoothed)" if spec["smoothing"] else ""))
        # ~11 characters an inch at 9 pt: a one-panel figure must not clip a long title
        fig.suptitle(textwrap.fill(study["title"], width=int(11 * width_in)), fontsize=9)
        fig.tight_layout()
        path = out / f"{study['name']}_{spec['kind']}.png"
        out.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def report(root: Path) -> list[Path]:
    """Reports of every study run into `root`; returns the Markdown files."""
    study_files = sorted((root / "studies").glob("*.json"))
    if not study_files:
        raise SystemExit(
            f"{root}: no studies/*.json here; run `lerobot-histcql-study run SPEC --out {root}` first"
        )
    out = root / "report"
    written = []
    for path in study_files:
        build_report(root, path, out)
        written.append(out / f"{path.stem}.md")
    return written
