"""The thesis' own numbers (`thesis.yaml`, transcribed with their sections), looked up by our names."""

from __future__ import annotations

from pathlib import Path

import yaml

THESIS_FILE = Path(__file__).with_name("thesis.yaml")


def thesis_numbers() -> dict:
    return yaml.safe_load(THESIS_FILE.read_text())


def parse_pm(text: str) -> tuple[float, float]:
    """`"0.95 ± 0.07"` as (0.95, 0.07)."""
    mean, _, std = text.partition("±")
    return float(mean), float(std)


def thesis_cell(thesis: dict | None, row: str, column: str) -> tuple[float, float] | None:
    """The thesis' mean and std of a cell; its `aliases` map our row and column names to the printed ones."""
    aliases = (thesis or {}).get("aliases", {})
    row, column = aliases.get(row, row), aliases.get(column, column)
    text = ((thesis or {}).get("rows", {}).get(row) or {}).get(column)
    return parse_pm(text) if text else None
