"""The Hub model card of a policy trained here: LeRobot's card plus what was trained on what, and how well.

`generate_model_card` (the body of the policies' `generate_model_card` hook, which LeRobot's
`push_model_to_hub` calls on `--policy.push_to_hub=true`) appends a "Training run" section to
LeRobot's own card: policy type, dataset, observation features, environment, steps, batch size and
seed, and, when the run was trained by `lerobot-histcql-train` (its `summary.json` sits in the output
folder), the success rate of every env evaluation, the maximum (the thesis' measure), the final one and
the best checkpoint. `run_section` builds that section offline from the same inputs.
"""

from __future__ import annotations

import json
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from huggingface_hub import ModelCard
from lerobot.policies.pretrained import PreTrainedPolicy

from lerobot_histcql.warm_start import WARM_START_KEY, method_evaluations, method_max_success

THESIS = "Learning from Human Demonstrations with History-aware Offline Reinforcement Learning"
SUMMARY_FILE = "summary.json"


def _package_version() -> str:
    try:
        return version("lerobot_policy_histcql")
    except PackageNotFoundError:
        return "unknown"


def read_summary(cfg) -> dict | None:
    """The fast trainer's `summary.json` of the run configured by `cfg`, if there is one."""
    output_dir = getattr(cfg, "output_dir", None)
    path = Path(output_dir) / SUMMARY_FILE if output_dir else None
    return json.loads(path.read_text()) if path is not None and path.is_file() else None


def _features_line(config) -> str:
    parts = []
    for key, ft in (config.input_features or {}).items():
        names = (getattr(config, "input_feature_names", None) or {}).get(key) or []
        shown = ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")
        parts.append(f"`{key}` ({ft.shape[-1]}{': ' + shown if shown else ''})")
    return "; ".join(parts) or "none"


def _results_lines(summary: dict) -> list[str]:
    evaluations = summary.get("evaluations") or []
    lines = ["", "### Results", ""]
    if not evaluations:
        lines.append("No env evaluation ran during training.")
    else:
        counted = method_evaluations(evaluations)
        if counted:
            best_eval = max(counted, key=lambda e: e["success_rate"])
            lines.append(
                f"- Maximum success rate over {len(counted)} evaluations: **{method_max_success(counted):.2f}** "
                f"(step {best_eval['step']}), the thesis' measure; a maximum over evaluations is optimistic."
                + (
                    " Evaluations of the BC warm start are listed, not counted."
                    if len(counted) < len(evaluations)
                    else ""
                )
            )
        else:
            lines.append(
                "- Every evaluation fell in the BC warm start: no maximum success rate of the method."
            )
        final = evaluations[-1]
        lines += [
            f"- Final evaluation (step {final['step']}): {final['success_rate']:.2f} over "
            f"{final['n_episodes']} episodes.",
            "",
            "| step | success rate | episodes | first env seed |",
            "|---:|---:|---:|---:|",
            *(
                f"| {e['step']}{' (BC warm start)' if e.get(WARM_START_KEY) else ''} | {e['success_rate']:.2f} "
                f"| {e['n_episodes']} | {e['start_seed']} |"
                for e in evaluations
            ),
        ]
    best = summary.get("best") or {}
    if best:
        lines += ["", f"Best checkpoint: step {best['step']}, by `{best['metric']}` = {best['value']:.4g}."]
    return lines


def run_section(config, cfg=None, dataset_meta=None, summary: dict | None = None) -> str:
    """Markdown "Training run" section: what was trained on what, and the run's success figures."""
    rows = [("policy type", f"`{config.type}`")]
    if dataset_meta is not None:
        rows.append(
            (
                "dataset",
                f"`{dataset_meta.repo_id}`: {dataset_meta.total_episodes} episodes, "
                f"{dataset_meta.total_frames} frames at {dataset_meta.fps} fps",
            )
        )
    elif cfg is not None:
        rows.append(("dataset", f"`{cfg.dataset.repo_id}`"))
    rows.append(("observations", _features_line(config)))
    env = getattr(cfg, "env", None)
    if env is not None:
        obs_types = getattr(env, "obs_types", None)
        rows.append(
            (
                "environment",
                f"`{env.type}` task `{env.task}`" + (f", obs types {obs_types}" if obs_types else ""),
            )
        )
    if cfg is not None:
        rows.append(("training", f"{cfg.steps} steps, batch {cfg.batch_size}, seed {cfg.seed}"))
    rows.append(("package", f"lerobot_policy_histcql {_package_version()}"))
    lines = [
        "## Training run",
        "",
        f"Trained with `lerobot_policy_histcql`, the policies of the master thesis *{THESIS}*.",
        "",
        "| | |",
        "|---|---|",
        *(f"| {name} | {value} |" for name, value in rows),
    ]
    if summary is not None:
        lines += _results_lines(summary)
    if env is not None:
        lines += [
            "",
            "Evaluate it again with:",
            "",
            "```bash",
            f"lerobot-eval --policy.path={config.repo_id or '<repo_id>'} --env.type={env.type} "
            f"--env.task={env.task} --eval.n_episodes=100",
            "```",
        ]
    return "\n".join(lines) + "\n"


def with_run_section(card: ModelCard, config, cfg=None, dataset_meta=None) -> ModelCard:
    """`card` with the "Training run" section appended (the run's `summary.json` read when present)."""
    section = run_section(config, cfg, dataset_meta, read_summary(cfg) if cfg is not None else None)
    return ModelCard(f"{card}\n{section}")


class HistcqlModelCardMixin:
    """Put first in a policy's bases: its Hub card gets the "Training run" section."""

    def generate_model_card(
        self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None
    ) -> ModelCard:
        card = PreTrainedPolicy.generate_model_card(
            self, dataset_repo_id, model_type, license, tags, cfg=cfg, dataset_meta=dataset_meta
        )
        return with_run_section(card, self.config, cfg, dataset_meta)
