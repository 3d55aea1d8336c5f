"""`lerobot-histcql-study report DIR`: every study in DIR as the thesis lays it out.

For each spec run into DIR (`studies/<name>.json`) it writes `report/<name>.{md,csv,json}` and the
figures `report/<name>_band.png` and `report/<name>_runs.png` (`figures.py`), and `report/index.md`
lists every study with its runs finished. A cell holds the mean ± std over seeds (population std) of
its metric, the number of seeds and episodes behind it, the final and the re-evaluated best
checkpoint's success pooled over seeds with a 95% Wilson interval, and the thesis' own number where
the thesis has one (`thesis.yaml`, transcribed with its section; its `aliases` map our row and column
names to the printed ones, e.g. ToolHang -> Tool-Hang).

The report reads records only (`records.py`); it runs nothing.
"""

from __future__ import annotations

import math
from pathlib import Path

from lerobot_histcql.atomic import atomic_write, atomic_write_json
from lerobot_histcql.study.cells import (
    COLUMN_ORDER,
    cell_record,
    gather_cells,
    load_study_runs,
    ordered,
)
from lerobot_histcql.study.figures import draw_figures, smooth
from lerobot_histcql.study.records import demos_digest
from lerobot_histcql.study.tables import (
    MARKDOWN_TABLES,
    METRIC_TEXT,
    NEVER_SUCCEEDED_NOTE,
    fmt,
    markdown_table,
    write_csv,
)
from lerobot_histcql.study.thesis import parse_pm, thesis_numbers
from lerobot_histcql.study.thesis import thesis_cell as _thesis_cell

__all__ = ["_thesis_cell", "build_report", "parse_pm", "report", "smooth", "thesis_numbers"]


def _layout(study: dict, thesis: dict | None, cells: dict) -> tuple[list[str], list[str]]:
    """The table's rows (the thesis' order, then the spec's methods) and columns (the tasks' order)."""
    rows = ordered(sorted({r for r, _ in cells}), list((thesis or {}).get("rows", {})))
    methods = [m["name"] for m in study.get("methods", [])] if study["table"]["rows"] == "method" else []
    return ordered(rows, methods), ordered(sorted({c for _, c in cells}), COLUMN_ORDER)


def _metric_line(metric: str) -> str:
    unit = "demos" if metric == "demo_length" else "seeds"
    behind = " and the evaluations and episodes behind each value." if unit == "seeds" else "."
    return (
        f"Metric: {METRIC_TEXT[metric]}; mean ± std (population) over {unit}, with the number of {unit} "
        "finished / asked for" + behind
    )


def _tables(
    study: dict, records: list[dict], rows: list[str], columns: list[str], results: list
) -> list[str]:
    """The main table with its notes, then each further table the cells have values for."""
    metric, row_axis = study["table"]["metric"], study["table"]["rows"]
    by_key = {(r["row"], r["column"]): r for r in records}
    main, *others = MARKDOWN_TABLES
    md = [_metric_line(metric), "", *markdown_table(row_axis, rows, columns, by_key, main.render), ""]
    if any(r["never_succeeded"] for r in records):
        md += [NEVER_SUCCEEDED_NOTE, ""]
    md += _recordings_note(results)
    for table in others:
        if table.shown(metric, records):
            md += [table.intro, "", *markdown_table(row_axis, rows, columns, by_key, table.render), ""]
    return md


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
        picks = []
        for col in columns:
            options = [r for r in records if r["column"] == col and r["row"].startswith(f"{name}=")]
            options = [r for r in options if not math.isnan(r["mean"])]
            if options:
                best = max(options, key=lambda r: r["mean"])
                picks.append(f"{col}: {best['row'].split('=', 1)[1]} ({fmt(best['mean'], best['std'])})")
        lines.append(f"- **{name}** (`--{param['flag']}`): " + ("; ".join(picks) or "no finished runs"))
    base = [r for r in records if r["row"] == "preset"]
    if base:
        lines.append(
            "- preset (no parameter changed): "
            + "; ".join(f"{r['column']}: {fmt(r['mean'], r['std'])}" for r in base)
        )
    return [*lines, ""]


def _thesis_parameters(thesis: dict | None) -> list[str]:
    if not (thesis and thesis.get("parameters")):
        return []
    rows = [f"| {k} | {v['scanned']} | {v['choice']} |" for k, v in thesis["parameters"].items()]
    header = ["| hyperparameter | scanned | choice |", "|---|---|---|"]
    return [f"{thesis['caption']} (section {thesis['section']})", "", *header, *rows, ""]


def _closing(study: dict, thesis: dict | None, results: list[dict]) -> list[str]:
    """The spec's notes, the runs not finished yet, and the thesis' statements."""
    md = []
    notes = study["spec"].get("notes", [])
    if notes:
        md += ["Notes:", *[f"- {n}" for n in notes], ""]
    unfinished = [i["run"]["id"] for i in results if i["result"] is None]
    if unfinished:
        md += [f"Unfinished runs ({len(unfinished)}): " + ", ".join(unfinished), ""]
    if thesis and thesis.get("statements"):
        md += ["The thesis about this figure:", *[f"- {s}" for s in thesis["statements"]], ""]
    return md


def build_report(root: Path, study_file: Path, out: Path) -> dict:
    """Tables (Markdown, CSV, JSON) and figures of one study; returns the JSON document."""
    study, results = load_study_runs(root, study_file)
    thesis = thesis_numbers().get(study.get("thesis") or "", None)
    cells = gather_cells(root, study, results)
    records = [cell_record(study, thesis, c) for _, c in sorted(cells.items())]
    rows, columns = _layout(study, thesis, cells)
    md = [f"# {study['title']}", ""]
    if thesis:
        md += [f"Thesis: {thesis['caption'].strip()} (section {thesis['section']})", ""]
    md += _tables(study, records, rows, columns, results)
    md += _scan_section(study, records, columns) if study.get("scan") else []
    md += _thesis_parameters(thesis) + _closing(study, thesis, results)
    figures = draw_figures(study, results, out)
    md += [f"![{p.stem}]({p.name})" for p in figures]
    doc = {
        "study": {k: study[k] for k in ("name", "title", "thesis", "table", "spec")},
        "thesis": thesis,
        "cells": records,
        "runs": results,
        "figures": [p.name for p in figures],  # beside the report, wherever the folder lies
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / f"{study['name']}.md", "\n".join(md) + "\n")
    atomic_write_json(out / f"{study['name']}.json", doc)
    write_csv(out / f"{study['name']}.csv", records)
    return doc


def _index_line(doc: dict) -> str:
    """`- [title](name.md): finished/expected runs` (demos, for a data-only study)."""
    study = doc["study"]
    if study["table"]["metric"] == "demo_length":
        n, expected = (sum(c[k] for c in doc["cells"]) for k in ("n", "expected"))
        counts = f"{n}/{expected} demos recorded"
    else:
        finished = sum(r["result"] is not None for r in doc["runs"])
        counts = f"{finished}/{len(doc['runs'])} runs finished"
    return f"- [{study['title']}]({study['name']}.md): {counts}"


def report(root: Path) -> list[Path]:
    """Reports of every study run into `root`, and their index; returns the Markdown files."""
    study_files = sorted((root / "studies").glob("*.json"))
    if not study_files:
        raise SystemExit(
            f"{root}: no studies/*.json here; run `lerobot-histcql-study run SPEC --out {root}` first"
        )
    out = root / "report"
    docs = [build_report(root, path, out) for path in study_files]
    index = [
        "# Studies",
        "",
        "Each study's tables and figures, with its runs finished of those it asks for.",
        "",
    ]
    atomic_write(out / "index.md", "\n".join(index + [_index_line(d) for d in docs]) + "\n")
    return [out / f"{path.stem}.md" for path in study_files]
