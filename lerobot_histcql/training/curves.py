"""Offline training log (JSON lines) and the learning-curve figure of the fast trainer."""

from __future__ import annotations

import json
from pathlib import Path


class MetricsLog:
    """Appends one JSON object per record to `<output_dir>/metrics.jsonl` and keeps them in memory."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.records: list[dict] = []
        if path.is_file():  # a resumed run continues its log
            self.records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    def add(self, record: dict) -> None:
        self.records.append(record)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")

    def series(self, key: str) -> tuple[list[int], list[float]]:
        pts = [(r["step"], r[key]) for r in self.records if key in r and r[key] is not None]
        return [p[0] for p in pts], [p[1] for p in pts]


def plot_learning_curve(log: MetricsLog, path: Path, title: str = "") -> Path:
    """Training loss (and its main parts), validation loss and env success rate against the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # An actor-critic's summed loss mixes -Q into it and is no progress signal: show its TD part instead.
    actor_critic = bool(log.series("train/td_loss")[0])
    panels = [
        ("loss", [*([] if actor_critic else ["train/loss"]), "train/td_loss", "train/bc_loss", "val/loss"]),
        ("CQL", ["train/cql_gap", "train/q_data", "train/q_policy"]),
        ("success", ["eval/success_rate", "eval/max_success_rate"]),
    ]
    panels = [(name, [k for k in keys if log.series(k)[0]]) for name, keys in panels]
    panels = [p for p in panels if p[1]]
    fig, axes = plt.subplots(1, max(len(panels), 1), figsize=(5 * max(len(panels), 1), 3.6), squeeze=False)
    for ax, (name, keys) in zip(axes[0], panels, strict=False):
        for key in keys:
            steps, values = log.series(key)
            ax.plot(steps, values, marker="o" if len(steps) < 30 else None, ms=3, label=key)
        ax.set_xlabel("step")
        ax.set_title(name)
        if name == "success":
            ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
